//! One reader for the tool sections of a scenario file (`[search]`,
//! `[sweep]`): known keys with a "did you mean", `--set section.key=value`
//! overrides that carry their origin, and typed values with one set of
//! bounds checks and messages.

use toml_edit::{Item, Table, Value as TomlValue};

use super::{did_you_mean, ConfigError, Quote, Source};

/// Where a value came from: `None` for the file (its line is looked up),
/// or the `--set` that gave it.
pub type Origin = Option<String>;

/// A `[name]` section of a file with its `--set name.key=value` overrides.
pub struct Section<'a> {
    pub name: &'static str,
    pub source: &'a Source,
    pub table: &'a Table,
    /// `(key, value, origin)` in command-line order (the last one wins).
    overrides: Vec<(String, TomlValue, String)>,
}

impl<'a> Section<'a> {
    /// Checks that every key of `table` is one of `keys` and every
    /// `name.key=value` of `overrides` one of `settable` (the other
    /// overrides are left to the caller).
    pub fn new(
        source: &'a Source,
        name: &'static str,
        table: &'a Table,
        keys: &[&'static str],
        settable: &[&'static str],
        overrides: &[String],
    ) -> Result<Self, ConfigError> {
        for (key, _) in table.iter() {
            if !keys.contains(&key) {
                let hint = did_you_mean(key, keys.iter().copied(), Quote::Key);
                return Err(source.error(
                    table,
                    key,
                    format!(
                        "unknown key `{key}` in [{name}]{hint}; valid keys: {}",
                        keys.join(", ")
                    ),
                ));
            }
        }
        let mut parsed = Vec::new();
        let prefix = format!("{name}.");
        for o in overrides.iter().filter(|o| o.starts_with(&prefix)) {
            let origin = format!("--set {o}");
            let (k, v) = o[prefix.len()..].split_once('=').ok_or_else(|| {
                ConfigError::at(&origin, None, format!("expected {name}.key=value"))
            })?;
            let k = k.trim();
            if !settable.contains(&k) {
                let hint = did_you_mean(k, settable.iter().copied(), Quote::Key);
                let what = if keys.contains(&k) {
                    format!("`{name}.{k}` cannot be set from the command line")
                } else {
                    format!("unknown key `{k}` in [{name}]{hint}")
                };
                return Err(ConfigError::at(
                    &origin,
                    None,
                    format!("{what}; settable: {}", settable.join(", ")),
                ));
            }
            let v = v.trim();
            let value = v
                .parse::<TomlValue>()
                .unwrap_or_else(|_| TomlValue::from(v));
            parsed.push((k.to_string(), value, origin));
        }
        Ok(Section {
            name,
            source,
            table,
            overrides: parsed,
        })
    }

    /// The value of `key`: the last override, else the file's.
    pub fn value(&self, key: &str) -> Option<(TomlValue, Origin)> {
        self.overrides
            .iter()
            .rev()
            .find(|(k, _, _)| k == key)
            .map(|(_, v, o)| (v.clone(), Some(o.clone())))
            .or_else(|| {
                self.table
                    .get(key)
                    .and_then(Item::as_value)
                    .map(|v| (v.clone(), None))
            })
    }

    /// Whether `key` is given at all.
    pub fn has(&self, key: &str) -> bool {
        self.value(key).is_some()
    }

    /// An error at `key`: its line in the file, or the `--set` that gave it.
    pub fn error(&self, key: &str, origin: &Origin, message: String) -> ConfigError {
        match origin {
            Some(o) => ConfigError::at(o, None, message),
            None => self.source.error(self.table, key, message),
        }
    }

    /// An error at `key` wherever its value came from.
    pub fn error_at(&self, key: &str, message: String) -> ConfigError {
        let origin = self.value(key).and_then(|(_, o)| o);
        self.error(key, &origin, message)
    }

    /// A whole number ≥ `min`, if given.
    pub fn whole(&self, key: &str, min: u64) -> Result<Option<u64>, ConfigError> {
        match self.value(key) {
            None => Ok(None),
            Some((TomlValue::Integer(i), _)) if *i.value() >= 0 && *i.value() as u64 >= min => {
                Ok(Some(*i.value() as u64))
            }
            Some((v, o)) => Err(self.error(
                key,
                &o,
                format!(
                    "`{}.{key}` must be a whole number ≥ {min}, not {}",
                    self.name,
                    v.to_string().trim()
                ),
            )),
        }
    }

    /// true or false (`default` when not given).
    pub fn boolean(&self, key: &str, default: bool) -> Result<bool, ConfigError> {
        match self.value(key) {
            None => Ok(default),
            Some((TomlValue::Boolean(b), _)) => Ok(*b.value()),
            Some((v, o)) => Err(self.error(
                key,
                &o,
                format!(
                    "`{}.{key}` must be true or false, not {}",
                    self.name,
                    v.to_string().trim()
                ),
            )),
        }
    }

    /// One of `names` (`default` when not given).
    pub fn choice(
        &self,
        key: &str,
        names: &[&'static str],
        default: &'static str,
    ) -> Result<&'static str, ConfigError> {
        match self.value(key) {
            None => Ok(default),
            Some((v, o)) => match names.iter().find(|n| Some(**n) == v.as_str()) {
                Some(n) => Ok(n),
                None => {
                    let hint = v
                        .as_str()
                        .map(|s| did_you_mean(s, names.iter().copied(), Quote::Text))
                        .unwrap_or_default();
                    let listed: Vec<String> = names.iter().map(|n| format!("\"{n}\"")).collect();
                    Err(self.error(
                        key,
                        &o,
                        format!(
                            "`{}.{key}` must be one of {}, not {}{hint}",
                            self.name,
                            listed.join(", "),
                            v.to_string().trim()
                        ),
                    ))
                }
            },
        }
    }
}

/// Whether designs derive h2 = (lm0 + ls0)/2 (docs/model.md §7) unless a
/// section says `equality = false`: the same default for searches and sweeps.
pub const EQUALITY_DEFAULT: bool = true;
