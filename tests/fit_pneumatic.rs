//! `pamsnake fit` in pneumatic mode (issue 22): a valve's conductance and
//! a muscle's bladder radius are recovered from noisy muscle lengths and
//! pressures within the uncertainty the fit reports; the per-joint muscle,
//! spring and pressure signals read what the simulation writes; signals and
//! variables the scenario's actuator does not have are refused with exit
//! code 2.

mod fit_common;

use std::path::Path;
use std::process::Command;

use pamsnake::fit::synthetic::{muscle_csv, MuscleNoise};
use pamsnake::fit::FitStudy;
use pamsnake::scenario::Scenario;

const NOISE: MuscleNoise = MuscleNoise {
    angle_deg: 0.3,
    length_mm: 0.3,
    pressure_kpa: 2.0,
};

/// The column map of [`muscle_csv`]'s headers for joint 1.
const COLUMNS: &str = "t_s = \"Time\", phi1_deg = \"Angle 1\", lm1_right_mm = \"Muscle 1 right\", lm1_left_mm = \"Muscle 1 left\", ls1_right_mm = \"Spring 1 right\", ls1_left_mm = \"Spring 1 left\", p1_right_kpa = \"Pressure 1 right\", p1_left_kpa = \"Pressure 1 left\"";

/// The pneumatic module of the synthetic record: conductance 0.05
/// dm³/(s·bar) and bladder radius 5.6 mm (defaults 0.1 and 5), 2.5 s.
const TRUTH: &str = "[actuator]\nkind = \"pneumatic\"\n[muscle]\nr0_mm = 5.6\n[valve]\nc_dm3_s_bar = 0.05\n[sim]\nduration_s = 2.5\nsettle_s = 0.5\n";

/// The scenario a study starts from: the truth's, at the defaults.
const START: &str = "[actuator]\nkind = \"pneumatic\"\n[sim]\nduration_s = 2.5\nsettle_s = 0.5\n";

/// The recording starts 0.12 s into the simulation (the camera was started
/// after the valves), so the fitted offset's truth is 0.12 s.
const START_S: f64 = 0.12;

/// Writes `truth`'s record (100 Hz, seed `seed`) and a study of `start`
/// matching `signals` by fitting `variables`.
fn study(
    dir: &Path,
    truth: &str,
    start: &str,
    seed: u64,
    signals: &str,
    variables: &str,
) -> String {
    let truth_path = dir.join("truth.toml");
    std::fs::write(&truth_path, truth).unwrap();
    let t = Scenario::load(Some(&truth_path), &[]).unwrap().scenario;
    let csv = muscle_csv(&t, 0.01, NOISE, seed, START_S).unwrap();
    std::fs::write(dir.join("exp.csv"), csv).unwrap();
    let text = format!(
        "{start}\n[experiment]\nfile = \"exp.csv\"\ncolumns = {{ {COLUMNS} }}\nsignals = {signals}\nwindow_s = [0.3, 2.1]\n\
         [fit]\npopulation = 8\ngenerations = 8\nprofile_points = 5\nseed = {seed}\n[fit.variables]\n{variables}\n"
    );
    let path = dir.join("study.toml");
    std::fs::write(&path, text).unwrap();
    path.display().to_string()
}

/// Runs `pamsnake fit` on `path`; (exit code, stderr).
fn pamsnake_fit(path: &Path, out: &Path) -> (Option<i32>, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_pamsnake"))
        .arg("fit")
        .arg(path)
        .args(["--quiet", "--out"])
        .arg(out)
        .output()
        .unwrap();
    (o.status.code(), String::from_utf8_lossy(&o.stderr).into())
}

/// From a record of joint 1's muscle lengths and pressures (0.3 mm and
/// 2 kPa of noise, 100 Hz, weighted ∝ 1/noise²) the fit recovers the
/// valve's conductance C, the bladder radius r0 and the record's clock
/// offset, starting from the defaults (C 0.1, r0 5, offset 0). Every fit
/// reaches the truth's misfit (Δχ² = 1 of slack), every variable is
/// identifiable with a 2σ interval that excludes 0, and at least 90% of the
/// estimates lie within 2σ of the truth (records 1 and 2: all six).
/// PAMSNAKE_FIT_SEEDS=16: 44 of 48 (C and r0 14 of 16 each, the offset
/// 16; z RMS 1.27, 1.18, 1.13; record 11 has C at −3.0σ and r0 at −2.8σ,
/// along their ridge), docs/fitting.md §10.
#[test]
fn valve_conductance_and_bladder_radius_are_recovered_within_the_reported_uncertainty() {
    fit_common::covered(2, &[0.05, 5.6, START_S], |dir, seed| {
        study(
            dir,
            TRUTH,
            START,
            seed,
            "{ lm1_right = 1.0, lm1_left = 1.0, p1_right = 0.0225, p1_left = 0.0225 }",
            "\"valve.c_dm3_s_bar\" = [0.02, 0.3]\n\"muscle.r0_mm\" = [3.0, 8.0]\n\"experiment.offset_s\" = [0.0, 0.3]",
        )
    });
}

/// A trajectory `pamsnake simulate --trajectory` wrote, read as the
/// experiment of a study of the same scenario, is matched exactly: the
/// muscle, spring and pressure signals read the trajectory's `lm1R_mm`,
/// `ls1L_mm`, `p1R_kpa` … columns and the simulation gives the same values
/// per joint and side. Swapping the sides in `columns` is a misfit of
/// millimetres and hundreds of kPa; the lengths exist in PD mode too.
#[test]
fn a_simulated_trajectory_read_as_the_experiment_is_matched_side_by_side() {
    for (scenario, pressures) in [
        ("[robot]\nlinks = 3\n[actuator]\nkind = \"pneumatic\"\n[sim]\nduration_s = 2.5\nsettle_s = 0.5\n", true),
        ("[robot]\nlinks = 3\n[sim]\nduration_s = 2.5\nsettle_s = 0.5\n", false),
    ] {
        let dir = tempfile::tempdir().unwrap();
        let scenario_path = dir.path().join("s.toml");
        std::fs::write(&scenario_path, scenario).unwrap();
        let traj = dir.path().join("t.csv");
        let o = Command::new(env!("CARGO_BIN_EXE_pamsnake"))
            .arg("simulate")
            .arg(&scenario_path)
            .args(["--every", "20", "--trajectory"])
            .arg(&traj)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let side = |s: &str| if s == "right" { "R" } else { "L" };
        let (mut columns, mut signals) = (Vec::new(), Vec::new());
        for j in 1..=2 {
            for s in ["right", "left"] {
                let mut kinds = vec![("lm", "mm"), ("ls", "mm")];
                if pressures {
                    kinds.push(("p", "kpa"));
                }
                for (q, unit) in kinds {
                    columns.push(format!("{q}{j}_{s}_{unit} = \"{q}{j}{}_{unit}\"", side(s)));
                    signals.push(format!("{q}{j}_{s} = 1.0"));
                }
            }
        }
        // The fit's own tolerance is the scenario's: the same simulation.
        let text = format!(
            "{scenario}[experiment]\nfile = \"t.csv\"\ncolumns = {{ {} }}\nsignals = {{ {} }}\nwindow_s = [0.5, 2.4]\n[fit]\ntolerance = 1e-6\n[fit.variables]\n\"ground.mu_f\" = [0.01, 0.2]\n",
            columns.join(", "),
            signals.join(", ")
        );
        let path = dir.path().join("study.toml");
        std::fs::write(&path, &text).unwrap();
        let s = FitStudy::load(&path, &[]).unwrap();
        assert_eq!(s.trials[0].experiment.signals.len(), if pressures { 12 } else { 8 });
        let (_, m) = s.evaluate(&s.start_values()).unwrap();
        for (sig, rms) in s.trials[0].experiment.signals.iter().zip(&m.per_signal) {
            assert!(*rms < 1e-9, "{}: RMS {rms} {}", sig.name, sig.unit());
            // Every signal moves: a match of constants would prove nothing.
            let (lo, hi) = sig.values.iter().fold((f64::MAX, f64::MIN), |(a, b), v| {
                (a.min(v[0]), b.max(v[0]))
            });
            assert!(hi - lo > 1.0, "{}: spans only {lo}..{hi}", sig.name);
        }
        // The sides swapped: right read from the left's columns.
        let swapped = text
            .replace("R_mm\"", "X_mm\"")
            .replace("R_kpa\"", "X_kpa\"")
            .replace("L_mm\"", "R_mm\"")
            .replace("L_kpa\"", "R_kpa\"")
            .replace("X_mm\"", "L_mm\"")
            .replace("X_kpa\"", "L_kpa\"");
        std::fs::write(&path, &swapped).unwrap();
        let s = FitStudy::load(&path, &[]).unwrap();
        let (_, m) = s.evaluate(&s.start_values()).unwrap();
        for (sig, rms) in s.trials[0].experiment.signals.iter().zip(&m.per_signal) {
            // Well above the synthetic records' noise (0.3 mm, 2 kPa).
            let least = if sig.unit() == "kPa" { 20.0 } else { 0.5 };
            assert!(*rms > least, "{} swapped: RMS {rms} {}", sig.name, sig.unit());
        }
    }
}

/// Signals and variables the scenario's actuator does not have, a side
/// that is neither right nor left, a joint the robot lacks: exit code 2,
/// naming the study file and line, the signal or key and the reason.
#[test]
fn signals_and_variables_the_actuator_lacks_exit_2_naming_them() {
    let dir = tempfile::tempdir().unwrap();
    let pneumatic = study(
        dir.path(),
        TRUTH,
        START,
        1,
        "{ lm1_right = 1.0, p1_left = 1.0 }",
        "\"valve.c_dm3_s_bar\" = [0.02, 0.3]",
    );
    let text = std::fs::read_to_string(&pneumatic).unwrap();
    let pd_start = "[sim]\nduration_s = 2.5\nsettle_s = 0.5\n";
    let pd = text.replace(START, pd_start);
    assert_ne!(pd, text);
    let signals = "signals = { lm1_right = 1.0, p1_left = 1.0 }";
    let variables = "\"valve.c_dm3_s_bar\" = [0.02, 0.3]";
    // (study text, the message, the start of the line it must name; None:
    // the error is the experiment file's, named instead).
    let cases: Vec<(String, &str, Option<&str>)> = vec![
        (
            pd.clone(),
            "signal `p1_left` is a muscle's pressure, which only the pneumatic actuator has, and this scenario's actuator is \"pd\"",
            Some("signals ="),
        ),
        (
            pd.replace("p1_left = 1.0", "ls1_left = 1.0"),
            "`valve.c_dm3_s_bar` is read only with `actuator.kind = \"pneumatic\"`, and this scenario's actuator is \"pd\": fitting it would change nothing",
            Some("\"valve.c_dm3_s_bar\""),
        ),
        (
            text.replace(variables, "\"control.kp_nm_per_rad\" = [5.0, 60.0]"),
            "`control.kp_nm_per_rad` is read only with `actuator.kind = \"pd\"`, and this scenario's actuator is \"pneumatic\"",
            Some("\"control.kp_nm_per_rad\""),
        ),
        (
            text.replace(signals, "signals = { lm1_up = 1.0 }"),
            "unknown side `up` in signal `lm1_up`: a joint's sides are `right` and `left`",
            Some("signals ="),
        ),
        (
            text.replace(signals, "signals = { lm_right = 1.0 }"),
            "signal `lm_right` names no joint",
            Some("signals ="),
        ),
        (
            text.replace(signals, "signals = { p2_right = 1.0 }"),
            "signal `p2_right` names joint 2, and the robot has one joint, 1",
            Some("signals ="),
        ),
        (
            text.replace(signals, "signals = { lm1_right = 1.0, lm01_right = 1.0 }"),
            "`lm01_right` and `lm1_right` are the same signal",
            Some("signals ="),
        ),
        (
            text.replace("ls1_left_mm = \"Spring 1 left\", ", "")
                .replace(signals, "signals = { ls1_left = 1.0 }"),
            "no column \"ls1_left_mm\"",
            None,
        ),
    ];
    for (i, (t, want, line_start)) in cases.iter().enumerate() {
        assert_ne!(t, &text, "case {i} changed nothing");
        let name = format!("bad{i}.toml");
        let p = dir.path().join(&name);
        std::fs::write(&p, t).unwrap();
        let (code, err) = pamsnake_fit(&p, &dir.path().join("out"));
        assert_eq!(code, Some(2), "case {i}: {err}");
        assert!(err.contains(want), "case {i}: {err}");
        let at = match line_start {
            Some(start) => {
                let line = t.lines().position(|l| l.starts_with(start)).unwrap() + 1;
                format!("{name}:{line}: ")
            }
            None => "exp.csv".to_string(),
        };
        assert!(err.contains(&at), "case {i} does not name {at}: {err}");
    }
}

/// `sweeps/fit/pneumatic/` runs as the README says: its fit recovers the
/// truth's C (0.05) and r0 (5.6 mm) within 3σ (the shipped record measured
/// −2.0σ and −1.8σ), its misfit is no worse than the truth's, it writes
/// every output and its fitted.toml is a pneumatic scenario pamsnake
/// simulates, with the fitted values.
#[test]
fn the_shipped_pneumatic_example_recovers_its_truth() {
    let out = tempfile::tempdir().unwrap();
    let (code, err) = pamsnake_fit(Path::new("sweeps/fit/pneumatic/fit.toml"), out.path());
    assert_eq!(code, Some(0), "{err}");
    for f in [
        "fitted.toml",
        "residuals.csv",
        "summary.txt",
        "fit.png",
        "profiles.png",
    ] {
        assert!(out.path().join(f).is_file(), "{f}");
    }
    let fitted = std::fs::read_to_string(out.path().join("fitted.toml")).unwrap();
    // "# valve.c_dm3_s_bar = 0.0493… ± 3.366e-4"
    let estimate = |key: &str| -> (f64, f64) {
        let line = fitted
            .lines()
            .find(|l| l.starts_with(&format!("# {key} = ")))
            .unwrap_or_else(|| panic!("{key} in\n{fitted}"));
        let rest = line.split(" = ").nth(1).unwrap();
        let mut parts = rest.split(" ± ");
        let v: f64 = parts.next().unwrap().parse().unwrap();
        let s: f64 = parts.next().unwrap().parse().unwrap();
        (v, s)
    };
    for (key, truth) in [("valve.c_dm3_s_bar", 0.05), ("muscle.r0_mm", 5.6)] {
        let (v, s) = estimate(key);
        assert!(
            (v - truth).abs() <= 3.0 * s && s < 0.05 * truth,
            "{key}: {v} ± {s}, truth {truth}"
        );
    }
    let study = FitStudy::load(Path::new("sweeps/fit/pneumatic/fit.toml"), &[]).unwrap();
    let at_truth = study.evaluate(&[0.05, 5.6, START_S]).unwrap().1.total;
    let misfit: f64 = fitted
        .lines()
        .next()
        .and_then(|l| l.rsplit(' ').next())
        .and_then(|m| m.parse().ok())
        .unwrap();
    assert!(
        misfit <= at_truth,
        "misfit {misfit} at the fit, {at_truth} at the truth"
    );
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
    let scenario = Scenario::load(Some(&out.path().join("fitted.toml")), &[])
        .unwrap()
        .scenario;
    let (c, _) = estimate("valve.c_dm3_s_bar");
    assert!((scenario.model.pneumatic.conductance * 1e8 - c).abs() < 1e-12);
}
