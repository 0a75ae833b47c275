//! Everything about one instant of a simulation that outputs report.

use crate::model::chain::{self, SIDES};
use crate::model::kinematics::{joints, link_angles};
use crate::model::{ChainState, Dynamics, Robot};

/// One chain at one instant, with its lengths and junction point.
#[derive(Clone, Copy, Debug)]
pub struct ChainSnapshot {
    pub d: f64,
    pub lm: f64,
    pub ls: f64,
    pub tension: f64,
    pub state: ChainState,
    /// The muscle–spring junction p3 (world, m).
    pub p3: [f64; 2],
}

/// One pneumatic muscle at one instant (docs/model.md §10).
#[derive(Clone, Copy, Debug)]
pub struct MuscleSnapshot {
    /// Gauge pressure p − P_a (Pa).
    pub gauge: f64,
    /// Contraction ε.
    pub eps: f64,
    /// Valve fill command u ∈ [0, 1].
    pub u: f64,
}

/// The state at `t_n` with the observations of the evaluation there (SI).
#[derive(Clone, Debug)]
pub struct Snapshot {
    pub t: f64,
    /// `[q, q̇]`.
    pub y: Vec<f64>,
    /// Per joint: target angle φj,d.
    pub phi_des: Vec<f64>,
    /// Per joint: PD torque τj.
    pub tau: Vec<f64>,
    /// Per joint: right and left chains.
    pub chains: Vec<[ChainSnapshot; 2]>,
    /// Per joint, with the pneumatic actuator: right and left muscles
    /// (empty with the PD one).
    pub muscles: Vec<[MuscleSnapshot; 2]>,
    pub com: [f64; 2],
    pub heading: f64,
    pub vt: f64,
}

impl Snapshot {
    /// Captures the instant whose evaluation `dynamics.probe` holds.
    pub fn capture(t: f64, y: &[f64], robot: &Robot, dynamics: &Dynamics<f64>) -> Self {
        let n = robot.dofs();
        let q = &y[..n];
        let theta = link_angles(q, robot.links);
        let joint = joints(q, robot.links, robot.h1);
        let probe = &dynamics.probe;
        let chains = probe
            .chains
            .iter()
            .enumerate()
            .map(|(j, sides)| {
                let mut out = [None; 2];
                for (idx, side) in sides.iter().enumerate() {
                    let muscle = probe.muscles.get(j).map(|m| &m[idx].chain);
                    let (lm, ls) = side.seen_lengths(dynamics.params(), muscle);
                    // Joint j + 1 (1-based) is the tip of link j + 1: joints[j + 1], between links j and j + 1 (0-based).
                    let (a, b) =
                        chain::anchors(robot, SIDES[idx], joint[j + 1], theta[j], theta[j + 1]);
                    out[idx] = Some(ChainSnapshot {
                        d: side.d,
                        lm,
                        ls,
                        tension: side.tension,
                        state: side.state(),
                        p3: chain::junction(a, b, lm),
                    });
                }
                out.map(Option::unwrap)
            })
            .collect();
        let muscles = probe
            .muscles
            .iter()
            .map(|sides| {
                sides.map(|m| MuscleSnapshot {
                    gauge: m.pressure - crate::model::pneumatic::P_A,
                    eps: m.chain.eps,
                    u: m.u,
                })
            })
            .collect();
        Self {
            t,
            y: y[..2 * n].to_vec(),
            muscles,
            phi_des: probe.target.iter().map(|t| t.0).collect(),
            tau: probe.tau.clone(),
            chains,
            com: probe.com,
            heading: probe.heading,
            vt: probe.vt,
        }
    }
}
