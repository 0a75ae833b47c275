//! `[fit.variables]`: the scenario keys a fit varies, with their bounds.

use crate::scenario::{
    key_by_name, nearest, schema, ConfigError, KeySpec, Scenario, Setting, Source, KEYS,
};

use super::OFFSET_KEY;

/// One fitted quantity: a scenario key (file units) or a trial's time
/// offset, with its bounds.
#[derive(Clone, Debug)]
pub struct Variable {
    /// `section.key`, [`OFFSET_KEY`], or `experiment.NAME.offset_s` for
    /// trial NAME of several.
    pub name: String,
    /// None for a time offset.
    pub key: Option<&'static KeySpec>,
    pub lo: f64,
    pub hi: f64,
    /// The trial whose offset it is (index; 0 for a key).
    pub trial: usize,
}

impl Variable {
    pub fn value(&self, u: f64) -> f64 {
        self.lo + u * (self.hi - self.lo)
    }
    pub fn unit(&self, x: f64) -> f64 {
        ((x - self.lo) / (self.hi - self.lo)).clamp(0.0, 1.0)
    }
}

/// Reads `[fit.variables]` of the `[fit]` table `fit`, for the scenario
/// `start` built from `base` and the trials named `trials`: each a real
/// scenario key that this scenario reads, or a trial's offset
/// ([`OFFSET_KEY`] with one trial, `experiment.NAME.offset_s` with
/// several), with bounds low < high that reach only valid scenarios.
pub fn parse(
    source: &Source,
    fit: &toml_edit::Table,
    base: &[Setting],
    start: &Scenario,
    trials: &[&str],
) -> Result<Vec<Variable>, ConfigError> {
    let vars = fit
        .get("variables")
        .and_then(|i| i.as_table_like())
        .ok_or_else(|| {
            source.error(
                source.root(),
                "fit",
                "[fit.variables] is missing: name the keys to fit with bounds, e.g. \"ground.mu_f\" = [0.01, 0.2]",
            )
        })?;
    let var_table = fit.get("variables").and_then(|i| i.as_table());
    let at = |name: &str, msg: String| match var_table {
        Some(t) => source.error(t, name, msg),
        None => ConfigError::at(&source.origin, None, msg),
    };
    let mut variables = Vec::new();
    for (name, item) in vars.iter() {
        // A trial's clock offset: `experiment.NAME.offset_s`, or the one trial's.
        let trial_offset = name
            .strip_prefix("experiment.")
            .and_then(|r| r.strip_suffix(".offset_s"));
        let mut trial = 0;
        let key = if name == OFFSET_KEY || name == "offset_s" {
            if trials.len() > 1 {
                return Err(at(
                    name,
                    format!(
                        "with several trials, name the one whose clock is fitted: {}",
                        trials
                            .iter()
                            .map(|t| format!("`experiment.{t}.offset_s`"))
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                ));
            }
            None
        } else if let Some(t) = trial_offset {
            trial = trials.iter().position(|n| *n == t).ok_or_else(|| {
                at(
                    name,
                    format!(
                        "no trial is named `{t}`; the trials are {}",
                        trials
                            .iter()
                            .map(|t| format!("`{t}`"))
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                )
            })?;
            None
        } else {
            let key = key_by_name(name).ok_or_else(|| {
                    let paths: Vec<String> = KEYS.iter().map(|k| k.path()).collect();
                    let hint = nearest(name, paths.iter().map(|s| s.as_str()))
                        .map(|s| format!(" (did you mean `{s}`?)"))
                        .unwrap_or_default();
                    at(
                        name,
                        format!(
                            "`{name}` is not a scenario key{hint}; fit variables are scenario keys such as ground.mu_f, control.kp_nm_per_rad, or {OFFSET_KEY}"
                        ),
                    )
                })?;
            if key.kind != crate::scenario::Kind::Real {
                return Err(at(
                    name,
                    format!("`{}` is not a real number and cannot be fitted", key.path()),
                ));
            }
            if let Some(why) = unread(key, start) {
                return Err(at(name, why));
            }
            Some(key)
        };
        let [lo, hi] = item
            .as_value()
            .and_then(crate::scenario::pair)
            .ok_or_else(|| at(name, format!("`{name}` must be bounds [low, high]")))?;
        if !(lo < hi) {
            return Err(at(
                name,
                format!(
                    "the bounds of `{name}` are inverted or empty: [{lo}, {hi}] (want low < high)"
                ),
            ));
        }
        if let Some(k) = key {
            if k.section == "sim" {
                return Err(at(
                        name,
                        format!("`{}` is a simulation setting, not a property of the robot or the ground: set it in the scenario (the fit's own tolerance is `fit.tolerance`)", k.path()),
                    ));
            }
            if let Some(why) = crate::space::Variable::range_error(k, lo, hi, start) {
                return Err(at(name, why));
            }
        }
        let path = match key {
            Some(k) => k.path(),
            None if trials.len() > 1 => format!("experiment.{}.offset_s", trials[trial]),
            None => OFFSET_KEY.to_string(),
        };
        if variables.iter().any(|v: &Variable| v.name == path) {
            return Err(at(name, format!("`{path}` is named twice")));
        }
        variables.push(Variable {
            name: path,
            key,
            lo,
            hi,
            trial,
        });
    }
    if variables.is_empty() {
        return Err(at("", "[fit.variables] names no variable".into()));
    }
    // Bounds that reach invalid scenarios (a negative friction
    // coefficient, say) are refused now, not met as failed simulations.
    for corner in [0.0, 1.0] {
        let mut settings = base.to_vec();
        for v in &variables {
            if let Some(k) = v.key {
                settings.push(Setting::new(k, v.lo + corner * (v.hi - v.lo), "fit"));
            }
        }
        if let Err((path, message)) = Scenario::assemble(&settings).validate() {
            let name = variables
                .iter()
                .find(|v| v.name == path)
                .map_or("", |v| v.name.as_str());
            return Err(at(
                name,
                format!("the bounds allow invalid designs: {message}"),
            ));
        }
    }
    Ok(variables)
}

/// Why a fit of `key` would change nothing in `start`'s model, if so: a key
/// only the other actuator reads (`muscle.r0_mm` with the PD actuator,
/// `control.kp_nm_per_rad` with the pneumatic one), or a sine gait's key
/// with a recorded gait. Such a variable would come out "not identifiable"
/// at best, and look fitted at worst.
pub fn unread(key: &KeySpec, start: &Scenario) -> Option<String> {
    let actuator = start.model.actuator;
    if let Some(mode) = schema::only_for(key).filter(|&m| m != actuator) {
        return Some(format!(
            "`{}` is read only with `actuator.kind = \"{}\"`, and this scenario's actuator is \"{}\": fitting it would change nothing; set `[actuator] kind = \"{}\"` in the scenario or fit another key",
            key.path(),
            mode.name(),
            actuator.name(),
            mode.name()
        ));
    }
    if key.section == "gait" && start.model.gait.recorded.is_some() {
        return Some(format!(
            "`{}` belongs to the sine gait, and this scenario's gait is recorded (kind = \"recorded\"): fitting it would change nothing",
            key.path()
        ));
    }
    None
}
