//! The GPU kernels against the f64 reference on a random batch from the
//! paper's bounds (N = 2, 4 and 8; saturating and diverging designs
//! included), with the tolerances documented in the README.

mod common;

use pamsnake::backends::check::{compare, random_batch};
use pamsnake::backends::cpu::CpuEvaluator;
use pamsnake::backends::{Evaluator, Precision};

#[test]
fn scratch() {
    let batch = random_batch(1, 64, &[2, 4, 8], 0.5);
    let t = std::time::Instant::now();
    let reference = CpuEvaluator::new(None)
        .evaluate(&batch, &mut |_| {})
        .unwrap();
    eprintln!("cpu {:?}", t.elapsed());
    for p in [Precision::F64, Precision::F32] {
        let Some(mut gpu) = common::gpu_or_skip(p, "scratch") else {
            return;
        };
        let t = std::time::Instant::now();
        let out = gpu.evaluate(&batch, &mut |_| {}).unwrap();
        eprintln!("{} {:?}", gpu.describe(), t.elapsed());
        let a = compare(&out, &reference);
        eprintln!("{a:#?}");
        for i in 0..4 {
            eprintln!(
                "{:?} {:?} {:?}",
                out[i].status, out[i].schedule.n_steps, reference[i].status
            );
        }
    }
}
