//! `--backend`, `--precision` and `--threads`, shared by every command that
//! evaluates designs.

use crate::backends::{self, BackendError, BackendKind, Evaluator, Precision, Request};

#[derive(clap::Args, Debug, Clone)]
pub struct BackendArgs {
    /// Where designs are simulated: a hardware GPU if there is one (auto),
    /// any wgpu adapter including software ones (gpu), or the f64 CPU
    /// reference (cpu).
    #[arg(long, value_enum, default_value = "auto")]
    pub backend: BackendKind,
    /// GPU kernel arithmetic (default f64; f32 serves ε ≥ 0.01 mm/s).
    #[arg(long, value_enum)]
    pub precision: Option<Precision>,
    /// CPU worker threads (default: all cores).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
    pub threads: Option<u32>,
}

impl BackendArgs {
    pub fn request(&self) -> Request {
        Request {
            backend: self.backend,
            precision: self.precision,
            threads: self.threads.map(|t| t as usize),
        }
    }

    /// Opens the backend, printing the one-line note of `auto` on stderr.
    pub fn open(&self) -> Result<Box<dyn Evaluator>, BackendError> {
        let (e, note) = backends::open(self.request())?;
        if let Some(n) = note {
            eprintln!("{n}");
        }
        Ok(e)
    }
}
