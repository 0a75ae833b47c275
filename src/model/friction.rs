//! Regularised anisotropic Coulomb friction at each link's centre (MODEL.md §4).

use super::Ground;

/// `sgn_ε(v) = tanh(v/ε)`: the paper's sign function made smooth.
pub fn sgn(v: f64, eps: f64) -> f64 {
    (v / eps).tanh()
}

/// Body-frame friction force `(f_n, f_t)` on a link of mass m moving at
/// `(v_n, v_t)` (sideways, along the link) (22)–(24).
pub fn body_force(ground: &Ground, m: f64, v_n: f64, v_t: f64) -> [f64; 2] {
    let weight = m * ground.g;
    let s_t = sgn(v_t, ground.eps);
    let mu_t = 0.5 * (ground.mu_f + ground.mu_b) + 0.5 * (ground.mu_f - ground.mu_b) * s_t;
    [
        -ground.mu_n * weight * sgn(v_n, ground.eps),
        -mu_t * weight * s_t,
    ]
}
