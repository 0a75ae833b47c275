//! The backend commands end to end: `devices`, `check`, `bench`, and what
//! happens when the GPU asked for is not there.

mod common;

use std::process::{Command, Output};

fn pamsnake(args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_pamsnake"));
    c.args(args);
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().expect("run pamsnake")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

#[test]
fn a_missing_gpu_is_a_clear_error_and_auto_falls_back() {
    let none = [("PAMSNAKE_ADAPTER", "no-such-adapter")];
    let short = [
        "--set",
        "sim.duration_s=0.2",
        "--set",
        "sim.settle_s=0.05",
        "--json",
    ];
    let mut args = vec!["simulate", "--backend", "gpu"];
    args.extend(short);
    let o = pamsnake(&args, &none);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        text(&o.stderr).contains("no usable GPU adapter"),
        "{}",
        text(&o.stderr)
    );
    let mut args = vec!["simulate", "--backend", "auto"];
    args.extend(short);
    let o = pamsnake(&args, &none);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(
        text(&o.stderr).contains("using cpu f64 on"),
        "{}",
        text(&o.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["status"], "ok");
    // f32 on the CPU is refused, not silently changed.
    let o = pamsnake(&["check", "--backend", "cpu", "--precision", "f32"], &[]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o.stderr).contains("no f32 mode"),
        "{}",
        text(&o.stderr)
    );
}

#[test]
fn check_passes_on_the_cpu_and_on_the_gpu() {
    let o = pamsnake(
        &[
            "check",
            "--backend",
            "cpu",
            "--designs",
            "12",
            "--duration-s",
            "0.1",
        ],
        &[],
    );
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(text(&o.stdout).contains("PASS"));
    if common::gpu_or_skip(pamsnake::backends::Precision::F64, "check on gpu").is_none() {
        return;
    }
    for p in ["f32", "f64"] {
        let o = pamsnake(
            &[
                "check",
                "--backend",
                "gpu",
                "--precision",
                p,
                "--designs",
                "24",
                "--duration-s",
                "0.1",
                "--json",
            ],
            &[],
        );
        assert!(
            o.status.success(),
            "{}\n{}",
            text(&o.stdout),
            text(&o.stderr)
        );
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(v["pass"], true);
        assert_eq!(v["agreement"]["designs"], 24);
    }
    let o = pamsnake(&["devices"], &[]);
    assert!(o.status.success());
    assert!(
        text(&o.stdout).contains("SHADER_F64"),
        "{}",
        text(&o.stdout)
    );
}

#[test]
fn bench_prints_design_steps_per_second_per_backend() {
    let o = pamsnake(
        &[
            "bench",
            "--links",
            "2,3",
            "--batch",
            "8",
            "--duration-s",
            "0.02",
            "--rk4-duration-s",
            "0.002",
            "--json",
        ],
        &[],
    );
    assert!(o.status.success(), "{}", text(&o.stderr));
    let rows: Vec<serde_json::Value> = serde_json::from_slice(&o.stdout).unwrap();
    assert!(rows.len() >= 4, "{rows:?}");
    for r in &rows {
        for k in [
            "backend",
            "precision",
            "threads",
            "links",
            "batch",
            "steps",
            "wall_s",
            "design_steps_per_s",
            "designs_per_s",
            "integrator",
        ] {
            assert!(r.get(k).is_some(), "missing {k} in {r}");
        }
        assert!(r["design_steps_per_s"].as_f64().unwrap() > 0.0);
    }
    assert!(rows
        .iter()
        .any(|r| r["backend"] == "cpu" && r["threads"] == 1));
    for integrator in ["stiff", "rk4"] {
        assert!(
            rows.iter().any(|r| r["integrator"] == integrator),
            "no {integrator} row"
        );
    }
    let o = pamsnake(&["bench", "--links", "1"], &[]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn the_f32_kernel_refuses_more_than_ten_links() {
    if common::gpu_or_skip(pamsnake::backends::Precision::F32, "f32 links").is_none() {
        return;
    }
    let run = |links: &str| {
        pamsnake(
            &[
                "simulate",
                "--backend",
                "gpu",
                "--precision",
                "f32",
                "--set",
                &format!("robot.links={links}"),
                "--set",
                "ground.eps_mm_s=0.01",
                "--set",
                "sim.duration_s=0.1",
                "--set",
                "sim.settle_s=0.05",
                "--json",
            ],
            &[],
        )
    };
    let o = run("11");
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
    assert!(
        text(&o.stderr).contains("serves at most 10 links, not 11"),
        "{}",
        text(&o.stderr)
    );
    let o = run("10");
    assert!(o.status.success(), "{}", text(&o.stderr));
}
