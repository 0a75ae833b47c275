//! `pamsnake sweep` and `pamsnake merge`: overnight parameter sweeps that
//! survive interruptions, and the merging of their shards.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use super::backend_args::BackendArgs;
use super::BadInput;
use crate::sweep::heatmap;
use crate::sweep::merge::merge;
use crate::sweep::runner::{run, Ending, Mode, Shard, SweepError};
use crate::sweep::spec::SweepSpec;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Sweep file (TOML: a scenario plus a sweep table).
    pub study: PathBuf,
    /// Override a scenario key, e.g. `--set sim.duration_s=4`.
    #[arg(long = "set", value_name = "SECTION.KEY=VALUE")]
    pub set: Vec<String>,
    /// Output folder (default: a new folder under runs/; required with --resume).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Continue the run in --out where it stopped (with no --set, the
    /// run's own --set options, from overrides.txt in the folder).
    #[arg(long)]
    pub resume: bool,
    /// Resume on another backend, precision or version; or start over in a
    /// folder whose results.csv has no checkpoint.
    #[arg(long)]
    pub force: bool,
    /// Run only the indices i with i % N == I.
    #[arg(long, value_name = "I/N", allow_hyphen_values = true)]
    pub shard: Option<String>,
    #[command(flatten)]
    pub backend: BackendArgs,
}

#[derive(clap::Args, Debug)]
pub struct MergeArgs {
    /// Run folders of the shards.
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// Folder for the merged results.
    #[arg(long)]
    pub out: PathBuf,
    /// Write into a folder that holds files pamsnake did not write, or
    /// another kind of run.
    #[arg(long)]
    pub force: bool,
}

/// The command line that continues this run exactly: this process's own
/// arguments, with `--out DIR` and `--resume` added where missing.
pub(crate) fn resume_command(dir: &std::path::Path) -> String {
    let mut words: Vec<String> = std::env::args().collect();
    if words.is_empty() {
        words.push("pamsnake".into());
    }
    let has = |words: &[String], flag: &str| {
        words
            .iter()
            .any(|w| w == flag || w.starts_with(&format!("{flag}=")))
    };
    if !has(&words, "--out") {
        words.push("--out".into());
        words.push(dir.display().to_string());
    }
    if !has(&words, "--resume") {
        words.push("--resume".into());
    }
    words
        .iter()
        .map(|w| crate::console::shell_quote(w))
        .collect::<Vec<_>>()
        .join(" ")
}

/// Seconds the work in progress gets after the first signal
/// (`PAMSNAKE_STOP_GRACE_S`, default 120).
fn grace_s() -> f64 {
    std::env::var("PAMSNAKE_STOP_GRACE_S")
        .ok()
        .and_then(|v| v.parse::<f64>().ok())
        .filter(|g| g.is_finite() && *g >= 0.0)
        .unwrap_or(120.0)
}

/// Registers SIGINT/SIGTERM: the first sets `stop` (finish the chunk or
/// generation, then exit 130); a second, or work that outlasts the grace
/// time, exits at once with 130. Nothing is half-written then: rows count
/// only once their checkpoint is written.
pub(crate) fn stop_on_signals() -> anyhow::Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        // Order matters: the exit is armed only once the flag is set.
        signal_hook::flag::register_conditional_shutdown(signal, 130, Arc::clone(&stop))?;
        signal_hook::flag::register(signal, Arc::clone(&stop))?;
    }
    let watched = Arc::clone(&stop);
    std::thread::spawn(move || {
        while !watched.load(std::sync::atomic::Ordering::SeqCst) {
            std::thread::sleep(std::time::Duration::from_millis(50));
        }
        let grace = grace_s();
        errln!(
            "stopping: finishing the work in progress (at most {grace} s); signal again to stop at once"
        );
        std::thread::sleep(std::time::Duration::from_secs_f64(grace));
        errln!("the work in progress did not finish within {grace} s; stopped (what was checkpointed is kept)");
        std::process::exit(130);
    });
    Ok(stop)
}

/// How a sweep run ended: its folder, the rows written, the designs of this
/// shard, and whether a signal (or the caller's stop flag) cut it short.
#[derive(Clone, Debug)]
pub struct Finished {
    pub dir: PathBuf,
    pub interrupted: bool,
    pub rows: u64,
    pub total: u64,
}

pub fn run_cmd(args: Args) -> anyhow::Result<()> {
    let done = execute(args, &stop_on_signals)?;
    if done.interrupted {
        errln!(
            "interrupted after {} of {} designs (all written); continue with: {}",
            done.rows,
            done.total,
            resume_command(&done.dir)
        );
        std::process::exit(130);
    }
    Ok(())
}

/// What `pamsnake sweep` does, without exiting: `stop` makes the flag that,
/// once set, ends the run after the current chunk (the command registers
/// SIGINT/SIGTERM; a library caller passes its own).
pub fn execute(
    args: Args,
    stop: &dyn Fn() -> anyhow::Result<Arc<AtomicBool>>,
) -> anyhow::Result<Finished> {
    let dir = match (&args.out, args.resume) {
        (Some(d), _) => d.clone(),
        (None, true) => {
            return Err(BadInput(
                "--resume needs --out DIR, the folder of the run to continue".into(),
            )
            .into())
        }
        (None, false) => {
            let stem = args
                .study
                .file_stem()
                .map_or("sweep".into(), |s| s.to_string_lossy().into_owned());
            (1..)
                .map(|n| PathBuf::from("runs").join(format!("{stem}-{n:03}")))
                .find(|p| !p.exists())
                .expect("a free name")
        }
    };
    // A resume without --set takes the run's own options, so the printed
    // or remembered command needs none.
    let mut overrides = args.set.clone();
    let recorded = dir.join("overrides.txt");
    let mut from_file = false;
    if args.resume && overrides.is_empty() {
        match crate::limits::read_capped(&recorded) {
            Ok(text) => {
                from_file = true;
                overrides = text
                    .lines()
                    .filter(|l| !l.is_empty())
                    .map(String::from)
                    .collect();
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => {
                return Err(BadInput(format!("cannot read {}: {e}", recorded.display())).into())
            }
        }
    }
    let spec = SweepSpec::load(&args.study, &overrides).map_err(|e| -> anyhow::Error {
        if from_file {
            BadInput(format!(
                "{} (the run's recorded --set options) does not apply to {}: {e}",
                recorded.display(),
                args.study.display()
            ))
            .into()
        } else {
            e.into()
        }
    })?;
    for w in &spec.warnings {
        errln!("warning: {w}");
    }
    let shard = match &args.shard {
        Some(s) => Shard::parse(s).map_err(BadInput)?,
        None => Shard::ALL,
    };
    crate::store::check_out_dir(&dir, args.force, crate::store::RunKind::Sweep)
        .map_err(BadInput)?;
    let mut evaluator = args.backend.open()?;
    let stop = stop()?;
    let total = shard.len(spec.count());
    if let Some(w) = spec.scenario.long_run_warning(total as f64) {
        errln!("warning: {w}");
    }
    errln!(
        "{}: {} designs{} on {}; writing {}",
        spec.origin,
        spec.count(),
        if shard.count > 1 {
            format!(" ({} in shard {}/{})", total, shard.index, shard.count)
        } else {
            String::new()
        },
        evaluator.describe(),
        dir.display()
    );
    let bar = indicatif::ProgressBar::new(total);
    if std::io::stderr().is_terminal() {
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:40} {pos}/{len} designs, {per_sec}, ETA {eta}",
            )
            .expect("a valid template"),
        );
    } else {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    std::fs::create_dir_all(&dir)
        .map_err(|e| BadInput(format!("cannot create {}: {e}", dir.display())))?;
    let source = crate::limits::read_named(&args.study)
        .map_err(BadInput)?
        .into_bytes();
    let overrides_txt = overrides.join("\n") + "\n";
    // What the run was made from, for `merge` and `--resume` (written when
    // the folder is claimed: a killed shard can still be merged).
    let provenance: [(&str, &[u8]); 2] = [
        ("source.toml", &source),
        ("overrides.txt", overrides_txt.as_bytes()),
    ];
    let ending = run(
        &spec,
        evaluator.as_mut(),
        &dir,
        shard,
        Mode {
            resume: args.resume,
            force: args.force,
        },
        &provenance,
        &stop,
        |done, _| bar.set_position(done),
    )
    .map_err(|e| match e {
        SweepError::Backend(b) => anyhow::Error::new(b),
        other => anyhow::Error::new(BadInput(other.to_string())),
    })?;
    bar.finish_and_clear();
    match ending {
        Ending::Interrupted(cp) => Ok(Finished {
            dir,
            interrupted: true,
            rows: cp.rows,
            total,
        }),
        Ending::Complete(cp) => {
            let files = if shard.count == 1 {
                heatmap::write_all(&spec, &dir).map_err(BadInput)?
            } else {
                Vec::new()
            };
            outln!(
                "{} designs: {} simulated ({} ended early: diverged, step limit or underflow), {} not simulated (h2 > h1/2, or invalid); results in {}",
                cp.rows,
                cp.rows - cp.skipped,
                cp.diverged,
                cp.skipped,
                dir.join("results.csv").display()
            );
            for f in files {
                outln!("  {}", f.display());
            }
            if shard.count == 1 && spec.sampler.is_sensitivity() {
                super::sensitivity::write(&spec, &dir, &Default::default())?;
            }
            if shard.count == 1 {
                let page = crate::sweep::page::write(&spec, &dir).map_err(BadInput)?;
                outln!("  {}", page.display());
            }
            if shard.count > 1 {
                outln!(
                    "shard {}/{} done; combine the shards with `pamsnake merge DIR... --out DIR`",
                    shard.index,
                    shard.count
                );
            }
            Ok(Finished {
                dir,
                interrupted: false,
                rows: cp.rows,
                total,
            })
        }
    }
}

pub fn merge_cmd(args: MergeArgs) -> anyhow::Result<()> {
    let (report, spec) = merge(&args.dirs, &args.out, args.force).map_err(BadInput)?;
    let files = heatmap::write_all(&spec, &args.out).map_err(BadInput)?;
    crate::store::write_json(&args.out, "merge.json", &report).map_err(BadInput)?;
    outln!(
        "{} rows of {} expected from {} shard folder(s) into {}",
        report.rows,
        report.expected,
        args.dirs.len(),
        args.out.display()
    );
    for f in files {
        outln!("  {}", f.display());
    }
    let complete = report.duplicates.is_empty() && report.missing_count == 0;
    if complete && spec.sampler.is_sensitivity() {
        super::sensitivity::write(&spec, &args.out, &Default::default())?;
    }
    if complete {
        let page = crate::sweep::page::write(&spec, &args.out).map_err(BadInput)?;
        outln!("  {}", page.display());
    }
    if !complete {
        anyhow::bail!(
            "incomplete merge: {} missing indices (first: {:?}), {} duplicated (first: {:?})",
            report.missing_count,
            &report.missing[..report.missing.len().min(10)],
            report.duplicates.len(),
            &report.duplicates[..report.duplicates.len().min(10)]
        );
    }
    Ok(())
}
