//! The metrics as JSON, in the units and key names of the file interface.

use serde_json::{json, Value};

use crate::integration::Outcome;
use crate::metrics::METRICS;

/// A JSON number, or null where the value is not finite.
pub fn finite(x: f64) -> Value {
    if x.is_finite() {
        json!(x)
    } else {
        Value::Null
    }
}

/// The object printed by `pamsnake simulate --json`.
pub fn outcome(o: &Outcome) -> Value {
    let st = &o.stats;
    let mut v = json!({
        "status": o.status.name(),
        "failed_at_s": o.status.at(),
        "integrator": st.integrator.name(),
        "steps": st.steps,
        "rejected_steps": st.rejected_steps,
        "rhs_evaluations": st.rhs_evaluations,
    });
    for m in &METRICS {
        v[m.column] = finite(m.in_file_units(&o.metrics));
    }
    v
}
