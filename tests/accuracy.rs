//! The stiff integrator's accuracy requirements, on the f64 reference:
//!
//! - at the default tolerances (T = 4 s, settle 1 s) every metric within
//!   1e-4 of a tight run of the same model (rtol = atol = 1e-10), speeds
//!   relative to max(|ref|, 1e-3 mm/s), saturated_fraction within 2e-3
//!   absolute, for N = 2, 4, 8 and the module at corners of the paper's
//!   design box;
//! - the friction regularisation converged: ε = 1 µm/s and 0.1 µm/s give the
//!   module's mean_vt to 5e-4;
//! - the cost does not follow the stiffness: accepted steps within 4× over
//!   ε from 1 mm/s to 0.1 µm/s (the fast mode changes 1e4-fold) and 2× over
//!   kd × 0.1 … × 10;
//! - determinism: bit-identical outcomes run to run, and through the CPU
//!   backend whatever the thread count, batch order or batch size;
//! - a design out of steps (`sim.max_steps`) ends with status step_limit and
//!   NaN metrics, without disturbing its neighbours.

use pamsnake::backends::cpu::{CpuEvaluator, Isa};
use pamsnake::backends::Evaluator;
use pamsnake::integration::{simulate, Integrator, Outcome, SimSettings, Status, StepRule};
use pamsnake::metrics::{Metrics, METRICS};
use pamsnake::model::Model;
use pamsnake::rng::Rng;
use pamsnake::scenario::Scenario;

/// The defaults at T = 4 s with 1 s settling.
fn defaults() -> SimSettings {
    SimSettings {
        duration: 4.0,
        settle: 1.0,
        ..SimSettings::default()
    }
}

/// The reference: the same grid, tolerances 1e-10.
fn tight() -> SimSettings {
    SimSettings {
        rtol: 1e-10,
        atol: 1e-10,
        max_steps: 1_000_000_000,
        ..defaults()
    }
}

/// The floor under the speeds' relative error (m/s): 1e-3 mm/s.
const SPEED_FLOOR: f64 = 1e-6;

/// Per metric, in [`METRICS`] order: the error of `a` against the
/// reference `r` and its bound. Speeds (mm/s in files) relative to
/// max(|r|, 1e-3 mm/s); saturated_fraction absolute; the rest relative.
fn errors(a: &Metrics, r: &Metrics) -> Vec<(f64, f64)> {
    METRICS
        .iter()
        .map(|m| {
            let (a, r) = ((m.get)(a), (m.get)(r));
            // Undefined in both (the pneumatic metrics of a PD design) agrees.
            let d = if a.is_nan() && r.is_nan() {
                0.0
            } else {
                (a - r).abs()
            };
            match (m.name, m.unit) {
                ("saturated_fraction", _) => (d, 2e-3),
                (_, "mm/s") => (d / r.abs().max(SPEED_FLOOR), 1e-4),
                _ => (d / r.abs().max(f64::MIN_POSITIVE), 1e-4),
            }
        })
        .collect()
}

/// Checks `model` at the defaults against its tight run, printing the errors.
fn meets_the_tolerance(label: &str, model: &Model) {
    let a = simulate(model, &defaults());
    let r = simulate(model, &tight());
    assert_eq!(a.status, Status::Ok, "{label}");
    assert_eq!(r.status, Status::Ok, "{label} (reference)");
    // The tight run must be a different, finer integration.
    assert!(r.stats.steps > 2 * a.stats.steps, "{label}: {:?}", r.stats);
    let mut line = String::new();
    for (m, (err, bound)) in METRICS.iter().zip(errors(&a.metrics, &r.metrics)) {
        let name = m.name;
        assert!(
            err <= bound,
            "{label}: {name} off by {err:.2e} (bound {bound:e}): {:?} vs reference {:?}",
            a.metrics,
            r.metrics
        );
        line += &format!(" {name} {err:.1e}");
    }
    println!(
        "{label}: steps {} (tight {}):{line}",
        a.stats.steps, r.stats.steps
    );
}

#[test]
fn every_metric_is_within_1e_4_of_a_tight_run_at_2_4_and_8_links() {
    // Measured: ≤ 1e-8 at N = 2, ≤ 5.9e-6 at N = 4 (mean_vt, CoT), ≤ 2.9e-5
    // at N = 8 (slip_rms; saturated_fraction 4.8e-5 absolute).
    for links in [2, 4, 8] {
        meets_the_tolerance(&format!("N={links}"), &Model::with_links(links));
    }
}

/// The module (N = 2) at a corner of the paper's box (mm, N/mm, kg), with
/// the equality `2·h2 = lm0 + ls0` giving h2.
fn corner(h1: f64, w: f64, lm0: f64, ls0: f64, k: f64, m: f64) -> Model {
    let mut model = Model::with_links(2);
    let r = &mut model.robot;
    (r.h1, r.w, r.lm0, r.ls0, r.k, r.m) = (h1 / 1e3, w / 1e3, lm0 / 1e3, ls0 / 1e3, k * 1e3, m);
    r.h2 = (r.lm0 + r.ls0) / 2.0;
    assert!(r.h2 <= r.h1 / 2.0, "not a feasible corner: {r:?}");
    assert!(r.equality_residual().abs() < 1e-15);
    model
}

#[test]
fn every_metric_is_within_1e_4_of_a_tight_run_at_corners_of_the_design_box() {
    // Box: h1 75–150, w 15–30, lm0 30–80, ls0 7.9–25 mm, k 0.04–1 N/mm,
    // m 0.06–0.12 kg; h2 = (lm0 + ls0)/2 ≤ h1/2 rules out lm0 = 80 at
    // h1 = 75. The first four are the hardest of the 24 corners of a
    // half-fraction that were measured (wide, short-muscled and stiff:
    // 8.0e-5, 5.1e-5, 5.3e-5 and 7.8e-5 on mean_vt, net_speed or work, with
    // 8 000–12 000 steps); the other four cover the remaining bounds
    // (measured ≤ 1.6e-6).
    let corners = [
        (75.0, 30.0, 30.0, 7.9, 1.0, 0.06),
        (75.0, 30.0, 30.0, 25.0, 1.0, 0.12),
        (150.0, 30.0, 30.0, 7.9, 1.0, 0.12),
        (150.0, 30.0, 30.0, 25.0, 1.0, 0.06),
        (75.0, 15.0, 30.0, 7.9, 0.04, 0.06),
        (150.0, 15.0, 80.0, 25.0, 1.0, 0.06),
        (150.0, 30.0, 80.0, 7.9, 0.04, 0.12),
        (150.0, 30.0, 30.0, 7.9, 0.04, 0.06),
    ];
    for (h1, w, lm0, ls0, k, m) in corners {
        let label = format!("h1 {h1} w {w} lm0 {lm0} ls0 {ls0} k {k} m {m}");
        meets_the_tolerance(&label, &corner(h1, w, lm0, ls0, k, m));
    }
}

fn module_with(f: impl Fn(&mut Model)) -> Model {
    let mut m = Model::with_links(2);
    f(&mut m);
    m
}

#[test]
fn the_friction_regularisation_is_converged() {
    // ε = 1 µm/s (the default) against 0.1 µm/s, each at the default
    // tolerances: the module's mean_vt to 5e-4.
    let a = simulate(&module_with(|_| {}), &defaults());
    let b = simulate(&module_with(|m| m.ground.eps = 1e-7), &defaults());
    assert!(a.status.is_ok() && b.status.is_ok());
    let rel = (a.metrics.mean_vt - b.metrics.mean_vt).abs() / b.metrics.mean_vt.abs();
    println!(
        "mean_vt at ε = 1e-6: {}, at 1e-7: {} (rel {rel:.2e})",
        a.metrics.mean_vt, b.metrics.mean_vt
    );
    assert!(
        rel < 5e-4,
        "mean_vt {} at ε = 1e-6 vs {} at 1e-7 ({rel:.2e})",
        a.metrics.mean_vt,
        b.metrics.mean_vt
    );
}

fn steps(model: &Model) -> u64 {
    let o = simulate(model, &defaults());
    assert!(o.status.is_ok(), "{:?}", o.status);
    o.stats.steps
}

fn within(factor: f64, a: u64, b: u64) -> bool {
    let (a, b) = (a as f64, b as f64);
    a <= factor * b && b <= factor * a
}

#[test]
fn the_step_count_does_not_follow_the_stiffness() {
    // ε over four decades changes the fast friction mode 1e4-fold (RK4's
    // step would follow it); the stiff integrator's steps must not. They
    // do grow a little (measured 1 133 → 2 961): a sharper stick–slip
    // transition (its width in time ∝ ε) takes more steps to follow, now
    // that the steps are set by the error test rather than the 1-ms grid
    // (which set both near 4 000 before).
    let coarse = steps(&module_with(|m| m.ground.eps = 1e-3));
    let fine = steps(&module_with(|m| m.ground.eps = 1e-7));
    println!("accepted steps: ε = 1e-3: {coarse}, ε = 1e-7: {fine}");
    assert!(
        within(4.0, coarse, fine),
        "ε = 1e-3: {coarse}, 1e-7: {fine}"
    );
    let kd = Model::default().control.kd;
    let base = steps(&module_with(|_| {}));
    for factor in [0.1, 10.0] {
        let s = steps(&module_with(|m| m.control.kd = factor * kd));
        println!("accepted steps: kd × {factor}: {s}, default: {base}");
        assert!(within(2.0, s, base), "kd × {factor}: {s} vs {base}");
    }
}

/// The bits of an outcome: status, every metric (NaN included) and stats.
fn bits(
    o: &Outcome,
) -> (
    String,
    [u64; pamsnake::metrics::METRICS.len()],
    Option<u64>,
    [u64; 3],
) {
    (
        o.status.name().to_string(),
        o.metrics.values().map(f64::to_bits),
        o.status.at().map(f64::to_bits),
        [
            o.stats.steps,
            o.stats.rejected_steps,
            o.stats.rhs_evaluations,
        ],
    )
}

/// A mixed batch: random designs from the box at 2–5 links over 0.4 s, some
/// with RK4 (one in two of those diverging), some out of steps.
fn batch() -> Vec<Scenario> {
    let mut rng = Rng::new(2026);
    (0..20)
        .map(|i| {
            let mut s = Scenario::with_links(2 + i % 4);
            let r = &mut s.model.robot;
            loop {
                let (h1, lm0, ls0) = (
                    rng.range(0.075, 0.150),
                    rng.range(0.030, 0.080),
                    rng.range(0.0079, 0.025),
                );
                if (lm0 + ls0) / 2.0 <= h1 / 2.0 {
                    (r.h1, r.lm0, r.ls0, r.h2) = (h1, lm0, ls0, (lm0 + ls0) / 2.0);
                    break;
                }
            }
            r.w = rng.range(0.015, 0.030);
            r.k = rng.range(40.0, 1000.0);
            r.m = rng.range(0.06, 0.12);
            s.sim.duration = 0.4;
            s.sim.settle = 0.1;
            match i % 7 {
                3 => s.sim.max_steps = 50,
                5 | 6 => {
                    // At the old ε; a step of 50 ms blows up (20 ms stays finite,
                    // if wrong: the saturated friction and chains bound it).
                    s.sim.integrator = Integrator::Rk4;
                    s.model.ground.eps = 1e-3;
                    s.sim.dt = StepRule::Fixed(if i % 7 == 5 { 1e-4 } else { 0.05 });
                }
                _ => {}
            }
            s
        })
        .collect()
}

#[test]
fn results_are_bit_identical_run_to_run_and_through_the_cpu_backend() {
    let batch = batch();
    let alone: Vec<Outcome> = batch.iter().map(|s| simulate(&s.model, &s.sim)).collect();
    // The same design twice.
    for (s, o) in batch.iter().zip(&alone) {
        assert_eq!(bits(&simulate(&s.model, &s.sim)), bits(o));
    }
    let statuses: Vec<&str> = alone.iter().map(|o| o.status.name()).collect();
    println!("statuses: {statuses:?}");
    for status in ["ok", "step_limit", "diverged"] {
        assert!(statuses.contains(&status), "{statuses:?}");
    }
    let perm = Rng::new(7).permutation(batch.len());
    for threads in [1, 2] {
        let mut cpu = CpuEvaluator::new(Some(threads), Isa::widest());
        let whole = cpu.evaluate(&batch, &mut |_| {}).unwrap();
        for (i, o) in whole.iter().enumerate() {
            assert_eq!(bits(o), bits(&alone[i]), "{threads} thread(s): design {i}");
        }
        // Permuted.
        let shuffled: Vec<Scenario> = perm.iter().map(|&i| batch[i].clone()).collect();
        let out = cpu.evaluate(&shuffled, &mut |_| {}).unwrap();
        for (k, &i) in perm.iter().enumerate() {
            assert_eq!(
                bits(&out[k]),
                bits(&alone[i]),
                "{threads} thread(s): design {i} permuted"
            );
        }
        // Split in uneven parts.
        let mut split = Vec::new();
        for part in [&batch[..1], &batch[1..9], &batch[9..]] {
            split.extend(cpu.evaluate(part, &mut |_| {}).unwrap());
        }
        for (i, o) in split.iter().enumerate() {
            assert_eq!(
                bits(o),
                bits(&alone[i]),
                "{threads} thread(s): design {i} split"
            );
        }
    }
}

#[test]
fn a_design_out_of_steps_reports_step_limit_with_nan_metrics() {
    let model = Model::with_links(2);
    let o = simulate(
        &model,
        &SimSettings {
            max_steps: 50,
            ..defaults()
        },
    );
    let Status::StepLimit { at } = o.status else {
        panic!("expected step_limit, got {:?}", o.status)
    };
    assert_eq!(o.status.name(), "step_limit");
    // Steps land on every 1 ms sample: 50 attempts cannot pass 50 ms.
    assert!(at > 0.0 && at <= 0.05 + 1e-12, "stopped at {at} s");
    assert!(
        o.stats.steps + o.stats.rejected_steps <= 50,
        "{:?}",
        o.stats
    );
    assert!(
        o.metrics.values().iter().all(|x| x.is_nan()),
        "{:?}",
        o.metrics
    );
    // The limit is exact: a run that needs A attempts passes with
    // max_steps = A and stops with A − 1.
    let short = SimSettings {
        duration: 0.5,
        settle: 0.1,
        ..SimSettings::default()
    };
    let full = simulate(&model, &short);
    assert!(full.status.is_ok());
    let attempts = full.stats.steps + full.stats.rejected_steps;
    let enough = simulate(
        &model,
        &SimSettings {
            max_steps: attempts,
            ..short.clone()
        },
    );
    assert_eq!(bits(&enough), bits(&full));
    let one_short = simulate(
        &model,
        &SimSettings {
            max_steps: attempts - 1,
            ..short
        },
    );
    assert!(
        matches!(one_short.status, Status::StepLimit { .. }),
        "{:?} after {attempts} − 1 attempts",
        one_short.status
    );
    assert!(one_short.metrics.values().iter().all(|x| x.is_nan()));
}
