//! Regularised anisotropic Coulomb friction at each link's centre
//! (docs/model.md §4), and its slope, which the stiff integrator treats
//! implicitly. Twin: `friction` in shaders/simulate.wgsl.

use super::Params;
use crate::real::Real;

/// Body-frame friction force `(f_n, f_t)` on a link moving at `(v_n, v_t)`
/// (sideways, along the link) (22)–(24), with `sgn_ε(v) = tanh(v/ε)`, and
/// its slopes `(−∂f_n/∂v_n, −∂f_t/∂v_t)`. The tangential slope is negative
/// where `μb > 3 μf` and the link slides forward fast; the damping matrix K
/// clips it at 0 ([`damping_slope`]) so it stays positive semidefinite (an
/// approximate Jacobian costs Newton iterations, never accuracy), P takes
/// it as it is.
#[inline(always)]
pub fn body_force<R: Real>(p: &Params<R>, v_n: R, v_t: R) -> ([R; 2], [R; 2]) {
    let (half, one) = (R::splat(0.5), R::splat(1.0));
    let weight = p.m * p.g;
    let s_n = (v_n / p.eps).tanh();
    let s_t = (v_t / p.eps).tanh();
    let mean = half * (p.mu_f + p.mu_b);
    let skew = half * (p.mu_f - p.mu_b);
    let mu_t = mean + skew * s_t;
    let force = [-p.mu_n * weight * s_n, -mu_t * weight * s_t];
    // d tanh(v/ε)/dv = (1 − tanh²)/ε; d(μt s)/ds = mean + 2 skew s.
    let slope_n = p.mu_n * weight * (one - s_n * s_n) / p.eps;
    let slope_t = weight * (mean + R::splat(2.0) * skew * s_t) * (one - s_t * s_t) / p.eps;
    (force, [slope_n, slope_t])
}

/// The slopes of [`body_force`] as the damping matrix K takes them: the
/// tangential one clipped at 0.
#[inline(always)]
pub fn damping_slope<R: Real>(slope: [R; 2]) -> [R; 2] {
    [slope[0], slope[1].max(R::zero())]
}
