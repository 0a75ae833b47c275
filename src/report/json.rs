//! The metrics as JSON, in the units and key names of the file interface.

use serde_json::{json, Value};

use crate::integration::{Outcome, Status};
use crate::metrics::COLUMNS;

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
    let (status, at) = match o.status {
        Status::Ok => ("ok", Value::Null),
        Status::Diverged { at } => ("diverged", json!(at)),
    };
    let mut v = json!({ "status": status, "diverged_at_s": at });
    for ((_, column, k), x) in COLUMNS.iter().zip(o.metrics.values()) {
        v[*column] = finite(x * k);
    }
    v
}
