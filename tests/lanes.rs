//! The CPU lane engine: every width this CPU runs gives, for every design,
//! the scalar f64 reference's outcome bit for bit — over batches that mix
//! link counts, accepted and rejected steps, saturating chains, designs
//! that diverge and designs that hit step_limit — whatever the pack, the
//! order, the refills and the threads; one poisoned design in a pack of
//! eight leaves its neighbours alone; RK4 designs in lanes match RK4's
//! reference too; `--lanes` refuses widths the CPU lacks.

use std::process::Command;

use pamsnake::backends::check::random_batch;
use pamsnake::backends::cpu::{CpuEvaluator, Isa};
use pamsnake::backends::Evaluator;
use pamsnake::integration::{simulate, Integrator, Outcome, Status, StepRule};
use pamsnake::rng::Rng;
use pamsnake::scenario::Scenario;

/// Status, statistics and every metric bitwise (NaN payloads aside).
fn same(a: &Outcome, b: &Outcome) -> bool {
    let bits = |o: &Outcome| {
        o.metrics
            .values()
            .map(|x| if x.is_nan() { u64::MAX } else { x.to_bits() })
    };
    a.status == b.status && a.stats == b.stats && bits(a) == bits(b)
}

/// A batch with every way a lane can end, and designs of three link counts.
fn mixed_batch() -> Vec<Scenario> {
    let mut batch = random_batch(11, 45, &[2, 3, 5], 0.3);
    // A wild target saturates the chains (and takes rejected steps); a NaN
    // mass cannot be factorised; NaN friction is not a finite force.
    batch[4].model.gait.amplitude = 1.2;
    batch[9].model.robot.m = f64::NAN;
    batch[13].model.ground.eps = f64::NAN;
    batch[20].model.ground.mu_n = f64::NAN;
    batch
}

fn reference(batch: &[Scenario]) -> Vec<Outcome> {
    batch.iter().map(|s| simulate(&s.model, &s.sim)).collect()
}

/// Every width this CPU runs, on 1 and 2 threads, gives `want` bit for bit.
fn every_width_matches(batch: &[Scenario], want: &[Outcome]) {
    for isa in Isa::supported() {
        for threads in [1, 2] {
            let got = CpuEvaluator::new(Some(threads), isa)
                .evaluate(batch, &mut |_| {})
                .unwrap();
            for (i, (g, w)) in got.iter().zip(want).enumerate() {
                assert!(
                    same(g, w),
                    "{isa}, {threads} thread(s): design {i} differs\n{g:?}\n{w:?}"
                );
            }
        }
    }
}

#[test]
fn every_width_gives_the_references_bits() {
    let batch = mixed_batch();
    let want = reference(&batch);
    // The batch exercises what it claims to.
    let ended = |f: fn(&Status) -> bool| want.iter().filter(|o| f(&o.status)).count();
    assert!(ended(|s| matches!(s, Status::StepLimit { .. })) >= 2);
    assert!(ended(|s| !s.is_ok() && !matches!(s, Status::StepLimit { .. })) >= 2);
    assert!(want.iter().any(|o| o.stats.rejected_steps > 0));
    assert!(want.iter().any(|o| o.metrics.saturated_fraction > 0.0));
    eprintln!("widths on this CPU: {:?}", Isa::supported());
    every_width_matches(&batch, &want);
}

#[test]
fn the_widest_pack_does_not_depend_on_order_or_refills() {
    let batch = mixed_batch();
    let want = reference(&batch);
    let perm = Rng::new(5).permutation(batch.len());
    let shuffled: Vec<Scenario> = perm.iter().map(|&i| batch[i].clone()).collect();
    let mut e = CpuEvaluator::new(Some(1), Isa::widest());
    let got = e.evaluate(&shuffled, &mut |_| {}).unwrap();
    for (k, &i) in perm.iter().enumerate() {
        assert!(same(&got[k], &want[i]), "design {i} differs when permuted");
    }
    // One design at a time: every other lane of its pack idles.
    for i in [0, 9, 13] {
        let alone = e.evaluate(&batch[i..=i], &mut |_| {}).unwrap();
        assert!(same(&alone[0], &want[i]), "design {i} differs alone");
    }
}

/// RK4 designs (at ε = 1 mm/s, where its automatic step is affordable)
/// with a grid over the step budget, two fixed steps, and one whose state
/// is not finite after its first step (a NaN spring rate, which RK4's step
/// rule does not read), mixed with stiff designs.
fn rk4_batch() -> Vec<Scenario> {
    let mut batch = random_batch(31, 22, &[2, 3], 0.15);
    for (i, s) in batch.iter_mut().enumerate().filter(|(i, _)| i % 4 != 3) {
        s.sim.integrator = Integrator::Rk4;
        s.model.ground.eps = 1e-3;
        s.sim.max_steps = if i == 5 { 100 } else { 1_000_000 };
    }
    batch[2].sim.dt = StepRule::Fixed(2e-5);
    batch[6].sim.dt = StepRule::Fixed(5e-3);
    batch[9].model.robot.k = f64::NAN;
    batch
}

#[test]
fn rk4_lanes_give_the_references_bits() {
    let batch = rk4_batch();
    let want = reference(&batch);
    let rk4 = |i: usize| batch[i].sim.integrator == Integrator::Rk4;
    assert!(
        matches!(want[5].status, Status::StepLimit { .. }),
        "{:?}",
        want[5].status
    );
    assert_eq!((want[2].stats.steps, want[6].stats.steps), (7500, 30));
    assert!(
        matches!(want[9].status, Status::Diverged { at } if at > 0.0),
        "{:?}",
        want[9].status
    );
    let ok = (0..batch.len()).filter(|&i| rk4(i) && want[i].status.is_ok());
    assert!(ok.count() >= 10);
    every_width_matches(&batch, &want);
}

#[test]
fn a_poisoned_design_leaves_its_pack_alone() {
    let mut pack = random_batch(21, 8, &[4], 0.4);
    let clean = reference(&pack);
    pack[3].model.robot.m = f64::NAN;
    pack[6].model.control.kp = 1e12;
    let got = CpuEvaluator::new(Some(1), Isa::widest())
        .evaluate(&pack, &mut |_| {})
        .unwrap();
    assert!(!got[3].status.is_ok(), "{:?}", got[3].status);
    for i in [0, 1, 2, 4, 5, 7] {
        assert!(same(&got[i], &clean[i]), "design {i} was disturbed");
    }
}

#[test]
fn lanes_the_cpu_lacks_are_refused() {
    let bin = env!("CARGO_BIN_EXE_pamsnake");
    let o = Command::new(bin)
        .args(["simulate", "--lanes", "3"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("3 is not a lane width") && e.contains("1 (scalar)"),
        "{e}"
    );
    if !Isa::supported().contains(&Isa::Avx512) {
        let o = Command::new(bin)
            .args(["bench", "--lanes", "8"])
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2));
        assert!(String::from_utf8_lossy(&o.stderr).contains("AVX-512F"));
    }
    // Every width the CPU runs gives the same summary.
    let mut printed = Vec::new();
    for isa in Isa::supported() {
        let o = Command::new(bin)
            .args([
                "simulate",
                "--json",
                "--set",
                "sim.duration_s=1",
                "--set",
                "sim.settle_s=0.2",
            ])
            .args(["--lanes", &isa.lanes().to_string()])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        printed.push(o.stdout);
    }
    assert!(printed.windows(2).all(|w| w[0] == w[1]));
}

#[test]
fn lane_use_is_the_share_of_lane_work_a_design_needed() {
    let batch = mixed_batch();
    let mut one = CpuEvaluator::new(Some(1), Isa::Scalar);
    one.evaluate(&batch, &mut |_| {}).unwrap();
    assert_eq!(one.lane_use(), Some(1.0), "a single lane never runs masked");
    for isa in Isa::supported().into_iter().filter(|i| i.lanes() > 1) {
        let mut wide = CpuEvaluator::new(Some(1), isa);
        wide.evaluate(&batch, &mut |_| {}).unwrap();
        let used = wide.lane_use().unwrap();
        eprintln!("{isa}: lane use {used:.3}");
        // Designs with their own steps and Newton iterations, some ending
        // early: some lanes wait for their neighbours.
        assert!(used > 0.0 && used < 1.0, "{isa}: lane use {used}");
    }
}

/// A fit's simulations in lanes (`pamsnake::fit::lanes`) record every
/// sample of every design bit for bit as the scalar reference's trace does,
/// in PD and pneumatic mode, through a short last pack, and report a failed
/// design as failed.
#[test]
fn fit_traces_in_lanes_are_the_scalar_references() {
    use pamsnake::backends::check::random_batch_of;
    use pamsnake::fit::{lanes, Trace};
    use pamsnake::model::Actuator;
    for (seed, actuator) in [(17, Actuator::Pd), (23, Actuator::Pneumatic)] {
        let pneumatic = actuator == Actuator::Pneumatic;
        let batch = random_batch_of(seed, 11, &[3], 0.6, &[actuator]);
        let got = lanes::traces(&batch);
        assert_eq!(got.len(), batch.len());
        let mut finished = 0;
        for (i, (s, g)) in batch.iter().zip(&got).enumerate() {
            let want = Trace::of(s);
            assert_eq!(g.is_some(), want.is_some(), "design {i}");
            if let (Some(g), Some(w)) = (g, &want) {
                assert!(
                    g == w,
                    "design {i} (pneumatic: {pneumatic}): the lane's trace differs"
                );
                assert_eq!(
                    g.p.first().map(|p| p.len()),
                    Some(if pneumatic { 2 } else { 0 })
                );
                finished += 1;
            }
        }
        assert!(finished >= 8, "{finished} of {} finished", batch.len());
    }
}
