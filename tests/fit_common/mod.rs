//! What every synthetic fit must show against its truth: shared by
//! tests/fit.rs and tests/fit_pneumatic.rs.

use std::path::Path;

use pamsnake::fit::{self, FitStudy};

/// Fits the study at `path` (noise record `seed`), whose truth is `want`,
/// and asserts what every such fit must show: it reaches the truth's misfit
/// (the least-squares minimum lies at or below it; Δχ² = 1 of slack, in the
/// mean weighted squared residual), and every variable has a 95% interval
/// that excludes 0 and is identifiable, or open to a bound (a one-sided
/// limit, said so). Returns how many of the reported 95%
/// intervals (`fit.uncertainty`'s) hold the truth, how many of the
/// linearised ±2σ do, and of how many estimates, with a line per estimate in
/// `lines`.
pub fn recovered(
    path: &str,
    want: &[f64],
    seed: u64,
    lines: &mut Vec<String>,
) -> (usize, usize, usize) {
    let s = FitStudy::load(Path::new(path), &[]).unwrap();
    let r = fit::fit(&s, |_| {});
    assert!(!r.worse_than_start, "seed {seed}");
    let at_truth = s.evaluate(want).unwrap().1.total;
    let dof = (s.residual_count() - want.len()) as f64;
    lines.push(format!(
        "seed {seed}: misfit {:.6} at the fit, {at_truth:.6} at the truth ({} simulations, {} for the uncertainty)",
        r.misfit.total, r.simulations, r.uncertainty_simulations
    ));
    assert!(
        r.misfit.total.powi(2) <= at_truth.powi(2) * (1.0 + 1.0 / dof),
        "seed {seed}: the fit's misfit {} exceeds the truth's {at_truth}:\n{}",
        r.misfit.total,
        fit::report::summary(&s, &r)
    );
    let (mut inside, mut linear, mut total) = (0, 0, 0);
    for ((e, &w), v) in r.estimates.iter().zip(want).zip(&s.variables) {
        let iv = e.interval.expect("an interval");
        // An interval open to a bound is honest (the data give only a
        // one-sided limit: not identifiable, Raue et al.); any other reason
        // not to be identifiable is a failure here.
        assert!(
            e.not_identifiable.is_none() || iv.open[0] || iv.open[1],
            "seed {seed} {}: {:?}",
            v.name,
            e.not_identifiable
        );
        assert!(
            iv.two[0] > 0.0 || iv.two[1] < 0.0,
            "seed {seed} {}: {} in {:?} does not exclude 0",
            v.name,
            e.value,
            iv.two
        );
        total += 1;
        if iv.covers(w) {
            inside += 1;
        }
        let z = (e.value - w) / e.sigma;
        if z.abs() <= 2.0 {
            linear += 1;
        }
        lines.push(format!(
            "  {}: {:.5} in {}{:.5}, {:.5}{} {} (true {w}); ± {:.3e} linear, {z:+.2}σ",
            v.name,
            e.value,
            if iv.open[0] { "(bound " } else { "[" },
            iv.two[0],
            iv.two[1],
            if iv.open[1] { " bound)" } else { "]" },
            if iv.covers(w) { "covers" } else { "MISSES" },
            e.sigma
        ));
    }
    (inside, linear, total)
}

/// Fits the study `study(dir, seed)` writes for each noise record 1 ..= S
/// (S from PAMSNAKE_FIT_SEEDS, else `seeds`), each [`recovered`], and
/// asserts that at least 90% of the reported 95% intervals hold the truth.
pub fn covered(seeds: u64, want: &[f64], study: impl Fn(&Path, u64) -> String) {
    let seeds: u64 = std::env::var("PAMSNAKE_FIT_SEEDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(seeds);
    let (mut inside, mut linear, mut total) = (0, 0, 0);
    let mut lines = Vec::new();
    for seed in 1..=seeds {
        let dir = tempfile::tempdir().unwrap();
        let path = study(dir.path(), seed);
        let (i, l, t) = recovered(&path, want, seed, &mut lines);
        inside += i;
        linear += l;
        total += t;
    }
    let report = format!(
        "{inside}/{total} reported 95% intervals hold the truth ({linear}/{total} of the linearised ±2σ):\n{}",
        lines.join("\n")
    );
    eprintln!("{report}");
    assert!(10 * inside >= 9 * total, "{report}");
}
