//! Runs a sweep chunk by chunk: evaluate, append the rows, fsync, then
//! checkpoint. Memory stays bounded by one chunk whatever the sweep's size.

use std::fs::OpenOptions;
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};

use super::checkpoint::{self, Checkpoint};
use super::spec::SweepSpec;
use crate::backends::{BackendError, Evaluator};
use crate::report::{cell, outcome_cells, outcome_header};
use crate::store::{write_atomic, Fnv, RunInfo};

/// A deterministic share of the indices: those with `index % count == index_of_shard`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    pub index: u64,
    pub count: u64,
}

impl Shard {
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Parses `I/N` with 0 ≤ I < N.
    pub fn parse(text: &str) -> Result<Shard, String> {
        let (i, n) = text
            .split_once('/')
            .ok_or_else(|| format!("--shard wants I/N, e.g. 0/8, not {text:?}"))?;
        let whole = |part: &str, what: &str| {
            part.trim().parse::<u64>().map_err(|_| {
                format!(
                    "--shard {text}: the shard {what} must be a whole number ≥ 0, not {:?}",
                    part.trim()
                )
            })
        };
        let (i, n) = (whole(i, "index I")?, whole(n, "count N")?);
        if n == 0 || i >= n {
            return Err(format!("--shard {text}: need 0 ≤ I < N"));
        }
        Ok(Shard { index: i, count: n })
    }

    /// Number of the sweep's `total` indices in this shard.
    pub fn len(&self, total: u64) -> u64 {
        if total > self.index {
            (total - self.index).div_ceil(self.count)
        } else {
            0
        }
    }

    /// The k-th index of this shard.
    pub fn nth(&self, k: u64) -> u64 {
        self.index + k * self.count
    }
}

/// Why a sweep stopped early.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    #[error("{0}")]
    Backend(#[from] BackendError),
    #[error("{0}")]
    Io(String),
    #[error("{0}")]
    Refused(String),
}

fn io(what: &str, path: &Path) -> impl FnOnce(std::io::Error) -> SweepError {
    let msg = format!("cannot {what} {}", path.display());
    move |e| SweepError::Io(format!("{msg}: {e}"))
}

/// How a run ended.
#[derive(Debug, PartialEq)]
pub enum Ending {
    Complete(Checkpoint),
    /// Interrupted between chunks; resumable.
    Interrupted(Checkpoint),
}

/// The columns of results.csv.
pub fn header(spec: &SweepSpec) -> Vec<String> {
    let mut h = vec!["index".to_string()];
    h.extend(spec.variables.iter().map(|v| v.key.name.to_string()));
    if spec.derive_h2 {
        h.push("h2_mm".into());
    }
    h.extend(outcome_header());
    h
}

/// How to start or continue.
#[derive(Clone, Copy, Debug, Default)]
pub struct Mode {
    /// Continue the run in the folder.
    pub resume: bool,
    /// Resume across a backend/precision/version change, or start over
    /// where results.csv has no checkpoint.
    pub force: bool,
}

/// Files written when a run claims its folder (what it was made from).
pub type Provenance<'a> = &'a [(&'a str, &'a [u8])];

pub const LOCK: &str = "run.lock";

/// Takes the folder's advisory lock (held until the returned file is
/// dropped or the process ends, however it ends), recording our pid.
pub fn lock(dir: &Path) -> Result<std::fs::File, SweepError> {
    let p = dir.join(LOCK);
    let mut f = OpenOptions::new()
        .create(true)
        .truncate(false)
        .read(true)
        .write(true)
        .open(&p)
        .map_err(io("open", &p))?;
    match f.try_lock() {
        Ok(()) => {}
        Err(std::fs::TryLockError::WouldBlock) => {
            let pid = crate::limits::read_capped(&p).unwrap_or_default();
            return Err(SweepError::Refused(format!(
                "{} is in use by a running pamsnake (pid {}, holding {}); wait for it to finish or stop it, then resume",
                dir.display(),
                pid.trim(),
                p.display()
            )));
        }
        Err(std::fs::TryLockError::Error(e)) => return Err(io("lock", &p)(e)),
    }
    f.set_len(0).map_err(io("write", &p))?;
    writeln!(f, "{}", std::process::id()).map_err(io("write", &p))?;
    Ok(f)
}

/// Checks that the `k`-th row (from 0) of a shard's results.csv has the
/// index the runner writes there, `shard.nth(k)`: rows are written in order,
/// so any other index is a duplicated, missing or foreign row.
pub(crate) fn check_index(shard: Shard, k: u64, row: &csv::StringRecord) -> Result<(), String> {
    let want = shard.nth(k);
    let text = row.get(0).unwrap_or("");
    let line = k + 2;
    match text.parse::<u64>() {
        Ok(i) if i == want => Ok(()),
        Ok(i) if i % shard.count != shard.index => Err(format!(
            "line {line} has index {i}, which is not in shard {}/{}",
            shard.index, shard.count
        )),
        Ok(i) if i < want => Err(format!(
            "index {i} is duplicated (line {line} has it again, where index {want} belongs)"
        )),
        Ok(i) => Err(format!(
            "index {want} is missing (line {line} has index {i} in its place)"
        )),
        Err(_) => Err(format!(
            "line {line} has index {text:?}, not a whole number"
        )),
    }
}

/// Checks that results.csv is exactly what `cp` covers (plus at most the
/// rows of one unfinished chunk, which are dropped); never cuts covered rows.
/// The covered bytes must match the checksum and hold exactly `cp.rows`
/// whole rows, the shard's first ones in order (row k is index
/// `shard.nth(k)`): a checkpoint that says otherwise was damaged or edited,
/// and trusting it would duplicate or lose rows. Returns the skipped and
/// diverged designs of those rows, counted from the verified bytes.
fn verify(
    dir: &Path,
    cp: &Checkpoint,
    file: &mut std::fs::File,
    shard: Shard,
    total: u64,
    expected: &[String],
) -> Result<(u64, u64), SweepError> {
    let results = dir.join("results.csv");
    let len = file.metadata().map_err(io("read", &results))?.len();
    let what = format!(
        "checkpoint.json covers {} bytes ({} rows) of {}",
        cp.results_bytes,
        cp.rows,
        results.display()
    );
    let damaged = |why: String| {
        SweepError::Refused(format!(
            "{} is damaged: {why}. Nothing was changed; restore checkpoint.json, or start over in a new --out",
            checkpoint::path(dir).display()
        ))
    };
    if cp.rows > total {
        return Err(damaged(format!(
            "it records {} rows done, but this shard of the sweep has only {total} designs",
            cp.rows
        )));
    }
    let (mut skipped, mut diverged) = (0u64, 0u64);
    let counts = (&mut skipped, &mut diverged);
    let mut other_columns = None;
    let scan = crate::store::scan_csv_prefix(file, cp.results_bytes, |header| {
        // Rows of another width under this header would make the file ragged.
        if header.iter().ne(expected.iter().map(String::as_str)) {
            other_columns = Some(header.len());
        }
        let status = header.iter().position(|c| c == "status");
        let (skipped, diverged) = counts;
        Ok(move |k: u64, row: &csv::StringRecord| {
            check_index(shard, k, row)?;
            match status.and_then(|c| row.get(c)) {
                Some("skipped" | "invalid") => *skipped += 1,
                Some("ok") | None => {}
                Some(_) => *diverged += 1,
            }
            Ok(())
        })
    })
    .map_err(io("read", &results))?;
    let Some(scan) = scan else {
        return Err(SweepError::Refused(format!(
            "{what}, but the file has only {len} bytes: rows were lost or the file was replaced. Nothing was changed; restore results.csv, or start over in a new --out"
        )));
    };
    if scan.fnv.hex() != cp.results_fnv {
        return Err(SweepError::Refused(format!(
            "{what}, but those bytes have changed since (checksum {} ≠ {} recorded): the file was edited or replaced. Nothing was changed; restore results.csv, or start over in a new --out",
            scan.fnv.hex(),
            cp.results_fnv
        )));
    }
    if let Some(found) = other_columns {
        return Err(SweepError::Refused(format!(
            "{} has other columns ({found}) than this pamsnake writes ({}): the run was started by another version. Nothing was changed; resume it with that version, or start over in a new --out",
            results.display(),
            expected.len()
        )));
    }
    // The checksum matches: the bytes are the ones written, so what
    // disagrees with them is the checkpoint.
    if let Some(why) = scan.disagreement(cp.rows, "rows") {
        return Err(damaged(format!("{what}, but {why}")));
    }
    if len > cp.results_bytes {
        let mut tail = Vec::new();
        file.seek(SeekFrom::Start(cp.results_bytes))
            .map_err(io("seek", &results))?;
        file.read_to_end(&mut tail).map_err(io("read", &results))?;
        let lines = tail.iter().filter(|&&b| b == b'\n').count() as u64;
        if lines > cp.chunk.max(1) {
            return Err(SweepError::Refused(format!(
                "{what}, but the file has {lines} more lines after them, more than the one unfinished chunk ({} rows) a crash can leave: something else wrote to it. Nothing was changed; move results.csv away, or start over in a new --out",
                cp.chunk
            )));
        }
        errln!(
            "note: dropping {} bytes after the checkpointed rows of {} (a chunk that was not finished)",
            len - cp.results_bytes,
            results.display()
        );
        file.set_len(cp.results_bytes)
            .map_err(io("truncate", &results))?;
    }
    Ok((skipped, diverged))
}

/// Checks run.json of a resumed run against this one.
fn check_info(dir: &Path, info: &RunInfo, force: bool) -> Result<(), SweepError> {
    let p = dir.join("run.json");
    let recorded: RunInfo = match crate::limits::read_capped(&p) {
        Ok(t) => serde_json::from_str(&t).map_err(|e| {
            SweepError::Refused(format!("{} is damaged ({e}); resume with --force to continue anyway", p.display()))
        })?,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound && force => return Ok(()),
        Err(e) => {
            return Err(SweepError::Refused(format!(
                "cannot read {} ({e}), so the backend of the run is unknown; resume with --force to continue anyway",
                p.display()
            )))
        }
    };
    let diffs = recorded.differences(info);
    if diffs.is_empty() || force {
        return Ok(());
    }
    Err(SweepError::Refused(format!(
        "{} was started with {}: its results.csv would mix both. Resume with the same --backend/--precision, or add --force to mix them anyway",
        dir.display(),
        diffs.join(", ")
    )))
}

/// Whether a swept design is a valid scenario, leaving aside h2 > h1/2
/// (which `sweep.constraints` decides): an invalid one is not simulated and
/// its row says `invalid`.
fn valid_design(s: &crate::scenario::Scenario) -> Result<(), String> {
    match s.validate() {
        Ok(_) => Ok(()),
        Err((path, message)) if path == "robot.h2_mm" && message.contains("exceeds h1/2") => Ok(()),
        Err((_, message)) => Err(message),
    }
}

/// Runs (or resumes) `spec`'s `shard` into `dir`. `stop` is polled between
/// chunks (SIGINT/SIGTERM set it); `progress(done, total)` after each.
/// `provenance` is written when the run claims a fresh folder.
#[allow(clippy::too_many_arguments)]
pub fn run(
    spec: &SweepSpec,
    evaluator: &mut dyn Evaluator,
    dir: &Path,
    shard: Shard,
    mode: Mode,
    provenance: Provenance,
    stop: &AtomicBool,
    mut progress: impl FnMut(u64, u64),
) -> Result<Ending, SweepError> {
    std::fs::create_dir_all(dir).map_err(io("create", dir))?;
    let _lock = lock(dir)?;
    let results = dir.join("results.csv");
    let hash = spec.hash();
    let info = RunInfo::new(evaluator);
    let existing = checkpoint::read(dir).map_err(|e| SweepError::Refused(e.to_string()))?;
    let resumed = existing.is_some();
    let mut cp = match (existing, mode.resume) {
        (Some(c), true) => {
            if !spec.is_hash(&c.study_hash) || c.shard != [shard.index, shard.count] {
                return Err(SweepError::Refused(format!(
                    "{} holds a run of a different study or shard (study {} shard {}/{}; now study {hash} shard {}/{}): the study file or the --set options changed since the run started (its options are in overrides.txt there); use the same ones, or a new --out (a run started before `equality` defaulted to true in [sweep] resumes once `equality = false` is added to its file)",
                    dir.display(), c.study_hash, c.shard[0], c.shard[1], shard.index, shard.count
                )));
            }
            check_info(dir, &info, mode.force)?;
            c
        }
        (Some(_), false) => {
            return Err(SweepError::Refused(format!(
                "{} already holds a sweep; continue it with --resume, or choose another --out",
                dir.display()
            )))
        }
        (None, _) => {
            let len = std::fs::metadata(&results).map_or(0, |m| m.len());
            if len > 0 && !mode.force {
                return Err(SweepError::Refused(format!(
                    "{} has a results.csv ({len} bytes) but no checkpoint.json, so which rows are complete is unknown: it cannot be resumed, and a new run would overwrite it. Move results.csv away or choose another --out (--force starts over, discarding it)",
                    dir.display()
                )));
            }
            let fresh = Checkpoint {
                study_hash: hash.clone(),
                shard: [shard.index, shard.count],
                chunk: spec.chunk as u64,
                chunks_done: 0,
                results_bytes: 0,
                results_fnv: Fnv::default().hex(),
                rows: 0,
                skipped: 0,
                diverged: 0,
                complete: false,
            };
            for (name, bytes) in provenance {
                write_atomic(dir, name, bytes).map_err(io("write", &dir.join(name)))?;
            }
            write_atomic(
                dir,
                "run.json",
                (serde_json::to_string_pretty(&info).expect("plain data") + "\n").as_bytes(),
            )
            .map_err(io("write", &dir.join("run.json")))?;
            // Claim the folder before writing any result, so that a run
            // killed from here on can always be resumed.
            checkpoint::write(dir, &fresh).map_err(io("write the checkpoint in", dir))?;
            fresh
        }
    };
    if cp.results_bytes == 0 && (cp.rows, cp.skipped, cp.diverged) != (0, 0, 0) {
        return Err(SweepError::Refused(format!(
            "{} is damaged: it records {} rows done but no bytes of results.csv covering them. Nothing was changed; restore checkpoint.json, or start over in a new --out",
            checkpoint::path(dir).display(),
            cp.rows
        )));
    }
    write_atomic(dir, "study.toml", spec.canonical.as_bytes())
        .map_err(io("write", &dir.join("study.toml")))?;
    crate::store::make_way(&results).map_err(io("write", &results))?;
    let mut file = OpenOptions::new()
        .create(true)
        .read(true)
        .write(true)
        .truncate(false)
        .open(&results)
        .map_err(io("open", &results))?;
    let mut fnv = Fnv::default();
    let total = shard.len(spec.count());
    if cp.results_bytes == 0 {
        // A fresh run: the header, durably, before any row.
        let mut w = csv::Writer::from_writer(Vec::new());
        w.write_record(header(spec))
            .map_err(|e| SweepError::Io(e.to_string()))?;
        let bytes = w.into_inner().map_err(|e| SweepError::Io(e.to_string()))?;
        if resumed {
            // A run killed before its header was checkpointed left at
            // most (part of) the header; rows there were never covered by
            // this checkpoint, and are not silently discarded.
            let mut there = Vec::new();
            (&mut file)
                .take(bytes.len() as u64 + 1)
                .read_to_end(&mut there)
                .map_err(io("read", &results))?;
            if !bytes.starts_with(&there) {
                return Err(SweepError::Refused(format!(
                    "{} covers no bytes of {}, but the file holds more than its header: something else wrote to it, or the checkpoint was damaged. Nothing was changed; move results.csv away, or start over in a new --out",
                    checkpoint::path(dir).display(),
                    results.display()
                )));
            }
        }
        file.set_len(0).map_err(io("truncate", &results))?;
        file.seek(SeekFrom::Start(0))
            .map_err(io("seek", &results))?;
        file.write_all(&bytes).map_err(io("write", &results))?;
        file.sync_all().map_err(io("sync", &results))?;
        fnv.update(&bytes);
        cp.results_bytes = bytes.len() as u64;
        cp.results_fnv = fnv.hex();
        checkpoint::write(dir, &cp).map_err(io("write the checkpoint in", dir))?;
    } else {
        // The summary counts what the rows say.
        (cp.skipped, cp.diverged) = verify(dir, &cp, &mut file, shard, total, &header(spec))?;
        fnv = Fnv(u64::from_str_radix(&cp.results_fnv, 16).expect("verified"));
    }
    file.seek(SeekFrom::End(0)).map_err(io("seek", &results))?;

    let chunk = spec.chunk as u64;
    progress(cp.rows.min(total), total);
    let mut warned_invalid = false;
    while cp.rows < total {
        if stop.load(Ordering::SeqCst) {
            return Ok(Ending::Interrupted(cp));
        }
        let first = cp.rows;
        let ks = first..(first + chunk).min(total);
        let indices: Vec<u64> = ks.map(|k| shard.nth(k)).collect();
        let designs: Vec<_> = indices.iter().map(|&i| spec.design(i)).collect();
        // Every design is checked as a scenario file would be (the corners
        // checked up front do not cover, say, settle > duration inside the
        // box); h2 > h1/2 alone follows `sweep.constraints`.
        let checked: Vec<_> = designs.iter().map(|d| valid_design(&d.scenario)).collect();
        if let Some((i, Err(why))) = checked.iter().enumerate().find(|(_, c)| c.is_err()) {
            if !warned_invalid {
                errln!(
                    "warning: design {} is invalid and is not simulated (its row says so): {why}",
                    indices[i]
                );
                warned_invalid = true;
            }
        }
        let valid: Vec<bool> = checked.iter().map(Result::is_ok).collect();
        let run_me: Vec<usize> = (0..designs.len())
            .filter(|&i| valid[i] && (designs[i].geometric_ok || !spec.skip_infeasible))
            .collect();
        let batch: Vec<_> = run_me
            .iter()
            .map(|&i| designs[i].scenario.clone())
            .collect();
        let outcomes = evaluator.evaluate(&batch, &mut |_| {})?;
        let mut by = vec![None; designs.len()];
        for (&i, o) in run_me.iter().zip(outcomes) {
            by[i] = Some(o);
        }
        let mut w = csv::Writer::from_writer(Vec::new());
        let (mut skipped, mut diverged) = (0, 0);
        for (((index, d), o), &ok) in indices.iter().zip(&designs).zip(&by).zip(&valid) {
            let mut r = vec![index.to_string()];
            r.extend(d.values.iter().map(|&v| cell(v)));
            if spec.derive_h2 {
                r.push(cell(d.h2_mm));
            }
            match o {
                None => skipped += 1,
                Some(o) if !o.status.is_ok() => diverged += 1,
                Some(_) => {}
            }
            r.extend(outcome_cells(
                o.as_ref(),
                if ok { "skipped" } else { "invalid" },
            ));
            w.write_record(r)
                .map_err(|e| SweepError::Io(e.to_string()))?;
        }
        let bytes = w.into_inner().map_err(|e| SweepError::Io(e.to_string()))?;
        // Rows first, durably; then the checkpoint that covers them.
        file.write_all(&bytes).map_err(io("write", &results))?;
        file.sync_data().map_err(io("sync", &results))?;
        fnv.update(&bytes);
        cp.results_bytes += bytes.len() as u64;
        cp.results_fnv = fnv.hex();
        cp.rows += indices.len() as u64;
        cp.skipped += skipped;
        cp.diverged += diverged;
        cp.chunk = chunk;
        cp.chunks_done += 1;
        cp.complete = cp.rows == total;
        checkpoint::write(dir, &cp).map_err(io("write the checkpoint in", dir))?;
        progress(cp.rows, total);
    }
    if !cp.complete {
        cp.complete = true;
        checkpoint::write(dir, &cp).map_err(io("write the checkpoint in", dir))?;
    }
    Ok(Ending::Complete(cp))
}
