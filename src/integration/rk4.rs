//! Classical fixed-step RK4 on `(q, q̇)`, kept for comparisons and tests
//! (`sim.integrator = "rk4"`); its samples are the step ends `t_n = n·dt`.
//!
//! Generic over [`Real`] like the stiff integrator: each lane is one design
//! with its own step, grid and step counter, so the CPU lane engine runs
//! RK4 designs side by side and the f64 instance is the reference.

use super::outcome::code;
use super::{Integrator, Outcome, Schedule, SimSettings, Stats, Status};
use crate::metrics::{Accumulator, Metrics};
use crate::model::{Dynamics, Model, Params};
use crate::real::{Mask, Real};

const RUNNING: f64 = code::RUNNING as f64;
const DONE: f64 = code::DONE as f64;
const DIVERGED: f64 = code::DIVERGED as f64;

/// Classical RK4 with its stage buffers, for one design or one pack.
///
/// [`Rk4::load`] gives a lane its design and grid, [`Rk4::start`] starts
/// lanes from a state, and [`Rk4::step`] takes one step `t_n → t_{n+1}` in
/// every running lane, sampling `(t_n, y_n)` on the way (its first stage
/// is the sample's evaluation).
pub struct Rk4<R: Real> {
    pub dynamics: Dynamics<R>,
    /// Each lane's metrics so far.
    pub acc: Accumulator<R>,
    /// Evaluations of the dynamics so far, each over every lane (see
    /// [`crate::integration::stiff::Stiff::evaluations`]).
    pub evaluations: u64,
    /// Each lane's step (s), step count and first sampled step.
    dt: R,
    n_steps: R,
    first: R,
    /// The step each lane is at (a whole number), its status code, and the
    /// time a failed lane stopped.
    step: R,
    code: R,
    at: R,
    y: Vec<R>,
    k: [Vec<R>; 4],
    tmp: Vec<R>,
}

impl<R: Real> Rk4<R> {
    /// Every lane with the numbers `p`; no lane runs until [`Rk4::start`].
    pub fn new(p: Params<R>, links: usize) -> Self {
        let dim = 2 * (links + 2);
        let z = R::zero();
        Self {
            dynamics: Dynamics::with_params(p, links),
            acc: Accumulator::default(),
            evaluations: 0,
            dt: z,
            n_steps: z,
            first: z,
            step: z,
            code: R::splat(DONE),
            at: z,
            y: vec![z; dim],
            k: std::array::from_fn(|_| vec![z; dim]),
            tmp: vec![z; dim],
        }
    }

    /// Every lane's muscles run on air with the numbers `air` (docs/model.md
    /// §10): the state gains the muscles' pressures (no lane is running).
    pub fn set_air(&mut self, air: crate::model::pneumatic::Air<R>) {
        self.dynamics.set_air(air);
        let (dim, z) = (self.dynamics.states(), R::zero());
        self.y = vec![z; dim];
        self.k = std::array::from_fn(|_| vec![z; dim]);
        self.tmp = vec![z; dim];
    }

    /// Lane `i` takes the pneumatic numbers `a` (after [`Rk4::set_air`]).
    pub fn load_air(&mut self, i: usize, a: &crate::model::pneumatic::Air<f64>) {
        self.dynamics.set_air_lane(i, a);
    }

    /// Lane `i` takes the design `p` on `schedule`'s grid.
    pub fn load(&mut self, i: usize, p: &Params<f64>, schedule: &Schedule) {
        self.dynamics.set_lane(i, p);
        self.dt.set_lane(i, schedule.dt);
        self.n_steps.set_lane(i, schedule.n_steps as f64);
        self.first.set_lane(i, schedule.first_sample as f64);
    }

    /// Starts the lanes of `started` from `initial = [q, q̇]` (and the
    /// muscles at the atmosphere's pressure, unless `initial` gives theirs)
    /// at step 0, their metrics cleared; the other lanes are left as they are.
    pub fn start(&mut self, started: R::Mask, initial: &[f64]) {
        let rest = crate::model::pneumatic::P_A;
        for (c, y) in self.y.iter_mut().enumerate() {
            let y0 = initial.get(c).copied().unwrap_or(rest);
            *y = R::select(started, R::splat(y0), *y);
        }
        self.acc.clear(started);
        self.step = R::select(started, R::zero(), self.step);
        self.code = R::select(started, R::splat(RUNNING), self.code);
        self.at = R::select(started, R::zero(), self.at);
    }

    /// Lanes still integrating.
    #[inline(always)]
    pub fn running(&self) -> R::Mask {
        self.code.le(R::splat(RUNNING))
    }

    /// The state of every lane.
    pub fn state(&self) -> &[R] {
        &self.y
    }

    /// One step in every running lane: the first stage at `(t_n, y_n)`,
    /// whose probe is sampled (from the first sampled step on) and shown to
    /// `observe(n, t_n, y_n, dynamics, lanes)`; a lane at its last step is
    /// done there, the others go on to `y_{n+1}`. A lane whose mass matrix
    /// cannot be factorised, or whose state is no longer finite, diverges.
    #[inline(always)]
    pub fn step(&mut self, observe: &mut impl FnMut(R, R, &[R], &Dynamics<R>, R::Mask)) {
        let (z, one) = (R::zero(), R::splat(1.0));
        let dim = self.y.len();
        let n = self.dynamics.dofs();
        let links = self.dynamics.links();
        let running = self.running();
        let (dt, step) = (self.dt, self.step);
        let t = step * dt;
        let ok = self.dynamics.derivative(t, &self.y, &mut self.k[0]);
        self.evaluations += 1;
        let fail = |code: &mut R, at: &mut R, lanes: R::Mask, when: R| {
            *code = R::select(lanes, R::splat(DIVERGED), *code);
            *at = R::select(lanes, when, *at);
        };
        fail(&mut self.code, &mut self.at, running & !ok, t);
        let live = running & ok;
        let take = live & step.ge(self.first);
        let p = *self.dynamics.params();
        let probe = &self.dynamics.probe;
        self.acc.add(
            t,
            &p,
            probe,
            [&self.y[3..2 + links], &self.y[n + 3..n + 2 + links]],
            take,
        );
        observe(step, t, &self.y, &self.dynamics, live);
        let end = live & step.ge(self.n_steps);
        self.code = R::select(end, R::splat(DONE), self.code);
        let mut going = live & !end;
        if !going.any() {
            return;
        }
        let half = R::splat(0.5) * dt;
        for (i, (h, from)) in [(half, 0), (half, 1), (dt, 2)].into_iter().enumerate() {
            for c in 0..dim {
                self.tmp[c] = self.y[c] + h * self.k[from][c];
            }
            let ok = self
                .dynamics
                .derivative(t + h, &self.tmp, &mut self.k[i + 1]);
            self.evaluations += 1;
            fail(&mut self.code, &mut self.at, going & !ok, t + h);
            going = going & ok;
        }
        let sixth = dt / R::splat(6.0);
        let two = R::splat(2.0);
        let mut finite = R::Mask::splat(true);
        for c in 0..dim {
            let [k1, k2, k3, k4] = [&self.k[0], &self.k[1], &self.k[2], &self.k[3]];
            let y1 = self.y[c] + sixth * (k1[c] + two * k2[c] + two * k3[c] + k4[c]);
            finite = finite & y1.finite();
            self.y[c] = R::select(going, y1, self.y[c]);
        }
        fail(&mut self.code, &mut self.at, going & !finite, t + dt);
        self.step = step + R::select(going & finite, one, z);
    }
}

/// Lane `i`'s outcome once it has ended: its status, metrics over the
/// schedule's sampled time, and RK4's statistics.
pub fn outcome_of(rk4: &Rk4<impl Real>, i: usize, model: &Model, schedule: &Schedule) -> Outcome {
    let steps = rk4.step.lane(i) as u64;
    Outcome::of_lane(
        rk4.code.lane(i),
        rk4.at.lane(i),
        || rk4.acc.lane(i).finish(model, schedule.sampled_time),
        Stats {
            integrator: Integrator::Rk4,
            steps,
            rejected_steps: 0,
            rhs_evaluations: 4 * steps + 1,
            rk4: Some(*schedule),
        },
    )
}

/// Simulates `model` with RK4 on `schedule` from state `initial = [q, q̇]`,
/// calling `observe(n, t_n, y_n, dynamics)` at every step end n = 0 …
/// n_steps with the dynamics' probe evaluated at `(t_n, y_n)`.
pub fn simulate_rk4(
    model: &Model,
    schedule: &Schedule,
    initial: &[f64],
    mut observe: impl FnMut(u64, f64, &[f64], &Dynamics<f64>),
) -> Outcome {
    let mut rk4 = Rk4::<f64>::new(Params::of(model), model.robot.links);
    rk4.dynamics.set_gait(&model.gait);
    if model.actuator == crate::model::Actuator::Pneumatic {
        rk4.set_air(crate::model::pneumatic::Air::of(model));
    }
    rk4.load(0, &Params::of(model), schedule);
    rk4.start(true, initial);
    let mut shown = |n: f64, t, y: &[f64], d: &Dynamics<f64>, live| {
        if live {
            observe(n as u64, t, y, d);
        }
    };
    while rk4.running() {
        rk4.step(&mut shown);
    }
    outcome_of(&rk4, 0, model, schedule)
}

/// The outcome of an RK4 design whose grid needs more than `sim.max_steps`
/// steps (or has no usable step at all): status step_limit at t = 0, before
/// any work — RK4's one bound on a design's cost.
pub fn over_budget(schedule: &Schedule, sim: &SimSettings) -> Option<Outcome> {
    let usable = schedule.dt > 0.0 && schedule.dt.is_finite();
    (!usable || schedule.n_steps > sim.max_steps).then(|| Outcome {
        status: Status::StepLimit { at: 0.0 },
        metrics: Metrics::nan(),
        stats: Stats {
            integrator: Integrator::Rk4,
            steps: 0,
            rejected_steps: 0,
            rhs_evaluations: 0,
            rk4: Some(*schedule),
        },
    })
}

/// Simulates `model` from rest at the origin with the integrator `sim` names.
pub fn simulate(model: &Model, sim: &SimSettings) -> Outcome {
    match sim.integrator {
        Integrator::Stiff => super::stiff::simulate_stiff(model, sim, false, |_, _, _| {}),
        Integrator::Rk4 => {
            let schedule = Schedule::new(model, sim);
            if let Some(o) = over_budget(&schedule, sim) {
                return o;
            }
            let initial = vec![0.0; 2 * model.robot.dofs()];
            simulate_rk4(model, &schedule, &initial, |_, _, _, _| {})
        }
    }
}
