//! `[experiment]`: the measured signals a fit matches, read from a tracking
//! file, and the simulated traces they are compared with.

pub use super::frame::{FrameKind, Transform};
pub use super::signals::{Kind, SIDE_NAMES};
use crate::model::Actuator;
use crate::report::trajectory::simulate_recording;
use crate::scenario::gait::{self, Table};
use crate::scenario::{ConfigError, Scenario, Source};

/// One measured signal in file units over the window.
#[derive(Clone, Debug)]
pub struct Signal {
    pub name: String,
    pub kind: Kind,
    pub weight: f64,
    /// Per sample one value, or `[x, y]` for the centre of mass (in the
    /// record's frame).
    pub values: Vec<[f64; 2]>,
    /// The unit of its values, residuals and misfits: the kind's, or `px`
    /// for a centre of mass in pixels with no `px_per_mm`.
    pub unit: &'static str,
}

impl Signal {
    /// The unit residuals and misfits are stated in.
    pub fn unit(&self) -> &'static str {
        self.unit
    }
}

/// The measurement a fit matches.
#[derive(Clone, Debug)]
pub struct Experiment {
    pub file: std::path::PathBuf,
    /// Sample times inside the window, in the file's time axis (s).
    pub t: Vec<f64>,
    /// The file's first time (s): simulated time is `t − t_first + offset`.
    pub t_first: f64,
    /// Offset added to the experiment's clock (s); a fit variable may vary it.
    pub offset: f64,
    pub window: [f64; 2],
    pub signals: Vec<Signal>,
    /// How the simulated centre of mass is carried into the record's frame.
    pub frame: FrameKind,
    /// The record's length unit as written (`mm` or `px`), and its scale
    /// when given: lengths are converted to mm on reading.
    pub length_unit: &'static str,
    pub px_per_mm: Option<f64>,
    /// Gaps filled while reading.
    pub notes: Vec<String>,
}

/// The pseudo-key of the experiment's time offset among fit variables.
pub const OFFSET_KEY: &str = "experiment.offset_s";

/// Keys `[experiment]` accepts (a trial's add [`super::trial::TRIAL_KEYS`]).
pub const KEYS: [&str; 11] = [
    "file",
    "columns",
    "time_unit",
    "angle_unit",
    "length_unit",
    "px_per_mm",
    "com_frame",
    "signals",
    "window_s",
    "offset_s",
    "joints",
];

/// Refuses a key of `table` (named `section`) not in `keys`, naming the nearest.
pub fn known_keys(
    source: &Source,
    table: &toml_edit::Table,
    section: &str,
    keys: &[&str],
) -> Result<(), ConfigError> {
    for (k, _) in table.iter() {
        if !keys.contains(&k) {
            let hint = crate::scenario::nearest(k, keys.iter().copied())
                .map(|s| format!(" (did you mean `{s}`?)"))
                .unwrap_or_default();
            return Err(source.error(
                table,
                k,
                format!(
                    "unknown key `{k}` in [{section}]{hint}; valid keys: {}",
                    keys.join(", ")
                ),
            ));
        }
    }
    Ok(())
}

/// `length_unit`, `px_per_mm` and `com_frame` of `[experiment]`, checked
/// together: a record in pixels needs its scale, given or fitted.
fn frame_keys(
    source: &Source,
    table: &toml_edit::Table,
) -> Result<(&'static str, Option<f64>, FrameKind), ConfigError> {
    let length_unit = match table.get("length_unit").map(|v| v.as_str()) {
        None => "mm",
        Some(Some("mm")) => "mm",
        Some(Some("px")) => "px",
        Some(_) => {
            return Err(source.error(
                table,
                "length_unit",
                "`length_unit` must be \"mm\" or \"px\" (the unit of the record's positions and lengths)",
            ))
        }
    };
    let px_per_mm = match table.get("px_per_mm") {
        None => None,
        Some(v) => Some(
            v.as_value()
                .and_then(crate::scenario::number)
                .filter(|k| *k > 0.0 && k.is_finite())
                .ok_or_else(|| {
                    source.error(
                        table,
                        "px_per_mm",
                        "`px_per_mm` must be a positive number: the record's pixels per millimetre of the floor",
                    )
                })?,
        ),
    };
    if px_per_mm.is_some() && length_unit != "px" {
        return Err(source.error(
            table,
            "px_per_mm",
            "`px_per_mm` converts a record in pixels: add `length_unit = \"px\"`",
        ));
    }
    let raw_px = length_unit == "px" && px_per_mm.is_none();
    let frame = match table.get("com_frame") {
        None if raw_px => FrameKind::Scaled,
        None => FrameKind::Rigid,
        Some(v) => v.as_str().and_then(FrameKind::parse).ok_or_else(|| {
            source.error(
                table,
                "com_frame",
                format!(
                    "`com_frame` must be one of {}: the transform that carries the simulated centre of mass into the record's frame",
                    FrameKind::NAMES.map(|n| format!("\"{n}\"")).join(", ")
                ),
            )
        })?,
    };
    if raw_px && frame != FrameKind::Scaled {
        return Err(source.error(
            table,
            "com_frame",
            "a record in pixels with no `px_per_mm` needs its scale fitted: write `com_frame = \"scaled\"`, or give `px_per_mm`",
        ));
    }
    Ok((length_unit, px_per_mm, frame))
}

impl Experiment {
    /// Reads the experiment table `table` of `source` (its keys already
    /// checked); `joints` is the robot's N − 1 and `actuator` its actuator
    /// (pressures exist only with the pneumatic one).
    pub fn parse(
        source: &Source,
        table: &toml_edit::Table,
        joints: usize,
        actuator: Actuator,
    ) -> Result<Self, ConfigError> {
        let file = table.get("file").and_then(|v| v.as_str()).ok_or_else(|| {
            ConfigError::at(
                &source.origin,
                None,
                "[experiment] needs `file = \"…csv\"` (a string)",
            )
        })?;
        let file = gait::resolve(source, file);
        let layout = gait::layout(source, table)?;
        let (length_unit, px_per_mm, frame) = frame_keys(source, table)?;
        let raw_px = length_unit == "px" && px_per_mm.is_none();
        // A mapped name no signal of this robot reads, or one in another
        // unit than the study's, is refused (a mapped column the chosen
        // signals do not use is fine: a layout may list the file's columns,
        // pressures too, which a PD study refuses as signals, saying why).
        let mut read = vec![layout.time_name()];
        read.extend(
            Kind::all(joints, Actuator::Pneumatic).flat_map(|k| k.columns(&layout, length_unit)),
        );
        layout.check_read(source, table, &read)?;
        let data = Table::read(&file)?;
        let mut notes = Vec::new();
        let t_file = layout.times(&data)?;
        let (first, last) = (t_file[0], t_file[t_file.len() - 1]);
        let window = match table.get("window_s") {
            None => [first, last],
            Some(v) => v
                .as_value()
                .and_then(crate::scenario::pair)
                .ok_or_else(|| {
                    source.error(
                        table,
                        "window_s",
                        "`window_s` must be [start, end] in seconds",
                    )
                })?,
        };
        if !(window[0] < window[1]) {
            return Err(source.error(
                table,
                "window_s",
                format!(
                    "the window [{}, {}] s is inverted or empty: write [start, end] with start < end",
                    window[0], window[1]
                ),
            ));
        }
        if window[0] < first - 1e-9 || window[1] > last + 1e-9 {
            return Err(source.error(
                table,
                "window_s",
                format!(
                    "the window [{}, {}] s lies outside the data, which spans [{first}, {last}] s",
                    window[0], window[1]
                ),
            ));
        }
        let inside: Vec<usize> = (0..t_file.len())
            .filter(|&i| t_file[i] >= window[0] - 1e-12 && t_file[i] <= window[1] + 1e-12)
            .collect();
        if inside.len() < gait::MIN_SAMPLES {
            return Err(source.error(
                table,
                "window_s",
                format!(
                    "the window holds {} sample(s); a fit needs at least {}",
                    inside.len(),
                    gait::MIN_SAMPLES
                ),
            ));
        }
        let offset = match table.get("offset_s") {
            None => 0.0,
            Some(v) => v
                .as_value()
                .and_then(crate::scenario::number)
                .ok_or_else(|| source.error(table, "offset_s", "`offset_s` must be a number"))?,
        };
        // Which signals, with weights: default every joint angle, weight 1.
        let mut wanted: Vec<(String, f64)> = Vec::new();
        match table.get("signals") {
            None => wanted.extend((1..=joints).map(|j| (format!("phi{j}"), 1.0))),
            Some(item) => {
                let map = item.as_table_like().ok_or_else(|| {
                    source.error(
                        table,
                        "signals",
                        "`signals` must be a table of weights, e.g. { phi1 = 1.0, vt = 0.5 }",
                    )
                })?;
                for (k, v) in map.iter() {
                    let w = v
                        .as_value()
                        .and_then(crate::scenario::number)
                        .filter(|w| *w > 0.0)
                        .ok_or_else(|| {
                            source.error(
                                table,
                                "signals",
                                format!("`signals.{k}` must be a positive weight"),
                            )
                        })?;
                    wanted.push((k.to_string(), w));
                }
            }
        }
        if wanted.is_empty() {
            return Err(source.error(table, "signals", "`signals` names no signal"));
        }
        let mut signals = Vec::new();
        for (name, weight) in wanted {
            let kind = Kind::parse(&name, joints, actuator)
                .map_err(|why| source.error(table, "signals", why))?;
            if let Some(twin) = signals.iter().find(|s: &&Signal| s.kind == kind) {
                return Err(source.error(
                    table,
                    "signals",
                    format!(
                        "`{name}` and `{}` are the same signal: name it once",
                        twin.name
                    ),
                ));
            }
            let columns = kind.columns(&layout, length_unit);
            let mut column = |col: &str| -> Result<Vec<f64>, ConfigError> {
                let (x, note) =
                    gait::table::fill_gaps(&data, &t_file, &data.column(layout.header(col))?)?;
                notes.extend(note);
                Ok(x)
            };
            if raw_px && kind.is_length() && kind != Kind::Com {
                return Err(source.error(
                    table,
                    "signals",
                    format!(
                        "`{name}` is a length, and the record is in pixels with no `px_per_mm`: give `px_per_mm` (only the centre of mass path can have its scale fitted)"
                    ),
                ));
            }
            // Lengths in mm; pixels stay pixels only for a path whose scale is fitted.
            let scale = match (kind.is_length(), px_per_mm) {
                (true, Some(k)) => 1.0 / k,
                _ => 1.0,
            };
            let values: Vec<[f64; 2]> = match kind {
                Kind::Com => {
                    let (x, y) = (column(&columns[0])?, column(&columns[1])?);
                    inside
                        .iter()
                        .map(|&i| [x[i] * scale, y[i] * scale])
                        .collect()
                }
                _ => {
                    let a = column(&columns[0])?;
                    let k = match kind {
                        Kind::Joint(_) => layout.radians().to_degrees(),
                        _ => scale,
                    };
                    inside.iter().map(|&i| [a[i] * k, 0.0]).collect()
                }
            };
            signals.push(Signal {
                name,
                kind,
                weight,
                values,
                unit: if raw_px && kind == Kind::Com {
                    "px"
                } else {
                    kind.unit()
                },
            });
        }
        notes.sort();
        notes.dedup();
        Ok(Self {
            file,
            t: inside.iter().map(|&i| t_file[i]).collect(),
            t_first: first,
            offset,
            window,
            signals,
            frame,
            length_unit,
            px_per_mm,
            notes,
        })
    }

    /// Simulated time of each sample under `offset`.
    pub fn sim_times(&self, offset: f64) -> impl Iterator<Item = f64> + '_ {
        self.t.iter().map(move |t| t - self.t_first + offset)
    }

    /// Total number of residuals (a centre-of-mass sample counts twice).
    pub fn residual_count(&self) -> usize {
        self.signals
            .iter()
            .map(|s| s.values.len() * s.kind.components())
            .sum()
    }
}

/// What a simulation shows at its recorded instants (SI).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Trace {
    pub t: Vec<f64>,
    /// Per instant, per joint: φ, φd.
    pub phi: Vec<Vec<f64>>,
    pub phi_des: Vec<Vec<f64>>,
    /// Per instant, per joint, right and left: muscle and spring lengths (m).
    pub lm: Vec<Vec<[f64; 2]>>,
    pub ls: Vec<Vec<[f64; 2]>>,
    /// Per instant, per joint, right and left: the muscles' gauge pressure
    /// (Pa); empty per instant with the PD actuator.
    pub p: Vec<Vec<[f64; 2]>>,
    pub com: Vec<[f64; 2]>,
    pub vt: Vec<f64>,
}

impl Trace {
    /// Simulates `scenario` on the f64 reference, recording every sample
    /// (stiff) or step (rk4); None when it does not finish.
    pub fn of(scenario: &Scenario) -> Option<Self> {
        let mut tr = Trace::default();
        let n = scenario.model.robot.dofs();
        let outcome = simulate_recording(scenario, 1, true, |s| {
            tr.t.push(s.t);
            tr.phi.push(s.y[3..n].to_vec());
            tr.phi_des.push(s.phi_des.clone());
            tr.lm
                .push(s.chains.iter().map(|c| [c[0].lm, c[1].lm]).collect());
            tr.ls
                .push(s.chains.iter().map(|c| [c[0].ls, c[1].ls]).collect());
            tr.p.push(s.muscles.iter().map(|m| [m[0].gauge, m[1].gauge]).collect());
            tr.com.push(s.com);
            tr.vt.push(s.vt);
        });
        outcome.status.is_ok().then_some(tr)
    }

    /// Linear interpolation of `f(instant)` at time t (clamped to the record).
    pub fn at(&self, t: f64, f: impl Fn(usize) -> f64) -> f64 {
        let k = self.t.partition_point(|&x| x < t);
        if k == 0 {
            return f(0);
        }
        if k >= self.t.len() {
            return f(self.t.len() - 1);
        }
        let (a, b) = (self.t[k - 1], self.t[k]);
        let s = (t - a) / (b - a);
        f(k - 1) * (1.0 - s) + f(k) * s
    }

    /// The signal's simulated values at the experiment's samples, file units.
    pub fn signal(&self, exp: &Experiment, signal: &Signal, offset: f64) -> Vec<[f64; 2]> {
        let times: Vec<f64> = exp.sim_times(offset).collect();
        match signal.kind {
            Kind::Joint(j) => times
                .iter()
                .map(|&t| [self.at(t, |k| self.phi[k][j - 1]).to_degrees(), 0.0])
                .collect(),
            Kind::Speed => times
                .iter()
                .map(|&t| [self.at(t, |k| self.vt[k]) * 1000.0, 0.0])
                .collect(),
            Kind::Muscle(j, s) => times
                .iter()
                .map(|&t| [self.at(t, |k| self.lm[k][j - 1][s]) * 1000.0, 0.0])
                .collect(),
            Kind::Spring(j, s) => times
                .iter()
                .map(|&t| [self.at(t, |k| self.ls[k][j - 1][s]) * 1000.0, 0.0])
                .collect(),
            // Checked when the experiment is read: a PD trace has no pressures.
            Kind::Pressure(j, s) => times
                .iter()
                .map(|&t| [self.at(t, |k| self.p[k][j - 1][s]) / 1000.0, 0.0])
                .collect(),
            Kind::Com => {
                let path = self.com_path(exp, offset);
                let t = Transform::fit(exp.frame, &path, &signal.values);
                path.into_iter().map(|p| t.apply(p)).collect()
            }
        }
    }

    /// The simulated centre of mass (mm, the model's frame) at the
    /// experiment's samples.
    pub fn com_path(&self, exp: &Experiment, offset: f64) -> Vec<[f64; 2]> {
        exp.sim_times(offset)
            .map(|t| [0, 1].map(|i| self.at(t, |k| self.com[k][i]) * 1000.0))
            .collect()
    }

    /// The best transform of the simulated path into the record's frame
    /// (`exp.frame`, closed form): the tracker's origin, axes and (for a
    /// pixel record) scale are nuisance constants fitted with the rest. A
    /// path referred to one noisy sample (its first) instead would add that
    /// sample's error to every residual, correlated, and the reported σ
    /// would not see it (docs/fitting.md).
    pub fn com_transform(&self, exp: &Experiment, signal: &Signal, offset: f64) -> Transform {
        Transform::fit(exp.frame, &self.com_path(exp, offset), &signal.values)
    }
}
