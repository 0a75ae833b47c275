//! `--backend`, `--precision`, `--threads` and `--lanes`, shared by every
//! command that evaluates designs.

use crate::backends::cpu::{isa, Isa};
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
    /// CPU worker threads (default: all cores; at most 4 × the cores).
    #[arg(long, allow_hyphen_values = true, value_parser = threads)]
    pub threads: Option<u32>,
    /// CPU designs side by side in vector registers: auto (the widest the
    /// CPU runs: 8 with AVX-512, 4 with AVX2+FMA, 2 with NEON), or
    /// 1, 2, 4, 8. Every width gives the same results.
    #[arg(long, value_parser = isa::parse_lanes)]
    pub lanes: Option<Isa>,
}

impl BackendArgs {
    pub fn request(&self) -> Request {
        Request {
            backend: self.backend,
            precision: self.precision,
            threads: self.threads.map(|t| t as usize),
            lanes: self.lanes,
        }
    }

    /// Opens the backend, printing the one-line note of `auto` on stderr.
    pub fn open(&self) -> Result<Box<dyn Evaluator>, BackendError> {
        let (e, note) = backends::open(self.request())?;
        if let Some(n) = note {
            errln!("{n}");
        }
        Ok(e)
    }
}

/// `--threads`: a whole number from 1 to [`crate::limits::max_threads`].
fn threads(s: &str) -> Result<u32, String> {
    let n = s
        .trim()
        .parse::<u32>()
        .ok()
        .filter(|&n| n >= 1)
        .ok_or_else(|| format!("--threads must be a whole number ≥ 1, not {s:?}"))?;
    crate::limits::check_threads(n as usize)?;
    Ok(n)
}

/// `--actuator` of bench and check: which actuators' designs to run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Actuators {
    Pd,
    Pneumatic,
    Both,
}

impl Actuators {
    /// The actuators named, PD first.
    pub fn list(self) -> Vec<crate::model::Actuator> {
        use crate::model::Actuator;
        match self {
            Actuators::Pd => vec![Actuator::Pd],
            Actuators::Pneumatic => vec![Actuator::Pneumatic],
            Actuators::Both => vec![Actuator::Pd, Actuator::Pneumatic],
        }
    }
}
