//! Measures how far the f32 kernel is from the f64 reference per link
//! count (the basis of `F32_MAX_LINKS`): for each N, random designs from
//! the paper's bounds at ε = 0.01 mm/s (the smallest the f32 kernel
//! serves), on the GPU in f32 and on the scalar reference, and per N the
//! metric that used most of its f32 tolerance and the largest ratio of
//! step counts. `cargo run --release --example f32_link_limit [DESIGNS] [SEED] [DURATION_S]`
use pamsnake::backends::check::{compare, random_batch, tolerance};
use pamsnake::backends::cpu::{CpuEvaluator, Isa};
use pamsnake::backends::gpu::{GpuEvaluator, F32_MIN_EPS};
use pamsnake::backends::{Evaluator, Precision};

fn main() {
    let arg = |i: usize, default: f64| {
        std::env::args()
            .nth(i)
            .map_or(default, |s| s.parse().expect("a number"))
    };
    let (designs, seed, duration) = (arg(1, 16.0) as usize, arg(2, 2026.0) as u64, arg(3, 0.3));
    let mut gpu = GpuEvaluator::new(Precision::F32, false).expect("a GPU adapter");
    gpu.f32_max_links = usize::MAX;
    let mut reference = CpuEvaluator::new(None, Isa::Scalar);
    println!("{designs} designs per N, seed {seed}, {duration} s, ε = {F32_MIN_EPS} m/s");
    println!("   N  worst metric            share of its tolerance  f32 ÷ f64 steps (max)  status mismatches");
    for n in [8, 9, 10, 12, 14, 16] {
        let mut batch = random_batch(seed + n as u64, designs, &[n], duration);
        for s in &mut batch {
            s.model.ground.eps = s.model.ground.eps.max(F32_MIN_EPS);
        }
        let f32 = gpu
            .evaluate(&batch, &mut |_| {})
            .expect("the f32 kernel runs");
        let f64 = reference
            .evaluate(&batch, &mut |_| {})
            .expect("the reference runs");
        let a = compare(&f32, &f64);
        let (mut metric, mut share) = ("", 0.0f64);
        for (m, same) in a
            .metrics
            .iter()
            .map(|m| (m, true))
            .chain(a.metrics_other.iter().map(|m| (m, false)))
        {
            let s = m.max_rel / tolerance(Precision::F32, m.metric, same).expect("a metric");
            if s > share {
                (metric, share) = (m.metric, s);
            }
        }
        let steps = f32
            .iter()
            .zip(&f64)
            .filter(|(a, b)| a.status.is_ok() && b.status.is_ok())
            .map(|(a, b)| a.stats.steps as f64 / b.stats.steps as f64)
            .fold(0.0, f64::max);
        println!(
            "  {n:2}  {metric:<22}  {share:>22.2}  {steps:>21.2}  {:?}",
            a.status_mismatches
        );
    }
}
