//! Measures how many stiff step attempts one dispatch can run on llvmpipe
//! before its loop limiter cuts the shader short, per link count (the basis
//! of `LLVMPIPE_SLICE_ATTEMPTS`): the largest slice for which a 0.2-s design
//! still finishes. `cargo run --release --example llvmpipe_loop_limit`
use pamsnake::backends::{gpu::GpuEvaluator, Evaluator, Precision};
use pamsnake::scenario::Scenario;

fn main() {
    let mut gpu = GpuEvaluator::new(Precision::F64, false).unwrap();
    gpu.llvmpipe = false;
    for n in [2usize, 3, 4, 8, 16] {
        let mut s = Scenario::with_links(n);
        s.sim.duration = 0.2;
        s.sim.settle = 0.05;
        let ok = |attempts: u32, gpu: &mut GpuEvaluator| {
            gpu.slice_attempts = attempts;
            gpu.evaluate(std::slice::from_ref(&s), &mut |_| {})
                .is_ok_and(|o| o[0].status.is_ok())
        };
        if !ok(1, &mut gpu) {
            println!("N={n}: even one attempt per dispatch is cut short");
            continue;
        }
        let (mut lo, mut hi) = (1u32, 512u32);
        if ok(hi, &mut gpu) {
            println!("N={n}: ok at {hi}");
            continue;
        }
        while hi - lo > 1 {
            let mid = (lo + hi) / 2;
            if ok(mid, &mut gpu) {
                lo = mid
            } else {
                hi = mid
            }
        }
        println!("N={n}: last ok {lo} attempts per dispatch");
    }
}
