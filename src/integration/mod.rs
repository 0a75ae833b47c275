//! Time integration (docs/model.md §5): the stiff adaptive default
//! (Kværnø's ESDIRK 3(2)), classical RK4 with its step rule, and the sample
//! grid of §6.

pub mod outcome;
pub mod rk4;
pub mod schedule;
pub mod settings;
pub mod stiff;

pub use outcome::{Outcome, Stats, Status};
pub use rk4::{over_budget, simulate, simulate_rk4, Rk4};
pub use schedule::{fast_mode, Schedule, RK4_STABILITY_LIMIT};
pub use settings::{Integrator, SampleGrid, SimSettings, StepRule};
pub use stiff::{simulate_stiff, Dense, Stiff, Tableau};
