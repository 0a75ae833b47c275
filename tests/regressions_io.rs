//! Regressions of issue 26 (a hostile pass over the release binary): files
//! the user owns were overwritten without `--force`, full or closed streams
//! panicked or lost results with exit 0, named pipes and devices hung or
//! grew without bound, and values the user wrote were silently ignored or
//! clamped. Each test is named after what broke and failed on the main of
//! that day (cf14eb2).

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_pamsnake")
}

fn pamsnake(args: &[&str]) -> Output {
    run_within(Command::new(bin()).args(args).stdout(Stdio::piped()), 60)
}

/// Runs `cmd` with no stdin and stderr captured (stdout as the caller set
/// it), failing the test if it has not ended after `secs` seconds (a
/// hang), and kills it then.
fn run_within(cmd: &mut Command, secs: u64) -> Output {
    let mut child = cmd
        .stdin(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            return child.wait_with_output().unwrap();
        }
        if start.elapsed() > Duration::from_secs(secs) {
            child.kill().unwrap();
            let o = child.wait_with_output().unwrap();
            panic!(
                "{cmd:?} hung for {secs} s: {}",
                String::from_utf8_lossy(&o.stderr)
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// Exit 2, no panic, and a message holding every one of `wanted`.
fn refused(o: &Output, wanted: &[&str]) {
    let e = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{e}");
    for w in wanted {
        assert!(e.contains(w), "{w:?} not in {e}");
    }
    assert!(!e.contains("panicked"), "{e}");
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A sweep of two short designs.
fn tiny_sweep(dir: &Path, name: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(
        &p,
        "[sim]\nduration_s = 0.1\nsettle_s = 0.05\n\n[sweep]\n[sweep.variables]\nh1_mm = { range = [100, 120], points = 2 }\n",
    )
    .unwrap();
    p
}

fn mkfifo(p: &Path) {
    let ok = Command::new("mkfifo").arg(p).status().unwrap().success();
    assert!(ok, "mkfifo {}", p.display());
}

// ---- Files the user owns are overwritten without --force ----

#[test]
fn sweep_into_a_folder_of_the_users_files_is_refused_and_the_files_kept() {
    let dir = tempfile::tempdir().unwrap();
    let study = tiny_sweep(dir.path(), "s.toml");
    let out = dir.path().join("mine");
    std::fs::create_dir(&out).unwrap();
    for f in ["study.toml", "run.json", "notes.txt"] {
        std::fs::write(out.join(f), "the user's own\n").unwrap();
    }
    let o = pamsnake(&["sweep", s(&study), "--backend", "cpu", "--out", s(&out)]);
    refused(&o, &["holds files pamsnake did not write", "--force"]);
    for f in ["study.toml", "run.json", "notes.txt"] {
        assert_eq!(
            std::fs::read_to_string(out.join(f)).unwrap(),
            "the user's own\n"
        );
    }
    assert!(!out.join("results.csv").exists());
    // --force is the user's say-so.
    let o = pamsnake(&[
        "sweep",
        s(&study),
        "--backend",
        "cpu",
        "--out",
        s(&out),
        "--force",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    assert!(out.join("results.csv").exists());
    assert_eq!(
        std::fs::read_to_string(out.join("notes.txt")).unwrap(),
        "the user's own\n"
    );
}

#[test]
fn fit_into_a_folder_of_the_users_files_is_refused_and_the_files_kept() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("mine");
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("summary.txt"), "my notes\n").unwrap();
    let o = pamsnake(&["fit", "sweeps/fit/fit.toml", "--out", s(&out)]);
    refused(&o, &["holds files pamsnake did not write", "summary.txt"]);
    assert_eq!(
        std::fs::read_to_string(out.join("summary.txt")).unwrap(),
        "my notes\n"
    );
}

#[test]
fn sweep_into_the_root_folder_is_refused() {
    let o = pamsnake(&[
        "sweep",
        "sweeps/module-h1-w.toml",
        "--backend",
        "cpu",
        "--out",
        "/",
    ]);
    // `/` holds the study too, and that is said first.
    refused(&o, &["--out / holds"]);
    assert!(!Path::new("/results.csv").exists());
}

#[test]
fn sweep_whose_study_lies_in_its_out_folder_is_refused_even_forced() {
    let dir = tempfile::tempdir().unwrap();
    let study = tiny_sweep(dir.path(), "study.toml");
    let before = std::fs::read_to_string(&study).unwrap();
    let o = pamsnake(&[
        "sweep",
        s(&study),
        "--backend",
        "cpu",
        "--out",
        s(dir.path()),
        "--force",
    ]);
    refused(&o, &["an input of this run"]);
    assert_eq!(std::fs::read_to_string(&study).unwrap(), before);
}

#[test]
fn simulate_outputs_onto_the_scenario_or_each_other_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = dir.path().join("a.png");
    let body = "[sim]\nduration_s = 0.1\nsettle_s = 0.05\n";
    std::fs::write(&scenario, body).unwrap();
    let o = pamsnake(&["simulate", s(&scenario), "--trajectory", s(&scenario)]);
    refused(&o, &["--trajectory", "is an input of this run"]);
    let o = pamsnake(&["simulate", s(&scenario), "--plot", s(&scenario)]);
    refused(&o, &["--plot", "is an input of this run"]);
    assert_eq!(std::fs::read_to_string(&scenario).unwrap(), body);
    let x = dir.path().join("x.png");
    let o = pamsnake(&[
        "simulate",
        s(&scenario),
        "--plot",
        s(&x),
        "--trajectory",
        s(&x),
    ]);
    refused(&o, &["both name"]);
    assert!(!x.exists());
}

// ---- Panics and hangs ----

#[test]
fn a_full_stdout_is_exit_1_with_a_message_not_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let study = tiny_sweep(dir.path(), "s.toml");
    let out = dir.path().join("run");
    let fast = ["--set", "sim.duration_s=0.1", "--set", "sim.settle_s=0.05"];
    let cases: Vec<Vec<&str>> = vec![
        [&["simulate"][..], &fast].concat(),
        [&["simulate", "--json"][..], &fast].concat(),
        vec!["sweep", s(&study), "--backend", "cpu", "--out", s(&out)],
        vec!["devices"],
        vec![
            "bench",
            "--json",
            "--links",
            "2",
            "--batch",
            "2",
            "--duration-s",
            "0.1",
            "--rk4-duration-s",
            "0",
        ],
    ];
    for args in cases {
        let full = std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .unwrap();
        let o = run_within(Command::new(bin()).args(&args).stdout(full), 120);
        let e = text(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {e}");
        assert!(
            e.contains("cannot write to standard output"),
            "{args:?}: {e}"
        );
        assert!(!e.contains("panicked"), "{args:?}: {e}");
    }
}

#[test]
fn a_closed_stdout_is_exit_1_not_a_lost_result() {
    let o = run_within(
        Command::new("sh")
            .args([
                "-c",
                "exec \"$0\" simulate --set sim.duration_s=0.1 --set sim.settle_s=0.05 >&-",
                bin(),
            ])
            .stdout(Stdio::piped()),
        60,
    );
    let e = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("cannot write to standard output"), "{e}");
}

#[test]
fn a_named_pipe_as_an_input_is_refused_at_once_not_a_hang() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("pipe.toml");
    mkfifo(&fifo);
    for args in [
        vec!["simulate", s(&fifo)],
        vec!["sweep", s(&fifo), "--backend", "cpu"],
    ] {
        let o = run_within(Command::new(bin()).args(&args).stdout(Stdio::piped()), 20);
        refused(&o, &["pipe.toml", "a named pipe, not a regular file"]);
    }
}

#[test]
fn a_named_pipe_or_a_device_as_a_checkpoint_is_refused_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let study = tiny_sweep(dir.path(), "s.toml");
    let out = dir.path().join("run");
    let o = pamsnake(&["sweep", s(&study), "--backend", "cpu", "--out", s(&out)]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    let cp = out.join("checkpoint.json");
    std::fs::remove_file(&cp).unwrap();
    mkfifo(&cp);
    let resume = [
        "sweep",
        s(&study),
        "--backend",
        "cpu",
        "--out",
        s(&out),
        "--resume",
    ];
    let o = run_within(Command::new(bin()).args(resume).stdout(Stdio::piped()), 20);
    refused(&o, &["checkpoint.json", "a named pipe"]);
    std::fs::remove_file(&cp).unwrap();
    std::os::unix::fs::symlink("/dev/zero", &cp).unwrap();
    let o = run_within(Command::new(bin()).args(resume).stdout(Stdio::piped()), 20);
    refused(&o, &["checkpoint.json", "a device"]);
}

// ---- What the user wrote is silently ignored or replaced ----

#[test]
fn a_quoted_cell_or_an_extra_cell_is_not_shifted_into_the_next_column() {
    use pamsnake::scenario::gait::table::Table;
    // RFC 4180: a quoted cell is one cell, delimiter and all.
    let t = Table::parse("x.csv", "t;a;b\n0;\"1;2\";3\n").unwrap();
    assert_eq!(t.column("b").unwrap().values, vec![Some(3.0)]);
    let e = t.column("a").unwrap_err().to_string();
    assert!(
        e.contains("x.csv:2") && e.contains("\"1;2\" is not a number"),
        "{e}"
    );
    // A row with one cell too many names its line.
    let e = Table::parse("x.csv", "t;a;b\n0;1;2\n1;1;2;3\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("x.csv:3") && e.contains("4 cells"), "{e}");
}

#[test]
fn one_variable_swept_under_two_spellings_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("s.toml");
    std::fs::write(
        &p,
        "[sweep]\n[sweep.variables]\nh1_mm = [100, 150]\n\"robot.h1_mm\" = [100, 150]\n",
    )
    .unwrap();
    let o = pamsnake(&["sweep", s(&p), "--backend", "cpu"]);
    refused(&o, &["`robot.h1_mm` is swept twice"]);
}

#[test]
fn nsga2_with_one_objective_twice_is_refused() {
    let o = pamsnake(&[
        "optimize",
        "sweeps/pareto-speed-energy.toml",
        "--backend",
        "cpu",
        "--set",
        "search.objectives=[\"mean_vt\", \"mean_vt\"]",
    ]);
    refused(&o, &["names mean_vt twice"]);
}

#[test]
fn rk4_step_keys_with_the_stiff_integrator_are_refused() {
    for set in ["sim.dt_s=1e-5", "sim.max_dt_s=1e-5"] {
        let o = pamsnake(&["simulate", "--set", set]);
        refused(&o, &["sets the step of `sim.integrator = \"rk4\"`"]);
    }
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("s.toml");
    std::fs::write(&p, "[sweep]\n[sweep.variables]\ndt_s = [1e-5, 1e-4]\n").unwrap();
    let o = pamsnake(&["sweep", s(&p), "--backend", "cpu"]);
    refused(&o, &["varying it would change nothing"]);
    // With rk4 the key is the step, and is taken.
    let o = pamsnake(&[
        "simulate",
        "--set",
        "sim.integrator=\"rk4\"",
        "--set",
        "sim.dt_s=1e-5",
        "--set",
        "sim.duration_s=0.02",
        "--set",
        "sim.settle_s=0.01",
        "--set",
        "ground.eps_mm_s=10",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
}

#[test]
fn bins_on_a_grid_heatmap_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("s.toml");
    std::fs::write(
        &p,
        "[sweep]\n[sweep.variables]\nh1_mm = [100, 150]\nw_mm = [15, 30]\n\n[[sweep.heatmap]]\nx = \"h1_mm\"\ny = \"w_mm\"\nbins = 10\n",
    )
    .unwrap();
    let o = pamsnake(&["sweep", s(&p), "--backend", "cpu"]);
    refused(
        &o,
        &["`bins` is for the lhs, sobol, saltelli and morris samplers"],
    );
}

#[test]
fn fit_settings_below_their_minimum_are_refused_not_raised() {
    let study = std::fs::read_to_string("sweeps/fit/fit.toml").unwrap();
    for (setting, least) in [
        (
            "population = 1",
            "`fit.population` must be at least 4, not 1",
        ),
        ("starts = 0", "`fit.starts` must be at least 1, not 0"),
        (
            "profile_points = 2",
            "`fit.profile_points` must be at least 3, not 2",
        ),
    ] {
        let dir = tempfile::tempdir().unwrap();
        std::fs::copy(
            "sweeps/fit/experiment.csv",
            dir.path().join("experiment.csv"),
        )
        .unwrap();
        let p = dir.path().join("fit.toml");
        let key = setting.split(' ').next().unwrap();
        let edited: String = study
            .lines()
            .filter(|l| !l.starts_with(&format!("{key} =")))
            .map(|l| {
                if l == "[fit]" {
                    format!("[fit]\n{setting}\n")
                } else {
                    format!("{l}\n")
                }
            })
            .collect();
        std::fs::write(&p, edited).unwrap();
        let o = pamsnake(&["fit", s(&p), "--out", s(&dir.path().join("o"))]);
        refused(&o, &[least]);
    }
}

#[test]
fn a_recorded_gait_period_too_short_to_resolve_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(
        "sweeps/fit/experiment.csv",
        dir.path().join("experiment.csv"),
    )
    .unwrap();
    let text = std::fs::read_to_string("sweeps/fit/fit.toml")
        .unwrap()
        .replace("period_s = 2.0", "period_s = 1e-300");
    let p = dir.path().join("fit.toml");
    std::fs::write(&p, text).unwrap();
    let o = pamsnake(&["fit", s(&p), "--out", s(&dir.path().join("o"))]);
    refused(&o, &["`period_s` = 1e-300 s is too short for the record"]);
}

// ---- Messages that mislead ----

#[test]
fn a_read_error_names_the_file_and_says_reading() {
    let dir = tempfile::tempdir().unwrap();
    let o = pamsnake(&["simulate", s(dir.path())]);
    refused(
        &o,
        &[s(dir.path()), "cannot read", "a folder, not a regular file"],
    );
    let bad = dir.path().join("latin1.toml");
    std::fs::write(&bad, b"[sim]\n# \xe9\n").unwrap();
    let o = pamsnake(&["simulate", s(&bad)]);
    refused(&o, &["latin1.toml", "cannot read", "not UTF-8"]);
}

#[test]
fn a_damaged_overrides_txt_is_named_not_blamed_on_a_set_never_typed() {
    let dir = tempfile::tempdir().unwrap();
    let study = tiny_sweep(dir.path(), "s.toml");
    let out = dir.path().join("run");
    let o = pamsnake(&["sweep", s(&study), "--backend", "cpu", "--out", s(&out)]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    std::fs::write(out.join("overrides.txt"), "robot.nonsense=3\n").unwrap();
    let o = pamsnake(&[
        "sweep",
        s(&study),
        "--backend",
        "cpu",
        "--out",
        s(&out),
        "--resume",
    ]);
    refused(&o, &["overrides.txt", "the run's recorded --set options"]);
}

#[test]
fn values_are_echoed_as_written_not_as_converted() {
    for (set, wanted) in [
        ("robot.links=4.0", "not 4.0"),
        (
            "robot.links=99999999999999999999",
            "not 99999999999999999999 (beyond the largest integer",
        ),
        (
            "robot.h1_mm=5e-324",
            "`robot.h1_mm` = 5e-324 is too small to compute with",
        ),
        ("sim.dt_s=5e-324", "`sim.dt_s` = 5e-324 is too small"),
        (
            "ground.g_m_s2=1e-308",
            "`ground.g_m_s2` = 1e-308 is too small",
        ),
        (
            "ground.g_m_s2=1e-9",
            "must lie in [0.001, 1000] m/s², not 1e-9",
        ),
    ] {
        let o = pamsnake(&["simulate", "--set", set]);
        refused(&o, &[wanted]);
    }
    // A quoted count is a string, not a number too large.
    let o = pamsnake(&["simulate", "--set", "robot.links=\"4\""]);
    refused(&o, &["`robot.links` must be a whole number, not \"4\""]);
    assert!(!text(&o.stderr).contains("beyond"), "{}", text(&o.stderr));
    // 320 digits of a tiny h1/2 become one number in exponent form.
    let o = pamsnake(&["simulate", "--set", "robot.h1_mm=1e-200"]);
    refused(&o, &["exceeds h1/2 = 5e-201 mm"]);
}

#[test]
fn an_inverted_fit_window_is_called_inverted() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(
        "sweeps/fit/experiment.csv",
        dir.path().join("experiment.csv"),
    )
    .unwrap();
    let text = std::fs::read_to_string("sweeps/fit/fit.toml")
        .unwrap()
        .replace("window_s = [0.5, 3.0]", "window_s = [3.0, 0.5]");
    let p = dir.path().join("fit.toml");
    std::fs::write(&p, text).unwrap();
    let o = pamsnake(&["fit", s(&p), "--out", s(&dir.path().join("o"))]);
    refused(&o, &["the window [3, 0.5] s is inverted or empty"]);
}

#[test]
fn a_huge_measured_value_is_bad_data_naming_its_line() {
    let dir = tempfile::tempdir().unwrap();
    let csv = std::fs::read_to_string("sweeps/fit/experiment.csv").unwrap();
    let mut lines: Vec<String> = csv.lines().map(String::from).collect();
    // Line 10's CoM x (the eighth cell) becomes 1e308.
    let mut cells: Vec<String> = lines[9].split(';').map(String::from).collect();
    cells[7] = "1e308".into();
    lines[9] = cells.join(";");
    std::fs::write(dir.path().join("experiment.csv"), lines.join("\n") + "\n").unwrap();
    std::fs::copy("sweeps/fit/fit.toml", dir.path().join("fit.toml")).unwrap();
    let o = pamsnake(&[
        "fit",
        s(&dir.path().join("fit.toml")),
        "--out",
        s(&dir.path().join("o")),
    ]);
    refused(&o, &["experiment.csv:10", "\"CoM x\"", "is no measurement"]);
}

// ---- The second hostile pass (after the fixes above) ----

#[test]
fn merge_into_another_kind_of_run_is_refused_and_the_run_kept() {
    let dir = tempfile::tempdir().unwrap();
    let study = tiny_sweep(dir.path(), "s.toml");
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    for d in [&a, &b] {
        let o = pamsnake(&["sweep", s(&study), "--backend", "cpu", "--out", s(d)]);
        assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    }
    let before = std::fs::read(b.join("results.csv")).unwrap();
    // b is a sweep: a merge would replace its results.csv.
    let o = pamsnake(&["merge", s(&a), "--out", s(&b)]);
    refused(
        &o,
        &["holds a sweep run, whose files a merge would replace"],
    );
    assert_eq!(std::fs::read(b.join("results.csv")).unwrap(), before);
    // A fit into a sweep's folder likewise; a merge into a merge's is fine.
    let o = pamsnake(&["fit", "sweeps/fit/fit.toml", "--out", s(&b)]);
    refused(&o, &["holds a sweep run, whose files a fit would replace"]);
    let m = dir.path().join("m");
    for _ in 0..2 {
        let o = pamsnake(&["merge", s(&a), "--out", s(&m)]);
        assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    }
}

#[test]
fn run_folder_files_replace_a_link_or_a_pipe_instead_of_writing_through_it() {
    let dir = tempfile::tempdir().unwrap();
    let study = tiny_sweep(dir.path(), "s.toml");
    let out = dir.path().join("run");
    let o = pamsnake(&["sweep", s(&study), "--backend", "cpu", "--out", s(&out)]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    let victim = dir.path().join("victim.txt");
    std::fs::write(&victim, "mine\n").unwrap();
    std::fs::remove_file(out.join("study.toml")).unwrap();
    std::os::unix::fs::symlink(&victim, out.join("study.toml")).unwrap();
    let heatmap = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| {
            p.extension().is_some_and(|x| x == "csv") && p.file_name().unwrap() != "results.csv"
        });
    if let Some(h) = &heatmap {
        std::fs::remove_file(h).unwrap();
        mkfifo(h);
    }
    let o = run_within(
        Command::new(bin())
            .args([
                "sweep",
                s(&study),
                "--backend",
                "cpu",
                "--out",
                s(&out),
                "--resume",
            ])
            .stdout(Stdio::piped()),
        30,
    );
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    assert_eq!(std::fs::read_to_string(&victim).unwrap(), "mine\n");
    let meta = std::fs::symlink_metadata(out.join("study.toml")).unwrap();
    assert!(
        meta.file_type().is_file(),
        "study.toml is a regular file again"
    );
}

#[test]
fn line_numbers_of_a_crlf_tracking_file_are_its_lines() {
    use pamsnake::scenario::gait::table::Table;
    let t = Table::parse("x.csv", "t;a\r\n0;1\r\n1;x\r\n").unwrap();
    let e = t.column("a").unwrap_err().to_string();
    assert!(e.contains("x.csv:3"), "{e}");
}

#[test]
fn a_tiny_sample_step_prints_as_one_number_not_hundreds_of_digits() {
    let o = pamsnake(&["simulate", "--set", "sim.sample_s=1e-249"]);
    let e = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains("1e-249"), "{e}");
    assert!(e.len() < 400, "{e}");
}

#[test]
fn settings_that_every_design_replaces_or_no_algorithm_reads_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let study = tiny_sweep(dir.path(), "s.toml");
    // A swept key set again, and h2 while it is derived.
    for (set, wanted) in [
        ("robot.h1_mm=120", "it is swept"),
        ("robot.h2_mm=30", "h2 is derived"),
    ] {
        let o = pamsnake(&["sweep", s(&study), "--backend", "cpu", "--set", set]);
        refused(&o, &[wanted, "would change nothing"]);
    }
    let o = pamsnake(&["optimize", "--backend", "cpu", "--set", "robot.h2_mm=30"]);
    refused(&o, &["h2 is derived"]);
    // Keys the algorithm or the polish would not read.
    for (set, wanted) in [
        ("search.hv_reference=[1, 2]", "algorithm is not nsga2"),
        ("search.polish=false", ""),
    ] {
        if wanted.is_empty() {
            let o = pamsnake(&[
                "optimize",
                "--backend",
                "cpu",
                "--set",
                set,
                "--set",
                "search.polish_generations=7",
            ]);
            refused(&o, &["`polish` is false"]);
        } else {
            let o = pamsnake(&["optimize", "--backend", "cpu", "--set", set]);
            refused(&o, &[wanted]);
        }
    }
    let o = pamsnake(&[
        "optimize",
        "--backend",
        "cpu",
        "--set",
        "search.algorithm=\"pattern\"",
        "--set",
        "search.population=40",
    ]);
    refused(&o, &["a pattern search has none"]);
    // The stiff integrator's keys under RK4, and a seed on a grid.
    for set in ["sim.rtol=1e-8", "sim.sample_s=0.002"] {
        let o = pamsnake(&["simulate", "--set", "sim.integrator=\"rk4\"", "--set", set]);
        refused(&o, &["belongs to the stiff integrator"]);
    }
    let p = dir.path().join("g.toml");
    std::fs::write(
        &p,
        "[sweep]\nseed = 5\n[sweep.variables]\nh1_mm = [100, 150]\n",
    )
    .unwrap();
    let o = pamsnake(&["sweep", s(&p), "--backend", "cpu"]);
    refused(&o, &["a grid has no randomness"]);
}

#[test]
fn a_resume_of_a_run_with_other_columns_is_refused_not_made_ragged() {
    let dir = tempfile::tempdir().unwrap();
    let study = tiny_sweep(dir.path(), "s.toml");
    let out = dir.path().join("run");
    let o = pamsnake(&["sweep", s(&study), "--backend", "cpu", "--out", s(&out)]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    // As an older pamsnake wrote it: one metric column fewer, with a
    // checkpoint that covers those bytes exactly.
    let old = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let header: Vec<&str> = old.lines().next().unwrap().split(',').collect();
    let drop = header
        .iter()
        .position(|c| *c == "max_pressure_kpa")
        .unwrap();
    let edited: String = old
        .lines()
        .map(|l| {
            let mut cells: Vec<&str> = l.split(',').collect();
            cells.remove(drop);
            cells.join(",") + "\n"
        })
        .collect();
    std::fs::write(out.join("results.csv"), &edited).unwrap();
    let mut fnv = pamsnake::store::Fnv::default();
    fnv.update(edited.as_bytes());
    let cp_path = out.join("checkpoint.json");
    let mut cp: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&cp_path).unwrap()).unwrap();
    cp["results_bytes"] = edited.len().into();
    cp["results_fnv"] = fnv.hex().into();
    cp["complete"] = false.into();
    std::fs::write(&cp_path, cp.to_string()).unwrap();
    let o = pamsnake(&[
        "sweep",
        s(&study),
        "--backend",
        "cpu",
        "--out",
        s(&out),
        "--resume",
    ]);
    refused(&o, &["has other columns", "started by another version"]);
    assert_eq!(
        std::fs::read_to_string(out.join("results.csv")).unwrap(),
        edited
    );
}
