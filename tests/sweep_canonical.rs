//! study.toml, what a sweep records of itself, is TOML that loads back as
//! the same sweep (so its hash is over a canonical form, not Rust `Debug`
//! text), and `--set sweep.*` overrides go through the one section reader.

use std::path::Path;

use pamsnake::sweep::spec::SweepSpec;

fn reloads(file: &Path, overrides: &[String]) {
    let spec = SweepSpec::load(file, overrides).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let study = dir.path().join("study.toml");
    std::fs::write(&study, &spec.canonical).unwrap();
    assert!(
        spec.canonical.parse::<toml_edit::DocumentMut>().is_ok(),
        "not TOML:\n{}",
        spec.canonical
    );
    let again = SweepSpec::load(&study, &[]).unwrap_or_else(|e| panic!("{e}\n{}", spec.canonical));
    assert_eq!(again.canonical, spec.canonical);
    assert_eq!(again.hash(), spec.hash());
    assert_eq!(again.count(), spec.count());
}

#[test]
fn every_shipped_sweep_reloads_from_its_study_toml() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("sweeps");
    let mut n = 0;
    for e in std::fs::read_dir(root).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_none_or(|x| x != "toml") {
            continue; // sweeps/fit/ and the like
        }
        let text = std::fs::read_to_string(&p).unwrap();
        if text.contains("[sweep]") {
            reloads(&p, &[]);
            n += 1;
        }
    }
    assert!(n >= 4, "only {n} sweeps found");
}

#[test]
fn overrides_are_part_of_the_canonical_form() {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("sweeps/friction-mub-mun.toml");
    let set = |s: &str| vec![s.to_string()];
    reloads(&file, &set("sweep.sampler=\"sobol\""));
    let a = SweepSpec::load(&file, &[]).unwrap();
    let b = SweepSpec::load(&file, &set("sweep.count=501")).unwrap();
    assert_ne!(a.hash(), b.hash());
    assert!(b.canonical.contains("count = 501"), "{}", b.canonical);
    // A bad override names the --set, not a line of a rewritten file.
    let e = SweepSpec::load(&file, &set("sweep.count=0"))
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("--set sweep.count=0:") && e.contains("≥ 1"),
        "{e}"
    );
    let e = SweepSpec::load(&file, &set("sweep.cuont=3"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("did you mean `count`"), "{e}");
}

#[test]
fn search_and_sweep_share_the_equality_default_and_messages() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("s.toml");
    std::fs::write(
        &f,
        "[sweep]\nsampler = \"lhs\"\ncount = 4\n[sweep.variables]\nlm0_mm = [40.0, 60.0]\n",
    )
    .unwrap();
    let spec = SweepSpec::load(&f, &[]).unwrap();
    let study = pamsnake::search::study::Study::load(None, &[]).unwrap();
    assert!(
        spec.derive_h2 && study.space.derive_h2,
        "equality defaults differ"
    );
    let e = SweepSpec::load(&f, &["sweep.equality=1".into()])
        .unwrap_err()
        .to_string();
    let s = pamsnake::search::study::Study::load(None, &["search.equality=1".into()])
        .unwrap_err()
        .to_string();
    assert_eq!(
        e.replace("sweep", "search"),
        s,
        "the two sections word one error differently"
    );
}

#[test]
fn checkpoints_of_the_debug_text_era_are_still_this_sweep() {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("sweeps/module-h1-w.toml");
    let spec = SweepSpec::load(&file, &[]).unwrap();
    // The canonical text as it was written before study.toml became TOML.
    let old = format!(
        "{}\n[sweep]\nsampler = {:?}\nequality = {}\nskip = {}\nvariables = {:?}\n",
        spec.scenario.to_toml(),
        spec.sampler,
        spec.derive_h2,
        spec.skip_infeasible,
        spec.variables
            .iter()
            .map(|v| (v.key.path(), v.lo, v.hi))
            .collect::<Vec<_>>()
    );
    let mut h = pamsnake::store::Fnv::default();
    h.update(old.as_bytes());
    assert_ne!(h.hex(), spec.hash());
    assert!(spec.is_hash(&h.hex()) && spec.is_hash(&spec.hash()));
    assert!(!spec.is_hash("0123456789abcdef"));
}
