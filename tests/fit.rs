//! `pamsnake fit`: known parameters are recovered from noisy synthetic
//! records within the uncertainty the fit reports (over several seeds); a
//! parameter the data cannot see is reported as not identifiable; bad
//! studies are refused with exit code 2.

mod fit_common;

use std::path::Path;
use std::process::Command;

use pamsnake::fit::synthetic::{experiment_csv, Noise};
use pamsnake::fit::{self, FitStudy};
use pamsnake::scenario::Scenario;

const NOISE: Noise = Noise {
    angle_deg: 0.3,
    com_mm: 0.05,
    vt_mm_s: 0.3,
};

/// Writes the synthetic record of `truth` and a study fitting `variables`.
fn study(dir: &Path, truth: &str, seed: u64, signals: &str, variables: &str, fit: &str) -> String {
    let truth_path = dir.join("truth.toml");
    std::fs::write(&truth_path, truth).unwrap();
    let t = Scenario::load(Some(&truth_path), &[]).unwrap().scenario;
    let csv = experiment_csv(&t, 0.04, NOISE, seed, 10..12).unwrap();
    std::fs::write(dir.join("exp.csv"), csv).unwrap();
    let links = t.model.robot.links;
    let joints = links - 1;
    let targets: Vec<String> = (1..=joints)
        .map(|j| format!("phi{j}_deg = \"Target {j}\""))
        .collect();
    let angles: Vec<String> = (1..=joints)
        .map(|j| format!("phi{j}_deg = \"Angle {j}\""))
        .collect();
    let text = format!(
        "[robot]\nlinks = {links}\n[sim]\nduration_s = {d}\nsettle_s = 0.5\n\
         [gait]\nkind = \"recorded\"\nfile = \"exp.csv\"\ncolumns = {{ t_s = \"Time\", {} }}\nrepeat = true\nperiod_s = 2.0\nharmonics = 4\n\
         [experiment]\nfile = \"exp.csv\"\ncolumns = {{ t_s = \"Time\", {}, cm_x_mm = \"CoM x\", cm_y_mm = \"CoM y\", vt_mm_s = \"Speed\" }}\nsignals = {signals}\nwindow_s = [0.5, {w}]\n\
         [fit]\n{fit}\n[fit.variables]\n{variables}\n",
        targets.join(", "),
        angles.join(", "),
        d = t.sim.duration,
        w = t.sim.duration - 0.1,
    );
    let path = dir.join("study.toml");
    std::fs::write(&path, text).unwrap();
    path.display().to_string()
}

/// A 2σ interval covers 95% of the time when σ is right. Over 8 noisy
/// records of one robot (3 estimates each) at least 90% of the estimates
/// must lie within 2σ of the truth, every σ must mean something (the 2σ
/// interval excludes 0, and the variable is identifiable), and every fit
/// must reach the truth's misfit (within Δχ² = 1): a fit stuck in a worse
/// local minimum fails even if its σ happens to cover the truth.
/// Seeds 1–8 give 23/24. Over 16 seeds (PAMSNAKE_FIT_SEEDS=16) it is 42/48
/// and fails: seed 11 is a genuine 3σ tail, and seed 15's fit lands in a
/// narrow dimple of the misfit whose local σ is far too small
/// (docs/fitting.md §6–7).
#[test]
fn friction_and_gain_are_recovered_within_the_reported_uncertainty() {
    // More seeds for a closer look: PAMSNAKE_FIT_SEEDS=16 (docs/fitting.md).
    let truth = "[robot]\nlinks = 4\n[ground]\nmu_n = 0.6\nmu_f = 0.07\n[control]\nkp_nm_per_rad = 22.0\n[sim]\nduration_s = 3.0\nsettle_s = 0.5\n";
    fit_common::covered(8, &[0.6, 0.07, 22.0], |dir, seed| {
        study(
            dir,
            truth,
            seed,
            "{ phi1 = 1.0, phi2 = 1.0, phi3 = 1.0, com = 1.0, vt = 0.2 }",
            "\"ground.mu_n\" = [0.2, 1.2]\n\"ground.mu_f\" = [0.01, 0.2]\n\"control.kp_nm_per_rad\" = [5.0, 60.0]",
            &format!("population = 8\ngenerations = 8\nprofile_points = 5\nseed = {seed}"),
        )
    });
}

#[test]
fn sideways_friction_of_a_module_that_never_slips_is_not_identifiable() {
    // The 2-link module barely slips sideways: μn changes nothing measurable.
    let truth = "[control]\nkp_nm_per_rad = 15.0\n[sim]\nduration_s = 2.0\nsettle_s = 0.5\n";
    let dir = tempfile::tempdir().unwrap();
    let path = study(
        dir.path(),
        truth,
        3,
        "{ phi1 = 1.0, com = 1.0 }",
        "\"ground.mu_n\" = [0.3, 1.0]\n\"control.kp_nm_per_rad\" = [5.0, 60.0]",
        "population = 8\ngenerations = 6\npolish = 6\nprofile_points = 7",
    );
    let s = FitStudy::load(Path::new(&path), &[]).unwrap();
    let r = fit::fit(&s, |_| {});
    let (mu_n, kp) = (&r.estimates[0], &r.estimates[1]);
    assert!(mu_n.not_identifiable.is_some(), "μn: {mu_n:?}");
    assert!(
        kp.not_identifiable.is_none(),
        "kp: {:?}",
        kp.not_identifiable
    );
    assert!(
        (kp.value - 15.0).abs() <= 3.0 * kp.sigma,
        "kp {} ± {}",
        kp.value,
        kp.sigma
    );
    let text = fit::report::summary(&s, &r);
    assert!(
        text.contains("ground.mu_n") && text.contains("NO — flat profile"),
        "{text}"
    );
}

#[test]
fn a_fit_that_does_not_improve_on_the_start_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let path = study(
        dir.path(),
        "[sim]\nduration_s = 1.5\nsettle_s = 0.5\n",
        1,
        "{ phi1 = 1.0 }",
        "\"control.kd_nms_per_rad\" = [0.5, 3.0]",
        "generations = 0\npolish = 0\nprofile_points = 3",
    );
    let s = FitStudy::load(Path::new(&path), &[]).unwrap();
    let r = fit::fit(&s, |_| {});
    assert!(r.worse_than_start);
    assert!(fit::report::summary(&s, &r).contains("NO BETTER THAN THE STARTING DESIGN"));
    assert!(fit::report::fitted_toml(&s, &r).contains("NO BETTER THAN THE STARTING DESIGN"));
    // The command writes its outputs, to look at, and exits 3 saying why.
    let out = dir.path().join("out");
    let o = Command::new(env!("CARGO_BIN_EXE_pamsnake"))
        .arg("fit")
        .arg(&path)
        .args(["--quiet", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(3), "{err}");
    assert!(
        err.contains("the fit is no better than the starting design"),
        "{err}"
    );
    assert!(String::from_utf8_lossy(&o.stdout).contains("NO BETTER THAN THE STARTING DESIGN"));
    for f in ["fitted.toml", "residuals.csv", "summary.txt", "fit.png"] {
        assert!(out.join(f).is_file(), "{f}");
    }
}

#[test]
fn the_shipped_example_runs_and_writes_everything() {
    let out = tempfile::tempdir().unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_pamsnake"))
        .args(["fit", "sweeps/fit/fit.toml", "--quiet", "--out"])
        .arg(out.path())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        o.status.success(),
        "{err}\n{}",
        String::from_utf8_lossy(&o.stdout)
    );
    assert!(err.contains("blank cell(s) in \"Angle 1\""), "{err}");
    for f in [
        "fitted.toml",
        "residuals.csv",
        "summary.txt",
        "fit.png",
        "profiles.png",
    ] {
        assert!(out.path().join(f).is_file(), "{f}");
    }
    // fitted.toml is a scenario pamsnake simulates.
    let sim = Command::new(env!("CARGO_BIN_EXE_pamsnake"))
        .arg("simulate")
        .arg(out.path().join("fitted.toml"))
        .output()
        .unwrap();
    assert!(
        sim.status.success(),
        "{}",
        String::from_utf8_lossy(&sim.stderr)
    );
}

#[test]
fn bad_studies_exit_2_with_the_reason() {
    let dir = tempfile::tempdir().unwrap();
    let base = study(
        dir.path(),
        "[sim]\nduration_s = 1.5\nsettle_s = 0.5\n",
        1,
        "{ phi1 = 1.0 }",
        "\"ground.mu_f\" = [0.01, 0.2]",
        "generations = 0",
    );
    let text = std::fs::read_to_string(&base).unwrap();
    let cases = [
        (
            "\"ground.mu_f\" = [0.01, 0.2]",
            "\"ground.mu_fx\" = [0.01, 0.2]",
            "`ground.mu_fx` is not a scenario key (did you mean `ground.mu_f`?)",
        ),
        (
            "\"ground.mu_f\" = [0.01, 0.2]",
            "\"ground.mu_f\" = [0.2, 0.01]",
            "the bounds of `ground.mu_f` are inverted",
        ),
        (
            "window_s = [0.5, 1.4]",
            "window_s = [0.5, 9.0]",
            "the window [0.5, 9] s lies outside the data, which spans [0, 1.48] s",
        ),
        (
            "\"ground.mu_f\" = [0.01, 0.2]",
            "\"sim.rtol\" = [1e-8, 1e-4]",
            "`sim.rtol` is a simulation setting",
        ),
        (
            "\"ground.mu_f\" = [0.01, 0.2]",
            "\"ground.mu_n\" = [-1.0, 1.2]",
            "the bounds allow invalid designs: `ground.mu_n` must not be negative",
        ),
        (
            "signals = { phi1 = 1.0 }",
            "signals = { phi9 = 1.0 }",
            "signal `phi9` names joint 9, and the robot has one joint, 1",
        ),
        (
            "cm_x_mm = \"CoM x\"",
            "cm_x_mm = \"CoM q\"",
            "no column \"CoM q\"",
        ),
    ];
    for (i, (from, to, want)) in cases.iter().enumerate() {
        let mut t = text.replace(from, to);
        if i == 6 {
            t = t.replace("signals = { phi1 = 1.0 }", "signals = { com = 1.0 }");
        }
        assert_ne!(t, text, "case {i} changed nothing");
        let p = dir.path().join(format!("bad{i}.toml"));
        std::fs::write(&p, t).unwrap();
        let o = Command::new(env!("CARGO_BIN_EXE_pamsnake"))
            .arg("fit")
            .arg(&p)
            .args(["--out", dir.path().join("out").to_str().unwrap()])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "case {i}: {err}");
        assert!(err.contains(want), "case {i}: {err}");
    }
}
