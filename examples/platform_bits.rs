//! Prints every outcome of a fixed mixed batch to the bit, so that two
//! machines can be compared with `diff`: the model's arithmetic and its
//! transcendentals are the project's own (`src/real/`), so an x86_64 and an
//! aarch64 build must print the same lines (`.ci/aarch64` runs this under
//! qemu and diffs it against the native run). Before printing, it checks
//! that every lane width this CPU runs gives the scalar reference's bits.
//!
//! `cargo run --release --example platform_bits > bits.txt`
use pamsnake::backends::check::random_batch;
use pamsnake::backends::cpu::{CpuEvaluator, Isa};
use pamsnake::backends::Evaluator;
use pamsnake::integration::{simulate, Integrator, Outcome};
use pamsnake::scenario::Scenario;

/// Stiff designs of five link counts, some saturating, some poisoned, some
/// hitting step_limit (every sixteenth), and RK4 designs at ε = 1 mm/s.
fn batch() -> Vec<Scenario> {
    let mut stiff = random_batch(11, 40, &[2, 3, 5, 8, 16], 0.3);
    stiff[4].model.gait.amplitude = 1.2;
    stiff[9].model.robot.m = f64::NAN;
    stiff[13].model.ground.eps = f64::NAN;
    stiff[21].model.control.kp = 1e12;
    let mut rk4 = random_batch(31, 8, &[2, 3], 0.1);
    for s in &mut rk4 {
        s.sim.integrator = Integrator::Rk4;
        s.model.ground.eps = 1e-3;
    }
    stiff.extend(rk4);
    stiff
}

/// One line: the design's links, status, step statistics and every metric
/// as the hexadecimal bits of its f64.
fn line(i: usize, s: &Scenario, o: &Outcome) -> String {
    let bits: Vec<String> = o
        .metrics
        .values()
        .iter()
        .map(|x| format!("{:016x}", x.to_bits()))
        .collect();
    format!(
        "{i} N={} {:?} {:?} {}",
        s.model.robot.links,
        o.status,
        o.stats,
        bits.join(" ")
    )
}

fn main() {
    let batch = batch();
    let want: Vec<Outcome> = batch.iter().map(|s| simulate(&s.model, &s.sim)).collect();
    let lines: Vec<String> = (0..batch.len())
        .map(|i| line(i, &batch[i], &want[i]))
        .collect();
    for isa in Isa::supported() {
        let got = CpuEvaluator::new(Some(2), isa)
            .evaluate(&batch, &mut |_| {})
            .expect("the CPU backend evaluates the batch");
        for (i, o) in got.iter().enumerate() {
            assert_eq!(
                line(i, &batch[i], o),
                lines[i],
                "{isa}: design {i} differs from the scalar reference"
            );
        }
        eprintln!("{isa}: every design equals the scalar reference to the bit");
    }
    for l in lines {
        println!("{l}");
    }
}
