//! Differential evolution, DE/rand/1/bin, with feasibility-rule selection.
//!
//! Each generation proposes one trial per population member: a mutant
//! `x_r1 + F (x_r2 − x_r3)` crossed binomially with the member; the trial
//! replaces the member if it is no worse by the feasibility rules.
//! Coordinates that leave the unit cube bounce back halfway towards the
//! member's.
//!
//! References:
//! - R. Storn, K. Price, "Differential evolution — a simple and efficient
//!   heuristic for global optimization over continuous spaces", J. Global
//!   Optim. 11, 1997. doi:10.1023/A:1008202821328
//! - K. Deb, "An efficient constraint handling method for genetic
//!   algorithms", CMAME 186, 2000. doi:10.1016/S0045-7825(99)00389-8

use super::{Fitness, Optimizer};
use crate::rng::Rng;

pub struct DifferentialEvolution {
    n: usize,
    rng: Rng,
    /// Differential weight F (default 0.6).
    pub f: f64,
    /// Crossover rate CR (default 0.9).
    pub cr: f64,
    size: usize,
    population: Vec<Vec<f64>>,
    fitness: Vec<Fitness>,
    trials: Vec<Vec<f64>>,
}

impl DifferentialEvolution {
    /// `size` members (≥ 4) in `n` dimensions; the first member is `start`
    /// if given, the others uniform.
    pub fn new(n: usize, size: usize, start: Option<&[f64]>, seed: u64) -> Self {
        let mut rng = Rng::new(seed);
        let size = size.max(4);
        let mut first: Vec<Vec<f64>> = (0..size)
            .map(|_| (0..n).map(|_| rng.uniform()).collect())
            .collect();
        if let Some(s) = start {
            first[0] = s.to_vec();
        }
        Self {
            n,
            rng,
            f: 0.6,
            cr: 0.9,
            size,
            population: Vec::new(),
            fitness: Vec::new(),
            trials: first,
        }
    }
}

impl Optimizer for DifferentialEvolution {
    fn name(&self) -> &'static str {
        "de"
    }

    fn ask(&mut self) -> Vec<Vec<f64>> {
        if self.population.is_empty() {
            return self.trials.clone();
        }
        let (n, size) = (self.n, self.size);
        self.trials = (0..size)
            .map(|i| {
                let pick = |rng: &mut Rng, not: &[usize]| loop {
                    let r = rng.below(size);
                    if !not.contains(&r) {
                        return r;
                    }
                };
                let r1 = pick(&mut self.rng, &[i]);
                let r2 = pick(&mut self.rng, &[i, r1]);
                let r3 = pick(&mut self.rng, &[i, r1, r2]);
                let forced = self.rng.below(n);
                let target = &self.population[i];
                (0..n)
                    .map(|k| {
                        if k == forced || self.rng.uniform() < self.cr {
                            let v = self.population[r1][k]
                                + self.f * (self.population[r2][k] - self.population[r3][k]);
                            if v < 0.0 {
                                target[k] / 2.0
                            } else if v > 1.0 {
                                (target[k] + 1.0) / 2.0
                            } else {
                                v
                            }
                        } else {
                            target[k]
                        }
                    })
                    .collect()
            })
            .collect();
        self.trials.clone()
    }

    fn tell(&mut self, fitness: &[Fitness]) {
        if self.population.is_empty() {
            self.population = self.trials.clone();
            self.fitness = fitness.to_vec();
            return;
        }
        for (i, f) in fitness.iter().enumerate() {
            if f.compare(&self.fitness[i]).is_le() {
                self.population[i] = self.trials[i].clone();
                self.fitness[i] = f.clone();
            }
        }
    }
}
