//! The GPU kernels against the f64 reference on a random batch of 64
//! designs from the paper's bounds (N = 2, 4 and 8; many saturate their
//! muscles, and every 16th design may take only 20 steps, so the batch holds
//! designs that end early). Designs whose step sequences are the same on
//! both sides must agree to rounding; the others are independent solutions
//! within the integrator's tolerance. Tolerances are the README's, measured
//! on lavapipe (`pamsnake check --backend gpu --precision f64 --designs 64 --duration-s 0.3`).

mod common;

use pamsnake::backends::check::{compare, random_batch, Agreement};
use pamsnake::backends::cpu::{CpuEvaluator, Isa};
use pamsnake::backends::gpu::{GpuEvaluator, F32_MIN_EPS};
use pamsnake::backends::{Evaluator, Precision};
use pamsnake::integration::Outcome;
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
    assert!(
        a.same_steps * 4 >= ok,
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
