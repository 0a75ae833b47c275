//! Prints the agreement of both GPU kernels with the reference on a random
//! batch: `cargo run --release --example agreement -- COUNT DURATION SEED`.
use pamsnake::backends::{check::*, cpu::CpuEvaluator, gpu::GpuEvaluator, Evaluator, Precision};
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let count = args.get(1).map_or(64, |a| a.parse().unwrap());
    let duration = args.get(2).map_or(0.5, |a| a.parse().unwrap());
    let seed = args.get(3).map_or(1, |a| a.parse().unwrap());
    let batch = random_batch(seed, count, &[2, 4, 8], duration);
    let t = std::time::Instant::now();
    let reference = CpuEvaluator::new(None)
        .evaluate(&batch, &mut |_| {})
        .unwrap();
    println!("cpu {:?}", t.elapsed());
    for p in [Precision::F64, Precision::F32] {
        let mut gpu = GpuEvaluator::new(p, false).unwrap();
        let t = std::time::Instant::now();
        let out = gpu.evaluate(&batch, &mut |_| {}).unwrap();
        println!("{} {:?}", gpu.describe(), t.elapsed());
        let a = compare(&out, &reference);
        println!(
            "diverged {} unstable {} mismatches {:?}",
            a.diverged, a.unstable, a.status_mismatches
        );
        for m in &a.metrics {
            println!(
                "  {:<20} rel {:.3e} abs {:.3e} worst {}",
                m.metric, m.max_rel, m.max_abs, m.worst
            );
        }
    }
}
