//! Agreement between a backend and the f64 reference on a random batch:
//! what `pamsnake check` prints and what the GPU tests assert.

use crate::backends::Precision;
use crate::integration::Outcome;
use crate::metrics::METRICS;
use crate::model::Actuator;
use crate::rng::Rng;
use crate::scenario::Scenario;

/// The paper's bounds (Table I) in SI: h1, w, lm0, ls0, k, m (h2 is derived
/// from the equality `2 h2 = lm0 + ls0`).
const BOUNDS: [(f64, f64); 6] = [
    (0.075, 0.150),
    (0.015, 0.030),
    (0.030, 0.080),
    (0.0079, 0.025),
    (40.0, 1000.0),
    (0.06, 0.12),
];

/// A random batch of `count` designs from the paper's bounds, cycling
/// through `links`, over `duration` seconds (settling for a fifth of it, on
/// a 1 ms grid). Every 16th design may take only 20 steps, so the batch
/// always holds designs that end early (status step_limit) beside others.
pub fn random_batch(seed: u64, count: usize, links: &[usize], duration: f64) -> Vec<Scenario> {
    random_batch_of(seed, count, links, duration, &[Actuator::Pd])
}

/// [`random_batch`] cycling through `actuators` too (each actuator takes a
/// whole cycle of `links`): a pneumatic design also draws its muscle,
/// supply, valve and schedule from the bounds of `sweeps/pneumatic-optimize.toml`.
pub fn random_batch_of(
    seed: u64,
    count: usize,
    links: &[usize],
    duration: f64,
    actuators: &[Actuator],
) -> Vec<Scenario> {
    let mut rng = Rng::new(seed);
    (0..count)
        .map(|i| {
            let mut s = Scenario::with_links(links[i % links.len()]);
            let actuator = actuators[(i / links.len()) % actuators.len()];
            if actuator == Actuator::Pneumatic {
                s.model.actuator = actuator;
                let a = &mut s.model.pneumatic;
                a.r0 = rng.range(3.0, 8.0) / 1000.0;
                a.braid = rng.range(15.0, 40.0).to_radians();
                a.supply = rng.range(100e3, 600e3);
                a.conductance = rng.range(0.02, 0.5) * 1e-8;
                a.duty = rng.range(0.3, 0.7);
                s.model.gait.omega = std::f64::consts::TAU * rng.range(0.25, 2.0);
            }
            let r = &mut s.model.robot;
            loop {
                let x: Vec<f64> = BOUNDS.iter().map(|&(lo, hi)| rng.range(lo, hi)).collect();
                let h2 = (x[2] + x[3]) / 2.0;
                if h2 <= x[0] / 2.0 && (0.015..=0.075).contains(&h2) {
                    (r.h1, r.w, r.lm0, r.ls0, r.k, r.m, r.h2) =
                        (x[0], x[1], x[2], x[3], x[4], x[5], h2);
                    break;
                }
            }
            s.model.gait.amplitude = rng.range(5.0, 30.0).to_radians();
            s.sim.duration = duration;
            s.sim.settle = (duration / 5.0 / s.sim.sample_s).round() * s.sim.sample_s;
            if i % 16 == 15 {
                s.sim.max_steps = 20;
            }
            s
        })
        .collect()
}

/// The largest differences of one metric over a batch.
#[derive(Clone, Debug, serde::Serialize)]
pub struct MetricDiff {
    pub metric: &'static str,
    /// Largest `|a − b| / max(|b|, floor)`.
    pub max_rel: f64,
    /// Largest `|a − b|` (metric's SI unit).
    pub max_abs: f64,
    /// The design index where `max_rel` occurred.
    pub worst: usize,
}

/// How two backends' outcomes compare.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Agreement {
    pub designs: usize,
    /// Designs that ended early (not ok) on both sides with the same status.
    pub failed_both: usize,
    /// Designs whose status differs between the sides.
    pub status_mismatches: Vec<usize>,
    /// Designs ok on both sides that took exactly the same steps (accepted,
    /// rejected and right-hand sides): the same step sequence, so their
    /// metrics differ by rounding alone.
    pub same_steps: usize,
    /// Differences over the designs with the same step sequence.
    pub metrics: Vec<MetricDiff>,
    /// Differences over the designs whose step sequences parted (rounding
    /// flipped an accept/reject or a Newton test somewhere): each side is
    /// then an independent solution within the integrator's tolerance.
    pub metrics_other: Vec<MetricDiff>,
}

fn diffs() -> Vec<MetricDiff> {
    METRICS
        .iter()
        .map(|m| MetricDiff {
            metric: m.name,
            max_rel: 0.0,
            max_abs: 0.0,
            worst: 0,
        })
        .collect()
}

/// Records design `i`'s differences, each relative to its metric's floor.
fn record(diffs: &mut [MetricDiff], i: usize, a: &Outcome, b: &Outcome) {
    for (m, diff) in METRICS.iter().zip(diffs) {
        let (x, y) = ((m.get)(&a.metrics), (m.get)(&b.metrics));
        if x == y {
            continue; // also equal infinities
        }
        let rel = m.relative_difference(x, y);
        diff.max_abs = diff.max_abs.max((x - y).abs());
        if rel > diff.max_rel {
            diff.max_rel = rel;
            diff.worst = i;
        }
    }
}

/// Compares `candidate` against `reference`, design by design.
pub fn compare(candidate: &[Outcome], reference: &[Outcome]) -> Agreement {
    let (mut metrics, mut metrics_other) = (diffs(), diffs());
    let mut mismatches = Vec::new();
    let (mut failed_both, mut same_steps) = (0, 0);
    for (i, (a, b)) in candidate.iter().zip(reference).enumerate() {
        if a.status.name() != b.status.name() {
            mismatches.push(i);
        } else if !b.status.is_ok() {
            failed_both += 1;
        } else if a.stats.steps == b.stats.steps
            && a.stats.rejected_steps == b.stats.rejected_steps
            && a.stats.rhs_evaluations == b.stats.rhs_evaluations
        {
            same_steps += 1;
            record(&mut metrics, i, a, b);
        } else {
            record(&mut metrics_other, i, a, b);
        }
    }
    Agreement {
        designs: candidate.len(),
        failed_both,
        status_mismatches: mismatches,
        same_steps,
        metrics,
        metrics_other,
    }
}

/// The largest relative difference a backend may show against the
/// reference for `metric` (its [`Tolerance`](crate::metrics::Tolerance)),
/// for designs with the same step sequence (`same_steps`) or not; `None`
/// for an unknown metric.
pub fn tolerance(precision: Precision, metric: &str, same_steps: bool) -> Option<f64> {
    let t = crate::metrics::metric(metric)?.tolerance;
    Some(match (precision, same_steps) {
        (Precision::F64, true) => t.f64_same_steps,
        (Precision::F64, false) => t.f64_other_steps,
        (Precision::F32, _) => t.f32,
    })
}

impl Agreement {
    /// Metrics beyond their tolerance, and status mismatches, as messages.
    pub fn failures(&self, precision: Precision) -> Vec<String> {
        let mut out = Vec::new();
        for (group, same) in [(&self.metrics, true), (&self.metrics_other, false)] {
            for m in group {
                let tol = tolerance(precision, m.metric, same).expect("a registered metric");
                if !(m.max_rel <= tol) {
                    out.push(format!(
                        "{}: relative difference {:.3e} > {:.0e} (design {}, {} step sequence)",
                        m.metric,
                        m.max_rel,
                        tol,
                        m.worst,
                        if same { "same" } else { "another" }
                    ));
                }
            }
        }
        if !self.status_mismatches.is_empty() {
            out.push(format!(
                "status differs for designs {:?}",
                self.status_mismatches
            ));
        }
        out
    }
}
