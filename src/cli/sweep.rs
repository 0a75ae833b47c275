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
use crate::sweep::runner::{run, Ending, Shard, SweepError};
use crate::sweep::spec::SweepSpec;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Sweep file (TOML: a scenario plus [sweep]).
    pub study: PathBuf,
    /// Override a scenario key, e.g. `--set sim.duration_s=4`.
    #[arg(long = "set", value_name = "SECTION.KEY=VALUE")]
    pub set: Vec<String>,
    /// Output folder (default: a new folder under runs/; required with --resume).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Continue the run in --out where it stopped.
    #[arg(long)]
    pub resume: bool,
    /// Run only the indices i with i % N == I.
    #[arg(long, value_name = "I/N")]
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
}

pub fn run_cmd(args: Args) -> anyhow::Result<()> {
    let spec = SweepSpec::load(&args.study, &args.set)?;
    let shard = match &args.shard {
        Some(s) => Shard::parse(s).map_err(BadInput)?,
        None => Shard::ALL,
    };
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
    let mut evaluator = args.backend.open()?;
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(&stop))?;
    }
    let total = shard.len(spec.count());
    eprintln!(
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
    let source = std::fs::read(&args.study)
        .map_err(|e| BadInput(format!("cannot read {}: {e}", args.study.display())))?;
    let save = |name: &str, bytes: &[u8]| {
        std::fs::write(dir.join(name), bytes)
            .map_err(|e| BadInput(format!("cannot write {}: {e}", dir.join(name).display())))
    };
    // What the run was made from, for `merge` (written first: a killed
    // shard can still be merged).
    save("source.toml", &source)?;
    save("overrides.txt", (args.set.join("\n") + "\n").as_bytes())?;
    let ending = run(
        &spec,
        evaluator.as_mut(),
        &dir,
        shard,
        args.resume,
        &stop,
        |done, _| bar.set_position(done),
    )
    .map_err(|e| match e {
        SweepError::Backend(b) => anyhow::Error::new(b),
        other => anyhow::Error::new(BadInput(other.to_string())),
    })?;
    bar.finish_and_clear();
    match ending {
        Ending::Interrupted(cp) => {
            eprintln!(
                "interrupted after {} of {total} designs (all written); continue with: pamsnake sweep {} --out {} --resume{}",
                cp.rows,
                args.study.display(),
                dir.display(),
                args.shard.as_ref().map(|s| format!(" --shard {s}")).unwrap_or_default()
            );
            std::process::exit(130);
        }
        Ending::Complete(cp) => {
            let files = if shard.count == 1 {
                heatmap::write_all(&spec, &dir).map_err(BadInput)?
            } else {
                Vec::new()
            };
            println!(
                "{} designs: {} simulated ({} diverged), {} skipped (h2 > h1/2); results in {}",
                cp.rows,
                cp.rows - cp.skipped,
                cp.diverged,
                cp.skipped,
                dir.join("results.csv").display()
            );
            for f in files {
                println!("  {}", f.display());
            }
            if shard.count > 1 {
                println!(
                    "shard {}/{} done; combine the shards with `pamsnake merge DIR... --out DIR`",
                    shard.index, shard.count
                );
            }
        }
    }
    Ok(())
}

pub fn merge_cmd(args: MergeArgs) -> anyhow::Result<()> {
    let (report, spec) = merge(&args.dirs, &args.out).map_err(BadInput)?;
    let files = heatmap::write_all(&spec, &args.out).map_err(BadInput)?;
    std::fs::write(
        args.out.join("merge.json"),
        serde_json::to_string_pretty(&report)? + "\n",
    )?;
    println!(
        "{} rows of {} expected from {} shard folder(s) into {}",
        report.rows,
        report.expected,
        args.dirs.len(),
        args.out.display()
    );
    for f in files {
        println!("  {}", f.display());
    }
    if !report.duplicates.is_empty() || report.missing_count > 0 {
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
