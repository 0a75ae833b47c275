//! How smooth the fit's residuals are in its variables, per integrator
//! tolerance: the measurement behind `fit.tolerance` and the Jacobian's
//! step (docs/fitting.md).
//!
//! `cargo run --release --example fit_smoothness [STUDY.toml]`
//!
//! For each variable of the study (default `sweeps/fit/fit.toml`), at its
//! starting point, the weighted residuals r(u) are simulated at 17 values
//! `u_i + k δ` (unit coordinates, δ = 1e-5 and 1e-4, k = −8..8). A quadratic
//! in k fits a smooth trace to within ~1e-12 over that range; what is left
//! is the integrator's step-selection noise. It is printed as a fraction of
//! the change of r over one step δ, per tolerance, with the time one
//! simulation takes.

use std::path::Path;
use std::time::Instant;

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

use pamsnake::fit::FitStudy;

/// √a_i r_i, as the fit weighs them.
fn weighted(study: &FitStudy, x: &[f64]) -> Option<Vec<f64>> {
    study.weighted_residuals(x)
}

fn main() -> anyhow::Result<()> {
    let path = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "sweeps/fit/fit.toml".into());
    let mut study = FitStudy::load(Path::new(&path), &[])?;
    let x0 = study.start_values();
    println!("{path}: the residuals' noise as a fraction of their change over one step δ");
    let names: Vec<&str> = study.variables.iter().map(|v| v.name.as_str()).collect();
    println!(
        "{:>22} {:>6}  {}",
        "rtol = atol (s/sim)",
        "δ",
        names.join("  ")
    );
    for tol in [1e-6, 1e-7, 1e-8, 1e-9] {
        study.settings.tolerance = tol;
        let t0 = Instant::now();
        weighted(&study, &x0).ok_or_else(|| anyhow::anyhow!("the start does not simulate"))?;
        let took = t0.elapsed().as_secs_f64();
        for delta in [1e-5, 1e-4] {
            let mut line = format!("{:>22} {delta:>6.0e} ", format!("{tol:.0e} ({took:.2})"));
            for (i, v) in study.variables.iter().enumerate() {
                let ks: Vec<i32> = (-8..=8).collect();
                let rs: Vec<Vec<f64>> = ks
                    .par_iter()
                    .map(|&k| {
                        let mut x = x0.clone();
                        x[i] += k as f64 * delta * (v.hi - v.lo);
                        weighted(&study, &x).expect("simulates")
                    })
                    .collect();
                let a = DMatrix::from_fn(ks.len(), 3, |r, c| (ks[r] as f64).powi(c as i32));
                let fit = (a.transpose() * &a).try_inverse().expect("regular") * a.transpose();
                let (mut noise, mut slope) = (0.0, 0.0);
                let components = (0..rs[0].len())
                    .map(|c| DVector::from_iterator(ks.len(), rs.iter().map(|row| row[c])));
                for y in components {
                    let coef = &fit * &y;
                    noise += (&y - &a * &coef).norm_squared() / ks.len() as f64;
                    slope += coef[1] * coef[1];
                }
                let ratio = format!("{:.1e}", (noise / slope).sqrt());
                line += &format!(" {ratio:>w$}", w = v.name.len() + 1);
            }
            println!("{line}");
        }
    }
    Ok(())
}
