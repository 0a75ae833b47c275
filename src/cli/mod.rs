//! The `pamsnake` command line.

pub mod backend_args;
mod bench;
mod check;
mod devices;
pub mod fit;
pub mod optimize;
pub mod sensitivity;
mod simulate;
pub mod sweep;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

use crate::backends::BackendError;
use crate::scenario::ConfigError;

/// Design optimisation for snake robots driven by pneumatic artificial muscles.
#[derive(Parser, Debug)]
#[command(name = "pamsnake", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Simulate one scenario on the f64 CPU reference and print its metrics.
    Simulate(simulate::Args),
    /// Search for the best designs (the paper's study without a file).
    Optimize(optimize::Args),
    /// Run a parameter sweep (resumable, shardable).
    Sweep(sweep::Args),
    /// Fit scenario parameters to a recorded experiment.
    Fit(fit::Args),
    /// Merge the shards of a sweep.
    Merge(sweep::MergeArgs),
    /// Sobol or Morris sensitivity of every metric of a finished sweep.
    Sensitivity(sensitivity::Args),
    /// Compare a backend with the f64 reference on a random batch.
    Check(check::Args),
    /// Measure design-steps per second per backend.
    Bench(bench::Args),
    /// List the GPU adapters wgpu can see.
    Devices(devices::Args),
}

/// Bad input from the user (exit code 2), as opposed to a runtime failure
/// (exit code 1).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct BadInput(pub String);

/// A command that ran and wrote its outputs, but whose result is not what
/// was asked for: `pamsnake fit` found nothing better than the starting
/// design, `pamsnake optimize` no feasible design (exit code 3).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct NotImproved(pub String);

/// Runs a parsed command line; returns the process exit code.
pub fn run(cli: Cli) -> ExitCode {
    let result = match cli.command {
        Command::Simulate(args) => simulate::run(args),
        Command::Optimize(args) => optimize::run_cmd(args),
        Command::Sweep(args) => sweep::run_cmd(args),
        Command::Fit(args) => fit::run(args),
        Command::Merge(args) => sweep::merge_cmd(args),
        Command::Sensitivity(args) => sensitivity::run(args),
        Command::Check(args) => check::run(args),
        Command::Bench(args) => bench::run(args),
        Command::Devices(args) => devices::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let bad_input = e.downcast_ref::<ConfigError>().is_some()
                || e.downcast_ref::<BadInput>().is_some()
                || matches!(
                    e.downcast_ref::<BackendError>(),
                    Some(
                        BackendError::CpuIsF64
                            | BackendError::TooManyLinks { .. }
                            | BackendError::Rk4OnGpu
                            | BackendError::F32Eps { .. }
                            | BackendError::F32Links { .. }
                    )
                );
            errln!("error: {e:#}");
            if e.downcast_ref::<NotImproved>().is_some() {
                return ExitCode::from(3);
            }
            ExitCode::from(if bad_input { 2 } else { 1 })
        }
    }
}

/// A clap parser of a whole number ≥ 0 that says what is wrong with
/// `-1`, `1.5` or `1e3` (used with `allow_hyphen_values`).
pub fn whole_u64(flag: &'static str) -> impl Fn(&str) -> Result<u64, String> + Clone {
    move |s: &str| {
        s.trim().parse::<u64>().map_err(|_| {
            format!(
                "{flag} must be a whole number from 0 to {}, not {s:?}",
                u64::MAX
            )
        })
    }
}

/// A clap parser of a count ≥ 1 (designs, batch size, links).
pub fn count_usize(flag: &'static str) -> impl Fn(&str) -> Result<usize, String> + Clone {
    move |s: &str| match s.trim().parse::<u64>() {
        Ok(n) if n >= 1 && usize::try_from(n).is_ok() => Ok(n as usize),
        _ => Err(format!(
            "{flag} must be a whole number from 1 to {}, not {s:?}",
            usize::MAX
        )),
    }
}

/// A clap parser of a finite, positive number of seconds.
pub fn seconds(flag: &'static str) -> impl Fn(&str) -> Result<f64, String> + Clone {
    move |s: &str| match s.trim().parse::<f64>() {
        Ok(x) if x.is_finite() && x > 0.0 => Ok(x),
        _ => Err(format!(
            "{flag} must be a finite number of seconds > 0, not {s:?}"
        )),
    }
}

/// Creates a file for writing, as bad input (exit 2) when it cannot be.
pub fn create_file(path: &std::path::Path) -> anyhow::Result<std::fs::File> {
    std::fs::File::create(path)
        .map_err(|e| BadInput(format!("cannot write {}: {e}", path.display())).into())
}
