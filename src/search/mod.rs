//! Design search (docs/model.md §7, the paper's §IV): ask/tell optimisers that
//! propose a whole generation at once — one evaluator call, one GPU
//! dispatch — over a design space whose equality constraint holds by
//! construction, with constraints handled by feasibility rules.

pub mod benchmarks;
pub mod cmaes;
pub mod de;
pub mod hypervolume;
pub mod nsga2;
pub mod pattern;
pub mod run;
pub mod study;

use std::cmp::Ordering;

/// How good one evaluated point is: objectives to minimise, and the total
/// constraint violation (0 for a feasible point, +∞ for a diverged one).
#[derive(Clone, Debug, PartialEq)]
pub struct Fitness {
    pub objectives: Vec<f64>,
    pub violation: f64,
}

impl Fitness {
    pub fn feasible(&self) -> bool {
        self.violation == 0.0
    }

    /// Deb's feasibility rules on the first objective: a feasible point
    /// beats an infeasible one; of two infeasible ones the smaller violation
    /// wins; of two feasible ones the better objective.
    pub fn compare(&self, other: &Fitness) -> Ordering {
        match (self.feasible(), other.feasible()) {
            (true, false) => Ordering::Less,
            (false, true) => Ordering::Greater,
            (false, false) => self.violation.total_cmp(&other.violation),
            (true, true) => self.objectives[0].total_cmp(&other.objectives[0]),
        }
    }

    /// Constrained Pareto dominance (Deb et al. 2002): feasibility first,
    /// then the smaller violation, then ordinary dominance.
    pub fn dominates(&self, other: &Fitness) -> bool {
        match (self.feasible(), other.feasible()) {
            (true, false) => true,
            (false, true) => false,
            (false, false) => self.violation < other.violation,
            (true, true) => {
                let mut strictly = false;
                for (a, b) in self.objectives.iter().zip(&other.objectives) {
                    if a > b {
                        return false;
                    }
                    strictly |= a < b;
                }
                strictly
            }
        }
    }
}

/// A population-based optimiser over the unit cube `[0, 1]^d`, driven from
/// outside: `ask` proposes a generation, `tell` reports its fitness in the
/// same order. The loop, budgets and outputs live in [`run`].
pub trait Optimizer {
    fn name(&self) -> &'static str;
    /// The next generation's points (each coordinate in [0, 1]).
    fn ask(&mut self) -> Vec<Vec<f64>>;
    /// The fitness of the points of the last `ask`, in order.
    fn tell(&mut self, fitness: &[Fitness]);
    /// Whether the optimiser has converged and asks nothing more.
    fn converged(&self) -> bool {
        false
    }
}

/// Index of the best point by the feasibility rules.
pub fn best_index(fitness: &[Fitness]) -> Option<usize> {
    (0..fitness.len()).min_by(|&a, &b| fitness[a].compare(&fitness[b]))
}

/// Clamps every coordinate into [0, 1].
pub fn clamp_unit(x: &[f64]) -> Vec<f64> {
    x.iter().map(|v| v.clamp(0.0, 1.0)).collect()
}
