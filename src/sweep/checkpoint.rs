//! The checkpoint of a sweep: what is finished, replaced atomically
//! (write a temporary file, fsync it, rename it over the old one, fsync the
//! folder), so that after any crash it describes a prefix of results.csv
//! that is on disk.

use std::fs::{self, File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

/// What a run has durably done.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Checkpoint {
    /// Hash of the sweep's canonical definition (`SweepSpec::hash`).
    pub study_hash: String,
    /// `[I, N]`: this run's shard.
    pub shard: [u64; 2],
    /// Chunks of this shard finished, in order.
    pub chunks_done: u64,
    /// Length of results.csv covering exactly those chunks.
    pub results_bytes: u64,
    pub rows: u64,
    pub skipped: u64,
    pub diverged: u64,
    /// Whether every chunk is done.
    pub complete: bool,
}

pub const FILE: &str = "checkpoint.json";

pub fn path(dir: &Path) -> PathBuf {
    dir.join(FILE)
}

/// Reads the checkpoint of `dir`, if there is one.
pub fn read(dir: &Path) -> std::io::Result<Option<Checkpoint>> {
    match fs::read_to_string(path(dir)) {
        Ok(text) => serde_json::from_str(&text)
            .map(Some)
            .map_err(std::io::Error::other),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(e),
    }
}

/// Replaces the checkpoint of `dir` atomically and durably.
pub fn write(dir: &Path, c: &Checkpoint) -> std::io::Result<()> {
    let tmp = dir.join(format!("{FILE}.tmp"));
    {
        let mut f = File::create(&tmp)?;
        f.write_all(
            serde_json::to_string_pretty(c)
                .map_err(std::io::Error::other)?
                .as_bytes(),
        )?;
        f.sync_all()?;
    }
    fs::rename(&tmp, path(dir))?;
    sync_dir(dir)
}

/// fsync on a folder, so a rename in it is durable.
pub fn sync_dir(dir: &Path) -> std::io::Result<()> {
    OpenOptions::new().read(true).open(dir)?.sync_all()
}
