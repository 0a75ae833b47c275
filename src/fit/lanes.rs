//! Fit simulations in the CPU lane engine: a batch of scenarios with one
//! link count, actuator, gait record and the stiff integrator runs W designs
//! at a time through [`Stiff`]`<Lanes<W>>` (W from the widest instruction
//! set), each lane recording its own [`Trace`] at every sample. The lanes
//! compute what the scalar f64 reference computes for each design, so every
//! trace is bit for bit [`Trace::of`]'s (tested), and a fit's estimates do
//! not depend on whether it ran in lanes. Anything else (RK4, mixed link
//! counts) runs on the scalar reference.

use rayon::prelude::*;

use super::Trace;
use crate::backends::cpu::Isa;
use crate::integration::stiff::{outcome, Control, Stiff};
use crate::integration::Integrator;
use crate::model::pneumatic::{Air, P_A};
use crate::model::{Actuator, Params};
use crate::real::{Lanes, Mask, Real};
use crate::scenario::Scenario;

/// Every design's trace (None where its simulation does not finish), in
/// order, on the widest lanes this CPU has, the batch spread over rayon's
/// threads.
pub fn traces(designs: &[Scenario]) -> Vec<Option<Trace>> {
    let Some(first) = designs.first() else {
        return Vec::new();
    };
    let together = designs.iter().all(|s| {
        s.sim.integrator == Integrator::Stiff
            && s.model.robot.links == first.model.robot.links
            && s.model.actuator == first.model.actuator
            && s.model.gait.recorded.map(|r| r as *const _)
                == first.model.gait.recorded.map(|r| r as *const _)
    });
    if !together {
        return designs.par_iter().map(Trace::of).collect();
    }
    let isa = Isa::widest();
    let w = isa.lanes();
    let packs: Vec<Vec<Option<Trace>>> =
        designs.par_chunks(w).map(|chunk| run(isa, chunk)).collect();
    packs.into_iter().flatten().collect()
}

/// One pack of at most `isa.lanes()` designs.
fn run(isa: Isa, designs: &[Scenario]) -> Vec<Option<Trace>> {
    match isa {
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 => Lanes::<8>::vectorised(
            #[inline(always)]
            || pack::<Lanes<8>>(designs),
        ),
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 => Lanes::<4>::vectorised(
            #[inline(always)]
            || pack::<Lanes<4>>(designs),
        ),
        #[cfg(target_arch = "aarch64")]
        Isa::Neon => pack::<Lanes<2>>(designs),
        _ => designs.iter().map(Trace::of).collect(),
    }
}

/// The designs in one pack's lanes (a short pack repeats its last design in
/// the spare lanes, whose traces are dropped).
#[inline(always)]
fn pack<R: Real>(designs: &[Scenario]) -> Vec<Option<Trace>> {
    let first = &designs[0];
    let links = first.model.robot.links;
    let n = first.model.robot.dofs();
    let mut stiff = Stiff::<R>::new(
        Params::splat(&first.model),
        links,
        Control::splat(&first.sim),
    );
    stiff.dynamics.set_gait(&first.model.gait);
    let pneumatic = first.model.actuator == Actuator::Pneumatic;
    if pneumatic {
        stiff.set_air(Air::splat(&first.model));
    }
    for lane in 0..R::LANES {
        let s = &designs[lane.min(designs.len() - 1)];
        stiff.load(lane, &Params::of(&s.model), &s.sim);
        if pneumatic {
            stiff.load_air(lane, &Air::of(&s.model));
        }
    }
    let used = designs.len();
    let mut traces: Vec<Trace> = vec![Trace::default(); used];
    stiff.run(true, |t, y, d, at| {
        let probe = &d.probe;
        let p = d.params();
        for (lane, tr) in traces.iter_mut().enumerate() {
            if !at.lane(lane) {
                continue;
            }
            tr.t.push(t.lane(lane));
            tr.phi.push(y[3..n].iter().map(|v| v.lane(lane)).collect());
            tr.phi_des
                .push(probe.target.iter().map(|x| x.0.lane(lane)).collect());
            let mut lm = Vec::with_capacity(probe.chains.len());
            let mut ls = Vec::with_capacity(probe.chains.len());
            for (j, sides) in probe.chains.iter().enumerate() {
                let mut pair = [[0.0; 2]; 2];
                for (s, side) in sides.iter().enumerate() {
                    let muscle = probe.muscles.get(j).map(|m| &m[s].chain);
                    let (m, sp) = side.seen_lengths(p, muscle);
                    pair[0][s] = m.lane(lane);
                    pair[1][s] = sp.lane(lane);
                }
                lm.push(pair[0]);
                ls.push(pair[1]);
            }
            tr.lm.push(lm);
            tr.ls.push(ls);
            tr.p.push(
                probe
                    .muscles
                    .iter()
                    .map(|m| [0, 1].map(|s| (m[s].pressure - R::splat(P_A)).lane(lane)))
                    .collect(),
            );
            tr.com
                .push([probe.com[0].lane(lane), probe.com[1].lane(lane)]);
            tr.vt.push(probe.vt.lane(lane));
        }
    });
    traces
        .into_iter()
        .enumerate()
        .map(|(lane, tr)| {
            let s = &designs[lane];
            let o = outcome(
                &s.model,
                &s.sim,
                &stiff.finish_of(lane),
                &stiff.acc.lane(lane),
            );
            o.status.is_ok().then_some(tr)
        })
        .collect()
}
