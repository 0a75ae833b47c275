//! `pamsnake fit`: the scenario parameters that make the model reproduce a
//! recorded experiment. A population optimiser (CMA-ES or DE, over the unit
//! box of the variables' bounds) proposes whole generations, simulated as
//! batches in the CPU lane engine ([`lanes`]: trajectories are needed, which
//! the batched GPU evaluator does not return); bounded Levenberg–Marquardt
//! then polishes several distinct good points of the search to convergence;
//! the profile likelihood (or a bootstrap) gives each parameter's interval
//! beside the linearised standard error, and a misfit slice across each
//! variable's bounds shows whether the data can see it at all. Every simulation of a fit runs at a tightened integrator
//! tolerance ([`Settings::tolerance`]): the finite differences need a trace
//! that is smooth in the parameters. docs/fitting.md says why each choice.

pub mod experiment;
pub mod frame;
pub mod json;
pub mod lanes;
pub mod polish;
pub mod report;
pub mod signals;
pub mod study;
pub mod synthetic;
pub mod trial;
pub mod uncertainty;
pub mod variables;

use rayon::prelude::*;

pub use experiment::{Experiment, FrameKind, Kind, Signal, Trace, Transform, OFFSET_KEY};
pub use polish::{Polished, Stop};
pub use study::{residuals, FitStudy, Misfit, Settings, DEFAULT_TOLERANCE};
pub use trial::Trial;
pub use uncertainty::{Interval, Method};
pub use variables::Variable;

use crate::scenario::Scenario;
use crate::search::{cmaes::CmaEs, de::DifferentialEvolution, Fitness, Optimizer};

/// Two starts of the polish are distinct when this far apart (unit coordinates, Euclidean).
const SEPARATION: f64 = 0.1;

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
    /// The fitted scenario (the scenario's own tolerances, no trial's keys).
    pub scenario: Scenario,
    /// Per trial: the fitted time offset and simulation (at the fit's
    /// tolerance; empty traces where the best point does not simulate).
    pub offsets: Vec<f64>,
    pub traces: Vec<Trace>,
    /// The fit is no better than the starting design.
    pub worse_than_start: bool,
    /// Simulations run.
    pub simulations: usize,
    /// Estimated noise per signal (file units): the best fit's RMS, corrected
    /// for the fitted degrees of freedom.
    pub noise: Vec<f64>,
    /// The polish's starts, in the order of their search misfits.
    pub starts: Vec<Polished>,
    /// Per trial, the fitted transform of the centre of mass path into the
    /// record's frame, if a path was measured.
    pub transforms: Vec<Option<Transform>>,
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
        // One generation is one batch, in lanes.
        let xs: Vec<Vec<f64>> = pop.iter().map(|u| to_x(u)).collect();
        let scores: Vec<f64> = study
            .evaluate_many(&xs)
            .into_iter()
            .map(|e| e.map_or(FAILED, |(_, m)| m.total))
            .collect();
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
    let scenario = study
        .scenario_at(&best_x)
        .unwrap_or_else(|| study.start.clone());
    let offsets = study.offsets_at(&best_x);
    let (traces, misfit) = study.evaluate(&best_x).unwrap_or_else(|| {
        let failed = Misfit {
            per_signal: vec![f64::INFINITY; study.signals().count()],
            per_trial: vec![f64::INFINITY; study.trials.len()],
            total: f64::INFINITY,
        };
        (vec![Trace::default(); study.trials.len()], failed)
    });
    sims += 1;
    // Noise per signal: the best fit's RMS with n/(n − p) for the p fitted
    // constants (the d variables, and the centre of mass frames').
    let n = study.residual_count() as f64;
    let dof = (n - (d + study.frame_constants()) as f64).max(1.0);
    let noise: Vec<f64> = misfit
        .per_signal
        .iter()
        .map(|r| r * (n / dof).sqrt())
        .collect();
    let transforms = study
        .trials
        .iter()
        .zip(&traces)
        .zip(&offsets)
        .map(|((t, tr), &o)| {
            let exp = &t.experiment;
            exp.signals
                .iter()
                .find(|s| s.kind == Kind::Com)
                .filter(|_| !tr.t.is_empty())
                .map(|s| tr.com_transform(exp, s, o))
        })
        .collect();
    let sims_before = sims;
    let (estimates, lower, used) = assess(study, &best_u, &misfit, &traces, &offsets, dof, &noise);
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
        offsets,
        traces,
        worse_than_start,
        simulations: sims,
        noise,
        starts,
        transforms,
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
    traces: &[Trace],
    offsets: &[f64],
    dof: f64,
    noise: &[f64],
) -> (Vec<Estimate>, Vec<(usize, f64, f64)>, usize) {
    let vars = &study.variables;
    let d = vars.len();
    // Per residual: a centre-of-mass RMS is of the distance, so each
    // component has half its variance.
    let per_residual: Vec<f64> = study
        .signals()
        .zip(noise)
        .flat_map(|((_, s), &sd)| {
            let per = s.kind.components();
            let sd = if per == 2 { sd / 2f64.sqrt() } else { sd };
            std::iter::repeat_n(sd, s.values.len() * per)
        })
        .collect();
    let at = uncertainty::At {
        study,
        u: best_u,
        misfit,
        traces,
        offsets,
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
    let start_x = study.start_values();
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
    // The profiles' level per variable: the sandwich over the curvature variance.
    let level_of = |i: usize| {
        linear.as_ref().map_or(1.0, |l| {
            let r = (l.sandwich[i] / l.curvature[i]).powi(2);
            if r.is_finite() && r > 0.0 {
                r
            } else {
                1.0
            }
        })
    };
    // Every variable's walks at once (each is independent of the others),
    // so that the cores stay busy however long each walk is.
    let mut profiles: Vec<Option<uncertainty::Profile>> =
        if study.settings.uncertainty == Method::Profile {
            (0..d)
                .into_par_iter()
                .map(|i| {
                    let su = linear.as_ref().map_or(f64::INFINITY, |l| l.sandwich[i]);
                    Some(uncertainty::profile(&at, i, su, level_of(i)))
                })
                .collect()
        } else {
            (0..d).map(|_| None).collect()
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
            Method::Bootstrap => uncertainty::percentiles(&refits, i, best_x[i]),
            Method::Profile => {
                level = level_of(i);
                let p = profiles[i].take().expect("profiled above");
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
            start: start_x[i],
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
    let xs: Vec<Vec<f64>> = grid
        .iter()
        .map(|&ui| {
            let mut u = at.u.to_vec();
            u[i] = ui;
            at.study.to_x(&u)
        })
        .collect();
    let out = at
        .study
        .evaluate_many(&xs)
        .into_iter()
        .zip(&xs)
        .map(|(e, x)| match e {
            Some((_, m)) => (x[i], m.total, at.delta(m.total)),
            None => (x[i], f64::NAN, f64::NAN),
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
