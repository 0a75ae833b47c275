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
pub mod frame;
pub mod json;
pub mod polish;
pub mod report;
pub mod signals;
pub mod synthetic;
pub mod uncertainty;
pub mod variables;

use rayon::prelude::*;

pub use experiment::{Experiment, FrameKind, Kind, Signal, Trace, Transform, OFFSET_KEY};
pub use polish::{Polished, Stop};
pub use uncertainty::{Interval, Method};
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

/// Two starts of the polish are distinct when this far apart (unit coordinates, Euclidean).
const SEPARATION: f64 = 0.1;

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
    /// The reported intervals (`fit.uncertainty`'s), None where they could
    /// not be made (a singular Jacobian, too few refits).
    pub interval: Option<Interval>,
    /// The other methods' intervals where they were computed: (method, interval).
    pub other: Vec<(Method, Interval)>,
    /// The misfit slice across the bounds, the others held: (value, misfit, Δχ²).
    pub profile: Vec<(f64, f64, f64)>,
    /// The profile's points, the others re-optimised (empty unless profiled),
    /// and the Δχ² of its 1σ level.
    pub profiled: Vec<(f64, f64, f64)>,
    pub level: f64,
    /// Why the data cannot determine it, if so.
    pub not_identifiable: Option<String>,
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
    /// The fitted transform of the centre of mass path into the record's
    /// frame, if a path was measured.
    pub transform: Option<Transform>,
    /// Lower misfits than the fit's that a profile found: (variable, value,
    /// misfit). The fit is then not the minimum along that variable.
    pub lower: Vec<(usize, f64, f64)>,
    /// Simulations of the uncertainty alone (intervals and slices).
    pub uncertainty_simulations: usize,
}

/// A simulation with no result scores this.
pub(crate) const FAILED: f64 = f64::INFINITY;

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
            let (run, u_end, n) = polish::polish(study, u, study.settings.polish, None);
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
    // constants (the d variables, and the centre of mass frame's).
    let n = study.experiment.residual_count() as f64;
    let constants = study
        .experiment
        .signals
        .iter()
        .filter(|s| s.kind == Kind::Com)
        .count()
        * study.experiment.frame.parameters();
    let dof = (n - (d + constants) as f64).max(1.0);
    let noise: Vec<f64> = misfit
        .per_signal
        .iter()
        .map(|r| r * (n / dof).sqrt())
        .collect();
    let transform = study
        .experiment
        .signals
        .iter()
        .find(|s| s.kind == Kind::Com)
        .filter(|_| !trace.t.is_empty())
        .map(|s| trace.com_transform(&study.experiment, s, offset));
    let sims_before = sims;
    let (estimates, lower, used) = assess(study, &best_u, &misfit, &trace, offset, dof, &noise);
    sims += used;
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
        transform,
        lower,
        uncertainty_simulations: sims - sims_before,
    }
}

/// Every variable's intervals and slice at the fit `best_u`: the linearised
/// σ always, the profile or the bootstrap as `fit.uncertainty` asks, and
/// the slice across the bounds that decides identifiability. Returns the
/// estimates, lower misfits the profiles met, and the simulations used.
fn assess(
    study: &FitStudy,
    best_u: &[f64],
    misfit: &Misfit,
    trace: &Trace,
    offset: f64,
    dof: f64,
    noise: &[f64],
) -> (Vec<Estimate>, Vec<(usize, f64, f64)>, usize) {
    let vars = &study.variables;
    let d = vars.len();
    // Per residual: a centre-of-mass RMS is of the distance, so each
    // component has half its variance.
    let per_residual: Vec<f64> = study
        .experiment
        .signals
        .iter()
        .zip(noise)
        .flat_map(|(s, &sd)| {
            let per = s.kind.components();
            let sd = if per == 2 { sd / 2f64.sqrt() } else { sd };
            std::iter::repeat_n(sd, s.values.len() * per)
        })
        .collect();
    let at = uncertainty::At {
        study,
        u: best_u,
        misfit,
        trace,
        offset,
        dof,
        noise: &per_residual,
    };
    let mut sims = 2 * d;
    let linear = uncertainty::linear(&at);
    let width = |i: usize| vars[i].hi - vars[i].lo;
    let sigmas: Vec<f64> = (0..d)
        .map(|i| {
            linear
                .as_ref()
                .map_or(f64::INFINITY, |l| l.sandwich[i] * width(i))
        })
        .collect();
    let best_x = study.to_x(best_u);
    let linear_interval = |i: usize| {
        let (x, s) = (best_x[i], sigmas[i]);
        s.is_finite().then_some(Interval {
            one: [x - s, x + s],
            two: [x - 2.0 * s, x + 2.0 * s],
            open: [false; 2],
        })
    };
    let refits = if study.settings.uncertainty == Method::Bootstrap {
        let (r, n) = uncertainty::bootstrap(&at, study.settings.bootstrap, study.settings.seed);
        sims += n;
        r
    } else {
        Vec::new()
    };
    let mut lower = Vec::new();
    let mut estimates = Vec::new();
    for (i, v) in vars.iter().enumerate() {
        let (slice, n) = slice(&at, i, sigmas[i]);
        sims += n;
        let mut profiled = Vec::new();
        let mut level = 1.0;
        let mut other: Vec<(Method, Interval)> = Vec::new();
        let interval = match study.settings.uncertainty {
            Method::Linear => linear_interval(i),
            Method::Bootstrap => uncertainty::percentiles(&refits, i),
            Method::Profile => {
                level = linear.as_ref().map_or(1.0, |l| {
                    let r = (l.sandwich[i] / l.curvature[i]).powi(2);
                    if r.is_finite() && r > 0.0 {
                        r
                    } else {
                        1.0
                    }
                });
                let su = linear.as_ref().map_or(f64::INFINITY, |l| l.sandwich[i]);
                let p = uncertainty::profile(&at, i, su, level);
                sims += p.simulations;
                if let Some((x, m)) = p.below {
                    lower.push((i, x, m));
                }
                profiled = p.points;
                Some(p.interval)
            }
        };
        if study.settings.uncertainty != Method::Linear {
            other.extend(linear_interval(i).map(|iv| (Method::Linear, iv)));
        }
        let rise = slice
            .iter()
            .map(|p| p.2)
            .filter(|x| x.is_finite())
            .fold(0.0, f64::max);
        let not_identifiable = if rise < level {
            Some(format!(
                "flat profile: across [{}, {}] the misfit changes by less than the noise (Δχ² ≤ {rise:.2} < {level:.2})",
                v.lo, v.hi
            ))
        } else if let Some(iv) = interval.filter(|iv| iv.open[0] || iv.open[1]) {
            // Raue et al. 2009: practically not identifiable when the
            // likelihood-based interval extends without end on a side.
            Some(match iv.open {
                [true, true] => "the profile stays below its 2σ level to both bounds: the data fix it only in combination with other variables".to_string(),
                [true, false] => format!("the data give only an upper limit ({:.5}): the profile stays below its 2σ level down to the bound {}", iv.two[1], v.lo),
                _ => format!("the data give only a lower limit ({:.5}): the profile stays below its 2σ level up to the bound {}", iv.two[0], v.hi),
            })
        } else if !(sigmas[i] < 0.5 * width(i)) && study.settings.uncertainty != Method::Profile {
            Some(format!(
                "the data fix only a combination with other variables: σ = {:.3e} exceeds half the bounds' width",
                sigmas[i]
            ))
        } else {
            None
        };
        estimates.push(Estimate {
            start: study.start_values()[i],
            value: best_x[i],
            sigma: sigmas[i],
            interval,
            other,
            profile: slice,
            profiled,
            level,
            not_identifiable,
        });
    }
    (estimates, lower, sims)
}

/// Variable `i`'s misfit slice, the others held at the fit: across its
/// bounds (is it flat?) and across the fit ± 3σ (its shape near the fit),
/// `profile_points` each; (value, misfit, Δχ²) and the simulations used.
fn slice(at: &uncertainty::At, i: usize, sigma: f64) -> (Vec<(f64, f64, f64)>, usize) {
    let v = &at.study.variables[i];
    let points = at.study.settings.profile_points;
    let mut grid: Vec<f64> = (0..points)
        .map(|k| k as f64 / (points - 1) as f64)
        .collect();
    let su = sigma / (v.hi - v.lo);
    if su.is_finite() && su < 0.5 {
        let (a, b) = ((at.u[i] - 3.0 * su).max(0.0), (at.u[i] + 3.0 * su).min(1.0));
        grid.extend((0..points).map(|k| a + (b - a) * k as f64 / (points - 1) as f64));
        grid.sort_by(f64::total_cmp);
    }
    let out = grid
        .par_iter()
        .map(|&ui| {
            let mut u = at.u.to_vec();
            u[i] = ui;
            let x = at.study.to_x(&u);
            match at.study.evaluate(&x) {
                Some((_, m)) => (x[i], m.total, at.delta(m.total)),
                None => (x[i], f64::NAN, f64::NAN),
            }
        })
        .collect();
    (out, grid.len())
}

fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).powi(2))
        .sum::<f64>()
        .sqrt()
}
