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

/// FNV-1a 64, fed incrementally.
#[derive(Clone, Copy, Debug)]
pub struct Fnv(pub u64);

impl Default for Fnv {
    fn default() -> Self {
        Fnv(0xcbf2_9ce4_8422_2325)
    }
}

impl Fnv {
    pub fn update(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 ^= b as u64;
            self.0 = self.0.wrapping_mul(0x0100_0000_01b3);
        }
    }

    pub fn hex(&self) -> String {
        format!("{:016x}", self.0)
    }
}

pub const FILE: &str = "checkpoint.json";

pub fn path(dir: &Path) -> PathBuf {
    dir.join(FILE)
}

/// Reads the checkpoint of `dir`, if there is one.
pub fn read(dir: &Path) -> std::io::Result<Option<Checkpoint>> {
    match fs::read_to_string(path(dir)) {
        Ok(text) => serde_json::from_str(&text).map(Some).map_err(|e| {
            std::io::Error::other(format!(
                "{} is damaged or from an older pamsnake ({e})",
                path(dir).display()
            ))
        }),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(e),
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

/// Replaces `dir/name` atomically and durably (temporary file, fsync,
/// rename, fsync of the folder).
pub fn write_atomic(dir: &Path, name: &str, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = dir.join(format!("{name}.tmp"));
    {
        let mut f = File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    fs::rename(&tmp, dir.join(name))?;
    sync_dir(dir)
}

/// The FNV-1a 64 of the first `bytes` bytes of `file`, or None when the
/// file is shorter.
pub fn prefix_hash(file: &mut File, bytes: u64) -> std::io::Result<Option<Fnv>> {
    use std::io::{Read, Seek, SeekFrom};
    if file.metadata()?.len() < bytes {
        return Ok(None);
    }
    let mut hash = Fnv::default();
    let mut left = bytes;
    let mut buf = vec![0u8; 1 << 16];
    file.seek(SeekFrom::Start(0))?;
    while left > 0 {
        let n = (left as usize).min(buf.len());
        file.read_exact(&mut buf[..n])?;
        hash.update(&buf[..n]);
        left -= n as u64;
    }
    Ok(Some(hash))
}

/// fsync on a folder, so a rename in it is durable.
pub fn sync_dir(dir: &Path) -> std::io::Result<()> {
    OpenOptions::new().read(true).open(dir)?.sync_all()
}
