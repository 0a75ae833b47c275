//! The default integrator: Kværnø's ESDIRK 3(2), a four-stage, L-stable,
//! stiffly accurate singly diagonally implicit Runge–Kutta method of order 3
//! with an embedded order-2 solution, adaptive (docs/model.md §5).
//!
//! Reference: A. Kværnø, "Singly diagonally implicit Runge–Kutta methods
//! with an explicit first stage", BIT Numerical Mathematics 44 (2004)
//! 489–502, doi:10.1023/B:BITN.0000046811.70614.38 (the 4-stage method of
//! order 3(2)); the Newton iteration and its stopping rule follow E. Hairer
//! and G. Wanner, *Solving Ordinary Differential Equations II*, §IV.8.
//!
//! Each implicit stage `Z = base + hγ f(Z)` is solved by simplified Newton
//! with the linearisation at the step's start: for `y = [q, v]`,
//! `f = [v, M⁻¹Q]` and `J ≈ [[0, I], [−M⁻¹P, −M⁻¹K]]` (K = −∂Q/∂q̇,
//! P = −∂Q/∂q), an update `(I − hγJ) Δ = −G = [g_q, g_v]` is
//!
//! ```text
//! (M/(hγ) + K + hγ P) Δ_v = (M g_v − hγ P g_q)/(hγ),    Δ_q = g_q + hγ Δ_v,
//! ```
//!
//! one LU of size N + 2 per step (no pivoting: the matrix is dominated by
//! its symmetric positive definite part `M/(hγ) + K`).
//!
//! Why not a Rosenbrock–W method, which needs no Newton iteration: ROS34PW2
//! (Rang & Angermann 2005) was built first. It was accurate but its steps
//! were set by the kinks, not the tolerance: a linearly implicit step cannot
//! follow tanh(v/ε) when the velocity changes by many ε within a step, so at
//! ε = 1 µm/s it took 8 400 steps for the module, 32 000 at N = 4 and
//! 98 000 at N = 8 (4 s), and 88 000 for the module at ε = 0.1 µm/s. Newton
//! iterates to the kink; this method takes 4 150, 5 400 and 7 050 steps.
//!
//! Steps end on every point of the sample grid of §6 (the controller's step
//! is cut short to land there), so each sample is a step's end state and its
//! probe is the next step's first stage (the method is first-same-as-last):
//! samples cost no extra right-hand side. (Cubic Hermite dense output was
//! tried first: its derivative terms carry the stiff components' large
//! accelerations into the interpolant, and sampled velocities came out
//! wrong by far more than the tolerance.)
//!
//! Everything here is generic over [`Real`]: each lane is one design with
//! its own time, step, error test and samples; control flow asks masks.
//! Twin: `stiff_run`, `stiff_attempt` and `stiff_sample` in shaders/simulate.wgsl.

use super::outcome::code;
use super::{Outcome, SampleGrid, SimSettings, Stats, Status};
use crate::linalg::{lu_factor, lu_solve};
use crate::metrics::{Accumulator, Metrics};
use crate::model::{Dynamics, Model, Params};
use crate::real::{Mask, Real};

/// Kværnø's ESDIRK 3(2): `Y_1 = y`, and for i = 2, 3, 4
/// `Y_i = y + h Σ_{j<i} a_ij F_j + hγ f(t + c_i h, Y_i)`, `F_i = f(Y_i)`.
/// Stiffly accurate twice over: `y1 = Y_4` (order 3) and the embedded
/// solution is `Y_3` (order 2, c_3 = 1), so the error estimate is
/// `Y_4 − Y_3`. L-stable with `γ` the root of `γ³ − 3γ² + 3γ/2 − 1/6`.
#[derive(Clone, Copy, Debug)]
pub struct Tableau {
    pub gamma: f64,
    pub c: [f64; 4],
    /// `a_ij` for j < i (the diagonal is γ).
    pub a: [[f64; 4]; 4],
}

impl Tableau {
    /// A. Kværnø, BIT 44 (2004) 489–502, the 4-stage method of order 3
    /// with embedded order 2, coefficients as functions of γ.
    pub fn kvaerno3() -> Self {
        let g: f64 = 0.435_866_521_508_459;
        let mut a = [[0.0; 4]; 4];
        a[1][0] = g;
        a[2][0] = (-4.0 * g * g + 6.0 * g - 1.0) / (4.0 * g);
        a[2][1] = (1.0 - 2.0 * g) / (4.0 * g);
        a[3][0] = (6.0 * g - 1.0) / (12.0 * g);
        a[3][1] = -1.0 / ((24.0 * g - 12.0) * g);
        a[3][2] = (-6.0 * g * g + 6.0 * g - 1.0) / (6.0 * g - 3.0);
        Tableau {
            gamma: g,
            c: [0.0, 2.0 * g, 1.0, 1.0],
            a,
        }
    }
}

/// Newton on the stage equations stops when the scaled update is below
/// this share of the error tolerance (after the rate estimate), and gives
/// up (the step is retried 4× shorter) after [`NEWTON_ITERATIONS`] or when
/// an update does not shrink to [`NEWTON_RATE`] of the one before.
pub const NEWTON_TOL: f64 = 0.03;
pub const NEWTON_ITERATIONS: usize = 8;
pub const NEWTON_RATE: f64 = 0.9;

/// Step-size control: `h ← h · clamp(SAFETY · err^(−1/4), SHRINK, GROW)`,
/// no growth right after a rejection. The embedded method has order 2, so
/// the asymptotic exponent would be 1/3; 1/4 is a little more cautious and
/// needs only square roots, which the f64 WGSL kernel has exactly (it has no
/// f64 `pow`), so CPU and GPU choose the same steps.
pub const SAFETY: f64 = 0.9;
pub const SHRINK: f64 = 0.2;
pub const GROW: f64 = 5.0;
/// The step after Newton failed to converge, as a share of the one tried.
pub const NEWTON_SHRINK: f64 = 0.25;
/// The angle step of the forward differences in P for f32 kernels (rad):
/// f64's [`crate::model::dynamics::ANGLE_STEP`] is near f32's resolution
/// (the divisor is the step actually taken, so roundoff of the angle does
/// not matter; a longer step would carry the velocities it changes, about
/// h1·θ̇·δ, out of friction's linear range |v| < ε).
pub const ANGLE_STEP_F32: f64 = 1e-6;
/// The first step (s); the controller takes it from there.
pub const FIRST_STEP: f64 = 1e-5;
/// A step shorter than this fraction of `max(t, 1 s)` cannot move time
/// forward reliably: the design ends with status step_underflow.
pub const UNDERFLOW: f64 = 1e-13;

/// Lane codes of a design's status while it runs.
const RUNNING: f64 = code::RUNNING as f64;
const DONE: f64 = code::DONE as f64;
const DIVERGED: f64 = code::DIVERGED as f64;
const STEP_LIMIT: f64 = code::STEP_LIMIT as f64;
const UNDERFLOWED: f64 = code::UNDERFLOW as f64;

/// The per-lane tolerances and grid of one pack.
#[derive(Clone, Copy, Debug)]
pub struct Control<R> {
    pub rtol: R,
    pub atol: R,
    pub sample_s: R,
    /// Grid indices (whole numbers held in R).
    pub first: R,
    pub last: R,
    pub max_steps: R,
}

impl<R: Real> Control<R> {
    pub fn splat(sim: &SimSettings) -> Self {
        let grid = SampleGrid::new(sim);
        Self {
            rtol: R::splat(sim.rtol),
            atol: R::splat(sim.atol),
            sample_s: R::splat(grid.sample_s),
            first: R::splat(grid.first as f64),
            last: R::splat(grid.last as f64),
            max_steps: R::splat(sim.max_steps as f64),
        }
    }
}

/// What one step attempt found.
struct Attempt<R: Real> {
    err: R,
    factorised: R::Mask,
    converged: R::Mask,
    rhs: R,
}

/// How a pack's lanes ended, and what they cost.
#[derive(Clone, Copy, Debug)]
pub struct Finish<R> {
    /// Status code per lane (see the constants above).
    pub code: R,
    /// The time at which a failed lane stopped.
    pub at: R,
    pub steps: R,
    pub rejected: R,
    pub rhs: R,
}

/// The stiff integrator with its buffers, for one design or one pack.
pub struct Stiff<R: Real> {
    pub dynamics: Dynamics<R>,
    tab: Tableau,
    n: usize,
    /// Per-component scale of the absolute tolerance.
    scale: Vec<R>,
    y: Vec<R>,
    f: Vec<R>,
    y1: Vec<R>,
    f1: Vec<R>,
    /// The stage being solved, its residual, and `y + h Σ a_ij F_j`.
    ys: Vec<R>,
    fs: Vec<R>,
    base: Vec<R>,
    /// The stage derivatives F_i.
    u: [Vec<R>; 4],
    /// `1 / (atol·scale + rtol·|y|)` per component.
    weight: Vec<R>,
    /// M, K and P at `y` (the linearisation point), full n×n.
    mass: Vec<R>,
    damping: Vec<R>,
    stiffness: Vec<R>,
    w: Vec<R>,
    rhs: Vec<R>,
}

impl<R: Real> Stiff<R> {
    pub fn new(p: Params<R>, links: usize) -> Self {
        let n = links + 2;
        let z = R::zero();
        let (one, h1) = (R::splat(1.0), p.h1);
        // Lengths scale with h1, angles with 1 rad; rates per second.
        let scale = (0..2 * n)
            .map(|c| if c % n < 2 { h1 } else { one })
            .collect();
        Self {
            dynamics: Dynamics::with_params(p, links),
            tab: Tableau::kvaerno3(),
            n,
            scale,
            y: vec![z; 2 * n],
            f: vec![z; 2 * n],
            y1: vec![z; 2 * n],
            f1: vec![z; 2 * n],
            ys: vec![z; 2 * n],
            fs: vec![z; 2 * n],
            base: vec![z; 2 * n],
            weight: vec![z; 2 * n],
            u: std::array::from_fn(|_| vec![z; 2 * n]),
            mass: vec![z; n * n],
            damping: vec![z; n * n],
            stiffness: vec![z; n * n],
            w: vec![z; n * n],
            rhs: vec![z; n],
        }
    }

    /// Integrates from rest at the origin over the grid of `ctl`, calling
    /// `observe(t_k, y_k, dynamics, lanes)` at every grid point from
    /// `k = 0` (with `from_start`) or from the first sample on, the
    /// dynamics' probe describing `(t_k, y_k)`; the metrics' samples go
    /// into `acc`. Steps end on every grid point, so a sample is a step's
    /// end state and its probe is the next step's first stage.
    pub fn run(
        &mut self,
        ctl: &Control<R>,
        from_start: bool,
        acc: &mut Accumulator<R>,
        mut observe: impl FnMut(R, &[R], &Dynamics<R>, R::Mask),
    ) -> Finish<R> {
        let (z, one) = (R::zero(), R::splat(1.0));
        let sel = |m: R::Mask, a: R, b: R| R::select(m, a, b);
        let n = self.n;
        self.y.fill(z);
        let mut t = z;
        let mut h = R::splat(FIRST_STEP).min(ctl.sample_s);
        let (mut code, mut at) = (z, z);
        let (mut steps, mut rejected, mut rhs) = (z, z, one);
        let mut grew = R::Mask::splat(true);
        // The next grid point a step lands on.
        let mut k = one;
        let ok = self.dynamics.linearise(t, &self.y, &mut self.f);
        self.keep_linearisation(R::Mask::splat(true));
        code = sel(ok, code, R::splat(DIVERGED));
        self.sample_at(t, ok, z, ctl, from_start, acc, &mut observe);
        // A grid with no point after t = 0 is done at the start.
        code = sel(ok & k.gt(ctl.last), R::splat(DONE), code);
        loop {
            let running = code.le(R::splat(RUNNING));
            if !running.any() {
                break;
            }
            let limit = running & (steps + rejected).ge(ctl.max_steps);
            code = sel(limit, R::splat(STEP_LIMIT), code);
            at = sel(limit, t, at);
            let running = running & !limit;
            if !running.any() {
                break;
            }
            let t_land = k * ctl.sample_s;
            // Stretch a step by up to 10% rather than leave a sliver before t_k.
            let lands = (R::splat(1.1) * h).ge(t_land - t);
            let h_try = sel(lands, t_land - t, h);
            let Attempt {
                err,
                factorised: ok,
                converged,
                rhs: used,
            } = self.attempt(t, h_try, ctl);
            let t1 = sel(lands, t_land, t + h_try);
            let accept = running & ok & converged & err.le(one);
            let failed = running & !ok;
            code = sel(failed, R::splat(DIVERGED), code);
            at = sel(failed, t, at);
            rhs += sel(running, used, z);
            let mut moved = accept;
            if accept.any() {
                // The next linearisation point, whose probe is the sample at t1.
                let ok1 = self.dynamics.linearise(t1, &self.y1, &mut self.f1);
                rhs += sel(accept, one, z);
                let broke = accept & !ok1;
                code = sel(broke, R::splat(DIVERGED), code);
                at = sel(broke, t1, at);
                moved = accept & ok1;
                for c in 0..2 * n {
                    self.y[c] = sel(moved, self.y1[c], self.y[c]);
                    self.f[c] = sel(moved, self.f1[c], self.f[c]);
                }
                self.keep_linearisation(moved);
                let sampled = moved & lands;
                if sampled.any() {
                    self.sample_at(t1, sampled, k, ctl, from_start, acc, &mut observe);
                }
                k += sel(sampled, one, z);
            }
            t = sel(moved, t1, t);
            steps += sel(moved, one, z);
            rejected += sel(running & ok & !accept, one, z);
            let done = moved & lands & k.gt(ctl.last);
            code = sel(done, R::splat(DONE), code);
            // Next step: the error test's proposal (err = NaN or ∞ shrinks
            // most); a step cut short to land on the grid does not shrink h.
            let err = sel(err.finite(), err, R::splat(1e30));
            let proposal = R::splat(SAFETY) / err.max(R::splat(1e-30)).sqrt().sqrt();
            let proposal = sel(converged, proposal, R::splat(NEWTON_SHRINK));
            let cap = sel(grew, R::splat(GROW), one);
            let next = h_try * proposal.max(R::splat(SHRINK)).min(cap);
            let next = sel(moved & lands, next.max(h), next);
            h = sel(running, next, h);
            grew = accept | !running;
            let still = code.le(R::splat(RUNNING));
            let tiny = still & h.lt(R::splat(UNDERFLOW) * t.abs().max(one));
            code = sel(tiny, R::splat(UNDERFLOWED), code);
            at = sel(tiny, t, at);
        }
        Finish {
            code,
            at,
            steps,
            rejected,
            rhs,
        }
    }

    /// Copies `f`'s linearisation (M, K, P) from the dynamics in `lanes`.
    /// M and K are kept in full (mirrored from the dynamics' lower
    /// triangles) so the step's loops read them without index juggling.
    fn keep_linearisation(&mut self, lanes: R::Mask) {
        let (d, n) = (&self.dynamics, self.n);
        for a in 0..n {
            for b in 0..n {
                let low = if b <= a { a * n + b } else { b * n + a };
                let m = &mut self.mass[a * n + b];
                *m = R::select(lanes, d.mass()[low], *m);
                let k = &mut self.damping[a * n + b];
                *k = R::select(lanes, d.lin.damping[low], *k);
            }
        }
        for (dst, &src) in self.stiffness.iter_mut().zip(&d.lin.stiffness) {
            *dst = R::select(lanes, src, *dst);
        }
    }

    /// One step attempt of size h from `(t, y)`: `y1`, the scaled error
    /// norm, whether every system could be factorised, whether Newton
    /// converged on every stage, and the right-hand sides it took.
    fn attempt(&mut self, t: R, h: R, ctl: &Control<R>) -> Attempt<R> {
        let n = self.n;
        let tab = self.tab;
        let (z, one) = (R::zero(), R::splat(1.0));
        let hg = h * R::splat(tab.gamma);
        let inv_hg = one / hg;
        // W = M/(hγ) + K + hγ P.
        for c in 0..n * n {
            self.w[c] = self.mass[c] * inv_hg + self.damping[c] + hg * self.stiffness[c];
        }
        let mut ok = lu_factor(&mut self.w, n);
        let mut converged = R::Mask::splat(true);
        let mut rhs = z;
        // Error weights from y: the scale of each component.
        for c in 0..2 * n {
            self.weight[c] = one / (ctl.atol * self.scale[c] + ctl.rtol * self.y[c].abs());
        }
        self.u[0].copy_from_slice(&self.f);
        for i in 1..4 {
            // base = y + h Σ_{j<i} a_ij F_j; first guess Y_i = base + hγ F_{i−1}.
            for c in 0..2 * n {
                let mut b = self.y[c];
                for j in 0..i {
                    b += h * R::splat(tab.a[i][j]) * self.u[j][c];
                }
                self.base[c] = b;
                self.ys[c] = b + hg * self.u[i - 1][c];
            }
            let ti = t + R::splat(tab.c[i]) * h;
            let mut done = R::Mask::splat(false);
            let mut last = R::splat(f64::INFINITY);
            for _ in 0..NEWTON_ITERATIONS {
                let active = converged & ok & !done;
                if !active.any() {
                    break;
                }
                // Only lanes still iterating can fail here; a lane that stalled
                // or converged is not evaluated at a stage it will not use.
                ok = ok & (self.dynamics.derivative(ti, &self.ys, &mut self.fs) | !active);
                rhs += R::select(active, one, z);
                // −G = base + hγ f(Z) − Z = [g_q, g_v]; solve for the update.
                for c in 0..2 * n {
                    self.fs[c] = self.base[c] + hg * self.fs[c] - self.ys[c];
                }
                for a in 0..n {
                    let (mut mv, mut pq) = (z, z);
                    for b in 0..n {
                        mv += self.mass[a * n + b] * self.fs[n + b];
                        pq += self.stiffness[a * n + b] * self.fs[b];
                    }
                    self.rhs[a] = (mv - hg * pq) * inv_hg;
                }
                lu_solve(&self.w, n, &mut self.rhs);
                let mut sum = z;
                for a in 0..n {
                    let dv = self.rhs[a];
                    let dq = self.fs[a] + hg * dv;
                    for (c, d) in [(a, dq), (n + a, dv)] {
                        self.ys[c] = R::select(active, self.ys[c] + d, self.ys[c]);
                        let r = d * self.weight[c];
                        sum += r * r;
                    }
                }
                let norm = (sum / R::splat((2 * n) as f64)).sqrt();
                // Converged when the remaining error, estimated from the
                // contraction rate θ as θ/(1 − θ)·|Δ|, is small.
                let rate = norm / last;
                let known = last.finite() & rate.lt(one);
                let left = R::select(known, rate / (one - rate) * norm, norm);
                let stalled = active & last.finite() & rate.ge(R::splat(NEWTON_RATE));
                converged = converged & !stalled;
                done = done
                    | (active
                        & (norm.le(R::splat(1e-3 * NEWTON_TOL)) | left.le(R::splat(NEWTON_TOL))));
                last = R::select(active, norm, last);
            }
            converged = converged & done;
            // F_i from the stage equation, exact for the converged Y_i.
            for c in 0..2 * n {
                self.u[i][c] = (self.ys[c] - self.base[c]) * inv_hg;
            }
            if i == 2 {
                self.y1.copy_from_slice(&self.ys);
            }
        }
        // y1 = Y_4, the embedded solution Y_3 (kept in y1 so far).
        let mut sum = z;
        for c in 0..2 * n {
            let r = (self.ys[c] - self.y1[c]) * self.weight[c];
            sum += r * r;
            self.y1[c] = self.ys[c];
        }
        Attempt {
            err: (sum / R::splat((2 * n) as f64)).sqrt(),
            factorised: ok,
            converged,
            rhs,
        }
    }

    /// Adds the probe of the last evaluation, at `(t_k, y)` on grid point
    /// k, to the metrics in the lanes at or past the first sample, and shows
    /// it to `observe` there (or, with `from_start`, at every grid point).
    #[allow(clippy::too_many_arguments)]
    fn sample_at(
        &mut self,
        tk: R,
        lanes: R::Mask,
        k: R,
        ctl: &Control<R>,
        from_start: bool,
        acc: &mut Accumulator<R>,
        observe: &mut impl FnMut(R, &[R], &Dynamics<R>, R::Mask),
    ) {
        let n = self.n;
        let links = self.dynamics.links();
        let take = lanes & k.ge(ctl.first);
        let p = *self.dynamics.params();
        acc.add(
            tk,
            &p,
            &self.dynamics.probe,
            &self.y[n + 3..n + 2 + links],
            take,
        );
        let shown = if from_start { lanes } else { take };
        if shown.any() {
            observe(tk, &self.y, &self.dynamics, shown);
        }
    }
}

/// Simulates `model` with the stiff integrator from rest at the origin,
/// calling `observe(t_k, y_k, dynamics)` at every grid point from t = 0
/// when `from_start` (trajectories), else only at the samples.
pub fn simulate_stiff(
    model: &Model,
    sim: &SimSettings,
    from_start: bool,
    mut observe: impl FnMut(f64, &[f64], &Dynamics<f64>),
) -> Outcome {
    let mut stiff = Stiff::<f64>::new(Params::of(model), model.robot.links);
    stiff.dynamics.set_gait(&model.gait);
    let ctl = Control::splat(sim);
    let mut acc = Accumulator::default();
    let fin = stiff.run(&ctl, from_start, &mut acc, |t, y, d, _| observe(t, y, d));
    // A lane only leaves the loop with a final code.
    let status =
        Status::from_code(fin.code as u32, fin.at).unwrap_or(Status::Diverged { at: fin.at });
    let grid = SampleGrid::new(sim);
    let metrics = if status.is_ok() {
        acc.finish(&model.robot, model.ground.g, grid.sampled_time)
    } else {
        Metrics::nan()
    };
    Outcome {
        status,
        metrics,
        stats: Stats {
            integrator: super::Integrator::Stiff,
            steps: fin.steps as u64,
            rejected_steps: fin.rejected as u64,
            rhs_evaluations: fin.rhs as u64,
            rk4: None,
        },
    }
}
