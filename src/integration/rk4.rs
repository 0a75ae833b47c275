//! Classical fixed-step RK4 on `(q, q̇)`, kept for comparisons and tests
//! (`sim.integrator = "rk4"`); its samples are the step ends `t_n = n·dt`.

use super::{Integrator, Outcome, Schedule, SimSettings, Stats, Status};
use crate::metrics::{Accumulator, Metrics};
use crate::model::{Dynamics, Model};

/// Classical RK4 with its stage buffers, for one design.
pub struct Rk4 {
    pub dynamics: Dynamics<f64>,
    k: [Vec<f64>; 4],
    tmp: Vec<f64>,
}

/// The time at which the state or the mass matrix stopped being usable (s).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DivergedAt(pub f64);

impl Rk4 {
    pub fn new(model: &Model) -> Self {
        let dim = 2 * model.robot.dofs();
        Self {
            dynamics: Dynamics::new(model),
            k: std::array::from_fn(|_| vec![0.0; dim]),
            tmp: vec![0.0; dim],
        }
    }

    /// First stage: `k1 = f(t_n, y_n)`. Afterwards `self.dynamics.probe`
    /// describes `(t_n, y_n)`, which is how samples are taken for free.
    pub fn begin(&mut self, t: f64, y: &[f64]) -> Result<(), DivergedAt> {
        if self.dynamics.derivative(t, y, &mut self.k[0]) {
            Ok(())
        } else {
            Err(DivergedAt(t))
        }
    }

    /// The remaining stages of the step begun by [`Rk4::begin`]: `y ← y_{n+1}`.
    pub fn finish(&mut self, t: f64, dt: f64, y: &mut [f64]) -> Result<(), DivergedAt> {
        let stages = [(0.5 * dt, 0), (0.5 * dt, 1), (dt, 2)];
        for (i, (h, from)) in stages.into_iter().enumerate() {
            for ((tmp, y), k) in self.tmp.iter_mut().zip(y.iter()).zip(&self.k[from]) {
                *tmp = y + h * k;
            }
            if !self
                .dynamics
                .derivative(t + h, &self.tmp, &mut self.k[i + 1])
            {
                return Err(DivergedAt(t + h));
            }
        }
        let [k1, k2, k3, k4] = &self.k;
        let mut finite = true;
        for i in 0..y.len() {
            y[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            finite &= y[i].is_finite();
        }
        if finite {
            Ok(())
        } else {
            Err(DivergedAt(t + dt))
        }
    }

    /// One whole step from `(t, y)`.
    pub fn step(&mut self, t: f64, dt: f64, y: &mut [f64]) -> Result<(), DivergedAt> {
        self.begin(t, y)?;
        self.finish(t, dt, y)
    }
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
    let n = model.robot.dofs();
    let links = model.robot.links;
    let dt = schedule.dt;
    let mut rk4 = Rk4::new(model);
    let p = *rk4.dynamics.params();
    let mut y = initial.to_vec();
    let mut acc = Accumulator::default();
    let stats = |steps: u64| Stats {
        integrator: Integrator::Rk4,
        steps,
        rejected_steps: 0,
        rhs_evaluations: 4 * steps + 1,
        rk4: Some(*schedule),
    };
    for step in 0..=schedule.n_steps {
        let t = step as f64 * dt;
        let result = rk4.begin(t, &y).and_then(|()| {
            if step >= schedule.first_sample {
                let probe = &rk4.dynamics.probe;
                acc.add(t, &p, probe, &y[n + 3..n + 2 + links], true);
            }
            observe(step, t, &y, &rk4.dynamics);
            if step == schedule.n_steps {
                Ok(())
            } else {
                rk4.finish(t, dt, &mut y)
            }
        });
        if let Err(DivergedAt(at)) = result {
            return Outcome {
                status: Status::Diverged { at },
                metrics: Metrics::nan(),
                stats: stats(step),
            };
        }
    }
    Outcome {
        status: Status::Ok,
        metrics: acc.finish(&model.robot, model.ground.g, schedule.sampled_time),
        stats: stats(schedule.n_steps),
    }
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
