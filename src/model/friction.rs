//! Regularised anisotropic Coulomb friction at each link's centre
//! (docs/model.md §4), and its slope, which the stiff integrator treats
//! implicitly. Twin: `friction` in shaders/simulate.wgsl.

use super::Params;
use crate::real::Real;

/// Body-frame friction force `(f_n, f_t)` on a link moving at `(v_n, v_t)`
/// (sideways, along the link) (22)–(24), with `sgn_ε(v) = tanh(v/ε)`, and the
/// damping it adds, `(−∂f_n/∂v_n, −∂f_t/∂v_t)`, the latter clipped at 0 so
/// the damping matrix stays positive semidefinite (it is negative only where
/// `μb > 3 μf` and the slope is tiny anyway; an approximate Jacobian costs a
/// W-method steps, never accuracy).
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
    (force, [slope_n, slope_t.max(R::zero())])
}
