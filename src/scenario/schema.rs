//! Every key a scenario file may set: section, name, unit and how it maps
//! onto the SI model. These names are the project's file interface.

use std::f64::consts::PI;

use super::Scenario;
use crate::integration::{Integrator, StepRule};
use crate::model::Actuator;

/// What a key accepts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// A finite real number.
    Real,
    /// A whole number.
    Count,
    /// A finite real number, or the string "auto".
    RealOrAuto,
    /// One of these names (a string).
    Name(&'static [&'static str]),
}

/// A value as written in a file, in the file's units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Value {
    Number(f64),
    Auto,
    Name(&'static str),
    /// A recorded gait (`[gait] kind = "recorded"`), read once per load.
    Recorded(&'static crate::scenario::gait::RecordedGait),
}

/// One settable key.
pub struct KeySpec {
    pub section: &'static str,
    pub name: &'static str,
    pub kind: Kind,
    /// What it is, with its unit and default.
    pub help: &'static str,
    /// Writes the value (file units) into the scenario (SI).
    pub apply: fn(&mut Scenario, Value),
    /// Reads the scenario's value back in file units.
    pub read: fn(&Scenario) -> Value,
}

impl std::fmt::Debug for KeySpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}.{}", self.section, self.name)
    }
}

impl KeySpec {
    /// `section.name`.
    pub fn path(&self) -> String {
        format!("{}.{}", self.section, self.name)
    }
}

fn num(v: Value) -> f64 {
    match v {
        Value::Number(x) => x,
        Value::Auto | Value::Name(_) | Value::Recorded(_) => f64::NAN,
    }
}

macro_rules! key {
    ($section:literal, $name:literal, $kind:ident, $help:literal, |$s:ident, $x:ident| $apply:expr, |$r:ident| $read:expr) => {
        KeySpec {
            section: $section,
            name: $name,
            kind: Kind::$kind,
            help: $help,
            apply: |$s: &mut Scenario, v: Value| {
                let $x = num(v);
                $apply;
            },
            read: |$r: &Scenario| Value::Number($read),
        }
    };
}

/// Sections a scenario has, in file order.
pub const SECTIONS: [&str; 8] = [
    "robot", "ground", "gait", "control", "actuator", "muscle", "valve", "sim",
];

/// All keys. Millimetres are converted by dividing by 1000 (not multiplying by
/// 1e-3, which is 1 ulp off and breaks the exact equality 2·h2 = lm0 + ls0).
pub static KEYS: &[KeySpec] = &[
    key!(
        "robot",
        "links",
        Count,
        "number of links N ≥ 2 (default 2)",
        |s, x| s.model.robot.links = x as usize,
        |s| s.model.robot.links as f64
    ),
    key!(
        "robot",
        "h1_mm",
        Real,
        "link length h1 (mm, default 111.4)",
        |s, x| s.model.robot.h1 = x / 1000.0,
        |s| s.model.robot.h1 * 1000.0
    ),
    key!(
        "robot",
        "h2_mm",
        Real,
        "joint-to-anchor distance h2 (mm, default 40.7)",
        |s, x| s.model.robot.h2 = x / 1000.0,
        |s| s.model.robot.h2 * 1000.0
    ),
    key!(
        "robot",
        "w_mm",
        Real,
        "half width of a link w (mm, default 25.97)",
        |s, x| s.model.robot.w = x / 1000.0,
        |s| s.model.robot.w * 1000.0
    ),
    key!(
        "robot",
        "lm0_mm",
        Real,
        "muscle rest length lm0 (mm, default 66.4)",
        |s, x| s.model.robot.lm0 = x / 1000.0,
        |s| s.model.robot.lm0 * 1000.0
    ),
    key!(
        "robot",
        "ls0_mm",
        Real,
        "spring rest length ls0 (mm, default 15.0)",
        |s, x| s.model.robot.ls0 = x / 1000.0,
        |s| s.model.robot.ls0 * 1000.0
    ),
    key!(
        "robot",
        "k_n_per_mm",
        Real,
        "spring stiffness k (N/mm, default 0.464)",
        |s, x| s.model.robot.k = x * 1000.0,
        |s| s.model.robot.k / 1000.0
    ),
    key!(
        "robot",
        "m_kg",
        Real,
        "mass of one link m (kg, default 0.082)",
        |s, x| s.model.robot.m = x,
        |s| s.model.robot.m
    ),
    key!(
        "robot",
        "contraction_limit",
        Real,
        "PAM contraction limit κ, fraction of lm0 (default 0.25)",
        |s, x| s.model.robot.contraction_limit = x,
        |s| s.model.robot.contraction_limit
    ),
    key!(
        "ground",
        "mu_n",
        Real,
        "sideways friction coefficient μn (default 0.5)",
        |s, x| s.model.ground.mu_n = x,
        |s| s.model.ground.mu_n
    ),
    key!(
        "ground",
        "mu_f",
        Real,
        "forward friction coefficient μf (default 0.05)",
        |s, x| s.model.ground.mu_f = x,
        |s| s.model.ground.mu_f
    ),
    key!(
        "ground",
        "mu_b",
        Real,
        "backward friction coefficient μb (default 0.15)",
        |s, x| s.model.ground.mu_b = x,
        |s| s.model.ground.mu_b
    ),
    key!(
        "ground",
        "eps_mm_s",
        Real,
        "friction regularisation speed ε of tanh(v/ε) (mm/s, default 0.001)",
        |s, x| s.model.ground.eps = x / 1000.0,
        |s| s.model.ground.eps * 1000.0
    ),
    key!(
        "ground",
        "g_m_s2",
        Real,
        "gravitational acceleration g (m/s², default 9.81)",
        |s, x| s.model.ground.g = x,
        |s| s.model.ground.g
    ),
    key!(
        "gait",
        "amplitude_deg",
        Real,
        "joint wave amplitude α (deg, default 15)",
        |s, x| s.model.gait.amplitude = x * PI / 180.0,
        |s| s.model.gait.amplitude * 180.0 / PI
    ),
    key!(
        "gait",
        "frequency_hz",
        Real,
        "joint wave frequency ω/2π (Hz, default 0.5)",
        |s, x| s.model.gait.omega = 2.0 * PI * x,
        |s| s.model.gait.omega / (2.0 * PI)
    ),
    key!(
        "gait",
        "wave_phase_deg",
        Real,
        "phase lag β between neighbouring joints (deg, default 360/(links − 1))",
        |s, x| s.wave_phase = Some(x * PI / 180.0),
        |s| s.model.gait.phase * 180.0 / PI
    ),
    key!(
        "control",
        "kp_nm_per_rad",
        Real,
        "proportional gain kp (N·m/rad, default 29)",
        |s, x| s.model.control.kp = x,
        |s| s.model.control.kp
    ),
    key!(
        "control",
        "kd_nms_per_rad",
        Real,
        "derivative gain kd (N·m·s/rad, default 1.2)",
        |s, x| s.model.control.kd = x,
        |s| s.model.control.kd
    ),
    KeySpec {
        section: "sim",
        name: "integrator",
        kind: Kind::Name(&Integrator::NAMES),
        help: "\"stiff\" (adaptive L-stable ESDIRK 3(2) of Kværnø with Newton iterations; the default) or \"rk4\" (classical fixed step)",
        apply: |s, v| {
            if let Value::Name(name) = v {
                s.sim.integrator = Integrator::from_name(name).unwrap_or(Integrator::Stiff);
            }
        },
        read: |s| Value::Name(s.sim.integrator.name()),
    },
    key!(
        "sim",
        "rtol",
        Real,
        "relative tolerance of the stiff integrator, in (0, 1) (default 2e-7)",
        |s, x| s.sim.rtol = x,
        |s| s.sim.rtol
    ),
    key!(
        "sim",
        "atol",
        Real,
        "absolute tolerance of the stiff integrator in units of each component's scale (h1 for x, y; 1 rad for angles; per second for rates), in (0, 1) (default 2e-7)",
        |s, x| s.sim.atol = x,
        |s| s.sim.atol
    ),
    key!(
        "sim",
        "sample_s",
        Real,
        "spacing of the samples the metrics are time means over (s, default 1e-3; stiff only, rk4 samples its steps)",
        |s, x| s.sim.sample_s = x,
        |s| s.sim.sample_s
    ),
    key!(
        "sim",
        "max_steps",
        Count,
        "most step attempts of the stiff integrator per design, and most steps of RK4's grid; beyond it the design ends with status step_limit (default 10000000)",
        |s, x| s.sim.max_steps = x as u64,
        |s| s.sim.max_steps as f64
    ),
    KeySpec {
        section: "sim",
        name: "dt_s",
        kind: Kind::RealOrAuto,
        help: "RK4's step (s), or \"auto\" to choose it from the fast mode (default \"auto\"; rk4 only)",
        apply: |s, v| {
            s.sim.dt = match v {
                Value::Auto | Value::Name(_) | Value::Recorded(_) => StepRule::Auto,
                Value::Number(x) => StepRule::Fixed(x),
            }
        },
        read: |s| match s.sim.dt {
            StepRule::Auto => Value::Auto,
            StepRule::Fixed(x) => Value::Number(x),
        },
    },
    key!(
        "sim",
        "max_dt_s",
        Real,
        "largest automatic RK4 step (s, default 1e-4; rk4 only)",
        |s, x| s.sim.max_dt = x,
        |s| s.sim.max_dt
    ),
    key!(
        "sim",
        "duration_s",
        Real,
        "simulated duration T (s, default 10)",
        |s, x| s.sim.duration = x,
        |s| s.sim.duration
    ),
    key!(
        "sim",
        "settle_s",
        Real,
        "time before sampling starts (s, default 2)",
        |s, x| s.sim.settle = x,
        |s| s.sim.settle
    ),
    KeySpec {
        section: "actuator",
        name: "kind",
        kind: Kind::Name(&Actuator::NAMES),
        help: "\"pd\" (default: §3's PD torque law) or \"pneumatic\" (McKibben muscles on valves and air, docs/model.md §10)",
        apply: |s, v| {
            if let Value::Name(name) = v {
                s.model.actuator = Actuator::from_name(name).unwrap_or_default();
            }
        },
        read: |s| Value::Name(s.model.actuator.name()),
    },
    key!(
        "robot",
        "joint_damping_nms_per_rad",
        Real,
        "viscous joint damping c_j (N·m·s/rad, default 0.02; pneumatic only)",
        |s, x| s.model.pneumatic.joint_damping = x,
        |s| s.model.pneumatic.joint_damping
    ),
    key!(
        "gait",
        "duty",
        Real,
        "share of each period a muscle's valve fills, in (0, 1) (default 0.5; pneumatic only)",
        |s, x| s.model.pneumatic.duty = x,
        |s| s.model.pneumatic.duty
    ),
    key!(
        "muscle",
        "r0_mm",
        Real,
        "bladder radius r0 (mm, default 5)",
        |s, x| s.model.pneumatic.r0 = x / 1000.0,
        |s| s.model.pneumatic.r0 * 1000.0
    ),
    key!(
        "muscle",
        "braid_deg",
        Real,
        "braid angle θ0 at rest, in (0, 54.7356) (deg, default 25)",
        |s, x| s.model.pneumatic.braid = x * PI / 180.0,
        |s| s.model.pneumatic.braid * 180.0 / PI
    ),
    key!(
        "muscle",
        "end_k",
        Real,
        "end-effect factor k_e of Tondu–Lopez's force (default 1.25)",
        |s, x| s.model.pneumatic.end_k = x,
        |s| s.model.pneumatic.end_k
    ),
    key!(
        "valve",
        "supply_kpa",
        Real,
        "supply pressure above the atmosphere (kPa, default 300)",
        |s, x| s.model.pneumatic.supply = x * 1000.0,
        |s| s.model.pneumatic.supply / 1000.0
    ),
    key!(
        "valve",
        "c_dm3_s_bar",
        Real,
        "sonic conductance C of ISO 6358 (dm³/(s·bar), default 0.1)",
        |s, x| s.model.pneumatic.conductance = x / 1e8,
        |s| s.model.pneumatic.conductance * 1e8
    ),
    key!(
        "valve",
        "b",
        Real,
        "critical pressure ratio b of ISO 6358, in [0, 0.999) (default 0.3)",
        |s, x| s.model.pneumatic.critical_ratio = x,
        |s| s.model.pneumatic.critical_ratio
    ),
    key!(
        "valve",
        "dead_ml",
        Real,
        "dead volume per muscle: tubing and fittings (mL, default 1)",
        |s, x| s.model.pneumatic.dead_volume = x / 1e6,
        |s| s.model.pneumatic.dead_volume * 1e6
    ),
    key!(
        "valve",
        "polytropic_n",
        Real,
        "polytropic index n of the air in a muscle, in [1, 1.4] (default 1.2)",
        |s, x| s.model.pneumatic.polytropic = x,
        |s| s.model.pneumatic.polytropic
    ),
    key!(
        "valve",
        "switch_ms",
        Real,
        "valve switching time: the smooth opening and closing (ms, default 5)",
        |s, x| s.model.pneumatic.switch_s = x / 1000.0,
        |s| s.model.pneumatic.switch_s * 1000.0
    ),
];

/// Keys only one actuator reads: set in the other mode they would be
/// ignored, so they are refused naming the mode.
pub fn only_for(key: &KeySpec) -> Option<Actuator> {
    match (key.section, key.name) {
        ("muscle" | "valve", _) | ("gait", "duty") | ("robot", "joint_damping_nms_per_rad") => {
            Some(Actuator::Pneumatic)
        }
        ("control", _) | ("gait", "amplitude_deg") | ("robot", "contraction_limit") => {
            Some(Actuator::Pd)
        }
        _ => None,
    }
}

/// `gait.kind`, the recorded gait's one setting; not in [`KEYS`], so a sine
/// scenario's files and tables stay as they were.
pub static GAIT_KIND: KeySpec = KeySpec {
    section: "gait",
    name: "kind",
    kind: Kind::Name(&["sine", "recorded"]),
    help: "\"sine\" (default) or \"recorded\" (joint angles from `file`, see docs/model.md §3)",
    apply: |s, v| {
        s.model.gait.recorded = match v {
            Value::Recorded(r) => Some(r),
            _ => None,
        }
    },
    read: |s| match s.model.gait.recorded {
        Some(r) => Value::Recorded(r),
        None => Value::Name("sine"),
    },
};

/// The key `section.name`, if it exists.
pub fn find(section: &str, name: &str) -> Option<&'static KeySpec> {
    KEYS.iter().find(|k| k.section == section && k.name == name)
}
