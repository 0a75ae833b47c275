//! Criterion benches of the f64 reference: one RK4 step and a whole 10-s
//! simulation, at N = 2, 4, 8, 16.
//!
//! `cargo bench --bench rk4`

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use pamsnake::integration::{simulate, Rk4, Schedule, SimSettings};
use pamsnake::model::{Gait, Model};

fn model(links: usize) -> Model {
    let mut m = Model::default();
    m.robot.links = links;
    m.gait = Gait::for_links(links);
    m
}

fn rk4_step(c: &mut Criterion) {
    let mut group = c.benchmark_group("rk4_step");
    for links in [2, 4, 8, 16] {
        let m = model(links);
        let dt = Schedule::new(&m, &SimSettings::default()).dt;
        let mut rk4 = Rk4::new(&m);
        let mut y = vec![0.0; 2 * m.robot.dofs()];
        let mut t = 0.0;
        group.throughput(Throughput::Elements(1));
        group.bench_function(BenchmarkId::from_parameter(links), |b| {
            b.iter(|| {
                rk4.step(t, dt, &mut y).unwrap();
                t += dt;
            })
        });
    }
    group.finish();
}

fn whole_simulation(c: &mut Criterion) {
    let mut group = c.benchmark_group("simulate_10s");
    group.sample_size(10);
    for links in [2, 4, 8, 16] {
        let m = model(links);
        let sim = SimSettings::default();
        let steps = Schedule::new(&m, &sim).n_steps;
        group.throughput(Throughput::Elements(steps));
        group.bench_function(BenchmarkId::from_parameter(links), |b| {
            b.iter(|| simulate(&m, &sim))
        });
    }
    group.finish();
}

criterion_group!(benches, rk4_step, whole_simulation);
criterion_main!(benches);
