//! NSGA-II: elitist non-dominated sorting with crowding distance, under
//! constrained domination, with simulated binary crossover and polynomial
//! mutation.
//!
//! Reference: K. Deb, A. Pratap, S. Agarwal, T. Meyarivan, "A fast and
//! elitist multiobjective genetic algorithm: NSGA-II", IEEE TEVC 6(2), 2002.
//! doi:10.1109/4235.996017

use super::{Fitness, Optimizer};
use crate::rng::Rng;

pub struct Nsga2 {
    n: usize,
    size: usize,
    rng: Rng,
    /// Distribution index of SBX crossover (default 15) and of polynomial
    /// mutation (default 20).
    pub eta_c: f64,
    pub eta_m: f64,
    population: Vec<Vec<f64>>,
    fitness: Vec<Fitness>,
    rank: Vec<usize>,
    crowding: Vec<f64>,
    offspring: Vec<Vec<f64>>,
}

/// Fronts of constrained non-dominated sorting: indices, best front first.
pub fn non_dominated_fronts(f: &[Fitness]) -> Vec<Vec<usize>> {
    let n = f.len();
    let mut dominated_by: Vec<Vec<usize>> = vec![Vec::new(); n];
    let mut count = vec![0usize; n];
    for i in 0..n {
        for j in 0..n {
            if i != j && f[i].dominates(&f[j]) {
                dominated_by[i].push(j);
            } else if i != j && f[j].dominates(&f[i]) {
                count[i] += 1;
            }
        }
    }
    let mut fronts = Vec::new();
    let mut current: Vec<usize> = (0..n).filter(|&i| count[i] == 0).collect();
    while !current.is_empty() {
        let mut next = Vec::new();
        for &i in &current {
            for &j in &dominated_by[i] {
                count[j] -= 1;
                if count[j] == 0 {
                    next.push(j);
                }
            }
        }
        fronts.push(current);
        current = next;
    }
    fronts
}

/// Crowding distance of each member of one front.
fn crowding(front: &[usize], f: &[Fitness]) -> Vec<f64> {
    let m = f[front[0]].objectives.len();
    let mut d = vec![0.0; front.len()];
    for k in 0..m {
        let mut order: Vec<usize> = (0..front.len()).collect();
        order.sort_by(|&a, &b| f[front[a]].objectives[k].total_cmp(&f[front[b]].objectives[k]));
        let lo = f[front[order[0]]].objectives[k];
        let hi = f[front[*order.last().unwrap()]].objectives[k];
        d[order[0]] = f64::INFINITY;
        d[*order.last().unwrap()] = f64::INFINITY;
        if hi > lo && hi.is_finite() && lo.is_finite() {
            for w in 1..order.len().saturating_sub(1) {
                d[order[w]] += (f[front[order[w + 1]]].objectives[k]
                    - f[front[order[w - 1]]].objectives[k])
                    / (hi - lo);
            }
        }
    }
    d
}

impl Nsga2 {
    /// A population of `size` (rounded up to even, ≥ 4) in `n` dimensions.
    pub fn new(n: usize, size: usize, seed: u64) -> Self {
        let size = size.max(4).div_ceil(2) * 2;
        let mut rng = Rng::new(seed);
        let offspring = (0..size)
            .map(|_| (0..n).map(|_| rng.uniform()).collect())
            .collect();
        Self {
            n,
            size,
            rng,
            eta_c: 15.0,
            eta_m: 20.0,
            population: Vec::new(),
            fitness: Vec::new(),
            rank: Vec::new(),
            crowding: Vec::new(),
            offspring,
        }
    }

    /// The current population with its fitness.
    pub fn population(&self) -> impl Iterator<Item = (&Vec<f64>, &Fitness)> {
        self.population.iter().zip(&self.fitness)
    }

    fn tournament(&mut self) -> usize {
        let (a, b) = (self.rng.below(self.size), self.rng.below(self.size));
        let better = |x: usize, y: usize| {
            self.rank[x] < self.rank[y]
                || (self.rank[x] == self.rank[y] && self.crowding[x] > self.crowding[y])
        };
        if better(b, a) {
            b
        } else {
            a
        }
    }

    /// Bounded SBX on [0, 1] (Deb's NSGA-II code): the children's spread
    /// shrinks near a bound, so optima on the boundary are reached.
    fn sbx(&mut self, p1: &[f64], p2: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let (mut c1, mut c2) = (p1.to_vec(), p2.to_vec());
        if self.rng.uniform() > 0.9 {
            return (c1, c2);
        }
        let e = self.eta_c + 1.0;
        for k in 0..self.n {
            if self.rng.uniform() > 0.5 || (p1[k] - p2[k]).abs() < 1e-14 {
                continue;
            }
            let (y1, y2) = (p1[k].min(p2[k]), p1[k].max(p2[k]));
            let u = self.rng.uniform();
            let spread = |beta: f64| {
                let alpha = 2.0 - beta.powf(-e);
                if u <= 1.0 / alpha {
                    (u * alpha).powf(1.0 / e)
                } else {
                    (1.0 / (2.0 - u * alpha)).powf(1.0 / e)
                }
            };
            let b1 = spread(1.0 + 2.0 * y1 / (y2 - y1));
            let b2 = spread(1.0 + 2.0 * (1.0 - y2) / (y2 - y1));
            let a = (0.5 * ((y1 + y2) - b1 * (y2 - y1))).clamp(0.0, 1.0);
            let b = (0.5 * ((y1 + y2) + b2 * (y2 - y1))).clamp(0.0, 1.0);
            if self.rng.uniform() < 0.5 {
                (c1[k], c2[k]) = (a, b);
            } else {
                (c1[k], c2[k]) = (b, a);
            }
        }
        (c1, c2)
    }

    /// Bounded polynomial mutation on [0, 1], each variable with
    /// probability 1/d.
    fn mutate(&mut self, x: &mut [f64]) {
        let pm = 1.0 / self.n as f64;
        let e = self.eta_m + 1.0;
        for v in x.iter_mut() {
            if self.rng.uniform() < pm {
                let u = self.rng.uniform();
                let delta = if u <= 0.5 {
                    (2.0 * u + (1.0 - 2.0 * u) * (1.0 - *v).powf(e)).powf(1.0 / e) - 1.0
                } else {
                    1.0 - (2.0 * (1.0 - u) + 2.0 * (u - 0.5) * (*v).powf(e)).powf(1.0 / e)
                };
                *v = (*v + delta).clamp(0.0, 1.0);
            }
        }
    }
}

impl Optimizer for Nsga2 {
    fn name(&self) -> &'static str {
        "nsga2"
    }

    fn ask(&mut self) -> Vec<Vec<f64>> {
        if !self.population.is_empty() {
            let mut kids = Vec::with_capacity(self.size);
            while kids.len() < self.size {
                let (a, b) = (self.tournament(), self.tournament());
                let (p1, p2) = (self.population[a].clone(), self.population[b].clone());
                let (mut c1, mut c2) = self.sbx(&p1, &p2);
                self.mutate(&mut c1);
                self.mutate(&mut c2);
                kids.push(c1);
                kids.push(c2);
            }
            self.offspring = kids;
        }
        self.offspring.clone()
    }

    fn tell(&mut self, fitness: &[Fitness]) {
        let mut all_x = std::mem::take(&mut self.population);
        let mut all_f = std::mem::take(&mut self.fitness);
        all_x.extend(self.offspring.iter().cloned());
        all_f.extend(fitness.iter().cloned());
        let mut chosen = Vec::with_capacity(self.size);
        let mut rank = Vec::new();
        let mut crowd = Vec::new();
        for (r, front) in non_dominated_fronts(&all_f).into_iter().enumerate() {
            let d = crowding(&front, &all_f);
            let mut members: Vec<(usize, f64)> = front.into_iter().zip(d).collect();
            if chosen.len() + members.len() > self.size {
                members.sort_by(|a, b| b.1.total_cmp(&a.1));
                members.truncate(self.size - chosen.len());
            }
            for (i, d) in members {
                chosen.push(i);
                rank.push(r);
                crowd.push(d);
            }
            if chosen.len() == self.size {
                break;
            }
        }
        self.population = chosen.iter().map(|&i| all_x[i].clone()).collect();
        self.fitness = chosen.iter().map(|&i| all_f[i].clone()).collect();
        self.rank = rank;
        self.crowding = crowd;
    }
}
