//! `pamsnake fit`: fit scenario parameters to a recorded experiment.

use std::path::PathBuf;

use anyhow::Context;

use super::{BadInput, NotImproved};
use crate::fit::{self, report, FitStudy};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Study file (TOML): a scenario, `[experiment]` and `[fit.variables]`.
    pub study: PathBuf,
    /// Override a scenario key, e.g. `--set sim.duration_s=4` (repeatable).
    #[arg(long = "set", value_name = "SECTION.KEY=VALUE")]
    pub set: Vec<String>,
    /// Folder for fitted.toml, fit.json, residuals.csv, summary.txt and the figures.
    #[arg(long, value_name = "DIR", default_value = "fit-out")]
    pub out: PathBuf,
    /// Print no progress.
    #[arg(long)]
    pub quiet: bool,
    /// Write into a folder that holds files pamsnake did not write.
    #[arg(long)]
    pub force: bool,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let study = FitStudy::load(&args.study, &args.set)?;
    for w in &study.warnings {
        errln!("warning: {w}");
    }
    crate::store::check_out_dir(&args.out, args.force, crate::store::RunKind::Fit)
        .map_err(BadInput)?;
    std::fs::create_dir_all(&args.out)
        .map_err(|e| BadInput(format!("cannot create {}: {e}", args.out.display())))?;
    // Claims the folder as a fit's, so a later fit may replace its files.
    let info = serde_json::json!({
        "program": "pamsnake",
        "command": "fit",
        "version": env!("CARGO_PKG_VERSION"),
        "backend": "cpu",
        "precision": "f64",
        "device": "f64 reference",
    });
    crate::store::write_json(&args.out, "run.json", &info).map_err(BadInput)?;
    let started = std::time::Instant::now();
    let quiet = args.quiet;
    let result = fit::fit(&study, |line| {
        if !quiet {
            errln!("{line}");
        }
    });
    let text = report::summary(&study, &result);
    out!("{text}");
    outln!("time: {:.1} s", started.elapsed().as_secs_f64());
    let out = |name: &str| args.out.join(name);
    crate::store::write_atomic(&args.out, "summary.txt", text.as_bytes())
        .context("writing summary.txt")?;
    crate::store::write_atomic(
        &args.out,
        "fitted.toml",
        report::fitted_toml(&study, &result).as_bytes(),
    )
    .context("writing fitted.toml")?;
    let mut written = vec!["fitted.toml".to_string(), "fit.json".to_string()];
    for i in 0..study.trials.len() {
        let name = report::trial_file(&study, i, "residuals", "csv");
        report::write_residuals(&out(&name), &study, &result, i)
            .with_context(|| format!("writing {name}"))?;
        written.push(name);
    }
    let json = fit::json::fit_json(&study, &result, &command(&args));
    crate::store::write_json(&args.out, "fit.json", &json).map_err(anyhow::Error::msg)?;
    written.push("summary.txt".into());
    if result.traces.iter().any(|t| t.t.is_empty()) {
        anyhow::bail!("the best point found does not simulate: no figures drawn");
    }
    for i in 0..study.trials.len() {
        let name = report::trial_file(&study, i, "fit", "png");
        report::overlay_figure(&out(&name), &study, &result, i)
            .map_err(|e| anyhow::anyhow!("drawing {name}: {e}"))?;
        written.push(name);
    }
    report::profile_figure(&out("profiles.png"), &study, &result)
        .map_err(|e| anyhow::anyhow!("drawing profiles.png: {e}"))?;
    written.push("profiles.png".into());
    let page = fit_page(&args.out, &text)?;
    written.push(page);
    outln!("wrote {}/{{{}}}", args.out.display(), written.join(", "));
    if result.worse_than_start {
        return Err(NotImproved(not_improved(&args, &result)).into());
    }
    Ok(())
}

/// report.html: the summary, the fitted design's animation and every figure.
fn fit_page(dir: &std::path::Path, summary: &str) -> anyhow::Result<String> {
    use crate::report::{animation, html};
    let mut sections = vec![html::Section {
        heading: "Summary".into(),
        html: html::pre(summary),
    }];
    let fitted = dir.join("fitted.toml");
    let note = match crate::scenario::Scenario::load(Some(&fitted), &[]) {
        Ok(l) => {
            let timing = animation::report_timing(l.scenario.sim.duration);
            match animation::animate(&dir.join("fitted-design.gif"), &l.scenario, timing) {
                Ok(_) => "fitted-design.gif (below) is fitted.toml simulated.".to_string(),
                Err(e) => format!("No animation: {e}"),
            }
        }
        Err(e) => format!("No animation: {e}"),
    };
    sections.push(html::Section {
        heading: "The fitted design".into(),
        html: format!("<p>{}</p>", html::escape(&note)),
    });
    html::write(dir, "pamsnake fit", &sections).map_err(anyhow::Error::msg)?;
    Ok("report.html".into())
}

/// The command line that ran the fit, as `fit.json` records it.
fn command(args: &Args) -> Vec<String> {
    let mut words = vec![
        "pamsnake".to_string(),
        "fit".to_string(),
        args.study.display().to_string(),
    ];
    for s in &args.set {
        words.extend(["--set".to_string(), s.clone()]);
    }
    words.extend(["--out".to_string(), args.out.display().to_string()]);
    words
}

/// Exit code 3's message: the outputs are written (to look at), but they are not a fit.
fn not_improved(args: &Args, r: &fit::FitResult) -> String {
    let start = r
        .start_misfit
        .as_ref()
        .map_or("failed".to_string(), |m| format!("{:.6}", m.total));
    format!(
        "the fit is no better than the starting design (weighted RMS misfit {start} at the start, {:.6} at the best point found): {} holds that point's outputs, which are not a fit; widen the bounds, raise `fit.generations` or check the experiment's columns and window",
        r.misfit.total,
        args.out.display()
    )
}
