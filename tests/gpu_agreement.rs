//! The GPU kernels against the f64 reference on a random batch of 256
//! designs from the paper's bounds (N = 2, 4 and 8; many saturate their
//! muscles, and the batch holds designs with steps far beyond RK4's limit,
//! some of which diverge). Tolerances are the README's, measured on
//! lavapipe (`pamsnake check --backend gpu --precision f32 --designs 256 --duration-s 0.4`).

mod common;

use pamsnake::backends::check::{compare, random_batch, tolerance, Agreement};
use pamsnake::backends::cpu::CpuEvaluator;
use pamsnake::backends::{Evaluator, Precision};

fn agreement(precision: Precision) -> Option<Agreement> {
    let mut gpu = common::gpu_or_skip(precision, "gpu_agreement")?;
    let batch = random_batch(2026, 256, &[2, 4, 8], 0.4);
    let reference = CpuEvaluator::new(None)
        .evaluate(&batch, &mut |_| {})
        .unwrap();
    let out = gpu.evaluate(&batch, &mut |_| {}).unwrap();
    let a = compare(&out, &reference);
    eprintln!("{}: {a:#?}", gpu.describe());
    assert!(
        a.status_mismatches.is_empty(),
        "status differs for designs {:?}",
        a.status_mismatches
    );
    assert!(
        a.unstable >= 16 && a.diverged >= 1,
        "the batch must hold diverging designs: {a:?}"
    );
    let saturating = reference
        .iter()
        .filter(|o| o.metrics.saturated_fraction > 0.0)
        .count();
    assert!(saturating > 50, "only {saturating} designs saturate");
    Some(a)
}

#[test]
fn f64_kernel_matches_the_reference_to_1e9() {
    let Some(a) = agreement(Precision::F64) else {
        return;
    };
    assert_eq!(tolerance(Precision::F64, "mean_vt"), 1e-9);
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
