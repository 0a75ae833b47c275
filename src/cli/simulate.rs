//! `pamsnake simulate`: one scenario on the reference integrator.

use std::io::BufWriter;
use std::path::PathBuf;

use anyhow::Context;

use super::{create_file, BadInput};
use crate::backends::{self, BackendKind, Precision, Request};
use crate::integration::{simulate, Integrator, Outcome, SampleGrid, Schedule, StepRule};
use crate::metrics::METRICS;
use crate::report::animation::{self, Timing};
use crate::report::trajectory::{simulate_recording, TrajectoryWriter};
use crate::report::{json, plot};
use crate::scenario::Scenario;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Scenario file (TOML); the defaults (the paper's two-link module) without one.
    pub scenario: Option<PathBuf>,
    /// Override a key, e.g. `--set robot.links=4` (repeatable).
    #[arg(long = "set", value_name = "SECTION.KEY=VALUE")]
    pub set: Vec<String>,
    /// A run folder for everything: trajectory.csv, simulation.png (and
    /// .svg), animation.gif, metrics.json and report.html (the other file
    /// options then default into it).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// With --out: write into a folder that holds files pamsnake did not
    /// write, or another kind of run.
    #[arg(long)]
    pub force: bool,
    /// Write the trajectory to this CSV file.
    #[arg(long, value_name = "FILE.csv")]
    pub trajectory: Option<PathBuf>,
    /// Record a trajectory row every K samples (stiff) or K steps (rk4) (default 100).
    #[arg(long, value_name = "K", default_value_t = 100, value_parser = clap::value_parser!(u64).range(1..))]
    pub every: u64,
    /// Draw a figure like the paper's Figure 5 to this PNG file (and an
    /// SVG of the same name beside it).
    #[arg(long, value_name = "FILE.png", value_parser = png_path)]
    pub plot: Option<PathBuf>,
    /// Draw the robot in motion to this animated GIF: links, chains
    /// coloured by state (or pressure), the centre of mass trail, a time
    /// and speed readout.
    #[arg(long, value_name = "FILE.gif", value_parser = gif_path)]
    pub animate: Option<PathBuf>,
    /// Frames per second of --animate (1 to 50; default 20, or 10 for
    /// --out's animation).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=50))]
    pub fps: Option<u32>,
    /// Simulated seconds per second shown by --animate (default 1, real
    /// time; --out's animation plays the run in about 6 s).
    #[arg(long, allow_hyphen_values = true, value_parser = super::seconds("--speedup"))]
    pub speedup: Option<f64>,
    /// Print the metrics as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
    /// Rerun with rtol/100, sample_s/2 and ε/10 and print each metric's
    /// relative change, flagging any above 1e-3.
    #[arg(long)]
    pub converge: bool,
    /// Where to simulate: the f64 CPU reference (default), a GPU kernel, or
    /// auto (a hardware GPU if there is one). Trajectories and plots need cpu.
    #[arg(long, value_enum, default_value = "cpu")]
    pub backend: BackendKind,
    /// GPU kernel arithmetic (default f64; f32 serves ε ≥ 0.01 mm/s).
    #[arg(long, value_enum)]
    pub precision: Option<Precision>,
    /// Run the design in the CPU lane engine at this width (auto, 1, 2, 4,
    /// 8) instead of the scalar reference; the metrics are the same bits.
    #[arg(long, value_parser = crate::backends::cpu::isa::parse_lanes)]
    pub lanes: Option<crate::backends::cpu::Isa>,
}

/// `--plot`'s file: a PNG (the SVG beside it takes the same name), refused
/// before anything is simulated or written.
fn png_path(s: &str) -> Result<PathBuf, String> {
    with_extension(
        s,
        "png",
        "--plot draws a PNG (and an SVG of the same name beside it)",
    )
}

/// `--animate`'s file: a GIF.
fn gif_path(s: &str) -> Result<PathBuf, String> {
    with_extension(s, "gif", "--animate draws an animated GIF")
}

/// `s` as a path if it ends in `.ext` (any case), else what `draws` and
/// which file to name.
fn with_extension(s: &str, ext: &str, draws: &str) -> Result<PathBuf, String> {
    let p = PathBuf::from(s);
    match p.extension().and_then(|e| e.to_str()) {
        Some(e) if e.eq_ignore_ascii_case(ext) => Ok(p),
        _ => Err(format!("{draws}: name a .{ext} file, not {s:?}")),
    }
}

fn gcd(a: u64, b: u64) -> u64 {
    if b == 0 {
        a
    } else {
        gcd(b, a % b)
    }
}

pub fn run(mut args: Args) -> anyhow::Result<()> {
    let loaded = Scenario::load(args.scenario.as_deref(), &args.set)?;
    if args.force && args.out.is_none() {
        return Err(BadInput("--force is for --out DIR (a run folder)".into()).into());
    }
    if let Some(dir) = args.out.clone() {
        crate::store::check_out_dir(&dir, args.force, crate::store::RunKind::Simulate)
            .map_err(BadInput)?;
        if args.backend != BackendKind::Cpu || args.lanes.is_some() || args.converge {
            return Err(BadInput(
                "--out records the scalar f64 reference's trajectory, figure and animation: leave out --backend, --lanes and --converge".into(),
            )
            .into());
        }
        std::fs::create_dir_all(&dir)
            .map_err(|e| BadInput(format!("cannot create {}: {e}", dir.display())))?;
        let info = serde_json::json!({
            "program": "pamsnake",
            "command": "simulate",
            "version": env!("CARGO_PKG_VERSION"),
        });
        crate::store::write_json(&dir, "run.json", &info).map_err(BadInput)?;
        args.trajectory
            .get_or_insert_with(|| dir.join("trajectory.csv"));
        args.plot.get_or_insert_with(|| dir.join("simulation.png"));
        if loaded.scenario.sim.integrator == Integrator::Stiff && args.animate.is_none() {
            args.animate = Some(dir.join("animation.gif"));
            let t = crate::report::animation::report_timing(loaded.scenario.sim.duration);
            args.fps.get_or_insert(t.fps);
            args.speedup.get_or_insert(t.speedup);
        }
    }
    if args.animate.is_none() && (args.fps.is_some() || args.speedup.is_some()) {
        return Err(BadInput(
            "--fps and --speedup time the animation: add --animate FILE.gif (or --out DIR)".into(),
        )
        .into());
    }
    for w in &loaded.warnings {
        errln!("warning: {w}");
    }
    let scenario = loaded.scenario;
    let svg = args.plot.as_ref().map(|p| p.with_extension("svg"));
    let mut outputs: Vec<(&str, &std::path::Path)> = Vec::new();
    if let Some(p) = &args.trajectory {
        outputs.push(("--trajectory", p));
    }
    if let (Some(p), Some(s)) = (&args.plot, &svg) {
        outputs.push(("--plot", p));
        outputs.push(("--plot's SVG", s));
    }
    if let Some(p) = &args.animate {
        outputs.push(("--animate", p));
    }
    crate::store::check_out_files(&outputs).map_err(BadInput)?;
    if args.animate.is_some() && scenario.sim.integrator != Integrator::Stiff {
        return Err(BadInput(
            "--animate draws the stiff integrator's samples (a fixed time grid): leave out `sim.integrator = \"rk4\"`".into(),
        )
        .into());
    }
    for w in cost_warnings(&scenario) {
        errln!("warning: {w}");
    }
    if args.converge {
        if args.backend != BackendKind::Cpu
            || args.trajectory.is_some()
            || args.plot.is_some()
            || args.animate.is_some()
        {
            return Err(BadInput(
                "--converge runs the f64 reference alone: leave out --backend, --trajectory, --plot and --animate".into(),
            )
            .into());
        }
        return converge(&args, &scenario);
    }
    if args.backend != BackendKind::Cpu
        || args.precision == Some(Precision::F32)
        || args.lanes.is_some()
    {
        if args.trajectory.is_some() || args.plot.is_some() || args.animate.is_some() {
            return Err(BadInput(
                "--trajectory, --plot and --animate come from the scalar f64 reference: use --backend cpu without --lanes".into(),
            )
            .into());
        }
        let request = Request {
            backend: args.backend,
            precision: args.precision,
            threads: None,
            lanes: args.lanes,
        };
        let (mut evaluator, note) = backends::open(request)?;
        if let Some(n) = note {
            errln!("{n}");
        }
        let outcome = evaluator
            .evaluate(std::slice::from_ref(&scenario), &mut |_| {})?
            .remove(0);
        if evaluator.precision() == Precision::F32 {
            errln!(
                "note: the f32 kernel ran with rtol and atol of at least {:e}",
                crate::backends::gpu::F32_TOLERANCE_FLOOR
            );
        }
        report(&args, &scenario, &outcome);
        return Ok(());
    }
    let mut writer = match &args.trajectory {
        Some(p) => Some(TrajectoryWriter::new(
            BufWriter::new(create_file(p)?),
            &scenario.model,
        )?),
        None => None,
    };
    if let Some(p) = &args.plot {
        // Fail before a long simulation, not after it.
        create_file(p)?;
    }
    if let Some(p) = &args.animate {
        create_file(p)?;
    }
    let recording = writer.is_some() || args.plot.is_some() || args.animate.is_some();
    let timing = Timing {
        fps: args.fps.unwrap_or(20),
        speedup: args.speedup.unwrap_or(1.0),
    };
    let sample_s = scenario.sim.sample_s;
    // Frames every `frame` samples; the trajectory and the plot every
    // `args.every`: record at both (their gcd) and pick.
    let frame = args.animate.as_ref().map(|_| timing.every(sample_s));
    let every = match frame {
        Some(f) if writer.is_some() || args.plot.is_some() => gcd(f, args.every),
        Some(f) => f,
        None => args.every,
    };
    let last = match scenario.sim.integrator {
        Integrator::Stiff => SampleGrid::new(&scenario.sim).last,
        Integrator::Rk4 => 0,
    };
    let mut snaps = Vec::new();
    let mut frames = Vec::new();
    let mut write_error = None;
    let outcome = simulate_recording(&scenario, every, recording, |snap| {
        let k = if frame.is_some() {
            (snap.t / sample_s).round() as u64
        } else {
            0
        };
        if frame.is_some_and(|f| k.is_multiple_of(f)) {
            frames.push(snap.clone());
        }
        let wanted = frame.is_none() || k.is_multiple_of(args.every) || k == last;
        if !wanted {
            return;
        }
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
    if let Some(p) = &args.animate {
        animation::write_gif(p, &scenario.model, &frames, timing, sample_s)
            .map_err(|e| anyhow::anyhow!("{e}"))
            .with_context(|| format!("cannot draw {}", p.display()))?;
        errln!(
            "{}: {} frames at {} fps, ×{:.3} real time",
            p.display(),
            frames.len(),
            timing.fps,
            timing.shown_speedup(sample_s)
        );
    }
    report(&args, &scenario, &outcome);
    if let Some(dir) = &args.out {
        let text = json::outcome(&outcome).to_string() + "\n";
        crate::store::write_atomic(dir, "metrics.json", text.as_bytes()).map_err(|e| {
            BadInput(format!(
                "cannot write {}: {e}",
                dir.join("metrics.json").display()
            ))
        })?;
        let page = page(dir, &scenario, &outcome)?;
        outln!("outputs in {} ({})", dir.display(), page.display());
    }
    Ok(())
}

/// report.html of `simulate --out`: the metrics table, the animation and
/// the figure, the scenario.
fn page(dir: &std::path::Path, s: &Scenario, o: &Outcome) -> anyhow::Result<PathBuf> {
    use crate::report::html;
    let rows: Vec<Vec<String>> = METRICS
        .iter()
        .map(|m| {
            let v = m.in_file_units(&o.metrics);
            vec![
                m.name.to_string(),
                if v.is_finite() {
                    format!("{v:.6}")
                } else {
                    "—".into()
                },
                m.unit.to_string(),
                m.meaning.to_string(),
            ]
        })
        .collect();
    let st = &o.stats;
    let sections = [
        html::Section {
            heading: format!("Metrics (status {})", o.status.name()),
            html: html::table(&["metric", "value", "unit", "meaning"], &rows)
                + &format!(
                    "<p>{} integrator: {} steps, {} rejected, {} right-hand sides.</p>",
                    st.integrator.name(),
                    st.steps,
                    st.rejected_steps,
                    st.rhs_evaluations
                ),
        },
        html::Section {
            heading: "Scenario".into(),
            html: html::pre(&s.to_toml()),
        },
    ];
    html::write(dir, "pamsnake simulate", &sections).map_err(|e| BadInput(e).into())
}

/// Warnings about a design's cost before it runs: RK4 beyond its stability
/// limit or with very many steps.
fn cost_warnings(s: &Scenario) -> Vec<String> {
    match s.sim.integrator {
        Integrator::Rk4 => {
            let schedule = Schedule::new(&s.model, &s.sim);
            [schedule.stiffness_warning(), schedule.cost_warning()]
                .into_iter()
                .flatten()
                .collect()
        }
        Integrator::Stiff => Vec::new(),
    }
}

/// The largest change of a metric under the tightened run that is still
/// called converged.
pub const CONVERGED: f64 = 1e-3;

/// `--converge`: the design at its settings and again with rtol/100,
/// sample_s/2 and ε/10; each metric's relative change (against a floor of
/// 1e-3 mm/s for speeds), flagged above [`CONVERGED`].
fn converge(args: &Args, s: &Scenario) -> anyhow::Result<()> {
    let base = simulate(&s.model, &s.sim);
    let mut tight = s.clone();
    tight.sim.rtol /= 100.0;
    tight.sim.atol /= 100.0;
    tight.sim.sample_s /= 2.0;
    tight.model.ground.eps /= 10.0;
    // Tighter tolerances take more steps: the tightened run's step budget
    // grows with them (rtol/100 costs about 100^(1/3) ≈ 5× the steps).
    tight.sim.max_steps = tight.sim.max_steps.saturating_mul(100);
    if tight.sim.integrator == Integrator::Rk4 {
        tight.sim.dt = match tight.sim.dt {
            StepRule::Fixed(dt) => StepRule::Fixed(dt / 2.0),
            StepRule::Auto => StepRule::Auto,
        };
    }
    let fine = simulate(&tight.model, &tight.sim);
    if !base.status.is_ok() || !fine.status.is_ok() {
        outln!(
            "status: {} at the settings, {} tightened: no comparison",
            base.status.name(),
            fine.status.name()
        );
        return Err(anyhow::anyhow!("the design did not simulate to the end"));
    }
    let rows = convergence_rows(&base, &fine);
    if args.json {
        let v: Vec<_> = rows
            .iter()
            .map(|r| {
                serde_json::json!({"metric": r.0, "value": json::finite(r.1), "tightened": json::finite(r.2),
                "relative_change": json::finite(r.3), "flagged": r.3 > CONVERGED})
            })
            .collect();
        outln!("{}", serde_json::Value::Array(v));
    } else {
        let eps = format!(
            "ε {:e} → {:e} mm/s",
            s.model.ground.eps * 1e3,
            tight.model.ground.eps * 1e3
        );
        match s.sim.integrator {
            Integrator::Stiff => outln!(
                "convergence: rtol {:e} → {:e}, sample_s {:e} → {:e} s, {eps}",
                s.sim.rtol,
                tight.sim.rtol,
                s.sim.sample_s,
                tight.sim.sample_s
            ),
            Integrator::Rk4 => outln!(
                "convergence: rk4's step {}, {eps}",
                match s.sim.dt {
                    StepRule::Fixed(dt) => format!("{dt:e} → {:e} s", dt / 2.0),
                    StepRule::Auto => "auto (it follows ε)".into(),
                }
            ),
        }
        outln!(
            "  {:<19} {:>14} {:>14} {:>10}",
            "metric",
            "value",
            "tightened",
            "change"
        );
        for (name, a, b, rel) in &rows {
            let flag = if *rel > CONVERGED {
                "  > 1e-3: NOT CONVERGED"
            } else {
                ""
            };
            outln!("  {name:<19} {a:>14.6e} {b:>14.6e} {rel:>10.2e}{flag}");
        }
    }
    if rows.iter().any(|r| r.3 > CONVERGED) {
        errln!("warning: some metrics changed by more than {CONVERGED:e} when the settings were tightened");
    }
    Ok(())
}

/// `(metric, value, tightened value, relative change)` in file units.
pub fn convergence_rows(base: &Outcome, fine: &Outcome) -> Vec<(&'static str, f64, f64, f64)> {
    METRICS
        .iter()
        .map(|m| {
            let (a, b) = ((m.get)(&base.metrics), (m.get)(&fine.metrics));
            let rel = m.relative_difference(a, b);
            (m.name, a * m.factor, b * m.factor, rel)
        })
        .collect()
}

fn report(args: &Args, scenario: &Scenario, outcome: &Outcome) {
    if args.json {
        outln!("{}", json::outcome(outcome));
    } else {
        print_summary(scenario, outcome);
    }
}

fn print_summary(s: &Scenario, o: &Outcome) {
    let r = &s.model.robot;
    outln!(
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
    let st = &o.stats;
    match st.rk4 {
        Some(sch) => outln!(
            "rk4: dt = {:.4e} s ({} steps, dt·λ = {:.3}, λ = {:.0} 1/s), sampled from t = {} s to {} s",
            sch.dt,
            sch.n_steps,
            sch.dt * sch.lambda,
            sch.lambda,
            s.sim.settle,
            s.sim.duration
        ),
        None => outln!(
            "stiff (ESDIRK 3(2)): rtol {:e}, atol {:e}: {} steps, {} rejected, {} right-hand sides; \
             samples every {} s from t = {} s to {} s",
            s.sim.rtol,
            s.sim.atol,
            st.steps,
            st.rejected_steps,
            st.rhs_evaluations,
            s.sim.sample_s,
            s.sim.settle,
            s.sim.duration
        ),
    }
    if let Some(at) = o.status.at() {
        outln!(
            "status: {} at t = {at} s (no metrics)",
            o.status.name().to_uppercase()
        );
        return;
    }
    outln!("status: ok");
    for m in &METRICS {
        let (name, v, unit) = (m.name, m.in_file_units(&o.metrics), m.unit);
        let v = m.display(v);
        outln!("  {name:<24} {v:>12} {unit:<5} {}", m.meaning);
    }
}
