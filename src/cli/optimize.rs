//! `pamsnake optimize`: the paper's design optimisation, or any study file.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use super::backend_args::BackendArgs;
use super::BadInput;
use crate::report::study as out;
use crate::search::run::{run, Evaluated, Progress, SearchCheckpoint, SearchError};
use crate::search::study::Study;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Study file (TOML: a scenario plus a search table); the built-in paper study
    /// (sweeps/paper-table1.toml) without one.
    pub study: Option<PathBuf>,
    /// Override a key, e.g. `--set robot.links=4` or `--set search.generations=10`.
    #[arg(long = "set", value_name = "SECTION.KEY=VALUE")]
    pub set: Vec<String>,
    /// Output folder (default: a new folder under runs/).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Continue the study in --out where it stopped (same study and --set
    /// options; evaluations.csv continues byte for byte).
    #[arg(long)]
    pub resume: bool,
    /// Write into a --out that already holds files, replacing them; with
    /// --resume, continue on another backend, precision or version.
    #[arg(long)]
    pub force: bool,
    /// Seed of the search (overrides the study's), a whole number ≥ 0.
    #[arg(long, allow_hyphen_values = true, value_parser = super::whole_u64("--seed"))]
    pub seed: Option<u64>,
    #[command(flatten)]
    pub backend: BackendArgs,
    /// Print only the final table.
    #[arg(long)]
    pub quiet: bool,
}

/// A fresh folder `runs/<stem>-<n>`.
fn fresh_dir(stem: &str) -> PathBuf {
    (1..)
        .map(|n| Path::new("runs").join(format!("{stem}-{n:03}")))
        .find(|p| !p.exists())
        .expect("an unused name")
}

/// How a study run ended: its folder, and whether a signal (or the
/// caller's stop flag) cut it short after a generation.
#[derive(Clone, Debug)]
pub struct Finished {
    pub dir: PathBuf,
    pub interrupted: bool,
    pub generations: u32,
    pub evaluations: usize,
}

pub fn run_cmd(args: Args) -> anyhow::Result<()> {
    let done = execute(args, &|| super::sweep::stop_on_signals())?;
    if done.interrupted {
        errln!(
            "interrupted after generation {} ({} evaluations); best.csv, table.md and run.json describe what was done; continue with: {}",
            done.generations,
            done.evaluations,
            super::sweep::resume_command(&done.dir)
        );
        std::process::exit(130);
    }
    Ok(())
}

/// What `pamsnake optimize` does, without exiting: `stop` makes the flag
/// that, once set, ends the run after the current generation (the command
/// registers SIGINT/SIGTERM; a library caller passes its own).
pub fn execute(
    args: Args,
    stop: &dyn Fn() -> anyhow::Result<Arc<AtomicBool>>,
) -> anyhow::Result<Finished> {
    let study = Study::load(args.study.as_deref(), &args.set)?.with_seed(args.seed);
    for w in &study.warnings {
        errln!("warning: {w}");
    }
    let stem = args
        .study
        .as_deref()
        .and_then(|p| p.file_stem())
        .map_or("paper-table1".to_string(), |s| {
            s.to_string_lossy().into_owned()
        });
    if args.resume && args.out.is_none() {
        return Err(BadInput(
            "--resume needs --out DIR, the folder of the study to continue".into(),
        )
        .into());
    }
    let dir = args.out.clone().unwrap_or_else(|| fresh_dir(&stem));
    let refused = |e: SearchError| -> anyhow::Error {
        match e {
            SearchError::Backend(b) => anyhow::Error::new(b),
            other => anyhow::Error::new(BadInput(other.to_string())),
        }
    };
    crate::store::check_out_dir(&dir, args.force, crate::store::RunKind::Search)
        .map_err(BadInput)?;
    let existing = match SearchCheckpoint::read(&dir) {
        Ok(c) => c,
        // Starting over: whatever the folder held is replaced.
        Err(_) if args.force && !args.resume => None,
        Err(e) => return Err(refused(e)),
    };
    let used = std::fs::read_dir(&dir).is_ok_and(|mut d| d.next().is_some());
    if used && !args.force && !args.resume {
        return Err(BadInput(format!(
            "--out {} already holds files (an earlier run?); {}choose a new --out, or add --force to replace them",
            dir.display(),
            if existing.is_some() { "continue it with --resume, " } else { "" }
        ))
        .into());
    }
    let has_results = dir.join("evaluations.csv").exists();
    if args.resume && existing.is_none() && has_results && !args.force {
        return Err(BadInput(format!(
            "{} has evaluations.csv but no checkpoint.json, so it cannot be resumed; add --force to start over, or choose a new --out",
            dir.display()
        ))
        .into());
    }
    let mut evaluator = args.backend.open()?;
    std::fs::create_dir_all(&dir)
        .map_err(|e| BadInput(format!("cannot write into {}: {e}", dir.display())))?;
    let _lock = crate::sweep::runner::lock(&dir).map_err(|e| BadInput(e.to_string()))?;
    let resume = match existing {
        Some(cp) if args.resume => {
            if cp.study_hash != study.hash() {
                return Err(BadInput(format!(
                    "{} holds a run of a different study (study {}; now {}): the study file, --set or --seed changed since it started; use the same ones, or a new --out",
                    dir.display(),
                    cp.study_hash,
                    study.hash()
                ))
                .into());
            }
            let diffs = cp
                .info
                .differences(&crate::store::RunInfo::new(evaluator.as_ref()));
            if !diffs.is_empty() && !args.force {
                return Err(BadInput(format!(
                    "{} was started with {}: its evaluations.csv would mix both. Resume with the same --backend/--precision, or add --force to mix them anyway",
                    dir.display(),
                    diffs.join(", ")
                ))
                .into());
            }
            Some(cp)
        }
        _ => None,
    };
    let stop = stop()?;
    let budget = match (study.evaluations, study.generations) {
        (Some(e), _) => Some(e as f64),
        (None, Some(g)) => study.population.map(|p| {
            g as f64 * p as f64 + study.polish_generations as f64 * 2.0 * study.space.dims() as f64
        }),
        _ => None,
    };
    if let Some(w) = budget.and_then(|b| study.scenario.long_run_warning(b)) {
        errln!("warning: {w}");
    }
    if !args.quiet {
        errln!(
            "{}: {} over {} variables ({}), objectives {:?}, seed {}; writing {}",
            study.origin,
            format!("{:?}", study.algorithm).to_lowercase(),
            study.space.dims(),
            study
                .space
                .variables
                .iter()
                .map(|v| v.key.name)
                .collect::<Vec<_>>()
                .join(", "),
            study
                .objectives
                .iter()
                .map(|o| o.column)
                .collect::<Vec<_>>(),
            study.seed,
            dir.display()
        );
    }
    let quiet = args.quiet;
    let summary = run(
        &study,
        evaluator.as_mut(),
        &dir,
        &stop,
        resume,
        &mut crate::report::evaluations::Files::new(&dir),
        |p: &Progress| {
            if !quiet {
                errln!(
                    "  gen {:>3} {:<6} {:>5} evaluations  best {:>12.6}  feasible {:>5.1}%{}",
                    p.generation,
                    p.phase,
                    p.evaluations,
                    p.best,
                    100.0 * p.feasible_share,
                    if p.hypervolume.is_finite() {
                        format!("  hypervolume {:.6}", p.hypervolume)
                    } else {
                        String::new()
                    }
                );
            }
        },
    )
    .map_err(refused)?;
    let write = |name: &str, r: std::io::Result<()>| {
        r.map_err(|e| BadInput(format!("cannot write {}: {e}", dir.join(name).display())))
    };
    write(
        "best.csv",
        out::write_rows(&dir.join("best.csv"), &study, &[&summary.best]),
    )?;
    if study.objectives.len() == 2 {
        let rows: Vec<&Evaluated> = summary.pareto.iter().collect();
        write(
            "pareto.csv",
            out::write_rows(&dir.join("pareto.csv"), &study, &rows),
        )?;
    }
    let columns = out::table_columns(&study, &summary);
    let table = out::table(&study, &summary, &columns);
    write(
        "table.md",
        crate::store::write_atomic(&dir, "table.md", table.as_bytes()),
    )?;
    let mut run_json = out::run_json(
        &study,
        &summary,
        &evaluator.describe(),
        evaluator.precision().name(),
        &evaluator.device_name(),
    );
    run_json["interrupted"] = summary.interrupted.into();
    write(
        "run.json",
        crate::store::write_atomic(
            &dir,
            "run.json",
            (serde_json::to_string_pretty(&run_json)? + "\n").as_bytes(),
        ),
    )?;
    let plot = |name: &str, r: Result<(), crate::report::plot::PlotError>| {
        r.map_err(|e| BadInput(format!("cannot draw {}: {e}", dir.join(name).display())))
    };
    plot(
        "convergence.png",
        out::convergence_plot(&dir.join("convergence.png"), &study, &summary),
    )?;
    if let [x, y] = &study.objectives[..] {
        // The objectives' plane, in file units.
        let point = |e: &Evaluated| {
            e.outcome.as_ref().map_or((f64::NAN, f64::NAN), |o| {
                let v = |ob: &crate::search::study::Objective| {
                    o.metrics.in_file_units(ob.metric).unwrap_or(f64::NAN)
                };
                (v(x), v(y))
            })
        };
        let front: Vec<(f64, f64)> = summary.pareto.iter().map(point).collect();
        plot(
            "pareto.png",
            out::pareto_plot(
                &dir.join("pareto.png"),
                &study,
                &summary.scatter,
                &front,
                point(&summary.current),
            ),
        )?;
    }
    {
        use crate::report::{animation, html};
        let best = &summary.best.candidate.scenario;
        let gif = dir.join("best-design.gif");
        let note = match animation::animate(&gif, best, animation::report_timing(best.sim.duration))
        {
            Ok(_) => "best-design.gif (below) is the best design simulated.".to_string(),
            Err(e) => format!("No animation: {e}"),
        };
        let sections = [
            html::Section {
                heading: "Result".into(),
                html: html::markdown_table(&table),
            },
            html::Section {
                heading: "The best design".into(),
                html: format!("<p>{}</p>", html::escape(&note)),
            },
        ];
        html::write(
            &dir,
            &format!("pamsnake optimize: {}", study.origin),
            &sections,
        )
        .map_err(BadInput)?;
    }
    outln!("{table}");
    outln!("outputs in {}", dir.display());
    if !summary.interrupted && !summary.best.fitness.feasible() {
        return Err(super::NotImproved(format!(
            "no feasible design in {} evaluations: every one broke a constraint or failed to simulate (evaluations.csv's status and constraint columns say which); {} holds the outputs; widen the bounds, relax the constraints or check the simulation settings (sim.max_steps, sim.duration_s)",
            summary.evaluations,
            dir.display()
        ))
        .into());
    }
    Ok(Finished {
        dir,
        interrupted: summary.interrupted,
        generations: summary.generations,
        evaluations: summary.evaluations,
    })
}
