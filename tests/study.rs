//! `pamsnake optimize` end to end on small studies: outputs, the equality
//! on every evaluated row, determinism across thread counts, the Pareto
//! front, and clear errors for bad studies.

use std::path::Path;
use std::process::{Command, Output};

fn pamsnake(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pamsnake"))
        .args(args)
        .output()
        .expect("run pamsnake")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// The paper study, cut down to seconds.
const SMALL: [&str; 10] = [
    "--set",
    "sim.duration_s=1.0",
    "--set",
    "sim.settle_s=0.25",
    "--set",
    "search.generations=3",
    "--set",
    "search.polish_generations=2",
    "--set",
    "search.population=8",
];

fn optimize(extra: &[&str], out: &Path) -> Output {
    let mut args = vec![
        "optimize",
        "--backend",
        "cpu",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend(extra);
    pamsnake(&args)
}

#[test]
fn paper_study_writes_every_output_and_keeps_the_equality_exact() {
    let dir = tempfile::tempdir().unwrap();
    let o = optimize(&SMALL, dir.path());
    assert!(o.status.success(), "{}", text(&o.stderr));
    for f in [
        "evaluations.csv",
        "best.csv",
        "table.md",
        "progress.csv",
        "run.json",
        "convergence.png",
        "convergence.svg",
    ] {
        assert!(dir.path().join(f).exists(), "missing {f}");
    }
    // One objective: no Pareto plot (there is no front to draw).
    assert!(!dir.path().join("pareto.png").exists());
    let svg = std::fs::read_to_string(dir.path().join("convergence.svg")).unwrap();
    assert!(
        svg.contains("mean_vt (mm/s)") && svg.contains("global search → polish"),
        "convergence.svg lacks its axis unit or the polish marker"
    );
    let mut r = csv::Reader::from_path(dir.path().join("evaluations.csv")).unwrap();
    let h = r.headers().unwrap().clone();
    let col = |name: &str| {
        h.iter()
            .position(|c| c == name)
            .unwrap_or_else(|| panic!("no column {name}"))
    };
    let (h2, lm0, ls0) = (col("h2_mm"), col("lm0_mm"), col("ls0_mm"));
    let mut rows = 0;
    for rec in r.records() {
        let rec = rec.unwrap();
        let v = |i: usize| rec[i].parse::<f64>().unwrap();
        assert!(
            (2.0 * v(h2) - v(lm0) - v(ls0)).abs() <= 1e-12,
            "row {rows}: equality off by {}",
            2.0 * v(h2) - v(lm0) - v(ls0)
        );
        assert!(
            rec[col("equality_residual_mm")]
                .parse::<f64>()
                .unwrap()
                .abs()
                <= 1e-12
        );
        rows += 1;
    }
    // current + 3 generations of 8 + up to 2 polls of 12.
    assert!((25..=49).contains(&rows), "{rows} rows");
    let table = std::fs::read_to_string(dir.path().join("table.md")).unwrap();
    for needle in [
        "h1_mm",
        "k_n_per_mm",
        "mean_vt_mm_s",
        "cost_of_transport",
        "h2_minus_h1_half_mm",
        "current",
        "optimum",
    ] {
        assert!(table.contains(needle), "table.md lacks {needle}");
    }
    let run: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("run.json")).unwrap())
            .unwrap();
    for k in [
        "scenario_toml",
        "search_toml",
        "seed",
        "backend",
        "precision",
        "device",
        "version",
        "wall_s",
        "evaluations_per_s",
    ] {
        assert!(run.get(k).is_some(), "run.json lacks {k}");
    }
    // The reported optimum is the fastest feasible evaluation on file, and
    // the search found a strictly faster design than the current one
    // (`best >= current` alone would hold by construction: the current
    // design is one of the evaluations).
    let best: f64 = run["best"]["mean_vt_mm_s"].as_f64().unwrap();
    let mut r = csv::Reader::from_path(dir.path().join("evaluations.csv")).unwrap();
    let rows: Vec<csv::StringRecord> = r.records().map(|x| x.unwrap()).collect();
    let speed = |x: &csv::StringRecord| x[col("mean_vt_mm_s")].parse::<f64>().unwrap();
    let current = speed(&rows[0]);
    let fastest = rows
        .iter()
        .filter(|x| &x[col("feasible")] == "true")
        .map(speed)
        .fold(f64::NEG_INFINITY, f64::max);
    assert_eq!(
        best, fastest,
        "run.json's best is not the fastest feasible evaluation"
    );
    assert!(
        best > current * 1.05,
        "best {best} barely beats current {current}"
    );
}

#[test]
fn the_same_seed_gives_the_same_evaluations_whatever_the_thread_count() {
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let mut one = SMALL.to_vec();
    one.extend(["--threads", "1", "--seed", "5"]);
    let mut two = SMALL.to_vec();
    two.extend(["--threads", "2", "--seed", "5"]);
    assert!(optimize(&one, a.path()).status.success());
    assert!(optimize(&two, b.path()).status.success());
    let read = |d: &Path| std::fs::read(d.join("evaluations.csv")).unwrap();
    assert_eq!(
        read(a.path()),
        read(b.path()),
        "evaluations.csv differs between 1 and 2 threads"
    );
}

#[test]
fn speed_energy_study_returns_a_feasible_front_with_growing_hypervolume() {
    let dir = tempfile::tempdir().unwrap();
    let o = optimize(
        &[
            "sweeps/pareto-speed-energy.toml",
            "--set",
            "sim.duration_s=1.0",
            "--set",
            "sim.settle_s=0.25",
            "--set",
            "search.generations=4",
            "--set",
            "search.population=12",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", text(&o.stderr));
    let svg = std::fs::read_to_string(dir.path().join("pareto.svg")).unwrap();
    assert!(svg.contains("CoT, cost_of_transport") && svg.contains("Pareto front"));
    assert!(dir.path().join("pareto.png").exists());
    let mut r = csv::Reader::from_path(dir.path().join("pareto.csv")).unwrap();
    let h = r.headers().unwrap().clone();
    let (v, c, f) = (
        h.iter().position(|x| x == "mean_vt_mm_s").unwrap(),
        h.iter().position(|x| x == "cost_of_transport").unwrap(),
        h.iter().position(|x| x == "feasible").unwrap(),
    );
    let front: Vec<(f64, f64)> = r
        .records()
        .map(|x| x.unwrap())
        .map(|x| {
            assert_eq!(&x[f], "true");
            (x[v].parse().unwrap(), x[c].parse().unwrap())
        })
        .collect();
    assert!(!front.is_empty());
    for a in &front {
        assert!(a.0 > 0.0);
        for b in &front {
            assert!(
                !(b.0 >= a.0 && b.1 <= a.1 && (b.0 > a.0 || b.1 < a.1)),
                "{b:?} dominates {a:?} on the front"
            );
        }
    }
    let mut r = csv::Reader::from_path(dir.path().join("progress.csv")).unwrap();
    let hv: Vec<f64> = r
        .records()
        .map(|x| x.unwrap()[6].parse().unwrap())
        .collect();
    assert!(
        hv.windows(2).all(|w| w[1] >= w[0]) && hv[hv.len() - 1] > 0.0,
        "{hv:?}"
    );
}

fn study_file(dir: &Path, body: &str) -> String {
    let p = dir.join("study.toml");
    std::fs::write(
        &p,
        format!("[robot]\nlinks = 2\n\n[search]\nalgorithm = \"cmaes\"\ngenerations = 2\n\n{body}"),
    )
    .unwrap();
    p.to_str().unwrap().to_string()
}

#[test]
fn bad_studies_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let cases: [(&str, &[&str]); 6] = [
        ("[search.variables]\nh1 = [75.0, 150.0]\n", &["study.toml:9", "unknown variable `h1`", "h1_mm"]),
        ("[search.variables]\nh1_mm = [150.0, 75.0]\n", &["study.toml:9", "inverted"]),
        ("[search.variables]\nlm0_mm = [30.0, 40.0]\nls0_mm = [8.0, 10.0]\nh2_mm = [40.0, 75.0]\n", &["no design can satisfy", "h2"]),
        ("[search.variables]\nh1_mm = [75.0, 80.0]\nlm0_mm = [70.0, 80.0]\nls0_mm = [20.0, 25.0]\n", &["h2 ≤ h1/2 cannot hold"]),
        ("[search.variables]\nm_kg = [-1.0, 0.1]\n", &["invalid designs", "m_kg"]),
        ("[search.variables]\nlinks = [2.0, 4.0]\n", &["cannot be a design variable"]),
    ];
    for (body, needles) in cases {
        let f = study_file(dir.path(), body);
        let o = pamsnake(&[
            "optimize",
            &f,
            "--backend",
            "cpu",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(o.status.code(), Some(2), "{body}: {}", text(&o.stderr));
        for n in needles {
            assert!(
                text(&o.stderr).contains(n),
                "{body}: {:?} lacks {n:?}",
                text(&o.stderr)
            );
        }
    }
    let f = study_file(dir.path(), "[search.variables]\nh1_mm = [75.0, 150.0]\n");
    let o = pamsnake(&["optimize", &f, "--set", "search.algoritm=de"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o.stderr).contains("unknown key `algoritm`"),
        "{}",
        text(&o.stderr)
    );
    let o = pamsnake(&[
        "optimize",
        &f,
        "--backend",
        "cpu",
        "--out",
        "/proc/nonexistent/out",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
    assert!(
        text(&o.stderr).contains("cannot write"),
        "{}",
        text(&o.stderr)
    );
}
