//! `pamsnake check`: a backend against the f64 reference on a random batch
//! from the paper's bounds — what a user runs first on a new GPU.

use super::backend_args::{Actuators, BackendArgs};
use crate::backends::check::{compare, random_batch_of, tolerance};
use crate::backends::cpu::{CpuEvaluator, Isa};
use crate::backends::gpu::{F32_MAX_LINKS, F32_MIN_EPS, MAX_LINKS};
use crate::backends::{BackendKind, Evaluator, Precision};

/// The link counts the batch cycles through: one per kernel variant, and
/// in f32 those up to the most the f32 kernel serves.
fn link_counts(precision: Option<Precision>) -> Vec<usize> {
    match precision {
        Some(Precision::F32) => vec![2, 4, 8, F32_MAX_LINKS],
        _ => vec![2, 4, 8, MAX_LINKS],
    }
}

/// Shortest `--duration-s`: a few hundred samples after the settling fifth.
const MIN_DURATION_S: f64 = 0.05;

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    pub backend: BackendArgs,
    /// Designs in the batch (cycling through N = 2, 4, 8, 16; 2, 4, 8, 10 in f32).
    #[arg(long, default_value_t = 256, allow_hyphen_values = true, value_parser = super::count_usize("--designs"))]
    pub designs: usize,
    /// Simulated seconds per design (at least 0.05).
    #[arg(long = "duration-s", default_value_t = 0.4, allow_hyphen_values = true, value_parser = super::seconds("--duration-s"))]
    pub duration_s: f64,
    #[arg(long, default_value_t = 2026, allow_hyphen_values = true, value_parser = super::whole_u64("--seed"))]
    pub seed: u64,
    /// Print the comparison as JSON.
    #[arg(long)]
    pub json: bool,
    /// The actuators of the batch's designs: the PD law (the default), the
    /// pneumatic muscles (each drawing its muscle, valve and schedule too),
    /// or both in turn. Pneumatic designs whose step sequences part may
    /// differ beyond the tolerances: the integrator's own error on them is
    /// larger (README, "Backends").
    #[arg(long, value_enum, default_value = "pd")]
    pub actuator: Actuators,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    if !(args.duration_s > 0.0) || args.designs == 0 {
        return Err(super::BadInput("--designs and --duration-s must be positive".into()).into());
    }
    if args.duration_s < MIN_DURATION_S {
        return Err(super::BadInput(format!(
            "--duration-s {} is too short to compare anything: the designs barely move, so the metrics are all zero on any backend; use at least {MIN_DURATION_S} s",
            args.duration_s
        ))
        .into());
    }
    let links = link_counts(args.backend.precision);
    let widest = links.iter().copied().max().unwrap_or(2);
    crate::limits::check_batch_memory("--designs", args.designs as u64, widest)
        .map_err(super::BadInput)?;
    // Bad input fails before a GPU is opened (which can take seconds).
    let actuators = args.actuator.list();
    let mut batch = random_batch_of(args.seed, args.designs, &links, args.duration_s, &actuators);
    if let Some((_, why)) = batch.iter().find_map(|s| s.validate().err()) {
        return Err(super::BadInput(format!(
            "--duration-s {} does not make valid designs: {why}",
            args.duration_s
        ))
        .into());
    }
    let mut candidate = args.backend.open()?;
    if args.backend.backend == BackendKind::Auto && candidate.kind() == BackendKind::Cpu {
        return Err(super::BadInput(format!(
            "--backend auto found no hardware GPU and would compare {} with itself, which proves nothing; run check with --backend gpu (software adapters included) on a machine with a GPU adapter",
            candidate.describe()
        ))
        .into());
    }
    if candidate.precision() == Precision::F32 {
        // The f32 kernel serves ε ≥ F32_MIN_EPS only: check it there.
        errln!(
            "f32: the batch uses ε = {} mm/s and N ≤ {F32_MAX_LINKS}, what the f32 kernel serves",
            F32_MIN_EPS * 1e3
        );
        for s in &mut batch {
            s.model.ground.eps = s.model.ground.eps.max(F32_MIN_EPS);
        }
    }
    errln!(
        "simulating {} designs on {} and on the f64 reference …",
        batch.len(),
        candidate.describe()
    );
    let t = std::time::Instant::now();
    let out = candidate.evaluate(&batch, &mut |_| {})?;
    let t_candidate = t.elapsed().as_secs_f64();
    let t = std::time::Instant::now();
    // The reference is the scalar instance, one design at a time.
    let reference = CpuEvaluator::new(None, Isa::Scalar).evaluate(&batch, &mut |_| {})?;
    let t_reference = t.elapsed().as_secs_f64();
    let agreement = compare(&out, &reference);
    let precision = candidate.precision();
    let failures = agreement.failures(precision);
    if args.json {
        let v = serde_json::json!({
            "backend": candidate.describe(),
            "agreement": agreement,
            "wall_s": {"candidate": t_candidate, "reference": t_reference},
            "pass": failures.is_empty(),
        });
        outln!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        outln!(
            "{} vs the f64 CPU reference: {} designs, {} with the same step sequence on both, {} ended early on both",
            candidate.describe(),
            agreement.designs,
            agreement.same_steps,
            agreement.failed_both
        );
        for (title, group, same) in [
            ("same step sequence", &agreement.metrics, true),
            ("step sequences parted", &agreement.metrics_other, false),
        ] {
            outln!(
                "  {:<20} {:>12} {:>12} {:>10}  worst design   ({title})",
                "metric",
                "max rel",
                "max abs (SI)",
                "tolerance"
            );
            for m in group {
                outln!(
                    "  {:<20} {:>12.3e} {:>12.3e} {:>10.0e}  {}",
                    m.metric,
                    m.max_rel,
                    m.max_abs,
                    tolerance(precision, m.metric, same).expect("a registered metric"),
                    m.worst
                );
            }
        }
        outln!(
            "  wall time: {t_candidate:.2} s on the backend, {t_reference:.2} s on the reference"
        );
        outln!("{}", if failures.is_empty() { "PASS" } else { "FAIL" });
    }
    if failures.is_empty() {
        Ok(())
    } else {
        anyhow::bail!(
            "the backend disagrees with the reference: {}",
            failures.join("; ")
        )
    }
}
