//! The lane engine: a queue of designs with the same link count runs
//! through one [`Stiff`] pack of `R::LANES` lanes. A lane whose design has
//! ended (done, diverged, step_limit, step_underflow) hands in its outcome
//! and takes the next design of the queue, so a pack never waits for its
//! slowest design; once the queue is empty the tail runs masked.
//!
//! Each width has an entry point compiled for its instruction set; the
//! integrator is inlined into it (`#[inline(always)]` down the call tree of
//! [`Stiff::step`]), so its `Lanes<W>` arithmetic becomes W-wide vector
//! instructions. Every lane computes what the scalar f64 reference computes
//! for its design, so outcomes do not depend on the width, the pack, the
//! order of the queue or the thread.

use super::isa::Isa;
use crate::integration::stiff::{outcome, Control, Stiff};
use crate::integration::Outcome;
use crate::model::{Dynamics, Params};
use crate::real::{Lanes, Mask, Real};
use crate::scenario::Scenario;

/// The outcomes of `designs` (every one with `designs[0]`'s link count and
/// gait record, and the stiff integrator), in order, on `isa`'s lanes.
pub fn run(isa: Isa, designs: &[&Scenario]) -> Vec<Outcome> {
    match isa {
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 => {
            assert!(std::arch::is_x86_feature_detected!("avx512f"));
            // SAFETY: the CPU has AVX-512F (checked above).
            unsafe { avx512(designs) }
        }
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 => {
            assert!(
                std::arch::is_x86_feature_detected!("avx2")
                    && std::arch::is_x86_feature_detected!("fma")
            );
            // SAFETY: the CPU has AVX2 and FMA (checked above).
            unsafe { avx2(designs) }
        }
        #[cfg(target_arch = "aarch64")]
        Isa::Neon => queue::<Lanes<2>>(designs),
        Isa::Scalar => queue::<f64>(designs),
        #[allow(unreachable_patterns)]
        other => unreachable!("{other:?} is not offered on this architecture"),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn avx512(designs: &[&Scenario]) -> Vec<Outcome> {
    queue::<Lanes<8>>(designs)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn avx2(designs: &[&Scenario]) -> Vec<Outcome> {
    queue::<Lanes<4>>(designs)
}

/// Runs the queue `designs` through one pack, refilling lanes as they end.
#[inline(always)]
fn queue<R: Real>(designs: &[&Scenario]) -> Vec<Outcome> {
    let Some(first) = designs.first() else {
        return Vec::new();
    };
    let links = first.model.robot.links;
    let mut stiff = Stiff::<R>::new(
        Params::splat(&first.model),
        links,
        Control::splat(&first.sim),
    );
    stiff.dynamics.set_gait(&first.model.gait);
    let mut out: Vec<Option<Outcome>> = vec![None; designs.len()];
    // Which design each lane holds.
    let mut owner: Vec<Option<usize>> = vec![None; R::LANES];
    let mut next = 0;
    let mut quiet = |_: R, _: &[R], _: &Dynamics<R>, _: R::Mask| {};
    loop {
        let running = stiff.running();
        let mut started = R::Mask::splat(false);
        for (lane, held) in owner.iter_mut().enumerate() {
            if running.lane(lane) {
                continue;
            }
            if let Some(d) = held.take() {
                let s = designs[d];
                let fin = stiff.finish_of(lane);
                out[d] = Some(outcome(&s.model, &s.sim, &fin, &stiff.acc.lane(lane)));
            }
            if let Some(s) = designs.get(next) {
                debug_assert_eq!(s.model.robot.links, links);
                stiff.load(lane, &Params::of(&s.model), &s.sim);
                *held = Some(next);
                started.set_lane(lane, true);
                next += 1;
            }
        }
        stiff.start(started);
        if !stiff.running().any() {
            break;
        }
        stiff.step(false, &mut quiet);
    }
    out.into_iter()
        .map(|o| o.expect("every design of the queue ran"))
        .collect()
}
