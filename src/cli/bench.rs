//! `pamsnake bench`: whole designs per second and design-steps per second
//! (designs × accepted steps ÷ seconds, friction and control on, upload
//! and readback included) per backend, lane width and integrator, by wall
//! time and, for the CPU, by the process's on-CPU time (what a core did,
//! whatever else the machine ran). Compare ratios within one run: machines
//! here are shared.

use std::time::Instant;

use super::backend_args::Actuators;
use crate::backends::cpu::{isa, CpuEvaluator, Isa};
use crate::backends::gpu::GpuEvaluator;
use crate::backends::{Evaluator, Precision};
use crate::integration::{Integrator, Schedule};
use crate::model::Actuator;
use crate::scenario::Scenario;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Link counts to measure.
    #[arg(long, value_delimiter = ',', default_value = "2,4,8,16")]
    pub links: Vec<usize>,
    /// Designs per batch (a GPU needs tens of thousands to fill up).
    #[arg(long, default_value_t = 32, allow_hyphen_values = true)]
    pub batch: usize,
    /// Simulated seconds per design with the stiff integrator (settling for
    /// a quarter of it).
    #[arg(long = "duration-s", default_value_t = 4.0, allow_hyphen_values = true)]
    pub duration_s: f64,
    /// Simulated seconds per design with RK4, whose steps at the default
    /// ε are ~1e-7 s: its designs/s is extrapolated to --duration-s from
    /// this shorter run (0 leaves RK4 out).
    #[arg(long = "rk4-duration-s", default_value_t = 0.02)]
    pub rk4_duration_s: f64,
    /// Print a JSON list of results.
    #[arg(long)]
    pub json: bool,
    /// Measure only this CPU lane width (auto, 1, 2, 4, 8); by default
    /// every width the CPU runs on one thread, and the widest on all.
    #[arg(long, value_parser = isa::parse_lanes)]
    pub lanes: Option<Isa>,
    /// The actuators to measure: the PD law, the pneumatic muscles, or
    /// both, the paper's module first in each.
    #[arg(long, value_enum, default_value = "both")]
    pub actuator: Actuators,
}

#[derive(serde::Serialize)]
struct Row {
    backend: String,
    precision: &'static str,
    threads: Option<usize>,
    /// The CPU's instruction set and lanes (None on a GPU).
    isa: Option<&'static str>,
    lanes: Option<usize>,
    device: String,
    integrator: &'static str,
    /// `pd` or `pneumatic`.
    actuator: &'static str,
    links: usize,
    batch: usize,
    /// Simulated seconds per design in this run.
    measured_duration_s: f64,
    /// Accepted steps over the batch.
    steps: u64,
    /// Accepted steps and right-hand sides (linearisations, Newton's net
    /// forces, the samples' probes) per design (the stiff integrator's
    /// cost drivers; for RK4, of the measured run).
    steps_per_design: f64,
    rhs_per_design: f64,
    wall_s: f64,
    /// On-CPU seconds of the process (CPU backend; None on a GPU).
    cpu_s: Option<f64>,
    /// Per wall second.
    design_steps_per_s: f64,
    /// Whole designs of `--duration-s` per second (for RK4, extrapolated
    /// from the measured run by the step count of a whole design).
    designs_per_s: f64,
    /// Per on-CPU second: per core busy (CPU backend).
    designs_per_cpu_s: Option<f64>,
    /// CPU lanes: the share of the lanes' evaluations that a running design
    /// needed (the rest ran masked).
    lane_use: Option<f64>,
}

/// On-CPU seconds of this process so far (user + system, all threads).
fn cpu_seconds() -> f64 {
    // SAFETY: getrusage writes the struct it is given.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) };
    let s = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    s(u.ru_utime) + s(u.ru_stime)
}

fn batch(
    links: usize,
    count: usize,
    duration: f64,
    integrator: Integrator,
    actuator: Actuator,
) -> Vec<Scenario> {
    (0..count)
        .map(|i| {
            let mut s = Scenario::with_links(links);
            s.model.actuator = actuator;
            // Slightly different designs, so no two lanes are identical.
            s.model.robot.k *= 1.0 + 1e-3 * (i % 17) as f64;
            s.sim.integrator = integrator;
            s.sim.duration = duration;
            s.sim.settle = (duration / 4.0 / s.sim.sample_s).round() * s.sim.sample_s;
            s
        })
        .collect()
}

pub fn run(args: Args) -> anyhow::Result<()> {
    if args.batch == 0
        || !(args.duration_s > 0.0)
        || !(args.rk4_duration_s >= 0.0)
        || args.links.iter().any(|&n| n < 2)
    {
        return Err(super::BadInput(
            "--batch and --duration-s must be positive, --rk4-duration-s not negative and every --links at least 2".into(),
        )
        .into());
    }
    for &n in &args.links {
        crate::limits::check_links("--links", n as u64).map_err(super::BadInput)?;
        crate::limits::check_batch_memory("--batch", args.batch as u64, n)
            .map_err(super::BadInput)?;
    }
    // Every batch must make valid designs (whole samples in the window, …),
    // checked before anything is measured.
    for &links in &args.links {
        for (integrator, flag, duration) in [
            (Integrator::Stiff, "--duration-s", args.duration_s),
            (Integrator::Rk4, "--rk4-duration-s", args.rk4_duration_s),
        ] {
            if integrator == Integrator::Rk4 && duration == 0.0 {
                continue;
            }
            if !duration.is_finite() {
                return Err(super::BadInput(format!(
                    "{flag} must be a finite number of seconds, not {duration}"
                ))
                .into());
            }
            if let Err((_, why)) = batch(links, 1, duration, integrator, Actuator::Pd)[0].validate()
            {
                return Err(super::BadInput(format!(
                    "{flag} {duration} does not make a valid design: {why}"
                ))
                .into());
            }
        }
    }
    // Rough cost: the CPU passes (one thread, then all) dominate.
    let design_steps: f64 = args
        .links
        .iter()
        .map(|&n| args.batch as f64 * args.duration_s / 1e-4 * (n * n) as f64 / 4.0)
        .sum();
    let expected_s = design_steps / 2e6 * 2.0;
    if expected_s > 3600.0 {
        errln!(
            "warning: this bench simulates {:.2e} design-steps and may take about {:.0} hours; Ctrl-C stops it",
            design_steps,
            expected_s / 3600.0
        );
    }
    // (backend, evaluator, threads, lane width)
    type Entry = (String, Box<dyn Evaluator>, Option<usize>, Option<Isa>);
    let mut evaluators: Vec<Entry> = Vec::new();
    let widths = match args.lanes {
        Some(isa) => vec![isa],
        None => Isa::supported(),
    };
    for &isa in &widths {
        let one = CpuEvaluator::new(Some(1), isa);
        evaluators.push(("cpu".into(), Box::new(one), Some(1), Some(isa)));
    }
    let all = CpuEvaluator::new(None, widths[0]);
    let threads = all.threads();
    if threads > 1 {
        evaluators.push(("cpu".into(), Box::new(all), Some(threads), Some(widths[0])));
    }
    for p in [Precision::F64, Precision::F32] {
        match GpuEvaluator::new(p, false) {
            Ok(g) => evaluators.push(("gpu".into(), Box::new(g), None, None)),
            Err(e) => errln!("skipping gpu {}: {e}", p.name()),
        }
    }
    let mut rows = Vec::new();
    for &links in &args.links {
        for (integrator, actuator) in [Integrator::Stiff, Integrator::Rk4]
            .into_iter()
            .flat_map(|i| args.actuator.list().into_iter().map(move |a| (i, a)))
        {
            let duration = match integrator {
                Integrator::Stiff => args.duration_s,
                Integrator::Rk4 if args.rk4_duration_s > 0.0 => args.rk4_duration_s,
                Integrator::Rk4 => continue,
            };
            let mut designs = batch(links, args.batch, duration, integrator, actuator);
            // RK4's steps for one whole design of --duration-s.
            let whole = batch(links, 1, args.duration_s, integrator, actuator);
            let whole_steps = Schedule::new(&whole[0].model, &whole[0].sim).n_steps as f64;
            for (name, e, threads, isa) in evaluators.iter_mut() {
                let gpu = name == "gpu";
                if gpu && (integrator == Integrator::Rk4 || links > crate::backends::gpu::MAX_LINKS)
                {
                    continue;
                }
                if e.precision() == Precision::F32 {
                    // The f32 kernel serves ε ≥ F32_MIN_EPS.
                    for s in &mut designs {
                        s.model.ground.eps =
                            s.model.ground.eps.max(crate::backends::gpu::F32_MIN_EPS);
                    }
                }
                let (t, cpu0) = (Instant::now(), cpu_seconds());
                let out = match e.evaluate(&designs, &mut |_| {}) {
                    Ok(out) => out,
                    Err(err) => {
                        errln!("N={links} {name} {}: skipped: {err}", e.precision().name());
                        continue;
                    }
                };
                let wall = t.elapsed().as_secs_f64();
                let cpu_s = (!gpu).then(|| cpu_seconds() - cpu0);
                let steps: u64 = out.iter().map(|o| o.stats.steps).sum();
                let rhs: u64 = out.iter().map(|o| o.stats.rhs_evaluations).sum();
                let per_s = |seconds: f64| match integrator {
                    Integrator::Stiff => args.batch as f64 / seconds,
                    Integrator::Rk4 => steps as f64 / seconds / whole_steps,
                };
                let row = Row {
                    backend: name.clone(),
                    precision: e.precision().name(),
                    threads: *threads,
                    isa: isa.map(Isa::name),
                    lanes: isa.map(Isa::lanes),
                    device: e.device_name(),
                    integrator: integrator.name(),
                    actuator: actuator.name(),
                    links,
                    batch: args.batch,
                    measured_duration_s: duration,
                    steps,
                    steps_per_design: steps as f64 / args.batch as f64,
                    rhs_per_design: rhs as f64 / args.batch as f64,
                    wall_s: wall,
                    cpu_s,
                    design_steps_per_s: steps as f64 / wall,
                    designs_per_s: per_s(wall),
                    designs_per_cpu_s: cpu_s.map(per_s),
                    lane_use: e.lane_use(),
                };
                if !args.json {
                    let per_cpu = row
                        .designs_per_cpu_s
                        .map(|d| format!(" {d:>10.3e} designs/cpu-s"))
                        .unwrap_or_default();
                    let lane_use = row
                        .lane_use
                        .map(|u| format!(", lane use {:.0}%", 100.0 * u))
                        .unwrap_or_default();
                    outln!(
                        "N={:<2} {:<5} {:<9} {:<4} {} {:<40} {:>10.3e} designs/s{per_cpu} {:>10.3e} design-steps/s {:>7.0} steps/design {:>7.0} rhs/design ({} designs × {} s, {:.2} s{lane_use})",
                        row.links, row.integrator, row.actuator, row.backend, row.precision, row.device, row.designs_per_s, row.design_steps_per_s, row.steps_per_design, row.rhs_per_design, row.batch, row.measured_duration_s, row.wall_s
                    );
                }
                rows.push(row);
            }
        }
    }
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&rows)?);
    }
    Ok(())
}
