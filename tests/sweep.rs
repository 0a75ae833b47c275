//! Sweeps end to end: outputs and heatmaps; nothing lost or duplicated when
//! a real sweep process is killed with SIGKILL at random moments and
//! resumed; SIGINT stops cleanly between chunks; a changed study is refused
//! on resume; shards merge back into the unsharded result.

use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::Duration;

use pamsnake::rng::Rng;

const STUDY: &str = "sweeps/module-h1-w.toml";
/// Short simulations and small chunks: many chunks in about a second.
const FAST: [&str; 6] = [
    "--set",
    "sim.duration_s=0.4",
    "--set",
    "sim.settle_s=0.1",
    "--backend",
    "cpu",
];

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_pamsnake"))
}

fn sweep(out: &Path, extra: &[&str]) -> Output {
    let mut c = bin();
    c.args(["sweep", STUDY, "--out", out.to_str().unwrap()])
        .args(FAST)
        .args(extra);
    c.output().unwrap()
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn results(dir: &Path) -> String {
    std::fs::read_to_string(dir.join("results.csv")).unwrap()
}

fn with_chunk(dir: &Path, chunk: u32) -> String {
    // A copy of the study with a smaller chunk, so kills land mid-run.
    let text = std::fs::read_to_string(STUDY)
        .unwrap()
        .replace("chunk = 32", &format!("chunk = {chunk}"));
    let p = dir.join("study.toml");
    std::fs::write(&p, text).unwrap();
    p.to_str().unwrap().to_string()
}

#[test]
fn a_sweep_writes_rows_and_heatmaps() {
    let dir = tempfile::tempdir().unwrap();
    let o = sweep(dir.path(), &[]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let mut r = csv::Reader::from_path(dir.path().join("results.csv")).unwrap();
    let header: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
    // Each row ends with how its design ended and what it cost.
    let outcome = &header[header.len() - pamsnake::report::OUTCOME_COLUMNS.len()..];
    assert_eq!(outcome, pamsnake::report::OUTCOME_COLUMNS);
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let (status, integrator, steps) = (col("status"), col("integrator"), col("steps"));
    let rows: Vec<csv::StringRecord> = r.records().map(Result::unwrap).collect();
    assert_eq!(rows.len(), 121);
    assert!(rows
        .iter()
        .enumerate()
        .all(|(i, row)| row[0] == i.to_string()));
    let skipped = rows.iter().filter(|r| &r[status] == "skipped").count();
    assert_eq!(skipped, 11, "h1 = 75 mm puts h2 = 40.7 mm above h1/2");
    // Every other design ran to the end with the stiff default.
    for row in rows.iter().filter(|r| &r[status] != "skipped") {
        assert_eq!((&row[status], &row[integrator]), ("ok", "stiff"));
        assert!(row[steps].parse::<u64>().unwrap() > 0);
    }
    for row in rows.iter().filter(|r| &r[status] == "skipped") {
        assert!(row[integrator].is_empty() && row[steps].is_empty());
    }
    let m = std::fs::read_to_string(dir.path().join("heatmap_mean_vt_max_h1_mm_w_mm.csv")).unwrap();
    let lines: Vec<&str> = m.lines().collect();
    assert_eq!(lines.len(), 12, "a header and 11 rows of w");
    assert!(lines[0].starts_with("w_mm\\h1_mm,75.0,82.5"));
    // On a 2-variable grid each cell is exactly one design's value.
    let cell: f64 = lines[1].split(',').nth(11).unwrap().parse().unwrap();
    let design = rows
        .iter()
        .find(|r| r[1].parse::<f64>().unwrap() == 150.0 && r[2].parse::<f64>().unwrap() == 15.0)
        .unwrap();
    assert_eq!(cell, design[3].parse::<f64>().unwrap());
    assert!(dir
        .path()
        .join("heatmap_mean_vt_max_h1_mm_w_mm.png")
        .exists());
}

/// Longer simulations for the kill test: about two seconds in all.
const SLOWER: [&str; 6] = [
    "--set",
    "sim.duration_s=1.2",
    "--set",
    "sim.settle_s=0.1",
    "--backend",
    "cpu",
];

/// Rows in `results.csv` so far (0 while it does not exist).
fn rows_written(dir: &Path) -> usize {
    std::fs::read_to_string(dir.join("results.csv"))
        .map(|t| t.lines().count().saturating_sub(1))
        .unwrap_or(0)
}

#[test]
fn sigkill_at_random_moments_loses_and_duplicates_nothing() {
    // Kills are timed by the run's own progress, not by a clock measured on
    // another run: on a fast or a busy machine alike, each run is killed a
    // random 1–4 chunks plus a random fraction of a chunk after it started
    // writing, so kills land mid-chunk, mid-write and between chunks.
    const CHUNK: usize = 3;
    const TOTAL: usize = 121;
    let work = tempfile::tempdir().unwrap();
    let study = with_chunk(work.path(), CHUNK as u32);
    let reference = work.path().join("reference");
    let o = bin()
        .args(["sweep", &study, "--out", reference.to_str().unwrap()])
        .args(SLOWER)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    let out = work.path().join("killed");
    let mut rng = Rng::new(2026);
    let mut kills = 0;
    for attempt in 0..60 {
        let before = rows_written(&out);
        if before + 5 * CHUNK >= TOTAL {
            break; // too little left to kill a run mid-way
        }
        let mut c = bin();
        c.args(["sweep", &study, "--out", out.to_str().unwrap()])
            .args(SLOWER)
            .stdout(Stdio::null())
            .stderr(Stdio::null());
        if attempt > 0 {
            c.arg("--resume");
        }
        let mut child = c.spawn().unwrap();
        let target = before + CHUNK * (1 + rng.below(4));
        let started = std::time::Instant::now();
        while rows_written(&out) < target && child.try_wait().unwrap().is_none() {
            std::thread::sleep(Duration::from_millis(1));
        }
        // Up to one more chunk's worth of time (as long as it took so far
        // per chunk), so the kill falls anywhere inside the next chunk.
        let per_chunk = started.elapsed().as_secs_f64() / (1 + (target - before) / CHUNK) as f64;
        std::thread::sleep(Duration::from_secs_f64(rng.range(0.0, per_chunk)));
        if child.try_wait().unwrap().is_none() {
            child.kill().unwrap(); // SIGKILL
            kills += 1;
        }
        if child.wait().unwrap().success() {
            break;
        }
    }
    eprintln!("{kills} kills landed mid-run");
    assert!(kills >= 3, "only {kills} kills landed mid-run");
    // A last resume finishes whatever is left (and is a no-op if complete).
    let o = bin()
        .args(["sweep", &study, "--out", out.to_str().unwrap(), "--resume"])
        .args(SLOWER)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(
        results(&out),
        results(&reference),
        "results.csv after {kills} kills differs from an uninterrupted run"
    );
}

#[test]
fn sigint_finishes_the_chunk_and_leaves_a_resumable_run() {
    let work = tempfile::tempdir().unwrap();
    let study = with_chunk(work.path(), 3);
    let started = std::time::Instant::now();
    let o = bin()
        .args([
            "sweep",
            &study,
            "--out",
            work.path().join("timing").to_str().unwrap(),
        ])
        .args(SLOWER)
        .output()
        .unwrap();
    assert!(o.status.success());
    let full = started.elapsed();
    let out = work.path().join("run");
    let child = bin()
        .args(["sweep", &study, "--out", out.to_str().unwrap()])
        .args(SLOWER)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(full / 3);
    let _ = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status();
    let o = child.wait_with_output().unwrap();
    if o.status.success() {
        return; // finished before the signal: nothing to check on this machine
    }
    assert_eq!(o.status.code(), Some(130), "{}", text(&o.stderr));
    assert!(text(&o.stderr).contains("--resume"), "{}", text(&o.stderr));
    let done = results(&out).lines().count() - 1;
    assert!(
        done.is_multiple_of(3) && done < 121,
        "{done} rows: not whole chunks"
    );
    let o = bin()
        .args(["sweep", &study, "--out", out.to_str().unwrap(), "--resume"])
        .args(SLOWER)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(results(&out), results(&work.path().join("timing")));
}

#[test]
fn resume_refuses_a_changed_study_and_a_used_folder() {
    let work = tempfile::tempdir().unwrap();
    let out = work.path().join("run");
    assert!(sweep(&out, &[]).status.success());
    let o = sweep(&out, &[]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("--resume"), "{}", text(&o.stderr));
    let o = sweep(&out, &["--resume", "--set", "ground.mu_b=0.2"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("changed"), "{}", text(&o.stderr));
}

#[test]
fn shards_merge_into_the_unsharded_result() {
    let work = tempfile::tempdir().unwrap();
    let whole = work.path().join("whole");
    assert!(sweep(&whole, &[]).status.success());
    let mut dirs = Vec::new();
    for i in 0..3 {
        let d = work.path().join(format!("shard{i}"));
        let o = sweep(&d, &["--shard", &format!("{i}/3")]);
        assert!(o.status.success(), "{}", text(&o.stderr));
        dirs.push(d.to_str().unwrap().to_string());
    }
    let merged = work.path().join("merged");
    let mut args = vec!["merge".to_string()];
    args.extend(dirs.iter().cloned());
    args.extend(["--out".into(), merged.to_str().unwrap().into()]);
    let o = bin().args(&args).output().unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(results(&merged), results(&whole));
    assert!(merged.join("heatmap_mean_vt_max_h1_mm_w_mm.png").exists());
    // A missing shard is reported, not hidden.
    let o = bin()
        .args([
            "merge",
            &dirs[0],
            &dirs[2],
            "--out",
            work.path().join("partial").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(
        text(&o.stderr).contains("40 missing"),
        "{}",
        text(&o.stderr)
    );
    // Shards of different studies are refused.
    let other = work.path().join("other");
    assert!(
        sweep(&other, &["--shard", "1/3", "--set", "ground.mu_n=0.4"])
            .status
            .success()
    );
    let o = bin()
        .args([
            "merge",
            &dirs[0],
            other.to_str().unwrap(),
            "--out",
            work.path().join("bad").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o.stderr).contains("different study"),
        "{}",
        text(&o.stderr)
    );
}

#[test]
fn bad_sweep_files_are_clear_errors() {
    let work = tempfile::tempdir().unwrap();
    let cases = [
        ("[sweep]\nsampler = \"grid\"\n[sweep.variables]\nh1 = [75.0, 150.0]\n", "unknown variable `h1`"),
        ("[sweep]\nsampler = \"lhs\"\n[sweep.variables]\nh1_mm = [75.0, 150.0]\n", "needs `count`"),
        ("[sweep]\nsamplr = \"grid\"\n[sweep.variables]\nh1_mm = [75.0, 150.0]\n", "did you mean `sampler`"),
        ("[sweep]\n[sweep.variables]\nh1_mm = [150.0, 75.0]\n", "inverted"),
        ("[sweep]\n[sweep.variables]\nh1_mm = [75.0, 150.0]\n[[sweep.heatmap]]\nx = \"h1_mm\"\ny = \"w_mm\"\n", "not a swept variable"),
    ];
    for (body, needle) in cases {
        let p = work.path().join("s.toml");
        std::fs::write(&p, body).unwrap();
        let o = bin()
            .args([
                "sweep",
                p.to_str().unwrap(),
                "--out",
                work.path().join("o").to_str().unwrap(),
            ])
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{body}");
        assert!(
            text(&o.stderr).contains(needle),
            "{body}: {}",
            text(&o.stderr)
        );
    }
    let o = bin()
        .args(["sweep", STUDY, "--shard", "3/3"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn sweep_keys_can_be_set_from_the_command_line() {
    let dir = tempfile::tempdir().unwrap();
    let o = bin()
        .args([
            "sweep",
            "sweeps/friction-mub-mun.toml",
            "--set",
            "sweep.count=6",
            "--set",
            "sweep.chunk=4",
            "--out",
            dir.path().to_str().unwrap(),
        ])
        .args(FAST)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(results(dir.path()).lines().count(), 7);
}
