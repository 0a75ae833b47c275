//! PD joint-torque control with a travelling-wave target (MODEL.md §3, (25)–(28)).

use super::{Control, Gait};

/// Target angle and rate of joint `j` (1-based) at time t:
/// `φj,d = α sin(ω t + (j−1) β)`, `φ̇j,d = α ω cos(ω t + (j−1) β)`.
pub fn target(gait: &Gait, j: usize, t: f64) -> (f64, f64) {
    let (s, c) = (gait.omega * t + (j - 1) as f64 * gait.phase).sin_cos();
    (gait.amplitude * s, gait.amplitude * gait.omega * c)
}

/// PD torque (25): `τ = kp (φd − φ) + kd (φ̇d − φ̇)`.
pub fn torque(control: &Control, target: (f64, f64), phi: f64, phi_dot: f64) -> f64 {
    control.kp * (target.0 - phi) + control.kd * (target.1 - phi_dot)
}

/// The side a torque activates: τ < 0 the right muscle (index 0, s = +1),
/// τ > 0 the left (index 1, s = −1), τ = 0 neither.
pub fn active_side(tau: f64) -> Option<usize> {
    if tau < 0.0 {
        Some(0)
    } else if tau > 0.0 {
        Some(1)
    } else {
        None
    }
}

/// Commanded tension (28): `|τ| / |∂d/∂φ|`, or 0 where the arm vanishes.
pub fn command(tau: f64, dd: f64) -> f64 {
    if dd.abs() < 1e-9 {
        0.0
    } else {
        tau.abs() / dd.abs()
    }
}
