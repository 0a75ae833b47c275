//! Agreement between a backend and the f64 reference on a random batch:
//! what `pamsnake check` prints and what the GPU tests assert.

use crate::integration::{Outcome, Status, StepRule, RK4_STABILITY_LIMIT};
use crate::model::Gait;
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
/// through `links`, over `duration` seconds (settling for a fifth of it).
/// Every 16th design takes a fixed step far beyond RK4's stability limit, so
/// the batch always holds designs that diverge.
pub fn random_batch(seed: u64, count: usize, links: &[usize], duration: f64) -> Vec<Scenario> {
    let mut rng = Rng::new(seed);
    (0..count)
        .map(|i| {
            let mut s = Scenario::default();
            let n = links[i % links.len()];
            let r = &mut s.model.robot;
            r.links = n;
            loop {
                let x: Vec<f64> = BOUNDS.iter().map(|&(lo, hi)| rng.range(lo, hi)).collect();
                let h2 = (x[2] + x[3]) / 2.0;
                if h2 <= x[0] / 2.0 && (0.015..=0.075).contains(&h2) {
                    (r.h1, r.w, r.lm0, r.ls0, r.k, r.m, r.h2) =
                        (x[0], x[1], x[2], x[3], x[4], x[5], h2);
                    break;
                }
            }
            s.model.gait = Gait::for_links(n);
            s.model.gait.amplitude = rng.range(5.0, 30.0).to_radians();
            s.sim.duration = duration;
            s.sim.settle = duration / 5.0;
            if i % 16 == 15 {
                s.sim.dt = StepRule::Fixed(0.05 * duration);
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
    /// Designs that diverged on both sides.
    pub diverged: usize,
    /// Designs whose step is beyond RK4's stability limit (`dt·λ > 2.785`):
    /// their results are not to be trusted on any backend, so they are
    /// left out of the comparison (they are in the batch to show that a
    /// diverging design never disturbs its neighbours).
    pub unstable: usize,
    /// Stable designs whose status differs (ok on one side, diverged on the other).
    pub status_mismatches: Vec<usize>,
    pub metrics: Vec<MetricDiff>,
}

/// Scales below which a relative difference is measured against the floor
/// instead, so metrics near zero do not inflate relative errors: 0.1 mm/s
/// for speeds, except 1 mm/s for net_speed (a difference of two positions,
/// whose error is absolute); 1 for the saturated share (a fraction, so its
/// difference is absolute).
const FLOORS: [(&str, f64); 9] = [
    ("mean_vt", 1e-4),
    ("peak_vt", 1e-4),
    ("net_speed", 1e-3),
    ("slip_rms", 1e-4),
    ("work", 1e-4),
    ("cost_of_transport", 1e-2),
    ("max_tension", 1e-3),
    ("max_contraction", 1e-3),
    ("saturated_fraction", 1.0),
];

/// Compares `candidate` against `reference`, design by design.
pub fn compare(candidate: &[Outcome], reference: &[Outcome]) -> Agreement {
    let mut metrics: Vec<MetricDiff> = FLOORS
        .iter()
        .map(|(m, _)| MetricDiff {
            metric: m,
            max_rel: 0.0,
            max_abs: 0.0,
            worst: 0,
        })
        .collect();
    let mut mismatches = Vec::new();
    let mut diverged = 0;
    let mut unstable = 0;
    for (i, (a, b)) in candidate.iter().zip(reference).enumerate() {
        let ok = |o: &Outcome| matches!(o.status, Status::Ok);
        if b.stats
            .rk4
            .is_some_and(|s| s.dt * s.lambda > RK4_STABILITY_LIMIT)
        {
            unstable += 1;
            if !ok(a) && !ok(b) {
                diverged += 1;
            }
            continue;
        }
        if ok(a) != ok(b) {
            mismatches.push(i);
            continue;
        }
        if !ok(b) {
            diverged += 1;
            continue;
        }
        let (ma, mb) = (&a.metrics, &b.metrics);
        let values = [
            (ma.mean_vt, mb.mean_vt),
            (ma.peak_vt, mb.peak_vt),
            (ma.net_speed, mb.net_speed),
            (ma.slip_rms, mb.slip_rms),
            (ma.work, mb.work),
            (ma.cost_of_transport, mb.cost_of_transport),
            (ma.max_tension, mb.max_tension),
            (ma.max_contraction, mb.max_contraction),
            (ma.saturated_fraction, mb.saturated_fraction),
        ];
        for ((x, y), (diff, (_, floor))) in values.into_iter().zip(metrics.iter_mut().zip(FLOORS)) {
            if x == y {
                continue; // also equal infinities
            }
            let abs = (x - y).abs();
            let rel = if abs.is_finite() {
                abs / y.abs().max(floor)
            } else {
                f64::INFINITY
            };
            diff.max_abs = diff.max_abs.max(abs);
            if rel > diff.max_rel {
                diff.max_rel = rel;
                diff.worst = i;
            }
        }
    }
    Agreement {
        designs: candidate.len(),
        diverged,
        unstable,
        status_mismatches: mismatches,
        metrics,
    }
}

/// The largest relative difference (with the floors above) a backend may
/// show against the reference, per metric. Measured on lavapipe with
/// `pamsnake check --backend gpu --precision f32 --designs 256 --duration-s 0.4` (README, "Backends"):
/// over two seeds the f64 kernel agrees to ≤ 1e-12; f32 to ≤ 8.1e-5
/// (mean_vt ≤ 2.3e-5), net_speed to ≤ 2.1e-4 against 1 mm/s and the
/// saturated share to ≤ 2.4e-4 absolute. The limits leave a 2.5–10× margin.
pub fn tolerance(precision: crate::backends::Precision, metric: &str) -> f64 {
    match (precision, metric) {
        (crate::backends::Precision::F64, _) => 1e-9,
        (_, "net_speed") => 2e-3,
        (_, "saturated_fraction") => 1e-3,
        _ => 2e-4,
    }
}

impl Agreement {
    /// Metrics beyond their tolerance, and status mismatches, as messages.
    pub fn failures(&self, precision: crate::backends::Precision) -> Vec<String> {
        let mut out: Vec<String> = self
            .metrics
            .iter()
            .filter(|m| !(m.max_rel <= tolerance(precision, m.metric)))
            .map(|m| {
                format!(
                    "{}: relative difference {:.3e} > {:.0e} (design {})",
                    m.metric,
                    m.max_rel,
                    tolerance(precision, m.metric),
                    m.worst
                )
            })
            .collect();
        if !self.status_mismatches.is_empty() {
            out.push(format!(
                "status differs for designs {:?}",
                self.status_mismatches
            ));
        }
        out
    }
}
