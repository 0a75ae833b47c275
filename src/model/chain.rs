//! The antagonistic muscle–spring chain pair at each joint (MODEL.md §2).
//!
//! A chain is a PAM of rest length lm0 in series with a spring (ls0, k),
//! anchored at `A = (s w, −h2)` on link j and `B = R(φ) (s w, h2)` on link
//! j+1, in link j's frame with the joint at the origin; s = +1 is the right
//! chain, s = −1 the left.

use super::kinematics::to_world;
use super::Robot;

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
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ChainSide {
    /// Anchor span d (m).
    pub d: f64,
    /// ∂d/∂φ (m/rad).
    pub dd: f64,
    /// Tension T ≥ 0 (N), the same in muscle and spring.
    pub tension: f64,
    /// The chain's state.
    pub state: ChainState,
    /// Whether the controller activates this side's muscle.
    pub activated: bool,
}

/// Anchor span `d_s(φ)` and its slope `∂d_s/∂φ` for side s.
pub fn span(s: f64, sin_phi: f64, cos_phi: f64, w: f64, h2: f64) -> (f64, f64) {
    let d2 = 2.0 * w * w * (1.0 - cos_phi)
        + 2.0 * h2 * h2 * (1.0 + cos_phi)
        + 4.0 * s * w * h2 * sin_phi;
    let d = d2.sqrt();
    let dd = ((w * w - h2 * h2) * sin_phi + 2.0 * s * w * h2 * cos_phi) / d;
    (d, dd)
}

/// Tension of a chain whose muscle keeps its rest length, `k max(0, d − lm0 − ls0)`.
pub fn passive_tension(robot: &Robot, d: f64) -> f64 {
    robot.k * (d - robot.lm0 - robot.ls0).max(0.0)
}

/// Largest tension an active chain can carry, with the muscle at
/// `(1 − κ) lm0`: `k max(0, d − (1 − κ) lm0 − ls0)`.
pub fn limit_tension(robot: &Robot, d: f64) -> f64 {
    robot.k * (d - (1.0 - robot.contraction_limit) * robot.lm0 - robot.ls0).max(0.0)
}

/// Resolves one chain: passive when `command` is `None`, otherwise an active
/// chain asked for tension `command`, clamped to `[T_passive, T_max]`.
pub fn resolve(robot: &Robot, d: f64, dd: f64, command: Option<f64>) -> ChainSide {
    let passive = passive_tension(robot, d);
    let taut = |t: f64| {
        if t > 0.0 {
            ChainState::Passive
        } else {
            ChainState::Slack
        }
    };
    let (tension, state) = match command {
        None => (passive, taut(passive)),
        Some(cmd) => {
            let max = limit_tension(robot, d);
            let tension = cmd.min(max).max(passive);
            let state = if max <= 0.0 {
                ChainState::Slack
            } else if cmd >= max {
                ChainState::Limit
            } else if cmd > passive {
                ChainState::Active
            } else {
                taut(passive)
            };
            (tension, state)
        }
    };
    ChainSide {
        d,
        dd,
        tension,
        state,
        activated: command.is_some(),
    }
}

impl ChainSide {
    /// Whether the muscle is contracting (active or at its limit).
    pub fn contracting(&self) -> bool {
        matches!(self.state, ChainState::Active | ChainState::Limit)
    }

    /// Muscle and spring lengths `(lm, ls)` (paper's (7)–(10)).
    pub fn lengths(&self, robot: &Robot) -> (f64, f64) {
        if self.contracting() {
            let ls = robot.ls0 + self.tension / robot.k;
            (self.d - ls, ls)
        } else {
            (robot.lm0, robot.ls0.max(self.d - robot.lm0))
        }
    }

    /// Muscle contraction `(lm0 − lm)/lm0`, for contracting chains only.
    pub fn contraction(&self, robot: &Robot) -> Option<f64> {
        self.contracting()
            .then(|| (robot.lm0 - self.lengths(robot).0) / robot.lm0)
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
