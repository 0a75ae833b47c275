//! The antagonistic muscle–spring chain pair at each joint (docs/model.md §2).
//!
//! A chain is a PAM of rest length lm0 in series with a spring (ls0, k),
//! anchored at `A = (s w, −h2)` on link j and `B = R(φ) (s w, h2)` on link
//! j+1, in link j's frame with the joint at the origin; s = +1 is the right
//! chain, s = −1 the left. Twin: `chain_span` and `chain_resolve` in
//! shaders/simulate.wgsl.

use super::kinematics::to_world;
use super::{Params, Robot};
use crate::real::{Mask, Real};

/// Right (s = +1) and left (s = −1) sides, in that order everywhere.
pub const SIDES: [f64; 2] = [1.0, -1.0];

/// What a chain is doing at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum ChainState {
    /// No tension: the spring is not stretched.
    #[default]
    Slack,
    /// Taut with the muscle at rest length.
    Passive,
    /// The muscle contracts and carries the commanded tension.
    Active,
    /// The muscle is at its contraction limit `(1 − κ) lm0`.
    Limit,
}

impl ChainState {
    /// The name used in output files.
    pub fn name(self) -> &'static str {
        match self {
            ChainState::Slack => "slack",
            ChainState::Passive => "passive",
            ChainState::Active => "active",
            ChainState::Limit => "limit",
        }
    }
}

/// One chain at one instant.
#[derive(Clone, Copy, Debug)]
pub struct ChainSide<R: Real> {
    /// Anchor span d (m).
    pub d: R,
    /// ∂d/∂φ (m/rad).
    pub dd: R,
    /// Tension T ≥ 0 (N), the same in muscle and spring.
    pub tension: R,
    /// Whether the controller activates this side's muscle.
    pub activated: R::Mask,
    /// Whether the muscle contracts (state active or limit).
    pub contracting: R::Mask,
    /// Whether the muscle is at its contraction limit (state limit).
    pub limit: R::Mask,
}

impl<R: Real> Default for ChainSide<R> {
    fn default() -> Self {
        let no = R::Mask::splat(false);
        Self {
            d: R::zero(),
            dd: R::zero(),
            tension: R::zero(),
            activated: no,
            contracting: no,
            limit: no,
        }
    }
}

/// Anchor span `d_s(φ)` and its slope `∂d_s/∂φ` for side s.
#[inline(always)]
pub fn span<R: Real>(s: f64, sin_phi: R, cos_phi: R, w: R, h2: R) -> (R, R) {
    let (one, two, s) = (R::splat(1.0), R::splat(2.0), R::splat(s));
    let d2 = two * w * w * (one - cos_phi)
        + two * h2 * h2 * (one + cos_phi)
        + R::splat(4.0) * s * w * h2 * sin_phi;
    let d = d2.sqrt();
    let dd = ((w * w - h2 * h2) * sin_phi + two * s * w * h2 * cos_phi) / d;
    (d, dd)
}

/// Tension of a chain whose muscle keeps its rest length, `k max(0, d − lm0 − ls0)`.
#[inline(always)]
pub fn passive_tension<R: Real>(p: &Params<R>, d: R) -> R {
    p.k * (d - p.lm0 - p.ls0).max(R::zero())
}

/// Largest tension an active chain can carry, with the muscle at
/// `(1 − κ) lm0`: `k max(0, d − (1 − κ) lm0 − ls0)`.
#[inline(always)]
pub fn limit_tension<R: Real>(p: &Params<R>, d: R) -> R {
    p.k * (d - (R::splat(1.0) - p.contraction_limit) * p.lm0 - p.ls0).max(R::zero())
}

/// Resolves one chain: passive where `activated` is clear, otherwise an
/// active chain asked for tension `command`, clamped to `[T_passive, T_max]`.
#[inline(always)]
pub fn resolve<R: Real>(
    p: &Params<R>,
    d: R,
    dd: R,
    activated: R::Mask,
    command: R,
) -> ChainSide<R> {
    let passive = passive_tension(p, d);
    let max = limit_tension(p, d);
    let live = activated & max.gt(R::zero());
    let limit = live & command.ge(max);
    ChainSide {
        d,
        dd,
        tension: R::select(activated, command.min(max).max(passive), passive),
        activated,
        contracting: limit | (live & command.gt(passive)),
        limit,
    }
}

impl<R: Real> ChainSide<R> {
    /// Muscle and spring lengths `(lm, ls)` (paper's (7)–(10)): a contracting
    /// muscle carries the tension, any other keeps its rest length.
    #[inline(always)]
    pub fn lengths(&self, p: &Params<R>) -> (R, R) {
        let ls_active = p.ls0 + self.tension / p.k;
        let lm = R::select(self.contracting, self.d - ls_active, p.lm0);
        let ls = R::select(self.contracting, ls_active, p.ls0.max(self.d - p.lm0));
        (lm, ls)
    }

    /// The lengths `(lm, ls)` a tracker sees, with either actuator: a
    /// pneumatic muscle (its chain `muscle`) is as long as its contraction
    /// makes it, `lm0 (1 − ε)`, and its spring spans the rest of the anchors'
    /// distance (at least ls0); a PD chain's are [`ChainSide::lengths`].
    /// The trajectory's snapshot and the fit's lanes both read them here.
    #[inline(always)]
    pub fn seen_lengths(
        &self,
        p: &Params<R>,
        muscle: Option<&super::pneumatic::PneumaticChain<R>>,
    ) -> (R, R) {
        match muscle {
            Some(m) => {
                let lm = p.lm0 * (R::splat(1.0) - m.eps);
                (lm, p.ls0.max(self.d - lm))
            }
            None => self.lengths(p),
        }
    }

    /// Muscle contraction `(lm0 − lm)/lm0` of a contracting chain, 0 otherwise.
    #[inline(always)]
    pub fn contraction(&self, p: &Params<R>) -> R {
        let c = (p.lm0 - self.lengths(p).0) / p.lm0;
        R::select(self.contracting, c, R::zero())
    }
}

impl ChainSide<f64> {
    /// The chain's state.
    pub fn state(&self) -> ChainState {
        if self.limit {
            ChainState::Limit
        } else if self.contracting {
            ChainState::Active
        } else if self.tension > 0.0 {
            ChainState::Passive
        } else {
            ChainState::Slack
        }
    }
}

/// World positions of a chain's anchors A and B, from the joint's world
/// position and the world angles of links j and j+1.
pub fn anchors(
    robot: &Robot,
    s: f64,
    joint: [f64; 2],
    theta_j: f64,
    theta_next: f64,
) -> ([f64; 2], [f64; 2]) {
    let a = to_world(theta_j.sin(), theta_j.cos(), [s * robot.w, -robot.h2]);
    let b = to_world(theta_next.sin(), theta_next.cos(), [s * robot.w, robot.h2]);
    (
        [joint[0] + a[0], joint[1] + a[1]],
        [joint[0] + b[0], joint[1] + b[1]],
    )
}

/// The muscle–spring junction `p3 = A + lm (B − A)/d` (7)–(10).
pub fn junction(a: [f64; 2], b: [f64; 2], lm: f64) -> [f64; 2] {
    let d = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
    [a[0] + lm * (b[0] - a[0]) / d, a[1] + lm * (b[1] - a[1]) / d]
}
