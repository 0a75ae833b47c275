//! What people read: trajectories, metric summaries and JSON, plots.

pub mod json;
pub mod plot;
pub mod snapshot;
pub mod study;
pub mod trajectory;

pub use snapshot::Snapshot;

use crate::integration::{Outcome, Status};
use crate::metrics::COLUMNS;

/// A number for CSV: the shortest text that reads back as the same f64,
/// `inf`/`-inf`, or empty for NaN (a value that does not exist).
pub fn cell(x: f64) -> String {
    if x.is_nan() {
        String::new()
    } else if x.is_infinite() {
        if x > 0.0 { "inf" } else { "-inf" }.into()
    } else {
        format!("{x:?}")
    }
}

/// The columns every per-design CSV ends with: each metric with its unit,
/// then status, diverged_at_s and dt_s.
pub fn outcome_header() -> Vec<String> {
    let mut h: Vec<String> = COLUMNS.iter().map(|c| c.1.to_string()).collect();
    h.extend(["status", "diverged_at_s", "dt_s"].map(String::from));
    h
}

/// The cells of [`outcome_header`] for one design; `absent` is the status
/// written for a design that was not simulated.
pub fn outcome_cells(outcome: Option<&Outcome>, absent: &str) -> Vec<String> {
    match outcome {
        Some(o) => {
            let mut r: Vec<String> = COLUMNS
                .iter()
                .zip(o.metrics.values())
                .map(|((_, _, k), v)| cell(v * k))
                .collect();
            let (status, at) = match o.status {
                Status::Ok => ("ok", String::new()),
                Status::Diverged { at } => ("diverged", cell(at)),
            };
            r.extend([status.to_string(), at, cell(o.schedule.dt)]);
            r
        }
        None => {
            let mut r: Vec<String> = COLUMNS.iter().map(|_| String::new()).collect();
            r.extend([absent.to_string(), String::new(), String::new()]);
            r
        }
    }
}
