//! Criterion benches of batched evaluation: a batch of 64 two-link designs
//! (0.1 s each, stiff integrator) on the CPU backend with all threads, and
//! on the f64 GPU kernel where an adapter exists (lavapipe counts). The
//! throughput is designs per second (criterion's elements). `cargo bench
//! --bench batch`

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use pamsnake::backends::cpu::{CpuEvaluator, Isa};
use pamsnake::backends::gpu::GpuEvaluator;
use pamsnake::backends::{Evaluator, Precision};
use pamsnake::scenario::Scenario;

fn batch() -> Vec<Scenario> {
    (0..64)
        .map(|i| {
            let mut s = Scenario::default();
            s.model.robot.k *= 1.0 + 1e-3 * i as f64;
            s.sim.duration = 0.1;
            s.sim.settle = 0.02;
            s
        })
        .collect()
}

fn batches(c: &mut Criterion) {
    let designs = batch();
    let mut group = c.benchmark_group("batch_64x2links");
    group.sample_size(10);
    group.throughput(Throughput::Elements(designs.len() as u64));
    // Every lane width the CPU runs on one thread (width 1 is the scalar
    // reference), and the widest on all cores.
    for isa in Isa::supported() {
        let mut cpu = CpuEvaluator::new(Some(1), isa);
        group.bench_function(format!("cpu_1thread_{}lanes", isa.lanes()), |b| {
            b.iter(|| cpu.evaluate(&designs, &mut |_| {}).unwrap())
        });
    }
    let mut cpu = CpuEvaluator::new(None, Isa::widest());
    group.bench_function("cpu_all_threads", |b| {
        b.iter(|| cpu.evaluate(&designs, &mut |_| {}).unwrap())
    });
    for p in [Precision::F64] {
        match GpuEvaluator::new(p, false) {
            Ok(mut gpu) => {
                group.bench_function(format!("gpu_{}", p.name()), |b| {
                    b.iter(|| gpu.evaluate(&designs, &mut |_| {}).unwrap())
                });
            }
            Err(e) => eprintln!("skipping gpu {}: {e}", p.name()),
        }
    }
    group.finish();
}

criterion_group!(benches, batches);
criterion_main!(benches);
