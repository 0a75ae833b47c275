//! Criterion benches of the f64 reference: one RK4 step and a whole 10-s
//! RK4 simulation at the old ε = 1 mm/s (where RK4's automatic step is
//! affordable), and a whole default design (T = 4 s, settle 1 s) with the
//! stiff integrator, at N = 2, 4, 8, 16; and one right-hand side (RK4's),
//! one net force with its mass matrix (what each of the stiff integrator's
//! Newton iterations evaluates: no factorisation), one linearisation, and a
//! Cholesky factorisation and solve of the n×n mass matrix on its own (a
//! right-hand side factorises the slightly smaller N×N Schur complement),
//! at N = 2 … 32: the factorisation's share of a right-hand side is at most
//! `rhs/cholesky` ÷ `rhs/derivative`.
//!
//! `cargo bench --bench integrators`

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use pamsnake::integration::{simulate, Integrator, Rk4, Schedule, SimSettings};
use pamsnake::linalg::{cholesky_factor, cholesky_solve_factored};
use pamsnake::model::{Dynamics, Gait, Model, Params};

fn model(links: usize) -> Model {
    let mut m = Model::default();
    m.robot.links = links;
    m.gait = Gait::for_links(links);
    m
}

/// The model at ε = 1e-3 m/s, for RK4.
fn rk4_model(links: usize) -> Model {
    let mut m = model(links);
    m.ground.eps = 1e-3;
    m
}

fn rk4_settings() -> SimSettings {
    SimSettings {
        integrator: Integrator::Rk4,
        ..SimSettings::default()
    }
}

fn rk4_step(c: &mut Criterion) {
    let mut group = c.benchmark_group("rk4_step");
    for links in [2, 4, 8, 16] {
        let m = rk4_model(links);
        let schedule = Schedule::new(&m, &rk4_settings());
        let p = Params::of(&m);
        let mut rk4 = Rk4::<f64>::new(p, links);
        rk4.dynamics.set_gait(&m.gait);
        rk4.load(0, &p, &schedule);
        let rest = vec![0.0; 2 * m.robot.dofs()];
        rk4.start(true, &rest);
        let mut quiet = |_, _, _: &[f64], _: &_, _| {};
        group.throughput(Throughput::Elements(1));
        group.bench_function(BenchmarkId::from_parameter(links), |b| {
            b.iter(|| {
                if !rk4.running() {
                    rk4.start(true, &rest);
                }
                rk4.step(&mut quiet);
            })
        });
    }
    group.finish();
}

fn whole_simulation(c: &mut Criterion) {
    let mut group = c.benchmark_group("simulate_10s");
    group.sample_size(10);
    for links in [2, 4, 8, 16] {
        let m = rk4_model(links);
        let sim = rk4_settings();
        let steps = Schedule::new(&m, &sim).n_steps;
        group.throughput(Throughput::Elements(steps));
        group.bench_function(BenchmarkId::from_parameter(links), |b| {
            b.iter(|| simulate(&m, &sim))
        });
    }
    group.finish();
}

fn stiff(c: &mut Criterion) {
    let mut group = c.benchmark_group("stiff");
    group.sample_size(10);
    let sim = SimSettings {
        duration: 4.0,
        settle: 1.0,
        ..SimSettings::default()
    };
    for links in [2, 4, 8, 16] {
        let m = model(links);
        // Throughput in accepted steps, counted on one run.
        let first = simulate(&m, &sim);
        assert!(first.status.is_ok(), "N={links}: {:?}", first.status);
        group.throughput(Throughput::Elements(first.stats.steps));
        group.bench_function(BenchmarkId::from_parameter(links), |b| {
            b.iter(|| simulate(&m, &sim))
        });
    }
    group.finish();
}

fn rhs(c: &mut Criterion) {
    let mut group = c.benchmark_group("rhs");
    for links in [2, 4, 8, 16, 32] {
        let m = model(links);
        let n = m.robot.dofs();
        let mut d = Dynamics::<f64>::new(&m);
        // A bent, moving state: every joint at 0.2 rad, sliding forward.
        let mut y = vec![0.0; 2 * n];
        for a in 3..n {
            y[a] = 0.2;
            y[n + a] = 0.5;
        }
        y[n] = 0.01;
        let mut dy = vec![0.0; 2 * n];
        group.bench_function(BenchmarkId::new("derivative", links), |b| {
            b.iter(|| d.derivative(0.1, &y, &mut dy))
        });
        group.bench_function(BenchmarkId::new("net_force", links), |b| {
            b.iter(|| d.net_force(0.1, &y).0[2])
        });
        group.bench_function(BenchmarkId::new("linearise", links), |b| {
            b.iter(|| d.linearise(0.1, &y, &mut dy))
        });
        let mass = d.mass().to_vec();
        let (mut l, mut rhs) = (mass.clone(), vec![1.0; n]);
        group.bench_function(BenchmarkId::new("cholesky", links), |b| {
            b.iter(|| {
                l.copy_from_slice(&mass);
                assert!(cholesky_factor(&mut l, n));
                cholesky_solve_factored(&l, n, &mut rhs);
            })
        });
    }
    group.finish();
}

criterion_group!(benches, rk4_step, whole_simulation, stiff, rhs);
criterion_main!(benches);
