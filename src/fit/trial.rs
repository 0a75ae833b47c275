//! Several trials: a lab films several runs (other frequencies, other
//! floors) and fits the parameters they share. Each `[[experiment]]` entry
//! is a trial with its own file, columns, window, signals, clock offset and
//! weight, and its own scenario keys (`set`, e.g. its gait frequency) over
//! the study's; a single `[experiment]` table is one trial.

use super::experiment::{known_keys, Experiment};
use crate::model::Actuator;
use crate::scenario::{key_by_name, ConfigError, Setting, Source};

/// One filmed run.
#[derive(Clone, Debug)]
pub struct Trial {
    /// `name`, or its position from 1.
    pub name: String,
    pub experiment: Experiment,
    /// Scenario keys this trial sets over the study's (`set`).
    pub overrides: Vec<Setting>,
    /// Its share of the misfit: the trial's weighted mean squared residual
    /// counts `weight / Σ weights` (default 1).
    pub weight: f64,
}

/// Keys of a trial's table besides those of [`Experiment`].
pub const TRIAL_KEYS: [&str; 3] = ["name", "weight", "set"];

/// The trials of `source`: the `[[experiment]]` entries, or the one
/// `[experiment]` table; for a robot of `joints` joints on `actuator`.
pub fn parse(
    source: &Source,
    joints: usize,
    actuator: Actuator,
) -> Result<Vec<Trial>, ConfigError> {
    let item = source.root().get("experiment");
    let tables: Vec<&toml_edit::Table> = match item {
        Some(toml_edit::Item::Table(t)) => vec![t],
        Some(toml_edit::Item::ArrayOfTables(a)) => a.iter().collect(),
        _ => {
            return Err(ConfigError::at(
                &source.origin,
                None,
                "a fit needs an [experiment] table with `file = \"…csv\"`, or one [[experiment]] per trial",
            ))
        }
    };
    if tables.is_empty() {
        return Err(ConfigError::at(
            &source.origin,
            None,
            "[[experiment]] lists no trial",
        ));
    }
    let mut trials: Vec<Trial> = Vec::new();
    for (i, table) in tables.into_iter().enumerate() {
        let mut keys: Vec<&str> = super::experiment::KEYS.to_vec();
        keys.extend(TRIAL_KEYS);
        known_keys(source, table, "experiment", &keys)?;
        let name = match table.get("name") {
            None => (i + 1).to_string(),
            Some(v) => v
                .as_str()
                .filter(|n| {
                    !n.is_empty()
                        && n.chars()
                            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
                })
                .ok_or_else(|| {
                    source.error(
                        table,
                        "name",
                        "a trial's `name` must be letters, digits, `_` or `-` (it names its files and its offset variable)",
                    )
                })?
                .to_string(),
        };
        if trials.iter().any(|t| t.name == name) {
            return Err(source.error(
                table,
                "name",
                format!("two trials are named `{name}`: name each once"),
            ));
        }
        let weight = match table.get("weight") {
            None => 1.0,
            Some(v) => v
                .as_value()
                .and_then(crate::scenario::number)
                .filter(|w| *w > 0.0)
                .ok_or_else(|| {
                    source.error(
                        table,
                        "weight",
                        "a trial's `weight` must be a positive number",
                    )
                })?,
        };
        let mut overrides = Vec::new();
        if let Some(set) = table.get("set") {
            let map = set.as_table_like().ok_or_else(|| {
                source.error(
                    table,
                    "set",
                    "`set` must be a table of scenario keys, e.g. { \"gait.frequency_hz\" = 1.0 }",
                )
            })?;
            for (k, v) in map.iter() {
                let key = key_by_name(k).ok_or_else(|| {
                    source.error(table, "set", format!("`set.{k}` is not a scenario key"))
                })?;
                let value = v.as_value().ok_or_else(|| {
                    source.error(table, "set", format!("`set.{k}` must be a value"))
                })?;
                let origin = format!("{} (trial {name}'s set)", source.origin);
                overrides.push(Setting::from_value(key, value, &origin).map_err(|e| {
                    source.error(table, "set", format!("`set.{k}`: {}", e.message))
                })?);
            }
        }
        let experiment = Experiment::parse(source, table, joints, actuator)?;
        trials.push(Trial {
            name,
            experiment,
            overrides,
            weight,
        });
    }
    Ok(trials)
}
