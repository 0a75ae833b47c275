//! The outputs of a finished search: best.csv, pareto.csv, table.md,
//! run.json and the plots (convergence, speed against cost of transport).

use std::path::Path;

use plotters::prelude::*;
use serde_json::json;

use super::evaluations::{header, record};
use super::plot::{legend, panel, panel_marked, png_and_svg, Marker, PlotError, Series};
use crate::search::run::{Evaluated, Summary};
use crate::search::study::Study;
use crate::space::constraint_names;

/// Writes rows of evaluations as a CSV with the evaluations.csv columns.
pub fn write_rows(path: &Path, study: &Study, rows: &[&Evaluated]) -> std::io::Result<()> {
    crate::store::make_way(path)?;
    let mut w = csv::Writer::from_path(path)?;
    w.write_record(header(study))?;
    // `index` is the evaluation's own (its row in evaluations.csv), for joins.
    for e in rows {
        w.write_record(record(study, e))?;
    }
    w.flush()
}

fn metric(e: &Evaluated, name: &str) -> f64 {
    e.outcome
        .as_ref()
        .and_then(|o| o.metrics.in_file_units(name))
        .unwrap_or(f64::NAN)
}

fn fmt(x: f64) -> String {
    if x.is_nan() {
        "—".into()
    } else if x.is_infinite() {
        "∞".into()
    } else if x != 0.0 && (x.abs() < 1e-3 || x.abs() >= 1e5) {
        format!("{x:.4e}")
    } else {
        format!("{x:.4}")
    }
}

/// A Markdown table like the paper's Table I: each variable with its unit
/// and bounds, then the metrics and every constraint, for the current design
/// and the designs found.
pub fn table(study: &Study, summary: &Summary, columns: &[(&str, &Evaluated)]) -> String {
    let mut t = String::new();
    t.push_str(&format!(
        "| | lower | upper | {} |\n",
        columns.iter().map(|c| c.0).collect::<Vec<_>>().join(" | ")
    ));
    t.push_str(&format!("|---|---|---|{}\n", "---|".repeat(columns.len())));
    for (k, v) in study.space.variables.iter().enumerate() {
        let vals: Vec<String> = columns
            .iter()
            .map(|c| fmt(c.1.candidate.values[k]))
            .collect();
        t.push_str(&format!(
            "| {} | {} | {} | {} |\n",
            v.key.name,
            fmt(v.lo),
            fmt(v.hi),
            vals.join(" | ")
        ));
    }
    if study.space.derive_h2 {
        let vals: Vec<String> = columns.iter().map(|c| fmt(c.1.candidate.h2_mm)).collect();
        t.push_str(&format!(
            "| h2_mm (= (lm0 + ls0)/2) | {} | {} | {} |\n",
            fmt(study.space.h2_bounds.0),
            fmt(study.space.h2_bounds.1),
            vals.join(" | ")
        ));
    }
    for m in &crate::metrics::METRICS {
        let vals: Vec<String> = columns.iter().map(|c| fmt(metric(c.1, m.name))).collect();
        t.push_str(&format!(
            "| **{}** | | | {} |\n",
            m.column,
            vals.join(" | ")
        ));
    }
    for (k, name) in constraint_names(&study.space).iter().enumerate() {
        let vals: Vec<String> = columns
            .iter()
            .map(|c| fmt(c.1.constraints.get(k).copied().unwrap_or(f64::NAN)))
            .collect();
        t.push_str(&format!(
            "| constraint {name} ≤ 0 | | | {} |\n",
            vals.join(" | ")
        ));
    }
    let feas: Vec<String> = columns
        .iter()
        .map(|c| {
            if c.1.fitness.feasible() {
                "yes".into()
            } else {
                format!("no ({})", fmt(c.1.fitness.violation))
            }
        })
        .collect();
    t.push_str(&format!("| feasible | | | {} |\n", feas.join(" | ")));
    t.push_str(&format!(
        "\n{} evaluations in {} generations, {:.1} s.\n",
        summary.evaluations, summary.generations, summary.wall_s
    ));
    if let (Some(r), Some(last)) = (summary.hv_reference, summary.history.last()) {
        t.push_str(&format!(
            "Pareto front: {} designs; hypervolume {} against the reference point ({} = {}, {} = {}).\n",
            summary.pareto.len(),
            fmt(last.hypervolume),
            study.objectives[0].column,
            fmt(r[0]),
            study.objectives[1].column,
            fmt(r[1])
        ));
    }
    t
}

/// The designs a table compares: the current one, then the best (single
/// objective) or the fastest and the most efficient of the front.
pub fn table_columns<'a>(
    study: &Study,
    summary: &'a Summary,
) -> Vec<(&'static str, &'a Evaluated)> {
    let mut cols = vec![("current", &summary.current)];
    if study.objectives.len() == 1 && study.polish {
        cols.push(("global search", &summary.global_best));
        cols.push(("optimum (polished)", &summary.best));
    } else if study.objectives.len() == 1 {
        cols.push(("optimum", &summary.best));
    } else {
        let extreme = |k: usize| {
            summary
                .pareto
                .iter()
                .min_by(|a, b| a.fitness.objectives[k].total_cmp(&b.fitness.objectives[k]))
        };
        if let (Some(fastest), Some(thrifty)) = (extreme(0), extreme(1)) {
            cols.push(("fastest on the front", fastest));
            cols.push(("most efficient on the front", thrifty));
        }
    }
    cols
}

/// run.json: the resolved study, seed, backend, device, version, timing.
pub fn run_json(
    study: &Study,
    summary: &Summary,
    backend: &str,
    precision: &str,
    device: &str,
) -> serde_json::Value {
    json!({
        "program": "pamsnake",
        "version": env!("CARGO_PKG_VERSION"),
        "study": study.origin,
        "scenario_toml": study.scenario.to_toml(),
        "search_toml": study.search_text,
        "algorithm": study.algorithm,
        "objectives": study.objectives,
        "variables": study.space.variables.iter().map(|v| json!({"name": v.key.name, "lower": v.lo, "upper": v.hi})).collect::<Vec<_>>(),
        "derived": if study.space.derive_h2 { json!({"h2_mm": "(lm0_mm + ls0_mm) / 2", "bounds": [study.space.h2_bounds.0, study.space.h2_bounds.1]}) } else { json!(null) },
        "seed": study.seed,
        "backend": backend,
        "precision": precision,
        "device": device,
        "evaluations": summary.evaluations,
        "generations": summary.generations,
        "wall_s": summary.wall_s,
        "evaluations_per_s": summary.evaluations as f64 / summary.wall_s.max(1e-9),
        "hypervolume_reference": summary.hv_reference,
        "best": {
            "values": study.space.variables.iter().zip(&summary.best.candidate.values).map(|(v, x)| (v.key.name.to_string(), json!(x))).collect::<serde_json::Map<_, _>>(),
            "h2_mm": summary.best.candidate.h2_mm,
            "mean_vt_mm_s": crate::report::json::finite(metric(&summary.best, "mean_vt")),
            "cost_of_transport": crate::report::json::finite(metric(&summary.best, "cost_of_transport")),
            "feasible": summary.best.fitness.feasible(),
        },
    })
}

/// The axis label of an objective: its metric's symbol, name and unit.
fn objective_label(o: &crate::search::study::Objective) -> String {
    crate::metrics::metric(o.metric).map_or(o.column.to_string(), |m| m.label())
}

/// convergence.png (and .svg): best and mean feasible objective per
/// generation, the switch from global search to polish marked, and the
/// hypervolume for two-objective studies.
pub fn convergence_plot(path: &Path, study: &Study, summary: &Summary) -> Result<(), PlotError> {
    let two = study.objectives.len() == 2;
    let h = &summary.history;
    let o = &study.objectives[0];
    let polish = h.iter().find(|p| p.phase == "polish").map(|p| Marker {
        x: p.generation as f64 - 0.5,
        label: "global search → polish",
    });
    let markers: Vec<Marker> = polish.into_iter().collect();
    // A quantity against the generation, where it is finite.
    let per_generation = |f: fn(&crate::search::run::Progress) -> f64| -> Vec<(f64, f64)> {
        h.iter()
            .filter(|p| f(p).is_finite())
            .map(|p| (p.generation as f64, f(p)))
            .collect()
    };
    png_and_svg!(path, (1100, if two { 900 } else { 500 }), |root| {
        root.fill(&WHITE)?;
        let areas = if two {
            root.split_evenly((2, 1))
        } else {
            vec![root.clone()]
        };
        panel_marked(
            &areas[0],
            &format!(
                "Convergence: {} ({})",
                o.metric,
                if o.maximize { "maximised" } else { "minimised" }
            ),
            "generation",
            &objective_label(o),
            &[
                Series {
                    label: "best feasible so far",
                    color: BLUE,
                    points: per_generation(|p| p.best),
                },
                Series {
                    label: "generation mean (feasible)",
                    color: RED,
                    points: per_generation(|p| p.mean),
                },
            ],
            &markers,
        )?;
        if two {
            let r = summary.hv_reference.unwrap_or([f64::NAN; 2]);
            let unit = |o: &crate::search::study::Objective| {
                crate::metrics::metric(o.metric).map_or("", |m| m.unit)
            };
            let units: Vec<&str> = study
                .objectives
                .iter()
                .map(unit)
                .filter(|u| !u.is_empty())
                .collect();
            panel(
                &areas[1],
                &format!(
                    "Hypervolume against the reference ({}, {})",
                    fmt(r[0]),
                    fmt(r[1])
                ),
                "generation",
                &if units.is_empty() {
                    "hypervolume".to_string()
                } else {
                    format!("hypervolume ({})", units.join(" × "))
                },
                &[Series {
                    label: "hypervolume",
                    color: BLUE,
                    points: per_generation(|p| p.hypervolume),
                }],
            )?;
        }
        root.present()?;
        Ok(())
    })
}

/// pareto.png (and .svg), for two-objective studies: every feasible
/// evaluation in the objectives' plane (file units), the front, and the
/// current design marked.
pub fn pareto_plot(
    path: &Path,
    study: &Study,
    all: &[(f64, f64)],
    front: &[(f64, f64)],
    current: (f64, f64),
) -> Result<(), PlotError> {
    let finite = |p: &&(f64, f64)| p.0.is_finite() && p.1.is_finite();
    let pts: Vec<(f64, f64)> = all
        .iter()
        .filter(finite)
        .copied()
        .chain(std::iter::once(current).filter(|p| finite(&p)))
        .collect();
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for p in &pts {
        (x0, x1, y0, y1) = (x0.min(p.0), x1.max(p.0), y0.min(p.1), y1.max(p.1));
    }
    if !x0.is_finite() {
        (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
    }
    let (dx, dy) = ((x1 - x0).max(1e-9) * 0.05, (y1 - y0).max(1e-9) * 0.05);
    let (ox, oy) = (&study.objectives[0], &study.objectives[1]);
    let mut f: Vec<(f64, f64)> = front.iter().filter(finite).copied().collect();
    f.sort_by(|a, b| a.0.total_cmp(&b.0));
    png_and_svg!(path, (1000, 750), |root| {
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!("{} against {} (feasible designs)", oy.metric, ox.metric),
                ("sans-serif", 22),
            )
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d((x0 - dx)..(x1 + dx), (y0 - dy)..(y1 + dy))?;
        chart
            .configure_mesh()
            .x_desc(objective_label(ox))
            .y_desc(objective_label(oy))
            .label_style(("sans-serif", 14))
            .draw()?;
        let grey = RGBColor(150, 150, 150);
        chart
            .draw_series(
                all.iter()
                    .filter(finite)
                    .map(|&p| Circle::new(p, 3, grey.filled())),
            )?
            .label("evaluated")
            .legend(move |(x, y)| Circle::new((x + 9, y), 3, grey.filled()));
        // The front: a line through its points, and the legend shows both.
        chart.draw_series(LineSeries::new(f.iter().copied(), BLUE.stroke_width(2)))?;
        chart
            .draw_series(f.iter().map(|&p| Circle::new(p, 4, BLUE.filled())))?
            .label("Pareto front")
            .legend(|(x, y)| {
                EmptyElement::at((x, y))
                    + PathElement::new(vec![(0, 0), (18, 0)], BLUE.stroke_width(2))
                    + Circle::new((9, 0), 4, BLUE.filled())
            });
        if finite(&&current) {
            chart
                .draw_series(std::iter::once(TriangleMarker::new(
                    current,
                    9,
                    RED.filled(),
                )))?
                .label("current design")
                .legend(|(x, y)| TriangleMarker::new((x + 9, y), 6, RED.filled()));
        }
        legend(&mut chart, 14)?;
        root.present()?;
        Ok(())
    })
}
