//! A sweep's report.html: the designs' outcomes, the sensitivity ranking
//! where the sweep is a Saltelli or Morris one, the fastest design's
//! animation, the heatmaps and sensitivity figures. Everything is read
//! from the folder, so `sweep`, `merge` and `sensitivity` write the same.

use std::path::{Path, PathBuf};

use super::spec::SweepSpec;
use crate::report::animation;
use crate::report::html::{self, Section};

/// Designs per status, and the fastest finished design (index, mean_vt).
type Scan = (Vec<(String, usize)>, Option<(u64, f64)>);

/// Outcome counts and the fastest finished design (by mean_vt) of results.csv.
fn scan(results: &Path) -> Result<Scan, String> {
    let what = |e: csv::Error| format!("cannot read {}: {e}", results.display());
    let mut r = csv::Reader::from_path(results).map_err(what)?;
    let head = r.headers().map_err(what)?.clone();
    let col = |n: &str| head.iter().position(|c| c == n);
    let (ci, cs, cv) = (col("index"), col("status"), col("mean_vt_mm_s"));
    let mut counts: Vec<(String, usize)> = Vec::new();
    let mut best: Option<(u64, f64)> = None;
    for rec in r.records() {
        let rec = rec.map_err(what)?;
        let status = cs.and_then(|c| rec.get(c)).unwrap_or("").to_string();
        match counts.iter_mut().find(|(s, _)| *s == status) {
            Some((_, n)) => *n += 1,
            None => counts.push((status.clone(), 1)),
        }
        if status != "ok" {
            continue;
        }
        let v = cv
            .and_then(|c| rec.get(c))
            .and_then(|t| t.parse::<f64>().ok());
        let i = ci
            .and_then(|c| rec.get(c))
            .and_then(|t| t.parse::<u64>().ok());
        if let (Some(v), Some(i)) = (v, i) {
            if v.is_finite() && best.is_none_or(|(_, b)| v > b) {
                best = Some((i, v));
            }
        }
    }
    Ok((counts, best))
}

/// sensitivity.csv as a table: a row per variable, a column per metric
/// holding ST (Sobol) or μ* (Morris), variables by their mean_vt rank.
fn sensitivity_table(text: &str) -> Option<String> {
    let mut r = csv::Reader::from_reader(text.as_bytes());
    let head = r.headers().ok()?.clone();
    let key = if head.iter().any(|h| h == "ST") {
        "ST"
    } else {
        "mu_star"
    };
    let (cm, cv, ck) = (
        head.iter().position(|h| h == "metric")?,
        head.iter().position(|h| h == "variable")?,
        head.iter().position(|h| h == key)?,
    );
    let mut metrics: Vec<String> = Vec::new();
    let mut vars: Vec<String> = Vec::new();
    let mut cells: Vec<(String, String, String)> = Vec::new();
    for rec in r.records().flatten() {
        let (m, v, x) = (
            rec[cm].to_string(),
            rec[cv].to_string(),
            rec[ck].to_string(),
        );
        if x.is_empty() {
            continue;
        }
        if !metrics.contains(&m) {
            metrics.push(m.clone());
        }
        if !vars.contains(&v) {
            vars.push(v.clone());
        }
        cells.push((m, v, x));
    }
    let value = |m: &str, v: &str| {
        cells
            .iter()
            .find(|c| c.0 == m && c.1 == v)
            .and_then(|c| c.2.parse::<f64>().ok())
    };
    if let Some(first) = metrics.first().cloned() {
        let lead = if metrics.iter().any(|m| m == "mean_vt") {
            "mean_vt".to_string()
        } else {
            first
        };
        vars.sort_by(|a, b| {
            value(&lead, b)
                .unwrap_or(f64::NEG_INFINITY)
                .total_cmp(&value(&lead, a).unwrap_or(f64::NEG_INFINITY))
        });
    }
    let mut head: Vec<&str> = vec!["variable"];
    head.extend(metrics.iter().map(|m| m.as_str()));
    let rows: Vec<Vec<String>> = vars
        .iter()
        .map(|v| {
            let mut row = vec![v.clone()];
            row.extend(
                metrics
                    .iter()
                    .map(|m| value(m, v).map_or("—".into(), |x| format!("{x:.3}"))),
            );
            row
        })
        .collect();
    Some(format!(
        "<p>{} of every metric (rows sorted by mean_vt's); the intervals, the dropped rows and the notes are in sensitivity.csv.</p>{}",
        if key == "ST" { "Total-order Sobol index ST" } else { "Morris μ* (mean absolute elementary effect, per variable's range)" },
        html::table(&head, &rows)
    ))
}

/// Writes `dir/report.html` for the finished sweep `spec`, drawing the
/// fastest design's animation (best-design.gif) first.
pub fn write(spec: &SweepSpec, dir: &Path) -> Result<PathBuf, String> {
    let (counts, best) = scan(&dir.join("results.csv"))?;
    let mut sections = Vec::new();
    let rows: Vec<Vec<String>> = counts
        .iter()
        .map(|(s, n)| vec![s.clone(), n.to_string()])
        .collect();
    sections.push(Section {
        heading: format!(
            "{} designs over {}",
            spec.count(),
            spec.variables
                .iter()
                .map(|v| v.key.name)
                .collect::<Vec<_>>()
                .join(", ")
        ),
        html: html::table(&["status", "designs"], &rows),
    });
    if let Ok(text) = crate::limits::read_capped(&dir.join("sensitivity.csv")) {
        if let Some(t) = sensitivity_table(&text) {
            sections.push(Section {
                heading: "Sensitivity".into(),
                html: t,
            });
        }
    }
    if let Some((index, v)) = best {
        let d = spec.design(index);
        let gif = dir.join("best-design.gif");
        let mut html = format!(
            "<p>Design {index}, mean_vt {v:.4} mm/s: {}.</p>",
            html::escape(
                &spec
                    .variables
                    .iter()
                    .zip(&d.values)
                    .map(|(k, x)| format!("{} = {x:.4}", k.key.name))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        );
        let timing = animation::report_timing(d.scenario.sim.duration);
        if let Err(e) = animation::animate(&gif, &d.scenario, timing) {
            html.push_str(&format!(
                "<p>No animation: {}</p>",
                html::escape(&e.to_string())
            ));
        }
        sections.push(Section {
            heading: "The fastest design".into(),
            html,
        });
    }
    html::write(dir, &format!("pamsnake sweep: {}", spec.origin), &sections)
}
