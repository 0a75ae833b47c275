//! The stiff integrator's error away from the defaults: 30 random designs
//! of the pneumatic studies' box (N = 2 and 4, 2 s;
//! `backends::check::random_batch_of`, seed 2026) at the default
//! tolerance against the same designs at rtol = atol = 1e-9, one line per
//! design (mean_vt's relative error, the worst metric's, steps at both
//! tolerances) and a count of mean_vt's errors beyond 1e-4, 1e-3 and 1e-2.
//! README "Accuracy away from the defaults" quotes it;
//! tests/pneumatic.rs bounds it.
//!
//! `cargo run --release --example pneumatic_accuracy [pd]` (`pd`: the same
//! designs with the PD law)
use pamsnake::backends::check::random_batch_of;
use pamsnake::backends::cpu::{CpuEvaluator, Isa};
use pamsnake::backends::Evaluator;
use pamsnake::metrics::METRICS;
use pamsnake::model::Actuator;

fn main() {
    let actuator = match std::env::args().nth(1).as_deref() {
        Some("pd") => Actuator::Pd,
        _ => Actuator::Pneumatic,
    };
    let mut batch = random_batch_of(2026, 30, &[2, 4], 2.0, &[actuator]);
    for s in &mut batch {
        s.sim.max_steps = 10_000_000;
    }
    let mut cpu = CpuEvaluator::new(None, Isa::widest());
    let loose = cpu.evaluate(&batch, &mut |_| {}).expect("the CPU runs");
    for s in &mut batch {
        (s.sim.rtol, s.sim.atol) = (1e-9, 1e-9);
    }
    let tight = cpu.evaluate(&batch, &mut |_| {}).expect("the CPU runs");
    let relative = |a: f64, b: f64| (a - b).abs() / b.abs().max(1e-12);
    let mut beyond = [0; 3];
    for (i, (a, b)) in loose.iter().zip(&tight).enumerate() {
        let (va, vb) = (a.metrics.values(), b.metrics.values());
        let (worst, name) = METRICS
            .iter()
            .enumerate()
            .filter(|(k, _)| vb[*k].is_finite())
            .map(|(k, m)| (relative(va[k], vb[k]), m.name))
            .fold((0.0, ""), |w, x| if x.0 > w.0 { x } else { w });
        let vt = relative(a.metrics.mean_vt, b.metrics.mean_vt);
        for (count, limit) in beyond.iter_mut().zip([1e-4, 1e-3, 1e-2]) {
            *count += usize::from(vt > limit);
        }
        println!(
            "{i:2} N={} {} mean_vt {:.5} mm/s, off {vt:.1e}; worst {name} {worst:.1e}; steps {} / {}",
            batch[i].model.robot.links,
            a.status.name(),
            b.metrics.mean_vt * 1e3,
            a.stats.steps,
            b.stats.steps
        );
    }
    println!(
        "mean_vt off by more than 1e-4: {}, 1e-3: {}, 1e-2: {} of {}",
        beyond[0],
        beyond[1],
        beyond[2],
        batch.len()
    );
}
