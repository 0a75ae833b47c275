//! CMA-ES with box handling and IPOP restarts.
//!
//! The (μ/μ_w, λ) covariance matrix adaptation evolution strategy of Hansen
//! and Ostermeier, with the default parameters of Hansen's tutorial. Points
//! outside the unit cube are evaluated at their projection onto it and
//! ranked with a penalty on the projection distance (Hansen's box
//! handling); when a run stalls it restarts with twice the population (IPOP).
//!
//! References:
//! - N. Hansen, "The CMA evolution strategy: a tutorial", arXiv:1604.00772, 2016.
//! - A. Auger, N. Hansen, "A restart CMA evolution strategy with increasing
//!   population size", IEEE CEC 2005. doi:10.1109/CEC.2005.1554902

use nalgebra::{DMatrix, DVector};

use super::{clamp_unit, Fitness, Optimizer};
use crate::rng::Rng;

/// CMA-ES over the unit cube.
pub struct CmaEs {
    n: usize,
    rng: Rng,
    base_lambda: usize,
    restarts: u32,
    /// Restart limit (IPOP); further stalls end the search.
    pub max_restarts: u32,
    sigma0: f64,
    state: State,
    asked: Vec<DVector<f64>>,
    /// Best fitness seen, for stall detection.
    best_history: Vec<f64>,
    done: bool,
}

struct State {
    lambda: usize,
    weights: Vec<f64>,
    mu_eff: f64,
    c_sigma: f64,
    d_sigma: f64,
    c_c: f64,
    c1: f64,
    c_mu: f64,
    chi_n: f64,
    mean: DVector<f64>,
    sigma: f64,
    cov: DMatrix<f64>,
    b: DMatrix<f64>,
    d: DVector<f64>,
    p_sigma: DVector<f64>,
    p_c: DVector<f64>,
    generation: u32,
}

impl State {
    fn new(n: usize, lambda: usize, mean: DVector<f64>, sigma: f64) -> Self {
        let nf = n as f64;
        let mu = lambda / 2;
        let raw: Vec<f64> = (0..mu)
            .map(|i| (mu as f64 + 0.5).ln() - ((i + 1) as f64).ln())
            .collect();
        let sum: f64 = raw.iter().sum();
        let weights: Vec<f64> = raw.iter().map(|w| w / sum).collect();
        let mu_eff = 1.0 / weights.iter().map(|w| w * w).sum::<f64>();
        let c_sigma = (mu_eff + 2.0) / (nf + mu_eff + 5.0);
        let d_sigma = 1.0 + 2.0 * (((mu_eff - 1.0) / (nf + 1.0)).sqrt() - 1.0).max(0.0) + c_sigma;
        let c_c = (4.0 + mu_eff / nf) / (nf + 4.0 + 2.0 * mu_eff / nf);
        let c1 = 2.0 / ((nf + 1.3).powi(2) + mu_eff);
        let c_mu =
            (1.0 - c1).min(2.0 * (mu_eff - 2.0 + 1.0 / mu_eff) / ((nf + 2.0).powi(2) + mu_eff));
        Self {
            lambda,
            weights,
            mu_eff,
            c_sigma,
            d_sigma,
            c_c,
            c1,
            c_mu,
            chi_n: nf.sqrt() * (1.0 - 1.0 / (4.0 * nf) + 1.0 / (21.0 * nf * nf)),
            mean,
            sigma,
            cov: DMatrix::identity(n, n),
            b: DMatrix::identity(n, n),
            d: DVector::from_element(n, 1.0),
            p_sigma: DVector::zeros(n),
            p_c: DVector::zeros(n),
            generation: 0,
        }
    }
}

impl CmaEs {
    /// CMA-ES in `n` dimensions starting at `start` (unit cube) with step
    /// `sigma0`; `lambda` None takes the default `4 + ⌊3 ln n⌋`.
    pub fn new(n: usize, start: &[f64], sigma0: f64, lambda: Option<usize>, seed: u64) -> Self {
        let base_lambda = lambda
            .unwrap_or(4 + (3.0 * (n as f64).ln()).floor() as usize)
            .max(4);
        Self {
            n,
            rng: Rng::new(seed),
            base_lambda,
            restarts: 0,
            max_restarts: 9,
            sigma0,
            state: State::new(n, base_lambda, DVector::from_column_slice(start), sigma0),
            asked: Vec::new(),
            best_history: Vec::new(),
            done: false,
        }
    }

    fn restart(&mut self) {
        if self.restarts >= self.max_restarts {
            self.done = true;
            return;
        }
        self.restarts += 1;
        let lambda = self.base_lambda << self.restarts;
        let mean = DVector::from_fn(self.n, |_, _| self.rng.uniform());
        self.state = State::new(self.n, lambda, mean, self.sigma0);
        self.best_history.clear();
    }

    fn stalled(&self) -> bool {
        let s = &self.state;
        let n = self.n as f64;
        let tol_x = s.sigma * s.d.max() < 1e-10;
        let condition = s.d.max() / s.d.min().max(1e-300) > 1e7;
        let window = 10 + (30.0 * n / s.lambda as f64).ceil() as usize;
        let flat = self.best_history.len() > window && {
            let recent = &self.best_history[self.best_history.len() - window..];
            let (lo, hi) = recent
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                    (a.min(v), b.max(v))
                });
            hi - lo <= 1e-12 * lo.abs().max(1e-12)
        };
        tol_x || condition || flat || !s.sigma.is_finite()
    }
}

impl Optimizer for CmaEs {
    fn name(&self) -> &'static str {
        "cmaes"
    }

    fn ask(&mut self) -> Vec<Vec<f64>> {
        let s = &self.state;
        let bd = &s.b * DMatrix::from_diagonal(&s.d);
        self.asked = (0..s.lambda)
            .map(|_| {
                let z = DVector::from_fn(self.n, |_, _| self.rng.normal());
                &s.mean + s.sigma * (&bd * z)
            })
            .collect();
        self.asked
            .iter()
            .map(|x| clamp_unit(x.as_slice()))
            .collect()
    }

    fn tell(&mut self, fitness: &[Fitness]) {
        let n = self.n;
        let lambda = self.state.lambda;
        // Rank by the feasibility rules on the projected points, with a
        // penalty on the distance to the cube for feasible ones.
        let mut scale: Vec<f64> = fitness
            .iter()
            .filter(|f| f.feasible())
            .map(|f| f.objectives[0].abs())
            .collect();
        scale.sort_by(f64::total_cmp);
        let scale = scale.get(scale.len() / 2).copied().unwrap_or(1.0) + 1e-12;
        let keyed: Vec<Fitness> = fitness
            .iter()
            .zip(&self.asked)
            .map(|(f, x)| {
                let dist2: f64 = x.iter().map(|v| (v - v.clamp(0.0, 1.0)).powi(2)).sum();
                let mut k = f.clone();
                if k.feasible() {
                    k.objectives[0] += 1e2 * scale * dist2;
                } else {
                    k.violation += dist2;
                }
                k
            })
            .collect();
        let mut order: Vec<usize> = (0..lambda).collect();
        order.sort_by(|&a, &b| keyed[a].compare(&keyed[b]));
        let best = &fitness[order[0]];
        self.best_history.push(if best.feasible() {
            best.objectives[0]
        } else {
            f64::MAX / 2.0 + best.violation
        });

        let s = &mut self.state;
        s.generation += 1;
        let old_mean = s.mean.clone();
        let ys: Vec<DVector<f64>> = order[..s.weights.len()]
            .iter()
            .map(|&i| (&self.asked[i] - &old_mean) / s.sigma)
            .collect();
        let y_w = ys
            .iter()
            .zip(&s.weights)
            .fold(DVector::zeros(n), |acc, (y, w)| acc + y * *w);
        s.mean = &old_mean + s.sigma * &y_w;
        // C^{-1/2} = B D^{-1} Bᵀ.
        let inv_sqrt = &s.b * DMatrix::from_diagonal(&s.d.map(|v| 1.0 / v)) * s.b.transpose();
        s.p_sigma = (1.0 - s.c_sigma) * &s.p_sigma
            + (s.c_sigma * (2.0 - s.c_sigma) * s.mu_eff).sqrt() * (&inv_sqrt * &y_w);
        let ps_norm = s.p_sigma.norm();
        let h_sigma = ps_norm / (1.0 - (1.0 - s.c_sigma).powi(2 * s.generation as i32)).sqrt()
            < (1.4 + 2.0 / (n as f64 + 1.0)) * s.chi_n;
        let h = if h_sigma { 1.0 } else { 0.0 };
        s.p_c = (1.0 - s.c_c) * &s.p_c + h * (s.c_c * (2.0 - s.c_c) * s.mu_eff).sqrt() * &y_w;
        let rank_mu = ys
            .iter()
            .zip(&s.weights)
            .fold(DMatrix::zeros(n, n), |acc, (y, w)| {
                acc + *w * (y * y.transpose())
            });
        s.cov = (1.0 - s.c1 - s.c_mu) * &s.cov
            + s.c1 * (&s.p_c * s.p_c.transpose() + (1.0 - h) * s.c_c * (2.0 - s.c_c) * &s.cov)
            + s.c_mu * rank_mu;
        s.sigma *= ((s.c_sigma / s.d_sigma) * (ps_norm / s.chi_n - 1.0)).exp();
        s.sigma = s.sigma.min(1.0);
        let sym = (&s.cov + s.cov.transpose()) * 0.5;
        let eig = sym.clone().symmetric_eigen();
        s.b = eig.eigenvectors;
        s.d = eig.eigenvalues.map(|v| v.max(1e-300).sqrt());
        s.cov = sym;
        if self.stalled() {
            self.restart();
        }
    }

    fn converged(&self) -> bool {
        self.done
    }
}
