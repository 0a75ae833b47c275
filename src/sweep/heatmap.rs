//! Heatmaps of a metric over two swept variables, reduced over the others
//! (max, min or mean), computed by streaming results.csv: memory is one
//! matrix, whatever the sweep's size.

use std::path::{Path, PathBuf};

use plotters::prelude::*;

use super::sampler::Sampler;
use super::spec::{HeatmapSpec, Reduction, SweepSpec};
use crate::report::cell;
use crate::report::plot::{png_and_svg, PlotError};

/// A reduced matrix: `values[iy][ix]`, NaN where no design landed.
pub struct Matrix {
    pub xs: Vec<f64>,
    pub ys: Vec<f64>,
    pub values: Vec<Vec<f64>>,
}

/// Cell positions along one axis: the grid's own values, or bin centres.
fn axis(spec: &SweepSpec, name: &str, bins: usize) -> (usize, Vec<f64>, usize) {
    let j = spec
        .variables
        .iter()
        .position(|v| v.key.name == name)
        .expect("a swept variable");
    let v = &spec.variables[j];
    match &spec.sampler {
        Sampler::Grid { points } => {
            let p = points[j] as usize;
            let xs = (0..p)
                .map(|k| {
                    if p == 1 {
                        v.at(0.5)
                    } else {
                        v.at(k as f64 / (p - 1) as f64)
                    }
                })
                .collect();
            (j, xs, p)
        }
        _ => (
            j,
            (0..bins)
                .map(|k| v.lo + (v.hi - v.lo) * (k as f64 + 0.5) / bins as f64)
                .collect(),
            bins,
        ),
    }
}

fn slot(spec: &SweepSpec, j: usize, n: usize, value: f64) -> usize {
    let v = &spec.variables[j];
    if v.hi == v.lo {
        return 0;
    }
    let u = (value - v.lo) / (v.hi - v.lo);
    match spec.sampler {
        Sampler::Grid { .. } => ((u * (n - 1) as f64).round() as usize).min(n - 1),
        _ => ((u * n as f64).floor() as usize).min(n - 1),
    }
}

/// Reduces the rows of `results` into the heatmap's matrix.
pub fn compute(spec: &SweepSpec, h: &HeatmapSpec, results: &Path) -> csv::Result<Matrix> {
    let (jx, xs, nx) = axis(spec, &h.x, h.bins);
    let (jy, ys, ny) = axis(spec, &h.y, h.bins);
    let mut r = csv::Reader::from_path(results)?;
    let head = r.headers()?.clone();
    let col = |name: &str| head.iter().position(|c| c == name);
    let column = crate::metrics::metric(h.metric)
        .expect("a known metric")
        .column;
    let need = |name: &str| {
        col(name).ok_or_else(|| {
            csv::Error::from(std::io::Error::other(format!(
                "{} has no column `{name}` (a damaged header?)",
                results.display()
            )))
        })
    };
    let (cx, cy, cm) = (need(&h.x)?, need(&h.y)?, need(column)?);
    let mut acc = vec![vec![(f64::NAN, 0u64); nx]; ny];
    for rec in r.records() {
        let rec = rec?;
        let cell = |c: usize| rec.get(c).unwrap_or("").parse::<f64>();
        let Ok(m) = cell(cm) else {
            continue;
        };
        if !m.is_finite() {
            continue;
        }
        let (x, y): (f64, f64) = (cell(cx).unwrap_or(f64::NAN), cell(cy).unwrap_or(f64::NAN));
        let (ix, iy) = (slot(spec, jx, nx, x), slot(spec, jy, ny, y));
        let (v, n) = &mut acc[iy][ix];
        *v = match (h.reduction, v.is_nan()) {
            (_, true) => m,
            (Reduction::Max, false) => v.max(m),
            (Reduction::Min, false) => v.min(m),
            (Reduction::Mean, false) => *v + m,
        };
        *n += 1;
    }
    let values = acc
        .into_iter()
        .map(|row| {
            row.into_iter()
                .map(|(v, n)| {
                    if h.reduction == Reduction::Mean && n > 0 {
                        v / n as f64
                    } else {
                        v
                    }
                })
                .collect()
        })
        .collect();
    Ok(Matrix { xs, ys, values })
}

/// File stem of a heatmap: `heatmap_<metric>_<reduction>_<x>_<y>`.
pub fn stem(h: &HeatmapSpec) -> String {
    format!("heatmap_{}_{:?}_{}_{}", h.metric, h.reduction, h.x, h.y).to_lowercase()
}

/// The matrix as CSV: rows are y values, columns x values.
pub fn write_csv(path: &Path, h: &HeatmapSpec, m: &Matrix) -> csv::Result<()> {
    crate::store::make_way(path)?;
    let mut w = csv::Writer::from_path(path)?;
    let mut head = vec![format!("{}\\{}", h.y, h.x)];
    head.extend(m.xs.iter().map(|&x| cell(x)));
    w.write_record(head)?;
    for (y, row) in m.ys.iter().zip(&m.values) {
        let mut r = vec![cell(*y)];
        r.extend(row.iter().map(|&v| cell(v)));
        w.write_record(r)?;
    }
    w.flush()?;
    Ok(())
}

/// A perceptually ordered colour map (viridis, by its key colours).
fn colour(t: f64) -> RGBColor {
    const KEYS: [(u8, u8, u8); 6] = [
        (68, 1, 84),
        (65, 68, 135),
        (42, 120, 142),
        (34, 168, 132),
        (122, 209, 81),
        (253, 231, 37),
    ];
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    } * (KEYS.len() - 1) as f64;
    let (i, f) = (t.floor() as usize, t.fract());
    let (a, b) = (
        KEYS[i.min(KEYS.len() - 1)],
        KEYS[(i + 1).min(KEYS.len() - 1)],
    );
    let lerp = |x: u8, y: u8| (x as f64 + f * (y as f64 - x as f64)).round() as u8;
    RGBColor(lerp(a.0, b.0), lerp(a.1, b.1), lerp(a.2, b.2))
}

/// The title of a heatmap: the metric and, only where there is something
/// to reduce, how the other variables or a bin's designs are reduced.
pub fn title(spec: &SweepSpec, h: &HeatmapSpec) -> String {
    let reduction = format!("{:?}", h.reduction).to_lowercase();
    let others: Vec<&str> = spec
        .variables
        .iter()
        .map(|v| v.key.name)
        .filter(|n| *n != h.x && *n != h.y)
        .collect();
    let grid = matches!(spec.sampler, Sampler::Grid { .. });
    match (grid, others.is_empty()) {
        (true, true) => format!("{} over {} × {}", h.metric, h.x, h.y),
        (true, false) => format!("{}, {reduction} over {}", h.metric, others.join(", ")),
        (false, true) => format!("{}, {reduction} within each bin", h.metric),
        (false, false) => format!(
            "{}, {reduction} within each bin (over {} too)",
            h.metric,
            others.join(", ")
        ),
    }
}

/// Why a cell is grey, printed under the map.
const GREY_NOTE: &str =
    "grey: no finite value (every design skipped for h2 > h1/2, diverged, or none in the cell)";

/// The heatmap as PNG and SVG with axis labels (the keys carry their units),
/// a colour bar and a note on grey cells.
pub fn write_png(
    path: &Path,
    spec: &SweepSpec,
    h: &HeatmapSpec,
    m: &Matrix,
) -> Result<(), PlotError> {
    let caption = title(spec, h);
    let label = crate::metrics::metric(h.metric).map_or(h.metric.to_string(), |c| c.label());
    let any_grey = m.values.iter().flatten().any(|v| !v.is_finite());
    png_and_svg!(path, (1000, 800), |root| {
        root.fill(&WHITE)?;
        let (root, note) = root.split_vertically(770);
        if any_grey {
            note.draw(&Rectangle::new(
                [(20, 6), (38, 22)],
                RGBColor(230, 230, 230).filled(),
            ))?;
            note.draw(&Rectangle::new([(20, 6), (38, 22)], BLACK))?;
            note.draw(&Text::new(GREY_NOTE, (46, 6), ("sans-serif", 15)))?;
        }
        let (plot, bar) = root.split_horizontally(860);
        let finite: Vec<f64> = m
            .values
            .iter()
            .flatten()
            .copied()
            .filter(|v| v.is_finite())
            .collect();
        let (lo, hi) = finite
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        let (lo, hi) = if lo.is_finite() {
            (lo, if hi > lo { hi } else { lo + 1.0 })
        } else {
            (0.0, 1.0)
        };
        let edges = |c: &[f64]| -> (f64, f64, f64) {
            let step = if c.len() > 1 {
                (c[c.len() - 1] - c[0]) / (c.len() - 1) as f64
            } else {
                1.0
            };
            (c[0] - step / 2.0, c[c.len() - 1] + step / 2.0, step)
        };
        let ((x0, x1, dx), (y0, y1, dy)) = (edges(&m.xs), edges(&m.ys));
        let mut chart = ChartBuilder::on(&plot)
            .caption(caption.as_str(), ("sans-serif", 22))
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, y0..y1)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(h.x.as_str())
            .y_desc(h.y.as_str())
            .label_style(("sans-serif", 15))
            .draw()?;
        chart.draw_series(m.values.iter().enumerate().flat_map(|(iy, row)| {
            row.iter().enumerate().map(move |(ix, &v)| {
                let (cx, cy) = (m.xs[ix], m.ys[iy]);
                let style = if v.is_finite() {
                    colour((v - lo) / (hi - lo)).filled()
                } else {
                    RGBColor(230, 230, 230).filled()
                };
                Rectangle::new(
                    [
                        (cx - dx / 2.0, cy - dy / 2.0),
                        (cx + dx / 2.0, cy + dy / 2.0),
                    ],
                    style,
                )
            })
        }))?;
        let mut legend = ChartBuilder::on(&bar)
            .margin_top(60)
            .margin_bottom(65)
            .margin_right(10)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..1.0, lo..hi)?;
        legend
            .configure_mesh()
            .disable_mesh()
            .disable_x_axis()
            .y_desc(label.as_str())
            .label_style(("sans-serif", 13))
            .draw()?;
        let steps = 100;
        legend.draw_series((0..steps).map(|k| {
            let (a, b) = (
                lo + (hi - lo) * k as f64 / steps as f64,
                lo + (hi - lo) * (k + 1) as f64 / steps as f64,
            );
            Rectangle::new(
                [(0.0, a), (1.0, b)],
                colour(k as f64 / steps as f64).filled(),
            )
        }))?;
        root.present()?;
        Ok(())
    })
}

/// Computes and writes every heatmap of `spec` from `dir/results.csv`;
/// returns the files written.
pub fn write_all(spec: &SweepSpec, dir: &Path) -> Result<Vec<PathBuf>, String> {
    let results = dir.join("results.csv");
    let mut out = Vec::new();
    for h in &spec.heatmaps {
        let m = compute(spec, h, &results)
            .map_err(|e| format!("cannot read {}: {e}", results.display()))?;
        let stem = stem(h);
        let csv_path = dir.join(format!("{stem}.csv"));
        write_csv(&csv_path, h, &m)
            .map_err(|e| format!("cannot write {}: {e}", csv_path.display()))?;
        let png = dir.join(format!("{stem}.png"));
        write_png(&png, spec, h, &m).map_err(|e| format!("cannot draw {}: {e}", png.display()))?;
        let svg = png.with_extension("svg");
        out.extend([csv_path, png, svg]);
    }
    Ok(out)
}
