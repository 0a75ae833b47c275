//! What people read: trajectories, metric summaries and JSON, plots.

pub mod json;
pub mod plot;
pub mod snapshot;
pub mod study;
pub mod trajectory;

pub use snapshot::Snapshot;
