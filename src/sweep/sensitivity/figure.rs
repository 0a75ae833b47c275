//! The bar figure of one metric's indices: a row per variable, the most
//! influential on top, S1 and ST (or μ* and σ) with their 95% bootstrap
//! intervals as whiskers.

use std::path::Path;

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::{Analysis, Indices, MetricResult};
use crate::report::plot::{png_and_svg, PlotError};

const FIRST: RGBColor = RGBColor(31, 119, 180);
const SECOND: RGBColor = RGBColor(255, 127, 14);

/// Draws `sensitivity-METRIC.png` and its SVG.
pub fn bars(path: &Path, a: &Analysis, r: &MetricResult) -> Result<(), PlotError> {
    let d = a.variables.len();
    // (first bar, its half width, second bar, its half width) per variable.
    let (values, names, unit): (Vec<[f64; 4]>, [&str; 2], String) = match &r.indices {
        Indices::Sobol(s) => (
            (0..d)
                .map(|j| [s.s1[j], s.s1_conf[j], s.st[j], s.st_conf[j]])
                .collect(),
            ["S1 (first order)", "ST (total)"],
            "Sobol index (share of the variance)".into(),
        ),
        Indices::Morris(m) => (
            (0..d)
                .map(|j| [m.mu_star[j], m.mu_star_conf[j], m.sigma[j], f64::NAN])
                .collect(),
            ["μ* (mean |effect|)", "σ (interaction, non-linearity)"],
            format!(
                "{} per variable's range{}",
                r.metric.name,
                if r.metric.unit.is_empty() {
                    String::new()
                } else {
                    format!(" ({})", r.metric.unit)
                }
            ),
        ),
        Indices::Refused(_) => return Ok(()),
    };
    let mut order: Vec<usize> = (0..d).collect();
    order.sort_by(|&i, &j| values[j][2].total_cmp(&values[i][2]).then(i.cmp(&j)));
    let finite = |x: f64| if x.is_finite() { x } else { 0.0 };
    let hi = values
        .iter()
        .flat_map(|v| [v[0] + finite(v[1]), v[2] + finite(v[3])])
        .filter(|x| x.is_finite())
        .fold(0.0f64, f64::max);
    let lo = values
        .iter()
        .flat_map(|v| [v[0] - finite(v[1]), v[2] - finite(v[3])])
        .filter(|x| x.is_finite())
        .fold(0.0f64, f64::min);
    let (lo, hi) = if matches!(r.indices, Indices::Sobol(_)) {
        (lo.min(0.0), hi.max(1.0))
    } else {
        (lo, if hi > lo { hi * 1.05 } else { lo + 1.0 })
    };
    let height = (110 + 44 * d) as u32;
    let title = format!(
        "{}: {} sensitivity ({} of {} {} used)",
        r.metric.name,
        if a.method == "saltelli" {
            "Sobol"
        } else {
            "Morris"
        },
        r.used,
        r.used + r.dropped,
        if a.method == "saltelli" {
            "base rows"
        } else {
            "trajectories"
        }
    );
    png_and_svg!(path, (900, height), |root| {
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title.as_str(), ("sans-serif", 18))
            .margin(12)
            .margin_left(170)
            .x_label_area_size(40)
            .build_cartesian_2d(lo..hi, -0.6..(d as f64 - 0.4))?;
        chart
            .configure_mesh()
            .disable_y_mesh()
            .disable_y_axis()
            .x_desc(unit.as_str())
            .label_style(("sans-serif", 13))
            .draw()?;
        for (slot, &j) in order.iter().enumerate() {
            let y = (d - 1 - slot) as f64;
            for (bar, colour, off) in [(0, FIRST, 0.17), (2, SECOND, -0.17)] {
                let (v, conf) = (values[j][bar], values[j][bar + 1]);
                if !v.is_finite() {
                    continue;
                }
                let (a0, a1) = (v.min(0.0), v.max(0.0));
                chart.draw_series(std::iter::once(Rectangle::new(
                    [(a0, y + off - 0.15), (a1, y + off + 0.15)],
                    colour.filled(),
                )))?;
                if conf.is_finite() {
                    chart.draw_series(std::iter::once(PathElement::new(
                        vec![(v - conf, y + off), (v + conf, y + off)],
                        BLACK.stroke_width(2),
                    )))?;
                }
            }
            let (px, py) = chart.backend_coord(&(lo, y));
            root.draw(&Text::new(
                a.variables[j].clone(),
                (px - 8, py),
                TextStyle::from(("sans-serif", 15).into_font())
                    .pos(Pos::new(HPos::Right, VPos::Center)),
            ))?;
        }
        for (k, colour) in [FIRST, SECOND].iter().enumerate() {
            let c = *colour;
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(lo, -10.0), (lo, -10.0)],
                    c.filled(),
                )))?
                .label(names[k])
                .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 14, y + 5)], c.filled()));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .draw()?;
        root.present()?;
        Ok(())
    })
}
