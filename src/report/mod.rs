//! What people read: trajectories, metric summaries and JSON, plots.

pub mod animation;
pub mod evaluations;
pub mod html;
pub mod json;
pub mod plot;
pub mod snapshot;
pub mod study;
pub mod trajectory;

pub use snapshot::Snapshot;

use crate::integration::Outcome;
use crate::metrics::METRICS;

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

/// What every per-design CSV ends with after the metrics: how the
/// simulation ended and what it cost.
pub const OUTCOME_COLUMNS: [&str; 6] = [
    "status",
    "failed_at_s",
    "integrator",
    "steps",
    "rejected_steps",
    "rhs_evaluations",
];

/// The columns every per-design CSV ends with: each metric with its unit,
/// then [`OUTCOME_COLUMNS`] (`failed_at_s`: when a design that did not end ok stopped).
pub fn outcome_header() -> Vec<String> {
    let mut h: Vec<String> = METRICS.iter().map(|m| m.column.to_string()).collect();
    h.extend(OUTCOME_COLUMNS.map(String::from));
    h
}

/// The cells of [`outcome_header`] for one design; `absent` is the status
/// written for a design that was not simulated.
pub fn outcome_cells(outcome: Option<&Outcome>, absent: &str) -> Vec<String> {
    match outcome {
        Some(o) => {
            let mut r: Vec<String> = METRICS
                .iter()
                .map(|m| cell(m.in_file_units(&o.metrics)))
                .collect();
            let st = &o.stats;
            r.extend([
                o.status.name().to_string(),
                o.status.at().map(cell).unwrap_or_default(),
                st.integrator.name().to_string(),
                st.steps.to_string(),
                st.rejected_steps.to_string(),
                st.rhs_evaluations.to_string(),
            ]);
            r
        }
        None => {
            let mut r: Vec<String> = METRICS.iter().map(|_| String::new()).collect();
            r.push(absent.to_string());
            r.extend((1..OUTCOME_COLUMNS.len()).map(|_| String::new()));
            r
        }
    }
}
