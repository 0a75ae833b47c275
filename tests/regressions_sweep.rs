//! Regressions of issue 10 in sweeps and merges: data lost or results wrong
//! when resuming, merging or interrupting.

use std::path::Path;
use std::process::{Command, Output, Stdio};

const STUDY: &str = "sweeps/module-h1-w.toml";
/// Tiny designs: the 121-design grid in well under a second.
const FAST: [&str; 6] = [
    "--set",
    "sim.duration_s=0.2",
    "--set",
    "sim.settle_s=0.05",
    "--backend",
    "cpu",
];

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_pamsnake"))
}

fn sweep(out: &Path, extra: &[&str]) -> Output {
    bin()
        .args(["sweep", STUDY, "--out", out.to_str().unwrap()])
        .args(FAST)
        .args(extra)
        .output()
        .unwrap()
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

fn indices(dir: &Path) -> Vec<u64> {
    let mut r = csv::Reader::from_path(dir.join("results.csv")).unwrap();
    let col = r
        .headers()
        .unwrap()
        .iter()
        .position(|c| c == "index")
        .unwrap();
    r.records()
        .map(|x| x.unwrap()[col].parse().unwrap())
        .collect()
}

/// Edits checkpoint.json to look like a run stopped after `rows` rows (the
/// state a Ctrl-C leaves), truncating results.csv to match.
fn stop_after(dir: &Path, rows: usize) {
    let results = std::fs::read(dir.join("results.csv")).unwrap();
    let mut cut = 0;
    let mut lines = 0;
    for (i, &b) in results.iter().enumerate() {
        if b == b'\n' {
            lines += 1;
            if lines == rows + 1 {
                cut = i + 1;
                break;
            }
        }
    }
    let kept = &results[..cut];
    std::fs::write(dir.join("results.csv"), kept).unwrap();
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in kept {
        h ^= b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    let p = dir.join("checkpoint.json");
    let mut cp: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
    cp["rows"] = rows.into();
    cp["results_bytes"] = cut.into();
    cp["results_fnv"] = format!("{h:016x}").into();
    cp["complete"] = false.into();
    std::fs::write(&p, cp.to_string()).unwrap();
}

#[test]
fn merge_into_one_of_its_inputs_is_refused_and_leaves_it_whole() {
    let work = tempfile::tempdir().unwrap();
    let run = work.path().join("run");
    assert!(sweep(&run, &[]).status.success());
    let before = std::fs::read(run.join("results.csv")).unwrap();
    let o = bin()
        .args([
            "merge",
            run.to_str().unwrap(),
            "--out",
            run.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    refused(&o, "is one of the folders being merged");
    assert_eq!(std::fs::read(run.join("results.csv")).unwrap(), before);
}

#[test]
fn merge_of_a_damaged_header_is_an_error_not_a_panic() {
    let work = tempfile::tempdir().unwrap();
    let run = work.path().join("run");
    assert!(sweep(&run, &[]).status.success());
    let p = run.join("results.csv");
    let t = std::fs::read_to_string(&p).unwrap();
    let damaged = t.replacen("h1_mm", "h1_m#", 1);
    std::fs::write(&p, damaged).unwrap();
    let o = bin()
        .args([
            "merge",
            run.to_str().unwrap(),
            "--out",
            work.path().join("m").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    refused(&o, "damaged or foreign header");
}

#[test]
fn resume_with_another_chunk_size_duplicates_no_rows() {
    let work = tempfile::tempdir().unwrap();
    let run = work.path().join("run");
    assert!(sweep(&run, &["--set", "sweep.chunk=10"]).status.success());
    stop_after(&run, 20);
    let o = sweep(&run, &["--resume", "--set", "sweep.chunk=7"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(indices(&run), (0..121).collect::<Vec<u64>>());
}

#[test]
fn resume_without_set_uses_the_runs_own_options() {
    let work = tempfile::tempdir().unwrap();
    let run = work.path().join("run");
    let whole = work.path().join("whole");
    let extra = ["--set", "sweep.chunk=10", "--set", "ground.mu_b=0.2"];
    assert!(sweep(&whole, &extra).status.success());
    assert!(sweep(&run, &extra).status.success());
    stop_after(&run, 30);
    // As a user would type it, without the run's --set options.
    let o = bin()
        .args(["sweep", STUDY, "--out", run.to_str().unwrap(), "--resume"])
        .args(["--backend", "cpu"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(
        std::fs::read(run.join("results.csv")).unwrap(),
        std::fs::read(whole.join("results.csv")).unwrap()
    );
}

#[test]
fn the_printed_resume_command_repeats_every_set_option() {
    let work = tempfile::tempdir().unwrap();
    let run = work.path().join("run");
    let mut child = bin()
        .args(["sweep", STUDY, "--out", run.to_str().unwrap()])
        .args([
            "--set",
            "sweep.chunk=1",
            "--set",
            "sim.duration_s=0.6",
            "--set",
            "sim.settle_s=0.05",
            "--backend",
            "cpu",
            "--threads",
            "1",
        ])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Wait for the first rows, then interrupt.
    let start = std::time::Instant::now();
    while std::fs::read_to_string(run.join("results.csv")).map_or(0, |t| t.lines().count()) < 3 {
        assert!(start.elapsed().as_secs() < 30, "no rows written");
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    let status = child.wait().unwrap();
    let mut err = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
    if status.success() {
        return; // finished before the signal
    }
    assert_eq!(status.code(), Some(130), "{err}");
    let line = err
        .lines()
        .find(|l| l.contains("continue with: "))
        .unwrap_or_else(|| panic!("{err}"));
    let command = line.split("continue with: ").nth(1).unwrap();
    for opt in [
        "sweep.chunk=1",
        "sim.duration_s=0.6",
        "sim.settle_s=0.05",
        "--resume",
    ] {
        assert!(command.contains(opt), "{opt} missing from {command}");
    }
}

#[test]
fn resume_refuses_a_shorter_results_csv() {
    let work = tempfile::tempdir().unwrap();
    let run = work.path().join("run");
    assert!(sweep(&run, &["--set", "sweep.chunk=10"]).status.success());
    stop_after(&run, 40);
    let p = run.join("results.csv");
    let t = std::fs::read(&p).unwrap();
    std::fs::write(&p, &t[..t.len() - 50]).unwrap();
    let o = sweep(&run, &["--resume"]);
    refused(&o, "rows were lost");
    assert_eq!(
        std::fs::read(&p).unwrap(),
        &t[..t.len() - 50],
        "file changed"
    );
    assert!(!std::fs::read(&p).unwrap().contains(&0u8), "NUL padding");
}

#[test]
fn resume_refuses_a_deleted_results_csv() {
    let work = tempfile::tempdir().unwrap();
    let run = work.path().join("run");
    assert!(sweep(&run, &["--set", "sweep.chunk=10"]).status.success());
    stop_after(&run, 40);
    std::fs::remove_file(run.join("results.csv")).unwrap();
    let o = sweep(&run, &["--resume"]);
    refused(&o, "rows were lost");
}

#[test]
fn resume_refuses_an_altered_results_csv() {
    let work = tempfile::tempdir().unwrap();
    let run = work.path().join("run");
    assert!(sweep(&run, &["--set", "sweep.chunk=10"]).status.success());
    stop_after(&run, 40);
    let p = run.join("results.csv");
    let mut t = std::fs::read(&p).unwrap();
    let at = t.len() / 2;
    t[at] = if t[at] == b'1' { b'2' } else { b'1' };
    std::fs::write(&p, &t).unwrap();
    let o = sweep(&run, &["--resume"]);
    refused(&o, "have changed");
}

#[test]
fn resume_refuses_a_results_csv_longer_than_one_chunk_past_the_checkpoint() {
    let work = tempfile::tempdir().unwrap();
    let run = work.path().join("run");
    assert!(sweep(&run, &["--set", "sweep.chunk=10"]).status.success());
    let full = std::fs::read(run.join("results.csv")).unwrap();
    stop_after(&run, 40);
    // The rows of one unfinished chunk (a SIGKILL between rows and
    // checkpoint) are dropped and redone; more than that is refused.
    std::fs::write(run.join("results.csv"), &full).unwrap();
    let o = sweep(&run, &["--resume"]);
    refused(&o, "more lines after them");
    assert_eq!(std::fs::read(run.join("results.csv")).unwrap(), full);
}

#[test]
fn a_missing_checkpoint_beside_results_is_refused_not_overwritten() {
    let work = tempfile::tempdir().unwrap();
    let run = work.path().join("run");
    assert!(sweep(&run, &[]).status.success());
    std::fs::remove_file(run.join("checkpoint.json")).unwrap();
    let before = std::fs::read(run.join("results.csv")).unwrap();
    for extra in [&[][..], &["--resume"][..]] {
        let o = sweep(&run, extra);
        refused(&o, "no checkpoint.json");
        assert_eq!(std::fs::read(run.join("results.csv")).unwrap(), before);
    }
}

#[test]
fn a_folder_locked_by_a_live_run_is_refused() {
    let work = tempfile::tempdir().unwrap();
    let run = work.path().join("run");
    let mut child = bin()
        .args(["sweep", STUDY, "--out", run.to_str().unwrap()])
        .args([
            "--set",
            "sweep.chunk=1",
            "--set",
            "sim.duration_s=2",
            "--backend",
            "cpu",
            "--threads",
            "1",
        ])
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let start = std::time::Instant::now();
    while !run.join("results.csv").exists() {
        assert!(start.elapsed().as_secs() < 30);
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    let o = sweep(
        &run,
        &[
            "--resume",
            "--set",
            "sweep.chunk=1",
            "--set",
            "sim.duration_s=2",
        ],
    );
    let still_running = child.try_wait().unwrap().is_none();
    child.kill().unwrap();
    child.wait().unwrap();
    if !still_running {
        return;
    }
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
    assert!(
        text(&o.stderr).contains(&format!("in use by a running pamsnake (pid {}", child.id())),
        "{}",
        text(&o.stderr)
    );
}

#[test]
fn resume_on_another_backend_or_precision_is_refused_without_force() {
    let work = tempfile::tempdir().unwrap();
    let run = work.path().join("run");
    assert!(sweep(&run, &["--set", "sweep.chunk=10"]).status.success());
    let info: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("run.json")).unwrap()).unwrap();
    assert_eq!(info["backend"], "cpu");
    assert_eq!(info["precision"], "f64");
    stop_after(&run, 40);
    // As if the run had started on a GPU in f32.
    let mut gpu = info.clone();
    gpu["backend"] = "gpu".into();
    gpu["precision"] = "f32".into();
    std::fs::write(run.join("run.json"), gpu.to_string()).unwrap();
    let o = sweep(&run, &["--resume"]);
    refused(
        &o,
        "started with backend gpu (now cpu), precision f32 (now f64)",
    );
    let o = sweep(&run, &["--resume", "--force"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(indices(&run), (0..121).collect::<Vec<u64>>());
}

#[test]
fn shard_with_a_negative_index_says_what_is_wrong() {
    let work = tempfile::tempdir().unwrap();
    let o = sweep(&work.path().join("r"), &["--shard", "-1/4"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o.stderr).contains("the shard index I must be a whole number ≥ 0"),
        "{}",
        text(&o.stderr)
    );
}

/// A sweep whose one chunk takes tens of seconds.
fn slow_sweep(out: &Path, grace: &str) -> std::process::Child {
    bin()
        .args(["sweep", STUDY, "--out", out.to_str().unwrap()])
        .args([
            "--set",
            "sweep.chunk=121",
            "--set",
            "sim.duration_s=60",
            "--backend",
            "cpu",
            "--threads",
            "1",
        ])
        .env("PAMSNAKE_STOP_GRACE_S", grace)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn wait_for(path: &Path) {
    let start = std::time::Instant::now();
    while !path.exists() {
        assert!(
            start.elapsed().as_secs() < 30,
            "{} never appeared",
            path.display()
        );
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
}

#[test]
fn a_second_sigint_stops_a_sweep_at_once_and_keeps_it_resumable() {
    let work = tempfile::tempdir().unwrap();
    let run = work.path().join("run");
    let child = slow_sweep(&run, "600");
    wait_for(&run.join("results.csv"));
    std::thread::sleep(std::time::Duration::from_millis(200));
    let t = std::time::Instant::now();
    for _ in 0..2 {
        Command::new("kill")
            .args(["-INT", &child.id().to_string()])
            .status()
            .unwrap();
        std::thread::sleep(std::time::Duration::from_millis(200));
    }
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(130), "{}", text(&o.stderr));
    assert!(t.elapsed().as_secs() < 5, "took {:?}", t.elapsed());
    let cp: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("checkpoint.json")).unwrap())
            .unwrap();
    assert_eq!(cp["rows"], 0);
    assert_eq!(
        std::fs::read(run.join("results.csv")).unwrap().len() as u64,
        cp["results_bytes"].as_u64().unwrap()
    );
}

#[test]
fn a_chunk_outlasting_the_grace_time_after_sigterm_stops() {
    let work = tempfile::tempdir().unwrap();
    let run = work.path().join("run");
    let child = slow_sweep(&run, "0.5");
    wait_for(&run.join("results.csv"));
    // results.csv exists before the first chunk starts; a signal in that
    // moment stops the run before any work (a race this test is not
    // about), so let the chunk get going (it takes many seconds).
    std::thread::sleep(std::time::Duration::from_millis(300));
    let t = std::time::Instant::now();
    Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(130), "{}", text(&o.stderr));
    assert!(t.elapsed().as_secs() < 5, "took {:?}", t.elapsed());
    assert!(
        text(&o.stderr).contains("did not finish within 0.5 s"),
        "{}",
        text(&o.stderr)
    );
}

/// The FNV-1a 64 that checkpoint.json records, as hex.
fn fnv_hex(bytes: &[u8]) -> String {
    let mut h = pamsnake::store::Fnv::default();
    h.update(bytes);
    h.hex()
}

fn edit_checkpoint(dir: &Path, edit: impl FnOnce(&mut serde_json::Value)) {
    let p = dir.join("checkpoint.json");
    let mut cp: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
    edit(&mut cp);
    std::fs::write(&p, cp.to_string()).unwrap();
}

/// Replaces results.csv with `bytes` and makes checkpoint.json cover them
/// all (length and checksum), with `rows` rows: a folder whose files agree
/// on their bytes, whatever the rows are.
fn cover(dir: &Path, bytes: &[u8], rows: u64) {
    std::fs::write(dir.join("results.csv"), bytes).unwrap();
    edit_checkpoint(dir, |cp| {
        cp["rows"] = rows.into();
        cp["results_bytes"] = bytes.len().into();
        cp["results_fnv"] = fnv_hex(bytes).into();
    });
}

#[test]
fn resume_refuses_a_checkpoint_whose_rows_differ_from_the_rows_it_covers() {
    let work = tempfile::tempdir().unwrap();
    let run = work.path().join("run");
    assert!(sweep(&run, &["--set", "sweep.chunk=10"]).status.success());
    stop_after(&run, 40);
    let results = std::fs::read(run.join("results.csv")).unwrap();
    let good = std::fs::read_to_string(run.join("checkpoint.json")).unwrap();
    // Fewer rows than covered would append rows 30..39 again; more would
    // skip rows 40..49; more than the sweep has would claim it complete.
    for rows in [30u64, 50, 121, u64::MAX] {
        std::fs::write(run.join("checkpoint.json"), &good).unwrap();
        edit_checkpoint(&run, |cp| cp["rows"] = rows.into());
        let o = sweep(&run, &["--resume"]);
        refused(&o, "checkpoint.json is damaged");
        let e = text(&o.stderr);
        if rows > 121 {
            assert!(e.contains("has only 121 designs"), "{e}");
        } else {
            assert!(e.contains("those bytes hold 40 rows"), "{e}");
        }
        assert_eq!(
            std::fs::read(run.join("results.csv")).unwrap(),
            results,
            "results.csv changed (rows {rows})"
        );
    }
    // The true checkpoint resumes to every row once.
    std::fs::write(run.join("checkpoint.json"), &good).unwrap();
    let o = sweep(&run, &["--resume"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(indices(&run), (0..121).collect::<Vec<u64>>());
    // 11 designs of h1 = 75 mm are skipped (h2 > h1/2), counted from the
    // rows rather than from what the edited checkpoint said.
    assert!(
        text(&o.stdout).contains("121 designs: 110 simulated"),
        "{}",
        text(&o.stdout)
    );
}

#[test]
fn resume_refuses_covered_rows_that_are_duplicated_or_missing() {
    let work = tempfile::tempdir().unwrap();
    let run = work.path().join("run");
    assert!(sweep(&run, &["--set", "sweep.chunk=10"]).status.success());
    stop_after(&run, 40);
    let t = std::fs::read_to_string(run.join("results.csv")).unwrap();
    let lines: Vec<&str> = t.lines().collect();
    // Header, rows 0..29, rows 20..29 again: 40 rows, checksum matching.
    let dup = lines[..31]
        .iter()
        .chain(&lines[21..31])
        .map(|l| format!("{l}\n"))
        .collect::<String>();
    cover(&run, dup.as_bytes(), 40);
    let o = sweep(&run, &["--resume"]);
    refused(&o, "index 20 is duplicated");
    assert_eq!(
        std::fs::read_to_string(run.join("results.csv")).unwrap(),
        dup
    );
    // Header, rows 0..9, 11..39: row 10 is missing.
    let gap = lines[..11]
        .iter()
        .chain(&lines[12..41])
        .map(|l| format!("{l}\n"))
        .collect::<String>();
    cover(&run, gap.as_bytes(), 39);
    refused(&sweep(&run, &["--resume"]), "index 10 is missing");
}

fn merge(dirs: &[&Path], out: &Path) -> Output {
    bin()
        .arg("merge")
        .args(dirs)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

#[test]
fn merge_refuses_an_index_duplicated_within_one_folder() {
    let work = tempfile::tempdir().unwrap();
    let run = work.path().join("run");
    assert!(sweep(&run, &[]).status.success());
    // What a resume that trusted a too-small `rows` left: every row, then
    // rows 100..120 again, with a checkpoint whose length and checksum
    // cover them all.
    let t = std::fs::read_to_string(run.join("results.csv")).unwrap();
    let lines: Vec<&str> = t.lines().collect();
    assert_eq!(lines.len(), 122);
    let dup = lines
        .iter()
        .chain(&lines[101..])
        .map(|l| format!("{l}\n"))
        .collect::<String>();
    cover(&run, dup.as_bytes(), 121);
    let m = work.path().join("m");
    let o = merge(&[&run], &m);
    refused(&o, "index 100 is duplicated");
    assert!(text(&o.stderr).contains(run.to_str().unwrap()));
    assert!(!m.join("results.csv").exists(), "merged anyway");
    // Its checkpoint saying 142 rows is refused too.
    cover(&run, dup.as_bytes(), 142);
    refused(&merge(&[&run], &m), "has only 121 designs");
}

#[test]
fn merge_refuses_a_shard_whose_rows_differ_from_its_checkpoint() {
    let work = tempfile::tempdir().unwrap();
    let mut dirs = Vec::new();
    for i in 0..2 {
        let d = work.path().join(format!("shard{i}"));
        let o = sweep(&d, &["--shard", &format!("{i}/2")]);
        assert!(o.status.success(), "{}", text(&o.stderr));
        dirs.push(d);
    }
    let ok = merge(&[&dirs[0], &dirs[1]], &work.path().join("ok"));
    assert!(ok.status.success(), "{}", text(&ok.stderr));
    edit_checkpoint(&dirs[1], |cp| cp["rows"] = 50.into());
    let o = merge(&[&dirs[0], &dirs[1]], &work.path().join("m"));
    refused(&o, "those bytes hold 60 rows");
    assert!(text(&o.stderr).contains(dirs[1].to_str().unwrap()));
}

#[test]
fn merge_refuses_a_shard_whose_results_changed_after_its_checkpoint() {
    let work = tempfile::tempdir().unwrap();
    let mut dirs = Vec::new();
    for i in 0..2 {
        let d = work.path().join(format!("shard{i}"));
        assert!(sweep(&d, &["--shard", &format!("{i}/2")]).status.success());
        dirs.push(d);
    }
    // One row's status becomes `nan`; the checkpoint is left as it was.
    let p = dirs[1].join("results.csv");
    let t = std::fs::read_to_string(&p).unwrap();
    let damaged = t.replacen(",ok,", ",nan,", 1);
    assert_ne!(damaged, t);
    std::fs::write(&p, &damaged).unwrap();
    let m = work.path().join("m");
    let o = merge(&[&dirs[0], &dirs[1]], &m);
    refused(&o, "have changed since");
    assert!(text(&o.stderr).contains(dirs[1].to_str().unwrap()));
    assert!(!m.join("results.csv").exists(), "merged anyway");
    // A shorter file is refused as well.
    std::fs::write(&p, &t[..t.len() / 2]).unwrap();
    refused(&merge(&[&dirs[0], &dirs[1]], &m), "rows were lost");
}

#[test]
fn merge_leaves_out_an_unfinished_chunk_and_reports_its_rows_missing() {
    let work = tempfile::tempdir().unwrap();
    let run = work.path().join("run");
    assert!(sweep(&run, &["--set", "sweep.chunk=10"]).status.success());
    let full = std::fs::read(run.join("results.csv")).unwrap();
    stop_after(&run, 40);
    // Ten more rows than the checkpoint covers, the last one torn: what a
    // kill between writing a chunk and checkpointing it can leave.
    let t = String::from_utf8(full).unwrap();
    let cut: usize = t.lines().take(51).map(|l| l.len() + 1).sum::<usize>() - 7;
    std::fs::write(run.join("results.csv"), &t[..cut]).unwrap();
    let m = work.path().join("m");
    let o = merge(&[&run], &m);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o.stderr));
    assert!(
        text(&o.stderr).contains("81 missing"),
        "{}",
        text(&o.stderr)
    );
    assert_eq!(indices(&m), (0..40).collect::<Vec<u64>>());
}
