//! RK4's time grid: step, step count and first sample.
//!
//! With the paper's PD gains the system is stiff: kd on a link of inertia
//! ~1e-4 kg·m² decays in tens of microseconds. Classical RK4 is stable only
//! for `dt·λ < 2.785`, so the automatic rule keeps `dt·λ ≤ 1.5`, where λ is
//! the largest generalised eigenvalue of `D v = λ M v` at rest.

use nalgebra::DMatrix;

use super::{SimSettings, StepRule};
use crate::model::{Dynamics, Model};

/// Largest `dt·λ` for which classical RK4 is stable on a decaying mode.
pub const RK4_STABILITY_LIMIT: f64 = 2.785;
/// The automatic rule's margin, `dt·λ ≤ 1.5`.
pub const AUTO_DT_LAMBDA: f64 = 1.5;

/// The resolved time grid: steps end at `t_n = n·dt`, samples are
/// `first_sample ..= n_steps`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Schedule {
    /// Step (s).
    pub dt: f64,
    /// Number of steps, `round(duration/dt)`.
    pub n_steps: u64,
    /// First sampled step, the smallest n with `n·dt ≥ t_settle`.
    pub first_sample: u64,
    /// The fast mode λ (1/s).
    pub lambda: f64,
    /// `T − t_settle` (s), the time the means are taken over.
    pub sampled_time: f64,
}

impl Schedule {
    /// The grid for `model` under `sim`.
    pub fn new(model: &Model, sim: &SimSettings) -> Self {
        let lambda = fast_mode(model);
        let dt = match sim.dt {
            StepRule::Fixed(dt) => dt,
            StepRule::Auto => {
                let bound = sim.max_dt.min(AUTO_DT_LAMBDA / lambda);
                let mut n = (sim.duration / bound).ceil().max(1.0);
                // Rounding can leave `ceil` one short; a few steps settle it
                // (bounded: a huge n no longer changes by adding 1).
                for _ in 0..8 {
                    if sim.duration / n <= sim.max_dt && sim.duration / n * lambda <= AUTO_DT_LAMBDA
                    {
                        break;
                    }
                    n += 1.0;
                }
                sim.duration / n
            }
        };
        let n_steps = (sim.duration / dt).round() as u64;
        let mut first = (sim.settle / dt).ceil() as u64;
        for _ in 0..8 {
            if first > 0 && (first - 1) as f64 * dt >= sim.settle {
                first -= 1;
            }
            if (first as f64) * dt < sim.settle {
                first += 1;
            }
        }
        Self {
            dt,
            n_steps,
            first_sample: first,
            lambda,
            sampled_time: sim.duration - sim.settle,
        }
    }

    /// A warning when the step rule makes this design very expensive (a
    /// stiff design: tiny masses or huge gains shrink dt with 1/λ).
    pub fn cost_warning(&self) -> Option<String> {
        (self.n_steps > 100_000_000).then(|| {
            format!(
                "this design needs {:.2e} RK4 steps (dt = {:.3e} s for λ = {:.3e} 1/s): expect a long run",
                self.n_steps as f64, self.dt, self.lambda
            )
        })
    }

    /// A warning when a fixed step is beyond RK4's stability limit.
    pub fn stiffness_warning(&self) -> Option<String> {
        let x = self.dt * self.lambda;
        (x > RK4_STABILITY_LIMIT).then(|| {
            format!(
                "dt = {:e} s gives dt·λ = {x:.2} > {RK4_STABILITY_LIMIT} (λ = {:.0} 1/s): \
                 RK4 is unstable on the fast mode and the result is not to be trusted; \
                 use dt_s = \"auto\" or dt_s ≤ {:e}",
                self.dt,
                self.lambda,
                AUTO_DT_LAMBDA / self.lambda
            )
        })
    }
}

/// Largest generalised eigenvalue λ of `D v = λ M v` at q = 0, where D is the
/// damping at rest: kd on each φj plus the friction's slope
/// `Σ_i (m g/ε) J_iᵀ R(θi) diag(μn, max(μf, μb)) R(θi)ᵀ J_i` (θi = 0, R = 1).
pub fn fast_mode(model: &Model) -> f64 {
    let robot = &model.robot;
    let ground = &model.ground;
    let n = robot.dofs();
    let q = vec![0.0; n];
    let mut dynamics = Dynamics::<f64>::new(model);
    let mass = DMatrix::from_row_slice(n, n, &dynamics.mass_matrix(&q));
    let mut damping = DMatrix::<f64>::zeros(n, n);
    for j in 1..robot.links {
        damping[(2 + j, 2 + j)] += model.control.kd;
    }
    let slope = robot.m * ground.g / ground.eps;
    let mu = [ground.mu_n, ground.mu_f.max(ground.mu_b)];
    // At rest every θi = 0, so R(θi) is the identity.
    for jac in dynamics.centre_jacobians(&q) {
        for a in 0..n {
            for b in 0..n {
                damping[(a, b)] +=
                    slope * (mu[0] * jac[a][0] * jac[b][0] + mu[1] * jac[a][1] * jac[b][1]);
            }
        }
    }
    let Some(chol) = mass.cholesky() else {
        return f64::INFINITY;
    };
    // λ(D, M) = λ(L⁻¹ D L⁻ᵀ), symmetric.
    let l = chol.l();
    let Some(l_inv) = l.clone().try_inverse() else {
        return f64::INFINITY;
    };
    let c = &l_inv * damping * l_inv.transpose();
    let c = (&c + c.transpose()) * 0.5;
    c.symmetric_eigenvalues().max()
}
