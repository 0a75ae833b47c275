//! `pamsnake simulate`: one scenario on the reference integrator.

use std::io::BufWriter;
use std::path::PathBuf;

use anyhow::Context;

use super::{create_file, BadInput};
use crate::backends::{self, BackendKind, Precision, Request};
use crate::integration::{simulate_from, Outcome, Schedule, Status};
use crate::report::{json, plot, trajectory::TrajectoryWriter, Snapshot};
use crate::scenario::Scenario;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Scenario file (TOML); the defaults (the paper's two-link module) without one.
    pub scenario: Option<PathBuf>,
    /// Override a key, e.g. `--set robot.links=4` (repeatable).
    #[arg(long = "set", value_name = "SECTION.KEY=VALUE")]
    pub set: Vec<String>,
    /// Write the trajectory to this CSV file.
    #[arg(long, value_name = "FILE.csv")]
    pub trajectory: Option<PathBuf>,
    /// Record a trajectory row every K steps (default 100).
    #[arg(long, value_name = "K", default_value_t = 100, value_parser = clap::value_parser!(u64).range(1..))]
    pub every: u64,
    /// Draw a figure like the paper's Figure 5 to this PNG file.
    #[arg(long, value_name = "FILE.png")]
    pub plot: Option<PathBuf>,
    /// Print the metrics as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
    /// Where to simulate: the f64 CPU reference (default), a GPU kernel, or
    /// auto (a hardware GPU if there is one). Trajectories and plots need cpu.
    #[arg(long, value_enum, default_value = "cpu")]
    pub backend: BackendKind,
    /// GPU kernel arithmetic (default f32 on a GPU).
    #[arg(long, value_enum)]
    pub precision: Option<Precision>,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let loaded = Scenario::load(args.scenario.as_deref(), &args.set)?;
    for w in &loaded.warnings {
        eprintln!("warning: {w}");
    }
    let scenario = loaded.scenario;
    let schedule = Schedule::new(&scenario.model, &scenario.sim);
    for w in [schedule.stiffness_warning(), schedule.cost_warning()]
        .into_iter()
        .flatten()
    {
        eprintln!("warning: {w}");
    }
    if args.backend != BackendKind::Cpu || args.precision == Some(Precision::F32) {
        if args.trajectory.is_some() || args.plot.is_some() {
            return Err(BadInput(
                "--trajectory and --plot come from the f64 reference: use --backend cpu".into(),
            )
            .into());
        }
        let request = Request {
            backend: args.backend,
            precision: args.precision,
            threads: None,
        };
        let (mut evaluator, note) = backends::open(request)?;
        if let Some(n) = note {
            eprintln!("{n}");
        }
        let outcome = evaluator
            .evaluate(std::slice::from_ref(&scenario), &mut |_| {})?
            .remove(0);
        report(&args, &scenario, &outcome);
        return Ok(());
    }
    let mut writer = match &args.trajectory {
        Some(p) => Some(TrajectoryWriter::new(
            BufWriter::new(create_file(p)?),
            scenario.model.robot.links,
        )?),
        None => None,
    };
    if let Some(p) = &args.plot {
        // Fail before a long simulation, not after it.
        create_file(p)?;
    }
    let mut snaps = Vec::new();
    let mut write_error = None;
    let initial = vec![0.0; 2 * scenario.model.robot.dofs()];
    let outcome = simulate_from(&scenario.model, &schedule, &initial, |n, t, y, dynamics| {
        let record = n % args.every == 0 || n == schedule.n_steps;
        if !record || (writer.is_none() && args.plot.is_none()) {
            return;
        }
        let snap = Snapshot::capture(t, y, dynamics);
        if let Some(w) = writer.as_mut() {
            if let Err(e) = w.write(&snap) {
                write_error.get_or_insert(e);
            }
        }
        if args.plot.is_some() {
            snaps.push(snap);
        }
    });
    if let (Some(e), Some(p)) = (write_error, &args.trajectory) {
        return Err(BadInput(format!("cannot write {}: {e}", p.display())).into());
    }
    if let (Some(w), Some(p)) = (writer, &args.trajectory) {
        w.finish()
            .map_err(|e| BadInput(format!("cannot write {}: {e}", p.display())))?;
    }
    if let Some(p) = &args.plot {
        plot::simulation_figure(p, &snaps)
            .map_err(|e| anyhow::anyhow!("{e}"))
            .with_context(|| format!("cannot draw {}", p.display()))?;
    }
    report(&args, &scenario, &outcome);
    Ok(())
}

fn report(args: &Args, scenario: &Scenario, outcome: &Outcome) {
    if args.json {
        println!("{}", json::outcome(outcome));
    } else {
        print_summary(scenario, outcome);
    }
}

fn print_summary(s: &Scenario, o: &Outcome) {
    let r = &s.model.robot;
    let sch = &o.schedule;
    println!(
        "{}-link robot: h1 {} mm, h2 {} mm, w {} mm, lm0 {} mm, ls0 {} mm, k {} N/mm, m {} kg",
        r.links,
        r.h1 * 1e3,
        r.h2 * 1e3,
        r.w * 1e3,
        r.lm0 * 1e3,
        r.ls0 * 1e3,
        r.k / 1e3,
        r.m
    );
    println!(
        "RK4: dt = {:.4e} s ({} steps, dt·λ = {:.3}, λ = {:.0} 1/s), sampled from t = {} s to {} s",
        sch.dt,
        sch.n_steps,
        sch.dt * sch.lambda,
        sch.lambda,
        s.sim.settle,
        s.sim.duration
    );
    match o.status {
        Status::Ok => println!("status: ok"),
        Status::Diverged { at } => {
            println!("status: DIVERGED at t = {at} s (no metrics)");
            return;
        }
    }
    let m = &o.metrics;
    let rows = [
        ("mean_vt", m.mean_vt * 1e3, "mm/s"),
        ("peak_vt", m.peak_vt * 1e3, "mm/s"),
        ("net_speed", m.net_speed * 1e3, "mm/s"),
        ("slip_rms", m.slip_rms * 1e3, "mm/s"),
        ("work", m.work, "J"),
        ("cost_of_transport", m.cost_of_transport, ""),
        ("max_tension", m.max_tension, "N"),
        ("max_contraction", m.max_contraction * 100.0, "% of lm0"),
        (
            "saturated_fraction",
            m.saturated_fraction * 100.0,
            "% of samples",
        ),
    ];
    for (name, v, unit) in rows {
        println!("  {name:<19} {v:>12.5} {unit}");
    }
}
