//! The recorded gait's interpolant: a least-squares Fourier series per joint
//! (docs/model.md §3). With `repeat` the series has period P and loops the
//! recorded cycle; without, it is the cosine series of the record's even
//! extension (period 2·span, so the ends are smooth with φ̇d = 0 there) and
//! time is clamped to the record. φ̇d is the series' exact derivative.

use std::f64::consts::PI;

use nalgebra::{DMatrix, DVector};

use crate::real::Real;

/// Most harmonics a series may have (the GPU kernel's workspace).
pub const MAX_HARMONICS: usize = 64;

/// The fitted series of every joint (rad, s).
#[derive(Clone, Debug, PartialEq)]
pub struct Fourier {
    /// Fundamental ω0 = 2π/P (rad/s); P = 2·span without `repeat`.
    pub omega0: f64,
    /// Time covered by the record, `t_last − t_first` (s).
    pub span: f64,
    /// Loop the series (true) or clamp time to `[0, span]` (false).
    pub repeat: bool,
    /// Number of harmonics K.
    pub harmonics: usize,
    /// Per joint `[a0, a1, b1, …, aK, bK]` (rad): `φd = a0 + Σ ak cos kθ + bk sin kθ`, θ = ω0 τ.
    pub coef: Vec<Vec<f64>>,
    /// Per joint, the largest |series − sample| over the record (rad).
    pub max_residual: Vec<f64>,
}

impl Fourier {
    /// Fits K harmonics to samples `phi[j][i]` at times `t[i]` (`t[0] = 0`,
    /// increasing). `period` sets P with `repeat` (default: the span).
    pub fn fit(
        t: &[f64],
        phi: &[Vec<f64>],
        harmonics: usize,
        repeat: bool,
        period: Option<f64>,
    ) -> Result<Self, String> {
        let span = t[t.len() - 1] - t[0];
        // The highest harmonic, of period P/K, must be resolved by the
        // samples (Nyquist: P/K ≥ 2 Δt, Δt their mean spacing); a shorter P
        // fits noise, with every coefficient's σ infinite.
        let shortest = 2.0 * harmonics.max(1) as f64 * span / (t.len().max(2) - 1) as f64;
        let omega0 = match (repeat, period) {
            (true, Some(p)) if p > 0.0 && p.is_finite() && p < shortest => {
                return Err(format!(
                    "`period_s` = {p:e} s is too short for the record: resolving its {harmonics} harmonics needs a period of at least {shortest} s (2 × {harmonics} of its mean sample spacing, {} s: Nyquist)",
                    span / (t.len().max(2) - 1) as f64
                ))
            }
            (true, Some(p)) if p > 0.0 && p.is_finite() => 2.0 * PI / p,
            (true, Some(p)) => return Err(format!("`period_s` must be positive and finite, not {p}")),
            (true, None) => 2.0 * PI / span,
            (false, Some(_)) => {
                return Err("`period_s` applies to a looped record: set `repeat = true`".into())
            }
            (false, None) => PI / span,
        };
        let unknowns = if repeat {
            2 * harmonics + 1
        } else {
            harmonics + 1
        };
        if unknowns > t.len() {
            return Err(format!(
                "{harmonics} harmonics need at least {unknowns} samples, the record has {}",
                t.len()
            ));
        }
        let mut shape = Self {
            omega0,
            span,
            repeat,
            harmonics,
            coef: Vec::new(),
            max_residual: Vec::new(),
        };
        let basis = |tau: f64| -> Vec<f64> {
            let mut row = vec![1.0];
            for k in 1..=harmonics {
                let (s, c) = (k as f64 * omega0 * tau).sin_cos();
                row.push(c);
                if repeat {
                    row.push(s);
                }
            }
            row
        };
        let a = DMatrix::from_fn(t.len(), unknowns, |i, c| basis(t[i] - t[0])[c]);
        let svd = a.clone().svd(true, true);
        let sv = &svd.singular_values;
        let (hi, lo) = (sv.max(), sv.min());
        if !(lo > 1e-9 * hi) {
            return Err(format!(
                "the samples cannot determine {harmonics} harmonics (the fit is singular): lower `harmonics`"
            ));
        }
        for column in phi {
            let b = DVector::from_column_slice(column);
            let x = svd.solve(&b, 0.0).map_err(|e| e.to_string())?;
            let fitted = &a * &x;
            let worst = (fitted - &b).amax();
            // Interleave as [a0, a1, b1, …] with bk = 0 for the cosine series.
            let mut c = vec![x[0]];
            for k in 0..harmonics {
                if repeat {
                    c.extend([x[1 + 2 * k], x[2 + 2 * k]]);
                } else {
                    c.extend([x[1 + k], 0.0]);
                }
            }
            shape.coef.push(c);
            shape.max_residual.push(worst);
        }
        Ok(shape)
    }

    /// `(φd, φ̇d)` of joint `j` (1-based) at time t, in f64 (reports, tests).
    pub fn target(&self, j: usize, t: f64) -> (f64, f64) {
        let mut w = Wave::<f64>::new(self);
        w.clock(t);
        w.target(j)
    }
}

/// The series in the integrator's arithmetic, with the harmonics of the
/// current time shared by every joint. Lanes share K and `repeat`; time
/// (and so the clamp) is per lane.
#[derive(Clone, Debug)]
pub struct Wave<R> {
    omega0: R,
    span: R,
    repeat: bool,
    /// Per joint, interleaved as [`Fourier::coef`].
    coef: Vec<Vec<R>>,
    /// `(cos kθ, sin kθ)` for k = 1…K at the last [`Wave::clock`].
    basis: Vec<(R, R)>,
    /// 1 where φ̇d follows the series, 0 where time is clamped.
    rate: R,
}

impl<R: Real> Wave<R> {
    pub fn new(f: &Fourier) -> Self {
        Self {
            omega0: R::splat(f.omega0),
            span: R::splat(f.span),
            repeat: f.repeat,
            coef: f
                .coef
                .iter()
                .map(|c| c.iter().map(|&x| R::splat(x)).collect())
                .collect(),
            basis: vec![(R::zero(), R::zero()); f.harmonics],
            rate: R::splat(1.0),
        }
    }

    /// Evaluates the harmonics at time t: one `sin_cos` and the
    /// angle-addition recurrence for the higher ones.
    #[inline(always)]
    pub fn clock(&mut self, t: R) {
        let one = R::splat(1.0);
        let tau = if self.repeat {
            self.rate = one;
            t
        } else {
            let outside = t.lt(R::zero()) | t.gt(self.span);
            self.rate = R::select(outside, R::zero(), one);
            t.max(R::zero()).min(self.span)
        };
        let (s1, c1) = (self.omega0 * tau).sin_cos();
        let (mut c, mut s) = (c1, s1);
        for b in self.basis.iter_mut() {
            *b = (c, s);
            (c, s) = (c * c1 - s * s1, s * c1 + c * s1);
        }
    }

    /// `(φd, φ̇d)` of joint `j` (1-based) at the last [`Wave::clock`].
    #[inline(always)]
    pub fn target(&self, j: usize) -> (R, R) {
        let c = &self.coef[j - 1];
        let (mut phi, mut rate) = (c[0], R::zero());
        for (k, &(ck, sk)) in self.basis.iter().enumerate() {
            let (a, b) = (c[1 + 2 * k], c[2 + 2 * k]);
            phi += a * ck + b * sk;
            rate += R::splat((k + 1) as f64) * (b * ck - a * sk);
        }
        (phi, rate * self.omega0 * self.rate)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sampled_sine_is_recovered_with_its_exact_derivative() {
        let t: Vec<f64> = (0..40).map(|i| i as f64 * 0.05).collect();
        let phi = vec![t.iter().map(|&x| 0.3 * (PI * x + 0.4).sin()).collect()];
        let f = Fourier::fit(&t, &phi, 3, true, Some(2.0)).unwrap();
        for x in [0.0, 0.33, 1.7, 5.1] {
            let (a, b) = f.target(1, x);
            assert!((a - 0.3 * (PI * x + 0.4).sin()).abs() < 1e-12);
            assert!((b - 0.3 * PI * (PI * x + 0.4).cos()).abs() < 1e-11);
        }
    }

    #[test]
    fn an_unlooped_record_is_held_at_its_ends() {
        let t: Vec<f64> = (0..30).map(|i| i as f64 * 0.1).collect();
        let phi = vec![t.iter().map(|&x| 0.1 * x).collect()];
        let f = Fourier::fit(&t, &phi, 6, false, None).unwrap();
        let end = f.target(1, 2.9);
        assert_eq!(f.target(1, 10.0), (end.0, 0.0));
        assert!(f.target(1, 2.9).1.abs() < 1e-12, "φ̇d vanishes at the end");
    }
}
