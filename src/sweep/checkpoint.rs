//! The checkpoint of a sweep: what is finished, replaced atomically
//! (write a temporary file, fsync it, rename it over the old one, fsync the
//! folder), so that after any crash it describes a prefix of results.csv
//! that is on disk.

use std::path::{Path, PathBuf};

use crate::store::write_atomic;

/// What a run has durably done.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Checkpoint {
    /// Hash of the sweep's canonical definition (`SweepSpec::hash`).
    pub study_hash: String,
    /// `[I, N]`: this run's shard.
    pub shard: [u64; 2],
    /// Designs per chunk of the last chunk written (a resume goes by
    /// `rows`, so the chunk size may change between runs).
    pub chunk: u64,
    /// Chunks written, in order.
    pub chunks_done: u64,
    /// Length of results.csv covering exactly `rows` rows and the header.
    pub results_bytes: u64,
    /// FNV-1a 64 of those `results_bytes` bytes, to detect an altered file.
    pub results_fnv: String,
    /// Rows of this shard written, in order (the next is row `rows`).
    pub rows: u64,
    pub skipped: u64,
    pub diverged: u64,
    /// Whether every row is done.
    pub complete: bool,
}

pub const FILE: &str = "checkpoint.json";

pub fn path(dir: &Path) -> PathBuf {
    dir.join(FILE)
}

/// Reads the checkpoint of `dir`, if there is one.
pub fn read(dir: &Path) -> std::io::Result<Option<Checkpoint>> {
    match crate::limits::read_capped(&path(dir)) {
        Ok(text) => serde_json::from_str(&text).map(Some).map_err(|e| {
            std::io::Error::other(format!(
                "{} is damaged or from an older pamsnake ({e})",
                path(dir).display()
            ))
        }),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(std::io::Error::new(
            e.kind(),
            format!("cannot read {}: {e}", path(dir).display()),
        )),
    }
}

/// Replaces the checkpoint of `dir` atomically and durably.
pub fn write(dir: &Path, c: &Checkpoint) -> std::io::Result<()> {
    write_atomic(
        dir,
        FILE,
        serde_json::to_string_pretty(c)
            .map_err(std::io::Error::other)?
            .as_bytes(),
    )
}
