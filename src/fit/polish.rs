//! Bounded Levenberg–Marquardt on the weighted residuals, in the unit box of
//! the variables' bounds, and the residuals' Jacobians by finite differences.

use nalgebra::{DMatrix, DVector};

use super::{FitStudy, FAILED};

/// Finite-difference step of the Jacobians (the polish's forward, the
/// covariance's central), unit coordinates (docs/fitting.md: the truncation error is
/// ~1e-3 of the derivative there, the residuals' roughness at the fit's
/// tolerance ~1e-5 of it).
pub const STEP: f64 = 1e-3;

/// A start has converged when the Gauss–Newton step predicts, or an accepted
/// step gains, less than this fraction of the mean weighted squared
/// residual (Δχ² < 0.01).
const CONVERGED: f64 = 0.01;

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

/// The weighted residuals' Jacobian at `u` (unit coordinates) by central
/// differences of half-width `h[i]`, one-sided at a bound.
pub(super) fn jacobian(study: &FitStudy, u: &[f64], h: &[f64]) -> Option<DMatrix<f64>> {
    let d = u.len();
    // The 2d points, up and down per variable, as one batch in lanes.
    let mut xs = Vec::with_capacity(2 * d);
    let mut spans = Vec::with_capacity(d);
    for i in 0..d {
        let (mut up, mut dn) = (u.to_vec(), u.to_vec());
        let (a, b) = ((u[i] + h[i]).min(1.0), (u[i] - h[i]).max(0.0));
        up[i] = a;
        dn[i] = b;
        xs.push(study.to_x(&up));
        xs.push(study.to_x(&dn));
        spans.push(a - b);
    }
    let mut r = study.weighted_residuals_many(&xs).into_iter();
    let mut j: Option<DMatrix<f64>> = None;
    for (i, span) in spans.into_iter().enumerate() {
        let (rp, rm) = (r.next()??, r.next()??);
        let j = j.get_or_insert_with(|| DMatrix::zeros(rp.len(), d));
        let col: Vec<f64> = rp.iter().zip(&rm).map(|(p, m)| (p - m) / span).collect();
        j.set_column(i, &DVector::from_vec(col));
    }
    j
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
fn forward_jacobian(
    study: &FitStudy,
    u: &[f64],
    r: &DVector<f64>,
    fixed: Option<usize>,
) -> Option<DMatrix<f64>> {
    let points = JacobianPoints::at(study, u, fixed);
    let results = study.weighted_residuals_many(&points.xs);
    points.assemble(r, results)
}

/// The points of a forward-difference Jacobian at `u`: each free variable
/// moved by [`STEP`] (backward at the upper bound), in file units.
struct JacobianPoints {
    free: Vec<usize>,
    steps: Vec<f64>,
    xs: Vec<Vec<f64>>,
    d: usize,
}

impl JacobianPoints {
    fn at(study: &FitStudy, u: &[f64], fixed: Option<usize>) -> Self {
        let d = u.len();
        let free: Vec<usize> = (0..d).filter(|&i| fixed != Some(i)).collect();
        let mut steps = Vec::with_capacity(free.len());
        let xs = free
            .iter()
            .map(|&i| {
                let mut up = u.to_vec();
                up[i] = if u[i] + STEP <= 1.0 {
                    u[i] + STEP
                } else {
                    u[i] - STEP
                };
                steps.push(up[i] - u[i]);
                study.to_x(&up)
            })
            .collect();
        JacobianPoints { free, steps, xs, d }
    }

    /// The Jacobian from the points' residuals and those at `u`, `r`.
    fn assemble(&self, r: &DVector<f64>, results: Vec<Option<Vec<f64>>>) -> Option<DMatrix<f64>> {
        let mut j = DMatrix::zeros(r.len(), self.d);
        for ((&i, h), rp) in self.free.iter().zip(&self.steps).zip(results) {
            let rp = rp?;
            let col: Vec<f64> = rp.iter().zip(r.iter()).map(|(p, m)| (p - m) / h).collect();
            j.set_column(i, &DVector::from_vec(col));
        }
        Some(j)
    }
}

/// Bounded Levenberg–Marquardt from `u0` (unit coordinates) for at most
/// `iterations` Jacobians: a variable at a bound whose gradient points out
/// of the box is held there (the step is solved for the others), every
/// trial is projected into the box, and the run stops once the undamped
/// Gauss–Newton step predicts, or an accepted step gains, less than
/// Δχ² = 0.01 (measured in the mean weighted squared residual). A `fixed`
/// variable stays where `u0` has it (a profile's re-optimisation). Returns
/// the run (its `from` fields left for the caller), the end point and the
/// simulations used.
pub(super) fn polish(
    study: &FitStudy,
    u0: &[f64],
    iterations: usize,
    fixed: Option<usize>,
) -> (Polished, Vec<f64>, usize) {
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
    // The Jacobian at an accepted trial, simulated with the trial itself in
    // one lane batch (the same points and bits as `forward_jacobian` there).
    let mut next: Option<DMatrix<f64>> = None;
    for it in 0..iterations {
        let j = match next.take() {
            Some(j) => j,
            None => {
                let Some(j) = forward_jacobian(study, &u, &r, fixed) else {
                    return done(u, f, it, Stop::Failed, sims);
                };
                sims += d - usize::from(fixed.is_some());
                j
            }
        };
        let a = j.transpose() * &j;
        let g = j.transpose() * &r;
        // Variables held at a bound: the descent direction −g points out.
        let free: Vec<usize> = (0..d)
            .filter(|&i| fixed != Some(i))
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
            // With another iteration to come, the trial's Jacobian points
            // ride in the same batch: used if the trial is accepted.
            let points = (it + 1 < iterations).then(|| JacobianPoints::at(study, &trial, fixed));
            let mut xs = vec![to_x(&trial)];
            xs.extend(points.iter().flat_map(|p| p.xs.iter().cloned()));
            sims += xs.len();
            let mut results = study.weighted_residuals_many(&xs);
            let rest = results.split_off(1);
            if let Some(rt) = results.pop().flatten() {
                let ft: f64 = rt.iter().map(|v| v * v).sum();
                if ft < f {
                    let small = f - ft < enough;
                    let rt = DVector::from_vec(rt);
                    next = points.and_then(|p| p.assemble(&rt, rest));
                    (u, r, f) = (trial, rt, ft);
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
