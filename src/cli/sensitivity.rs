//! `pamsnake sensitivity DIR`: the global sensitivity of every metric of a
//! finished Saltelli or Morris sweep (also run at the end of one).

use std::path::{Path, PathBuf};

use super::BadInput;
use crate::sweep::sensitivity::{self, Analysis, Indices, Options};
use crate::sweep::spec::SweepSpec;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The run folder of a finished (or merged) sweep with `sampler =
    /// "saltelli"` or `"morris"`.
    pub dir: PathBuf,
    /// Only these metrics (comma-separated names, e.g. mean_vt,cot).
    #[arg(long, value_delimiter = ',')]
    pub metrics: Vec<String>,
    /// Bootstrap resamples for the 95% intervals.
    #[arg(long, default_value_t = 1000, value_parser = super::count_usize("--resamples"))]
    pub resamples: usize,
    /// The largest share of base rows (trajectories) that may hold a failed
    /// design before a metric's indices are refused, from 0 to 1.
    #[arg(long, default_value_t = 0.05, value_parser = fraction)]
    pub max_failed: f64,
}

fn fraction(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(x) if (0.0..=1.0).contains(&x) => Ok(x),
        _ => Err(format!(
            "--max-failed must be a number from 0 to 1, not {s:?}"
        )),
    }
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let spec = crate::sweep::merge::spec_of(&args.dir).map_err(BadInput)?;
    let opts = Options {
        resamples: args.resamples,
        max_failed: args.max_failed,
        metrics: args.metrics,
    };
    write(&spec, &args.dir, &opts)?;
    let page = crate::sweep::page::write(&spec, &args.dir).map_err(BadInput)?;
    outln!("  {}", page.display());
    Ok(())
}

/// Analyses and writes, then prints the ranking of each metric and the
/// files; returns the analysis.
pub fn write(spec: &SweepSpec, dir: &Path, opts: &Options) -> anyhow::Result<Analysis> {
    let (a, files) = sensitivity::write_all(spec, dir, opts).map_err(BadInput)?;
    print(&a);
    for f in files {
        outln!("  {}", f.display());
    }
    Ok(a)
}

/// One line per metric: its variables from the most to the least
/// influential (by ST, or μ* for Morris), and what was dropped or refused.
fn print(a: &Analysis) {
    let by = if a.method == "saltelli" { "ST" } else { "μ*" };
    outln!(
        "sensitivity ({}) of {} metrics over {} variables, ranked by {by}:",
        a.method,
        a.results.len(),
        a.variables.len()
    );
    for r in &a.results {
        match &r.indices {
            Indices::Refused(why) => outln!("  {}: no indices: {why}", r.metric.name),
            _ => {
                let ranked = a.ranking(r.metric.name).unwrap_or_default();
                let shown: Vec<String> = ranked
                    .iter()
                    .map(|(v, x)| format!("{v} {}", short(*x)))
                    .collect();
                let dropped = if r.dropped > 0 {
                    format!(
                        " ({} of {} dropped for failed designs)",
                        r.dropped,
                        r.used + r.dropped
                    )
                } else {
                    String::new()
                };
                outln!("  {}: {}{dropped}", r.metric.name, shown.join(", "));
                if !r.note.is_empty() {
                    outln!("    warning: {}", r.note);
                }
            }
        }
    }
    if !a.not_applicable.is_empty() {
        outln!(
            "  not analysed (no value in any design, e.g. pneumatic metrics in PD mode): {}",
            a.not_applicable.join(", ")
        );
    }
}

fn short(x: f64) -> String {
    if x.abs() >= 100.0 {
        format!("{x:.0}")
    } else {
        format!("{x:.3}")
    }
}
