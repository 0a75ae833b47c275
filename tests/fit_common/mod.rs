//! What every synthetic fit must show against its truth: shared by
//! tests/fit.rs and tests/fit_pneumatic.rs.

use std::path::Path;

use pamsnake::fit::{self, FitStudy};

/// Fits the study at `path` (noise record `seed`), whose truth is `want`,
/// and asserts what every such fit must show: it reaches the truth's misfit
/// (the least-squares minimum lies at or below it; Δχ² = 1 of slack, in the
/// mean weighted squared residual), and every variable is identifiable with
/// a 2σ interval that excludes 0. Returns how many estimates lie within 2σ
/// of the truth, of how many, with a line per estimate in `lines`.
pub fn recovered(path: &str, want: &[f64], seed: u64, lines: &mut Vec<String>) -> (usize, usize) {
    let s = FitStudy::load(Path::new(path), &[]).unwrap();
    let r = fit::fit(&s, |_| {});
    assert!(!r.worse_than_start, "seed {seed}");
    let at_truth = s.evaluate(want).unwrap().1.total;
    let dof = (s.experiment.residual_count() - want.len()) as f64;
    lines.push(format!(
        "seed {seed}: misfit {:.6} at the fit, {at_truth:.6} at the truth",
        r.misfit.total
    ));
    assert!(
        r.misfit.total.powi(2) <= at_truth.powi(2) * (1.0 + 1.0 / dof),
        "seed {seed}: the fit's misfit {} exceeds the truth's {at_truth}:\n{}",
        r.misfit.total,
        fit::report::summary(&s, &r)
    );
    let (mut inside, mut total) = (0, 0);
    for ((e, &w), v) in r.estimates.iter().zip(want).zip(&s.variables) {
        assert!(
            e.not_identifiable.is_none(),
            "seed {seed} {}: {:?}",
            v.name,
            e.not_identifiable
        );
        assert!(
            e.sigma.is_finite() && 2.0 * e.sigma < e.value.abs(),
            "seed {seed} {}: {} ± {} does not exclude 0 at 2σ",
            v.name,
            e.value,
            e.sigma
        );
        total += 1;
        let z = (e.value - w) / e.sigma;
        if z.abs() <= 2.0 {
            inside += 1;
        }
        lines.push(format!(
            "  {}: {:.5} ± {:.3e} (true {w}, {z:+.2}σ)",
            v.name, e.value, e.sigma
        ));
    }
    (inside, total)
}

/// Fits the study `study(dir, seed)` writes for each noise record 1 ..= S
/// (S from PAMSNAKE_FIT_SEEDS, else `seeds`), each [`recovered`], and
/// asserts that at least 90% of all estimates lie within 2σ of `want`.
pub fn covered(seeds: u64, want: &[f64], study: impl Fn(&Path, u64) -> String) {
    let seeds: u64 = std::env::var("PAMSNAKE_FIT_SEEDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(seeds);
    let (mut inside, mut total) = (0, 0);
    let mut lines = Vec::new();
    for seed in 1..=seeds {
        let dir = tempfile::tempdir().unwrap();
        let path = study(dir.path(), seed);
        let (i, t) = recovered(&path, want, seed, &mut lines);
        inside += i;
        total += t;
    }
    let report = format!("{inside}/{total} within 2σ:\n{}", lines.join("\n"));
    eprintln!("{report}");
    assert!(10 * inside >= 9 * total, "{report}");
}
