//! Time integration (MODEL.md §5): the step-size rule from each design's fast
//! mode, and classical RK4 with the sampling of §6.

pub mod rk4;
pub mod schedule;

pub use rk4::{simulate, simulate_from, DivergedAt, Outcome, Rk4, Status};
pub use schedule::{fast_mode, Schedule, SimSettings, StepRule, RK4_STABILITY_LIMIT};
