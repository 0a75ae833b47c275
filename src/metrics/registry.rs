//! The metric registry: each metric of docs/model.md §6 once, with
//! everything its consumers need (CSV and JSON columns, the `simulate`
//! printout, objectives, the CPU/GPU comparison, heatmaps and plots).
//! A new metric is one entry here plus its physics (CPU and WGSL twins).

use super::Metrics;

/// Whether an objective on the metric is maximised or minimised.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sense {
    Maximize,
    Minimize,
}

/// The largest relative difference (against [`Metric::floor`]) a backend
/// may show against the f64 CPU reference. Measured on lavapipe (README,
/// "Backends"); the limits leave a margin over what was measured.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tolerance {
    /// f64, designs with the same step sequence (rounding alone).
    pub f64_same_steps: f64,
    /// f64, designs whose step sequences parted.
    pub f64_other_steps: f64,
    /// f32, either.
    pub f32: f64,
}

/// One metric.
#[derive(Clone, Copy, Debug)]
pub struct Metric {
    /// The name in study files and messages, e.g. `mean_vt`.
    pub name: &'static str,
    /// Its column in CSV and JSON (with the unit), e.g. `mean_vt_mm_s`.
    pub column: &'static str,
    /// The file unit as printed (`""` for a pure number).
    pub unit: &'static str,
    /// The symbol of docs/model.md §6, for axis labels.
    pub symbol: &'static str,
    /// What it is, in a few words (the `simulate` printout's last column).
    pub meaning: &'static str,
    /// From SI to the file unit.
    pub factor: f64,
    /// The sense of an objective on it.
    pub sense: Sense,
    /// The scale (SI) below which a difference is measured against the
    /// floor instead of the value, so values near zero do not inflate
    /// relative differences (1 for a fraction: an absolute difference).
    pub floor: f64,
    pub tolerance: Tolerance,
    /// The metric's value (SI).
    pub get: fn(&Metrics) -> f64,
}

impl Metric {
    /// The value in the file unit.
    pub fn in_file_units(&self, m: &Metrics) -> f64 {
        (self.get)(m) * self.factor
    }

    /// `|a − b| / max(|b|, floor)` (SI values; 0 when equal, infinities too).
    pub fn relative_difference(&self, a: f64, b: f64) -> f64 {
        // Equal, or undefined in both (the pneumatic metrics of a PD design).
        if a == b || (a.is_nan() && b.is_nan()) {
            return 0.0;
        }
        let abs = (a - b).abs();
        if abs.is_finite() {
            abs / b.abs().max(self.floor)
        } else {
            f64::INFINITY
        }
    }

    /// A file-unit value for people: five decimals, or five significant
    /// digits below 0.01 (slip is ~1e-5 mm/s in stick).
    pub fn display(&self, file_value: f64) -> String {
        if file_value != 0.0 && file_value.abs() < 1e-2 {
            format!("{file_value:.4e}")
        } else {
            format!("{file_value:.5}")
        }
    }

    /// An axis label: symbol, name and unit, e.g. `⟨v_t⟩, mean_vt (mm/s)`.
    pub fn label(&self) -> String {
        if self.unit.is_empty() {
            format!("{}, {}", self.symbol, self.name)
        } else {
            format!("{}, {} ({})", self.symbol, self.name, self.unit)
        }
    }
}

/// Speeds: a floor of 1e-3 mm/s.
const SPEED_FLOOR: f64 = 1e-6;
/// The tolerance of every metric but the saturated share.
const TOLERANCE: Tolerance = Tolerance {
    f64_same_steps: 1e-6,
    f64_other_steps: 1e-3,
    f32: 2e-3,
};
/// The air metrics' floor (normal m³): a draw below one normal millilitre in the
/// window (the module draws 121 NmL in its 3-s window) is a trickle into
/// muscles held at the supply, set by a p_s − p of a fraction of a pascal,
/// which f32 resolves to 0.03 Pa only: for such a design (valves that do not
/// switch in a 0.24-s window) the f32 kernel drew 1.24 NµL (3%) more than
/// the reference's 40.7 NµL.
pub const AIR_FLOOR: f64 = 1e-6;
/// The air metrics' tolerance: the f32 kernel drew up to 2.0e-3 more air
/// than the resolved reference (tests/gpu_agreement.rs, 26 of 30 pneumatic
/// designs on lavapipe; 2.3e-3 over 15 before ṗ's slopes were fixed).
const AIR_TOLERANCE: Tolerance = Tolerance {
    f32: 5e-3,
    ..TOLERANCE
};

/// Every metric, in the order of [`Metrics`]'s fields and of the files.
pub const METRICS: [Metric; 14] = [
    Metric {
        name: "mean_vt",
        column: "mean_vt_mm_s",
        unit: "mm/s",
        symbol: "⟨v_t⟩",
        meaning: "mean forward speed",
        factor: 1000.0,
        sense: Sense::Maximize,
        floor: SPEED_FLOOR,
        tolerance: TOLERANCE,
        get: |m| m.mean_vt,
    },
    Metric {
        name: "peak_vt",
        column: "peak_vt_mm_s",
        unit: "mm/s",
        symbol: "max v_t",
        meaning: "largest sampled forward speed",
        factor: 1000.0,
        sense: Sense::Maximize,
        floor: SPEED_FLOOR,
        tolerance: TOLERANCE,
        get: |m| m.peak_vt,
    },
    Metric {
        name: "net_speed",
        column: "net_speed_mm_s",
        unit: "mm/s",
        symbol: "|Δp|/T",
        meaning: "centre-of-mass displacement over time",
        factor: 1000.0,
        sense: Sense::Maximize,
        floor: SPEED_FLOOR,
        tolerance: TOLERANCE,
        get: |m| m.net_speed,
    },
    Metric {
        name: "slip_rms",
        column: "slip_rms_mm_s",
        unit: "mm/s",
        symbol: "v_n,rms",
        meaning: "root-mean-square sideways slip",
        factor: 1000.0,
        sense: Sense::Minimize,
        floor: SPEED_FLOOR,
        // f32: 3.4e-3 measured on a pneumatic N = 2 design slipping at
        // 4e-4 mm/s, far inside friction's ε (1e-2 mm/s in f32); PD
        // designs stay within 2e-3.
        tolerance: Tolerance {
            f32: 5e-3,
            ..TOLERANCE
        },
        get: |m| m.slip_rms,
    },
    Metric {
        name: "work",
        column: "work_j",
        unit: "J",
        symbol: "W",
        meaning: "positive work of the activated chains",
        factor: 1.0,
        sense: Sense::Minimize,
        floor: 1e-6,
        tolerance: TOLERANCE,
        get: |m| m.work,
    },
    Metric {
        name: "cost_of_transport",
        column: "cost_of_transport",
        unit: "",
        symbol: "CoT",
        meaning: "W / (N m g · distance)",
        factor: 1.0,
        sense: Sense::Minimize,
        floor: 1e-3,
        tolerance: TOLERANCE,
        get: |m| m.cost_of_transport,
    },
    Metric {
        name: "max_tension",
        column: "max_tension_n",
        unit: "N",
        symbol: "T_max",
        meaning: "largest chain tension",
        factor: 1.0,
        sense: Sense::Minimize,
        floor: 1e-3,
        tolerance: TOLERANCE,
        get: |m| m.max_tension,
    },
    Metric {
        name: "max_contraction",
        column: "max_contraction",
        unit: "",
        symbol: "ε_max",
        meaning: "largest (lm0 − lm)/lm0, a fraction",
        factor: 1.0,
        sense: Sense::Minimize,
        floor: 1e-3,
        tolerance: TOLERANCE,
        get: |m| m.max_contraction,
    },
    Metric {
        name: "saturated_fraction",
        column: "saturated_fraction",
        unit: "",
        symbol: "s_sat",
        meaning: "time share of joints at their limit, a fraction",
        factor: 1.0,
        sense: Sense::Minimize,
        floor: 1.0,
        tolerance: Tolerance {
            f64_same_steps: 1e-6,
            f64_other_steps: 2e-3,
            f32: 5e-3,
        },
        get: |m| m.saturated_fraction,
    },
    Metric {
        name: "max_joint",
        column: "max_joint_deg",
        unit: "deg",
        symbol: "|φ|_max",
        meaning: "largest joint angle (the chains hold to ~60°)",
        factor: 180.0 / std::f64::consts::PI,
        sense: Sense::Minimize,
        floor: 1e-3,
        tolerance: TOLERANCE,
        get: |m| m.max_joint,
    },
    Metric {
        name: "air",
        column: "air_nl",
        unit: "NL",
        symbol: "V_air",
        meaning: "air drawn from the supply, normal litres (pneumatic)",
        factor: 1000.0,
        sense: Sense::Minimize,
        floor: AIR_FLOOR,
        tolerance: AIR_TOLERANCE,
        get: |m| m.air,
    },
    Metric {
        name: "exergy",
        column: "exergy_j",
        unit: "J",
        symbol: "E_x",
        meaning: "isothermal exergy of that air, what a compressor supplies (pneumatic)",
        factor: 1.0,
        sense: Sense::Minimize,
        // The exergy of AIR_FLOOR at the default supply (0.137 J).
        floor: 0.1,
        tolerance: AIR_TOLERANCE,
        get: |m| m.exergy,
    },
    Metric {
        name: "exergy_cost_of_transport",
        column: "exergy_cost_of_transport",
        unit: "",
        symbol: "CoT_x",
        meaning: "E_x / (N m g · distance) (pneumatic)",
        factor: 1.0,
        sense: Sense::Minimize,
        floor: 1e-3,
        tolerance: AIR_TOLERANCE,
        get: |m| m.exergy_cost_of_transport,
    },
    Metric {
        name: "max_pressure",
        column: "max_pressure_kpa",
        unit: "kPa",
        symbol: "p_max",
        meaning: "largest muscle gauge pressure (pneumatic)",
        factor: 1e-3,
        sense: Sense::Minimize,
        floor: 1.0,
        tolerance: TOLERANCE,
        get: |m| m.max_pressure,
    },
];

/// The metric called `name`.
pub fn metric(name: &str) -> Option<&'static Metric> {
    METRICS.iter().find(|m| m.name == name)
}

/// The metric names, for "expected one of" messages.
pub fn names() -> Vec<&'static str> {
    METRICS.iter().map(|m| m.name).collect()
}
