//! `pamsnake simulate` end to end: outputs, and every kind of bad input
//! answered with a clear message and exit code 2.

use std::path::Path;
use std::process::{Command, Output};

fn pamsnake(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pamsnake"))
        .args(args)
        .output()
        .expect("run pamsnake")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

const SHORT: [&str; 4] = ["--set", "sim.duration_s=0.5", "--set", "sim.settle_s=0.1"];

fn with_short<'a>(args: &[&'a str]) -> Vec<&'a str> {
    let mut v = args.to_vec();
    v.extend(SHORT);
    v
}

#[test]
fn json_has_exactly_the_documented_keys() {
    let o = pamsnake(&with_short(&[
        "simulate",
        "sweeps/paper-module.toml",
        "--json",
    ]));
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let mut keys: Vec<&str> = v.as_object().unwrap().keys().map(String::as_str).collect();
    keys.sort();
    let mut expected = vec![
        "status",
        "failed_at_s",
        "integrator",
        "steps",
        "rejected_steps",
        "rhs_evaluations",
        "mean_vt_mm_s",
        "peak_vt_mm_s",
        "net_speed_mm_s",
        "slip_rms_mm_s",
        "work_j",
        "cost_of_transport",
        "max_tension_n",
        "max_contraction",
        "saturated_fraction",
        "max_joint_deg",
        "air_nl",
        "exergy_j",
        "exergy_cost_of_transport",
        "max_pressure_kpa",
    ];
    expected.sort();
    assert_eq!(keys, expected);
    assert_eq!(v["status"], "ok");
    assert!(v["failed_at_s"].is_null());
    assert!(v["mean_vt_mm_s"].as_f64().unwrap().is_finite());
    // The default integrator and what it cost.
    assert_eq!(v["integrator"], "stiff");
    let (steps, rejected, rhs) = (
        v["steps"].as_u64().unwrap(),
        v["rejected_steps"].as_u64().unwrap(),
        v["rhs_evaluations"].as_u64().unwrap(),
    );
    // Steps are set by the tolerance, not by the 1 ms samples (fewer than
    // the 500 of 0.5 s); each sample after the settling time's 0.1 s has
    // its probe, a right-hand side of its own.
    assert!(steps > 0 && steps < 500, "steps {steps}");
    assert!(
        rhs > steps + rejected + 400,
        "rhs {rhs}, steps {steps}, rejected {rejected}"
    );
}

#[test]
fn trajectory_and_plot_are_written() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("traj.csv");
    let png = dir.path().join("fig.png");
    let o = pamsnake(&with_short(&[
        "simulate",
        "--set",
        "robot.links=3",
        "--trajectory",
        csv.to_str().unwrap(),
        "--every",
        "50",
        "--plot",
        png.to_str().unwrap(),
    ]));
    assert!(o.status.success(), "{}", stderr(&o));
    let mut reader = csv::Reader::from_path(&csv).unwrap();
    let header: Vec<String> = reader.headers().unwrap().iter().map(String::from).collect();
    assert_eq!(
        header.len(),
        pamsnake::report::trajectory::header(&pamsnake::model::Model::with_links(3)).len()
    );
    for col in [
        "t_s",
        "phi2_deg",
        "phi2_dot_deg_s",
        "phi2_des_deg",
        "tau2_nm",
        "state2L",
        "p3y1R_mm",
        "vt_mm_s",
    ] {
        assert!(header.iter().any(|h| h == col), "missing column {col}");
    }
    let rows: Vec<csv::StringRecord> = reader.records().map(Result::unwrap).collect();
    let first: f64 = rows[0][0].parse().unwrap();
    assert_eq!(first, 0.0);
    let last: f64 = rows.last().unwrap()[0].parse().unwrap();
    assert!((last - 0.5).abs() < 1e-12, "last row at t = {last}");
    let states: std::collections::HashSet<&str> = rows
        .iter()
        .map(|r| &r[header.iter().position(|h| h == "state1L").unwrap()])
        .collect();
    assert!(states
        .iter()
        .all(|s| ["slack", "passive", "active", "limit"].contains(s)));
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
}

fn expect_bad(args: &[&str], needles: &[&str]) {
    let o = pamsnake(args);
    assert_eq!(o.status.code(), Some(2), "args {args:?}: {}", stderr(&o));
    let e = stderr(&o);
    for n in needles {
        assert!(e.contains(n), "args {args:?}: message {e:?} lacks {n:?}");
    }
    assert!(!e.contains("panicked"), "{e}");
}

fn file(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.to_str().unwrap().to_string()
}

#[test]
fn config_errors_name_the_problem_and_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let f = file(d, "key.toml", "[robot]\nlinks = 2\nh1 = 100.0\n");
    expect_bad(
        &["simulate", &f],
        &["key.toml:3", "unknown key `h1`", "did you mean `h1_mm`"],
    );
    let f = file(
        d,
        "section.toml",
        "[ground]\nmu_n = 0.4\n\n[robto]\nlinks = 2\n",
    );
    expect_bad(
        &["simulate", &f],
        &[
            "section.toml:4",
            "unknown section [robto]",
            "did you mean [robot]",
        ],
    );
    let f = file(d, "type.toml", "[robot]\nlinks = \"two\"\n");
    expect_bad(
        &["simulate", &f],
        &["type.toml:2", "robot.links", "whole number"],
    );
    let f = file(d, "nan.toml", "[robot]\nh1_mm = nan\n");
    expect_bad(&["simulate", &f], &["nan.toml:2", "finite"]);
    let f = file(d, "inf.toml", "[ground]\nmu_n = inf\n");
    expect_bad(&["simulate", &f], &["inf.toml:2", "finite"]);
    let f = file(d, "links.toml", "[robot]\nlinks = 1\n");
    expect_bad(&["simulate", &f], &["links.toml:2", "at least 2"]);
    let f = file(d, "neg.toml", "[robot]\nm_kg = -0.1\n");
    expect_bad(&["simulate", &f], &["neg.toml:2", "m_kg", "positive"]);
    let f = file(d, "zero.toml", "[robot]\nw_mm = 0\n");
    expect_bad(&["simulate", &f], &["zero.toml:2", "w_mm", "positive"]);
    let f = file(d, "h2.toml", "[robot]\nh1_mm = 80.0\nh2_mm = 45.0\n");
    expect_bad(&["simulate", &f], &["h2.toml:3", "h2 ≤ h1/2"]);
    let f = file(d, "syntax.toml", "[robot]\nlinks = = 2\n");
    expect_bad(&["simulate", &f], &["syntax.toml:2", "not valid TOML"]);
    expect_bad(
        &["simulate", "/nonexistent/scenario.toml"],
        &["/nonexistent/scenario.toml", "cannot read"],
    );
    expect_bad(
        &["simulate", "--set", "robot.links"],
        &["expected section.key=value"],
    );
    expect_bad(
        &["simulate", "--set", "robot.lnks=3"],
        &["unknown key `lnks`", "did you mean `links`"],
    );
    expect_bad(
        &["simulate", "--set", "sim.dt_s=fast"],
        &["sim.dt_s", "a number or \"auto\""],
    );
    expect_bad(
        &["simulate", "--set", "sim.settle_s=20"],
        &["settle_s", "shorter"],
    );
    expect_bad(
        &["simulate", "--set", "sim.integrator=euler"],
        &["sim.integrator", "\"stiff\"", "\"rk4\""],
    );
    expect_bad(
        &["simulate", "--set", "sim.rtol=2"],
        &["sim.rtol", "(0, 1)"],
    );
    expect_bad(
        &["simulate", "--set", "sim.atol=0"],
        &["sim.atol", "(0, 1)"],
    );
    expect_bad(
        &["simulate", "--set", "sim.max_steps=0"],
        &["sim.max_steps", "at least 1"],
    );
    expect_bad(
        &["simulate", "--set", "sim.sample_s=0.003"],
        &["sim.sample_s", "whole numbers of samples"],
    );
    expect_bad(
        &[
            "simulate",
            "--set",
            "sim.sample_s=0.5",
            "--set",
            "sim.duration_s=2",
            "--set",
            "sim.settle_s=1.5",
        ],
        &["sim.sample_s", "fewer than 3 samples"],
    );
    expect_bad(
        &["simulate", "--trajectory", "/nonexistent/dir/t.csv"],
        &["cannot write /nonexistent/dir/t.csv"],
    );
    expect_bad(
        &[
            "simulate",
            "--plot",
            "/nonexistent/dir/p.png",
            "--set",
            "sim.duration_s=0.05",
            "--set",
            "sim.settle_s=0.01",
        ],
        &["/nonexistent/dir/p.png"],
    );
}

#[test]
fn a_plot_that_is_not_a_png_is_refused_before_anything_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let svg = dir.path().join("q.svg");
    std::fs::write(&svg, "an earlier figure").unwrap();
    for target in [
        svg.clone(),
        dir.path().join("p.txt"),
        dir.path().join("noext"),
    ] {
        let o = pamsnake(&with_short(&[
            "simulate",
            "--plot",
            target.to_str().unwrap(),
        ]));
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        assert!(stderr(&o).contains("name a .png file"), "{}", stderr(&o));
    }
    assert_eq!(std::fs::read_to_string(&svg).unwrap(), "an earlier figure");
    assert!(!dir.path().join("p.txt").exists() && !dir.path().join("noext").exists());
}

#[test]
fn a_broken_equality_is_simulated_with_a_warning() {
    let o = pamsnake(&with_short(&[
        "simulate",
        "--set",
        "robot.ls0_mm=10",
        "--json",
    ]));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("2·h2 − lm0 − ls0"), "{}", stderr(&o));
}

/// RK4 at the old ε = 1 mm/s (where dt = 1e-4 s gives dt·λ ≈ 4 at N = 4).
const RK4: [&str; 4] = ["--set", "sim.integrator=rk4", "--set", "ground.eps_mm_s=1"];

#[test]
fn a_coarse_fixed_step_is_warned_about() {
    let o = pamsnake(&with_short(&[
        "simulate",
        RK4[0],
        RK4[1],
        RK4[2],
        RK4[3],
        "--set",
        "robot.links=4",
        "--set",
        "sim.dt_s=1e-4",
        "--json",
    ]));
    assert!(o.status.success());
    assert!(stderr(&o).contains("not to be trusted"), "{}", stderr(&o));
}

#[test]
fn a_diverging_design_is_a_result_not_a_failure() {
    // A step far beyond RK4's stability limit blows up.
    let o = pamsnake(&[
        "simulate",
        RK4[0],
        RK4[1],
        RK4[2],
        RK4[3],
        "--set",
        "sim.dt_s=0.05",
        "--set",
        "sim.duration_s=2",
        "--set",
        "sim.settle_s=1",
        "--json",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["status"], "diverged");
    assert_eq!(v["integrator"], "rk4");
    assert!(v["failed_at_s"].as_f64().unwrap() > 0.0);
    assert!(v["mean_vt_mm_s"].is_null());
}

#[test]
fn a_design_out_of_steps_is_a_result_not_a_failure() {
    // The stiff integrator stops at sim.max_steps attempts: 1 s needs
    // at least 1000 (one per 1 ms sample).
    let o = pamsnake(&[
        "simulate",
        "--set",
        "sim.max_steps=50",
        "--set",
        "sim.duration_s=1",
        "--set",
        "sim.settle_s=0.5",
        "--json",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(!stderr(&o).contains("panicked"), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["status"], "step_limit");
    assert_eq!(v["integrator"], "stiff");
    let at = v["failed_at_s"].as_f64().unwrap();
    assert!(at > 0.0 && at < 0.5, "stopped at {at} s");
    assert!(v["steps"].as_u64().unwrap() + v["rejected_steps"].as_u64().unwrap() <= 50);
    assert!(v["mean_vt_mm_s"].is_null());
}

#[test]
fn converge_reports_every_metric_under_tightened_settings() {
    // N = 4 over 4 s: every metric moves by less than 1e-3 under rtol/100,
    // sample_s/2 and ε/10 (measured ≤ 1.8e-4, mean_vt). (The module's
    // slip_rms is ~1e-5 mm/s in stick and scales with ε, so it is flagged
    // there against the 1e-3 mm/s floor.)
    let o = pamsnake(&[
        "simulate",
        "--converge",
        "--json",
        "--set",
        "robot.links=4",
        "--set",
        "sim.duration_s=4",
        "--set",
        "sim.settle_s=1",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let rows = v.as_array().unwrap();
    let names: Vec<&str> = rows.iter().map(|r| r["metric"].as_str().unwrap()).collect();
    let expected = pamsnake::metrics::names();
    assert_eq!(names, expected);
    for r in rows {
        let change = r["relative_change"].as_f64().unwrap();
        assert!(change < 1e-3, "{r}");
        assert_eq!(r["flagged"], false, "{r}");
        // A PD design has no air, exergy or pressure: null, not a number.
        let air_only = ["air", "exergy", "exergy_cost_of_transport", "max_pressure"];
        if air_only.contains(&r["metric"].as_str().unwrap()) {
            assert!(r["value"].is_null(), "{r}");
        } else {
            assert!(r["value"].as_f64().unwrap().is_finite(), "{r}");
        }
    }
    assert!(!stderr(&o).contains("NOT CONVERGED"));
    // --converge is the f64 reference alone.
    expect_bad(
        &["simulate", "--converge", "--plot", "/tmp/never.png"],
        &["--converge runs the f64 reference alone"],
    );
}
