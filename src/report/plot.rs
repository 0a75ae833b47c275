//! Figures, drawn with plotters as PNG (with the font shipped in
//! `assets/fonts`, so that text renders on a machine with no fonts
//! installed) and as SVG beside it, for papers.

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

/// Draws one figure body twice: into the PNG at `$path` and into an SVG of
/// the same name beside it (`$root` is the drawing area; the body returns
/// `Result<(), PlotError>`).
macro_rules! png_and_svg {
    ($path:expr, $size:expr, |$root:ident| $body:block) => {{
        let path: &std::path::Path = $path;
        $crate::report::plot::register_font();
        let svg = path.with_extension("svg");
        $crate::store::make_way(path)?;
        $crate::store::make_way(&svg)?;
        {
            let $root = plotters::prelude::BitMapBackend::new(path, $size).into_drawing_area();
            (|| -> Result<(), $crate::report::plot::PlotError> { $body })()?;
        }
        let $root = plotters::prelude::SVGBackend::new(&svg, $size).into_drawing_area();
        (|| -> Result<(), $crate::report::plot::PlotError> { $body })()
    }};
}
pub(crate) use png_and_svg;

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

/// The legend of a chart's labelled series, in one style for every figure.
pub fn legend<'a, DB: DrawingBackend + 'a, CT: plotters::coord::CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    font_size: u32,
) -> Result<(), PlotError>
where
    DB::ErrorType: 'static,
{
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", font_size))
        .draw()?;
    Ok(())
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
    panel_marked(area, title, x_label, y_label, series, &[])
}

/// A vertical dashed line at `x` with a legend entry: a phase boundary.
pub struct Marker<'a> {
    pub x: f64,
    pub label: &'a str,
}

/// Draws one panel of line series with vertical markers.
pub fn panel_marked<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    markers: &[Marker],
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
    for m in markers {
        let grey = RGBColor(90, 90, 90);
        let n = 24;
        // Dashes: every other of n segments from bottom to top.
        let dashes = (0..n).step_by(2).map(|k| {
            let at = |k: usize| y0 + (y1 - y0) * k as f64 / n as f64;
            PathElement::new(vec![(m.x, at(k)), (m.x, at(k + 1))], grey.stroke_width(2))
        });
        chart
            .draw_series(dashes)?
            .label(m.label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 7, y)], grey.stroke_width(2)));
    }
    if series.len() + markers.len() > 1 {
        legend(&mut chart, 13)?;
    }
    Ok(())
}

/// A figure like the paper's Figure 5: the forward speed, the centre of
/// mass's path (equal axes), and for every joint its angle against its
/// target and its muscle and spring lengths (small multiples); with the
/// pneumatic actuator, which has no target, each muscle's gauge pressure too.
pub fn simulation_figure(path: &Path, snaps: &[Snapshot]) -> Result<(), PlotError> {
    let joints = snaps.first().map_or(0, |s| s.phi_des.len());
    let air = snaps.first().is_some_and(|s| !s.muscles.is_empty());
    let per = if air { 3 } else { 2 };
    let cols = joints.clamp(1, 4);
    let rows = joints.div_ceil(cols);
    let size = (1400, 420 + per as u32 * 320 * rows as u32);
    png_and_svg!(path, size, |root| {
        root.fill(&WHITE)?;
        let (top, rest) = root.split_vertically(420);
        let top = top.split_evenly((1, 2));
        let pts = |f: &dyn Fn(&Snapshot) -> (f64, f64)| snaps.iter().map(f).collect::<Vec<_>>();
        panel(
            &top[0],
            "Forward speed",
            "time t (s)",
            "v_t (mm/s)",
            &[Series {
                label: "v_t",
                color: BLUE,
                points: pts(&|s| (s.t, s.vt * 1000.0)),
            }],
        )?;
        com_path(&top[1], &pts(&|s| (s.com[0] * 1000.0, s.com[1] * 1000.0)))?;
        let cells = rest.split_evenly((per * rows, cols));
        for j in 0..joints {
            let (r, c) = (j / cols, j % cols);
            let n = j + 1;
            let angle = Series {
                label: &format!("φ{n}"),
                color: BLUE,
                points: pts(&|s| (s.t, s.y[3 + j].to_degrees())),
            };
            let target = Series {
                label: &format!("target φ{n},d"),
                color: RED,
                points: pts(&|s| (s.t, s.phi_des[j].to_degrees())),
            };
            let angles = if air {
                vec![angle]
            } else {
                vec![angle, target]
            };
            panel(
                &cells[per * r * cols + c],
                &format!("Joint {n} angle"),
                "time t (s)",
                &format!("φ{n} (deg)"),
                &angles,
            )?;
            if air {
                let gauge = |side: usize| {
                    pts(&move |s: &Snapshot| (s.t, s.muscles[j][side].gauge / 1000.0))
                };
                panel(
                    &cells[(per * r + 2) * cols + c],
                    &format!("Joint {n} muscle pressures"),
                    "time t (s)",
                    "gauge pressure (kPa)",
                    &[
                        Series {
                            label: "right muscle",
                            color: BLUE,
                            points: gauge(0),
                        },
                        Series {
                            label: "left muscle",
                            color: RED,
                            points: gauge(1),
                        },
                    ],
                )?;
            }
            let len = |side: usize, muscle: bool| {
                pts(&move |s: &Snapshot| {
                    let ch = s.chains[j][side];
                    (s.t, 1000.0 * if muscle { ch.lm } else { ch.ls })
                })
            };
            panel(
                &cells[(per * r + 1) * cols + c],
                &format!("Joint {n} chain lengths"),
                "time t (s)",
                "length (mm)",
                &[
                    Series {
                        label: "muscle lm, right",
                        color: BLUE,
                        points: len(0, true),
                    },
                    Series {
                        label: "muscle lm, left",
                        color: RED,
                        points: len(1, true),
                    },
                    Series {
                        label: "spring ls, right",
                        color: CYAN,
                        points: len(0, false),
                    },
                    Series {
                        label: "spring ls, left",
                        color: MAGENTA,
                        points: len(1, false),
                    },
                ],
            )?;
        }
        root.present()?;
        Ok(())
    })
}

/// The centre of mass's path with one scale on both axes (a millimetre is
/// as long across as up), start and end marked.
fn com_path<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    points: &[(f64, f64)],
) -> Result<(), PlotError>
where
    DB::ErrorType: 'static,
{
    let series = [Series {
        label: "centre of mass",
        color: BLACK,
        points: points.to_vec(),
    }];
    let ((x0, x1), (y0, y1)) = bounds(series.iter());
    // Grow the shorter span so that data units per pixel match.
    let (w, h) = area.dim_in_pixel();
    let (pw, ph) = ((w as f64 - 90.0).max(1.0), (h as f64 - 80.0).max(1.0));
    let per_px = ((x1 - x0) / pw).max((y1 - y0) / ph);
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let (hx, hy) = (per_px * pw / 2.0, per_px * ph / 2.0);
    let mut chart = ChartBuilder::on(area)
        .caption("Centre of mass path (equal axes)", ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d((cx - hx)..(cx + hx), (cy - hy)..(cy + hy))?;
    chart
        .configure_mesh()
        .x_desc("x (mm)")
        .y_desc("y (mm)")
        .label_style(("sans-serif", 13))
        .draw()?;
    chart
        .draw_series(LineSeries::new(
            points.iter().copied(),
            BLACK.stroke_width(2),
        ))?
        .label("path")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLACK.stroke_width(2)));
    if let (Some(&a), Some(&b)) = (points.first(), points.last()) {
        chart
            .draw_series(std::iter::once(Circle::new(a, 5, GREEN.filled())))?
            .label("start")
            .legend(|(x, y)| Circle::new((x + 9, y), 5, GREEN.filled()));
        chart
            .draw_series(std::iter::once(Circle::new(b, 5, RED.filled())))?
            .label("end")
            .legend(|(x, y)| Circle::new((x + 9, y), 5, RED.filled()));
    }
    legend(&mut chart, 13)?;
    Ok(())
}
