//! A recorded gait (`[gait] kind = "recorded"`): samples of the sine give the
//! sine's metrics, messy tracking files load, and every bad file is refused
//! with its line and exit code 2.

use std::path::Path;
use std::process::{Command, Output};

use pamsnake::integration::simulate;
use pamsnake::scenario::Scenario;

fn pamsnake(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pamsnake"))
        .args(args)
        .output()
        .expect("run pamsnake")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Samples of the default sine gait of `links` links over one 2-s period.
fn sine_csv(links: usize, samples: usize) -> String {
    let gait = pamsnake::model::Gait::for_links(links);
    let mut out = String::from("t_s");
    for j in 1..links {
        out.push_str(&format!(",phi{j}_deg"));
    }
    out.push('\n');
    for i in 0..samples {
        let t = 2.0 * i as f64 / samples as f64;
        out.push_str(&format!("{t}"));
        for j in 1..links {
            let phi = gait.amplitude * (gait.omega * t + (j - 1) as f64 * gait.phase).sin();
            out.push_str(&format!(",{:.15}", phi.to_degrees()));
        }
        out.push('\n');
    }
    out
}

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.display().to_string()
}

fn scenario(dir: &Path, body: &str) -> Scenario {
    let path = write(dir, "s.toml", body);
    let loaded = Scenario::load(Some(Path::new(&path)), &[]).unwrap_or_else(|e| panic!("{e}"));
    loaded.scenario
}

#[test]
fn samples_of_the_sine_drive_the_robot_as_the_sine_does() {
    let dir = tempfile::tempdir().unwrap();
    // rk4 at a coarser ε, whose step it can afford.
    for (links, integrator, eps) in [(2, "stiff", 0.001), (4, "stiff", 0.001), (2, "rk4", 0.1)] {
        write(dir.path(), "sine.csv", &sine_csv(links, 40));
        let sim = format!(
            "[robot]\nlinks = {links}\n[ground]\neps_mm_s = {eps}\n[sim]\nintegrator = \"{integrator}\"\nduration_s = 2.5\nsettle_s = 0.5\n"
        );
        let sine = scenario(dir.path(), &sim);
        let rec = scenario(
            dir.path(),
            &format!(
                "{sim}[gait]\nkind = \"recorded\"\nfile = \"sine.csv\"\nrepeat = true\nperiod_s = 2.0\nharmonics = 3\n"
            ),
        );
        let f = &rec.model.gait.recorded.unwrap().fourier;
        // The interpolant's own error against the sine, over a period.
        let mut err: f64 = 0.0;
        for i in 0..200 {
            let t = 0.01 * i as f64;
            let g = &sine.model.gait;
            for j in 1..links {
                let want = g.amplitude * (g.omega * t + (j - 1) as f64 * g.phase).sin();
                err = err.max((f.target(j, t).0 - want).abs());
            }
        }
        assert!(err < 1e-12, "interpolant error {err}");
        let (a, b) = (
            simulate(&sine.model, &sine.sim),
            simulate(&rec.model, &rec.sim),
        );
        assert!(a.status.is_ok() && b.status.is_ok());
        // The interpolant is exact to rounding; what remains is the adaptive
        // integrator choosing other steps, so the bound is 1e-5, about 50×
        // its rtol (2e-7); speeds relative to at least 1e-3 mm/s, as in
        // tests/accuracy.rs (the module's slip_rms is ~1e-5 mm/s).
        let names = pamsnake::metrics::METRICS.map(|m| m.name);
        for (name, (x, y)) in names
            .iter()
            .zip(a.metrics.values().into_iter().zip(b.metrics.values()))
        {
            // Undefined in both (a PD design's air metrics) agrees.
            let rel = if x.is_nan() && y.is_nan() {
                0.0
            } else {
                let unit = pamsnake::metrics::metric(name).map(|m| m.unit);
                let floor = if unit == Some("mm/s") { 1e-6 } else { 1e-12 };
                (x - y).abs() / x.abs().max(floor)
            };
            assert!(
                rel < 1e-5,
                "N={links} {integrator} {name}: sine {x} vs recorded {y} ({rel:.2e})"
            );
        }
    }
}

#[test]
fn a_messy_tracking_file_loads_and_its_gap_is_reported() {
    let dir = tempfile::tempdir().unwrap();
    let mut text = String::from("Time;Angle 1;Label\ns;deg;\n");
    for i in 0..30 {
        let t = i as f64 * 0.1;
        let cell = if i == 7 {
            String::new()
        } else {
            format!("{:.4}", 15.0 * (std::f64::consts::PI * t).sin()).replace('.', ",")
        };
        text.push_str(&format!(
            "{};{cell};x\n",
            format!("{t:.1}").replace('.', ",")
        ));
    }
    write(dir.path(), "k.csv", &text);
    let toml = write(
        dir.path(),
        "s.toml",
        "[gait]\nkind = \"recorded\"\nfile = \"k.csv\"\ncolumns = { t_s = \"Time\", phi1_deg = \"Angle 1\" }\n",
    );
    let loaded = Scenario::load(Some(Path::new(&toml)), &[]).unwrap();
    let w = loaded.warnings.join("\n");
    assert!(
        w.contains("1 blank cell(s)") && w.contains("line(s) 10"),
        "{w}"
    );
    let rec = loaded.scenario.model.gait.recorded.unwrap();
    // Line 10 lies midway between its neighbours in time: their mean.
    assert!((rec.phi[0][7] - (rec.phi[0][6] + rec.phi[0][8]) / 2.0).abs() < 1e-12);
    // The scenario's TOML reproduces it.
    let again = write(dir.path(), "again.toml", &loaded.scenario.to_toml());
    let back = Scenario::load(Some(Path::new(&again)), &[]).unwrap();
    assert_eq!(back.scenario.model.gait.recorded, Some(rec));
}

#[test]
fn every_bad_file_is_refused_with_exit_2_and_where() {
    let dir = tempfile::tempdir().unwrap();
    let cases: [(&str, &str, &str); 6] = [
        (
            "t_s,phi2_deg\n0,1\n1,2\n2,3\n3,4\n",
            "",
            "no column \"phi1_deg\"",
        ),
        (
            "t_s,phi1_deg\n0,1\n1,x\n2,3\n3,4\n",
            "",
            ":3: column \"phi1_deg\": \"x\" is not a number",
        ),
        (
            "t_s,phi1_deg\n0,1\n1,2\n2,3\n",
            "",
            "3 sample(s): a record needs at least 4",
        ),
        (
            "t_s,phi1_deg\n0,1\n1,2\n0.5,3\n3,4\n",
            "",
            ":4: the time column \"t_s\" goes backwards",
        ),
        (
            "t_s,phi1_deg\n0,1\n1,2\n1,3\n3,4\n",
            "",
            ":4: the time column \"t_s\" repeats",
        ),
        (
            "t_s,phi1_deg\n0,1\n1,2\n2,3\n3,4\n",
            "harmonics = 0\n",
            "`gait.harmonics` must be",
        ),
    ];
    for (i, (csv, extra, want)) in cases.iter().enumerate() {
        write(dir.path(), "bad.csv", csv);
        let toml = write(
            dir.path(),
            &format!("bad{i}.toml"),
            &format!("[gait]\nkind = \"recorded\"\nfile = \"bad.csv\"\n{extra}"),
        );
        let o = pamsnake(&["simulate", &toml]);
        assert_eq!(o.status.code(), Some(2), "case {i}: {}", stderr(&o));
        assert!(stderr(&o).contains(want), "case {i}: {}", stderr(&o));
        assert!(!stderr(&o).contains("panicked"), "case {i}");
    }
    let o = pamsnake(&["simulate", &toml_missing(dir.path())]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("the columns are \"t_s\", \"phi2_deg\""),
        "{}",
        stderr(&o)
    );
}

fn toml_missing(dir: &Path) -> String {
    write(dir, "bad.csv", "t_s,phi2_deg\n0,1\n1,2\n2,3\n3,4\n");
    write(
        dir,
        "m.toml",
        "[gait]\nkind = \"recorded\"\nfile = \"bad.csv\"\n",
    )
}

mod common;

/// The GPU kernel against the f64 reference on recorded gaits: looped
/// samples of the sine (N = 2, 4) and an unlooped record of another shape
/// (N = 3), with the tolerances `pamsnake check` uses.
#[test]
fn the_gpu_kernel_follows_a_recorded_gait_as_the_reference_does() {
    use pamsnake::backends::check::compare;
    use pamsnake::backends::cpu::{CpuEvaluator, Isa};
    use pamsnake::backends::{Evaluator, Precision};
    let Some(mut gpu) = common::gpu_or_skip(Precision::F64, "recorded gait on the GPU") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let mut batch = Vec::new();
    for links in [2, 4] {
        write(
            dir.path(),
            &format!("sine{links}.csv"),
            &sine_csv(links, 40),
        );
        batch.push(scenario(
            dir.path(),
            &format!("[robot]\nlinks = {links}\n[sim]\nduration_s = 0.4\nsettle_s = 0.1\n[gait]\nkind = \"recorded\"\nfile = \"sine{links}.csv\"\nrepeat = true\nperiod_s = 2.0\nharmonics = 3\n"),
        ));
    }
    let mut text = String::from("t_s,phi1_deg,phi2_deg\n");
    for i in 0..30 {
        let t = i as f64 * 0.02;
        text.push_str(&format!(
            "{t},{},{}\n",
            20.0 * t - 5.0,
            10.0 * (9.0 * t).sin()
        ));
    }
    write(dir.path(), "ramp.csv", &text);
    batch.push(scenario(
        dir.path(),
        "[robot]\nlinks = 3\n[sim]\nduration_s = 0.8\nsettle_s = 0.1\n[gait]\nkind = \"recorded\"\nfile = \"ramp.csv\"\nharmonics = 10\n",
    ));
    let reference = CpuEvaluator::new(None, Isa::Scalar)
        .evaluate(&batch, &mut |_| {})
        .unwrap();
    let out = gpu.evaluate(&batch, &mut |_| {}).unwrap();
    assert!(reference.iter().all(|o| o.status.is_ok()), "{reference:?}");
    let a = compare(&out, &reference);
    eprintln!("{a:#?}");
    let failures = a.failures(Precision::F64);
    assert!(failures.is_empty(), "{failures:#?}");
}

#[test]
fn loading_the_same_record_again_shares_it_instead_of_leaking_a_copy() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "sine.csv", &sine_csv(4, 40));
    let body = "[robot]\nlinks = 4\n[gait]\nkind = \"recorded\"\nfile = \"sine.csv\"\nrepeat = true\nperiod_s = 2.0\n";
    let a = scenario(dir.path(), body).model.gait.recorded.unwrap();
    let b = scenario(dir.path(), body).model.gait.recorded.unwrap();
    assert!(
        std::ptr::eq(a, b),
        "the same record loaded twice is one gait"
    );
    // Different settings of the same file are a different gait.
    let c = scenario(
        dir.path(),
        &body.replace("period_s = 2.0", "period_s = 2.0\nharmonics = 3"),
    )
    .model
    .gait
    .recorded
    .unwrap();
    assert!(!std::ptr::eq(a, c) && c.fourier.harmonics == 3);
}
