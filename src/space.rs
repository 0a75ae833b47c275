//! The design space of a study: free variables with bounds (file units), the
//! derived h2 that makes `2·h2 = lm0 + ls0` hold exactly, and the
//! inequality constraints, as values `g ≤ 0`.

use crate::integration::Outcome;
use crate::scenario::{schema, KeySpec, Scenario, Setting};

/// One free variable: a scenario key and its bounds, in the key's unit.
#[derive(Clone, Debug)]
pub struct Variable {
    pub key: &'static KeySpec,
    pub lo: f64,
    pub hi: f64,
}

impl Variable {
    /// The value at unit coordinate u ∈ [0, 1].
    pub fn at(&self, u: f64) -> f64 {
        if self.key.kind == crate::scenario::Kind::Count {
            (self.lo + u * (self.hi - self.lo)).round()
        } else {
            self.lo + u * (self.hi - self.lo)
        }
    }

    /// Why `[lo, hi]` (ordered, finite) cannot be `key`'s range in a study
    /// or sweep on `base`, if it cannot: a count's bounds that are not whole
    /// (a sweep would round them outside the range), a width that overflows
    /// (every value in between would come out NaN or infinite), or a sine
    /// gait key when the base's gait is recorded (it would change nothing).
    pub fn range_error(key: &KeySpec, lo: f64, hi: f64, base: &Scenario) -> Option<String> {
        let name = key.name;
        if key.kind == crate::scenario::Kind::Count && (lo.fract() != 0.0 || hi.fract() != 0.0) {
            return Some(format!(
                "`{name}` is a whole number: its bounds must be whole, not [{lo}, {hi}]"
            ));
        }
        if !(hi - lo).is_finite() {
            return Some(format!(
                "`{name}`'s range [{lo:e}, {hi:e}] is too wide: its width overflows, so the values inside it cannot be computed"
            ));
        }
        if matches!(key.path().as_str(), "sim.dt_s" | "sim.max_dt_s")
            && base.sim.integrator == crate::integration::Integrator::Stiff
        {
            return Some(format!(
                "`{name}` sets the step of `sim.integrator = \"rk4\"`, and the scenario's integrator is \"stiff\": varying it would change nothing"
            ));
        }
        if let Some(mode) =
            crate::scenario::schema::only_for(key).filter(|&m| m != base.model.actuator)
        {
            return Some(format!(
                "`{name}` is read only with `actuator.kind = \"{}\"`, and the scenario's actuator is \"{}\": varying it would change nothing",
                mode.name(),
                base.model.actuator.name()
            ));
        }
        if key.section == "gait" && base.model.gait.recorded.is_some() {
            return Some(format!(
                "`{name}` belongs to the sine gait, and the scenario's gait is recorded: varying it would change nothing"
            ));
        }
        None
    }

    /// The unit coordinate of `value` (clamped).
    pub fn unit(&self, value: f64) -> f64 {
        ((value - self.lo) / (self.hi - self.lo)).clamp(0.0, 1.0)
    }
}

/// Where a search looks and what it must respect.
#[derive(Clone, Debug)]
pub struct DesignSpace {
    pub variables: Vec<Variable>,
    /// Derive h2 = (lm0 + ls0)/2 for every candidate (the equality holds by
    /// construction); h2's bounds become the constraints below.
    pub derive_h2: bool,
    /// Bounds of the derived h2 (mm).
    pub h2_bounds: (f64, f64),
    /// Optional largest allowed slip_rms (mm/s).
    pub slip_tolerance: Option<f64>,
    /// Bounds on metrics (`[search.constraints]`), each an inequality.
    pub bounds: Vec<MetricBound>,
}

/// `metric ≤ limit` (or `≥` for a lower bound) in the metric's file unit,
/// an inequality constraint `g ≤ 0` of a study.
#[derive(Clone)]
pub struct MetricBound {
    pub metric: &'static crate::metrics::Metric,
    /// Whether the metric must stay at or above `limit` (else at or below).
    pub lower: bool,
    pub limit: f64,
}

/// `max_joint_deg <= 60`: what a study's hash and messages show (the
/// metric by its column, not its registry entry's function pointer).
impl std::fmt::Debug for MetricBound {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let op = if self.lower { ">=" } else { "<=" };
        write!(f, "{} {op} {:?}", self.metric.column, self.limit)
    }
}

impl MetricBound {
    /// The constraint's name in evaluations.csv, e.g. `max_joint_deg_above_max`.
    pub fn name(&self) -> String {
        let side = if self.lower { "below_min" } else { "above_max" };
        format!("{}_{side}", self.metric.column)
    }

    /// `g ≤ 0` when the bound holds (file units; NaN stays NaN).
    pub fn g(&self, metrics: &crate::metrics::Metrics) -> f64 {
        let x = self.metric.in_file_units(metrics);
        if self.lower {
            self.limit - x
        } else {
            x - self.limit
        }
    }
}

/// A candidate design: its place in the cube, its values, its scenario, and
/// the constraints known before simulating.
#[derive(Clone, Debug)]
pub struct Candidate {
    pub unit: Vec<f64>,
    /// Each variable's value, in its unit.
    pub values: Vec<f64>,
    /// The derived (or fixed) h2 (mm).
    pub h2_mm: f64,
    pub scenario: Scenario,
    /// Geometric constraints `(name, g)`, feasible when g ≤ 0.
    pub geometric: Vec<(&'static str, f64)>,
}

impl Candidate {
    /// Whether it is worth simulating: every geometric constraint holds.
    pub fn simulable(&self) -> bool {
        self.geometric.iter().all(|(_, g)| *g <= 0.0)
    }
}

/// The variables' values at unit coordinates `unit`, and the scenario that
/// `base` plus those values make, with h2 derived
/// as (lm0 + ls0)/2 when `derive_h2`: the one place where the equality
/// `2·h2 = lm0 + ls0` is made to hold, for searches and sweeps alike. It is
/// computed in mm, as files are written, so it holds there to rounding.
pub fn scenario_for(
    base: &[Setting],
    variables: &[Variable],
    unit: &[f64],
    derive_h2: bool,
) -> (Vec<f64>, Scenario) {
    let values: Vec<f64> = variables.iter().zip(unit).map(|(v, &u)| v.at(u)).collect();
    let mut settings = base.to_vec();
    for (v, &x) in variables.iter().zip(&values) {
        settings.push(Setting::new(v.key, x, "a design variable"));
    }
    let scenario = Scenario::assemble(&settings);
    if !derive_h2 {
        return (values, scenario);
    }
    settings.push(derived_h2(&scenario));
    (values, Scenario::assemble(&settings))
}

/// A `--set` in `base` that every design replaces, so it would change
/// nothing: h2 when the equality derives it, and (`swept`, for a sweep,
/// whose base values are no design) a variable's own key. Its message.
pub fn overridden(
    base: &[Setting],
    variables: &[Variable],
    derive_h2: bool,
    swept: bool,
) -> Option<crate::scenario::ConfigError> {
    let typed = base.iter().filter(|s| s.origin.starts_with("--set "));
    for s in typed {
        let why = if derive_h2 && s.key.path() == "robot.h2_mm" {
            "h2 is derived from lm0 and ls0 for every design (`equality = true`)"
        } else if swept && variables.iter().any(|v| std::ptr::eq(v.key, s.key)) {
            "it is swept, so every design sets its own value"
        } else {
            continue;
        };
        return Some(crate::scenario::ConfigError::at(
            s.origin.clone(),
            None,
            format!(
                "`{}` would change nothing: {why}; leave it out",
                s.key.path()
            ),
        ));
    }
    None
}

/// The setting `h2_mm = (lm0_mm + ls0_mm)/2` for the lm0 and ls0 of
/// `scenario`, computed in mm as [`scenario_for`] does for searches and sweeps.
pub fn derived_h2(scenario: &Scenario) -> Setting {
    let r = &scenario.model.robot;
    let h2 = (r.lm0 * 1000.0 + r.ls0 * 1000.0) / 2.0;
    Setting::new(
        schema::find("robot", "h2_mm").expect("h2_mm"),
        h2,
        "derived",
    )
}

/// Names of every constraint a study reports, in order.
pub fn constraint_names(space: &DesignSpace) -> Vec<String> {
    let mut names = vec!["h2_minus_h1_half_mm"];
    if space.derive_h2 {
        names.extend(["h2_below_min_mm", "h2_above_max_mm"]);
    }
    names.push("minus_mean_vt_mm_s");
    if space.slip_tolerance.is_some() {
        names.push("slip_rms_over_tolerance_mm_s");
    }
    let mut names: Vec<String> = names.into_iter().map(String::from).collect();
    names.extend(space.bounds.iter().map(MetricBound::name));
    names
}

impl DesignSpace {
    pub fn dims(&self) -> usize {
        self.variables.len()
    }

    /// The candidate at `unit` on top of the study's base settings.
    pub fn candidate(&self, base: &[Setting], unit: &[f64]) -> Candidate {
        let (values, scenario) = scenario_for(base, &self.variables, unit, self.derive_h2);
        let h2_mm = scenario.model.robot.h2 * 1000.0;
        let h1_mm = scenario.model.robot.h1 * 1000.0;
        let mut geometric = vec![("h2_minus_h1_half_mm", h2_mm - h1_mm / 2.0)];
        if self.derive_h2 {
            geometric.push(("h2_below_min_mm", self.h2_bounds.0 - h2_mm));
            geometric.push(("h2_above_max_mm", h2_mm - self.h2_bounds.1));
        }
        Candidate {
            unit: unit.to_vec(),
            values,
            h2_mm,
            scenario,
            geometric,
        }
    }

    /// The unit coordinates of the base scenario's own design (the paper's
    /// current design for the default study), clamped into the box.
    pub fn unit_of(&self, scenario: &Scenario) -> Vec<f64> {
        self.variables
            .iter()
            .map(|v| match (v.key.read)(scenario) {
                crate::scenario::Value::Number(x) => v.unit(x),
                crate::scenario::Value::Auto
                | crate::scenario::Value::Name(_)
                | crate::scenario::Value::Recorded(_) => 0.5,
            })
            .collect()
    }

    /// Every constraint's value `g` (≤ 0 feasible) and the total violation
    /// `Σ max(0, g)`; a diverged or unsimulated-infeasible design gets its
    /// geometric violation, a diverged one +∞.
    pub fn constraints(&self, c: &Candidate, outcome: Option<&Outcome>) -> (Vec<f64>, f64) {
        let mut g: Vec<f64> = c.geometric.iter().map(|(_, v)| *v).collect();
        let mut violation: f64 = g.iter().map(|v| v.max(0.0)).sum();
        match outcome {
            None => {
                g.push(f64::NAN);
                if self.slip_tolerance.is_some() {
                    g.push(f64::NAN);
                }
                g.extend(self.bounds.iter().map(|_| f64::NAN));
            }
            Some(o) => {
                let mean = o.metrics.mean_vt * 1000.0;
                g.push(-mean);
                // mean_vt > 0 is strict: a robot that stands still violates it.
                violation += if mean > 0.0 { 0.0 } else { -mean + 1e-9 };
                if let Some(tol) = self.slip_tolerance {
                    let s = o.metrics.slip_rms * 1000.0 - tol;
                    g.push(s);
                    violation += s.max(0.0);
                }
                for b in &self.bounds {
                    let v = b.g(&o.metrics);
                    g.push(v);
                    // A metric the design does not define violates its bound.
                    violation += if v.is_nan() {
                        f64::INFINITY
                    } else {
                        v.max(0.0)
                    };
                }
                if !o.status.is_ok() {
                    violation = f64::INFINITY;
                }
            }
        }
        (g, violation)
    }
}
