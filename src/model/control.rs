//! PD joint-torque control with a travelling-wave target (MODEL.md §3, (25)–(28)).

use super::{Control, Gait};

/// Target angle and rate of joint `j` (1-based) at time t:
/// `φj,d = α sin(ω t + (j−1) β)`, `φ̇j,d = α ω cos(ω t + (j−1) β)`.
pub fn target(gait: &Gait, j: usize, t: f64) -> (f64, f64) {
    let (s, c) = (gait.omega * t + (j - 1) as f64 * gait.phase).sin_cos();
    (gait.amplitude * s, gait.amplitude * gait.omega * c)
}

/// The wave of one design with each joint's phase offset `(j−1) β`
/// precomputed, so one `sin_cos(ω t)` per evaluation serves every joint:
/// `sin(ω t + (j−1) β) = sin ω t cos (j−1)β + cos ω t sin (j−1)β`.
#[derive(Clone, Debug)]
pub struct Wave {
    amplitude: f64,
    omega: f64,
    /// `(sin, cos)` of `(j−1) β` for joint j at index j−1.
    offsets: Vec<(f64, f64)>,
}

impl Wave {
    pub fn new(gait: &Gait, joints: usize) -> Self {
        Self {
            amplitude: gait.amplitude,
            omega: gait.omega,
            offsets: (0..joints)
                .map(|j| (j as f64 * gait.phase).sin_cos())
                .collect(),
        }
    }

    /// `(sin ω t, cos ω t)`, shared by every joint at time t.
    pub fn clock(&self, t: f64) -> (f64, f64) {
        (self.omega * t).sin_cos()
    }

    /// Target angle and rate of joint `j` (1-based) from [`Wave::clock`].
    pub fn target(&self, j: usize, clock: (f64, f64)) -> (f64, f64) {
        let (so, co) = self.offsets[j - 1];
        let (s, c) = clock;
        let sin = s * co + c * so;
        let cos = c * co - s * so;
        (self.amplitude * sin, self.amplitude * self.omega * cos)
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_precomputed_wave_is_the_wave() {
        let gait = Gait {
            amplitude: 0.3,
            omega: 2.5,
            phase: 1.1,
        };
        let wave = Wave::new(&gait, 15);
        for t in [0.0, 0.37, 4.2, 9.99] {
            for j in 1..=15 {
                let (a, b) = (target(&gait, j, t), wave.target(j, wave.clock(t)));
                assert!(
                    (a.0 - b.0).abs() < 1e-14 && (a.1 - b.1).abs() < 1e-14,
                    "j={j} t={t}: {a:?} vs {b:?}"
                );
            }
        }
    }
}
