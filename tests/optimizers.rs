//! The optimisers on problems with known optima, within stated budgets:
//! CMA-ES and DE on sphere, Rosenbrock and Rastrigin; NSGA-II on ZDT1–3
//! (≥ 98% of the true front's hypervolume); the pattern search on a
//! smooth bowl. Every run is seeded.

use pamsnake::search::benchmarks::{rastrigin, rosenbrock, sphere, zdt1, zdt2, zdt3, zdt_front};
use pamsnake::search::cmaes::CmaEs;
use pamsnake::search::de::DifferentialEvolution;
use pamsnake::search::hypervolume::hypervolume;
use pamsnake::search::nsga2::Nsga2;
use pamsnake::search::pattern::PatternSearch;
use pamsnake::search::{Fitness, Optimizer};

fn fit(v: f64) -> Fitness {
    Fitness {
        objectives: vec![v],
        violation: 0.0,
    }
}

/// Runs `opt` on `f` for at most `evaluations`; returns the best value.
fn minimise(opt: &mut dyn Optimizer, f: fn(&[f64]) -> f64, evaluations: usize) -> (f64, usize) {
    let (mut best, mut used) = (f64::INFINITY, 0);
    while used < evaluations && !opt.converged() {
        let xs = opt.ask();
        let fs: Vec<Fitness> = xs.iter().map(|x| fit(f(x))).collect();
        used += xs.len();
        best = fs.iter().map(|f| f.objectives[0]).fold(best, f64::min);
        opt.tell(&fs);
    }
    (best, used)
}

#[test]
fn cmaes_solves_sphere_rosenbrock_and_rastrigin() {
    let d = 5;
    let start = vec![0.2; d];
    let (b, _) = minimise(&mut CmaEs::new(d, &start, 0.3, None, 1), sphere, 3_000);
    assert!(b < 1e-10, "sphere: {b}");
    let (b, _) = minimise(&mut CmaEs::new(d, &start, 0.3, None, 2), rosenbrock, 20_000);
    assert!(b < 1e-8, "rosenbrock: {b}");
    // Rastrigin needs the IPOP restarts' growing populations.
    let (b, _) = minimise(&mut CmaEs::new(d, &start, 0.3, None, 3), rastrigin, 100_000);
    assert!(b < 1e-8, "rastrigin: {b}");
}

#[test]
fn de_solves_sphere_rosenbrock_and_rastrigin() {
    let d = 5;
    let (b, _) = minimise(
        &mut DifferentialEvolution::new(d, 30, None, 1),
        sphere,
        20_000,
    );
    assert!(b < 1e-8, "sphere: {b}");
    let (b, _) = minimise(
        &mut DifferentialEvolution::new(d, 40, None, 2),
        rosenbrock,
        100_000,
    );
    assert!(b < 1e-6, "rosenbrock: {b}");
    let mut de = DifferentialEvolution::new(d, 50, None, 3);
    de.f = 0.5;
    de.cr = 0.2; // separable: low crossover keeps coordinates apart
    let (b, _) = minimise(&mut de, rastrigin, 100_000);
    assert!(b < 1e-6, "rastrigin: {b}");
}

#[test]
fn pattern_search_polishes_a_smooth_bowl() {
    let start = vec![0.9, 0.1, 0.6];
    let f0 = fit(sphere(&start));
    let mut ps = PatternSearch::new(&start, f0, 0.1);
    let (b, used) = minimise(&mut ps, sphere, 5_000);
    assert!(ps.converged(), "did not converge in {used} evaluations");
    assert!(b < 1e-6, "sphere: {b}");
}

fn nsga2_ratio(problem: fn(&[f64]) -> [f64; 2], k: u8, seed: u64) -> f64 {
    let d = 30;
    let mut opt = Nsga2::new(d, 100, seed);
    for _ in 0..250 {
        let xs = opt.ask();
        let fs: Vec<Fitness> = xs
            .iter()
            .map(|x| Fitness {
                objectives: problem(x).to_vec(),
                violation: 0.0,
            })
            .collect();
        opt.tell(&fs);
    }
    let found: Vec<[f64; 2]> = opt
        .population()
        .map(|(_, f)| [f.objectives[0], f.objectives[1]])
        .collect();
    let reference = [1.1, 1.1];
    hypervolume(&found, reference) / hypervolume(&zdt_front(k, 10_001), reference)
}

#[test]
fn nsga2_reaches_98_percent_of_the_zdt_fronts() {
    for (problem, k) in [(zdt1 as fn(&[f64]) -> [f64; 2], 1u8), (zdt2, 2), (zdt3, 3)] {
        let ratio = nsga2_ratio(problem, k, 11);
        assert!(ratio >= 0.98, "ZDT{k}: {ratio:.4} of the true hypervolume");
    }
}

#[test]
fn constrained_domination_prefers_feasible_then_smaller_violation() {
    let a = Fitness {
        objectives: vec![5.0, 5.0],
        violation: 0.0,
    };
    let b = Fitness {
        objectives: vec![0.0, 0.0],
        violation: 0.1,
    };
    let c = Fitness {
        objectives: vec![0.0, 0.0],
        violation: 0.2,
    };
    assert!(a.dominates(&b) && b.dominates(&c) && !c.dominates(&a));
    assert!(a.compare(&b).is_lt() && b.compare(&c).is_lt());
    let inf = Fitness {
        objectives: vec![-1e9],
        violation: f64::INFINITY,
    };
    assert!(
        fit(1e9).compare(&inf).is_lt(),
        "a diverged design never wins"
    );
}
