//! A fit study: the scenario, its trials and what to fit (`[fit]`), and the
//! misfit of a point — every trial simulated with its own keys, compared at
//! its own samples, weighted into one least-squares objective.

use super::trial::{self, Trial};
use super::{variables, Experiment, Kind, Method, Trace, Variable};
use crate::scenario::{ConfigError, Scenario, Setting, Source};

/// How the search runs (`[fit]`).
#[derive(Clone, Debug)]
pub struct Settings {
    /// "cmaes" (default) or "de".
    pub optimizer: &'static str,
    /// Designs per generation (default 12).
    pub population: usize,
    /// Generations (default 20).
    pub generations: usize,
    /// Most Levenberg–Marquardt iterations per start (default 30; 0: no
    /// polish). Each start stops earlier once it has converged.
    pub polish: usize,
    /// How many distinct good points of the search are polished (default 3).
    pub starts: usize,
    /// Points of each variable's misfit slice (default 21).
    pub profile_points: usize,
    /// The stiff integrator's `rtol` and `atol` for every simulation of the
    /// fit (default 1e-8; the scenario's own where they are tighter). The
    /// fitted scenario keeps the scenario's own tolerances.
    pub tolerance: f64,
    pub seed: u64,
    /// The interval reported as the fit's own (default: profile).
    pub uncertainty: Method,
    /// Refits of the parametric bootstrap (default 40).
    pub bootstrap: usize,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            optimizer: "cmaes",
            population: 12,
            generations: 20,
            polish: 30,
            starts: 3,
            profile_points: 21,
            tolerance: DEFAULT_TOLERANCE,
            seed: 1,
            uncertainty: Method::Profile,
            bootstrap: 40,
        }
    }
}

/// The fit's integrator tolerance (docs/fitting.md: at the default 1e-6 the
/// residuals jump by ~1e-5 between neighbouring parameter values as the
/// adaptive steps change, at 1e-8 by ~1e-9, for 10–20% more time).
pub const DEFAULT_TOLERANCE: f64 = 1e-8;

/// A scenario, its trials and what to fit.
#[derive(Clone, Debug)]
pub struct FitStudy {
    pub origin: String,
    pub base: Vec<Setting>,
    /// The study's scenario at the start (no trial's keys).
    pub start: Scenario,
    pub trials: Vec<Trial>,
    pub variables: Vec<Variable>,
    pub settings: Settings,
    pub warnings: Vec<String>,
}

const FIT_KEYS: [&str; 11] = [
    "variables",
    "uncertainty",
    "bootstrap",
    "optimizer",
    "population",
    "generations",
    "polish",
    "starts",
    "profile_points",
    "tolerance",
    "seed",
];

impl FitStudy {
    /// The variables' values at `u`, their unit-box coordinates.
    pub fn to_x(&self, u: &[f64]) -> Vec<f64> {
        self.variables
            .iter()
            .zip(u)
            .map(|(v, &ui)| v.value(ui))
            .collect()
    }

    /// Reads a study file; `overrides` are `--set section.key=value`.
    pub fn load(path: &std::path::Path, overrides: &[String]) -> Result<Self, ConfigError> {
        let source = Source::read(path)?;
        Self::from_source(&source, overrides)
    }

    pub fn from_source(source: &Source, overrides: &[String]) -> Result<Self, ConfigError> {
        let mut base = Scenario::settings(source, &["experiment", "fit"])?;
        for o in overrides {
            base.push(Setting::parse_override(o)?);
        }
        let loaded = Scenario::build(&base)?;
        let start = loaded.scenario;
        let mut warnings = loaded.warnings;
        let trials = trial::parse(source, start.model.robot.links - 1, start.model.actuator)?;
        for t in &trials {
            warnings.extend(t.experiment.notes.iter().cloned());
        }
        let fit = source
            .root()
            .get("fit")
            .and_then(|i| i.as_table())
            .ok_or_else(|| {
                ConfigError::at(
                    &source.origin,
                    None,
                    "a fit needs [fit.variables], e.g. \"ground.mu_f\" = [0.01, 0.2]",
                )
            })?;
        super::experiment::known_keys(source, fit, "fit", &FIT_KEYS)?;
        let mut settings = Settings::default();
        for (k, item) in fit.iter() {
            if k == "variables" {
                continue;
            }
            if k == "optimizer" {
                settings.optimizer = match item.as_str() {
                    Some("cmaes") => "cmaes",
                    Some("de") => "de",
                    _ => {
                        return Err(source.error(
                            fit,
                            k,
                            "`fit.optimizer` must be \"cmaes\" or \"de\"",
                        ))
                    }
                };
                continue;
            }
            if k == "uncertainty" {
                settings.uncertainty = item.as_str().and_then(Method::parse).ok_or_else(|| {
                    source.error(
                        fit,
                        k,
                        format!(
                            "`fit.uncertainty` must be one of {}",
                            Method::NAMES.map(|n| format!("\"{n}\"")).join(", ")
                        ),
                    )
                })?;
                continue;
            }
            if k == "tolerance" {
                settings.tolerance = item
                    .as_value()
                    .and_then(crate::scenario::number)
                    .filter(|x| *x >= 1e-14 && *x <= 1e-3)
                    .ok_or_else(|| {
                        source.error(
                            fit,
                            k,
                            "`fit.tolerance` must be a number from 1e-14 to 1e-3 (the integrator's rtol and atol during the fit)",
                        )
                    })?;
                continue;
            }
            let n = item
                .as_integer()
                .filter(|n| *n >= 0 && *n <= 100_000)
                .ok_or_else(|| {
                    source.error(
                        fit,
                        k,
                        format!("`fit.{k}` must be a whole number from 0 to 100000"),
                    )
                })? as usize;
            let least = match k {
                "population" => 4,
                "starts" => 1,
                "profile_points" => 3,
                "bootstrap" => 8,
                _ => 0,
            };
            if n < least {
                return Err(source.error(
                    fit,
                    k,
                    format!("`fit.{k}` must be at least {least}, not {n}"),
                ));
            }
            match k {
                "population" => settings.population = n,
                "generations" => settings.generations = n,
                "polish" => settings.polish = n,
                "starts" => settings.starts = n,
                "profile_points" => settings.profile_points = n,
                "bootstrap" => settings.bootstrap = n,
                _ => settings.seed = n as u64,
            }
        }
        let names: Vec<&str> = trials.iter().map(|t| t.name.as_str()).collect();
        let variables = variables::parse(source, fit, &base, &start, &names)?;
        for (i, t) in trials.iter().enumerate() {
            // A trial's own key that is also fitted would be fitted to
            // nothing in that trial.
            if let Some(o) = t.overrides.iter().find(|o| {
                variables
                    .iter()
                    .any(|v| v.key.is_some_and(|k| std::ptr::eq(k, o.key)))
            }) {
                return Err(ConfigError::at(
                    &source.origin,
                    None,
                    format!(
                        "trial `{}` sets `{}`, which is also a fit variable: a trial's `set` fixes a key for that trial, the fit varies it for all",
                        t.name,
                        o.key.path()
                    ),
                ));
            }
            let mut settings = base.clone();
            settings.extend(t.overrides.iter().cloned());
            let scenario = Scenario::build(&settings).map_err(|e| {
                ConfigError::at(
                    &source.origin,
                    None,
                    format!("trial `{}`'s scenario: {}", t.name, e.message),
                )
            })?;
            // Every simulated sample must lie inside the simulated span.
            let exp = &t.experiment;
            let (olo, ohi) = variables
                .iter()
                .find(|v| v.key.is_none() && v.trial == i)
                .map(|v| (v.lo, v.hi))
                .unwrap_or((exp.offset, exp.offset));
            let first = exp.t[0] - exp.t_first + olo;
            let last = exp.t[exp.t.len() - 1] - exp.t_first + ohi;
            let duration = scenario.scenario.sim.duration;
            if first < 0.0 || last > duration + 1e-9 {
                let which = if trials.len() > 1 {
                    format!("trial `{}`: ", t.name)
                } else {
                    String::new()
                };
                return Err(ConfigError::at(
                    &source.origin,
                    None,
                    format!(
                        "{which}the window maps to simulated times [{first}, {last}] s, outside the simulation [0, {duration}] s: move `window_s` or `offset_s`, or lengthen `sim.duration_s`"
                    ),
                ));
            }
        }
        Ok(Self {
            origin: source.origin.clone(),
            base,
            start,
            trials,
            variables,
            settings,
            warnings,
        })
    }

    /// The start's value of each variable (file units).
    pub fn start_values(&self) -> Vec<f64> {
        self.variables
            .iter()
            .map(|v| match v.key {
                Some(k) => match (k.read)(&self.start) {
                    crate::scenario::Value::Number(x) => x,
                    _ => f64::NAN,
                },
                None => self.trials[v.trial].experiment.offset,
            })
            .collect()
    }

    /// The study's scenario at `x` (file units, no trial's keys: what
    /// `fitted.toml` holds); None if it is invalid.
    pub fn scenario_at(&self, x: &[f64]) -> Option<Scenario> {
        let mut settings = self.base.clone();
        settings.extend(self.fitted_settings(x));
        let s = Scenario::assemble(&settings);
        s.validate().ok()?;
        Some(s)
    }

    fn fitted_settings<'a>(&'a self, x: &'a [f64]) -> impl Iterator<Item = Setting> + 'a {
        self.variables
            .iter()
            .zip(x)
            .filter_map(|(v, &xi)| v.key.map(|k| Setting::new(k, xi, "fit")))
    }

    /// Each trial's time offset at `x`.
    pub fn offsets_at(&self, x: &[f64]) -> Vec<f64> {
        let mut out: Vec<f64> = self.trials.iter().map(|t| t.experiment.offset).collect();
        for (v, &xi) in self.variables.iter().zip(x) {
            if v.key.is_none() {
                out[v.trial] = xi;
            }
        }
        out
    }

    /// Trial `i`'s scenario at `x` as the fit simulates it: the study's
    /// keys, the trial's, the fitted values, and the integrator's
    /// tolerances tightened to [`Settings::tolerance`]; None if invalid.
    pub fn simulated_at(&self, i: usize, x: &[f64]) -> Option<Scenario> {
        let mut settings = self.base.clone();
        settings.extend(self.trials[i].overrides.iter().cloned());
        settings.extend(self.fitted_settings(x));
        let mut s = Scenario::assemble(&settings);
        s.validate().ok()?;
        s.sim.rtol = s.sim.rtol.min(self.settings.tolerance);
        s.sim.atol = s.sim.atol.min(self.settings.tolerance);
        Some(s)
    }

    /// Every trial's simulation at `x` (at the fit's tolerance), or None
    /// when one is invalid or fails.
    pub fn traces_at(&self, x: &[f64]) -> Option<Vec<Trace>> {
        (0..self.trials.len())
            .map(|i| Trace::of(&self.simulated_at(i, x)?))
            .collect()
    }

    /// Every point's simulations (each trial's), in the CPU lane engine
    /// ([`super::lanes`]: bit for bit [`FitStudy::traces_at`]'s); None for a
    /// point with an invalid scenario or a failed simulation.
    pub fn traces_many(&self, xs: &[Vec<f64>]) -> Vec<Option<Vec<Trace>>> {
        let k = self.trials.len();
        let mut scenarios = Vec::new();
        let valid: Vec<bool> = xs
            .iter()
            .map(|x| {
                let s: Option<Vec<Scenario>> = (0..k).map(|i| self.simulated_at(i, x)).collect();
                s.map(|s| scenarios.extend(s)).is_some()
            })
            .collect();
        let mut traces = super::lanes::traces(&scenarios).into_iter();
        valid
            .into_iter()
            .map(|ok| {
                if !ok {
                    return None;
                }
                // Take all k of a point's traces before asking whether all finished.
                let group: Vec<Option<Trace>> = (0..k).map(|_| traces.next().flatten()).collect();
                group.into_iter().collect()
            })
            .collect()
    }

    /// [`FitStudy::evaluate`] of every point, simulated in lanes.
    pub fn evaluate_many(&self, xs: &[Vec<f64>]) -> Vec<Option<(Vec<Trace>, Misfit)>> {
        self.traces_many(xs)
            .into_iter()
            .zip(xs)
            .map(|(traces, x)| self.scored(traces?, x))
            .collect()
    }

    /// [`FitStudy::weighted_residuals`] of every point, simulated in lanes.
    pub fn weighted_residuals_many(&self, xs: &[Vec<f64>]) -> Vec<Option<Vec<f64>>> {
        self.traces_many(xs)
            .into_iter()
            .zip(xs)
            .map(|(traces, x)| self.weigh(&traces?, x))
            .collect()
    }

    /// The simulations at `x` and their misfit; None when one is invalid
    /// or fails.
    pub fn evaluate(&self, x: &[f64]) -> Option<(Vec<Trace>, Misfit)> {
        self.scored(self.traces_at(x)?, x)
    }

    /// `traces`, the simulations at `x`, with their misfit; None where it
    /// is not finite.
    fn scored(&self, traces: Vec<Trace>, x: &[f64]) -> Option<(Vec<Trace>, Misfit)> {
        let misfit = Misfit::of_trials(&self.trials, &traces, &self.offsets_at(x));
        misfit.total.is_finite().then_some((traces, misfit))
    }

    /// Residuals at `x`, in the misfit's weighting (`√a_i r_i`), or None.
    pub fn weighted_residuals(&self, x: &[f64]) -> Option<Vec<f64>> {
        self.weigh(&self.traces_at(x)?, x)
    }

    /// The weighted residuals of `traces`, the simulations at `x`.
    fn weigh(&self, traces: &[Trace], x: &[f64]) -> Option<Vec<f64>> {
        let offsets = self.offsets_at(x);
        let out: Vec<f64> = self
            .trials
            .iter()
            .zip(traces)
            .zip(&offsets)
            .flat_map(|((t, tr), &o)| residuals(&t.experiment, tr, o))
            .zip(self.weights())
            .map(|(ri, a)| ri * a.sqrt())
            .collect();
        out.iter().all(|v| v.is_finite()).then_some(out)
    }

    /// The weight `a_i` of each residual, trial after trial, so that the
    /// misfit is `√(Σ a_i r_i²)`: `(W_t/ΣW) · w_s / (n_s Σ_t w)` for trial
    /// weight W_t and signal weight w_s.
    pub fn weights(&self) -> Vec<f64> {
        let trials: f64 = self.trials.iter().map(|t| t.weight).sum();
        self.trials
            .iter()
            .flat_map(|t| {
                let exp = &t.experiment;
                let total: f64 = exp.signals.iter().map(|s| s.weight).sum();
                let share = t.weight / trials;
                exp.signals.iter().flat_map(move |s| {
                    let n = s.values.len();
                    std::iter::repeat_n(
                        share * s.weight / (n as f64 * total),
                        n * s.kind.components(),
                    )
                })
            })
            .collect()
    }

    /// Residuals of all trials.
    pub fn residual_count(&self) -> usize {
        self.trials
            .iter()
            .map(|t| t.experiment.residual_count())
            .sum()
    }

    /// Constants fitted in closed form inside the misfit (each trial's
    /// centre of mass frame): they count against the noise's degrees of
    /// freedom with the variables.
    pub fn frame_constants(&self) -> usize {
        self.trials
            .iter()
            .map(|t| {
                let exp = &t.experiment;
                exp.signals.iter().filter(|s| s.kind == Kind::Com).count() * exp.frame.parameters()
            })
            .sum()
    }

    /// Every trial's signals in order, with their trial: the order of
    /// [`Misfit::per_signal`] and of the noise estimates.
    pub fn signals(&self) -> impl Iterator<Item = (&Trial, &super::Signal)> {
        self.trials
            .iter()
            .flat_map(|t| t.experiment.signals.iter().map(move |s| (t, s)))
    }

    /// A signal's name as the summary shows it: with its trial's when there
    /// are several (`slow/phi1`).
    pub fn signal_name(&self, trial: &Trial, signal: &super::Signal) -> String {
        if self.trials.len() > 1 {
            format!("{}/{}", trial.name, signal.name)
        } else {
            signal.name.clone()
        }
    }
}

/// The residuals `simulated − measured` of every signal, in order (file
/// units; a centre-of-mass sample gives x then y).
pub fn residuals(exp: &Experiment, trace: &Trace, offset: f64) -> Vec<f64> {
    let mut out = Vec::with_capacity(exp.residual_count());
    for s in &exp.signals {
        let sim = trace.signal(exp, s, offset);
        for (a, b) in sim.iter().zip(&s.values) {
            out.push(a[0] - b[0]);
            if s.kind == Kind::Com {
                out.push(a[1] - b[1]);
            }
        }
    }
    out
}

/// How far the simulations are from the trials.
#[derive(Clone, Debug)]
pub struct Misfit {
    /// RMS per signal, trial after trial, file units (a centre-of-mass RMS
    /// is of the distance).
    pub per_signal: Vec<f64>,
    /// Per trial `√(Σ w_s RMS_s² / Σ w_s)`.
    pub per_trial: Vec<f64>,
    /// `√(Σ W_t M_t² / Σ W_t)` over the trials' misfits M_t.
    pub total: f64,
}

impl Misfit {
    /// The misfit of `traces` (one per trial, simulated time shifted by
    /// `offsets`).
    pub fn of_trials(trials: &[Trial], traces: &[Trace], offsets: &[f64]) -> Self {
        let (mut per_signal, mut per_trial) = (Vec::new(), Vec::new());
        let (mut acc, mut wsum) = (0.0, 0.0);
        for ((t, tr), &o) in trials.iter().zip(traces).zip(offsets) {
            let m = Self::of(&t.experiment, tr, o);
            per_signal.extend(m.per_signal);
            per_trial.push(m.total);
            acc += t.weight * m.total * m.total;
            wsum += t.weight;
        }
        Self {
            per_signal,
            per_trial,
            total: (acc / wsum).sqrt(),
        }
    }

    /// The misfit of one trial's experiment.
    pub fn of(exp: &Experiment, trace: &Trace, offset: f64) -> Self {
        let mut per_signal = Vec::new();
        let (mut acc, mut wsum) = (0.0, 0.0);
        for s in &exp.signals {
            let sim = trace.signal(exp, s, offset);
            let ss: f64 = sim
                .iter()
                .zip(&s.values)
                .map(|(a, b)| (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2))
                .sum();
            let ms = ss / s.values.len() as f64;
            per_signal.push(ms.sqrt());
            acc += s.weight * ms;
            wsum += s.weight;
        }
        let total = (acc / wsum).sqrt();
        Self {
            per_signal,
            per_trial: vec![total],
            total,
        }
    }
}
