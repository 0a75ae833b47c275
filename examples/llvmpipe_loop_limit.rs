//! Measures how many RK4 steps one dispatch can run on llvmpipe before its
//! loop limiter cuts the shader short, per link count (the basis of
//! `LLVMPIPE_SLICE_STEPS`). `cargo run --release --example llvmpipe_loop_limit`
use pamsnake::backends::{gpu::GpuEvaluator, Evaluator, Precision};
use pamsnake::integration::StepRule;
use pamsnake::model::Gait;
use pamsnake::scenario::Scenario;
fn main() {
    let mut gpu = GpuEvaluator::new(Precision::F32, false).unwrap();
    gpu.slice_steps = 1_000_000;
    gpu.dispatches_per_submit = 1;
    gpu.llvmpipe = false;
    for n in [2usize, 3, 4, 8, 16] {
        let ok = |k: u32, gpu: &mut GpuEvaluator| {
            let mut s = Scenario::default();
            s.model.robot.links = n;
            s.model.gait = Gait::for_links(n);
            let dt = 3e-5;
            s.sim.dt = StepRule::Fixed(dt);
            s.sim.duration = k as f64 * dt;
            s.sim.settle = 0.0;
            matches!(
                gpu.evaluate(&[s], &mut |_| {}).unwrap()[0].status,
                pamsnake::integration::Status::Ok
            )
        };
        let (mut lo, mut hi) = (1u32, 4096u32);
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
        println!("N={n}: last ok {lo}");
    }
}
