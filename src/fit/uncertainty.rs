//! How sure a fit is. Three intervals per variable (`fit.uncertainty`):
//! the linearised sandwich standard error, a profile-likelihood interval
//! (the variable stepped out from the fit with the others re-optimised,
//! until the misfit has risen by the 2σ level), and a parametric bootstrap
//! (refits to the fitted simulation with fresh noise of the fitted size;
//! basic intervals).
//! The misfit of a snake's record has curved ridges and kinks, where the
//! linearised σ can be far too small; the profile walks through both
//! (docs/fitting.md §4–5). A slice across each variable's bounds, the others
//! held, says whether the data see it at all.

use nalgebra::DMatrix;
use rayon::prelude::*;

use super::{polish, FitStudy, Misfit, Trace};
use crate::rng::Rng;

/// Which interval a fit reports as its own (`fit.uncertainty`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// Profile likelihood (the default: the one that covers, §6).
    Profile,
    /// Parametric bootstrap, `fit.bootstrap` refits.
    Bootstrap,
    /// The sandwich σ: value ± σ and ± 2σ.
    Linear,
}

impl Method {
    pub const NAMES: [&'static str; 3] = ["profile", "bootstrap", "linear"];
    const ALL: [Method; 3] = [Method::Profile, Method::Bootstrap, Method::Linear];

    pub fn name(self) -> &'static str {
        Self::NAMES[self as usize]
    }

    pub fn parse(name: &str) -> Option<Self> {
        Self::NAMES
            .iter()
            .position(|n| *n == name)
            .map(|i| Self::ALL[i])
    }
}

/// A variable's intervals (file units): about 68% (`one`, "±1σ") and 95%
/// (`two`, "±2σ"). `open` marks an end that met the variable's bound
/// before the misfit rose to its level: the data do not close it there.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interval {
    pub one: [f64; 2],
    pub two: [f64; 2],
    pub open: [bool; 2],
}

impl Interval {
    /// Whether `x` lies in the 95% interval.
    pub fn covers(&self, x: f64) -> bool {
        self.two[0] <= x && x <= self.two[1]
    }
}

/// Most Levenberg–Marquardt iterations of one re-optimisation of a profile
/// (each starts from its neighbour's optimum, a few steps away).
const PROFILE_ITERATIONS: usize = 10;

/// A profile walk's offsets from the fit, in units of its first step: fine
/// near the fit, then growing, so that a narrow dimple of the misfit around
/// the fit (docs/fitting.md §7) is walked out of in a few points.
const OFFSETS: [f64; 18] = [
    0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.5, 8.0, 10.0, 13.0, 16.0, 20.0, 26.0, 33.0, 42.0,
    54.0,
];

/// A profile point this far below the fit (Δχ²) means the fit missed a
/// lower minimum; closer is the polish's own convergence (Δχ² = 0.01) and
/// the misfit's roughness (§7).
const BELOW: f64 = -0.1;

/// What the assessment needs of the fit.
pub struct At<'a> {
    pub study: &'a FitStudy,
    /// The fit, unit coordinates.
    pub u: &'a [f64],
    pub misfit: &'a Misfit,
    /// Per trial, the fitted simulation and time offset.
    pub traces: &'a [Trace],
    pub offsets: &'a [f64],
    /// Residuals minus fitted constants (the variables, the centre of mass
    /// frame's).
    pub dof: f64,
    /// Each residual's noise standard deviation, file units.
    pub noise: &'a [f64],
}

impl At<'_> {
    /// The misfit's squared rise above the fit's, in units of its mean per
    /// residual at the fit (`M²/(n − p)`): Δχ² where the weights are ∝ 1/noise².
    pub fn delta(&self, misfit: f64) -> f64 {
        let f0 = self.misfit.total.powi(2);
        (misfit.powi(2) - f0) / (f0 / self.dof)
    }
}

/// The sandwich standard errors and the plain curvature's, unit coordinates.
pub struct Linear {
    /// √ of the sandwich covariance's diagonal, (JᵀAJ)⁻¹ JᵀAΣAJ (JᵀAJ)⁻¹.
    pub sandwich: Vec<f64>,
    /// √ of `M²/(n − p) · (JᵀAJ)⁻¹`'s diagonal: what the misfit's curvature
    /// alone says. Where the weights are ∝ 1/noise² the two agree; their
    /// ratio calibrates a profile's levels otherwise.
    pub curvature: Vec<f64>,
}

/// The linearised errors at the fit (central differences of step
/// [`polish::STEP`]; the secant over ±1σ was tried and covered worse, §4).
/// None when a simulation fails or the Jacobian is singular. Costs 2d
/// simulations.
pub fn linear(at: &At) -> Option<Linear> {
    let d = at.u.len();
    let j = polish::jacobian(at.study, at.u, &vec![polish::STEP; d])?;
    // j holds √a ∂r/∂u; Σ_w = a σ² on the diagonal.
    let weights = at.study.weights();
    let jtj = j.transpose() * &j;
    let mut meat = DMatrix::zeros(d, d);
    for (row, (a, s)) in weights.iter().zip(at.noise).enumerate() {
        let jr = j.row(row);
        meat += jr.transpose() * jr * (a * s * s);
    }
    let inv = jtj
        .try_inverse()
        .filter(|m| m.iter().all(|v| v.is_finite()))?;
    let cov = &inv * meat * &inv;
    let unit = at.misfit.total.powi(2) / at.dof;
    let root = |v: f64| if v >= 0.0 { v.sqrt() } else { f64::INFINITY };
    Some(Linear {
        sandwich: (0..d).map(|i| root(cov[(i, i)])).collect(),
        curvature: (0..d).map(|i| root(inv[(i, i)] * unit)).collect(),
    })
}

/// One variable's profile: the points walked (file units: value, misfit,
/// Δχ²), the intervals read from it, and the lowest point found below the
/// fit if any (then the fit was not the global minimum along this variable).
pub struct Profile {
    pub points: Vec<(f64, f64, f64)>,
    pub interval: Interval,
    /// Where the profile's level 1 stands in Δχ² (1 with inverse-variance
    /// weights; the sandwich-to-curvature variance ratio otherwise).
    pub level: f64,
    pub below: Option<(f64, f64)>,
    pub simulations: usize,
}

/// Variable `i`'s profile: from the fit, each way, the variable is stepped
/// out (first step its linearised σ, at least 1e-4 and at most 0.05 of its
/// range, growing by `OFFSETS`) with the others re-optimised from their
/// neighbour's optimum, until the rise passes the 2σ level `4·level` or
/// the bound is reached. The ends of the 1σ and 2σ intervals are where √Δ
/// crosses √level and 2√level (linear between the walked points), at the
/// outermost crossing. `level` is the variance ratio of the sandwich to the
/// curvature: with the weights ∝ 1/noise² it is 1 and Δ is the usual Δχ²;
/// with other weights it makes a quadratic misfit's profile interval the
/// sandwich's ±σ and ±2σ (an adjusted profile likelihood).
pub fn profile(at: &At, i: usize, sigma_u: f64, level: f64) -> Profile {
    let v = &at.study.variables[i];
    let h = if sigma_u.is_finite() {
        sigma_u.clamp(1e-4, 0.05)
    } else {
        0.05
    };
    // Per side: the walked points, whether it ended at the bound, simulations.
    type Walk = (Vec<(f64, f64, f64)>, bool, usize);
    let sides: Vec<Walk> = [-1.0, 1.0]
        .par_iter()
        .map(|&dir| {
            let mut u = at.u.to_vec();
            let mut points = Vec::new();
            let mut sims = 0;
            let mut open = true;
            for k in OFFSETS {
                let ui = (at.u[i] + dir * k * h).clamp(0.0, 1.0);
                u[i] = ui;
                let (run, end, n) = polish::polish(at.study, &u, PROFILE_ITERATIONS, Some(i));
                sims += n;
                if run.misfit.is_finite() {
                    u = end;
                    let rise = at.delta(run.misfit);
                    points.push((v.value(ui), run.misfit, rise));
                    if rise > 4.0 * level {
                        open = false;
                        break;
                    }
                }
                if ui <= 0.0 || ui >= 1.0 {
                    break;
                }
            }
            (points, open, sims)
        })
        .collect();
    let value = v.value(at.u[i]);
    let mut below = None;
    let mut ends = [[value; 2]; 2];
    let mut open = [true; 2];
    for (side, (points, is_open, _)) in sides.iter().enumerate() {
        open[side] = *is_open;
        for (q, root) in [level.sqrt(), 2.0 * level.sqrt()].into_iter().enumerate() {
            ends[q][side] = crossing(value, points, root);
        }
        for &(x, m, dl) in points {
            if dl < BELOW && below.is_none_or(|(_, b)| m < b) {
                below = Some((x, m));
            }
        }
    }
    let mut points: Vec<(f64, f64, f64)> = sides.iter().flat_map(|s| s.0.clone()).collect();
    points.push((value, at.misfit.total, 0.0));
    points.sort_by(|a, b| a.0.total_cmp(&b.0));
    Profile {
        points,
        interval: Interval {
            one: ends[0],
            two: ends[1],
            open,
        },
        level,
        below,
        simulations: sides.iter().map(|s| s.2).sum(),
    }
}

/// Where √Δ of a walk (points outward from `start`, whose Δ is 0) last
/// rises through `root`: linear between the last point below and the next.
/// A walk that never gets there ends at its last point.
fn crossing(start: f64, points: &[(f64, f64, f64)], root: f64) -> f64 {
    let r = |d: f64| d.max(0.0).sqrt();
    let last_below = points.iter().rposition(|p| r(p.2) <= root);
    let (inner, outer) = match last_below {
        None => ((start, 0.0), points.first().map(|p| (p.0, r(p.2)))),
        Some(k) => (
            (points[k].0, r(points[k].2)),
            points.get(k + 1).map(|p| (p.0, r(p.2))),
        ),
    };
    match outer {
        Some((x1, r1)) if r1 > inner.1 => {
            inner.0 + (x1 - inner.0) * (root - inner.1) / (r1 - inner.1)
        }
        Some((x1, _)) => x1,
        None => inner.0,
    }
}

/// The parametric bootstrap: `count` records made of the fitted simulation
/// plus Gaussian noise of the fitted size per signal, each refitted by the
/// polish from the fit (seed `seed`). Returns each refit's values (file
/// units; a failed refit is left out) and the simulations used.
pub fn bootstrap(at: &At, count: usize, seed: u64) -> (Vec<Vec<f64>>, usize) {
    let fitted: Vec<Vec<[f64; 2]>> = at
        .study
        .trials
        .iter()
        .zip(at.traces)
        .zip(at.offsets)
        .flat_map(|((t, tr), &o)| {
            let exp = &t.experiment;
            exp.signals.iter().map(move |s| tr.signal(exp, s, o))
        })
        .collect();
    let runs: Vec<(Option<Vec<f64>>, usize)> = (0..count)
        .into_par_iter()
        .map(|b| {
            let mut rng = Rng::new(seed.wrapping_mul(0x9E37_79B9).wrapping_add(b as u64 + 1));
            let mut study = at.study.clone();
            let mut k = 0;
            let signals = study
                .trials
                .iter_mut()
                .flat_map(|t| t.experiment.signals.iter_mut());
            for (s, sim) in signals.zip(&fitted) {
                let per = s.kind.components();
                for (m, f) in s.values.iter_mut().zip(sim) {
                    for c in 0..per {
                        m[c] = f[c] + at.noise[k] * rng.normal();
                        k += 1;
                    }
                }
            }
            let (run, end, n) = polish::polish(&study, at.u, study.settings.polish.max(1), None);
            (run.misfit.is_finite().then(|| study.to_x(&end)), n)
        })
        .collect();
    let sims = runs.iter().map(|r| r.1).sum();
    (runs.into_iter().filter_map(|r| r.0).collect(), sims)
}

/// The bootstrap's intervals of variable `i` at the fit `value`: the
/// basic (reverse-percentile) intervals `[2x̂ − q(1 − α/2), 2x̂ − q(α/2)]`
/// for 68% and 95% (Davison & Hinkley 1997, §5.2). The refits start from
/// the fit, so their spread around it mirrors the fit's around the truth,
/// bias included; the plain percentiles would shift the interval by the
/// bias a second time (measured: 20 of 24 covered over 8 records, kp's
/// intervals above the truth). None with fewer than 8 refits.
pub fn percentiles(refits: &[Vec<f64>], i: usize, value: f64) -> Option<Interval> {
    let mut x: Vec<f64> = refits.iter().map(|r| r[i]).collect();
    if x.len() < 8 {
        return None;
    }
    x.sort_by(f64::total_cmp);
    let q = |p: f64| {
        let pos = p * (x.len() - 1) as f64;
        let (k, f) = (pos.floor() as usize, pos.fract());
        x[k] + (x[(k + 1).min(x.len() - 1)] - x[k]) * f
    };
    let basic = |lo: f64, hi: f64| [2.0 * value - q(hi), 2.0 * value - q(lo)];
    Some(Interval {
        one: basic(0.16, 0.84),
        two: basic(0.025, 0.975),
        open: [false; 2],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_quadratic_walk_crosses_its_levels_exactly() {
        // Δ = (x/σ)² with σ = 0.1, walked out from 0.
        let pts: Vec<(f64, f64, f64)> = [0.03, 0.07, 0.12, 0.18, 0.25]
            .iter()
            .map(|&x: &f64| (x, 0.0, (x / 0.1).powi(2)))
            .collect();
        assert!((crossing(0.0, &pts, 1.0) - 0.1).abs() < 1e-12);
        assert!((crossing(0.0, &pts, 2.0) - 0.2).abs() < 1e-12);
        // A dimple: the rise falls back below the level and rises again; the
        // outermost crossing counts.
        let dimple = [
            (0.01, 0.0, 1.5),
            (0.02, 0.0, 0.2),
            (0.1, 0.0, 0.9),
            (0.2, 0.0, 4.0),
        ];
        let x = crossing(0.0, &dimple, 1.0);
        assert!(x > 0.1 && x < 0.2, "{x}");
    }

    #[test]
    fn basic_intervals_of_a_uniform_sample() {
        let refits: Vec<Vec<f64>> = (0..=100).map(|k| vec![k as f64]).collect();
        // Refits spread 0…100 around a fit at 40: the basic interval mirrors
        // the refits' spread about the fit.
        let iv = percentiles(&refits, 0, 40.0).unwrap();
        assert_eq!(iv.two, [80.0 - 97.5, 80.0 - 2.5]);
        assert_eq!(iv.one, [80.0 - 84.0, 80.0 - 16.0]);
        assert!(percentiles(&refits[..5], 0, 40.0).is_none());
    }
}
