//! `pamsnake bench`: design-steps per second (designs × RK4 steps ÷ wall
//! seconds, friction and control on, upload and readback included) per
//! backend. Compare ratios within one run: machines here are shared.

use std::time::Instant;

use crate::backends::cpu::CpuEvaluator;
use crate::backends::gpu::GpuEvaluator;
use crate::backends::{Evaluator, Precision};
use crate::integration::Schedule;
use crate::model::Gait;
use crate::scenario::Scenario;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Link counts to measure.
    #[arg(long, value_delimiter = ',', default_value = "2,4,8,16")]
    pub links: Vec<usize>,
    /// Designs per batch (a GPU needs tens of thousands to fill up).
    #[arg(long, default_value_t = 256, allow_hyphen_values = true)]
    pub batch: usize,
    /// Simulated seconds per design.
    #[arg(long = "duration-s", default_value_t = 0.2, allow_hyphen_values = true)]
    pub duration_s: f64,
    /// Print a JSON list of results.
    #[arg(long)]
    pub json: bool,
}

#[derive(serde::Serialize)]
struct Row {
    backend: String,
    precision: &'static str,
    threads: Option<usize>,
    device: String,
    links: usize,
    batch: usize,
    steps: u64,
    wall_s: f64,
    design_steps_per_s: f64,
}

fn batch(links: usize, count: usize, duration: f64) -> Vec<Scenario> {
    (0..count)
        .map(|i| {
            let mut s = Scenario::default();
            s.model.robot.links = links;
            s.model.gait = Gait::for_links(links);
            // Slightly different designs, so no two lanes are identical.
            s.model.robot.k *= 1.0 + 1e-3 * (i % 17) as f64;
            s.sim.duration = duration;
            s.sim.settle = duration / 4.0;
            s
        })
        .collect()
}

pub fn run(args: Args) -> anyhow::Result<()> {
    if args.batch == 0 || !(args.duration_s > 0.0) || args.links.iter().any(|&n| n < 2) {
        return Err(super::BadInput(
            "--batch and --duration-s must be positive and every --links at least 2".into(),
        )
        .into());
    }
    if !args.duration_s.is_finite() {
        return Err(super::BadInput(format!(
            "--duration-s must be a finite number of seconds, not {}",
            args.duration_s
        ))
        .into());
    }
    for &n in &args.links {
        crate::limits::check_links("--links", n as u64).map_err(super::BadInput)?;
        crate::limits::check_batch_memory("--batch", args.batch as u64, n)
            .map_err(super::BadInput)?;
    }
    // Rough cost: the CPU passes (one thread, then all) dominate.
    let design_steps: f64 = args
        .links
        .iter()
        .map(|&n| args.batch as f64 * args.duration_s / 1e-4 * (n * n) as f64 / 4.0)
        .sum();
    let expected_s = design_steps / 2e6 * 2.0;
    if expected_s > 3600.0 {
        eprintln!(
            "warning: this bench simulates {:.2e} design-steps and may take about {:.0} hours; Ctrl-C stops it",
            design_steps,
            expected_s / 3600.0
        );
    }
    let mut evaluators: Vec<(String, Box<dyn Evaluator>, Option<usize>)> = Vec::new();
    let one = CpuEvaluator::new(Some(1));
    let all = CpuEvaluator::new(None);
    let threads = all.threads();
    evaluators.push(("cpu".into(), Box::new(one), Some(1)));
    evaluators.push(("cpu".into(), Box::new(all), Some(threads)));
    for p in [Precision::F32, Precision::F64] {
        match GpuEvaluator::new(p, false) {
            Ok(g) => evaluators.push(("gpu".into(), Box::new(g), None)),
            Err(e) => eprintln!("skipping gpu {}: {e}", p.name()),
        }
    }
    let mut rows = Vec::new();
    for &links in &args.links {
        let designs = batch(links, args.batch, args.duration_s);
        let steps: u64 = designs
            .iter()
            .map(|s| Schedule::new(&s.model, &s.sim).n_steps)
            .sum();
        for (name, e, threads) in evaluators.iter_mut() {
            if links > crate::backends::gpu::MAX_LINKS && name == "gpu" {
                continue;
            }
            let t = Instant::now();
            let out = e.evaluate(&designs, &mut |_| {})?;
            let wall = t.elapsed().as_secs_f64();
            std::hint::black_box(out);
            let row = Row {
                backend: name.clone(),
                precision: e.precision().name(),
                threads: *threads,
                device: e.device_name(),
                links,
                batch: args.batch,
                steps,
                wall_s: wall,
                design_steps_per_s: steps as f64 / wall,
            };
            if !args.json {
                println!(
                    "N={:<2} {:<4} {} {:<28} {:>10.3e} design-steps/s ({} designs, {:.2e} steps, {:.2} s)",
                    row.links, row.backend, row.precision, row.device, row.design_steps_per_s, row.batch, row.steps as f64, row.wall_s
                );
            }
            rows.push(row);
        }
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
    }
    Ok(())
}
