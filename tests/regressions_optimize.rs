//! Regressions of issue 10 in `pamsnake optimize`: outputs that lost or
//! misreported results, counts that wrapped, signals that lost the summary.

use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_pamsnake"))
}

/// Exit 2 with `message` on stderr.
fn refused(o: &std::process::Output, message: &str) {
    let e = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains(message), "{message:?} not in {e}");
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// The paper study cut down to about a second.
const SMALL: [&str; 12] = [
    "--set",
    "sim.duration_s=0.6",
    "--set",
    "sim.settle_s=0.15",
    "--set",
    "search.generations=3",
    "--set",
    "search.polish_generations=2",
    "--set",
    "search.population=8",
    "--backend",
    "cpu",
];

fn optimize(out: &Path, extra: &[&str]) -> Output {
    bin()
        .args(["optimize", "--quiet", "--out", out.to_str().unwrap()])
        .args(extra)
        .output()
        .unwrap()
}

/// Lines in a file so far (0 while it does not exist).
fn lines(path: &Path) -> usize {
    std::fs::read(path)
        .map(|t| t.iter().filter(|&&b| b == b'\n').count())
        .unwrap_or(0)
}

/// Rows of a CSV file by the value of their `index` column.
fn rows(path: &Path) -> (csv::StringRecord, Vec<csv::StringRecord>) {
    let mut r = csv::Reader::from_path(path).unwrap();
    let h = r.headers().unwrap().clone();
    (h, r.records().map(Result::unwrap).collect())
}

/// Every row of `file` equals the row of evaluations.csv its `index` names.
fn joins_with_evaluations(dir: &Path, file: &str) {
    let (h, evals) = rows(&dir.join("evaluations.csv"));
    let (h2, picked) = rows(&dir.join(file));
    assert_eq!(h, h2);
    let col = h.iter().position(|c| c == "index").unwrap();
    assert!(!picked.is_empty());
    for row in &picked {
        let i: usize = row[col].parse().unwrap();
        assert_eq!(&evals[i][col], &row[col], "evaluations.csv out of order");
        assert_eq!(&evals[i], row, "{file}: index {i} names another design");
    }
}

#[test]
fn best_csv_index_is_the_evaluations_index() {
    let dir = tempfile::tempdir().unwrap();
    let o = optimize(dir.path(), &SMALL);
    assert!(o.status.success(), "{}", text(&o.stderr));
    joins_with_evaluations(dir.path(), "best.csv");
}

#[test]
fn pareto_csv_index_is_the_evaluations_index() {
    let dir = tempfile::tempdir().unwrap();
    let o = optimize(
        dir.path(),
        &[
            "sweeps/pareto-speed-energy.toml",
            "--set",
            "sim.duration_s=0.6",
            "--set",
            "sim.settle_s=0.15",
            "--set",
            "search.generations=3",
            "--set",
            "search.population=12",
            "--backend",
            "cpu",
        ],
    );
    assert!(o.status.success(), "{}", text(&o.stderr));
    joins_with_evaluations(dir.path(), "pareto.csv");
}

#[test]
fn optimize_into_a_used_out_is_refused_without_force() {
    let dir = tempfile::tempdir().unwrap();
    assert!(optimize(dir.path(), &SMALL).status.success());
    let before = std::fs::read(dir.path().join("evaluations.csv")).unwrap();
    let o = optimize(dir.path(), &SMALL);
    refused(&o, "already holds files");
    assert_eq!(
        std::fs::read(dir.path().join("evaluations.csv")).unwrap(),
        before
    );
    let mut forced = SMALL.to_vec();
    forced.push("--force");
    assert!(optimize(dir.path(), &forced).status.success());
}

#[test]
fn generations_beyond_u32_are_refused_not_wrapped() {
    let dir = tempfile::tempdir().unwrap();
    let o = optimize(dir.path(), &["--set", "search.generations=4294967297"]);
    refused(
        &o,
        "`search.generations` = 4294967297 is more than the maximum",
    );
}

#[test]
fn a_population_beyond_memory_is_refused_with_the_estimate() {
    let dir = tempfile::tempdir().unwrap();
    let o = optimize(dir.path(), &["--set", "search.population=1000000000"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
    let e = text(&o.stderr);
    assert!(e.contains("needs about") && e.contains("of memory"), "{e}");
}

#[test]
fn a_negative_seed_says_what_is_wrong() {
    let dir = tempfile::tempdir().unwrap();
    let o = optimize(dir.path(), &["--seed", "-1"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o.stderr).contains("--seed must be a whole number from 0"),
        "{}",
        text(&o.stderr)
    );
}

/// A study that runs for minutes unless stopped.
fn long_run(out: &Path) -> std::process::Child {
    bin()
        .args(["optimize", "--out", out.to_str().unwrap()])
        .args([
            "--set",
            "sim.duration_s=0.6",
            "--set",
            "sim.settle_s=0.15",
            "--set",
            "search.generations=100000",
            "--set",
            "search.population=8",
            "--backend",
            "cpu",
            "--threads",
            "1",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn wait_for_lines(path: &Path, n: usize) {
    let start = Instant::now();
    while std::fs::read_to_string(path).map_or(0, |t| t.lines().count()) < n {
        assert!(start.elapsed() < Duration::from_secs(60), "no progress");
        std::thread::sleep(Duration::from_millis(10));
    }
}

#[test]
fn sigint_of_optimize_writes_the_summary_and_exits_130() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let child = long_run(&out);
    wait_for_lines(&out.join("evaluations.csv"), 12);
    Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(130), "{}", text(&o.stderr));
    assert!(
        text(&o.stderr).contains("interrupted after generation"),
        "{}",
        text(&o.stderr)
    );
    for f in ["best.csv", "table.md", "run.json"] {
        assert!(out.join(f).exists(), "missing {f}");
    }
    let run: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("run.json")).unwrap()).unwrap();
    assert_eq!(run["interrupted"], true);
    joins_with_evaluations(&out, "best.csv");
}

#[test]
fn evaluations_csv_ends_on_a_whole_line_after_sigkill() {
    let dir = tempfile::tempdir().unwrap();
    for k in 0..4 {
        let out = dir.path().join(format!("run{k}"));
        let mut child = long_run(&out);
        // Past the 8 KiB a block-buffered writer would have torn.
        let start = Instant::now();
        while std::fs::metadata(out.join("evaluations.csv")).map_or(0, |m| m.len()) < 9000 + 700 * k
        {
            assert!(start.elapsed() < Duration::from_secs(60), "no progress");
            std::thread::sleep(Duration::from_millis(5));
        }
        std::thread::sleep(Duration::from_millis(37 * k));
        child.kill().unwrap();
        child.wait().unwrap();
        let t = std::fs::read(out.join("evaluations.csv")).unwrap();
        assert_eq!(t.last(), Some(&b'\n'), "torn last line after kill {k}");
        // Every line is a whole record.
        let (h, records) = rows(&out.join("evaluations.csv"));
        assert!(records.iter().all(|r| r.len() == h.len()));
    }
}

/// A study of a few seconds, resumable.
const RESUMABLE: [&str; 14] = [
    "--set",
    "sim.duration_s=0.6",
    "--set",
    "sim.settle_s=0.15",
    "--set",
    "search.generations=28",
    "--set",
    "search.polish_generations=4",
    "--set",
    "search.population=8",
    "--backend",
    "cpu",
    "--threads",
    "1",
];

#[test]
fn optimize_resumed_after_repeated_sigkill_writes_the_same_evaluations() {
    let dir = tempfile::tempdir().unwrap();
    let whole = dir.path().join("whole");
    let o = optimize(&whole, &RESUMABLE);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let total = lines(&whole.join("evaluations.csv"));
    let out = dir.path().join("killed");
    let mut rng = pamsnake::rng::Rng::new(10);
    let mut kills = 0;
    let mut first = true;
    loop {
        let mut c = bin();
        c.args(["optimize", "--quiet", "--out", out.to_str().unwrap()])
            .args(RESUMABLE)
            .stdout(Stdio::null())
            .stderr(Stdio::piped());
        if !first {
            c.arg("--resume");
        }
        first = false;
        // Kills timed by the run's own progress, not by a clock measured on
        // another run (a busy machine slows one and not the other): a
        // random 1–16 evaluations after this run's first new one, so kills
        // land in the replay, mid-generation and mid-write. Near the end
        // the run is left to finish.
        let before = lines(&out.join("evaluations.csv"));
        let near_end = before + 24 >= total;
        let target = before + 1 + rng.below(16);
        let mut child = c.spawn().unwrap();
        while !near_end
            && lines(&out.join("evaluations.csv")) < target
            && child.try_wait().unwrap().is_none()
        {
            std::thread::sleep(Duration::from_millis(1));
        }
        if near_end || child.try_wait().unwrap().is_some() {
            let o = child.wait_with_output().unwrap();
            assert!(o.status.success(), "{}", text(&o.stderr));
            break;
        }
        child.kill().unwrap(); // SIGKILL
        child.wait().unwrap();
        kills += 1;
        assert!(kills < 400, "no progress across kills");
    }
    eprintln!("{kills} kills landed mid-run");
    assert!(kills >= 10, "only {kills} kills landed mid-run");
    for f in ["evaluations.csv", "progress.csv", "best.csv"] {
        assert!(
            std::fs::read(out.join(f)).unwrap() == std::fs::read(whole.join(f)).unwrap(),
            "{f} after {kills} kills differs from an uninterrupted run"
        );
    }
}

#[test]
fn optimize_resume_after_sigint_continues_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let whole = dir.path().join("whole");
    assert!(optimize(&whole, &RESUMABLE).status.success());
    let out = dir.path().join("run");
    let child = bin()
        .args(["optimize", "--out", out.to_str().unwrap()])
        .args(RESUMABLE)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_for_lines(&out.join("evaluations.csv"), 30);
    Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    let o = child.wait_with_output().unwrap();
    if o.status.success() {
        return; // finished before the signal
    }
    assert_eq!(o.status.code(), Some(130), "{}", text(&o.stderr));
    let e = text(&o.stderr);
    let command = e
        .lines()
        .find_map(|l| l.split("continue with: ").nth(1))
        .unwrap_or_else(|| panic!("{e}"));
    assert!(
        command.contains("--resume") && command.contains("search.generations=28"),
        "{command}"
    );
    let o = optimize(&out, &[&RESUMABLE[..], &["--resume"]].concat());
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(
        std::fs::read(out.join("evaluations.csv")).unwrap(),
        std::fs::read(whole.join("evaluations.csv")).unwrap()
    );
    // Another study in the same folder is refused.
    let mut other = RESUMABLE.to_vec();
    other.extend(["--resume", "--seed", "7"]);
    let o = optimize(&out, &other);
    refused(&o, "holds a run of a different study");
}

#[test]
fn optimize_resume_refuses_an_altered_evaluations_csv() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    assert!(optimize(&out, &SMALL).status.success());
    let p = out.join("evaluations.csv");
    let mut t = std::fs::read(&p).unwrap();
    let at = t.len() / 2;
    t[at] = if t[at] == b'1' { b'2' } else { b'1' };
    std::fs::write(&p, &t).unwrap();
    let o = optimize(&out, &[&SMALL[..], &["--resume"]].concat());
    refused(&o, "have changed since");
    assert_eq!(std::fs::read(&p).unwrap(), t, "the file was changed");
}

fn edit_checkpoint(dir: &Path, edit: impl FnOnce(&mut serde_json::Value)) {
    let p = dir.join("checkpoint.json");
    let mut cp: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
    edit(&mut cp);
    std::fs::write(&p, cp.to_string()).unwrap();
}

#[test]
fn optimize_resume_refuses_a_checkpoint_with_other_generations_than_its_files() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    assert!(optimize(&out, &SMALL).status.success());
    let files: Vec<Vec<u8>> = ["evaluations.csv", "progress.csv"]
        .iter()
        .map(|f| std::fs::read(out.join(f)).unwrap())
        .collect();
    let good = std::fs::read_to_string(out.join("checkpoint.json")).unwrap();
    let cp: serde_json::Value = serde_json::from_str(&good).unwrap();
    let generations = cp["generations"].as_array().unwrap().len();
    assert!(generations >= 4, "{generations} generations");
    // Fewer generations than the files hold (the bytes and checksums still
    // valid) would run the rest again and write their indices twice; more
    // would replay evaluations that are not in the files.
    for edit in ["fewer", "more"] {
        std::fs::write(out.join("checkpoint.json"), &good).unwrap();
        edit_checkpoint(&out, |cp| {
            let g = cp["generations"].as_array_mut().unwrap();
            if edit == "fewer" {
                g.truncate(2);
            } else {
                let last = g.last().unwrap().clone();
                g.push(last);
            }
        });
        let o = optimize(&out, &[&SMALL[..], &["--resume"]].concat());
        refused(&o, "checkpoint.json is damaged");
        assert!(
            text(&o.stderr).contains("evaluations.csv, but those bytes hold"),
            "{}",
            text(&o.stderr)
        );
        for (f, before) in ["evaluations.csv", "progress.csv"].iter().zip(&files) {
            assert_eq!(
                &std::fs::read(out.join(f)).unwrap(),
                before,
                "{f} changed ({edit})"
            );
        }
    }
    // A generation moved between two recorded ones keeps the count but not
    // the generations the rows say.
    std::fs::write(out.join("checkpoint.json"), &good).unwrap();
    edit_checkpoint(&out, |cp| {
        let g = cp["generations"].as_array_mut().unwrap();
        let moved = g[0].as_array_mut().unwrap().pop().unwrap();
        g[1].as_array_mut().unwrap().push(moved);
    });
    let o = optimize(&out, &[&SMALL[..], &["--resume"]].concat());
    refused(&o, "where generation 2 belongs");
    // The true checkpoint resumes and writes nothing twice.
    std::fs::write(out.join("checkpoint.json"), &good).unwrap();
    let o = optimize(&out, &[&SMALL[..], &["--resume"]].concat());
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(
        std::fs::read(out.join("evaluations.csv")).unwrap(),
        files[0]
    );
}

#[test]
fn optimize_resume_refuses_a_checkpoint_covering_no_bytes_of_its_generations() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    assert!(optimize(&out, &SMALL).status.success());
    let before = std::fs::read(out.join("evaluations.csv")).unwrap();
    edit_checkpoint(&out, |cp| cp["evaluations_bytes"] = 0.into());
    let o = optimize(&out, &[&SMALL[..], &["--resume"]].concat());
    refused(&o, "checkpoint.json is damaged");
    assert_eq!(std::fs::read(out.join("evaluations.csv")).unwrap(), before);
}
