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
/// rename, fsync of the folder). The rename replaces whatever is at the
/// name (a symbolic link or a named pipe too) instead of writing through it.
pub fn write_atomic(dir: &Path, name: &str, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = dir.join(format!("{name}.tmp"));
    make_way(&tmp)?;
    {
        let mut f = File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    fs::rename(&tmp, dir.join(name))?;
    sync_dir(dir)
}

/// Writes `value` as pretty JSON to `dir/name` ([`write_atomic`]); the
/// error names the file.
pub fn write_json(dir: &Path, name: &str, value: &impl serde::Serialize) -> Result<(), String> {
    let text = serde_json::to_string_pretty(value).expect("plain data") + "\n";
    write_atomic(dir, name, text.as_bytes())
        .map_err(|e| format!("cannot write {}: {e}", dir.join(name).display()))
}

/// Makes way for an output file at `path`: a symbolic link, named pipe,
/// socket or device there is removed (written through, it would change a
/// file elsewhere, or block for ever), so that the write creates a regular
/// file; a folder there is an error naming it.
pub fn make_way(path: &Path) -> std::io::Result<()> {
    match fs::symlink_metadata(path) {
        Ok(m) if m.is_dir() => Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!("{} is a folder, not a file", path.display()),
        )),
        Ok(m) if !m.file_type().is_file() => fs::remove_file(path),
        _ => Ok(()),
    }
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

/// A reader that computes the FNV-1a 64 of what passes through it.
struct Hashing<R> {
    inner: R,
    fnv: Fnv,
    last: Option<u8>,
}

impl<R: std::io::Read> std::io::Read for Hashing<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.fnv.update(&buf[..n]);
        if n > 0 {
            self.last = Some(buf[n - 1]);
        }
        Ok(n)
    }
}

/// What [`scan_csv_prefix`] found in the first bytes of a CSV file.
#[derive(Debug)]
pub struct CsvPrefix {
    /// FNV-1a 64 of those bytes (all of them, whatever else was found).
    pub fnv: Fnv,
    /// Records after the header that parsed and that the row check accepted.
    pub rows: u64,
    /// Whether the bytes end with a newline, so the last record is whole.
    pub whole_lines: bool,
    /// Why the header was refused (then no record was read).
    pub header_problem: Option<String>,
    /// The first record that did not parse or that the row check refused
    /// (then no record after it was read).
    pub row_problem: Option<String>,
}

impl CsvPrefix {
    /// How these bytes, whose checksum matched, disagree with a checkpoint
    /// that says they hold `rows` whole records (`unit` names them), as the
    /// clause after "but": a header or record refused, a last record cut
    /// short, or another count. None when they agree.
    pub fn disagreement(self, rows: u64, unit: &str) -> Option<String> {
        if let Some(why) = self.header_problem.or(self.row_problem) {
            Some(format!("in them {why}"))
        } else if !self.whole_lines {
            Some("they end in the middle of a line".to_string())
        } else if self.rows != rows {
            Some(format!("those bytes hold {} {unit}", self.rows))
        } else {
            None
        }
    }
}

/// Reads the first `bytes` bytes of the CSV `file` once: the header goes
/// to `start`, which returns the check of each record after it (handed the
/// record's number from 0), while the bytes' checksum is computed. None
/// when the file is shorter. The caller decides what comes first: a
/// checksum that differs from the recorded one makes the records
/// meaningless.
pub fn scan_csv_prefix<F>(
    file: &mut File,
    bytes: u64,
    start: impl FnOnce(&csv::StringRecord) -> Result<F, String>,
) -> std::io::Result<Option<CsvPrefix>>
where
    F: FnMut(u64, &csv::StringRecord) -> Result<(), String>,
{
    use std::io::{Read, Seek, SeekFrom};
    if file.metadata()?.len() < bytes {
        return Ok(None);
    }
    file.seek(SeekFrom::Start(0))?;
    let hashing = Hashing {
        inner: Read::by_ref(file).take(bytes),
        fnv: Fnv::default(),
        last: None,
    };
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(true)
        .from_reader(hashing);
    let mut rows = 0u64;
    let (mut header_problem, mut row_problem) = (None, None);
    match reader.headers().cloned() {
        Err(e) => header_problem = Some(format!("the header does not parse ({e})")),
        Ok(header) => match start(&header) {
            Err(why) => header_problem = Some(why),
            Ok(mut check) => {
                let mut record = csv::StringRecord::new();
                loop {
                    match reader.read_record(&mut record) {
                        Ok(false) => break,
                        Ok(true) => {}
                        Err(e) => {
                            row_problem = Some(format!("line {} does not parse ({e})", rows + 2));
                            break;
                        }
                    }
                    if let Err(why) = check(rows, &record) {
                        row_problem = Some(why);
                        break;
                    }
                    rows += 1;
                }
            }
        },
    }
    // Whatever stopped the reading, the checksum covers every byte.
    let mut hashing = reader.into_inner();
    std::io::copy(&mut hashing, &mut std::io::sink())?;
    Ok(Some(CsvPrefix {
        fnv: hashing.fnv,
        rows,
        whole_lines: bytes == 0 || hashing.last == Some(b'\n'),
        header_problem,
        row_problem,
    }))
}

/// What a run folder holds, from the files that mark it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RunKind {
    Sweep,
    Search,
    Fit,
    Merge,
    Simulate,
}

impl RunKind {
    /// The command that makes it.
    pub fn command(self) -> &'static str {
        match self {
            RunKind::Sweep => "sweep",
            RunKind::Search => "optimize",
            RunKind::Fit => "fit",
            RunKind::Merge => "merge",
            RunKind::Simulate => "simulate",
        }
    }
}

/// The one rule for a run's output folder, checked before anything runs:
/// it holds none of the run's inputs (whatever [`crate::limits::read_input`]
/// read: scenario, study, sweep file, recorded gait, experiment), and it is
/// new, empty, or a run folder pamsnake made for a run of the same kind
/// ([`run_kind`]); a folder holding anything else (the user's files, or
/// another kind of run, whose files this run's would replace) is written
/// into only with `--force`. What a command then does with its own earlier
/// run (resume, refuse) is its own.
pub fn check_out_dir(dir: &Path, force: bool, kind: RunKind) -> Result<(), String> {
    for input in crate::limits::inputs_read() {
        if inside(&input, dir) {
            return Err(format!(
                "--out {} holds {}, an input of this run, which the run's outputs could replace; choose another --out, or move the input out of it",
                dir.display(),
                input.display()
            ));
        }
    }
    let entries = match fs::read_dir(dir) {
        Ok(entries) => entries,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(_) if dir.exists() && !dir.is_dir() => {
            return Err(format!("--out {} is not a folder", dir.display()))
        }
        Err(e) => return Err(format!("cannot read the folder {}: {e}", dir.display())),
    };
    let names: Vec<String> = entries
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    if names.is_empty() || force {
        return Ok(());
    }
    match run_kind(dir) {
        Some(k) if k == kind => return Ok(()),
        Some(k) => {
            return Err(format!(
                "--out {} holds a {} run, whose files a {} would replace; choose another --out, or add --force to write into it",
                dir.display(),
                k.command(),
                kind.command()
            ))
        }
        None => {}
    }
    let mut shown: Vec<&str> = names.iter().map(|s| s.as_str()).collect();
    shown.sort_unstable();
    let more = shown.len().saturating_sub(3);
    shown.truncate(3);
    Err(format!(
        "--out {} holds files pamsnake did not write ({}{}); choose a new or empty folder, or add --force to write into it (files of the same names are replaced)",
        dir.display(),
        shown.join(", "),
        if more > 0 { format!(" and {more} more") } else { String::new() }
    ))
}

/// The kind of run folder `dir` is, if pamsnake made it: a sweep's or a
/// search's checkpoint.json, a merge's merge.json, a fit's run.json.
pub fn run_kind(dir: &Path) -> Option<RunKind> {
    let json = |name: &str| -> Option<serde_json::Value> {
        let text = crate::limits::read_capped(&dir.join(name)).ok()?;
        serde_json::from_str(&text).ok()
    };
    if let Some(cp) = json("checkpoint.json").filter(|v| v.get("study_hash").is_some()) {
        if cp.get("shard").is_some() {
            return Some(RunKind::Sweep);
        }
        if cp.get("generations").is_some() {
            return Some(RunKind::Search);
        }
    }
    if json("merge.json").is_some_and(|v| v.get("expected").is_some()) {
        return Some(RunKind::Merge);
    }
    match json("run.json") {
        Some(v) if v["program"] != "pamsnake" => None,
        Some(v) if v["command"] == "fit" => Some(RunKind::Fit),
        Some(v) if v["command"] == "simulate" => Some(RunKind::Simulate),
        // An optimize's run.json describes the study it ran; a sweep's is
        // written just before its checkpoint.
        Some(v) if v.get("algorithm").is_some() => Some(RunKind::Search),
        Some(_) => Some(RunKind::Sweep),
        None => None,
    }
}

/// Refuses output files of one run that would replace one of its inputs
/// or each other: `outputs` are (flag, path) pairs.
pub fn check_out_files(outputs: &[(&str, &Path)]) -> Result<(), String> {
    let inputs = crate::limits::inputs_read();
    for (i, (flag, out)) in outputs.iter().enumerate() {
        if let Some(input) = inputs.iter().find(|p| same_file(p, out)) {
            return Err(format!(
                "{flag} {} is an input of this run ({}); name another file",
                out.display(),
                input.display()
            ));
        }
        if let Some((other, _)) = outputs[..i].iter().find(|(_, p)| same_file(p, out)) {
            return Err(format!(
                "{flag} and {other} both name {}: one output would replace the other; name two files",
                out.display()
            ));
        }
    }
    Ok(())
}

/// Whether `a` and `b` are one file: the same device and inode where both
/// exist, else the same absolute path.
pub fn same_file(a: &Path, b: &Path) -> bool {
    #[cfg(unix)]
    if let (Ok(x), Ok(y)) = (fs::metadata(a), fs::metadata(b)) {
        use std::os::unix::fs::MetadataExt;
        return x.dev() == y.dev() && x.ino() == y.ino();
    }
    absolute(a) == absolute(b)
}

/// Whether file `path` lies in folder `dir` (at any depth).
fn inside(path: &Path, dir: &Path) -> bool {
    absolute(path).starts_with(absolute(dir))
}

/// `path` made absolute with symbolic links resolved as far as it exists
/// (the rest appended as written).
fn absolute(path: &Path) -> std::path::PathBuf {
    let full = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
    let mut head = full.clone();
    let mut tail = Vec::new();
    loop {
        if let Ok(real) = fs::canonicalize(&head) {
            return tail.iter().rev().fold(real, |p, c| p.join(c));
        }
        match (head.file_name().map(|n| n.to_owned()), head.parent()) {
            (Some(name), Some(parent)) => {
                tail.push(name);
                head = parent.to_path_buf();
            }
            _ => return full,
        }
    }
}
