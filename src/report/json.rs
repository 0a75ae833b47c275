//! The metrics as JSON, in the units and key names of the file interface.

use serde_json::{json, Value};

use crate::integration::{Outcome, Status};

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
    let m = &o.metrics;
    let (status, at) = match o.status {
        Status::Ok => ("ok", Value::Null),
        Status::Diverged { at } => ("diverged", json!(at)),
    };
    json!({
        "status": status,
        "diverged_at_s": at,
        "mean_vt_mm_s": finite(m.mean_vt * 1000.0),
        "peak_vt_mm_s": finite(m.peak_vt * 1000.0),
        "net_speed_mm_s": finite(m.net_speed * 1000.0),
        "slip_rms_mm_s": finite(m.slip_rms * 1000.0),
        "work_j": finite(m.work),
        "cost_of_transport": finite(m.cost_of_transport),
        "max_tension_n": finite(m.max_tension),
        "max_contraction": finite(m.max_contraction),
        "saturated_fraction": finite(m.saturated_fraction),
    })
}
