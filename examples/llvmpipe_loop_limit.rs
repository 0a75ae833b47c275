//! Measures how many stiff step attempts one dispatch can run on llvmpipe
//! before its loop limiter cuts the shader short, per link count (the basis
//! of `LLVMPIPE_SLICE_ATTEMPTS`): the largest slice for which a batch of
//! eight slightly different designs still finishes, PD and pneumatic, over
//! T seconds (first argument, default 4, bench's) with sampling from T/4. llvmpipe runs a SIMD group's invocations
//! as one vector program, so diverging designs add up their paths' loop
//! iterations (Newton in one, a sample's probe in another): one design
//! alone overstates the limit. `cargo run --release --example llvmpipe_loop_limit [T] [N,N,…]`
use pamsnake::backends::{gpu::GpuEvaluator, Evaluator, Precision};
use pamsnake::model::Actuator;
use pamsnake::scenario::Scenario;

fn main() {
    let mut gpu = GpuEvaluator::new(Precision::F64, false).unwrap();
    gpu.llvmpipe = false;
    let mut args = std::env::args().skip(1);
    let duration: f64 = args
        .next()
        .map_or(4.0, |a| a.parse().expect("T in seconds"));
    let links: Vec<usize> = args.next().map_or(vec![2, 3, 4, 8, 16], |a| {
        a.split(',')
            .map(|n| n.parse().expect("a link count"))
            .collect()
    });
    for n in links {
        for actuator in [Actuator::Pd, Actuator::Pneumatic] {
            let batch: Vec<Scenario> = (0..8)
                .map(|i| {
                    let mut s = Scenario::with_links(n);
                    s.model.actuator = actuator;
                    s.model.robot.k *= 1.0 + 1e-3 * i as f64;
                    s.sim.duration = duration;
                    s.sim.settle = duration / 4.0;
                    s
                })
                .collect();
            let ok = |attempts: u32, gpu: &mut GpuEvaluator| {
                gpu.slice_attempts = attempts;
                gpu.evaluate(&batch, &mut |_| {})
                    .is_ok_and(|o| o.iter().all(|o| o.status.is_ok()))
            };
            let name = actuator.name();
            if !ok(1, &mut gpu) {
                println!("N={n} {name}: even one attempt per dispatch is cut short");
                continue;
            }
            let (mut lo, mut hi) = (1u32, 512u32);
            if ok(hi, &mut gpu) {
                println!("N={n} {name}: ok at {hi}");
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
            println!("N={n} {name}: last ok {lo} attempts per dispatch");
        }
    }
}
