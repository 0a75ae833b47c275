//! `fit.json`: what the summary says, for programs (Python's
//! `pamsnake.fit` returns it): per variable the start, the estimate, every
//! interval computed and why it is or is not identifiable; per trial its
//! file, keys, offset, misfit, camera transform and per signal the misfit
//! and the estimated noise; the polish's starts; the command, version and
//! cost.

use serde_json::{json, Value};

use super::{FitResult, FitStudy, Interval, Kind};
use crate::report::json::finite;

fn interval(iv: &Interval) -> Value {
    json!({
        "one_sigma": [finite(iv.one[0]), finite(iv.one[1])],
        "two_sigma": [finite(iv.two[0]), finite(iv.two[1])],
        "open": iv.open,
    })
}

fn points(p: &[(f64, f64, f64)]) -> Value {
    p.iter()
        .map(|&(x, m, d)| json!([finite(x), finite(m), finite(d)]))
        .collect()
}

/// The document; `command` is the command line that ran the fit.
pub fn fit_json(study: &FitStudy, r: &FitResult, command: &[String]) -> Value {
    let variables: Vec<Value> = study
        .variables
        .iter()
        .zip(&r.estimates)
        .map(|(v, e)| {
            let mut intervals = serde_json::Map::new();
            if let Some(iv) = &e.interval {
                intervals.insert(study.settings.uncertainty.name().into(), interval(iv));
            }
            for (m, iv) in &e.other {
                intervals.insert(m.name().into(), interval(iv));
            }
            json!({
                "name": v.name,
                "bounds": [v.lo, v.hi],
                "start": finite(e.start),
                "estimate": finite(e.value),
                "sigma": finite(e.sigma),
                "interval": e.interval.as_ref().map(interval),
                "intervals": intervals,
                "identifiable": e.not_identifiable.is_none(),
                "reason": e.not_identifiable,
                "profile_level": e.level,
                "profile": points(&e.profiled),
                "slice": points(&e.profile),
            })
        })
        .collect();
    let mut k = 0;
    let trials: Vec<Value> = study
        .trials
        .iter()
        .enumerate()
        .map(|(i, t)| {
            let exp = &t.experiment;
            let signals: Vec<Value> = exp
                .signals
                .iter()
                .map(|s| {
                    let v = json!({
                        "name": s.name,
                        "weight": s.weight,
                        "unit": s.unit(),
                        "samples": s.values.len(),
                        "misfit_start": r.start_misfit.as_ref().map(|m| finite(m.per_signal[k])),
                        "misfit": finite(r.misfit.per_signal[k]),
                        "noise": finite(r.noise[k]),
                    });
                    k += 1;
                    v
                })
                .collect();
            let com_unit = exp
                .signals
                .iter()
                .find(|s| s.kind == Kind::Com)
                .map_or("mm", |s| s.unit());
            let transform = r.transforms[i].map(|t| {
                json!({
                    "frame": exp.frame.name(),
                    "rotation_deg": t.rotation.to_degrees(),
                    "scale_per_mm": t.scale,
                    "shift": t.shift,
                    "unit": com_unit,
                    "meaning": "record = scale · R(rotation) · model + shift; the model's x axis is the robot's start heading",
                })
            });
            let set: serde_json::Map<String, Value> = t
                .overrides
                .iter()
                .map(|o| {
                    let v = match o.value {
                        crate::scenario::Value::Number(x) => finite(x),
                        crate::scenario::Value::Name(n) => json!(n),
                        crate::scenario::Value::Auto => json!("auto"),
                        crate::scenario::Value::Recorded(g) => json!(g.file.display().to_string()),
                    };
                    (o.key.path(), v)
                })
                .collect();
            json!({
                "name": t.name,
                "file": exp.file.display().to_string(),
                "weight": t.weight,
                "set": set,
                "window_s": exp.window,
                "samples": exp.t.len(),
                "offset_s": r.offsets[i],
                "length_unit": exp.length_unit,
                "px_per_mm": exp.px_per_mm,
                "misfit_start": r.start_misfit.as_ref().map(|m| finite(m.per_trial[i])),
                "misfit": finite(r.misfit.per_trial[i]),
                "signals": signals,
                "transform": transform,
            })
        })
        .collect();
    let starts: Vec<Value> = r
        .starts
        .iter()
        .map(|p| {
            json!({
                "from": p.from,
                "from_misfit": finite(p.from_misfit),
                "to": p.to,
                "misfit": finite(p.misfit),
                "iterations": p.iterations,
                "stop": p.stop.describe(),
            })
        })
        .collect();
    let lower: Vec<Value> = r
        .lower
        .iter()
        .map(|&(i, x, m)| json!({"variable": study.variables[i].name, "value": x, "misfit": m}))
        .collect();
    json!({
        "program": "pamsnake",
        "version": env!("CARGO_PKG_VERSION"),
        "command": command,
        "study": study.origin,
        "uncertainty": study.settings.uncertainty.name(),
        "tolerance": study.settings.tolerance,
        "variables": variables,
        "misfit": {
            "start": r.start_misfit.as_ref().map(|m| finite(m.total)),
            "fitted": finite(r.misfit.total),
        },
        "trials": trials,
        "starts": starts,
        "lower_misfits": lower,
        "worse_than_start": r.worse_than_start,
        "simulations": r.simulations,
        "uncertainty_simulations": r.uncertainty_simulations,
    })
}
