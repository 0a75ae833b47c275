//! Durable run folders, shared by sweeps and searches: files replaced
//! atomically, checksums of what is on disk, and what a run was made with.

use std::fs::{self, File, OpenOptions};
use std::io::Write;
use std::path::Path;

use crate::backends::Evaluator;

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

/// What a run was made with, recorded in run.json when the folder is
/// claimed; a resume with another backend, precision or version is refused
/// unless forced, so one results.csv never mixes them.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RunInfo {
    pub program: String,
    pub version: String,
    /// `cpu` or `gpu`.
    pub backend: String,
    pub precision: String,
    pub device: String,
}

impl RunInfo {
    /// What differs from `now` that a resume must not mix silently.
    pub fn differences(&self, now: &RunInfo) -> Vec<String> {
        let mut diffs = Vec::new();
        if self.backend != now.backend {
            diffs.push(format!("backend {} (now {})", self.backend, now.backend));
        }
        if self.precision != now.precision {
            diffs.push(format!(
                "precision {} (now {})",
                self.precision, now.precision
            ));
        }
        if self.version != now.version {
            diffs.push(format!("pamsnake {} (now {})", self.version, now.version));
        }
        diffs
    }

    pub fn new(evaluator: &dyn Evaluator) -> Self {
        RunInfo {
            program: "pamsnake".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            backend: format!("{:?}", evaluator.kind()).to_lowercase(),
            precision: evaluator.precision().name().into(),
            device: evaluator.device_name(),
        }
    }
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
