//! `pamsnake fit`: the scenario parameters that make the model reproduce a
//! recorded experiment. A population optimiser (CMA-ES or DE, over the unit
//! box of the variables' bounds) proposes whole generations, evaluated in
//! parallel on the f64 reference (trajectories are needed, which the batched
//! GPU evaluator does not return); bounded Levenberg–Marquardt then polishes
//! several distinct good points of the search to convergence, and the
//! residuals' Jacobian at the best gives each parameter's standard error. A
//! misfit slice across each variable's bounds shows whether the data can see
//! it at all. Every simulation of a fit runs at a tightened integrator
//! tolerance ([`Settings::tolerance`]): the finite differences need a trace
//! that is smooth in the parameters. docs/fitting.md says why each choice.

pub mod experiment;
pub mod report;
pub mod signals;
pub mod synthetic;
pub mod variables;

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

pub use experiment::{Experiment, Kind, Signal, Trace, OFFSET_KEY};
pub use variables::Variable;

use crate::scenario::{ConfigError, Scenario, Setting, Source};
use crate::search::{cmaes::CmaEs, de::DifferentialEvolution, Fitness, Optimizer};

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
        }
    }
}

/// The fit's integrator tolerance (docs/fitting.md: at the default 1e-6 the
/// residuals jump by ~1e-5 between neighbouring parameter values as the
/// adaptive steps change, at 1e-8 by ~1e-9, for 10–20% more time).
pub const DEFAULT_TOLERANCE: f64 = 1e-8;

/// Finite-difference step of the Jacobians (the polish's forward, the
/// covariance's central), unit coordinates (docs/fitting.md: the truncation error is
/// ~1e-3 of the derivative there, the residuals' roughness at the fit's
/// tolerance ~1e-5 of it).
const STEP: f64 = 1e-3;

/// Two starts of the polish are distinct when this far apart (unit coordinates, Euclidean).
const SEPARATION: f64 = 0.1;

/// A start has converged when the Gauss–Newton step predicts, or an accepted
/// step gains, less than this fraction of the mean weighted squared
/// residual (Δχ² < 0.01).
const CONVERGED: f64 = 0.01;

/// A scenario, an experiment and what to fit.
#[derive(Clone, Debug)]
pub struct FitStudy {
    pub origin: String,
    pub base: Vec<Setting>,
    pub start: Scenario,
    pub experiment: Experiment,
    pub variables: Vec<Variable>,
    pub settings: Settings,
    pub warnings: Vec<String>,
}

const FIT_KEYS: [&str; 9] = [
    "variables",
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
        let experiment =
            Experiment::parse(source, start.model.robot.links - 1, start.model.actuator)?;
        warnings.extend(experiment.notes.iter().cloned());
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
        experiment::known_keys(source, fit, "fit", &FIT_KEYS)?;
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
                _ => settings.seed = n as u64,
            }
        }
        let variables = variables::parse(source, fit, &base, &start)?;
        // Every simulated sample must lie inside the simulated span.
        let (olo, ohi) = variables
            .iter()
            .find(|v| v.key.is_none())
            .map(|v| (v.lo, v.hi))
            .unwrap_or((experiment.offset, experiment.offset));
        let first = experiment.t[0] - experiment.t_first + olo;
        let last = experiment.t[experiment.t.len() - 1] - experiment.t_first + ohi;
        if first < 0.0 || last > start.sim.duration + 1e-9 {
            return Err(ConfigError::at(
                &source.origin,
                None,
                format!(
                    "the window maps to simulated times [{first}, {last}] s, outside the simulation [0, {}] s: move `window_s` or `offset_s`, or lengthen `sim.duration_s`",
                    start.sim.duration
                ),
            ));
        }
        Ok(Self {
            origin: source.origin.clone(),
            base,
            start,
            experiment,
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
                None => self.experiment.offset,
            })
            .collect()
    }

    /// The scenario and offset at `x` (file units); None if it is invalid.
    pub fn scenario_at(&self, x: &[f64]) -> Option<(Scenario, f64)> {
        let mut settings = self.base.clone();
        let mut offset = self.experiment.offset;
        for (v, &xi) in self.variables.iter().zip(x) {
            match v.key {
                Some(k) => settings.push(Setting::new(k, xi, "fit")),
                None => offset = xi,
            }
        }
        let s = Scenario::assemble(&settings);
        s.validate().ok()?;
        Some((s, offset))
    }

    /// The scenario and offset at `x` as the fit simulates it: with the
    /// integrator's tolerances tightened to [`Settings::tolerance`].
    pub fn simulated_at(&self, x: &[f64]) -> Option<(Scenario, f64)> {
        let (mut s, offset) = self.scenario_at(x)?;
        s.sim.rtol = s.sim.rtol.min(self.settings.tolerance);
        s.sim.atol = s.sim.atol.min(self.settings.tolerance);
        Some((s, offset))
    }

    /// The simulation at `x` (at the fit's tolerance) and its misfit; None
    /// when it is invalid or fails.
    pub fn evaluate(&self, x: &[f64]) -> Option<(Trace, Misfit)> {
        let (s, offset) = self.simulated_at(x)?;
        let trace = Trace::of(&s)?;
        let misfit = Misfit::of(&self.experiment, &trace, offset);
        misfit.total.is_finite().then_some((trace, misfit))
    }

    /// Residuals at `x`, in the misfit's weighting (`√a_i r_i`), or None.
    fn weighted_residuals(&self, x: &[f64]) -> Option<Vec<f64>> {
        let (s, offset) = self.simulated_at(x)?;
        let trace = Trace::of(&s)?;
        let r = residuals(&self.experiment, &trace, offset);
        let out: Vec<f64> = r
            .iter()
            .zip(self.weights())
            .map(|(ri, a)| ri * a.sqrt())
            .collect();
        out.iter().all(|v| v.is_finite()).then_some(out)
    }

    /// The weight `a_i = w_s / (n_s Σw)` of each residual, so that the
    /// misfit is `√(Σ a_i r_i²)`.
    fn weights(&self) -> Vec<f64> {
        let total: f64 = self.experiment.signals.iter().map(|s| s.weight).sum();
        self.experiment
            .signals
            .iter()
            .flat_map(|s| {
                let n = s.values.len();
                std::iter::repeat_n(s.weight / (n as f64 * total), n * s.kind.components())
            })
            .collect()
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

/// How far a simulation is from the experiment.
#[derive(Clone, Debug)]
pub struct Misfit {
    /// RMS per signal, file units (a centre-of-mass RMS is of the distance).
    pub per_signal: Vec<f64>,
    /// `√(Σ w_s RMS_s² / Σ w_s)`.
    pub total: f64,
}

impl Misfit {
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
        Self {
            per_signal,
            total: (acc / wsum).sqrt(),
        }
    }
}

/// One variable's result.
#[derive(Clone, Debug)]
pub struct Estimate {
    pub start: f64,
    pub value: f64,
    /// Standard error (file units) from the linearised residuals; +∞ where
    /// the Jacobian cannot determine it.
    pub sigma: f64,
    /// The misfit slice across the bounds: (value, misfit, Δχ²).
    pub profile: Vec<(f64, f64, f64)>,
    /// Why the data cannot determine it, if so.
    pub not_identifiable: Option<String>,
}

/// Why one start of the polish stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stop {
    /// The Gauss–Newton step predicts, or the last step gained, less than
    /// Δχ² = 0.01.
    Converged,
    /// No damped step lowered the misfit (a kink or the integrator's noise
    /// floor): a local minimum as far as the residuals can tell.
    NoBetterStep,
    /// `fit.polish` iterations ran out first.
    IterationLimit,
    /// A simulation of the Jacobian failed.
    Failed,
}

impl Stop {
    pub fn describe(self) -> &'static str {
        match self {
            Stop::Converged => "converged",
            Stop::NoBetterStep => "no step lowers the misfit",
            Stop::IterationLimit => "NOT CONVERGED (iteration limit `fit.polish`)",
            Stop::Failed => "a simulation failed",
        }
    }
}

/// One start of the polish: from a good point of the global search.
#[derive(Clone, Debug)]
pub struct Polished {
    /// Where it started and ended (file units), with the total misfits there.
    pub from: Vec<f64>,
    pub from_misfit: f64,
    pub to: Vec<f64>,
    pub misfit: f64,
    pub iterations: usize,
    pub stop: Stop,
}

/// What a fit found.
#[derive(Clone, Debug)]
pub struct FitResult {
    pub estimates: Vec<Estimate>,
    pub start_misfit: Option<Misfit>,
    pub misfit: Misfit,
    /// The fitted scenario (the scenario's own tolerances) and offset.
    pub scenario: Scenario,
    pub offset: f64,
    /// The fitted simulation, at the fit's tolerance.
    pub trace: Trace,
    /// The fit is no better than the starting design.
    pub worse_than_start: bool,
    /// Simulations run.
    pub simulations: usize,
    /// Estimated noise per signal (file units): the best fit's RMS, corrected
    /// for the fitted degrees of freedom.
    pub noise: Vec<f64>,
    /// The polish's starts, in the order of their search misfits.
    pub starts: Vec<Polished>,
}

/// A simulation with no result scores this.
const FAILED: f64 = f64::INFINITY;

/// Runs the search, the polish, the uncertainties and the profiles.
pub fn fit(study: &FitStudy, mut progress: impl FnMut(&str)) -> FitResult {
    let vars = &study.variables;
    let d = vars.len();
    let to_x = |u: &[f64]| study.to_x(u);
    let start_x = study.start_values();
    let start_u: Vec<f64> = vars.iter().zip(&start_x).map(|(v, &x)| v.unit(x)).collect();
    let mut sims = 0usize;
    let score = |u: &[f64]| {
        study
            .evaluate(&to_x(u))
            .map(|(_, m)| m.total)
            .unwrap_or(FAILED)
    };
    let start_misfit = study.evaluate(&start_x).map(|(_, m)| m);
    sims += 1;
    let mut opt: Box<dyn Optimizer> = match study.settings.optimizer {
        "de" => Box::new(DifferentialEvolution::new(
            d,
            study.settings.population,
            Some(&start_u),
            study.settings.seed,
        )),
        _ => Box::new(CmaEs::new(
            d,
            &start_u,
            0.3,
            Some(study.settings.population),
            study.settings.seed,
        )),
    };
    // Every point the search scores; the polish starts from the best distinct ones.
    let start_score = start_misfit.as_ref().map_or(FAILED, |m| m.total);
    let mut seen: Vec<(Vec<f64>, f64)> = vec![(start_u.clone(), start_score)];
    for g in 0..study.settings.generations {
        if opt.converged() {
            break;
        }
        let pop = opt.ask();
        // One generation is one parallel batch.
        let scores: Vec<f64> = pop.par_iter().map(|u| score(u)).collect();
        sims += pop.len();
        let fitness: Vec<Fitness> = scores
            .iter()
            .map(|&s| Fitness {
                objectives: vec![s],
                violation: if s.is_finite() { 0.0 } else { 1.0 },
            })
            .collect();
        opt.tell(&fitness);
        seen.extend(pop.into_iter().zip(scores));
        let best = seen.iter().map(|p| p.1).fold(FAILED, f64::min);
        progress(&format!("generation {}: best misfit {best:.6}", g + 1));
    }
    seen.sort_by(|a, b| a.1.total_cmp(&b.1));
    let (mut best_u, mut best) = seen[0].clone();
    // Levenberg–Marquardt on the weighted residuals, in unit coordinates,
    // from several distinct good points (the misfit has local minima: a
    // single start ended at kp's bound with a misfit above the truth's).
    let mut candidates: Vec<(Vec<f64>, f64)> = Vec::new();
    if study.settings.polish > 0 {
        for (u, s) in seen.iter().filter(|p| p.1.is_finite()) {
            if candidates.iter().all(|(c, _)| distance(c, u) >= SEPARATION) {
                candidates.push((u.clone(), *s));
                if candidates.len() == study.settings.starts {
                    break;
                }
            }
        }
    }
    let polished: Vec<(Polished, Vec<f64>, usize)> = candidates
        .par_iter()
        .map(|(u, s)| {
            let (run, u_end, n) = polish(study, u, study.settings.polish);
            let run = Polished {
                from: to_x(u),
                from_misfit: *s,
                ..run
            };
            (run, u_end, n)
        })
        .collect();
    let mut starts = Vec::new();
    for (run, u, n) in polished {
        sims += n;
        progress(&format!(
            "polish from misfit {:.6}: {:.6} after {} iteration(s), {}",
            run.from_misfit,
            run.misfit,
            run.iterations,
            run.stop.describe()
        ));
        if run.misfit < best {
            best = run.misfit;
            best_u = u;
        }
        starts.push(run);
    }
    progress(&format!("polished: misfit {best:.6}"));
    let best_x = to_x(&best_u);
    let (scenario, offset) = study
        .scenario_at(&best_x)
        .unwrap_or_else(|| (study.start.clone(), study.experiment.offset));
    let (trace, misfit) = study.evaluate(&best_x).unwrap_or_else(|| {
        let failed = Misfit {
            per_signal: vec![f64::INFINITY; study.experiment.signals.len()],
            total: f64::INFINITY,
        };
        (Trace::default(), failed)
    });
    sims += 1;
    // Noise per signal: the best fit's RMS with n/(n − p) for the p fitted
    // constants (the d variables, and the centre of mass path's x and y
    // offsets).
    let n = study.experiment.residual_count() as f64;
    let offsets = 2 * study
        .experiment
        .signals
        .iter()
        .filter(|s| s.kind == Kind::Com)
        .count();
    let dof = (n / (n - (d + offsets) as f64).max(1.0)).sqrt();
    let noise: Vec<f64> = misfit.per_signal.iter().map(|r| r * dof).collect();
    // Sandwich covariance of the weighted least squares:
    // (JᵀAJ)⁻¹ JᵀAΣAJ (JᵀAJ)⁻¹, Σ the per-signal noise variance.
    let sigma_of_residual: Vec<f64> = study
        .experiment
        .signals
        .iter()
        .zip(&noise)
        .flat_map(|(s, &sd)| {
            let per = s.kind.components();
            // A centre-of-mass RMS is of the distance: each component has half its variance.
            let sd = if per == 2 { sd / 2f64.sqrt() } else { sd };
            std::iter::repeat_n(sd, s.values.len() * per)
        })
        .collect();
    let weights = study.weights();
    let covariance = |h: &[f64]| -> Option<Vec<f64>> {
        let j = jacobian(study, &best_u, h)?;
        // j holds √a ∂r/∂u; Σ_w = a σ² on the diagonal.
        let jtj = j.transpose() * &j;
        let mut meat = DMatrix::zeros(d, d);
        for (row, (a, s)) in weights.iter().zip(&sigma_of_residual).enumerate() {
            let jr = j.row(row);
            meat += jr.transpose() * jr * (a * s * s);
        }
        let inv = jtj
            .try_inverse()
            .filter(|m| m.iter().all(|v| v.is_finite()))?;
        let cov = &inv * meat * &inv;
        Some(
            vars.iter()
                .enumerate()
                .map(|(i, v)| {
                    let var_u = cov[(i, i)];
                    if var_u >= 0.0 {
                        var_u.sqrt() * (v.hi - v.lo)
                    } else {
                        f64::INFINITY
                    }
                })
                .collect(),
        )
    };
    // Central differences of step STEP: the secant over ±1σ instead
    // (iterated from the tangent's σ) was tried and covered worse — at a
    // kink it settles on a narrower valley (docs/fitting.md).
    let sigmas = covariance(&vec![STEP; d]).unwrap_or_else(|| vec![f64::INFINITY; d]);
    sims += 2 * d;
    // Slices: each variable across its bounds, the others at the fit.
    // Δχ² of a slice: the rise of the fit's own objective Σ a r² (the
    // misfit squared) in units of its mean per residual at the fit,
    // ss/(n − p). With weights proportional to 1/noise² this is the usual
    // Δχ²; with others it still measures the misfit the fit minimised (a χ²
    // weighted by the noise instead had minima elsewhere, and slices dipped
    // below the fit).
    let unit = misfit.total.powi(2) / (n - (d + offsets) as f64).max(1.0);
    let chi2 = |m: &Misfit| -> f64 { (m.total.powi(2) - misfit.total.powi(2)) / unit };
    let points = study.settings.profile_points;
    let mut estimates = Vec::new();
    for (i, v) in vars.iter().enumerate() {
        // Across the bounds (is it flat?) and across fit ± 3σ (its shape near the fit).
        let mut grid: Vec<f64> = (0..points)
            .map(|k| k as f64 / (points - 1) as f64)
            .collect();
        let su = sigmas[i] / (v.hi - v.lo);
        if su.is_finite() && su < 0.5 {
            let (a, b) = (
                (best_u[i] - 3.0 * su).max(0.0),
                (best_u[i] + 3.0 * su).min(1.0),
            );
            grid.extend((0..points).map(|k| a + (b - a) * k as f64 / (points - 1) as f64));
            grid.sort_by(f64::total_cmp);
        }
        let profile: Vec<(f64, f64, f64)> = grid
            .par_iter()
            .map(|&ui| {
                let mut u = best_u.clone();
                u[i] = ui;
                let x = to_x(&u);
                match study.evaluate(&x) {
                    Some((_, m)) => (x[i], m.total, chi2(&m)),
                    None => (x[i], f64::NAN, f64::NAN),
                }
            })
            .collect();
        sims += grid.len();
        let rise = profile
            .iter()
            .map(|p| p.2)
            .filter(|x| x.is_finite())
            .fold(0.0, f64::max);
        let not_identifiable = if rise < 1.0 {
            Some(format!(
                "flat profile: across [{}, {}] the misfit changes by less than the noise (Δχ² ≤ {rise:.2} < 1)",
                v.lo, v.hi
            ))
        } else if !(sigmas[i] < 0.5 * (v.hi - v.lo)) {
            Some(format!(
                "the data fix only a combination with other variables: σ = {:.3e} exceeds half the bounds' width",
                sigmas[i]
            ))
        } else {
            None
        };
        estimates.push(Estimate {
            start: start_x[i],
            value: best_x[i],
            sigma: sigmas[i],
            profile,
            not_identifiable,
        });
    }
    let worse_than_start = match &start_misfit {
        Some(m) => !(misfit.total < m.total),
        None => false,
    };
    FitResult {
        estimates,
        start_misfit,
        misfit,
        scenario,
        offset,
        trace,
        worse_than_start,
        simulations: sims,
        noise,
        starts,
    }
}

fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// The weighted residuals' Jacobian at `u` (unit coordinates) by central
/// differences of half-width `h[i]`, one-sided at a bound.
fn jacobian(study: &FitStudy, u: &[f64], h: &[f64]) -> Option<DMatrix<f64>> {
    let d = u.len();
    let to_x = |u: &[f64]| study.to_x(u);
    let cols: Vec<Option<Vec<f64>>> = (0..d)
        .into_par_iter()
        .map(|i| {
            let (mut up, mut dn) = (u.to_vec(), u.to_vec());
            let (a, b) = ((u[i] + h[i]).min(1.0), (u[i] - h[i]).max(0.0));
            up[i] = a;
            dn[i] = b;
            let (rp, rm) = rayon::join(
                || study.weighted_residuals(&to_x(&up)),
                || study.weighted_residuals(&to_x(&dn)),
            );
            let (rp, rm) = (rp?, rm?);
            Some(rp.iter().zip(&rm).map(|(p, m)| (p - m) / (a - b)).collect())
        })
        .collect();
    let mut cols = cols.into_iter();
    let first = cols.next()??;
    let mut j = DMatrix::zeros(first.len(), d);
    j.set_column(0, &DVector::from_vec(first));
    for (i, c) in cols.enumerate() {
        j.set_column(i + 1, &DVector::from_vec(c?));
    }
    Some(j)
}

/// The damped Gauss–Newton trial from `u` (unit coordinates) over the
/// variables `free`: `(A + λ diag A) δ = −g` with `A = JᵀJ`, `g = Jᵀr`.
/// A variable the step would carry out of the box is put on its bound and
/// the step solved again for the rest (a clamped step is not the damped
/// step of the box's problem, and can gain next to nothing while a proper
/// one gains much), until the step stays inside.
fn damped_step(
    a: &DMatrix<f64>,
    g: &DVector<f64>,
    u: &[f64],
    free: &[usize],
    lambda: f64,
) -> Option<Vec<f64>> {
    let mut trial = u.to_vec();
    let mut free = free.to_vec();
    let mut placed: Vec<usize> = Vec::new();
    loop {
        let m = free.len();
        if m == 0 {
            return Some(trial);
        }
        // The displacement of the variables already placed on a bound moves
        // the others' right-hand side: −(g_f + A_fp δ_p).
        let rhs = DVector::from_fn(m, |p, _| {
            let i = free[p];
            -(g[i]
                + placed
                    .iter()
                    .map(|&k| a[(i, k)] * (trial[k] - u[k]))
                    .sum::<f64>())
        });
        let mut damped = DMatrix::from_fn(m, m, |p, q| a[(free[p], free[q])]);
        for p in 0..m {
            damped[(p, p)] += lambda * a[(free[p], free[p])].max(1e-12);
        }
        let step = damped.lu().solve(&rhs)?;
        let out: Vec<usize> = (0..m)
            .filter(|&p| !(0.0..=1.0).contains(&(u[free[p]] + step[p])))
            .collect();
        if out.is_empty() {
            for (p, &i) in free.iter().enumerate() {
                trial[i] = u[i] + step[p];
            }
            return Some(trial);
        }
        for &p in out.iter().rev() {
            let i = free.remove(p);
            trial[i] = (u[i] + step[p]).clamp(0.0, 1.0);
            placed.push(i);
        }
    }
}

/// The polish's Jacobian at `u`, whose residuals `r` are known: forward
/// differences of step [`STEP`] (backward at the upper bound), `d`
/// simulations instead of central differences' `2d`. The polish needs only
/// a descent direction and a convergence test, which an O(STEP) error in
/// the derivative does not move by more than ~1e-3 in unit coordinates, far
/// below any σ; the covariance takes central differences.
fn forward_jacobian(study: &FitStudy, u: &[f64], r: &DVector<f64>) -> Option<DMatrix<f64>> {
    let d = u.len();
    let cols: Vec<Option<Vec<f64>>> = (0..d)
        .into_par_iter()
        .map(|i| {
            let mut up = u.to_vec();
            up[i] = if u[i] + STEP <= 1.0 {
                u[i] + STEP
            } else {
                u[i] - STEP
            };
            let x: Vec<f64> = study
                .variables
                .iter()
                .zip(&up)
                .map(|(v, &ui)| v.value(ui))
                .collect();
            let rp = study.weighted_residuals(&x)?;
            let h = up[i] - u[i];
            Some(rp.iter().zip(r.iter()).map(|(p, m)| (p - m) / h).collect())
        })
        .collect();
    let mut j = DMatrix::zeros(r.len(), d);
    for (i, c) in cols.into_iter().enumerate() {
        j.set_column(i, &DVector::from_vec(c?));
    }
    Some(j)
}

/// Bounded Levenberg–Marquardt from `u0` (unit coordinates) for at most
/// `iterations` Jacobians: a variable at a bound whose gradient points out
/// of the box is held there (the step is solved for the others), every
/// trial is projected into the box, and the run stops once the undamped
/// Gauss–Newton step predicts, or an accepted step gains, less than
/// Δχ² = 0.01 (measured in the mean weighted squared residual). Returns the run (its `from` fields
/// left for the caller), the end point and the simulations used.
fn polish(study: &FitStudy, u0: &[f64], iterations: usize) -> (Polished, Vec<f64>, usize) {
    let d = u0.len();
    let to_x = |u: &[f64]| study.to_x(u);
    let mut sims = 1;
    let mut u = u0.to_vec();
    let done = |u: Vec<f64>, f: f64, it: usize, stop: Stop, sims: usize| {
        (
            Polished {
                from: Vec::new(),
                from_misfit: f64::NAN,
                to: to_x(&u),
                misfit: f.sqrt(),
                iterations: it,
                stop,
            },
            u,
            sims,
        )
    };
    let Some(r0) = study.weighted_residuals(&to_x(&u)) else {
        return done(u, FAILED, 0, Stop::Failed, sims);
    };
    let mut r = DVector::from_vec(r0);
    let mut f = r.norm_squared();
    let dof = (r.len() as f64 - d as f64).max(1.0);
    let mut lambda = 1e-3;
    for it in 0..iterations {
        let Some(j) = forward_jacobian(study, &u, &r) else {
            return done(u, f, it, Stop::Failed, sims);
        };
        sims += d;
        let a = j.transpose() * &j;
        let g = j.transpose() * &r;
        // Variables held at a bound: the descent direction −g points out.
        let free: Vec<usize> = (0..d)
            .filter(|&i| !((u[i] <= 0.0 && g[i] > 0.0) || (u[i] >= 1.0 && g[i] < 0.0)))
            .collect();
        let m = free.len();
        if m == 0 {
            return done(u, f, it, Stop::Converged, sims);
        }
        let af = DMatrix::from_fn(m, m, |p, q| a[(free[p], free[q])]);
        let gf = DVector::from_fn(m, |p, _| g[free[p]]);
        // The undamped step's predicted decrease of Σ a r²: gᵀ (JᵀJ)⁻¹ g.
        let gain = af
            .clone()
            .lu()
            .solve(&gf)
            .map_or(f64::INFINITY, |x| gf.dot(&x));
        let enough = CONVERGED * f / dof;
        if gain < enough {
            return done(u, f, it, Stop::Converged, sims);
        }
        let mut improved = false;
        for _ in 0..10 {
            let Some(trial) = damped_step(&a, &g, &u, &free, lambda) else {
                break;
            };
            sims += 1;
            if let Some(rt) = study.weighted_residuals(&to_x(&trial)) {
                let ft: f64 = rt.iter().map(|v| v * v).sum();
                if ft < f {
                    let small = f - ft < enough;
                    (u, r, f) = (trial, DVector::from_vec(rt), ft);
                    if small {
                        // The step gained less than Δχ² = 0.01: the misfit's
                        // floor is rough on that scale (docs/fitting.md), and
                        // the linearised gain no longer predicts the next step's.
                        return done(u, f, it + 1, Stop::Converged, sims);
                    }
                    lambda = (lambda / 10.0).max(1e-9);
                    improved = true;
                    break;
                }
            }
            lambda *= 10.0;
        }
        if !improved {
            return done(u, f, it + 1, Stop::NoBetterStep, sims);
        }
    }
    done(u, f, iterations, Stop::IterationLimit, sims)
}
