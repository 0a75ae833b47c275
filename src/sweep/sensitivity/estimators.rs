//! The estimators of global sensitivity, on one metric's values in the
//! samplers' block order: Sobol indices from a Saltelli design (Saltelli
//! 2010's first order, Jansen's total order, Saltelli 2002's second order,
//! as SALib computes them) and Morris' elementary effects, each with a
//! bootstrap over base rows or trajectories. Pure functions of their
//! input and a seed, so a resumed or merged sweep gives the same bytes.

use crate::rng::Rng;

/// z of a two-sided 95% normal interval: a bootstrap's ±conf is z times
/// the resampled estimates' standard deviation (SALib's convention).
pub const Z95: f64 = 1.959_963_984_540_054;

/// A matrix by `[j][k]`.
pub type Matrix = Vec<Vec<f64>>;

/// First-, total- and (optionally) second-order Sobol indices with the
/// half widths of their 95% bootstrap intervals.
#[derive(Clone, Debug, PartialEq)]
pub struct Sobol {
    pub s1: Vec<f64>,
    pub s1_conf: Vec<f64>,
    pub st: Vec<f64>,
    pub st_conf: Vec<f64>,
    /// `s2[j][k]` for j < k (NaN elsewhere), with its half width.
    pub s2: Option<(Matrix, Matrix)>,
}

/// One base row's values: f(A), f(AB_j), f(BA_j) (second order), f(B).
struct Row<'a> {
    y: &'a [f64],
    d: usize,
}

impl Row<'_> {
    fn a(&self) -> f64 {
        self.y[0]
    }
    fn b(&self) -> f64 {
        self.y[self.y.len() - 1]
    }
    fn ab(&self, j: usize) -> f64 {
        self.y[1 + j]
    }
    fn ba(&self, j: usize) -> f64 {
        self.y[1 + self.d + j]
    }
}

/// The point estimates on the rows `pick` (indices into `rows`, repeats
/// allowed: a bootstrap resample).
fn estimate(rows: &[Row], pick: &[usize], d: usize, second: bool) -> Sobol {
    let n = pick.len() as f64;
    // The variance of the A and B values together (population variance).
    let mean = pick.iter().map(|&r| rows[r].a() + rows[r].b()).sum::<f64>() / (2.0 * n);
    let var = pick
        .iter()
        .map(|&r| (rows[r].a() - mean).powi(2) + (rows[r].b() - mean).powi(2))
        .sum::<f64>()
        / (2.0 * n);
    let mut s1 = vec![0.0; d];
    let mut st = vec![0.0; d];
    for &r in pick {
        let row = &rows[r];
        for j in 0..d {
            s1[j] += row.b() * (row.ab(j) - row.a());
            st[j] += (row.a() - row.ab(j)).powi(2);
        }
    }
    for j in 0..d {
        s1[j] /= n * var;
        st[j] /= 2.0 * n * var;
    }
    let s2 = second.then(|| {
        let mut m = vec![vec![f64::NAN; d]; d];
        for j in 0..d {
            for k in j + 1..d {
                let v = pick
                    .iter()
                    .map(|&r| rows[r].ba(j) * rows[r].ab(k) - rows[r].a() * rows[r].b())
                    .sum::<f64>()
                    / (n * var);
                m[j][k] = v - s1[j] - s1[k];
            }
        }
        (m, Vec::new())
    });
    Sobol {
        s1_conf: vec![f64::NAN; d],
        st_conf: vec![f64::NAN; d],
        s1,
        st,
        s2,
    }
}

/// Sobol indices of `y`: `y.len() / block` base rows of `block` values in
/// the Saltelli sampler's order (block = d + 2, or 2d + 2 with second
/// order). The values are centred and scaled by their mean and standard
/// deviation first (as SALib does: the estimators are then less noisy).
/// `resamples` bootstrap resamples of the rows, drawn from `seed`, give the
/// ±conf half widths. `None` when the values do not vary (no index exists).
pub fn sobol(y: &[f64], d: usize, second: bool, resamples: usize, seed: u64) -> Option<Sobol> {
    let block = if second { 2 * d + 2 } else { d + 2 };
    assert!(d >= 1 && y.len().is_multiple_of(block), "whole base rows");
    let count = y.len() / block;
    if count < 2 {
        return None;
    }
    let mean = y.iter().sum::<f64>() / y.len() as f64;
    let sd = (y.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / y.len() as f64).sqrt();
    if !(sd > 0.0) || !sd.is_finite() {
        return None;
    }
    let z: Vec<f64> = y.iter().map(|v| (v - mean) / sd).collect();
    let rows: Vec<Row> = z.chunks(block).map(|y| Row { y, d }).collect();
    let all: Vec<usize> = (0..count).collect();
    let mut out = estimate(&rows, &all, d, second);
    if resamples >= 2 {
        let mut rng = Rng::new(seed);
        let mut pick = vec![0; count];
        let mut s1s = vec![Vec::with_capacity(resamples); d];
        let mut sts = vec![Vec::with_capacity(resamples); d];
        let mut s2s = vec![vec![Vec::new(); d]; d];
        for _ in 0..resamples {
            for p in pick.iter_mut() {
                *p = ((rng.uniform() * count as f64) as usize).min(count - 1);
            }
            let e = estimate(&rows, &pick, d, second);
            for j in 0..d {
                s1s[j].push(e.s1[j]);
                sts[j].push(e.st[j]);
            }
            if let Some((m, _)) = &e.s2 {
                for j in 0..d {
                    for k in j + 1..d {
                        s2s[j][k].push(m[j][k]);
                    }
                }
            }
        }
        out.s1_conf = s1s.iter().map(|v| Z95 * sd_sample(v)).collect();
        out.st_conf = sts.iter().map(|v| Z95 * sd_sample(v)).collect();
        if let Some((_, conf)) = &mut out.s2 {
            *conf = (0..d)
                .map(|j| {
                    (0..d)
                        .map(|k| {
                            if k > j {
                                Z95 * sd_sample(&s2s[j][k])
                            } else {
                                f64::NAN
                            }
                        })
                        .collect()
                })
                .collect();
        }
    } else if let Some((_, conf)) = &mut out.s2 {
        *conf = vec![vec![f64::NAN; d]; d];
    }
    Some(out)
}

/// Morris' measures per variable, in the metric's unit per variable's
/// whole range: μ (mean effect), μ* (mean absolute effect, Campolongo
/// 2007) with its 95% bootstrap half width, σ (spread: interactions or
/// non-linearity).
#[derive(Clone, Debug, PartialEq)]
pub struct Morris {
    pub mu: Vec<f64>,
    pub mu_star: Vec<f64>,
    pub mu_star_conf: Vec<f64>,
    pub sigma: Vec<f64>,
}

/// One trajectory: its values at its d + 1 points, and for each variable
/// the step at which it moved and by how much in the unit cube (±Δ).
pub struct Trajectory<'a> {
    pub y: &'a [f64],
    pub moved_at: Vec<usize>,
    pub delta: Vec<f64>,
}

/// The elementary effect of variable j on a trajectory.
fn effect(t: &Trajectory, j: usize) -> f64 {
    let k = t.moved_at[j];
    (t.y[k + 1] - t.y[k]) / t.delta[j]
}

/// Morris' measures over `paths` (at least 2), bootstrap from `seed`.
pub fn morris(paths: &[Trajectory], d: usize, resamples: usize, seed: u64) -> Option<Morris> {
    let r = paths.len();
    if r < 2 {
        return None;
    }
    let ee: Vec<Vec<f64>> = (0..d)
        .map(|j| paths.iter().map(|t| effect(t, j)).collect())
        .collect();
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let mu: Vec<f64> = ee.iter().map(|e| mean(e)).collect();
    let abs: Vec<Vec<f64>> = ee
        .iter()
        .map(|e| e.iter().map(|x| x.abs()).collect())
        .collect();
    let mu_star: Vec<f64> = abs.iter().map(|e| mean(e)).collect();
    let sigma: Vec<f64> = ee.iter().map(|e| sd_sample(e)).collect();
    let mut mu_star_conf = vec![f64::NAN; d];
    if resamples >= 2 {
        let mut rng = Rng::new(seed);
        let mut means = vec![Vec::with_capacity(resamples); d];
        let mut pick = vec![0; r];
        for _ in 0..resamples {
            for p in pick.iter_mut() {
                *p = ((rng.uniform() * r as f64) as usize).min(r - 1);
            }
            for j in 0..d {
                means[j].push(pick.iter().map(|&i| abs[j][i]).sum::<f64>() / r as f64);
            }
        }
        mu_star_conf = means.iter().map(|m| Z95 * sd_sample(m)).collect();
    }
    Some(Morris {
        mu,
        mu_star,
        mu_star_conf,
        sigma,
    })
}

/// The sample standard deviation (n − 1).
fn sd_sample(v: &[f64]) -> f64 {
    let n = v.len() as f64;
    if v.len() < 2 {
        return f64::NAN;
    }
    let m = v.iter().sum::<f64>() / n;
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
}
