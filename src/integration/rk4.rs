//! Classical fixed-step RK4 on `(q, q̇)` with the sampling of MODEL.md §6.

use super::{Schedule, SimSettings};
use crate::metrics::{Accumulator, Metrics};
use crate::model::{Dynamics, Model};

/// How a simulation ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Status {
    /// It ran to the end.
    Ok,
    /// The state became non-finite, or the mass matrix could not be
    /// factorised, at this time (s).
    Diverged { at: f64 },
}

/// The result of one simulation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Outcome {
    pub status: Status,
    /// The metrics, all NaN for a diverged design.
    pub metrics: Metrics,
    pub schedule: Schedule,
}

/// Simulates `model` from rest at the origin (MODEL.md §5).
pub fn simulate(model: &Model, sim: &SimSettings) -> Outcome {
    let schedule = Schedule::new(model, sim);
    let initial = vec![0.0; 2 * model.robot.dofs()];
    simulate_from(model, &schedule, &initial, |_, _, _, _| {})
}

/// Classical RK4 with its stage buffers, for one design.
pub struct Rk4 {
    pub dynamics: Dynamics,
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
        self.dynamics
            .derivative(t, y, &mut self.k[0])
            .map_err(|_| DivergedAt(t))
    }

    /// The remaining stages of the step begun by [`Rk4::begin`]: `y ← y_{n+1}`.
    pub fn finish(&mut self, t: f64, dt: f64, y: &mut [f64]) -> Result<(), DivergedAt> {
        let stages = [(0.5 * dt, 0), (0.5 * dt, 1), (dt, 2)];
        for (i, (h, from)) in stages.into_iter().enumerate() {
            for ((tmp, y), k) in self.tmp.iter_mut().zip(y.iter()).zip(&self.k[from]) {
                *tmp = y + h * k;
            }
            self.dynamics
                .derivative(t + h, &self.tmp, &mut self.k[i + 1])
                .map_err(|_| DivergedAt(t + h))?;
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

/// Simulates `model` on `schedule` from state `initial = [q, q̇]`, calling
/// `observe(n, t_n, y_n, dynamics)` at every step end n = 0 … n_steps with
/// the dynamics' probe evaluated at `(t_n, y_n)`.
pub fn simulate_from(
    model: &Model,
    schedule: &Schedule,
    initial: &[f64],
    mut observe: impl FnMut(u64, f64, &[f64], &Dynamics),
) -> Outcome {
    let robot = &model.robot;
    let n = robot.dofs();
    let dt = schedule.dt;
    let mut rk4 = Rk4::new(model);
    let mut y = initial.to_vec();
    let mut acc = Accumulator::default();
    for step in 0..=schedule.n_steps {
        let t = step as f64 * dt;
        let result = rk4.begin(t, &y).and_then(|()| {
            if step >= schedule.first_sample {
                let probe = &rk4.dynamics.probe;
                acc.add(robot, probe, &y[n + 3..2 * n], dt);
                if step == schedule.first_sample || step == schedule.n_steps {
                    acc.add_com(rk4.dynamics.com(&y[..n]));
                }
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
                schedule: *schedule,
            };
        }
    }
    Outcome {
        status: Status::Ok,
        metrics: acc.finish(robot, model.ground.g, schedule.sampled_time),
        schedule: *schedule,
    }
}
