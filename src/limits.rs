//! The documented limits, checked before anything allocates or runs: link
//! count, memory of a batch, thread count, durations.

/// Most links a design may have on the CPU reference (the GPU kernels serve
/// fewer; see `backends::gpu::MAX_LINKS`). Beyond this a design takes hours
/// and its matrices dominate memory.
pub const MAX_LINKS: usize = 256;

/// `--threads` is capped at this multiple of the machine's cores.
pub const THREADS_PER_CORE: usize = 4;

/// Most bytes an input file (scenario, study, sweep, recorded gait or
/// experiment) may hold: far above any real one, and a bound on what a
/// mistaken path (a device such as /dev/zero, a video) can take of memory.
pub const MAX_INPUT_BYTES: u64 = 256 << 20;

/// Reads the user's input file `path` (scenario, study, sweep, recorded gait,
/// experiment) through [`read_capped`], and remembers it, so that no output
/// of the run may replace it ([`inputs_read`]).
pub fn read_input(path: &std::path::Path) -> std::io::Result<String> {
    let text = read_capped(path)?;
    if let Ok(mut seen) = INPUTS.lock() {
        seen.push(path.to_path_buf());
    }
    Ok(text)
}

/// The input files [`read_input`] has read in this process.
pub fn inputs_read() -> Vec<std::path::PathBuf> {
    INPUTS.lock().map(|s| s.clone()).unwrap_or_default()
}

static INPUTS: std::sync::Mutex<Vec<std::path::PathBuf>> = std::sync::Mutex::new(Vec::new());

/// Reads the text file `path`: a regular file (a named pipe would block for
/// ever, a device such as /dev/zero never ends, a folder is no file), at most
/// [`MAX_INPUT_BYTES`], valid UTF-8. Every file pamsnake reads, inputs and
/// its own run-folder files alike, goes through here; the error says what
/// is wrong with the file, and callers name it.
pub fn read_capped(path: &std::path::Path) -> std::io::Result<String> {
    use std::io::{Error, ErrorKind, Read};
    let kind = std::fs::metadata(path)?.file_type();
    if !kind.is_file() {
        return Err(Error::new(
            ErrorKind::InvalidInput,
            format!("it is {}, not a regular file", file_kind(kind)),
        ));
    }
    let mut bytes = Vec::new();
    std::fs::File::open(path)?
        .take(MAX_INPUT_BYTES + 1)
        .read_to_end(&mut bytes)?;
    if bytes.len() as u64 > MAX_INPUT_BYTES {
        return Err(Error::new(
            ErrorKind::InvalidData,
            format!(
                "it holds more than {} MiB, the most an input file may",
                MAX_INPUT_BYTES >> 20
            ),
        ));
    }
    String::from_utf8(bytes).map_err(|e| {
        Error::new(
            ErrorKind::InvalidData,
            format!(
                "it is not UTF-8 text (byte {} is not valid)",
                e.utf8_error().valid_up_to() + 1
            ),
        )
    })
}

/// Opens `path` for reading when it is a regular file (see [`read_capped`]);
/// for files read by streaming (results.csv, evaluations.csv).
pub fn open_regular(path: &std::path::Path) -> std::io::Result<std::fs::File> {
    let kind = std::fs::metadata(path)?.file_type();
    if !kind.is_file() {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!("it is {}, not a regular file", file_kind(kind)),
        ));
    }
    std::fs::File::open(path)
}

/// [`read_capped`] with an error that names the file and says it was being
/// read: "cannot read PATH: REASON".
pub fn read_named(path: &std::path::Path) -> Result<String, String> {
    read_capped(path).map_err(|e| format!("cannot read {}: {e}", path.display()))
}

/// What a file that is not a regular file is, in words.
fn file_kind(kind: std::fs::FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if kind.is_fifo() {
            return "a named pipe";
        }
        if kind.is_char_device() || kind.is_block_device() {
            return "a device";
        }
        if kind.is_socket() {
            return "a socket";
        }
    }
    if kind.is_dir() {
        "a folder"
    } else {
        "not a regular file"
    }
}

/// The machine's cores (1 when unknown).
pub fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Most `--threads` accepted.
pub fn max_threads() -> usize {
    THREADS_PER_CORE * cores()
}

/// Memory the machine can give (MemAvailable, else MemTotal, of
/// /proc/meminfo), or None where that is unknown.
pub fn available_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let field = |name: &str| {
        text.lines()
            .find(|l| l.starts_with(name))
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|kb| kb.parse::<u64>().ok())
            .map(|kb| kb.saturating_mul(1024))
    };
    field("MemAvailable:").or_else(|| field("MemTotal:"))
}

/// Estimated bytes one design of `links` links occupies while a batch is
/// simulated and its results kept: the scenario, its outcome, the state,
/// the RK4 stages and the mass matrix (dense, 3 + links degrees of freedom),
/// with room for the bookkeeping around them.
pub fn design_bytes(links: usize) -> u64 {
    let dofs = 3 + links as u64;
    4096 + 8 * (2 * dofs * 12 + dofs * dofs * 2)
}

/// Bytes in human units ("208 TB").
pub fn human(bytes: f64) -> String {
    let units = ["B", "KB", "MB", "GB", "TB", "PB", "EB", "ZB"];
    let mut x = bytes;
    let mut u = 0;
    while x >= 1000.0 && u + 1 < units.len() {
        x /= 1000.0;
        u += 1;
    }
    format!("{x:.0} {}", units[u])
}

/// Refuses `count` designs of `links` links at once when their estimated
/// memory exceeds what the machine has; `what` names the setting.
pub fn check_batch_memory(what: &str, count: u64, links: usize) -> Result<(), String> {
    let need = count as f64 * design_bytes(links) as f64;
    match available_memory() {
        Some(have) if need > have as f64 => Err(format!(
            "{what} = {count} designs of {links} links needs about {} of memory at once, but this machine has {} available; use a smaller {what}",
            human(need),
            human(have as f64)
        )),
        _ => Ok(()),
    }
}

/// Refuses a link count above [`MAX_LINKS`].
pub fn check_links(what: &str, links: u64) -> Result<(), String> {
    if links > MAX_LINKS as u64 {
        return Err(format!(
            "{what} = {links} exceeds the maximum of {MAX_LINKS} links (the GPU kernels serve at most 16)"
        ));
    }
    Ok(())
}

/// Refuses `--threads` above [`max_threads`].
pub fn check_threads(threads: usize) -> Result<(), String> {
    let max = max_threads();
    if threads > max {
        return Err(format!(
            "--threads {threads} is more than {max} ({THREADS_PER_CORE} × the {} cores of this machine)",
            cores()
        ));
    }
    Ok(())
}
