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

/// Reads the text file `path`, refusing one over [`MAX_INPUT_BYTES`].
pub fn read_input(path: &std::path::Path) -> std::io::Result<String> {
    use std::io::Read;
    let mut text = String::new();
    std::fs::File::open(path)?
        .take(MAX_INPUT_BYTES + 1)
        .read_to_string(&mut text)?;
    if text.len() as u64 > MAX_INPUT_BYTES {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!(
                "it holds more than {} MiB, the most an input file may",
                MAX_INPUT_BYTES >> 20
            ),
        ));
    }
    Ok(text)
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
