//! Writing to the terminal. `outln!` and `errln!` replace `println!` and
//! `eprintln!` everywhere: those panic when the stream cannot be written
//! (`> /dev/full`), and a closed stream (`>&-`) swallows what they write. A
//! result that could not be written must never look like success, so here
//! a failed write ends the program with exit 1 and says why on the other
//! stream.

use std::fmt;
use std::io::Write;
use std::sync::atomic::{AtomicBool, Ordering};

/// Writes a line to stdout ([`out`]); ends the program when it cannot.
macro_rules! outln {
    () => { $crate::console::out(format_args!("\n")) };
    ($($arg:tt)*) => { $crate::console::out(format_args!("{}\n", format_args!($($arg)*))) };
}

/// Writes to stdout without a newline ([`out`]).
macro_rules! out {
    ($($arg:tt)*) => { $crate::console::out(format_args!($($arg)*)) };
}

/// Writes a line to stderr ([`err`]); ends the program when it cannot.
macro_rules! errln {
    ($($arg:tt)*) => { $crate::console::err(format_args!("{}\n", format_args!($($arg)*))) };
}

static CLOSED: [AtomicBool; 2] = [AtomicBool::new(false), AtomicBool::new(false)];

/// Records which of stdout and stderr the caller closed (`>&-`). Rust's
/// runtime opens /dev/null on a closed standard stream before `main` (so no
/// file the program opens takes its number), and writes to it then succeed
/// unseen; so the binary calls this from `.init_array`, before the runtime
/// starts, and [`out`] and [`err`] treat such a stream as failed.
pub extern "C" fn note_closed_streams() {
    #[cfg(unix)]
    for fd in [1, 2] {
        // SAFETY: fcntl(F_GETFD) only asks about a descriptor number.
        if unsafe { libc::fcntl(fd, libc::F_GETFD) } == -1 {
            CLOSED[fd as usize - 1].store(true, Ordering::Relaxed);
        }
    }
}

/// Writes to stdout and flushes; on failure says so on stderr and exits 1.
pub fn out(args: fmt::Arguments) {
    let result = if CLOSED[0].load(Ordering::Relaxed) {
        Err(std::io::Error::other("it is closed"))
    } else {
        let mut s = std::io::stdout().lock();
        s.write_fmt(args).and_then(|()| s.flush())
    };
    if let Err(e) = result {
        let _ = writeln!(
            std::io::stderr(),
            "error: cannot write to standard output ({e}): the result is lost"
        );
        std::process::exit(1);
    }
}

/// Writes to stderr; on failure says so on stdout and exits 1.
pub fn err(args: fmt::Arguments) {
    let result = if CLOSED[1].load(Ordering::Relaxed) {
        Err(std::io::Error::other("it is closed"))
    } else {
        std::io::stderr().lock().write_fmt(args)
    };
    if let Err(e) = result {
        let _ = writeln!(
            std::io::stdout(),
            "error: cannot write to standard error ({e})"
        );
        let _ = std::io::stdout().flush();
        std::process::exit(1);
    }
}

/// A word as a POSIX shell reads it back: as it is where it is plain,
/// in single quotes otherwise.
pub fn shell_quote(word: &str) -> String {
    let plain = !word.is_empty()
        && word
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "_-./=:,+@%".contains(c));
    if plain {
        word.to_string()
    } else {
        format!("'{}'", word.replace('\'', "'\\''"))
    }
}
