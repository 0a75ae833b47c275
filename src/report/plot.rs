//! PNG plots, drawn with plotters and the font shipped in `assets/fonts`, so
//! that text renders on a machine with no fonts installed.

use std::path::Path;
use std::sync::Once;

use plotters::prelude::*;
use plotters::style::FontStyle;

use super::Snapshot;

static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// Registers the shipped font as "sans-serif" (once per process).
pub fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The bytes are a valid TrueType font, checked by a test.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// Any failure to draw or write a plot.
pub type PlotError = Box<dyn std::error::Error + Send + Sync>;

/// A line series: label, colour, points.
pub struct Series<'a> {
    pub label: &'a str,
    pub color: RGBColor,
    pub points: Vec<(f64, f64)>,
}

fn bounds<'a>(series: impl Iterator<Item = &'a Series<'a>>) -> ((f64, f64), (f64, f64)) {
    let mut xr = (f64::INFINITY, f64::NEG_INFINITY);
    let mut yr = xr;
    for s in series {
        for &(x, y) in &s.points {
            if x.is_finite() && y.is_finite() {
                xr = (xr.0.min(x), xr.1.max(x));
                yr = (yr.0.min(y), yr.1.max(y));
            }
        }
    }
    let pad = |r: (f64, f64)| {
        if !r.0.is_finite() {
            return (0.0, 1.0);
        }
        let span = (r.1 - r.0).max(1e-9 * r.1.abs().max(1.0));
        (r.0 - 0.05 * span, r.1 + 0.05 * span)
    };
    (pad(xr), pad(yr))
}

/// Draws one panel of line series.
pub fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
) -> Result<(), PlotError>
where
    DB::ErrorType: 'static,
{
    let ((x0, x1), (y0, y1)) = bounds(series.iter());
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .label_style(("sans-serif", 13))
        .draw()?;
    for s in series {
        let color = s.color;
        chart
            .draw_series(LineSeries::new(
                s.points.iter().copied(),
                color.stroke_width(2),
            ))?
            .label(s.label)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
            });
    }
    if series.len() > 1 {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .draw()?;
    }
    Ok(())
}

/// A figure like the paper's Figure 5: the first joint's angle against its
/// target, the forward speed, the first joint's muscle and spring lengths,
/// and the centre of mass's path.
pub fn simulation_figure(path: &Path, snaps: &[Snapshot]) -> Result<(), PlotError> {
    register_font();
    let root = BitMapBackend::new(path, (1400, 1000)).into_drawing_area();
    root.fill(&WHITE)?;
    let panels = root.split_evenly((2, 2));
    let pts = |f: &dyn Fn(&Snapshot) -> (f64, f64)| snaps.iter().map(f).collect::<Vec<_>>();
    panel(
        &panels[0],
        "Joint 1 angle",
        "t (s)",
        "angle (deg)",
        &[
            Series {
                label: "phi1",
                color: BLUE,
                points: pts(&|s| (s.t, s.y[3].to_degrees())),
            },
            Series {
                label: "phi1 target",
                color: RED,
                points: pts(&|s| (s.t, s.phi_des[0].to_degrees())),
            },
        ],
    )?;
    panel(
        &panels[1],
        "Forward speed",
        "t (s)",
        "v_t (mm/s)",
        &[Series {
            label: "v_t",
            color: BLUE,
            points: pts(&|s| (s.t, s.vt * 1000.0)),
        }],
    )?;
    let len = |side: usize, muscle: bool| {
        pts(&move |s: &Snapshot| {
            let c = s.chains[0][side];
            (s.t, 1000.0 * if muscle { c.lm } else { c.ls })
        })
    };
    panel(
        &panels[2],
        "Joint 1 muscle and spring lengths",
        "t (s)",
        "length (mm)",
        &[
            Series {
                label: "muscle R",
                color: BLUE,
                points: len(0, true),
            },
            Series {
                label: "muscle L",
                color: RED,
                points: len(1, true),
            },
            Series {
                label: "spring R",
                color: CYAN,
                points: len(0, false),
            },
            Series {
                label: "spring L",
                color: MAGENTA,
                points: len(1, false),
            },
        ],
    )?;
    panel(
        &panels[3],
        "Centre of mass path",
        "x (mm)",
        "y (mm)",
        &[Series {
            label: "CoM",
            color: BLACK,
            points: pts(&|s| (s.com[0] * 1000.0, s.com[1] * 1000.0)),
        }],
    )?;
    root.present()?;
    Ok(())
}
