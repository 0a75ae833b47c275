//! Simulation settings (`[sim]`) and the sample grid of docs/model.md §6.

/// Which integrator advances the state (`sim.integrator`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Integrator {
    /// Kværnø's ESDIRK 3(2), adaptive, L-stable, Newton on each stage (the default).
    Stiff,
    /// Classical fixed-step RK4, for comparisons and tests.
    Rk4,
}

impl Integrator {
    pub const NAMES: [&'static str; 2] = ["stiff", "rk4"];

    pub fn name(self) -> &'static str {
        match self {
            Integrator::Stiff => "stiff",
            Integrator::Rk4 => "rk4",
        }
    }

    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "stiff" => Some(Integrator::Stiff),
            "rk4" => Some(Integrator::Rk4),
            _ => None,
        }
    }
}

/// How RK4's step is chosen.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum StepRule {
    /// The largest `duration/n ≤ max_dt` with `dt·λ ≤ 1.5` (the default).
    Auto,
    /// Exactly this step (s), for convergence studies.
    Fixed(f64),
}

/// Simulation settings of a scenario (`[sim]`).
#[derive(Clone, Debug, PartialEq)]
pub struct SimSettings {
    /// The integrator (default stiff).
    pub integrator: Integrator,
    /// Relative tolerance of the stiff integrator (default 2e-7).
    pub rtol: f64,
    /// Absolute tolerance of the stiff integrator, in units of each
    /// component's scale (default 2e-7): h1 for x and y, 1 rad for angles,
    /// h1 per second for ẋ and ẏ, 1 rad/s for angle rates.
    pub atol: f64,
    /// Sample spacing of the metrics' grid (s, default 1e-3).
    pub sample_s: f64,
    /// Most step attempts of the stiff integrator for one design, and most
    /// steps of RK4's grid (default 1e7); a design that needs more ends with
    /// status `step_limit` (RK4's before it starts).
    pub max_steps: u64,
    /// RK4's step rule (default auto).
    pub dt: StepRule,
    /// Largest automatic RK4 step (s, default 1e-4).
    pub max_dt: f64,
    /// Simulated duration T (s, default 10).
    pub duration: f64,
    /// Settling time before sampling starts (s, default 2).
    pub settle: f64,
}

impl Default for SimSettings {
    fn default() -> Self {
        Self {
            integrator: Integrator::Stiff,
            rtol: 2e-7,
            atol: 2e-7,
            sample_s: 1e-3,
            max_steps: 10_000_000,
            dt: StepRule::Auto,
            max_dt: 1e-4,
            duration: 10.0,
            settle: 2.0,
        }
    }
}

/// The samples of the stiff integrator: `t_k = k · sample_s` for
/// `k = first ..= last`, `first` the smallest k with `t_k ≥ t_settle` and
/// `last = round(T / sample_s)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SampleGrid {
    pub sample_s: f64,
    pub first: u64,
    pub last: u64,
    /// `T − t_settle` (s), the time the means are taken over.
    pub sampled_time: f64,
}

impl SampleGrid {
    pub fn new(sim: &SimSettings) -> Self {
        let s = sim.sample_s;
        let last = (sim.duration / s).round() as u64;
        let mut first = (sim.settle / s).floor() as u64;
        // Rounding of the product k·s moves the first index by at most one.
        for _ in 0..4 {
            if (first as f64) * s < sim.settle {
                first += 1;
            }
            if first > 0 && ((first - 1) as f64) * s >= sim.settle {
                first -= 1;
            }
        }
        Self {
            sample_s: s,
            first: first.min(last),
            last,
            sampled_time: sim.duration - sim.settle,
        }
    }

    /// The time of grid point k, computed as the product `k · sample_s`.
    pub fn time(&self, k: u64) -> f64 {
        k as f64 * self.sample_s
    }

    /// The end of the integration, `t_last`.
    pub fn end(&self) -> f64 {
        self.time(self.last)
    }
}
