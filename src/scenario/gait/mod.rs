//! Recorded gaits: joint angles read from a tracking file and turned into a
//! smooth target φd(t) (`[gait] kind = "recorded"`, docs/model.md §3).

pub mod table;

use std::path::{Path, PathBuf};

pub use crate::model::fourier::{Fourier, Wave};
pub use crate::model::recorded::RecordedGait;
pub use table::{Column, Table};

use crate::scenario::{nearest, ConfigError, Source};

/// The `[gait]` keys of a recorded gait (the sine's are in the schema).
pub const KEYS: [&str; 8] = [
    "kind",
    "file",
    "columns",
    "time_unit",
    "angle_unit",
    "harmonics",
    "repeat",
    "period_s",
];

/// Harmonics when `harmonics` is not given.
pub const DEFAULT_HARMONICS: usize = 8;

/// A series further than this from its samples (deg) is reported.
pub const RESIDUAL_NOTE_DEG: f64 = 1.0;

/// Fewest samples a record may have.
pub const MIN_SAMPLES: usize = 4;

/// Joint angles as read: times (s), angles per joint (rad), notes on gaps.
#[derive(Clone, Debug)]
pub struct Record {
    pub t: Vec<f64>,
    pub phi: Vec<Vec<f64>>,
    pub notes: Vec<String>,
}

/// Options of a record as a scenario or an experiment states them.
#[derive(Clone, Debug)]
pub struct Layout {
    pub time_unit: &'static str,
    pub angle_unit: &'static str,
    /// Name → file header, for names that differ from the file's.
    pub columns: Vec<(String, String)>,
}

impl Layout {
    /// The file header holding `name` (`t_s`, `phi1_deg`, `vt_mm_s` …).
    pub fn header<'a>(&'a self, name: &'a str) -> &'a str {
        self.columns
            .iter()
            .find(|(k, _)| k == name)
            .map(|(_, v)| v.as_str())
            .unwrap_or(name)
    }

    /// The time column's name: `t_s` or `t_ms`.
    pub fn time_name(&self) -> String {
        format!("t_{}", self.time_unit)
    }

    /// Joint j's name: `phi1_deg` or `phi1_rad`.
    pub fn joint_name(&self, j: usize) -> String {
        format!("phi{j}_{}", self.angle_unit)
    }

    /// Seconds per time unit.
    pub fn seconds(&self) -> f64 {
        if self.time_unit == "ms" {
            1e-3
        } else {
            1.0
        }
    }

    /// Radians per angle unit.
    pub fn radians(&self) -> f64 {
        if self.angle_unit == "deg" {
            std::f64::consts::PI / 180.0
        } else {
            1.0
        }
    }

    /// How many joints the file holds: `phi1`, `phi2` … while present.
    pub fn joints(&self, table: &Table) -> usize {
        (1..)
            .take_while(|&j| {
                let name = self.joint_name(j);
                table.headers.iter().any(|h| h == self.header(&name))
            })
            .count()
    }

    /// The time column in seconds: present, increasing, at least
    /// [`MIN_SAMPLES`] of them.
    pub fn times(&self, table: &Table) -> Result<Vec<f64>, ConfigError> {
        let t = table::times(table, &table.column(self.header(&self.time_name()))?)?;
        if t.len() < MIN_SAMPLES {
            return Err(ConfigError::at(
                &table.origin,
                None,
                format!(
                    "{} sample(s): a record needs at least {MIN_SAMPLES}",
                    t.len()
                ),
            ));
        }
        Ok(t.iter().map(|v| v * self.seconds()).collect())
    }

    /// The record's times (s, as in the file) and, per joint, its angles
    /// (rad, gaps filled), with notes on what was filled.
    pub fn read(&self, table: &Table, joints: usize) -> Result<Record, ConfigError> {
        let t = self.times(table)?;
        let mut notes = Vec::new();
        let mut phi = Vec::new();
        for j in 1..=joints.max(1) {
            let name = self.joint_name(j);
            let (x, note) = table::fill_gaps(table, &t, &table.column(self.header(&name))?)?;
            notes.extend(note);
            phi.push(x.iter().map(|v| v * self.radians()).collect());
        }
        Ok(Record { t, phi, notes })
    }
}

/// The unit suffixes a column name may end in (longest first), with the key
/// that chooses the unit and the unit's value there.
const UNIT_SUFFIXES: [(&str, &str, &str); 9] = [
    ("_mm_s", "length_unit", "mm"),
    ("_px_s", "length_unit", "px"),
    ("_ms", "time_unit", "ms"),
    ("_s", "time_unit", "s"),
    ("_deg", "angle_unit", "deg"),
    ("_rad", "angle_unit", "rad"),
    ("_mm", "length_unit", "mm"),
    ("_px", "length_unit", "px"),
    ("_kpa", "", "kPa"),
];

/// A column name without its unit (`t_ms` → `t`), and the unit's entry.
fn stem(name: &str) -> (&str, Option<(&'static str, &'static str)>) {
    for (suffix, key, unit) in UNIT_SUFFIXES {
        if let Some(s) = name.strip_suffix(suffix) {
            return (s, Some((key, unit)));
        }
    }
    (name, None)
}

impl Layout {
    /// Refuses a `columns` entry whose name nothing reads (`read`: every
    /// name the study reads). One that is a read name in another unit (`t_s`
    /// with `time_unit = "ms"`) says which name to write.
    pub fn check_read(
        &self,
        source: &Source,
        table: &toml_edit::Table,
        read: &[String],
    ) -> Result<(), ConfigError> {
        for (k, header) in &self.columns {
            if read.iter().any(|r| r == k) {
                continue;
            }
            let (k_stem, k_unit) = stem(k);
            let twin = read.iter().find(|r| stem(r).0 == k_stem);
            let why = match (twin, k_unit) {
                (Some(r), Some((_, ku))) => match stem(r).1 {
                    Some((key, ru)) if !key.is_empty() => format!(
                        "`columns.{k}` maps a column in {ku}, but with `{key} = \"{ru}\"` this study reads `{r}`: write `{r} = \"{header}\"`, or set `{key} = \"{ku}\"`"
                    ),
                    _ => format!("`columns.{k}` maps a column in {ku}, but this study reads `{r}`: write `{r} = \"{header}\"`"),
                },
                _ => format!(
                    "`columns.{k}` names nothing this study reads; it reads {}",
                    read.iter()
                        .map(|r| format!("`{r}`"))
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            };
            return Err(source.error(table, "columns", why));
        }
        Ok(())
    }
}

/// Reads the options shared by a gait and an experiment from `table`
/// (`time_unit`, `angle_unit`, `columns`), checking each.
pub fn layout(source: &Source, table: &toml_edit::Table) -> Result<Layout, ConfigError> {
    let name_of =
        |key: &str, allowed: &'static [&'static str], default: &'static str| match table.get(key) {
            None => Ok(default),
            Some(v) => {
                let s = v.as_str();
                allowed
                    .iter()
                    .find(|a| Some(**a) == s)
                    .copied()
                    .ok_or_else(|| {
                        source.error(
                            table,
                            key,
                            format!(
                                "`{key}` must be one of {}",
                                allowed
                                    .iter()
                                    .map(|a| format!("\"{a}\""))
                                    .collect::<Vec<_>>()
                                    .join(", ")
                            ),
                        )
                    })
            }
        };
    let time_unit = name_of("time_unit", &["s", "ms"], "s")?;
    let angle_unit = name_of("angle_unit", &["deg", "rad"], "deg")?;
    let mut columns = Vec::new();
    if let Some(item) = table.get("columns") {
        let map = item.as_table_like().ok_or_else(|| {
            source.error(
                table,
                "columns",
                "`columns` must be a table such as { phi1_deg = \"Angle 1\" }",
            )
        })?;
        for (k, v) in map.iter() {
            let header = v.as_str().ok_or_else(|| {
                source.error(
                    table,
                    "columns",
                    format!("`columns.{k}` must be a column header (a string)"),
                )
            })?;
            columns.push((k.to_string(), header.to_string()));
        }
    }
    Ok(Layout {
        time_unit,
        angle_unit,
        columns,
    })
}

/// Resolves a file named in a TOML source against the source's folder, as an absolute path.
pub fn resolve(source: &Source, file: &str) -> PathBuf {
    let p = Path::new(file);
    let joined = match Path::new(&source.origin).parent() {
        Some(d) if !p.is_absolute() => d.join(p),
        _ => p.to_path_buf(),
    };
    // Absolute, so that a scenario written elsewhere (fitted.toml) still finds it.
    std::path::absolute(&joined).unwrap_or(joined)
}

/// The recorded gait a `[gait]` table describes, if `kind = "recorded"`.
pub fn parse(
    source: &Source,
    table: &toml_edit::Table,
) -> Result<Option<&'static RecordedGait>, ConfigError> {
    let kind = match table.get("kind").map(|v| v.as_str()) {
        None => "sine",
        Some(Some(k @ ("sine" | "recorded"))) => k,
        Some(other) => {
            let hint = other
                .and_then(|o| nearest(o, ["sine", "recorded"]))
                .map(|s| format!(" (did you mean \"{s}\"?)"))
                .unwrap_or_default();
            return Err(source.error(
                table,
                "kind",
                format!("`gait.kind` must be \"sine\" or \"recorded\"{hint}"),
            ));
        }
    };
    if kind == "sine" {
        if let Some(k) = KEYS[1..].iter().find(|k| table.contains_key(k)) {
            return Err(source.error(
                table,
                k,
                format!("`gait.{k}` belongs to a recorded gait: add `kind = \"recorded\"`"),
            ));
        }
        return Ok(None);
    }
    if let Some(k) = ["amplitude_deg", "frequency_hz", "wave_phase_deg"]
        .iter()
        .find(|k| table.contains_key(k))
    {
        return Err(source.error(
            table,
            k,
            format!("`gait.{k}` belongs to the sine gait, not to kind = \"recorded\""),
        ));
    }
    let file = table.get("file").and_then(|v| v.as_str()).ok_or_else(|| {
        source.error(
            table,
            "kind",
            "a recorded gait needs `file = \"…csv\"` (a string)",
        )
    })?;
    let file = resolve(source, file);
    let layout = layout(source, table)?;
    let harmonics = match table.get("harmonics") {
        None => DEFAULT_HARMONICS,
        Some(v) => match v.as_integer() {
            Some(h) if (1..=crate::model::fourier::MAX_HARMONICS as i64).contains(&h) => h as usize,
            _ => {
                return Err(source.error(
                    table,
                    "harmonics",
                    "`gait.harmonics` must be a whole number from 1 to 64",
                ))
            }
        },
    };
    let repeat = match table.get("repeat") {
        None => false,
        Some(v) => v
            .as_bool()
            .ok_or_else(|| source.error(table, "repeat", "`gait.repeat` must be true or false"))?,
    };
    let period = match table.get("period_s") {
        None => None,
        Some(v) => Some(
            v.as_value()
                .and_then(crate::scenario::number)
                .ok_or_else(|| {
                    source.error(table, "period_s", "`gait.period_s` must be a number")
                })?,
        ),
    };
    let at_file = |m: String| ConfigError::at(file.display().to_string(), None, m);
    let data = Table::read(&file)?;
    let joints = layout.joints(&data);
    let mut read = vec![layout.time_name()];
    read.extend((1..=joints.max(1)).map(|j| layout.joint_name(j)));
    layout.check_read(source, table, &read)?;
    let Record { t, phi, mut notes } = layout.read(&data, joints)?;
    let t: Vec<f64> = t.iter().map(|x| x - t[0]).collect();
    let fourier = Fourier::fit(&t, &phi, harmonics, repeat, period).map_err(at_file)?;
    for (j, r) in fourier.max_residual.iter().enumerate() {
        if r.to_degrees() > RESIDUAL_NOTE_DEG {
            notes.push(format!(
            "{}: the {harmonics}-harmonic series meets the samples of joint {} to within {:.3}°",
            file.display(),
            j + 1,
            r.to_degrees()
        ));
        }
    }
    Ok(Some(intern(RecordedGait {
        file,
        columns: layout.columns,
        time_unit: layout.time_unit,
        angle_unit: layout.angle_unit,
        period,
        t,
        phi,
        notes,
        fourier,
    })))
}

/// The one process-wide copy of `gait`. Recorded gaits are `&'static` so
/// that scenarios, their settings and the GPU's batches stay cheap to copy;
/// a fit, a sweep or a search reads its file once and shares the reference
/// in every evaluation, so nothing is allocated per evaluation. What is
/// parsed again — the same file loaded many times (a Python loop of
/// `Scenario.from_toml`, the fuzz tests) — finds the gait it made before
/// instead of leaking another copy: memory grows with the number of
/// distinct records (file contents and settings), not with the loads.
fn intern(gait: RecordedGait) -> &'static RecordedGait {
    static GAITS: std::sync::Mutex<Vec<&'static RecordedGait>> = std::sync::Mutex::new(Vec::new());
    let mut gaits = GAITS.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(&known) = gaits.iter().find(|&&g| *g == gait) {
        return known;
    }
    let new: &'static RecordedGait = Box::leak(Box::new(gait));
    gaits.push(new);
    new
}
