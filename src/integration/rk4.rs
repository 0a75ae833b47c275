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
    let mut dynamics = Dynamics::new(model);
    let mut y = initial.to_vec();
    let (mut k1, mut k2, mut k3, mut k4) = (
        vec![0.0; 2 * n],
        vec![0.0; 2 * n],
        vec![0.0; 2 * n],
        vec![0.0; 2 * n],
    );
    let mut tmp = vec![0.0; 2 * n];
    let mut acc = Accumulator::default();
    let diverged = |at: f64| Outcome {
        status: Status::Diverged { at },
        metrics: Metrics::nan(),
        schedule: *schedule,
    };
    let stage = |tmp: &mut [f64], y: &[f64], k: &[f64], h: f64| {
        for ((t, y), k) in tmp.iter_mut().zip(y).zip(k) {
            *t = y + h * k;
        }
    };
    for step in 0..=schedule.n_steps {
        let t = step as f64 * dt;
        // k1 is the evaluation at (t_n, y_n): the sample of step n.
        if dynamics.derivative(t, &y, &mut k1).is_err() {
            return diverged(t);
        }
        if step >= schedule.first_sample {
            acc.add(robot, &dynamics.probe, &y[n + 3..2 * n], dt);
            if step == schedule.first_sample || step == schedule.n_steps {
                acc.add_com(dynamics.com(&y[..n]));
            }
        }
        observe(step, t, &y, &dynamics);
        if step == schedule.n_steps {
            break;
        }
        stage(&mut tmp, &y, &k1, 0.5 * dt);
        if dynamics.derivative(t + 0.5 * dt, &tmp, &mut k2).is_err() {
            return diverged(t + 0.5 * dt);
        }
        stage(&mut tmp, &y, &k2, 0.5 * dt);
        if dynamics.derivative(t + 0.5 * dt, &tmp, &mut k3).is_err() {
            return diverged(t + 0.5 * dt);
        }
        stage(&mut tmp, &y, &k3, dt);
        if dynamics.derivative(t + dt, &tmp, &mut k4).is_err() {
            return diverged(t + dt);
        }
        let mut finite = true;
        for i in 0..2 * n {
            y[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            finite &= y[i].is_finite();
        }
        if !finite {
            return diverged((step + 1) as f64 * dt);
        }
    }
    Outcome {
        status: Status::Ok,
        metrics: acc.finish(robot, model.ground.g, schedule.sampled_time),
        schedule: *schedule,
    }
}
