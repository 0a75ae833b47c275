use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    quiet_mesa();
    // Rust ignores SIGPIPE, so printing into a closed pipe (`pamsnake … |
    // head`) would panic; the default action ends the process quietly, as
    // for any other command-line tool.
    #[cfg(unix)]
    // SAFETY: called before any thread exists; SIG_DFL is a valid handler.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    pamsnake::cli::run(pamsnake::cli::Cli::parse())
}

/// Which standard streams were closed, seen before Rust's runtime replaces
/// them with /dev/null (see `console::note_closed_streams`).
#[cfg(target_os = "linux")]
#[used]
#[link_section = ".init_array"]
static NOTE_CLOSED_STREAMS: extern "C" fn() = pamsnake::console::note_closed_streams;

/// Mesa's Vulkan drivers print "XDG_RUNTIME_DIR is invalid or not set" on
/// machines without a desktop session whenever wgpu probes them; the message
/// is harmless but alarming. Give it a private runtime folder instead (here,
/// before any thread exists, where setting the environment is sound).
fn quiet_mesa() {
    let usable = std::env::var_os("XDG_RUNTIME_DIR")
        .map(std::path::PathBuf::from)
        .is_some_and(|p| p.is_dir());
    if usable {
        return;
    }
    let user = std::env::var("USER").unwrap_or_else(|_| "user".into());
    let dir = std::env::temp_dir().join(format!("pamsnake-runtime-{user}"));
    if std::fs::create_dir_all(&dir).is_ok() {
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let _ = std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700));
        }
        std::env::set_var("XDG_RUNTIME_DIR", &dir);
    }
}
