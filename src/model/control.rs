//! PD joint-torque control with a travelling-wave target (docs/model.md §3, (25)–(28)).

use super::{Gait, Params};
use crate::real::Real;

/// Target angle and rate of joint `j` (1-based) at time t:
/// `φj,d = α sin(ω t + (j−1) β)`, `φ̇j,d = α ω cos(ω t + (j−1) β)`.
#[inline(always)]
pub fn target(gait: &Gait, j: usize, t: f64) -> (f64, f64) {
    let (s, c) = (gait.omega * t + (j - 1) as f64 * gait.phase).sin_cos();
    (gait.amplitude * s, gait.amplitude * gait.omega * c)
}

/// The wave of one design with each joint's phase offset `(j−1) β`
/// precomputed, so one `sin_cos(ω t)` per evaluation serves every joint:
/// `sin(ω t + (j−1) β) = sin ω t cos (j−1)β + cos ω t sin (j−1)β`.
#[derive(Clone, Debug)]
pub struct Wave<R> {
    amplitude: R,
    omega: R,
    /// `(sin, cos)` of `(j−1) β` for joint j at index j−1.
    offsets: Vec<(R, R)>,
}

impl<R: Real> Wave<R> {
    pub fn new(p: &Params<R>, joints: usize) -> Self {
        Self {
            amplitude: p.amplitude,
            omega: p.omega,
            offsets: (0..joints)
                .map(|j| (R::splat(j as f64) * p.phase).sin_cos())
                .collect(),
        }
    }

    /// `(sin ω t, cos ω t)`, shared by every joint at time t.
    #[inline(always)]
    pub fn clock(&self, t: R) -> (R, R) {
        (self.omega * t).sin_cos()
    }

    /// Target angle and rate of joint `j` (1-based) from [`Wave::clock`].
    #[inline(always)]
    pub fn target(&self, j: usize, clock: (R, R)) -> (R, R) {
        let (so, co) = self.offsets[j - 1];
        let (s, c) = clock;
        let sin = s * co + c * so;
        let cos = c * co - s * so;
        (self.amplitude * sin, self.amplitude * self.omega * cos)
    }
}

/// PD torque (25): `τ = kp (φd − φ) + kd (φ̇d − φ̇)`.
#[inline(always)]
pub fn torque<R: Real>(p: &Params<R>, target: (R, R), phi: R, phi_dot: R) -> R {
    p.kp * (target.0 - phi) + p.kd * (target.1 - phi_dot)
}

/// The sides a torque activates: τ < 0 the right muscle (s = +1), τ > 0 the
/// left (s = −1), τ = 0 neither.
#[inline(always)]
pub fn active_sides<R: Real>(tau: R) -> [R::Mask; 2] {
    [tau.lt(R::zero()), tau.gt(R::zero())]
}

/// Commanded tension (28): `|τ| / |∂d/∂φ|`, or 0 where the arm vanishes.
#[inline(always)]
pub fn command<R: Real>(tau: R, dd: R) -> R {
    R::select(dd.abs().lt(R::splat(1e-9)), R::zero(), tau.abs() / dd.abs())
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
            recorded: None,
        };
        let model = crate::model::Model {
            gait: gait.clone(),
            ..Default::default()
        };
        let wave = Wave::new(&Params::<f64>::of(&model), 15);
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
