//! Scenario files: every parameter of docs/model.md as TOML in the paper's units,
//! with `--set section.key=value` overrides and errors that name file, line
//! and the nearest valid key.

mod error;
pub mod gait;
mod run_length;
pub mod schema;
pub mod section;
mod source;

use std::path::Path;

pub use error::{did_you_mean, nearest, ConfigError, Quote};
pub use schema::{KeySpec, Kind, Value, KEYS, SECTIONS};
pub use source::Source;

use crate::integration::{Integrator, SimSettings, StepRule};
use crate::model::Actuator;
use crate::model::{Gait, Model};

/// Largest joint amplitude the chains' side rule is valid for (deg).
pub const MAX_PLAUSIBLE_AMPLITUDE_DEG: f64 = 60.0;
/// Fewest integration steps per gait period that resolve it.
const MIN_STEPS_PER_PERIOD: f64 = 20.0;

/// A model with its simulation settings: one complete design to simulate.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Scenario {
    pub model: Model,
    pub sim: SimSettings,
    /// β when given explicitly (rad); otherwise it follows the link count.
    wave_phase: Option<f64>,
}

/// One assignment `section.key = value`, remembered with where it came from.
#[derive(Clone, Debug)]
pub struct Setting {
    pub key: &'static KeySpec,
    pub value: Value,
    /// File path or `--set`, for messages.
    pub origin: String,
    pub line: Option<usize>,
}

impl Setting {
    /// Parses a command-line override `section.key=value`.
    pub fn parse_override(text: &str) -> Result<Self, ConfigError> {
        let origin = format!("--set {text}");
        let (path, raw) = text
            .split_once('=')
            .ok_or_else(|| ConfigError::at(&origin, None, "expected section.key=value"))?;
        let (section, name) = path.trim().split_once('.').ok_or_else(|| {
            ConfigError::at(
                &origin,
                None,
                "expected section.key=value, e.g. robot.links=4",
            )
        })?;
        let key = lookup(section, name).map_err(|m| ConfigError::at(&origin, None, m))?;
        let raw = raw.trim();
        let item = raw
            .parse::<toml_edit::Value>()
            .unwrap_or_else(|_| toml_edit::Value::from(raw));
        let value = convert(key, &item).map_err(|m| ConfigError::at(&origin, None, m))?;
        Ok(Self {
            key,
            value,
            origin,
            line: None,
        })
    }

    /// The assignment `key = value` of a TOML value, checked as a file's or
    /// `--set`'s would be (type, integer counts, finiteness, names), with
    /// the same messages; `origin` says where it came from.
    pub fn from_value(
        key: &'static KeySpec,
        value: &toml_edit::Value,
        origin: &str,
    ) -> Result<Self, ConfigError> {
        let value = convert(key, value).map_err(|m| ConfigError::at(origin, None, m))?;
        Ok(Self {
            key,
            value,
            origin: origin.to_string(),
            line: None,
        })
    }

    /// An assignment made by the program itself (a sweep, a search).
    pub fn new(key: &'static KeySpec, value: f64, origin: &str) -> Self {
        Self {
            key,
            value: Value::Number(value),
            origin: origin.to_string(),
            line: None,
        }
    }
}

/// A finite TOML number (an integer or a float).
pub fn number(v: &toml_edit::Value) -> Option<f64> {
    match v {
        toml_edit::Value::Integer(i) => Some(*i.value() as f64),
        toml_edit::Value::Float(f) if f.value().is_finite() => Some(*f.value()),
        _ => None,
    }
}

/// `[a, b]`: exactly two finite numbers (bounds, a reference point).
pub fn pair(v: &toml_edit::Value) -> Option<[f64; 2]> {
    let a = v.as_array()?;
    let xs: Option<Vec<f64>> = a.iter().map(number).collect();
    <[f64; 2]>::try_from(xs?.as_slice()).ok()
}

/// The key a study or sweep names as a variable: `section.key`, or a key
/// name that is unique across sections (`h1_mm`, `amplitude_deg`).
pub fn key_by_name(name: &str) -> Option<&'static KeySpec> {
    if let Some((section, key)) = name.split_once('.') {
        return schema::find(section, key);
    }
    let mut hits = KEYS.iter().filter(|k| k.name == name);
    match (hits.next(), hits.next()) {
        (Some(k), None) => Some(k),
        _ => None,
    }
}

/// Finds `section.name`, or explains what exists.
pub fn lookup(section: &str, name: &str) -> Result<&'static KeySpec, String> {
    if !SECTIONS.contains(&section) {
        let hint = did_you_mean(section, SECTIONS, Quote::Section);
        return Err(format!(
            "unknown section [{section}]{hint}; sections are {}",
            SECTIONS.map(|s| format!("[{s}]")).join(", ")
        ));
    }
    schema::find(section, name).ok_or_else(|| {
        let names: Vec<&str> = KEYS
            .iter()
            .filter(|k| k.section == section)
            .map(|k| k.name)
            .collect();
        let hint = did_you_mean(name, names.iter().copied(), Quote::Key);
        format!(
            "unknown key `{name}` in [{section}]{hint}; valid keys: {}",
            names.join(", ")
        )
    })
}

/// Converts a TOML value to what `key` accepts.
fn convert(key: &KeySpec, value: &toml_edit::Value) -> Result<Value, String> {
    let path = key.path();
    let x = match value {
        toml_edit::Value::Integer(i) => *i.value() as f64,
        // A count is an integer: a float such as 1e19 would be cast to a
        // saturated usize and allocate without bound.
        toml_edit::Value::Float(f) if key.kind == Kind::Count => {
            return Err(format!(
                "`{path}` must be a whole number written as an integer (e.g. 4), not {}",
                written(value)
            ))
        }
        toml_edit::Value::Float(f) => *f.value(),
        toml_edit::Value::String(s) if key.kind == Kind::RealOrAuto && s.value() == "auto" => {
            return Ok(Value::Auto)
        }
        toml_edit::Value::String(s) if matches!(key.kind, Kind::Name(_)) => {
            let Kind::Name(names) = key.kind else {
                unreachable!()
            };
            return match names.iter().find(|n| **n == s.value()) {
                Some(n) => Ok(Value::Name(n)),
                None => {
                    let hint = did_you_mean(s.value(), names.iter().copied(), Quote::Text);
                    Err(format!(
                        "`{path}` must be one of {}, not \"{}\"{hint}",
                        names
                            .iter()
                            .map(|n| format!("\"{n}\""))
                            .collect::<Vec<_>>()
                            .join(", "),
                        s.value()
                    ))
                }
            };
        }
        other => {
            let expected = match key.kind {
                Kind::Real => "a number",
                Kind::Count => "a whole number",
                Kind::RealOrAuto => "a number or \"auto\"",
                Kind::Name(_) => "a name",
            };
            // `--set` takes what TOML cannot read as text: a number too
            // large for an integer arrives here as a string.
            let too_big = matches!(other, toml_edit::Value::String(s)
                if s.value().trim().parse::<f64>().is_ok_and(|x| x.abs() > i64::MAX as f64));
            return Err(if too_big && key.kind == Kind::Count {
                format!(
                    "`{path}` must be a whole number, not {} (beyond the largest integer, {})",
                    written(other).trim_matches('"'),
                    i64::MAX
                )
            } else {
                // A string as written (quoted); anything else by its type too.
                let shown = match other {
                    toml_edit::Value::String(_) => written(other),
                    _ => format!("{} {}", other.type_name(), written(other)),
                };
                format!("`{path}` must be {expected}, not {shown}")
            });
        }
    };
    if let Kind::Name(names) = key.kind {
        let names: Vec<String> = names.iter().map(|n| format!("\"{n}\"")).collect();
        return Err(format!(
            "`{path}` must be one of {}, not the number {x}",
            names.join(", ")
        ));
    }
    if !x.is_finite() {
        return Err(format!("`{path}` must be finite, not {x}"));
    }
    // Converted to SI (mm / 1000, degrees · π/180) such a value becomes 0 or
    // a subnormal, and the message about it would name another number.
    if x != 0.0 && x.abs() < TINIEST {
        return Err(format!(
            "`{path}` = {} is too small to compute with: a magnitude below {TINIEST:e} underflows once converted to SI",
            written(value)
        ));
    }
    if key.kind == Kind::Count && (x.fract() != 0.0 || x < 0.0) {
        return Err(format!("`{path}` must be a whole number, not {x}"));
    }
    Ok(Value::Number(x))
}

impl Scenario {
    /// The pneumatic mode's hard rules (docs/model.md §10): values that
    /// break the model, with the reason.
    fn validate_pneumatic(&self) -> Result<(), (&'static str, String)> {
        let a = &self.model.pneumatic;
        let max_braid = crate::model::pneumatic::MAX_BRAID_ANGLE.to_degrees();
        let checks: [(&'static str, bool, String); 10] = [
            ("muscle.r0_mm", a.r0 > 0.0, format!("`muscle.r0_mm` must be positive, not {}", num(a.r0 * 1000.0))),
            (
                "muscle.braid_deg",
                a.braid > 0.0 && a.braid < crate::model::pneumatic::MAX_BRAID_ANGLE,
                format!(
                    "`muscle.braid_deg` = {} must lie in (0, {max_braid:.4})°: at {max_braid:.4}° (atan √2) and beyond, a McKibben muscle does not contract",
                    num(a.braid * 180.0 / std::f64::consts::PI)
                ),
            ),
            ("muscle.end_k", a.end_k > 0.0, format!("`muscle.end_k` must be positive, not {}", num(a.end_k))),
            ("valve.supply_kpa", a.supply > 0.0, format!("`valve.supply_kpa` must be positive (a pressure above the atmosphere), not {}", num(a.supply / 1000.0))),
            ("valve.c_dm3_s_bar", a.conductance >= 0.0, format!("`valve.c_dm3_s_bar` must not be negative, not {}", num(a.conductance * 1e8))),
            ("valve.b", (0.0..crate::model::pneumatic::LAMINAR_RATIO).contains(&a.critical_ratio), format!("`valve.b` must lie in [0, 0.999), not {}", num(a.critical_ratio))),
            ("valve.dead_ml", a.dead_volume > 0.0, format!("`valve.dead_ml` must be positive (a volume), not {}", num(a.dead_volume * 1e6))),
            ("valve.polytropic_n", (1.0..=1.4).contains(&a.polytropic), format!("`valve.polytropic_n` must lie in [1, 1.4] (isothermal to adiabatic air), not {}", num(a.polytropic))),
            ("valve.switch_ms", a.switch_s > 0.0, format!("`valve.switch_ms` must be positive, not {}", num(a.switch_s * 1000.0))),
            ("robot.joint_damping_nms_per_rad", a.joint_damping >= 0.0, format!("`robot.joint_damping_nms_per_rad` must not be negative, not {}", num(a.joint_damping))),
        ];
        for (key, ok, why) in checks {
            if !ok {
                return Err((key, why));
            }
        }
        if let Err(why) = a.muscle(self.model.robot.lm0).validate() {
            return Err(("muscle.end_k", why));
        }
        if !(a.duty > 0.0 && a.duty < 1.0) {
            return Err((
                "gait.duty",
                format!("`gait.duty` must lie in (0, 1), not {}", num(a.duty)),
            ));
        }
        let w = self.model.gait.omega * a.switch_s;
        if let Err(why) = crate::model::pneumatic::validate_schedule(a.duty, w) {
            return Err((
                "valve.switch_ms",
                format!(
                    "the valves' switching time {} ms does not fit the schedule at {} Hz with duty {}: {why}",
                    num(a.switch_s * 1000.0),
                    num(self.model.gait.omega / (2.0 * std::f64::consts::PI)),
                    num(a.duty)
                ),
            ));
        }
        Ok(())
    }
}

/// Smallest non-zero magnitude a key takes (far below any physical value;
/// below it, dividing by 1000 leaves the normal numbers).
const TINIEST: f64 = 1e-300;

/// A TOML value as the user wrote it.
fn written(value: &toml_edit::Value) -> String {
    value.to_string().trim().to_string()
}

/// A number for a message: huge and tiny values in exponent form, not 300 digits.
fn num(x: f64) -> String {
    if x != 0.0 && !(1e-4..1e6).contains(&x.abs()) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

/// A scenario with the non-fatal findings about it.
#[derive(Clone, Debug)]
pub struct Loaded {
    pub scenario: Scenario,
    pub warnings: Vec<String>,
}

impl Scenario {
    /// The defaults with `links` links, the gait's phase lag following N.
    pub fn with_links(links: usize) -> Self {
        Scenario {
            model: Model::with_links(links),
            ..Scenario::default()
        }
    }

    /// The settings a TOML source makes. Sections in `extra` belong to
    /// someone else (a study's `[search]`, say) and are left alone.
    pub fn settings(source: &Source, extra: &[&str]) -> Result<Vec<Setting>, ConfigError> {
        let mut out = Vec::new();
        for (section, item) in source.root().iter() {
            if extra.contains(&section) {
                continue;
            }
            if !SECTIONS.contains(&section) {
                let all: Vec<&str> = SECTIONS.iter().chain(extra).copied().collect();
                let hint = did_you_mean(section, all.iter().copied(), Quote::Section);
                let listed: Vec<String> = all.iter().map(|s| format!("[{s}]")).collect();
                return Err(source.error(
                    source.root(),
                    section,
                    format!(
                        "unknown section [{section}]{hint}; sections are {}",
                        listed.join(", ")
                    ),
                ));
            }
            let table = item.as_table().ok_or_else(|| {
                source.error(
                    source.root(),
                    section,
                    format!("[{section}] must be a table"),
                )
            })?;
            if section == "gait" {
                if let Some(r) = crate::scenario::gait::parse(source, table)? {
                    out.push(Setting {
                        key: &schema::GAIT_KIND,
                        value: Value::Recorded(r),
                        origin: source.origin.clone(),
                        line: source.key_line(table, "kind"),
                    });
                }
            }
            for (name, value) in table.iter() {
                if section == "gait" && crate::scenario::gait::KEYS.contains(&name) {
                    continue;
                }
                let key = lookup(section, name).map_err(|m| source.error(table, name, m))?;
                let v = value.as_value().ok_or_else(|| {
                    source.error(
                        table,
                        name,
                        format!("`{}` must be a value, not a table", key.path()),
                    )
                })?;
                let value = convert(key, v).map_err(|m| source.error(table, name, m))?;
                out.push(Setting {
                    key,
                    value,
                    origin: source.origin.clone(),
                    line: source.key_line(table, name),
                });
            }
        }
        Ok(out)
    }

    /// The scenario `settings` make from the defaults, in order, unchecked
    /// (a search checks its own constraints first).
    pub fn assemble(settings: &[Setting]) -> Scenario {
        let mut s = Scenario::default();
        for setting in settings {
            (setting.key.apply)(&mut s, setting.value);
        }
        s.model.gait.phase = s
            .wave_phase
            .unwrap_or_else(|| Gait::for_links(s.model.robot.links).phase);
        s
    }

    /// Builds and validates a scenario from the defaults and `settings`, in order.
    pub fn build(settings: &[Setting]) -> Result<Loaded, ConfigError> {
        let s = Scenario::assemble(settings);
        if s.model.gait.recorded.is_some() {
            // A recorded gait replaces the sine: its keys would be ignored.
            if let Some(st) = settings
                .iter()
                .find(|st| st.key.section == "gait" && !std::ptr::eq(st.key, &schema::GAIT_KIND))
            {
                return Err(ConfigError::at(
                    st.origin.clone(),
                    st.line,
                    format!(
                        "`{}` belongs to the sine gait, and this scenario's gait is recorded (kind = \"recorded\"): it would be ignored",
                        st.key.path()
                    ),
                ));
            }
        }
        // A key only the other actuator reads would be ignored.
        if let Some((st, mode)) = settings.iter().find_map(|st| {
            schema::only_for(st.key)
                .filter(|&m| m != s.model.actuator)
                .map(|m| (st, m))
        }) {
            return Err(ConfigError::at(
                st.origin.clone(),
                st.line,
                format!(
                    "`{}` is read only with `actuator.kind = \"{}\"`, and this scenario's actuator is \"{}\": it would be ignored",
                    st.key.path(),
                    mode.name(),
                    s.model.actuator.name()
                ),
            ));
        }
        if s.model.actuator == Actuator::Pneumatic && s.model.gait.recorded.is_some() {
            let st = settings
                .iter()
                .rev()
                .find(|st| std::ptr::eq(st.key, &schema::GAIT_KIND));
            return Err(ConfigError::at(
                st.map_or(String::new(), |st| st.origin.clone()),
                st.and_then(|st| st.line),
                "a recorded gait gives the PD controller's joint targets; the pneumatic actuator follows its valve schedule (frequency_hz, wave_phase_deg, duty): use `kind = \"sine\"` or `actuator.kind = \"pd\"`",
            ));
        }
        // Each integrator's own keys would be ignored by the other (their
        // defaults, which study.toml files spell out, change nothing).
        let defaults = Scenario::default();
        let (idle, why): (&[&str], &str) = match s.sim.integrator {
            Integrator::Stiff => (
                &["sim.dt_s", "sim.max_dt_s"],
                "sets the step of `sim.integrator = \"rk4\"`, and this scenario's integrator is \"stiff\" (adaptive, set by `sim.rtol` and `sim.atol`): it would be ignored; add `sim.integrator = \"rk4\"` or leave the key out",
            ),
            Integrator::Rk4 => (
                &["sim.rtol", "sim.atol", "sim.sample_s"],
                "belongs to the stiff integrator, and this scenario's integrator is \"rk4\" (fixed steps of `sim.dt_s`, sampled at every step end): it would be ignored; leave it out",
            ),
        };
        if let Some(st) = settings.iter().find(|st| {
            idle.contains(&st.key.path().as_str()) && st.value != (st.key.read)(&defaults)
        }) {
            return Err(ConfigError::at(
                st.origin.clone(),
                st.line,
                format!("`{}` {why}", st.key.path()),
            ));
        }
        let origin_of = |path: &str| {
            settings
                .iter()
                .rev()
                .find(|st| st.key.path() == path)
                .map(|st| (st.origin.clone(), st.line))
        };
        let warnings = s
            .validate()
            .map_err(|(path, message)| match origin_of(path) {
                Some((origin, line)) => ConfigError::at(origin, line, message),
                None => ConfigError::new(message),
            })?;
        Ok(Loaded {
            scenario: s,
            warnings,
        })
    }

    /// Loads a scenario file (or the defaults, with no file) and applies
    /// command-line overrides `section.key=value`.
    pub fn load(path: Option<&Path>, overrides: &[String]) -> Result<Loaded, ConfigError> {
        let mut settings = match path {
            Some(p) => Scenario::settings(&Source::read(p)?, &[])?,
            None => Vec::new(),
        };
        for o in overrides {
            settings.push(Setting::parse_override(o)?);
        }
        Scenario::build(&settings)
    }

    /// Checks the hard rules; returns warnings for the soft ones, or the
    /// offending key and message.
    pub fn validate(&self) -> Result<Vec<String>, (&'static str, String)> {
        let r = &self.model.robot;
        let g = &self.model.ground;
        let c = &self.model.control;
        let sim = &self.sim;
        let positive = [
            ("robot.h1_mm", r.h1),
            ("robot.h2_mm", r.h2),
            ("robot.w_mm", r.w),
            ("robot.lm0_mm", r.lm0),
            ("robot.ls0_mm", r.ls0),
            ("robot.k_n_per_mm", r.k),
            ("robot.m_kg", r.m),
            ("ground.eps_mm_s", g.eps),
            ("ground.g_m_s2", g.g),
            ("sim.max_dt_s", sim.max_dt),
            ("sim.duration_s", sim.duration),
        ];
        for (path, x) in positive {
            if !(x > 0.0) {
                return Err((
                    path,
                    format!("`{path}` must be positive, not {}", display(path, self)),
                ));
            }
        }
        let non_negative = [
            ("ground.mu_n", g.mu_n),
            ("ground.mu_f", g.mu_f),
            ("ground.mu_b", g.mu_b),
            ("control.kp_nm_per_rad", c.kp),
            ("control.kd_nms_per_rad", c.kd),
            ("sim.settle_s", sim.settle),
        ];
        for (path, x) in non_negative {
            if !(x >= 0.0) {
                return Err((
                    path,
                    format!("`{path}` must not be negative, not {}", display(path, self)),
                ));
            }
        }
        // Friction, the cost of transport and ε's regularisation scale with
        // m g: far from any planet's (Ceres 0.28, Jupiter 24.8 m/s²) they
        // underflow or overflow instead of describing a robot.
        if !(1e-3..=1e3).contains(&g.g) {
            return Err((
                "ground.g_m_s2",
                format!(
                    "`ground.g_m_s2` must lie in [0.001, 1000] m/s², not {}",
                    num(g.g)
                ),
            ));
        }
        if self.model.actuator == Actuator::Pneumatic {
            self.validate_pneumatic()?;
        }
        if r.links < 2 {
            return Err((
                "robot.links",
                format!("`robot.links` must be at least 2, not {}", r.links),
            ));
        }
        if let Err(m) = crate::limits::check_links("`robot.links`", r.links as u64) {
            return Err(("robot.links", m));
        }
        if !(r.contraction_limit > 0.0 && r.contraction_limit < 1.0) {
            return Err((
                "robot.contraction_limit",
                format!(
                    "`robot.contraction_limit` must lie in (0, 1), not {}",
                    r.contraction_limit
                ),
            ));
        }
        if r.h2 > r.h1 / 2.0 {
            return Err((
                "robot.h2_mm",
                format!(
                    "h2 = {} mm exceeds h1/2 = {} mm: the anchors must fit on the link (h2 ≤ h1/2)",
                    num(r.h2 * 1000.0),
                    num(r.h1 * 500.0)
                ),
            ));
        }
        if let StepRule::Fixed(dt) = sim.dt {
            if !(dt > 0.0) {
                return Err((
                    "sim.dt_s",
                    format!("`sim.dt_s` must be positive or \"auto\", not {dt}"),
                ));
            }
            if dt > sim.duration {
                return Err((
                    "sim.dt_s",
                    format!(
                        "`sim.dt_s` = {dt} s exceeds the duration {} s",
                        sim.duration
                    ),
                ));
            }
        }
        if sim.settle >= sim.duration {
            return Err((
                "sim.settle_s",
                format!(
                    "`sim.settle_s` = {} s must be shorter than `sim.duration_s` = {} s",
                    num(sim.settle),
                    num(sim.duration)
                ),
            ));
        }
        for (path, x) in [("sim.rtol", sim.rtol), ("sim.atol", sim.atol)] {
            if !(x > 0.0 && x < 1.0) {
                return Err((path, format!("`{path}` must lie in (0, 1), not {x}")));
            }
        }
        if sim.max_steps == 0 {
            return Err((
                "sim.max_steps",
                "`sim.max_steps` must be at least 1, not 0".to_string(),
            ));
        }
        if sim.integrator == Integrator::Stiff {
            sample_grid_rule(sim)?;
        }
        let gait = &self.model.gait;
        if gait.recorded.is_none() {
            let sine = [
                (
                    "gait.amplitude_deg",
                    gait.amplitude.to_degrees(),
                    MAX_AMPLITUDE_DEG,
                ),
                (
                    "gait.wave_phase_deg",
                    gait.phase.to_degrees(),
                    MAX_WAVE_PHASE_DEG,
                ),
                (
                    "gait.frequency_hz",
                    gait.omega / std::f64::consts::TAU,
                    MAX_FREQUENCY_HZ,
                ),
            ];
            for (path, x, most) in sine {
                // (The slack covers the round trip through radians.)
                if !(x.abs() <= most * (1.0 + 1e-12)) {
                    return Err((
                        path,
                        format!(
                            "`{path}` must lie within ±{most}, not {}",
                            display(path, self)
                        ),
                    ));
                }
            }
        }
        if let Some(rec) = gait.recorded {
            if rec.joints() != r.links - 1 {
                return Err((
                    "gait.kind",
                    format!(
                        "the recorded gait {} drives {} joint(s) (phi1 … phi{}), the robot has {} links, so {} joint(s)",
                        rec.file.display(),
                        rec.joints(),
                        rec.joints(),
                        r.links,
                        r.links - 1
                    ),
                ));
            }
        }
        let mut warnings = self.plausibility();
        let residual = r.equality_residual();
        // A file's decimals round h2, lm0 and ls0 on their own: a residual of
        // a few of their ulps is the constraint holding, not a design choice.
        if residual.abs() > 8.0 * f64::EPSILON * (r.lm0 + r.ls0) {
            warnings.push(format!(
                "2·h2 − lm0 − ls0 = {:.6} mm ≠ 0: the chains are {} at rest (the design constraint 2·h2 = lm0 + ls0 does not hold)",
                residual * 1000.0,
                if residual > 0.0 { "pre-tensioned" } else { "slack" }
            ));
        }
        Ok(warnings)
    }

    /// Values outside the model's validity, which still run: an amplitude
    /// beyond the chains' side rule, a gait period too few steps resolve, a
    /// duration that samples less than one period after settling.
    pub fn plausibility(&self) -> Vec<String> {
        let mut out = Vec::new();
        if self.sim.integrator == Integrator::Stiff {
            for (key, x) in [("sim.rtol", self.sim.rtol), ("sim.atol", self.sim.atol)] {
                if x > LOOSE_TOLERANCE {
                    out.push(format!(
                        "`{key}` = {x} is loose: metrics are good to about that much at best (the default is 1e-6)"
                    ));
                }
            }
        }
        let gait = &self.model.gait;
        if let Some(rec) = gait.recorded {
            out.extend(rec.notes.iter().cloned());
            return out;
        }
        let amplitude = gait.amplitude.to_degrees().abs();
        if amplitude > MAX_PLAUSIBLE_AMPLITUDE_DEG {
            out.push(format!(
                "`gait.amplitude_deg` = {amplitude} is beyond ~{MAX_PLAUSIBLE_AMPLITUDE_DEG}°, where the chains' side rule stops holding: results are outside the model's validity"
            ));
        }
        if gait.omega > 0.0 && gait.omega.is_finite() {
            let period = 2.0 * std::f64::consts::PI / gait.omega;
            // What resolves the gait: the sample grid (stiff) or the step (rk4).
            let (step, what, keys) = match (self.sim.integrator, self.sim.dt) {
                (Integrator::Stiff, _) => (self.sim.sample_s, "samples", "`sim.sample_s`"),
                (Integrator::Rk4, StepRule::Fixed(dt)) => (dt, "steps", "`sim.dt_s`"),
                (Integrator::Rk4, StepRule::Auto) => (self.sim.max_dt, "steps", "`sim.max_dt_s`"),
            };
            if step > period / MIN_STEPS_PER_PERIOD {
                out.push(format!(
                    "the gait period {period:.3e} s is resolved by only {:.1} {what} of {step:.3e} s (want ≥ {MIN_STEPS_PER_PERIOD}): lower {keys} or `gait.frequency_hz`",
                    period / step
                ));
            }
            if self.sim.duration < self.sim.settle + period {
                out.push(format!(
                    "`sim.duration_s` = {} s is shorter than `sim.settle_s` + one gait period ({} + {period:.3} s): the metrics average less than one cycle",
                    self.sim.duration, self.sim.settle
                ));
            }
        }
        out
    }

    /// Every key's value, in file units, in schema order.
    pub fn values(&self) -> Vec<(&'static KeySpec, Value)> {
        KEYS.iter().map(|k| (k, (k.read)(self))).collect()
    }

    /// The scenario as a complete TOML file in the paper's units.
    pub fn to_toml(&self) -> String {
        let mut out = String::new();
        for section in SECTIONS {
            if self.model.actuator == Actuator::Pd
                && matches!(section, "actuator" | "muscle" | "valve")
            {
                continue;
            }
            out.push_str(&format!("[{section}]\n"));
            for (key, value) in self
                .values()
                .into_iter()
                .filter(|(k, _)| k.section == section)
                // A recorded gait replaces the sine's keys.
                .filter(|(k, _)| k.section != "gait" || self.model.gait.recorded.is_none())
                // Only the actuator's own keys (a PD scenario's text is as it was).
                .filter(|(k, _)| schema::only_for(k).is_none_or(|m| m == self.model.actuator))
                .filter(|(k, _)| k.section != "actuator" || self.model.actuator != Actuator::Pd)
            {
                let v = match value {
                    Value::Recorded(_) => continue,
                    Value::Auto => "\"auto\"".to_string(),
                    Value::Name(n) => format!("\"{n}\""),
                    Value::Number(x) if key.kind == Kind::Count => format!("{}", x as i64),
                    Value::Number(x) => format!("{x:?}"),
                };
                out.push_str(&format!("{} = {v}\n", key.name));
            }
            if let (Some(rec), "gait") = (self.model.gait.recorded, section) {
                out.push_str(&rec.to_toml());
            }
            out.push('\n');
        }
        out
    }
}

/// The sine gait's bounds (file units): a joint target beyond a half turn,
/// a lag between neighbours beyond a whole turn (the same wave as its
/// remainder) or a wave faster than 1 kHz (far beyond any muscle's
/// bandwidth) is a mistake, and huge values would overflow the
/// conversions to radians or the sine's argument reduction.
pub const MAX_AMPLITUDE_DEG: f64 = 180.0;
pub const MAX_WAVE_PHASE_DEG: f64 = 360.0;
pub const MAX_FREQUENCY_HZ: f64 = 1000.0;

/// Tolerances above this are warned about as loose.
pub const LOOSE_TOLERANCE: f64 = 1e-3;

/// The largest number of samples one design may take (a bound on the work
/// per design, and what fits the GPU kernel's counters).
pub const MAX_SAMPLES: f64 = 1e9;

/// The sample grid must divide the window: `T` and `t_settle` whole
/// multiples of `sample_s` (to 1e-6 of a sample), at least two samples in
/// the window, and no more than [`MAX_SAMPLES`].
fn sample_grid_rule(sim: &SimSettings) -> Result<(), (&'static str, String)> {
    let s = sim.sample_s;
    let (shown, duration, settle) = (num(s), num(sim.duration), num(sim.settle));
    let path = "sim.sample_s";
    if !(s > 0.0) {
        return Err((path, format!("`{path}` must be positive, not {shown}")));
    }
    let whole = |x: f64| (x / s - (x / s).round()).abs() <= 1e-6;
    if sim.duration / s > MAX_SAMPLES {
        return Err((
            path,
            format!(
                "`{path}` = {shown} s gives {:.3e} samples over {duration} s, more than {MAX_SAMPLES:e}",
                sim.duration / s
            ),
        ));
    }
    if !whole(sim.duration) || !whole(sim.settle) {
        return Err((
            path,
            format!(
                "`{path}` = {shown} s must divide `sim.duration_s` = {duration} s and `sim.settle_s` = {settle} s into whole numbers of samples"
            ),
        ));
    }
    if (sim.duration - sim.settle) / s < 2.0 - 1e-6 {
        return Err((
            path,
            format!(
                "`{path}` = {shown} s leaves fewer than 3 samples in the window [{}, {}] s",
                sim.settle, sim.duration
            ),
        ));
    }
    Ok(())
}

fn display(path: &str, s: &Scenario) -> String {
    let (section, name) = path.split_once('.').unwrap_or((path, ""));
    match schema::find(section, name).map(|k| (k.read)(s)) {
        Some(Value::Number(x)) => num(x),
        Some(Value::Auto) => "auto".into(),
        Some(Value::Name(n)) => n.into(),
        Some(Value::Recorded(r)) => r.file.display().to_string(),
        None => String::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pairs_are_exactly_two_finite_numbers() {
        let v = |t: &str| t.parse::<toml_edit::Value>().unwrap();
        assert_eq!(pair(&v("[1, 2.5]")), Some([1.0, 2.5]));
        for bad in ["[1]", "[1, 2, 3]", "[\"x\", 1, 2]", "[1, nan]", "3"] {
            assert_eq!(pair(&v(bad)), None, "{bad}");
        }
    }
}
