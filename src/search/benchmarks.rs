//! Standard test problems with known optima, on the unit cube, for testing
//! the optimisers: sphere, Rosenbrock, Rastrigin (single objective) and
//! ZDT1–3 (two objectives).
//!
//! References: E. Zitzler, K. Deb, L. Thiele, "Comparison of multiobjective
//! evolutionary algorithms: empirical results", Evol. Comput. 8(2), 2000.
//! doi:10.1162/106365600568202

use std::f64::consts::PI;

/// Maps u ∈ [0,1] to [lo, hi].
fn scale(u: f64, lo: f64, hi: f64) -> f64 {
    lo + u * (hi - lo)
}

/// Sphere on [−5, 5]^d shifted so the optimum 0 is at x = 1.2 (off-centre).
pub fn sphere(u: &[f64]) -> f64 {
    u.iter().map(|&v| (scale(v, -5.0, 5.0) - 1.2).powi(2)).sum()
}

/// Rosenbrock on [−2, 2]^d; optimum 0 at x = 1.
pub fn rosenbrock(u: &[f64]) -> f64 {
    let x: Vec<f64> = u.iter().map(|&v| scale(v, -2.0, 2.0)).collect();
    x.windows(2)
        .map(|w| 100.0 * (w[1] - w[0] * w[0]).powi(2) + (1.0 - w[0]).powi(2))
        .sum()
}

/// Rastrigin on [−5.12, 5.12]^d; optimum 0 at x = 0, with ~10^d local minima.
pub fn rastrigin(u: &[f64]) -> f64 {
    u.iter()
        .map(|&v| {
            let x = scale(v, -5.12, 5.12);
            x * x - 10.0 * (2.0 * PI * x).cos() + 10.0
        })
        .sum::<f64>()
        + 0.0
}

fn zdt_g(x: &[f64]) -> f64 {
    1.0 + 9.0 * x[1..].iter().sum::<f64>() / (x.len() - 1) as f64
}

/// ZDT1: convex front f2 = 1 − √f1.
pub fn zdt1(x: &[f64]) -> [f64; 2] {
    let g = zdt_g(x);
    [x[0], g * (1.0 - (x[0] / g).sqrt())]
}

/// ZDT2: concave front f2 = 1 − f1².
pub fn zdt2(x: &[f64]) -> [f64; 2] {
    let g = zdt_g(x);
    [x[0], g * (1.0 - (x[0] / g).powi(2))]
}

/// ZDT3: disconnected front.
pub fn zdt3(x: &[f64]) -> [f64; 2] {
    let g = zdt_g(x);
    let h = 1.0 - (x[0] / g).sqrt() - x[0] / g * (10.0 * PI * x[0]).sin();
    [x[0], g * h]
}

/// A dense sample of the true Pareto front of ZDT `k` (g = 1).
pub fn zdt_front(k: u8, points: usize) -> Vec<[f64; 2]> {
    let mut front: Vec<[f64; 2]> = (0..points)
        .map(|i| {
            let f1 = i as f64 / (points - 1) as f64;
            let mut x = vec![0.0; 2];
            x[0] = f1;
            match k {
                1 => zdt1(&x),
                2 => zdt2(&x),
                _ => zdt3(&x),
            }
        })
        .collect();
    if k == 3 {
        // Only the non-dominated pieces of ZDT3's curve form its front.
        let all = front.clone();
        front.retain(|p| {
            !all.iter()
                .any(|q| q[0] <= p[0] && q[1] <= p[1] && (q[0] < p[0] || q[1] < p[1]))
        });
    }
    front
}
