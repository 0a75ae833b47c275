//! The lane engine: a queue of designs with the same link count and
//! integrator runs through one pack of `R::LANES` lanes ([`Stiff`] or
//! [`Rk4`]). A lane whose design has ended (done, diverged, step_limit,
//! step_underflow) hands in its outcome and takes the next design of the
//! queue, so a pack never waits for its slowest design; once the queue is
//! empty the tail runs masked.
//!
//! Each width has an entry point compiled for its instruction set
//! ([`Real::vectorised`]); the integrators are inlined into it (`#[inline(always)]` down the call trees
//! of [`Stiff::step`] and [`Rk4::step`]), so their `Lanes<W>` arithmetic
//! becomes W-wide vector instructions. The one large kernel they call, the
//! dynamics' evaluation, is not inlined: it is compiled once per width for
//! the same instruction set, through the same trampoline. The convention:
//! `#[inline(always)]` on the small generic functions of the hot path, one
//! `vectorised` boundary per large kernel. Every lane computes what the scalar
//! f64 reference computes for its design, so outcomes do not depend on the
//! width, the pack, the order of the queue or the thread.

use super::isa::Isa;
use crate::integration::rk4::{outcome_of, Rk4};
use crate::integration::stiff::{outcome, Control, Stiff};
use crate::integration::{over_budget, Integrator, Outcome, Schedule};
use crate::model::pneumatic::Air;
use crate::model::{Actuator, Dynamics, Params};
use crate::real::{Lanes, Mask, Real};
use crate::scenario::Scenario;

/// What one pack did with its queue.
pub struct Ran {
    /// The designs' outcomes, in order.
    pub outcomes: Vec<Outcome>,
    /// Evaluations of the dynamics × lanes: the lane work the pack computed.
    /// The outcomes' right-hand-side counts are the share of it that a
    /// running design needed; the rest is masked (lanes waiting for their
    /// neighbours' Newton iterations, an empty tail).
    pub lane_evaluations: u64,
}

/// The outcomes of `designs` (every one with `designs[0]`'s link count,
/// gait record and integrator), in order, on `isa`'s lanes.
pub fn run(isa: Isa, designs: &[&Scenario]) -> Ran {
    let rk4 = designs
        .first()
        .is_some_and(|s| s.sim.integrator == Integrator::Rk4);
    // Each width's entry point is compiled for its instruction set (and
    // checks that the CPU has it): Real::vectorised.
    match isa {
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 => Lanes::<8>::vectorised(
            #[inline(always)]
            || either::<Lanes<8>>(designs, rk4),
        ),
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 => Lanes::<4>::vectorised(
            #[inline(always)]
            || either::<Lanes<4>>(designs, rk4),
        ),
        #[cfg(target_arch = "aarch64")]
        Isa::Neon => either::<Lanes<2>>(designs, rk4),
        Isa::Scalar => either::<f64>(designs, rk4),
        #[allow(unreachable_patterns)]
        other => unreachable!("{other:?} is not offered on this architecture"),
    }
}

#[inline(always)]
fn either<R: Real>(designs: &[&Scenario], rk4: bool) -> Ran {
    if rk4 {
        queue::<R, Rk4Pack<R>>(designs)
    } else {
        queue::<R, Stiff<R>>(designs)
    }
}

/// An integrator whose lanes a queue refills.
trait Pack<R: Real> {
    /// A pack for designs like `first`, no lane running.
    fn new(first: &Scenario) -> Self;
    /// Lane `lane` takes `design` (None), or the design's outcome is known
    /// without running it (Some: an RK4 grid over its step budget).
    fn load(&mut self, lane: usize, design: &Scenario) -> Option<Outcome>;
    fn start(&mut self, lanes: R::Mask);
    fn running(&self) -> R::Mask;
    fn step(&mut self);
    /// The outcome of lane `lane`, which has ended, holding `design`.
    fn outcome(&self, lane: usize, design: &Scenario) -> Outcome;
    /// Evaluations of the dynamics so far (each over every lane).
    fn evaluations(&self) -> u64;
}

impl<R: Real> Pack<R> for Stiff<R> {
    fn new(first: &Scenario) -> Self {
        let mut stiff = Stiff::<R>::new(
            Params::splat(&first.model),
            first.model.robot.links,
            Control::splat(&first.sim),
        );
        stiff.dynamics.set_gait(&first.model.gait);
        if first.model.actuator == Actuator::Pneumatic {
            stiff.set_air(Air::splat(&first.model));
        }
        stiff
    }
    fn load(&mut self, lane: usize, s: &Scenario) -> Option<Outcome> {
        Stiff::load(self, lane, &Params::of(&s.model), &s.sim);
        if self.dynamics.pneumatic() {
            self.load_air(lane, &Air::of(&s.model));
        }
        None
    }
    fn start(&mut self, lanes: R::Mask) {
        Stiff::start(self, lanes);
    }
    #[inline(always)]
    fn running(&self) -> R::Mask {
        Stiff::running(self)
    }
    #[inline(always)]
    fn step(&mut self) {
        Stiff::step(
            self,
            false,
            &mut |_: R, _: &[R], _: &Dynamics<R>, _: R::Mask| {},
        );
    }
    fn outcome(&self, lane: usize, s: &Scenario) -> Outcome {
        outcome(
            &s.model,
            &s.sim,
            &self.finish_of(lane),
            &self.acc.lane(lane),
        )
    }
    fn evaluations(&self) -> u64 {
        self.evaluations
    }
}

/// RK4 lanes with each lane's grid, and the state they start from.
struct Rk4Pack<R: Real> {
    rk4: Rk4<R>,
    schedules: Vec<Option<Schedule>>,
    rest: Vec<f64>,
}

impl<R: Real> Pack<R> for Rk4Pack<R> {
    fn new(first: &Scenario) -> Self {
        let links = first.model.robot.links;
        let mut rk4 = Rk4::<R>::new(Params::splat(&first.model), links);
        rk4.dynamics.set_gait(&first.model.gait);
        if first.model.actuator == Actuator::Pneumatic {
            rk4.set_air(Air::splat(&first.model));
        }
        Rk4Pack {
            rk4,
            schedules: vec![None; R::LANES],
            rest: vec![0.0; 2 * (links + 2)],
        }
    }
    fn load(&mut self, lane: usize, s: &Scenario) -> Option<Outcome> {
        let schedule = Schedule::new(&s.model, &s.sim);
        if let Some(o) = over_budget(&schedule, &s.sim) {
            return Some(o);
        }
        self.rk4.load(lane, &Params::of(&s.model), &schedule);
        if self.rk4.dynamics.pneumatic() {
            self.rk4.load_air(lane, &Air::of(&s.model));
        }
        self.schedules[lane] = Some(schedule);
        None
    }
    fn start(&mut self, lanes: R::Mask) {
        self.rk4.start(lanes, &self.rest);
    }
    #[inline(always)]
    fn running(&self) -> R::Mask {
        self.rk4.running()
    }
    #[inline(always)]
    fn step(&mut self) {
        self.rk4
            .step(&mut |_: R, _: R, _: &[R], _: &Dynamics<R>, _: R::Mask| {});
    }
    fn outcome(&self, lane: usize, s: &Scenario) -> Outcome {
        let schedule = self.schedules[lane].expect("a running lane has its grid");
        outcome_of(&self.rk4, lane, &s.model, &schedule)
    }
    fn evaluations(&self) -> u64 {
        self.rk4.evaluations
    }
}

/// Runs the queue `designs` through one pack, refilling lanes as they end.
#[inline(always)]
fn queue<R: Real, P: Pack<R>>(designs: &[&Scenario]) -> Ran {
    let Some(first) = designs.first() else {
        return Ran {
            outcomes: Vec::new(),
            lane_evaluations: 0,
        };
    };
    let links = first.model.robot.links;
    let mut pack = P::new(first);
    let mut out: Vec<Option<Outcome>> = vec![None; designs.len()];
    // Which design each lane holds.
    let mut owner: Vec<Option<usize>> = vec![None; R::LANES];
    let mut next = 0;
    loop {
        let running = pack.running();
        let mut started = R::Mask::splat(false);
        for (lane, held) in owner.iter_mut().enumerate() {
            if running.lane(lane) {
                continue;
            }
            if let Some(d) = held.take() {
                out[d] = Some(pack.outcome(lane, designs[d]));
            }
            while let Some(s) = designs.get(next) {
                debug_assert_eq!(s.model.robot.links, links);
                next += 1;
                match pack.load(lane, s) {
                    Some(known) => out[next - 1] = Some(known),
                    None => {
                        *held = Some(next - 1);
                        started.set_lane(lane, true);
                        break;
                    }
                }
            }
        }
        pack.start(started);
        if !pack.running().any() {
            break;
        }
        pack.step();
    }
    Ran {
        outcomes: out
            .into_iter()
            .map(|o| o.expect("every design of the queue ran"))
            .collect(),
        lane_evaluations: pack.evaluations() * R::LANES as u64,
    }
}
