use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    pamsnake::cli::run(pamsnake::cli::Cli::parse())
}
