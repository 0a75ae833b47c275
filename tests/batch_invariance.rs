//! Results never depend on batch order or batch size: a permuted batch and
//! the same batch split in uneven parts give bit-identical outcomes, on every
//! backend; a design that ends early leaves its neighbours untouched.

mod common;

use pamsnake::backends::check::random_batch;
use pamsnake::backends::cpu::{CpuEvaluator, Isa};
use pamsnake::backends::{Evaluator, Precision};
use pamsnake::integration::Outcome;
use pamsnake::rng::Rng;

fn same(a: &Outcome, b: &Outcome) -> bool {
    // Bitwise, NaN included, every registered metric.
    let bits = |o: &Outcome| o.metrics.values().map(f64::to_bits);
    a.status == b.status && a.stats == b.stats && bits(a) == bits(b)
}

fn check(e: &mut dyn Evaluator) {
    let mut batch = random_batch(7, 48, &[2, 3, 4], 0.15);
    if e.precision() == Precision::F32 {
        for s in &mut batch {
            s.model.ground.eps = pamsnake::backends::gpu::F32_MIN_EPS;
        }
    }
    let whole = e.evaluate(&batch, &mut |_| {}).unwrap();
    let perm = Rng::new(1).permutation(batch.len());
    let shuffled: Vec<_> = perm.iter().map(|&i| batch[i].clone()).collect();
    let out = e.evaluate(&shuffled, &mut |_| {}).unwrap();
    for (k, &i) in perm.iter().enumerate() {
        assert!(
            same(&out[k], &whole[i]),
            "{}: design {i} differs when permuted",
            e.describe()
        );
    }
    let mut split = Vec::new();
    for part in [&batch[..1], &batch[1..20], &batch[20..]] {
        split.extend(e.evaluate(part, &mut |_| {}).unwrap());
    }
    for i in 0..batch.len() {
        assert!(
            same(&split[i], &whole[i]),
            "{}: design {i} differs when the batch is split",
            e.describe()
        );
    }
}

#[test]
fn cpu_results_do_not_depend_on_order_or_size() {
    check(&mut CpuEvaluator::new(Some(2), Isa::widest()));
    // And not on the thread count.
    let batch = random_batch(8, 12, &[2, 5], 0.1);
    let a = CpuEvaluator::new(Some(1), Isa::widest())
        .evaluate(&batch, &mut |_| {})
        .unwrap();
    let b = CpuEvaluator::new(Some(3), Isa::widest())
        .evaluate(&batch, &mut |_| {})
        .unwrap();
    assert!(a.iter().zip(&b).all(|(x, y)| same(x, y)));
}

#[test]
fn gpu_results_do_not_depend_on_order_or_size() {
    for p in [Precision::F32, Precision::F64] {
        let Some(mut gpu) = common::gpu_or_skip(p, "gpu_results_do_not_depend_on_order_or_size")
        else {
            return;
        };
        check(&mut gpu);
    }
}

#[test]
fn a_kernel_cut_short_by_the_driver_is_an_error_not_a_result() {
    let Some(mut gpu) = common::gpu_or_skip(Precision::F64, "a_kernel_cut_short") else {
        return;
    };
    if !gpu.llvmpipe {
        return; // only llvmpipe is known to cut long shaders short
    }
    // Lift the llvmpipe slice cap: one long dispatch runs into its loop limiter.
    gpu.llvmpipe = false;
    gpu.slice_attempts = 1_000_000;
    let batch = random_batch(3, 4, &[8], 0.3);
    let err = gpu.evaluate(&batch, &mut |_| {}).unwrap_err();
    assert!(err.to_string().contains("cut the shader short"), "{err}");
}

#[test]
fn auto_falls_back_to_the_cpu_when_the_gpu_fails_mid_run() {
    use pamsnake::backends::Fallback;
    let Some(mut gpu) = common::gpu_or_skip(Precision::F64, "auto_falls_back") else {
        return;
    };
    if !gpu.llvmpipe {
        return;
    }
    // A GPU that fails on every batch: llvmpipe with its slice cap lifted.
    gpu.llvmpipe = false;
    gpu.slice_attempts = 1_000_000;
    let mut auto = Fallback::new(gpu, CpuEvaluator::new(Some(2), Isa::widest()));
    let batch = random_batch(3, 6, &[8], 0.3);
    let out = auto.evaluate(&batch, &mut |_| {}).unwrap();
    let reference = CpuEvaluator::new(Some(1), Isa::widest())
        .evaluate(&batch, &mut |_| {})
        .unwrap();
    assert!(
        out.iter().zip(&reference).all(|(a, b)| same(a, b)),
        "the rerun differs from the reference"
    );
    assert!(auto.describe().starts_with("cpu"), "{}", auto.describe());
}
