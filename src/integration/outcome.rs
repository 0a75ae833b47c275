//! What one simulation returns: how it ended, its metrics and its cost.

use super::{Integrator, Schedule};
use crate::metrics::Metrics;

/// How a simulation ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Status {
    /// It ran to the end.
    Ok,
    /// The state became non-finite, or a linear system could not be
    /// factorised, at this time (s).
    Diverged { at: f64 },
    /// The stiff integrator used `sim.max_steps` attempts before the end;
    /// it had reached this time (s).
    StepLimit { at: f64 },
    /// The stiff integrator's step fell below what the time can resolve at
    /// this time (s): the error test could not be met.
    StepUnderflow { at: f64 },
}

/// A design's status as a number, shared by the lanes of the stiff
/// integrator (held in R) and the WGSL kernel's `State.status` (u32).
pub mod code {
    pub const RUNNING: u32 = 0;
    pub const DONE: u32 = 1;
    pub const DIVERGED: u32 = 2;
    pub const STEP_LIMIT: u32 = 3;
    pub const UNDERFLOW: u32 = 4;
    /// The GPU driver cut the kernel short: never a result.
    pub const FAULT: u32 = 5;
}

impl Status {
    /// The status a finished design's code stands for, with the time a
    /// failed one stopped; None while running or after a fault.
    pub fn from_code(c: u32, at: f64) -> Option<Status> {
        match c {
            code::DONE => Some(Status::Ok),
            code::DIVERGED => Some(Status::Diverged { at }),
            code::STEP_LIMIT => Some(Status::StepLimit { at }),
            code::UNDERFLOW => Some(Status::StepUnderflow { at }),
            _ => None,
        }
    }

    /// The name in output files.
    pub fn name(&self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::Diverged { .. } => "diverged",
            Status::StepLimit { .. } => "step_limit",
            Status::StepUnderflow { .. } => "step_underflow",
        }
    }

    /// When a failed simulation stopped.
    pub fn at(&self) -> Option<f64> {
        match *self {
            Status::Ok => None,
            Status::Diverged { at } | Status::StepLimit { at } | Status::StepUnderflow { at } => {
                Some(at)
            }
        }
    }

    pub fn is_ok(&self) -> bool {
        matches!(self, Status::Ok)
    }
}

/// What the integration cost.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stats {
    pub integrator: Integrator,
    /// Accepted steps.
    pub steps: u64,
    /// Rejected step attempts (0 for RK4).
    pub rejected_steps: u64,
    /// Evaluations of the dynamics, samples included: right-hand sides
    /// (RK4; the stiff integrator's linearisations) and net forces (each of
    /// the stiff integrator's Newton iterations, which needs no
    /// factorisation of M).
    pub rhs_evaluations: u64,
    /// RK4's time grid (None for the stiff integrator).
    pub rk4: Option<Schedule>,
}

/// The result of one simulation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Outcome {
    pub status: Status,
    /// The metrics, all NaN unless the status is ok.
    pub metrics: Metrics,
    pub stats: Stats,
}

impl Outcome {
    /// The outcome of a lane that ended with status `code` (at time `at`
    /// if it failed): the metrics from `metrics` if it ran to the end,
    /// NaN otherwise. A lane only ends with a final code; any other reads
    /// as diverged.
    pub fn of_lane(code: f64, at: f64, metrics: impl FnOnce() -> Metrics, stats: Stats) -> Self {
        let status = Status::from_code(code as u32, at).unwrap_or(Status::Diverged { at });
        let metrics = if status.is_ok() {
            metrics()
        } else {
            Metrics::nan()
        };
        Outcome {
            status,
            metrics,
            stats,
        }
    }
}
