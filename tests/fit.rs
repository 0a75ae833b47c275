//! `pamsnake fit`: known parameters are recovered from noisy synthetic
//! records within the uncertainty the fit reports (over several seeds); a
//! parameter the data cannot see is reported as not identifiable; bad
//! studies are refused with exit code 2.

mod fit_common;

use std::path::Path;
use std::process::Command;

use pamsnake::fit::synthetic::{experiment_csv, experiment_csv_seen, Noise};
use pamsnake::fit::{self, FitStudy, Transform};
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

/// The PD coverage study's record `seed` in `dir`: a 4-link robot with
/// μn 0.6, μf 0.07, kp 22 N·m/rad, its angles, path and speed at 25 Hz,
/// fitted for the three from the defaults, with the interval
/// `PAMSNAKE_FIT_UNCERTAINTY` names (default: the fit's default, profile).
fn coverage_study(dir: &Path, seed: u64) -> String {
    let method = std::env::var("PAMSNAKE_FIT_UNCERTAINTY")
        .map(|m| format!("\nuncertainty = \"{m}\""))
        .unwrap_or_default();
    let truth = "[robot]\nlinks = 4\n[ground]\nmu_n = 0.6\nmu_f = 0.07\n[control]\nkp_nm_per_rad = 22.0\n[sim]\nduration_s = 3.0\nsettle_s = 0.5\n";
    study(
        dir,
        truth,
        seed,
        "{ phi1 = 1.0, phi2 = 1.0, phi3 = 1.0, com = 1.0, vt = 0.2 }",
        "\"ground.mu_n\" = [0.2, 1.2]\n\"ground.mu_f\" = [0.01, 0.2]\n\"control.kp_nm_per_rad\" = [5.0, 60.0]",
        &format!("population = 8\ngenerations = 8\nprofile_points = 5\nseed = {seed}{method}"),
    )
}

/// A 95% interval holds the truth 95% of the time when it is right. Over 8
/// noisy records of one robot (3 estimates each) at least 90% of the
/// reported (profile) intervals must hold the truth, every interval must
/// mean something (it excludes 0, and the variable is identifiable), and
/// every fit must reach the truth's misfit (within Δχ² = 1): a fit stuck in
/// a worse local minimum fails even if its interval happens to cover the
/// truth. docs/fitting.md §6 has the counts.
#[test]
fn friction_and_gain_are_recovered_within_the_reported_uncertainty() {
    // More seeds for a closer look: PAMSNAKE_FIT_SEEDS=16 (docs/fitting.md).
    fit_common::covered(8, &[0.6, 0.07, 22.0], coverage_study);
}

/// The same over 32 records: the measure of calibration (slow: about
/// 15 minutes on 2 cores; `cargo test --release --test fit -- --ignored`).
#[test]
#[ignore = "slow: 32 fits with profiles, ~15 min on 2 cores"]
fn the_reported_intervals_cover_over_32_records() {
    fit_common::covered(32, &[0.6, 0.07, 22.0], coverage_study);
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
        "fit.json",
        "residuals.csv",
        "summary.txt",
        "fit.png",
        "profiles.png",
        "report.html",
        "fitted-design.gif",
    ] {
        assert!(out.path().join(f).is_file(), "{f}");
    }
    // The page embeds the summary, the fitted design's animation and the figures.
    let page = std::fs::read_to_string(out.path().join("report.html")).unwrap();
    assert!(page.contains("fitted-design.gif (below) is fitted.toml simulated."));
    assert_eq!(
        page.matches("src=\"data:image/").count(),
        3,
        "gif, fit.png, profiles.png"
    );
    // fit.json says what the summary says, for programs.
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.path().join("fit.json")).unwrap())
            .unwrap();
    assert_eq!(json["command"][1], "fit");
    assert_eq!(json["uncertainty"], "profile");
    let vars = json["variables"].as_array().unwrap();
    assert_eq!(vars.len(), 4);
    for v in vars {
        let (lo, hi) = (
            v["interval"]["two_sigma"][0].as_f64(),
            v["interval"]["two_sigma"][1].as_f64(),
        );
        let x = v["estimate"].as_f64().unwrap();
        assert!(lo.unwrap() <= x && x <= hi.unwrap(), "{v}");
        assert!(v["intervals"]["linear"].is_object(), "{v}");
        assert_eq!(
            v["identifiable"].as_bool(),
            Some(v["reason"].is_null()),
            "{v}"
        );
    }
    // μb is seen only as a lower limit (docs/fitting.md §5).
    assert_eq!(vars[2]["name"], "ground.mu_b");
    assert_eq!(vars[2]["identifiable"], false, "{}", vars[2]);
    assert_eq!(json["trials"][0]["transform"]["frame"], "rigid");
    assert_eq!(json["trials"][0]["signals"].as_array().unwrap().len(), 5);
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
        // A mapping in another unit than the study reads names the key to write.
        (
            "[experiment]\n",
            "[experiment]\ntime_unit = \"ms\"\n",
            "`columns.t_s` maps a column in s, but with `time_unit = \"ms\"` this study reads `t_ms`: write `t_ms = \"Time\"`, or set `time_unit = \"s\"`",
        ),
        (
            "[experiment]\n",
            "[experiment]\nlength_unit = \"px\"\npx_per_mm = 3.5\n",
            "`columns.cm_x_mm` maps a column in mm, but with `length_unit = \"px\"` this study reads `cm_x_px`",
        ),
        (
            "cm_x_mm = \"CoM x\"",
            "cm_xx_mm = \"CoM x\"",
            "`columns.cm_xx_mm` names nothing this study reads",
        ),
        (
            "[experiment]\n",
            "[experiment]\npx_per_mm = 3.5\n",
            "`px_per_mm` converts a record in pixels: add `length_unit = \"px\"`",
        ),
        (
            "[experiment]\n",
            "[experiment]\nlength_unit = \"px\"\ncom_frame = \"rigid\"\n",
            "a record in pixels with no `px_per_mm` needs its scale fitted",
        ),
        (
            "[experiment]\n",
            "[experiment]\ncom_frame = \"affine\"\n",
            "`com_frame` must be one of \"shift\", \"rigid\", \"scaled\"",
        ),
        (
            "generations = 0",
            "generations = 0\nuncertainty = \"jackknife\"",
            "`fit.uncertainty` must be one of \"profile\", \"bootstrap\", \"linear\"",
        ),
        (
            "generations = 0",
            "generations = 0\nbootstrap = 3",
            "`fit.bootstrap` must be at least 8, not 3",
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

/// Fits `truth`'s record as a camera at `camera` saw it (the study's
/// `[experiment]` gets `extra` keys, its column names `length` units):
/// the frame's test below.
fn seen_fit(camera: Transform, length: &str, extra: &str) -> (FitStudy, fit::FitResult) {
    let dir = tempfile::tempdir().unwrap();
    let truth = "[robot]\nlinks = 3\n[ground]\nmu_n = 0.6\nmu_f = 0.07\n[sim]\nduration_s = 2.0\nsettle_s = 0.5\n";
    let path = study(
        dir.path(),
        truth,
        4,
        "{ phi1 = 1.0, phi2 = 1.0, com = 4.0 }",
        "\"ground.mu_n\" = [0.2, 1.2]\n\"ground.mu_f\" = [0.01, 0.2]",
        "population = 6\ngenerations = 4\nstarts = 1\nprofile_points = 3\nuncertainty = \"linear\"",
    );
    let t = Scenario::load(Some(&dir.path().join("truth.toml")), &[])
        .unwrap()
        .scenario;
    let csv = experiment_csv_seen(&t, 0.04, NOISE, 4, 10..12, camera).unwrap();
    std::fs::write(dir.path().join("exp.csv"), csv).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    let text = text
        .replace("[experiment]\n", &format!("[experiment]\n{extra}"))
        .replace("cm_x_mm", &format!("cm_x_{length}"))
        .replace("cm_y_mm", &format!("cm_y_{length}"))
        .replace("vt_mm_s", &format!("vt_{length}_s"));
    std::fs::write(&path, text).unwrap();
    let s = FitStudy::load(Path::new(&path), &[]).unwrap();
    let r = fit::fit(&s, |_| {});
    (s, r)
}

/// A tracker's record is in the camera's frame. The same noisy path seen
/// rotated by 30° and shifted by (250, 140) mm must give the aligned
/// record's estimates (within 2% of σ: the file's 4 decimals round the
/// two differently) and report the camera's transform composed with the
/// aligned record's; in pixels at a known scale, the same estimates; with `com_frame = "shift"` the moved
/// record cannot be fitted.
#[test]
fn a_record_in_the_cameras_frame_gives_the_aligned_records_estimates() {
    let camera = Transform {
        rotation: 30f64.to_radians(),
        scale: 1.0,
        shift: [250.0, 140.0],
    };
    let (_, aligned) = seen_fit(Transform::IDENTITY, "mm", "");
    let (_, moved) = seen_fit(camera, "mm", "");
    let same = |r: &fit::FitResult, within: f64, what: &str| {
        for (a, m) in aligned.estimates.iter().zip(&r.estimates) {
            assert!(
                (a.value - m.value).abs() <= within * a.sigma,
                "{what}: {} against {} (σ {})",
                m.value,
                a.value,
                a.sigma
            );
        }
    };
    same(&moved, 0.02, "rotated and shifted");
    // The reported transform is the camera's composed with the aligned
    // record's own (the fitted robot's heading and origin are not the
    // truth's exactly), to rounding.
    let (a, t) = (aligned.transforms[0].unwrap(), moved.transforms[0].unwrap());
    assert!(
        (t.rotation - a.rotation - camera.rotation).abs() < 2e-4,
        "{t:?} {a:?}"
    );
    let want = camera.apply(a.shift);
    assert!(
        (t.shift[0] - want[0]).abs() < 0.02 && (t.shift[1] - want[1]).abs() < 0.02,
        "{t:?} {want:?}"
    );
    assert_eq!(t.scale, 1.0);
    assert!(a.rotation.to_degrees().abs() < 10.0, "{a:?}");
    // Pixels, 4 per mm: given, the same estimates; unknown, the scale is fitted.
    let px = Transform {
        scale: 4.0,
        ..camera
    };
    let (_, known) = seen_fit(px, "px", "length_unit = \"px\"\npx_per_mm = 4.0\n");
    same(&known, 0.02, "pixels at a known scale");
    // Without px_per_mm the scale is fitted, and reported in px; it is
    // weakly determined by a short path (here it trades against the
    // robot's travel: docs/fitting.md §1), so only its report is checked.
    let (s, fitted) = seen_fit(px, "px", "length_unit = \"px\"\n");
    let t = fitted.transforms[0].unwrap();
    assert!(t.scale.is_finite() && t.scale > 0.0, "{t:?}");
    let text = fit::report::summary(&s, &fitted);
    assert!(text.contains("centre of mass frame (scaled)"), "{text}");
    assert!(text.contains("px (RMS)"), "{text}");
    // A shift alone cannot turn the path: its misfit stays above the
    // noise's (measured: 0.081 against 0.063 mm RMS; this 2-s path is short).
    let (_, shifted) = seen_fit(camera, "mm", "com_frame = \"shift\"\n");
    let com = |r: &fit::FitResult| r.misfit.per_signal[2];
    assert!(
        com(&shifted) > 1.2 * com(&moved),
        "{} against {}",
        com(&shifted),
        com(&moved)
    );
}

/// Writes the two-trial study of the robot `truth` (3 links, μn 0.6, μf 0.07)
/// filmed at 0.5 and 1 Hz; `slow_hz` is the frequency the study's `slow`
/// trial claims (0.5 when right), `variables` the fit's; the study is
/// `dir/NAME.toml`.
fn two_trials(dir: &Path, slow_hz: f64, variables: &str, name: &str) -> String {
    let truth = "[robot]\nlinks = 3\n[ground]\nmu_n = 0.6\nmu_f = 0.07\n[sim]\nduration_s = 2.0\nsettle_s = 0.5\n";
    for (name, hz, seed) in [("slow", 0.5, 7), ("fast", 1.0, 6)] {
        let p = dir.join(format!("truth-{name}.toml"));
        std::fs::write(&p, format!("{truth}[gait]\nfrequency_hz = {hz}\n")).unwrap();
        let t = Scenario::load(Some(&p), &[]).unwrap().scenario;
        let csv = experiment_csv(&t, 0.04, NOISE, seed, 0..0).unwrap();
        std::fs::write(dir.join(format!("{name}.csv")), csv).unwrap();
    }
    let columns = "columns = { t_s = \"Time\", phi1_deg = \"Angle 1\", phi2_deg = \"Angle 2\", cm_x_mm = \"CoM x\", cm_y_mm = \"CoM y\", vt_mm_s = \"Speed\" }\nsignals = { phi1 = 1.0, phi2 = 1.0, com = 1.0 }\nwindow_s = [0.5, 1.9]";
    let text = format!(
        "[robot]\nlinks = 3\n[sim]\nduration_s = 2.0\nsettle_s = 0.5\n\
         [[experiment]]\nname = \"slow\"\nfile = \"slow.csv\"\nset = {{ \"gait.frequency_hz\" = {slow_hz} }}\n{columns}\n\
         [[experiment]]\nname = \"fast\"\nfile = \"fast.csv\"\nweight = 2.0\nset = {{ \"gait.frequency_hz\" = 1.0 }}\n{columns}\n\
         [fit]\npopulation = 6\ngenerations = 4\nstarts = 2\nuncertainty = \"linear\"\n[fit.variables]\n{variables}\n"
    );
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text).unwrap();
    path.display().to_string()
}

/// Several trials: each `[[experiment]]` is simulated with its own keys
/// (`set`: here its gait frequency) and compared at its own samples; the
/// shared variables are fitted to all of them, weighted per trial, with
/// residuals and figures per trial and a clock offset per trial.
#[test]
fn two_trials_at_two_frequencies_are_fitted_jointly() {
    let dir = tempfile::tempdir().unwrap();
    let vars = "\"ground.mu_n\" = [0.2, 1.2]\n\"ground.mu_f\" = [0.01, 0.2]";
    let path = two_trials(dir.path(), 0.5, vars, "study");
    let s = FitStudy::load(Path::new(&path), &[]).unwrap();
    assert_eq!(s.trials.len(), 2);
    assert_eq!(s.trials[1].weight, 2.0);
    // At the truth each trial meets its record to the noise (0.3° on angles)…
    let (_, m) = s.evaluate(&[0.6, 0.07]).unwrap();
    for (i, rms) in m.per_signal.iter().enumerate().filter(|(i, _)| i % 3 != 2) {
        assert!(
            (0.2..0.45).contains(rms),
            "signal {i}: {rms}° at the truth; {:?}",
            m.per_signal
        );
    }
    // …and the weights combine: M² = (1·M_slow² + 2·M_fast²)/3.
    let want = ((m.per_trial[0].powi(2) + 2.0 * m.per_trial[1].powi(2)) / 3.0).sqrt();
    assert!((m.total - want).abs() < 1e-12 * want);
    // A trial simulated at the wrong frequency does not: `set` is per trial.
    let wrong =
        FitStudy::load(Path::new(&two_trials(dir.path(), 1.0, vars, "wrong")), &[]).unwrap();
    let (_, w) = wrong.evaluate(&[0.6, 0.07]).unwrap();
    assert!(
        w.per_trial[0] > 5.0 * m.per_trial[0],
        "{:?} {:?}",
        w.per_trial,
        m.per_trial
    );
    assert!((w.per_trial[1] - m.per_trial[1]).abs() < 1e-12);
    // The joint fit, by the command: both trials' outputs, and fit.json.
    let out = dir.path().join("out");
    let o = Command::new(env!("CARGO_BIN_EXE_pamsnake"))
        .args(["fit", &path, "--quiet", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{}\n{text}",
        String::from_utf8_lossy(&o.stderr)
    );
    for f in [
        "residuals-slow.csv",
        "residuals-fast.csv",
        "fit-slow.png",
        "fit-fast.png",
        "fit.json",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    assert!(
        text.contains("slow/phi1") && text.contains("fast/all"),
        "{text}"
    );
    assert!(
        text.contains("centre of mass frame of trial fast"),
        "{text}"
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("fit.json")).unwrap()).unwrap();
    let trials = json["trials"].as_array().unwrap();
    assert_eq!(trials.len(), 2);
    assert_eq!(trials[0]["name"], "slow");
    assert_eq!(trials[0]["set"]["gait.frequency_hz"], 0.5);
    assert_eq!(trials[1]["signals"].as_array().unwrap().len(), 3);
    for (v, truth) in json["variables"]
        .as_array()
        .unwrap()
        .iter()
        .zip([0.6, 0.07])
    {
        let (x, sd) = (
            v["estimate"].as_f64().unwrap(),
            v["sigma"].as_f64().unwrap(),
        );
        assert!((x - truth).abs() < 3.0 * sd, "{v}");
    }
    // Each trial's clock is its own variable, named by the trial.
    let with_offset = format!("{vars}\n\"experiment.fast.offset_s\" = [-0.05, 0.05]");
    let s = FitStudy::load(
        Path::new(&two_trials(dir.path(), 0.5, &with_offset, "offset")),
        &[],
    )
    .unwrap();
    assert_eq!(s.variables[2].trial, 1);
    assert_eq!(s.offsets_at(&[0.6, 0.07, 0.02]), vec![0.0, 0.02]);
    let refused = [
        (
            format!("{vars}\n\"experiment.offset_s\" = [-0.05, 0.05]"),
            "with several trials, name the one whose clock is fitted: `experiment.slow.offset_s`, `experiment.fast.offset_s`",
        ),
        (
            format!("{vars}\n\"experiment.medium.offset_s\" = [-0.05, 0.05]"),
            "no trial is named `medium`; the trials are `slow`, `fast`",
        ),
        (
            format!("{vars}\n\"gait.frequency_hz\" = [0.4, 1.2]"),
            "trial `slow` sets `gait.frequency_hz`, which is also a fit variable",
        ),
    ];
    for (v, want) in refused {
        let e = FitStudy::load(Path::new(&two_trials(dir.path(), 0.5, &v, "refused")), &[])
            .unwrap_err();
        assert!(e.to_string().contains(want), "{e}");
    }
    let twice = std::fs::read_to_string(&path)
        .unwrap()
        .replace("name = \"fast\"", "name = \"slow\"");
    std::fs::write(&path, twice).unwrap();
    let e = FitStudy::load(Path::new(&path), &[]).unwrap_err();
    assert!(e.to_string().contains("two trials are named `slow`"), "{e}");
}
