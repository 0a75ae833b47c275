//! Regressions of issue 10: inputs that panicked, aborted on allocation or
//! were silently ignored now give a clear message and exit 2, before
//! anything allocates or runs.

use std::process::{Command, Output};

fn pamsnake(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pamsnake"))
        .args(args)
        .output()
        .unwrap()
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// Exit 2 and a message containing every one of `wanted`.
fn refused(args: &[&str], wanted: &[&str]) {
    let o = pamsnake(args);
    let e = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {e}");
    for w in wanted {
        assert!(e.contains(w), "{args:?}: {w:?} not in {e}");
    }
    assert!(!e.contains("panicked"), "{args:?}: {e}");
}

fn sweep_file(dir: &std::path::Path, sweep: &str) -> String {
    let p = dir.join("s.toml");
    std::fs::write(
        &p,
        format!("[sim]\nduration_s = 0.2\nsettle_s = 0.05\n\n[sweep]\n{sweep}\n"),
    )
    .unwrap();
    p.to_str().unwrap().to_string()
}

#[test]
fn a_float_link_count_is_refused_not_a_panic() {
    for links in ["1e300", "1e19", "4.0"] {
        let set = format!("robot.links={links}");
        refused(
            &["simulate", "--set", &set],
            &["`robot.links` must be a whole number written as an integer"],
        );
        refused(
            &["optimize", "--backend", "cpu", "--set", &set],
            &["`robot.links` must be a whole number"],
        );
        refused(
            &[
                "sweep",
                "sweeps/module-h1-w.toml",
                "--backend",
                "cpu",
                "--set",
                &set,
            ],
            &["`robot.links` must be a whole number"],
        );
    }
}

#[test]
fn a_million_links_is_refused_before_allocating() {
    refused(
        &["simulate", "--set", "robot.links=1000000"],
        &["exceeds the maximum of 256 links"],
    );
    refused(
        &["simulate", "--set", "robot.links=3000"],
        &["exceeds the maximum of 256 links"],
    );
}

#[test]
fn a_swept_link_range_beyond_the_limit_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let f = sweep_file(
        dir.path(),
        "points = 3\n[sweep.variables]\nlinks = [2, 1000000]\n",
    );
    refused(
        &[
            "sweep",
            &f,
            "--backend",
            "cpu",
            "--out",
            dir.path().join("r").to_str().unwrap(),
        ],
        &["exceeds the maximum of 256 links"],
    );
}

#[test]
fn bench_links_u64_max_is_refused_not_a_panic() {
    refused(
        &["bench", "--links", "18446744073709551615"],
        &["--links = 18446744073709551615 exceeds the maximum of 256 links"],
    );
}

#[test]
fn bench_batch_beyond_memory_is_refused_with_the_estimate() {
    refused(
        &["bench", "--links", "2", "--batch", "1000000000000"],
        &[
            "--batch = 1000000000000 designs",
            "needs about",
            "PB of memory",
        ],
    );
}

#[test]
fn bench_with_an_infinite_or_negative_duration_is_refused() {
    refused(
        &["bench", "--links", "2", "--duration-s", "inf"],
        &["--duration-s must be a finite number of seconds"],
    );
    refused(
        &["bench", "--links", "2", "--duration-s", "-1"],
        &["--duration-s must be positive"],
    );
    // RK4's own duration is named as such, and refused before the stiff
    // rows are measured (they printed first, and it blamed --duration-s).
    let o = pamsnake(&[
        "bench",
        "--links",
        "2",
        "--batch",
        "2",
        "--rk4-duration-s",
        "inf",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("--rk4-duration-s must be a finite number of seconds"));
    assert!(text(&o.stdout).is_empty(), "{}", text(&o.stdout));
}

#[test]
fn check_designs_beyond_memory_is_refused_with_the_estimate() {
    refused(
        &["check", "--backend", "cpu", "--designs", "1000000000000"],
        &["--designs = 1000000000000 designs", "needs about"],
    );
}

#[test]
fn check_with_a_duration_too_short_to_sample_is_refused() {
    refused(
        &["check", "--backend", "cpu", "--duration-s", "1e-9"],
        &["too short to compare anything"],
    );
}

#[test]
fn check_negative_numbers_say_what_is_wrong() {
    refused(
        &["check", "--duration-s", "-1"],
        &["--duration-s must be a finite number of seconds > 0, not \"-1\""],
    );
    refused(
        &["check", "--seed", "-1"],
        &["--seed must be a whole number from 0"],
    );
    refused(
        &["check", "--designs", "1e12"],
        &["--designs must be a whole number from 1"],
    );
}

#[test]
fn check_auto_without_a_gpu_refuses_instead_of_comparing_the_cpu_with_itself() {
    let o = pamsnake(&[
        "check",
        "--backend",
        "auto",
        "--designs",
        "6",
        "--duration-s",
        "0.1",
    ]);
    let e = text(&o.stderr);
    if e.contains("backend auto: using") {
        // A hardware GPU is here: check compares it, as it should.
        assert!(text(&o.stdout).contains("vs the f64 CPU reference"), "{e}");
        return;
    }
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains("found no hardware GPU and would compare"), "{e}");
    assert!(!text(&o.stdout).contains("PASS"));
}

#[test]
fn threads_far_beyond_the_cores_are_refused() {
    refused(
        &["check", "--backend", "cpu", "--threads", "100000"],
        &["--threads 100000 is more than"],
    );
    refused(
        &["check", "--threads", "-1"],
        &["--threads must be a whole number ≥ 1"],
    );
}

#[test]
fn sweep_count_on_a_grid_is_an_error_not_ignored() {
    let dir = tempfile::tempdir().unwrap();
    let f = sweep_file(
        dir.path(),
        "count = 50\n[sweep.variables]\nh1_mm = [75.0, 150.0]\n",
    );
    refused(
        &[
            "sweep",
            &f,
            "--backend",
            "cpu",
            "--out",
            dir.path().join("r").to_str().unwrap(),
        ],
        &["`sweep.count` is for the lhs, sobol and saltelli samplers"],
    );
    refused(
        &[
            "sweep",
            "sweeps/module-h1-w.toml",
            "--backend",
            "cpu",
            "--set",
            "sweep.count=5",
            "--out",
            dir.path().join("r2").to_str().unwrap(),
        ],
        &["`sweep.count` is for the lhs, sobol and saltelli samplers"],
    );
}

#[test]
fn sweep_points_on_lhs_or_sobol_is_an_error_not_ignored() {
    let dir = tempfile::tempdir().unwrap();
    for sampler in ["lhs", "sobol"] {
        let f = sweep_file(
            dir.path(),
            &format!("sampler = \"{sampler}\"\ncount = 8\npoints = 5\n[sweep.variables]\nh1_mm = [75.0, 150.0]\n"),
        );
        refused(
            &[
                "sweep",
                &f,
                "--backend",
                "cpu",
                "--out",
                dir.path().join("r").to_str().unwrap(),
            ],
            &["`sweep.points` is for the grid sampler"],
        );
        let f = sweep_file(
            dir.path(),
            &format!("sampler = \"{sampler}\"\ncount = 8\n[sweep.variables]\nh1_mm = {{ range = [75.0, 150.0], points = 4 }}\n"),
        );
        refused(
            &[
                "sweep",
                &f,
                "--backend",
                "cpu",
                "--out",
                dir.path().join("r").to_str().unwrap(),
            ],
            &["`points` of `h1_mm` is for the grid sampler"],
        );
    }
}

#[test]
fn a_grid_whose_points_product_wraps_u64_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let f = sweep_file(
        dir.path(),
        "[sweep.variables]\nh1_mm = { range = [75.0, 150.0], points = 4294967296 }\nw_mm = { range = [15.0, 30.0], points = 4294967296 }\n",
    );
    refused(
        &[
            "sweep",
            &f,
            "--backend",
            "cpu",
            "--out",
            dir.path().join("r").to_str().unwrap(),
        ],
        &["more than 2^64 designs"],
    );
}

#[test]
fn a_chunk_beyond_memory_is_refused_with_the_estimate() {
    refused(
        &[
            "sweep",
            "sweeps/module-h1-w.toml",
            "--backend",
            "cpu",
            "--set",
            "sweep.chunk=1000000000000",
        ],
        &["`sweep.chunk` = 1000000000000 designs", "needs about"],
    );
}

#[test]
fn implausible_values_are_warned_about_not_refused() {
    let o = pamsnake(&[
        "simulate",
        "--set",
        "gait.amplitude_deg=80",
        "--set",
        "sim.duration_s=0.3",
        "--set",
        "sim.settle_s=0.1",
    ]);
    let e = text(&o.stderr);
    assert!(o.status.success(), "{e}");
    assert!(
        e.contains("warning: `gait.amplitude_deg` = 80 is beyond ~60°"),
        "{e}"
    );
    assert!(
        e.contains("is shorter than `sim.settle_s` + one gait period"),
        "{e}"
    );
    let o = pamsnake(&[
        "simulate",
        "--set",
        "gait.frequency_hz=1000",
        "--set",
        "sim.duration_s=0.05",
        "--set",
        "sim.settle_s=0.01",
    ]);
    let e = text(&o.stderr);
    assert!(o.status.success(), "{e}");
    assert!(e.contains("is resolved by only"), "{e}");
}

#[test]
fn a_run_estimated_over_an_hour_is_warned_about_first() {
    use std::io::BufRead;
    let dir = tempfile::tempdir().unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_pamsnake"))
        .args([
            "sweep",
            "sweeps/module-h1-w.toml",
            "--backend",
            "cpu",
            "--set",
            "sweep.points=2000",
            "--out",
            dir.path().join("r").to_str().unwrap(),
        ])
        .stderr(std::process::Stdio::piped())
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let first = std::io::BufReader::new(child.stderr.take().unwrap())
        .lines()
        .next()
        .unwrap()
        .unwrap();
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(
        first.starts_with("warning: this run simulates about") && first.contains("hours"),
        "{first}"
    );
}

/// The step rule used to loop forever (or run 1.8e19 RK4 steps) on absurd
/// masses and steps; every design now has a bounded cost: the stiff
/// integrator's attempts and RK4's grid are both capped by sim.max_steps.
#[test]
fn absurd_steps_and_masses_end_with_a_status_not_a_hang() {
    let base = [
        "simulate",
        "--json",
        "--set",
        "sim.duration_s=1",
        "--set",
        "sim.settle_s=0.5",
    ];
    for (integrator, set) in [
        ("rk4", "robot.m_kg=1e-300"),
        ("rk4", "sim.max_dt_s=1e-300"),
        ("rk4", "sim.dt_s=1e-200"),
        ("rk4", "robot.h1_mm=1e300"),
        ("stiff", "robot.h1_mm=1e300"),
        ("stiff", "robot.m_kg=1e-300"),
    ] {
        let started = std::time::Instant::now();
        let chosen = format!("sim.integrator=\"{integrator}\"");
        let mut args = base.to_vec();
        args.extend(["--set", &chosen, "--set", set]);
        let o = pamsnake(&args);
        assert!(
            o.status.success(),
            "{integrator} {set}: {}",
            text(&o.stderr)
        );
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_ne!(v["status"], "ok", "{integrator} {set}: {v}");
        assert!(v["mean_vt_mm_s"].is_null(), "{integrator} {set}: {v}");
        assert!(
            started.elapsed().as_secs() < 20,
            "{integrator} {set} took too long"
        );
    }
}

/// A sweep checked only its box's corners: designs inside it with settle
/// past the duration, or off the sample grid, came back `ok` with wrong
/// metrics. Every design is now checked, and an invalid one is a row that
/// says `invalid`, never a result.
#[test]
fn swept_designs_that_are_not_valid_scenarios_are_rows_marked_invalid() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("s.toml");
    std::fs::write(
        &p,
        "[sim]\nduration_s = 0.3\nsettle_s = 0.1\n\n[sweep]\nsampler = \"grid\"\npoints = 3\n\n\
         [sweep.variables]\nsettle_s = [0.1, 0.2]\nduration_s = [0.15, 0.25]\n",
    )
    .unwrap();
    let out = dir.path().join("run");
    let o = pamsnake(&["sweep", p.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(
        text(&o.stderr).contains("is invalid and is not simulated"),
        "{}",
        text(&o.stderr)
    );
    let rows = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let mut lines = rows.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (settle, duration, status) = (col("settle_s"), col("duration_s"), col("status"));
    let (mut seen, mut invalid) = (0, 0);
    for line in lines {
        let cells: Vec<&str> = line.split(',').collect();
        let s: f64 = cells[settle].parse().unwrap();
        let d: f64 = cells[duration].parse().unwrap();
        // Both corners are valid; inside the box settle may reach the duration.
        let expected = if s >= d { "invalid" } else { "ok" };
        assert_eq!(cells[status], expected, "settle {s}, duration {d}: {line}");
        seen += 1;
        invalid += usize::from(expected == "invalid");
    }
    assert_eq!((seen, invalid), (9, 3));
}

/// A number for a name-valued key (`sim.integrator = 1`) used to be
/// ignored silently.
#[test]
fn a_number_for_the_integrator_is_refused_not_ignored() {
    refused(
        &["simulate", "--set", "sim.integrator=1"],
        &["`sim.integrator` must be one of", "not the number 1"],
    );
}

/// bench and check skipped the scenario checks: a 1e-9-s bench ran 1 ms
/// and reported it as 1e-9 s; `check --duration-s 1e9` never ended.
#[test]
fn bench_and_check_durations_must_make_valid_designs() {
    refused(
        &[
            "bench",
            "--links",
            "2",
            "--batch",
            "2",
            "--duration-s",
            "1e-9",
            "--rk4-duration-s",
            "0",
        ],
        &["does not make a valid design", "fewer than 3 samples"],
    );
    refused(
        &[
            "check",
            "--backend",
            "cpu",
            "--designs",
            "4",
            "--duration-s",
            "1e9",
        ],
        &["does not make valid designs", "more than 1e9"],
    );
    refused(
        &[
            "check",
            "--backend",
            "cpu",
            "--designs",
            "4",
            "--duration-s",
            "0.3333",
        ],
        &["whole numbers of samples"],
    );
}

/// A recorded gait in `dir` (a 0.8-s sine of one joint) and its scenario.
fn recorded_scenario(dir: &std::path::Path, extra: &str) -> String {
    let mut csv = String::from("t,phi\n");
    for i in 0..=16 {
        let t = i as f64 * 0.05;
        csv.push_str(&format!(
            "{t},{}\n",
            15.0 * (2.5 * std::f64::consts::PI * t).sin()
        ));
    }
    std::fs::write(dir.join("g.csv"), csv).unwrap();
    let p = dir.join("rec.toml");
    std::fs::write(
        &p,
        format!("[sim]\nduration_s = 0.2\nsettle_s = 0.05\n\n[gait]\nkind = \"recorded\"\nfile = \"g.csv\"\ncolumns = {{ t_s = \"t\", phi1_deg = \"phi\" }}\nrepeat = true\nperiod_s = 0.8\nharmonics = 2\n{extra}"),
    )
    .unwrap();
    p.to_str().unwrap().to_string()
}

#[test]
fn an_endless_input_file_is_refused_not_read_into_memory() {
    // A device never ends: refused at once, before reading (issue 26).
    refused(
        &["simulate", "/dev/zero"],
        &["/dev/zero", "a device, not a regular file"],
    );
    let dir = tempfile::tempdir().unwrap();
    let f = recorded_scenario(dir.path(), "");
    let text = std::fs::read_to_string(&f)
        .unwrap()
        .replace("file = \"g.csv\"", "file = \"/dev/zero\"");
    std::fs::write(&f, text).unwrap();
    refused(&["simulate", &f], &["/dev/zero", "a device"]);
    // A regular file past the cap (sparse: nothing is written) is read no further.
    let huge = dir.path().join("huge.toml");
    std::fs::File::create(&huge)
        .unwrap()
        .set_len((256 << 20) + 1)
        .unwrap();
    refused(
        &["simulate", huge.to_str().unwrap()],
        &["huge.toml", "more than 256 MiB"],
    );
}

#[test]
fn sine_gait_values_that_overflow_or_make_no_sense_are_refused() {
    let short = ["--set", "sim.duration_s=0.2", "--set", "sim.settle_s=0.05"];
    for (set, wanted) in [
        (
            "gait.wave_phase_deg=1e308",
            "`gait.wave_phase_deg` must lie within ±360",
        ),
        (
            "gait.amplitude_deg=1e308",
            "`gait.amplitude_deg` must lie within ±180",
        ),
        (
            "gait.amplitude_deg=-200",
            "`gait.amplitude_deg` must lie within ±180, not -200",
        ),
        (
            "gait.frequency_hz=1e200",
            "`gait.frequency_hz` must lie within ±1000, not 1e200",
        ),
    ] {
        let mut args = vec!["simulate", "--set", set];
        args.extend(short);
        refused(&args, &[wanted]);
    }
    // The bounds themselves run.
    let o = pamsnake(&[
        "simulate",
        "--set",
        "gait.amplitude_deg=180",
        "--set",
        "gait.wave_phase_deg=-360",
        "--set",
        "sim.duration_s=0.2",
        "--set",
        "sim.settle_s=0.05",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
}

#[test]
fn a_sine_key_on_a_recorded_gait_is_refused_not_ignored() {
    let dir = tempfile::tempdir().unwrap();
    let f = recorded_scenario(dir.path(), "");
    refused(
        &["simulate", &f, "--set", "gait.frequency_hz=3"],
        &["`gait.frequency_hz` belongs to the sine gait", "recorded"],
    );
    let study = recorded_scenario(
        dir.path(),
        "\n[search]\ngenerations = 2\n[search.variables]\namplitude_deg = [5.0, 40.0]\nh1_mm = [90.0, 120.0]\n",
    );
    refused(
        &[
            "optimize",
            &study,
            "--backend",
            "cpu",
            "--out",
            dir.path().join("o").to_str().unwrap(),
        ],
        &[
            "`amplitude_deg` belongs to the sine gait",
            "would change nothing",
        ],
    );
}

#[test]
fn swept_ranges_that_cannot_be_sampled_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r");
    let out = out.to_str().unwrap();
    let f = sweep_file(
        dir.path(),
        "points = 3\n[sweep.variables]\nlinks = [2.5, 3.5]\n",
    );
    refused(
        &["sweep", &f, "--backend", "cpu", "--out", out],
        &["`links` is a whole number", "[2.5, 3.5]"],
    );
    let f = sweep_file(
        dir.path(),
        "points = 3\n[sweep.variables]\namplitude_deg = [-1e308, 1e308]\n",
    );
    refused(
        &["sweep", &f, "--backend", "cpu", "--out", out],
        &["`amplitude_deg`'s range", "too wide"],
    );
    assert!(
        !dir.path().join("r").exists(),
        "nothing is written for a refused sweep"
    );
}

#[test]
fn an_optimisation_with_no_feasible_design_exits_3() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    // Ten steps end every design with step_limit: nothing is feasible.
    let o = pamsnake(&[
        "optimize",
        "--backend",
        "cpu",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
        "--set",
        "sim.max_steps=10",
        "--set",
        "search.generations=2",
        "--set",
        "search.population=6",
        "--set",
        "search.polish=false",
    ]);
    let e = text(&o.stderr);
    assert_eq!(o.status.code(), Some(3), "{e}");
    assert!(e.contains("no feasible design in"), "{e}");
    // The outputs are written, to look at.
    assert!(out.join("evaluations.csv").exists() && out.join("table.md").exists());
}
