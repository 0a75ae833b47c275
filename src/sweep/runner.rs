//! Runs a sweep chunk by chunk: evaluate, append the rows, fsync, then
//! checkpoint. Memory stays bounded by one chunk whatever the sweep's size.

use std::fs::OpenOptions;
use std::io::{Seek, SeekFrom, Write};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};

use super::checkpoint::{self, Checkpoint};
use super::spec::SweepSpec;
use crate::backends::{BackendError, Evaluator};
use crate::report::{cell, outcome_cells, outcome_header};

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
        let (i, n): (u64, u64) = (
            i.trim()
                .parse()
                .map_err(|_| format!("bad shard index in {text:?}"))?,
            n.trim()
                .parse()
                .map_err(|_| format!("bad shard count in {text:?}"))?,
        );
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

/// Runs (or resumes) `spec`'s `shard` into `dir`. `stop` is polled between
/// chunks (SIGINT/SIGTERM set it); `progress(done, total)` after each.
pub fn run(
    spec: &SweepSpec,
    evaluator: &mut dyn Evaluator,
    dir: &Path,
    shard: Shard,
    resume: bool,
    stop: &AtomicBool,
    mut progress: impl FnMut(u64, u64),
) -> Result<Ending, SweepError> {
    std::fs::create_dir_all(dir).map_err(io("create", dir))?;
    let results = dir.join("results.csv");
    let hash = spec.hash();
    let existing = checkpoint::read(dir).map_err(io("read the checkpoint in", dir))?;
    let mut cp = match (existing, resume) {
        (Some(c), true) => {
            if c.study_hash != hash || c.shard != [shard.index, shard.count] {
                return Err(SweepError::Refused(format!(
                    "{} holds a run of a different study or shard (study {} shard {}/{}; now study {hash} shard {}/{}): the study file changed since the run started; use a new --out",
                    dir.display(), c.study_hash, c.shard[0], c.shard[1], shard.index, shard.count
                )));
            }
            c
        }
        (Some(_), false) => {
            return Err(SweepError::Refused(format!(
                "{} already holds a sweep; continue it with --resume, or choose another --out",
                dir.display()
            )))
        }
        (None, _) => {
            if resume && results.exists() {
                return Err(SweepError::Refused(format!(
                    "{} has results.csv but no checkpoint; it cannot be resumed",
                    dir.display()
                )));
            }
            let fresh = Checkpoint {
                study_hash: hash.clone(),
                shard: [shard.index, shard.count],
                chunks_done: 0,
                results_bytes: 0,
                rows: 0,
                skipped: 0,
                diverged: 0,
                complete: false,
            };
            // Claim the folder before writing any result, so that a run
            // killed from here on can always be resumed.
            checkpoint::write(dir, &fresh).map_err(io("write the checkpoint in", dir))?;
            fresh
        }
    };
    std::fs::write(dir.join("study.toml"), &spec.canonical)
        .map_err(io("write", &dir.join("study.toml")))?;
    let mut file = OpenOptions::new()
        .create(true)
        .read(true)
        .write(true)
        .truncate(false)
        .open(&results)
        .map_err(io("open", &results))?;
    if cp.results_bytes == 0 {
        // A fresh run: the header, durably, before any row.
        file.set_len(0).map_err(io("truncate", &results))?;
        let mut w = csv::Writer::from_writer(Vec::new());
        w.write_record(header(spec))
            .map_err(|e| SweepError::Io(e.to_string()))?;
        let bytes = w.into_inner().map_err(|e| SweepError::Io(e.to_string()))?;
        file.write_all(&bytes).map_err(io("write", &results))?;
        file.sync_all().map_err(io("sync", &results))?;
        cp.results_bytes = bytes.len() as u64;
        checkpoint::write(dir, &cp).map_err(io("write the checkpoint in", dir))?;
    } else {
        // Drop whatever a crash left after the last checkpointed chunk.
        file.set_len(cp.results_bytes)
            .map_err(io("truncate", &results))?;
    }
    file.seek(SeekFrom::End(0)).map_err(io("seek", &results))?;

    let total = shard.len(spec.count());
    let chunk = spec.chunk as u64;
    let chunks = total.div_ceil(chunk);
    progress((cp.chunks_done * chunk).min(total), total);
    while cp.chunks_done < chunks {
        if stop.load(Ordering::SeqCst) {
            return Ok(Ending::Interrupted(cp));
        }
        let first = cp.chunks_done * chunk;
        let ks = first..(first + chunk).min(total);
        let indices: Vec<u64> = ks.map(|k| shard.nth(k)).collect();
        let designs: Vec<_> = indices.iter().map(|&i| spec.design(i)).collect();
        let run_me: Vec<usize> = (0..designs.len())
            .filter(|&i| designs[i].geometric_ok || !spec.skip_infeasible)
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
        for ((index, d), o) in indices.iter().zip(&designs).zip(&by) {
            let mut r = vec![index.to_string()];
            r.extend(d.values.iter().map(|&v| cell(v)));
            if spec.derive_h2 {
                r.push(cell(d.h2_mm));
            }
            match o {
                None => cp.skipped += 1,
                Some(o) if !o.status.is_ok() => cp.diverged += 1,
                Some(_) => {}
            }
            r.extend(outcome_cells(o.as_ref(), "skipped"));
            w.write_record(r)
                .map_err(|e| SweepError::Io(e.to_string()))?;
        }
        let bytes = w.into_inner().map_err(|e| SweepError::Io(e.to_string()))?;
        // Rows first, durably; then the checkpoint that covers them.
        file.write_all(&bytes).map_err(io("write", &results))?;
        file.sync_data().map_err(io("sync", &results))?;
        cp.results_bytes += bytes.len() as u64;
        cp.rows += indices.len() as u64;
        cp.chunks_done += 1;
        cp.complete = cp.chunks_done == chunks;
        checkpoint::write(dir, &cp).map_err(io("write the checkpoint in", dir))?;
        progress((cp.chunks_done * chunk).min(total), total);
    }
    if !cp.complete {
        cp.complete = true;
        checkpoint::write(dir, &cp).map_err(io("write the checkpoint in", dir))?;
    }
    Ok(Ending::Complete(cp))
}
