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
//! its symmetric positive definite part `M/(hγ) + K`). The residual's
//! velocity part enters only as `M g_v/(hγ)`, which is evaluated in force
//! form, `Q − b + M(Z)(base_v − Z_v)/(hγ)` with M at the iterate Z
//! ([`Dynamics::net_force`]): same fixed point, and the iteration never
//! factorises M (a right-hand side `M⁻¹(Q − b)` would, every time).
//!
//! Why not a Rosenbrock–W method, which needs no Newton iteration: ROS34PW2
//! (Rang & Angermann 2005) was built first. It was accurate but its steps
//! were set by the kinks, not the tolerance: a linearly implicit step cannot
//! follow tanh(v/ε) when the velocity changes by many ε within a step, so at
//! ε = 1 µm/s it took 8 400 steps for the module, 32 000 at N = 4 and
//! 98 000 at N = 8 (4 s), and 88 000 for the module at ε = 0.1 µm/s. Newton
//! iterates to the kink; this method takes 4 150, 5 400 and 7 050 steps.
//!
//! Steps are set by the error test alone, not by the sample grid of §6:
//! the grid's points inside an accepted step are read from the step's
//! dense output, the quadratic through its stage values `y_n` (θ = 0),
//! `Y_2` (θ = c_2 = 2γ) and `y_{n+1} = Y_4` (θ = 1), and the dynamics are
//! evaluated there for the sample's probe ([`Dense`]). Only the last step
//! is cut to end on the grid's last point. The interpolant uses stage
//! values only, no derivatives: a derivative of a stiff component (a
//! velocity within a few ε of sticking, a muscle's pressure) is its tiny
//! state error times its large eigenvalue, so the cubic Hermite through
//! f(y_n) and f(y_{n+1}) that was tried first sampled velocities wrong by
//! far more than the tolerance; the stage values carry the errors the
//! step's own test bounds, no more (docs/model.md §5).
//!
//! Everything here is generic over [`Real`]: each lane is one design with
//! its own time, step, error test and samples; control flow asks masks.
//! Twin: `stiff_run`, `stiff_attempt` and `stiff_sample` in shaders/simulate.wgsl.

use super::outcome::code;
use super::{Outcome, SampleGrid, SimSettings, Stats};
use crate::linalg::{lu_factor, lu_solve};
use crate::metrics::Accumulator;
use crate::model::dynamics::AirCoupling;
use crate::model::pneumatic::{Air, P_A};
use crate::model::{Actuator, Dynamics, Model, Params};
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

/// The step's dense output, the quadratic through the stage values at
/// θ = 0, c_2 and 1, in Newton form from θ = 1 (so θ = 1 gives `y_{n+1}`
/// exactly): with `a = (Y_2 − y_{n+1})/(c_2 − 1)` and `b = (Y_2 − y_n)/c_2`,
/// `y(θ) = y_{n+1} + (θ − 1)(a + (θ − c_2)(a − b))`. Its error is of the
/// order of the embedded solution's, which the step's error test bounds.
#[derive(Clone, Copy, Debug)]
pub struct Dense {
    pub c2: f64,
    /// 1/(c_2 − 1) and 1/c_2.
    pub inv_c2m1: f64,
    pub inv_c2: f64,
}

impl Dense {
    pub fn of(tab: &Tableau) -> Self {
        let c2 = tab.c[1];
        Dense {
            c2,
            inv_c2m1: 1.0 / (c2 - 1.0),
            inv_c2: 1.0 / c2,
        }
    }

    /// `y(θ)` of one component from `y_n`, `Y_2` and `y_{n+1}`.
    /// Twin: `dense_output` in shaders/simulate.wgsl.
    #[inline(always)]
    pub fn at<R: Real>(&self, theta: R, y0: R, mid: R, y1: R) -> R {
        let a = (mid - y1) * R::splat(self.inv_c2m1);
        let b = (mid - y0) * R::splat(self.inv_c2);
        y1 + (theta - R::splat(1.0)) * (a + (theta - R::splat(self.c2)) * (a - b))
    }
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
/// The angle step of the chains' forward differences in P for f32 kernels
/// (rad): f64's [`crate::model::dynamics::ANGLE_STEP`] is near f32's
/// resolution (the divisor is the step actually taken, so roundoff of the
/// angle does not matter).
pub const ANGLE_STEP_F32: f64 = 1e-6;
/// The relative pressure step of ṗ's forward difference for f32 kernels:
/// f64's [`crate::model::dynamics::PRESSURE_STEP`] (1e-7) is below f32's
/// resolution.
pub const PRESSURE_STEP_F32: f64 = 1e-4;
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
    /// Lane `i` takes the tolerances and grid of `sim`.
    pub fn set_lane(&mut self, i: usize, sim: &SimSettings) {
        let one = Control::<f64>::splat(sim);
        self.rtol.set_lane(i, one.rtol);
        self.atol.set_lane(i, one.atol);
        self.sample_s.set_lane(i, one.sample_s);
        self.first.set_lane(i, one.first);
        self.last.set_lane(i, one.last);
        self.max_steps.set_lane(i, one.max_steps);
    }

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

/// Where each lane's integration stands between steps.
#[derive(Clone, Copy, Debug)]
struct Lanes<R: Real> {
    t: R,
    h: R,
    /// Status code (see the constants above); RUNNING until it ends.
    code: R,
    /// The time at which a failed lane stopped.
    at: R,
    steps: R,
    rejected: R,
    rhs: R,
    /// Whether the last attempt was accepted (the step may grow).
    grew: R::Mask,
    /// The next grid point to sample.
    k: R,
    /// Lanes whose new state `(t_next, y1)` — a fresh start at rest, or an
    /// accepted step — is linearised (and sampled) at the next
    /// [`Stiff::step`], before its attempt: one evaluation site for both.
    pending: R::Mask,
    /// Lanes started since their last step: their state is t = 0, at rest.
    fresh: R::Mask,
    t_next: R,
}

/// The stiff integrator with its buffers, for one design or one pack.
///
/// A pack's lanes are independent designs with the same link count, each
/// at its own time: [`Stiff::start`] (re)starts the lanes of a mask from
/// rest — a lane that has finished can take the next design of a queue
/// while the others go on — and [`Stiff::step`] makes one step attempt in
/// every running lane.
pub struct Stiff<R: Real> {
    pub dynamics: Dynamics<R>,
    /// Each lane's tolerances and sample grid.
    pub ctl: Control<R>,
    /// Each lane's metrics so far.
    pub acc: Accumulator<R>,
    /// Evaluations of the dynamics so far, each over every lane (a lane
    /// that does not need one still computes it): with the lanes' own
    /// counts, the share of lane work that served a running design.
    pub evaluations: u64,
    lanes: Lanes<R>,
    tab: Tableau,
    n: usize,
    /// Per-component scale of the absolute tolerance.
    scale: Vec<R>,
    y: Vec<R>,
    f: Vec<R>,
    y1: Vec<R>,
    f1: Vec<R>,
    /// The stage being solved Z; its residual `[g_q, (base_v − Z_v)/(hγ)]`
    /// (the velocity part times M(Z) and plus Q − b is `M g_v/(hγ)`); and
    /// `base = y + h Σ a_ij F_j`.
    ys: Vec<R>,
    fs: Vec<R>,
    base: Vec<R>,
    /// The stage derivatives F_i.
    u: [Vec<R>; 4],
    /// The accepted step's stage value Y_2, for its dense output.
    mid: Vec<R>,
    /// The state at a sample inside a step (the dense output).
    yk: Vec<R>,
    dense: Dense,
    /// `1 / (atol·scale + rtol·|y|)` per component.
    weight: Vec<R>,
    /// M, K and P at `y` (the linearisation point), full n×n.
    mass: Vec<R>,
    damping: Vec<R>,
    stiffness: Vec<R>,
    /// The muscles' pressure couplings at `y` (pneumatic only).
    air: Vec<AirCoupling<R>>,
    /// Per muscle, `1 / (1 − hγ ∂ṗ/∂p)` of the attempt.
    air_pivot: Vec<R>,
    w: Vec<R>,
    rhs: Vec<R>,
}

impl<R: Real> Stiff<R> {
    /// Every lane with the numbers `p` and the tolerances and grid `ctl`;
    /// no lane is running until [`Stiff::start`].
    pub fn new(p: Params<R>, links: usize, ctl: Control<R>) -> Self {
        let n = links + 2;
        let z = R::zero();
        let one = R::splat(1.0);
        let tab = Tableau::kvaerno3();
        let mut stiff = Self {
            dynamics: Dynamics::with_params(p, links),
            ctl,
            acc: Accumulator::default(),
            evaluations: 0,
            lanes: Lanes {
                t: z,
                h: z,
                code: R::splat(DONE),
                at: z,
                steps: z,
                rejected: z,
                rhs: z,
                grew: R::Mask::splat(true),
                k: one,
                pending: R::Mask::splat(false),
                fresh: R::Mask::splat(false),
                t_next: z,
            },
            tab,
            n,
            scale: Vec::new(),
            y: Vec::new(),
            f: Vec::new(),
            y1: Vec::new(),
            f1: Vec::new(),
            ys: Vec::new(),
            fs: Vec::new(),
            base: Vec::new(),
            weight: Vec::new(),
            u: std::array::from_fn(|_| Vec::new()),
            mid: Vec::new(),
            yk: Vec::new(),
            dense: Dense::of(&tab),
            mass: vec![z; n * n],
            damping: vec![z; n * n],
            stiffness: vec![z; n * n],
            air: Vec::new(),
            air_pivot: Vec::new(),
            w: vec![z; n * n],
            rhs: vec![z; n],
        };
        stiff.resize();
        stiff
    }

    /// Every lane's muscles run on air with the numbers `air` (docs/model.md
    /// §10): the state gains the muscles' pressures (no lane is running).
    pub fn set_air(&mut self, air: Air<R>) {
        self.dynamics.set_air(air);
        self.resize();
    }

    /// Lane `i` takes the pneumatic numbers `a` (after [`Stiff::set_air`]).
    pub fn load_air(&mut self, i: usize, a: &Air<f64>) {
        self.dynamics.set_air_lane(i, a);
    }

    /// Sizes the state's buffers for the dynamics' state.
    fn resize(&mut self) {
        let (z, one) = (R::zero(), R::splat(1.0));
        let states = self.dynamics.states();
        for v in [
            &mut self.scale,
            &mut self.y,
            &mut self.f,
            &mut self.y1,
            &mut self.f1,
            &mut self.ys,
            &mut self.fs,
            &mut self.base,
            &mut self.weight,
            &mut self.mid,
            &mut self.yk,
        ] {
            *v = vec![z; states];
        }
        self.scale.fill(one);
        self.u = std::array::from_fn(|_| vec![z; states]);
        let muscles = self.dynamics.pressures();
        self.air = vec![AirCoupling::default(); muscles];
        self.air_pivot = vec![z; muscles];
        self.rescale();
    }

    /// Lane `i` takes the design `p` and the settings `sim` (its run starts
    /// at the next [`Stiff::start`] that names it).
    pub fn load(&mut self, i: usize, p: &Params<f64>, sim: &SimSettings) {
        self.dynamics.set_lane(i, p);
        self.ctl.set_lane(i, sim);
        self.rescale();
    }

    /// The absolute tolerance's scales: lengths scale with h1, angles with
    /// 1 rad; rates per second; pressures with the atmosphere's.
    fn rescale(&mut self) {
        let (n, h1) = (self.n, self.dynamics.params().h1);
        for (c, s) in self.scale.iter_mut().enumerate() {
            *s = if c >= 2 * n {
                R::splat(P_A)
            } else if c % n < 2 {
                h1
            } else {
                R::splat(1.0)
            };
        }
    }

    /// Lanes still integrating.
    #[inline(always)]
    pub fn running(&self) -> R::Mask {
        self.lanes.code.le(R::splat(RUNNING))
    }

    /// How lane `i` ended (or stands) and what it cost.
    #[inline(always)]
    pub fn finish_of(&self, i: usize) -> Finish<f64> {
        let l = &self.lanes;
        Finish {
            code: l.code.lane(i),
            at: l.at.lane(i),
            steps: l.steps.lane(i),
            rejected: l.rejected.lane(i),
            rhs: l.rhs.lane(i),
        }
    }

    /// Integrates every lane from rest at the origin over its grid, calling
    /// `observe(t_k, y_k, dynamics, lanes)` at every grid point from
    /// `k = 0` (with `from_start`) or from the first sample on, the
    /// dynamics' probe describing `(t_k, y_k)`; the metrics' samples go
    /// into `self.acc`.
    pub fn run(
        &mut self,
        from_start: bool,
        mut observe: impl FnMut(R, &[R], &Dynamics<R>, R::Mask),
    ) -> Finish<R> {
        self.start(R::Mask::splat(true));
        while self.running().any() {
            self.step(from_start, &mut observe);
        }
        let l = &self.lanes;
        Finish {
            code: l.code,
            at: l.at,
            steps: l.steps,
            rejected: l.rejected,
            rhs: l.rhs,
        }
    }

    /// Starts the lanes of `started` from rest at the origin at t = 0, their
    /// metrics cleared (the sample at t = 0 is taken, and shown to
    /// `observe` with `from_start`, by the next [`Stiff::step`]); the other
    /// lanes are left as they are.
    pub fn start(&mut self, started: R::Mask) {
        let (z, one) = (R::zero(), R::splat(1.0));
        let sel = |a: R, b: R| R::select(started, a, b);
        // At rest, aligned, at the origin; the muscles at the atmosphere's pressure.
        let n = self.n;
        for (c, y) in self.y1.iter_mut().enumerate() {
            let rest = if c >= 2 * n { R::splat(P_A) } else { z };
            *y = sel(rest, *y);
        }
        self.acc.clear(started);
        let l = &mut self.lanes;
        l.t = sel(z, l.t);
        l.t_next = sel(z, l.t_next);
        l.h = sel(R::splat(FIRST_STEP).min(self.ctl.sample_s), l.h);
        l.code = sel(R::splat(RUNNING), l.code);
        l.at = sel(z, l.at);
        l.steps = sel(z, l.steps);
        l.rejected = sel(z, l.rejected);
        l.rhs = sel(z, l.rhs);
        l.grew = l.grew | started;
        l.k = sel(one, l.k);
        l.pending = l.pending | started;
        l.fresh = l.fresh | started;
    }

    /// One step in every running lane: a lane whose state is new (fresh or
    /// just accepted) is linearised there and sampled where it is on the
    /// grid; a lane past its step budget ends with step_limit; then a step
    /// attempt, whose accepted result is taken up by the next call, and
    /// the next step size.
    #[inline(always)]
    pub fn step(
        &mut self,
        from_start: bool,
        observe: &mut impl FnMut(R, &[R], &Dynamics<R>, R::Mask),
    ) {
        let (z, one) = (R::zero(), R::splat(1.0));
        let sel = |m: R::Mask, a: R, b: R| R::select(m, a, b);
        let ctl = self.ctl;
        let Lanes {
            mut t,
            mut h,
            mut code,
            mut at,
            mut steps,
            mut rejected,
            mut rhs,
            mut grew,
            mut k,
            pending,
            fresh,
            t_next,
        } = self.lanes;
        let pending = pending & code.le(R::splat(RUNNING));
        if pending.any() {
            // An accepted step from t to t_next: its grid points, from its
            // dense output; then the lanes past the grid's end are done.
            let stepped = pending & !fresh;
            steps += sel(stepped, one, z);
            if stepped.any() {
                rhs += self.sample_step(t, t_next, stepped, &mut k, from_start, observe);
                let done = stepped & k.gt(ctl.last);
                code = sel(done, R::splat(DONE), code);
                t = sel(done, t_next, t);
            }
            // The linearisation at the new state of the lanes that go on
            // (at a fresh start, its probe is the sample at t = 0).
            let pending = pending & code.le(R::splat(RUNNING));
            let ok = if pending.any() {
                self.evaluations += 1;
                self.dynamics.linearise(t_next, &self.y1, &mut self.f1)
            } else {
                R::Mask::splat(true)
            };
            rhs += sel(pending, one, z);
            let broke = pending & !ok;
            code = sel(broke, R::splat(DIVERGED), code);
            at = sel(broke, t_next, at);
            let moved = pending & ok;
            for c in 0..self.y.len() {
                self.y[c] = sel(moved, self.y1[c], self.y[c]);
                self.f[c] = sel(moved, self.f1[c], self.f[c]);
            }
            self.keep_linearisation(moved);
            t = sel(moved, t_next, t);
            let started = moved & fresh;
            if started.any() {
                let y = std::mem::take(&mut self.y);
                self.sample_at(t, &y, started, z, from_start, observe);
                self.y = y;
                // A grid with no point after t = 0 is done at the start.
                let done = started & k.gt(ctl.last);
                code = sel(done, R::splat(DONE), code);
            }
        }
        let running = code.le(R::splat(RUNNING));
        let limit = running & (steps + rejected).ge(ctl.max_steps);
        code = sel(limit, R::splat(STEP_LIMIT), code);
        at = sel(limit, t, at);
        let running = running & !limit;
        let (mut pending, mut t_next) = (R::Mask::splat(false), t_next);
        if running.any() {
            // Only the last step is cut, to end on the grid's last point;
            // stretched by up to 10% rather than leave a sliver before it.
            let t_land = ctl.last * ctl.sample_s;
            let lands = (R::splat(1.1) * h).ge(t_land - t);
            let h_try = sel(lands, t_land - t, h);
            let Attempt {
                err,
                factorised: ok,
                converged,
                rhs: used,
            } = self.attempt(t, h_try);
            let t1 = sel(lands, t_land, t + h_try);
            let accept = running & ok & converged & err.le(one);
            let failed = running & !ok;
            code = sel(failed, R::splat(DIVERGED), code);
            at = sel(failed, t, at);
            rhs += sel(running, used, z);
            rejected += sel(running & ok & !accept, one, z);
            // The accepted state (in y1) is taken up by the next call.
            pending = accept;
            t_next = sel(accept, t1, t_next);
            let landed = accept & lands;
            // Next step: the error test's proposal (err = NaN or ∞ shrinks
            // most); a step cut short to land on the grid does not shrink h.
            let err = sel(err.finite(), err, R::splat(1e30));
            let proposal = R::splat(SAFETY) / err.max(R::splat(1e-30)).sqrt().sqrt();
            let proposal = sel(converged, proposal, R::splat(NEWTON_SHRINK));
            let cap = sel(grew, R::splat(GROW), one);
            let next = h_try * proposal.max(R::splat(SHRINK)).min(cap);
            let next = sel(landed, next.max(h), next);
            h = sel(running, next, h);
            grew = accept | !running;
            let still = code.le(R::splat(RUNNING));
            let now = sel(accept, t1, t);
            let tiny = still & h.lt(R::splat(UNDERFLOW) * now.abs().max(one));
            code = sel(tiny, R::splat(UNDERFLOWED), code);
            at = sel(tiny, now, at);
        }
        self.lanes = Lanes {
            t,
            h,
            code,
            at,
            steps,
            rejected,
            rhs,
            grew,
            k,
            pending,
            fresh: R::Mask::splat(false),
            t_next,
        };
    }

    /// Copies `f`'s linearisation (M, K, P) from the dynamics in `lanes`.
    /// M and K are kept in full (mirrored from the dynamics' lower
    /// triangles) so the step's loops read them without index juggling.
    #[inline(always)]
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
        for (dst, src) in self.air.iter_mut().zip(&d.lin.air) {
            let keep = |new: R, old: R| R::select(lanes, new, old);
            *dst = AirCoupling {
                force: keep(src.force, dst.force),
                angle: keep(src.angle, dst.angle),
                rate: keep(src.rate, dst.rate),
                pressure: keep(src.pressure, dst.pressure),
            };
        }
    }

    /// One step attempt of size h from `(t, y)`: `y1`, the scaled error
    /// norm, whether every system could be factorised, whether Newton
    /// converged on every stage, and the right-hand sides it took.
    #[inline(always)]
    fn attempt(&mut self, t: R, h: R) -> Attempt<R> {
        let n = self.n;
        let ctl = self.ctl;
        let tab = self.tab;
        let (z, one) = (R::zero(), R::splat(1.0));
        let hg = h * R::splat(tab.gamma);
        let inv_hg = one / hg;
        let states = self.y.len();
        // W = M/(hγ) + K + hγ P; with air, minus each muscle's pressure
        // eliminated: hγ E (∂ṗ/∂φ̇ + hγ ∂ṗ/∂φ) / (1 − hγ ∂ṗ/∂p) on its joint.
        for c in 0..n * n {
            self.w[c] = self.mass[c] * inv_hg + self.damping[c] + hg * self.stiffness[c];
        }
        for (m, a) in self.air.iter().enumerate() {
            let c = 3 + m / 2;
            let pivot = one / (one - hg * a.pressure);
            self.air_pivot[m] = pivot;
            self.w[c * n + c] -= hg * a.force * (a.rate + hg * a.angle) * pivot;
        }
        let ok = lu_factor(&mut self.w, n);
        let mut converged = R::Mask::splat(true);
        let mut rhs = z;
        // Error weights from y: the scale of each component.
        for c in 0..states {
            self.weight[c] = one / (ctl.atol * self.scale[c] + ctl.rtol * self.y[c].abs());
        }
        self.u[0].copy_from_slice(&self.f);
        for i in 1..4 {
            // base = y + h Σ_{j<i} a_ij F_j; first guess Y_i = base + hγ F_{i−1}.
            for c in 0..states {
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
                // The residual in force form (no factorisation of M here):
                // with g_q = base_q + hγ Z_v − Z_q, the update solves
                // W Δ_v = Q − b + M(Z)(base_v − Z_v)/(hγ) − P g_q.
                let (force, mass) = self.dynamics.net_force(ti, &self.ys);
                self.evaluations += 1;
                rhs += R::select(active, one, z);
                for c in 0..n {
                    self.fs[c] = self.base[c] + hg * self.ys[n + c] - self.ys[c];
                    self.fs[n + c] = (self.base[n + c] - self.ys[n + c]) * inv_hg;
                }
                for a in 0..n {
                    let (mut mv, mut pq) = (z, z);
                    for b in 0..=a {
                        mv += mass[a * n + b] * self.fs[n + b];
                    }
                    for b in a + 1..n {
                        mv += mass[b * n + a] * self.fs[n + b];
                    }
                    for b in 0..n {
                        pq += self.stiffness[a * n + b] * self.fs[b];
                    }
                    self.rhs[a] = force[a] + mv - pq;
                }
                // g_p = base_p + hγ ṗ(Z) − Z_p.
                for (m, &rate) in self.dynamics.pressure_rates().iter().enumerate() {
                    let c = 2 * n + m;
                    self.fs[c] = self.base[c] + hg * rate - self.ys[c];
                }
                // The pressures' share: E (g_p + hγ ∂ṗ/∂φ g_q) / (1 − hγ ∂ṗ/∂p).
                for (m, a) in self.air.iter().enumerate() {
                    let c = 3 + m / 2;
                    let gp = self.fs[2 * n + m];
                    self.rhs[c] += a.force * (gp + hg * a.angle * self.fs[c]) * self.air_pivot[m];
                }
                lu_solve(&self.w, n, &mut self.rhs);
                let mut sum = z;
                for (m, a) in self.air.iter().enumerate() {
                    let c = 3 + m / 2;
                    let dv = self.rhs[c];
                    let gq = self.fs[c];
                    let gp = self.fs[2 * n + m];
                    let dp = (gp + hg * a.angle * gq + hg * (hg * a.angle + a.rate) * dv)
                        * self.air_pivot[m];
                    let s = 2 * n + m;
                    self.ys[s] = R::select(active, self.ys[s] + dp, self.ys[s]);
                    let r = dp * self.weight[s];
                    sum += r * r;
                }
                for a in 0..n {
                    let dv = self.rhs[a];
                    let dq = self.fs[a] + hg * dv;
                    for (c, d) in [(a, dq), (n + a, dv)] {
                        self.ys[c] = R::select(active, self.ys[c] + d, self.ys[c]);
                        let r = d * self.weight[c];
                        sum += r * r;
                    }
                }
                let norm = (sum / R::splat(states as f64)).sqrt();
                // Converged when the remaining error, estimated from the
                // contraction rate θ as θ/(1 − θ)·|Δ|, is small.
                let rate = norm / last;
                let known = last.finite() & rate.lt(one);
                let left = R::select(known, rate / (one - rate) * norm, norm);
                // An update that does not shrink, or is not finite (the
                // iterate left the range of the arithmetic), stalls.
                let stalled =
                    active & ((last.finite() & rate.ge(R::splat(NEWTON_RATE))) | !norm.finite());
                converged = converged & !stalled;
                done = done
                    | (active
                        & (norm.le(R::splat(1e-3 * NEWTON_TOL)) | left.le(R::splat(NEWTON_TOL))));
                last = R::select(active, norm, last);
            }
            converged = converged & done;
            // F_i from the stage equation, exact for the converged Y_i.
            for c in 0..states {
                self.u[i][c] = (self.ys[c] - self.base[c]) * inv_hg;
            }
            if i == 1 {
                self.mid.copy_from_slice(&self.ys);
            }
            if i == 2 {
                self.y1.copy_from_slice(&self.ys);
            }
        }
        // y1 = Y_4, the embedded solution Y_3 (kept in y1 so far).
        let mut sum = z;
        for c in 0..states {
            let r = (self.ys[c] - self.y1[c]) * self.weight[c];
            sum += r * r;
            self.y1[c] = self.ys[c];
        }
        Attempt {
            err: (sum / R::splat(states as f64)).sqrt(),
            factorised: ok,
            converged,
            rhs,
        }
    }

    /// Samples the grid points inside the accepted step from `t` to `t1`
    /// in `lanes`, from k on: each from the step's dense output, with the
    /// dynamics' probe evaluated there. Returns each lane's evaluations.
    #[inline(always)]
    fn sample_step(
        &mut self,
        t: R,
        t1: R,
        lanes: R::Mask,
        k: &mut R,
        from_start: bool,
        observe: &mut impl FnMut(R, &[R], &Dynamics<R>, R::Mask),
    ) -> R {
        let (z, one) = (R::zero(), R::splat(1.0));
        let ctl = self.ctl;
        let span = t1 - t;
        let mut used = z;
        let mut yk = std::mem::take(&mut self.yk);
        loop {
            let tk = *k * ctl.sample_s;
            let due = lanes & tk.le(t1) & k.le(ctl.last);
            if !due.any() {
                break;
            }
            // Points before the first sample are seen only by `observe`.
            let seen = if from_start {
                due
            } else {
                due & k.ge(ctl.first)
            };
            if seen.any() {
                let theta = (tk - t) / span;
                for (c, out) in yk.iter_mut().enumerate() {
                    *out = self.dense.at(theta, self.y[c], self.mid[c], self.y1[c]);
                }
                self.dynamics.probe_at(tk, &yk);
                self.evaluations += 1;
                used += R::select(seen, one, z);
                self.sample_at(tk, &yk, seen, *k, from_start, observe);
            }
            *k += R::select(due, one, z);
        }
        self.yk = yk;
        used
    }

    /// Adds the probe of the last evaluation, at `(t_k, y)` on grid point
    /// k, to the metrics in the lanes at or past the first sample, and shows
    /// it to `observe` there (or, with `from_start`, at every grid point).
    #[inline(always)]
    fn sample_at(
        &mut self,
        tk: R,
        y: &[R],
        lanes: R::Mask,
        k: R,
        from_start: bool,
        observe: &mut impl FnMut(R, &[R], &Dynamics<R>, R::Mask),
    ) {
        let n = self.n;
        let links = self.dynamics.links();
        let take = lanes & k.ge(self.ctl.first);
        let p = *self.dynamics.params();
        self.acc.add(
            tk,
            &p,
            &self.dynamics.probe,
            [&y[3..2 + links], &y[n + 3..n + 2 + links]],
            take,
        );
        let shown = if from_start { lanes } else { take };
        if shown.any() {
            observe(tk, y, &self.dynamics, shown);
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
    let mut stiff = Stiff::<f64>::new(Params::of(model), model.robot.links, Control::splat(sim));
    stiff.dynamics.set_gait(&model.gait);
    if model.actuator == Actuator::Pneumatic {
        stiff.set_air(Air::of(model));
    }
    let fin = stiff.run(from_start, |t, y, d, _| observe(t, y, d));
    outcome(model, sim, &fin, &stiff.acc)
}

/// The outcome of one design from how its lane ended and its metrics.
pub fn outcome(
    model: &Model,
    sim: &SimSettings,
    fin: &Finish<f64>,
    acc: &Accumulator<f64>,
) -> Outcome {
    let grid = SampleGrid::new(sim);
    Outcome::of_lane(
        fin.code,
        fin.at,
        || acc.finish(model, grid.sampled_time),
        Stats {
            integrator: super::Integrator::Stiff,
            steps: fin.steps as u64,
            rejected_steps: fin.rejected as u64,
            rhs_evaluations: fin.rhs as u64,
            rk4: None,
        },
    )
}
