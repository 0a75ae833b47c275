//! `pamsnake fit`: the scenario parameters that make the model reproduce a
//! recorded experiment. A population optimiser (CMA-ES or DE, over the unit
//! box of the variables' bounds) proposes whole generations, evaluated in
//! parallel on the f64 reference (trajectories are needed, which the batched
//! GPU evaluator does not return); Levenberg–Marquardt steps then polish the
//! best point, and the residuals' Jacobian there gives each parameter's
//! standard error. A misfit slice across each variable's bounds shows
//! whether the data can see it at all.

pub mod experiment;
pub mod report;
pub mod synthetic;

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

pub use experiment::{Experiment, Kind, Signal, Trace, OFFSET_KEY};

use crate::scenario::{
    key_by_name, nearest, ConfigError, KeySpec, Scenario, Setting, Source, KEYS,
};
use crate::search::{cmaes::CmaEs, de::DifferentialEvolution, Fitness, Optimizer};

/// One fitted quantity: a scenario key (file units) or the experiment's
/// time offset, with its bounds.
#[derive(Clone, Debug)]
pub struct Variable {
    /// `section.key`, or [`OFFSET_KEY`].
    pub name: String,
    /// None for the time offset.
    pub key: Option<&'static KeySpec>,
    pub lo: f64,
    pub hi: f64,
}

impl Variable {
    pub fn value(&self, u: f64) -> f64 {
        self.lo + u * (self.hi - self.lo)
    }
    pub fn unit(&self, x: f64) -> f64 {
        ((x - self.lo) / (self.hi - self.lo)).clamp(0.0, 1.0)
    }
}

/// How the search runs (`[fit]`).
#[derive(Clone, Debug)]
pub struct Settings {
    /// "cmaes" (default) or "de".
    pub optimizer: &'static str,
    /// Designs per generation (default 12).
    pub population: usize,
    /// Generations (default 20).
    pub generations: usize,
    /// Levenberg–Marquardt iterations after the search (default 8).
    pub polish: usize,
    /// Points of each variable's misfit slice (default 21).
    pub profile_points: usize,
    pub seed: u64,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            optimizer: "cmaes",
            population: 12,
            generations: 20,
            polish: 8,
            profile_points: 21,
            seed: 1,
        }
    }
}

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

const FIT_KEYS: [&str; 7] = [
    "variables",
    "optimizer",
    "population",
    "generations",
    "polish",
    "profile_points",
    "seed",
];

impl FitStudy {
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
        let experiment = Experiment::parse(source, start.model.robot.links - 1)?;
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
            match k {
                "population" => settings.population = n.max(4),
                "generations" => settings.generations = n,
                "polish" => settings.polish = n,
                "profile_points" => settings.profile_points = n.max(3),
                _ => settings.seed = n as u64,
            }
        }
        let vars = fit
            .get("variables")
            .and_then(|i| i.as_table_like())
            .ok_or_else(|| {
                source.error(
                    source.root(),
                    "fit",
                    "[fit.variables] is missing: name the keys to fit with bounds, e.g. \"ground.mu_f\" = [0.01, 0.2]",
                )
            })?;
        let var_table = fit.get("variables").and_then(|i| i.as_table());
        let at = |name: &str, msg: String| match var_table {
            Some(t) => source.error(t, name, msg),
            None => ConfigError::at(&source.origin, None, msg),
        };
        let mut variables = Vec::new();
        for (name, item) in vars.iter() {
            let key = if name == OFFSET_KEY || name == "offset_s" {
                None
            } else {
                let key = key_by_name(name).ok_or_else(|| {
                    let paths: Vec<String> = KEYS.iter().map(|k| k.path()).collect();
                    let hint = nearest(name, paths.iter().map(|s| s.as_str()))
                        .map(|s| format!(" (did you mean `{s}`?)"))
                        .unwrap_or_default();
                    at(
                        name,
                        format!(
                            "`{name}` is not a scenario key{hint}; fit variables are scenario keys such as ground.mu_f, control.kp_nm_per_rad, or {OFFSET_KEY}"
                        ),
                    )
                })?;
                if key.kind != crate::scenario::Kind::Real {
                    return Err(at(
                        name,
                        format!("`{}` is not a real number and cannot be fitted", key.path()),
                    ));
                }
                Some(key)
            };
            let [lo, hi] = item
                .as_value()
                .and_then(crate::scenario::pair)
                .ok_or_else(|| at(name, format!("`{name}` must be bounds [low, high]")))?;
            if !(lo < hi) {
                return Err(at(
                    name,
                    format!("the bounds of `{name}` are inverted or empty: [{lo}, {hi}] (want low < high)"),
                ));
            }
            let path = key
                .map(|k| k.path())
                .unwrap_or_else(|| OFFSET_KEY.to_string());
            if variables.iter().any(|v: &Variable| v.name == path) {
                return Err(at(name, format!("`{path}` is named twice")));
            }
            variables.push(Variable {
                name: path,
                key,
                lo,
                hi,
            });
        }
        if variables.is_empty() {
            return Err(at("", "[fit.variables] names no variable".into()));
        }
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

    /// The simulation at `x` and its misfit; None when it is invalid or fails.
    pub fn evaluate(&self, x: &[f64]) -> Option<(Trace, Misfit)> {
        let (s, offset) = self.scenario_at(x)?;
        let trace = Trace::of(&s)?;
        let misfit = Misfit::of(&self.experiment, &trace, offset);
        misfit.total.is_finite().then_some((trace, misfit))
    }

    /// Residuals at `x`, in the misfit's weighting (`√a_i r_i`), or None.
    fn weighted_residuals(&self, x: &[f64]) -> Option<Vec<f64>> {
        let (s, offset) = self.scenario_at(x)?;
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
                let per = if s.kind == Kind::Com { 2 } else { 1 };
                std::iter::repeat_n(s.weight / (n as f64 * total), n * per)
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

/// What a fit found.
#[derive(Clone, Debug)]
pub struct FitResult {
    pub estimates: Vec<Estimate>,
    pub start_misfit: Option<Misfit>,
    pub misfit: Misfit,
    /// The fitted scenario and offset.
    pub scenario: Scenario,
    pub offset: f64,
    pub trace: Trace,
    /// The fit is no better than the starting design.
    pub worse_than_start: bool,
    /// Simulations run.
    pub simulations: usize,
    /// Estimated noise per signal (file units): the best fit's RMS, corrected
    /// for the fitted degrees of freedom.
    pub noise: Vec<f64>,
}

/// A simulation with no result scores this.
const FAILED: f64 = f64::INFINITY;

/// Runs the search, the polish, the uncertainties and the profiles.
pub fn fit(study: &FitStudy, mut progress: impl FnMut(&str)) -> FitResult {
    let vars = &study.variables;
    let d = vars.len();
    let to_x = |u: &[f64]| -> Vec<f64> { vars.iter().zip(u).map(|(v, &ui)| v.value(ui)).collect() };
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
    let (mut best_u, mut best) = (start_u.clone(), score(&start_u));
    sims += 1;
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
        for (u, &s) in pop.iter().zip(&scores) {
            if s < best {
                best = s;
                best_u = u.clone();
            }
        }
        progress(&format!("generation {}: best misfit {best:.6}", g + 1));
    }
    // Levenberg–Marquardt on the weighted residuals, in unit coordinates.
    // Central differences with step h (unit coordinates): the valley across
    // a ridge is narrow. A larger step for the covariance (3e-3, tried) made
    // the coverage worse, not better (docs/fitting.md).
    let (h_polish, h_cov) = (1e-4, 1e-4);
    let jacobian = |u: &[f64], h: f64| -> Option<(DVector<f64>, DMatrix<f64>)> {
        let r0 = study.weighted_residuals(&to_x(u))?;
        let cols: Vec<Option<Vec<f64>>> = (0..d)
            .into_par_iter()
            .map(|i| {
                let (mut up, mut dn) = (u.to_vec(), u.to_vec());
                let (a, b) = ((u[i] + h).min(1.0), (u[i] - h).max(0.0));
                up[i] = a;
                dn[i] = b;
                let (rp, rm) = (
                    study.weighted_residuals(&to_x(&up))?,
                    study.weighted_residuals(&to_x(&dn))?,
                );
                Some(rp.iter().zip(&rm).map(|(p, m)| (p - m) / (a - b)).collect())
            })
            .collect();
        let mut j = DMatrix::zeros(r0.len(), d);
        for (i, c) in cols.into_iter().enumerate() {
            j.set_column(i, &DVector::from_vec(c?));
        }
        Some((DVector::from_vec(r0), j))
    };
    let mut lambda = 1e-3;
    for _ in 0..study.settings.polish {
        let Some((r, j)) = jacobian(&best_u, h_polish) else {
            break;
        };
        sims += 1 + 2 * d;
        let jtj = j.transpose() * &j;
        let g = j.transpose() * &r;
        let mut improved = false;
        for _ in 0..4 {
            let mut a = jtj.clone();
            for i in 0..d {
                a[(i, i)] += lambda * jtj[(i, i)].max(1e-12);
            }
            let Some(step) = a.lu().solve(&(-&g)) else {
                break;
            };
            let trial: Vec<f64> = best_u
                .iter()
                .zip(step.iter())
                .map(|(u, s)| (u + s).clamp(0.0, 1.0))
                .collect();
            let s = score(&trial);
            sims += 1;
            if s < best {
                best = s;
                best_u = trial;
                lambda = (lambda / 10.0).max(1e-9);
                improved = true;
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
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
    // Noise per signal: the best fit's RMS with n/(n − d) for the fitted parameters.
    let n = study.experiment.residual_count() as f64;
    let dof = (n / (n - d as f64).max(1.0)).sqrt();
    let noise: Vec<f64> = misfit.per_signal.iter().map(|r| r * dof).collect();
    // Sandwich covariance of the weighted least squares:
    // (JᵀAJ)⁻¹ JᵀAΣAJ (JᵀAJ)⁻¹, Σ the per-signal noise variance.
    let sigma_of_residual: Vec<f64> = study
        .experiment
        .signals
        .iter()
        .zip(&noise)
        .flat_map(|(s, &sd)| {
            let per = if s.kind == Kind::Com { 2 } else { 1 };
            // A centre-of-mass RMS is of the distance: each component has half its variance.
            let sd = if per == 2 { sd / 2f64.sqrt() } else { sd };
            std::iter::repeat_n(sd, s.values.len() * per)
        })
        .collect();
    let mut sigmas = vec![f64::INFINITY; d];
    if let Some((_, j)) = jacobian(&best_u, h_cov) {
        sims += 2 * d;
        // j holds √a ∂r/∂u; Σ_w = a σ² on the diagonal.
        let weights = study.weights();
        let jtj = j.transpose() * &j;
        let mut meat = DMatrix::zeros(d, d);
        for (row, (a, s)) in weights.iter().zip(&sigma_of_residual).enumerate() {
            let jr = j.row(row);
            meat += jr.transpose() * jr * (a * s * s);
        }
        if let Some(inv) = jtj
            .clone()
            .try_inverse()
            .filter(|m| m.iter().all(|v| v.is_finite()))
        {
            let cov = &inv * meat * &inv;
            for (i, v) in vars.iter().enumerate() {
                let var_u = cov[(i, i)];
                if var_u >= 0.0 {
                    sigmas[i] = var_u.sqrt() * (v.hi - v.lo);
                }
            }
        }
    }
    // Slices: each variable across its bounds, the others at the fit.
    let chi2 = |m: &Misfit| -> f64 {
        study
            .experiment
            .signals
            .iter()
            .zip(&m.per_signal)
            .zip(&noise)
            .map(|((s, r), sd)| {
                // A centre-of-mass sample counts x and y.
                let per = if s.kind == Kind::Com { 2.0 } else { 1.0 };
                per * s.values.len() as f64 * (r / sd.max(1e-300)).powi(2)
            })
            .sum()
    };
    let chi2_best = chi2(&misfit);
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
                    Some((_, m)) => (x[i], m.total, chi2(&m) - chi2_best),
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
    }
}
