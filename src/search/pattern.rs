//! Generalised pattern search (compass search): the derivative-free local
//! polish, the counterpart of MATLAB's `patternsearch`.
//!
//! Each generation polls the 2d points `x ± Δ e_k` around the incumbent
//! (all at once: one evaluator call). If the best poll point beats the
//! incumbent by the feasibility rules it becomes the incumbent and Δ doubles;
//! otherwise Δ halves. It stops when Δ falls below its tolerance.
//!
//! Reference: T. G. Kolda, R. M. Lewis, V. Torczon, "Optimization by direct
//! search: new perspectives on some classical and modern methods", SIAM
//! Review 45(3), 2003. doi:10.1137/S003614450242889

use super::{Fitness, Optimizer};

pub struct PatternSearch {
    incumbent: Vec<f64>,
    fitness: Fitness,
    /// Mesh size Δ in the unit cube.
    pub step: f64,
    /// Δ below which the search has converged (default 1e-4).
    pub tolerance: f64,
    polled: Vec<Vec<f64>>,
}

impl PatternSearch {
    /// Starts at a point already evaluated, with mesh size `step`.
    pub fn new(start: &[f64], fitness: Fitness, step: f64) -> Self {
        Self {
            incumbent: start.to_vec(),
            fitness,
            step,
            tolerance: 1e-4,
            polled: Vec::new(),
        }
    }
}

impl Optimizer for PatternSearch {
    fn name(&self) -> &'static str {
        "pattern"
    }

    fn ask(&mut self) -> Vec<Vec<f64>> {
        let mut polls = Vec::new();
        for k in 0..self.incumbent.len() {
            for sign in [1.0, -1.0] {
                let mut x = self.incumbent.clone();
                x[k] = (x[k] + sign * self.step).clamp(0.0, 1.0);
                // A poll clamped onto the incumbent or onto another poll adds nothing.
                if x != self.incumbent && !polls.contains(&x) {
                    polls.push(x);
                }
            }
        }
        self.polled = polls.clone();
        polls
    }

    fn tell(&mut self, fitness: &[Fitness]) {
        let best = (0..fitness.len()).min_by(|&a, &b| fitness[a].compare(&fitness[b]));
        match best {
            Some(i) if fitness[i].compare(&self.fitness).is_lt() => {
                self.incumbent = self.polled[i].clone();
                self.fitness = fitness[i].clone();
                self.step = (2.0 * self.step).min(0.5);
            }
            _ => self.step /= 2.0,
        }
    }

    fn converged(&self) -> bool {
        self.step < self.tolerance
    }
}
