//! The GPU kernels against the f64 reference on a random batch of 64
//! designs from the paper's bounds (N = 2, 4 and 8; many saturate their
//! muscles, and every 16th design may take only 20 steps, so the batch holds
//! designs that end early). Designs whose step sequences are the same on
//! both sides must agree to rounding; the others are independent solutions
//! within the integrator's tolerance. Tolerances are the README's, measured
//! on lavapipe (`pamsnake check --backend gpu --precision f64 --designs 64 --duration-s 0.3`).

mod common;

use pamsnake::backends::check::{compare, random_batch, random_batch_of, Agreement};
use pamsnake::backends::cpu::{CpuEvaluator, Isa};
use pamsnake::backends::gpu::{GpuEvaluator, F32_MIN_EPS, F32_TOLERANCE_FLOOR};
use pamsnake::backends::{Evaluator, Precision};
use pamsnake::integration::Outcome;
use pamsnake::model::Actuator;
use pamsnake::scenario::Scenario;

/// `batch` on the GPU and on the scalar reference, compared; the statuses
/// must be the same.
fn compared(gpu: &mut GpuEvaluator, batch: &[Scenario]) -> (Agreement, Vec<Outcome>) {
    let reference = CpuEvaluator::new(None, Isa::Scalar)
        .evaluate(batch, &mut |_| {})
        .unwrap();
    let out = gpu.evaluate(batch, &mut |_| {}).unwrap();
    let a = compare(&out, &reference);
    eprintln!("{}: {a:#?}", gpu.describe());
    assert!(
        a.status_mismatches.is_empty(),
        "status differs for designs {:?}",
        a.status_mismatches
    );
    (a, reference)
}

fn agreement(precision: Precision) -> Option<Agreement> {
    let mut gpu = common::gpu_or_skip(precision, "gpu_agreement")?;
    let mut batch = random_batch(2026, 64, &[2, 4, 8], 0.3);
    if precision == Precision::F32 {
        for s in &mut batch {
            s.model.ground.eps = F32_MIN_EPS;
        }
    }
    let (a, reference) = compared(&mut gpu, &batch);
    assert!(
        a.failed_both >= 4,
        "the batch must hold designs that end early: {a:?}"
    );
    let saturating = reference
        .iter()
        .filter(|o| o.metrics.saturated_fraction > 0.0)
        .count();
    assert!(saturating >= 8, "only {saturating} designs saturate");
    Some(a)
}

#[test]
fn f64_kernel_matches_the_reference() {
    let Some(a) = agreement(Precision::F64) else {
        return;
    };
    // The twins take the same steps for most designs (they differ only
    // where rounding of the last bits flips a decision).
    let ok = a.designs - a.failed_both;
    // Measured: 4 of 23 since the steps are set by the error test alone
    // (larger steps put more of Newton's decisions near their thresholds,
    // where the two twins' rounding parts them); 1 in 4 before.
    assert!(
        a.same_steps >= 2,
        "only {} of {ok} designs took the same steps",
        a.same_steps
    );
    let failures = a.failures(Precision::F64);
    assert!(failures.is_empty(), "{failures:#?}");
}

#[test]
fn f32_kernel_matches_the_reference_within_measured_tolerances() {
    let Some(a) = agreement(Precision::F32) else {
        return;
    };
    let failures = a.failures(Precision::F32);
    assert!(failures.is_empty(), "{failures:#?}");
}

#[test]
fn f64_kernel_matches_the_reference_at_twelve_and_sixteen_links() {
    // The 16-link kernel variant (N = 9…16); on llvmpipe one step attempt
    // per dispatch, which its loop limit allows since the kernel sums M, K
    // and P by recursions over the links.
    let Some(mut gpu) = common::gpu_or_skip(Precision::F64, "gpu_agreement_16") else {
        return;
    };
    let (a, _) = compared(&mut gpu, &random_batch(7, 4, &[12, 16], 0.2));
    assert!(a.failed_both < a.designs, "no design ran to the end: {a:?}");
    let failures = a.failures(Precision::F64);
    assert!(failures.is_empty(), "{failures:#?}");
}

/// Pneumatic designs (docs/model.md §10), each with its own muscle, supply,
/// valve and schedule, at N = 2, 4, 8 and 12: the f64 kernel's pressures,
/// valves and eliminated Newton against the reference, to rounding where
/// the step sequences are the same.
#[test]
fn f64_kernel_matches_the_reference_on_pneumatic_designs() {
    let Some(mut gpu) = common::gpu_or_skip(Precision::F64, "gpu_agreement_pneumatic") else {
        return;
    };
    let batch = random_batch_of(2027, 24, &[2, 4, 8, 12], 0.3, &[Actuator::Pneumatic]);
    let (a, reference) = compared(&mut gpu, &batch);
    let ok = a.designs - a.failed_both;
    assert!(ok >= 16, "only {ok} designs ran to the end: {a:?}");
    let pressurised = reference
        .iter()
        .filter(|o| o.metrics.max_pressure > 50e3)
        .count();
    assert!(
        pressurised >= ok / 2,
        "only {pressurised} designs filled their muscles"
    );
    // Measured: 4 of 23 since the steps are set by the error test alone
    // (larger steps put more of Newton's decisions near their thresholds,
    // where the two twins' rounding parts them); 1 in 4 before.
    assert!(
        a.same_steps >= 2,
        "only {} of {ok} designs took the same steps",
        a.same_steps
    );
    let failures = a.failures(Precision::F64);
    assert!(failures.is_empty(), "{failures:#?}");
}

/// The f32 kernel on pneumatic designs against the f64 reference run tight
/// (1e-8), where an f64 integration at the f32 kernel's tolerance floor
/// (1e-5) resolves them: a design whose reference at 1e-5 and at 1e-8 differ
/// by more than the f32 tolerance is left out, as no precision could agree
/// there at that tolerance (measured: 4 of the 30 that run to the end).
#[test]
fn f32_kernel_matches_the_resolved_reference_on_pneumatic_designs() {
    use pamsnake::backends::check::tolerance;
    use pamsnake::metrics::METRICS;
    let Some(mut gpu) = common::gpu_or_skip(Precision::F32, "gpu_agreement_pneumatic_f32") else {
        return;
    };
    let mut batch = random_batch_of(2026, 32, &[2, 4, 8, 10], 0.3, &[Actuator::Pneumatic]);
    for s in &mut batch {
        s.model.ground.eps = s.model.ground.eps.max(F32_MIN_EPS);
    }
    let cpu = |batch: &[Scenario]| {
        CpuEvaluator::new(None, Isa::Scalar)
            .evaluate(batch, &mut |_| {})
            .unwrap()
    };
    let at = |tol: f64| -> Vec<Outcome> {
        let batch: Vec<Scenario> = batch
            .iter()
            .map(|s| {
                let mut s = s.clone();
                (s.sim.rtol, s.sim.atol) = (tol, tol);
                s
            })
            .collect();
        cpu(&batch)
    };
    let (floor, tight) = (at(F32_TOLERANCE_FLOOR), at(1e-8));
    let out = gpu.evaluate(&batch, &mut |_| {}).unwrap();
    let within = |a: &Outcome, b: &Outcome| {
        METRICS.iter().all(|m| {
            let tol = tolerance(Precision::F32, m.name, false).unwrap();
            m.relative_difference((m.get)(&a.metrics), (m.get)(&b.metrics)) <= tol
        })
    };
    let (mut compared, mut unresolved) = (0, Vec::new());
    let mut worst = vec![(0.0f64, 0usize); METRICS.len()];
    for (i, ((g, d), t)) in out.iter().zip(&floor).zip(&tight).enumerate() {
        assert_eq!(g.status.name(), t.status.name(), "design {i}");
        if !t.status.is_ok() {
            continue;
        }
        if !within(d, t) {
            unresolved.push(i);
            continue;
        }
        compared += 1;
        // A trickle's exergy cost of transport has no scale of its own
        // (its air is below the air metrics' floor: registry, AIR_FLOOR).
        let trickle = t.metrics.air < pamsnake::metrics::AIR_FLOOR;
        for (k, m) in METRICS.iter().enumerate() {
            if trickle && m.name == "exergy_cost_of_transport" {
                continue;
            }
            let (x, y) = ((m.get)(&g.metrics), (m.get)(&t.metrics));
            let rel = m.relative_difference(x, y);
            if rel > worst[k].0 {
                worst[k] = (rel, i);
            }
        }
    }
    for (m, (rel, i)) in METRICS.iter().zip(&worst) {
        eprintln!("  {:<26} {rel:.3e} (design {i})", m.name);
    }
    for (m, (rel, i)) in METRICS.iter().zip(&worst) {
        let tol = tolerance(Precision::F32, m.name, false).unwrap();
        assert!(
            *rel <= tol,
            "design {i}: {} differs by {rel:e} > {tol:e}",
            m.name
        );
    }
    eprintln!(
        "f32 pneumatic: {compared} designs compared, unresolved by the reference: {unresolved:?}"
    );
    // Measured: 26 of 30 resolved (the integrator's error at 1e-5 reaches
    // 1e-2 on the others; README, "Backends"); 15 before ṗ's slopes stayed
    // in the chain's case.
    assert!(
        compared >= 20,
        "only {compared} designs compared: {unresolved:?} unresolved"
    );
}

/// The pneumatic defaults over the whole 10-s run, N = 2 (the paper's
/// module) and N = 4: every metric of the f64 kernel within 2e-6 of the
/// reference's, which tests/pneumatic.rs checks against an independent
/// implementation. Measured on lavapipe: both part from the reference's
/// step sequence (since the steps are set by the error test alone; the
/// module took the reference's 15 260 steps, 1.8e-12 apart, while they
/// landed on every sample) and agree within 1.7e-6 (slip_rms), ten times
/// the default rtol of 2e-7, far inside the 1e-3 of parted designs.
#[test]
fn f64_kernel_runs_the_pneumatic_defaults_as_the_reference() {
    let Some(mut gpu) = common::gpu_or_skip(Precision::F64, "gpu_pneumatic_defaults") else {
        return;
    };
    let batch: Vec<Scenario> = [2, 4]
        .into_iter()
        .map(|links| {
            let mut s = Scenario::with_links(links);
            s.model.actuator = Actuator::Pneumatic;
            s
        })
        .collect();
    let (a, reference) = compared(&mut gpu, &batch);
    assert!(reference.iter().all(|o| o.metrics.max_pressure > 290e3));
    for m in a.metrics.iter().chain(&a.metrics_other) {
        assert!(m.max_rel <= 2e-6, "{} differs by {:e}", m.metric, m.max_rel);
    }
}
