//! What `pamsnake fit` writes: the summary, `fitted.toml`, `residuals.csv`
//! and figures like the paper's Fig. 5 with the measurement overlaid.

use std::io::Write;
use std::path::Path;

use plotters::prelude::*;

use super::{residuals, FitResult, FitStudy, Kind, Method, Transform};
use crate::report::plot::{panel, register_font, PlotError, Series};

/// The summary table people read: per variable start, fit, ±σ, and
/// whether the data determine it; per signal the misfit.
pub fn summary(study: &FitStudy, r: &FitResult) -> String {
    let mut out = String::new();
    let method = study.settings.uncertainty;
    out += &format!(
        "{:<28} {:>12} {:>12} {:>12}  {:<29} identifiable\n",
        "variable",
        "start",
        "fitted",
        "± 1σ",
        format!("95% interval ({})", method.name())
    );
    for (v, e) in study.variables.iter().zip(&r.estimates) {
        let interval = match e.interval {
            Some(iv) => format!(
                "{}{:.5}, {:.5}{}",
                if iv.open[0] { "(bound " } else { "[" },
                iv.two[0],
                iv.two[1],
                if iv.open[1] { " bound)" } else { "]" }
            ),
            None => "—".to_string(),
        };
        out += &format!(
            "{:<28} {:>12.5} {:>12.5} {:>12.3e}  {:<29} {}\n",
            v.name,
            e.start,
            e.value,
            e.sigma,
            interval,
            match &e.not_identifiable {
                None => "yes".to_string(),
                Some(why) => format!("NO — {why}"),
            }
        );
    }
    out += "\nsignal        weight   misfit start   misfit fitted   unit\n";
    let several = study.trials.len() > 1;
    let fmt_start = |m: Option<f64>| m.map_or("failed".to_string(), |m| format!("{m:.5}"));
    let mut i = 0;
    for (k, t) in study.trials.iter().enumerate() {
        for s in &t.experiment.signals {
            let start = fmt_start(r.start_misfit.as_ref().map(|m| m.per_signal[i]));
            out += &format!(
                "{:<12} {:>7.3} {:>14} {:>15.5}   {} (RMS)\n",
                study.signal_name(t, s),
                s.weight,
                start,
                r.misfit.per_signal[i],
                s.unit()
            );
            i += 1;
        }
        if several {
            out += &format!(
                "{:<12} {:>7.3} {:>14} {:>15.5}   weighted RMS of trial {}\n",
                format!("{}/all", t.name),
                t.weight,
                fmt_start(r.start_misfit.as_ref().map(|m| m.per_trial[k])),
                r.misfit.per_trial[k],
                t.name
            );
        }
    }
    let start = r
        .start_misfit
        .as_ref()
        .map(|m| format!("{:.5}", m.total))
        .unwrap_or_else(|| "failed".into());
    out += &format!(
        "{:<12} {:>7} {:>14} {:>15.5}   weighted RMS\n",
        "total", "", start, r.misfit.total
    );
    out += &format!(
        "\npolish (Levenberg–Marquardt from {} distinct point(s) of the {} search):\n",
        r.starts.len(),
        study.settings.optimizer
    );
    for p in &r.starts {
        out += &format!(
            "  misfit {:.6} -> {:.6} in {} iteration(s): {}\n",
            p.from_misfit,
            p.misfit,
            p.iterations,
            p.stop.describe()
        );
    }
    for (trial, t) in study.trials.iter().zip(&r.transforms) {
        let Some(t) = t else { continue };
        let exp = &trial.experiment;
        let unit = exp
            .signals
            .iter()
            .find(|s| s.kind == Kind::Com)
            .map_or("mm", |s| s.unit());
        let of = if study.trials.len() > 1 {
            format!(" of trial {}", trial.name)
        } else {
            String::new()
        };
        out += &format!(
            "\ncentre of mass frame{of} ({}): record = {:.6} {unit}/mm · R({:.4}°) · model + ({:.4}, {:.4}) {unit}; the robot's start heading lies at {:.4}° in the record\n",
            exp.frame.name(),
            t.scale,
            t.rotation.to_degrees(),
            t.shift[0],
            t.shift[1],
            t.rotation.to_degrees(),
        );
    }
    out += &format!("\nuncertainty: {}\n", describe(study));
    for &(i, x, m) in &r.lower {
        out += &format!(
            "WARNING: {}'s profile found a lower misfit than the fit's, {m:.6} at {x:.6}: the fit is not the minimum along it; refit from there (e.g. more `fit.starts`)\n",
            study.variables[i].name
        );
    }
    out += &format!(
        "simulations: {} in all ({} for the uncertainty), at rtol = atol = {:e} (the fit's tolerance; fitted.toml keeps the scenario's own)\n",
        r.simulations,
        r.uncertainty_simulations,
        study.settings.tolerance,
    );
    if r.worse_than_start {
        out += &format!("\n{NOT_IMPROVED}\n");
    }
    out
}

/// What the summary, fitted.toml and the command say when nothing beat the start.
pub const NOT_IMPROVED: &str = "THE FIT IS NO BETTER THAN THE STARTING DESIGN: the search and the polish found no design with a smaller misfit; fitted.toml holds the best point found, which is no better than the start: it is not a fit";

/// What the intervals are, for the summary.
fn describe(study: &FitStudy) -> String {
    let linear = "± 1σ is the linearised standard error — the sandwich covariance of the weighted least squares from the residuals' Jacobian at the fit (central differences, step 1e-3 of each variable's range), the noise per signal estimated from the fitted residuals; approximate where the misfit is not quadratic over ±1σ (a ridge, a kink)";
    let chosen = match study.settings.uncertainty {
        Method::Profile => "the 95% interval is the profile likelihood's: the variable stepped out from the fit with the others re-optimised, to where the misfit has risen by Δχ² = 4 × its level (the level: 1 with weights ∝ 1/noise², else the sandwich's variance over the curvature's)".to_string(),
        Method::Bootstrap => format!("the 95% interval is the basic bootstrap's, from {} parametric-bootstrap refits (the fitted simulation plus noise of the fitted size, refitted from the fit): the fit minus the refits' 2.5–97.5% spread about it, mirrored", study.settings.bootstrap),
        Method::Linear => "the 95% interval is the fit ± 2σ".to_string(),
    };
    format!("{chosen}; {linear}; identifiable: a misfit slice across each variable's bounds, the others held at the fit, rises above the noise")
}

/// `fitted.toml`: the fitted scenario, with what it fits in a header.
pub fn fitted_toml(study: &FitStudy, r: &FitResult) -> String {
    let files: Vec<String> = study
        .trials
        .iter()
        .map(|t| t.experiment.file.display().to_string())
        .collect();
    let mut out = format!(
        "# Fitted by `pamsnake fit {}` to {}: weighted RMS misfit {:.6}\n",
        study.origin,
        files.join(", "),
        r.misfit.total
    );
    if r.worse_than_start {
        out += &format!("# {NOT_IMPROVED}\n");
    }
    for (v, e) in study.variables.iter().zip(&r.estimates) {
        out += &format!(
            "# {} = {} ± {:.3e}{}\n",
            v.name,
            e.value,
            e.sigma,
            if e.not_identifiable.is_some() {
                " (not identifiable)"
            } else {
                ""
            }
        );
    }
    for v in study.variables.iter().filter(|v| v.key.is_none()) {
        out += &format!(
            "# fitted time offset of trial {}: {} s\n",
            study.trials[v.trial].name, r.offsets[v.trial]
        );
    }
    if study.trials.iter().any(|t| !t.overrides.is_empty()) {
        out += "# each trial's own keys (`set`) are not in this scenario\n";
    }
    out + "\n" + &r.scenario.to_toml()
}

/// The file names of trial `i`'s outputs: `stem.ext` with one trial,
/// `stem-NAME.ext` with several.
pub fn trial_file(study: &FitStudy, i: usize, stem: &str, ext: &str) -> String {
    if study.trials.len() > 1 {
        format!("{stem}-{}.{ext}", study.trials[i].name)
    } else {
        format!("{stem}.{ext}")
    }
}

/// `residuals.csv` of trial `i`: per sample, measured, simulated and
/// residual of every signal.
pub fn write_residuals(
    path: &Path,
    study: &FitStudy,
    r: &FitResult,
    i: usize,
) -> std::io::Result<()> {
    let exp = &study.trials[i].experiment;
    let (trace, offset) = (&r.traces[i], r.offsets[i]);
    crate::store::make_way(path)?;
    let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
    let mut header = vec!["t_s".to_string(), "t_sim_s".to_string()];
    for s in &exp.signals {
        let comps: Vec<String> = match s.kind {
            Kind::Com => vec!["com_x".into(), "com_y".into()],
            _ => vec![s.name.clone()],
        };
        for c in comps {
            for what in ["measured", "simulated", "residual"] {
                let unit = if s.unit() == "px" {
                    "px"
                } else {
                    s.kind.unit_suffix()
                };
                header.push(format!("{c}_{what}_{unit}"));
            }
        }
    }
    writeln!(f, "{}", header.join(","))?;
    if trace.t.is_empty() {
        return f.flush();
    }
    let sims: Vec<Vec<[f64; 2]>> = exp
        .signals
        .iter()
        .map(|s| trace.signal(exp, s, offset))
        .collect();
    for (i, (t, ts)) in exp.t.iter().zip(exp.sim_times(offset)).enumerate() {
        let mut row = vec![format!("{t}"), format!("{ts}")];
        for (s, sim) in exp.signals.iter().zip(&sims) {
            for (&m, &x) in s.values[i].iter().zip(&sim[i]).take(s.kind.components()) {
                row.extend([format!("{m}"), format!("{x}"), format!("{}", x - m)]);
            }
        }
        writeln!(f, "{}", row.join(","))?;
    }
    debug_assert_eq!(residuals(exp, trace, offset).len(), exp.residual_count());
    f.flush()
}

/// A figure like the paper's Fig. 5: joint 1's measured and simulated angle
/// (with the target, in PD mode), the muscle and spring lengths, the
/// forward speed, and the centre of mass's displacement, over the
/// experiment's window; with the pneumatic actuator also joint 1's muscle
/// pressures, and muscle and spring lengths in panels of their own. Every
/// measured signal of joint 1 is drawn over its simulated twin.
/// Trial `i`'s.
pub fn overlay_figure(
    path: &Path,
    study: &FitStudy,
    r: &FitResult,
    i: usize,
) -> Result<(), PlotError> {
    register_font();
    let exp = &study.trials[i].experiment;
    let (tr, offset) = (&r.traces[i], r.offsets[i]);
    let pneumatic = tr.p.first().is_some_and(|p| !p.is_empty());
    crate::store::make_way(path)?;
    let size = if pneumatic {
        (1400, 1500)
    } else {
        (1400, 1000)
    };
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE)?;
    let panels = root.split_evenly((if pneumatic { 3 } else { 2 }, 2));
    let t_exp: Vec<f64> = exp.sim_times(offset).collect();
    let (t0, t1) = (t_exp[0], t_exp[t_exp.len() - 1]);
    let window: Vec<usize> = (0..tr.t.len())
        .filter(|&k| tr.t[k] >= t0 && tr.t[k] <= t1)
        .collect();
    let sim = |f: &dyn Fn(usize) -> f64| -> Vec<(f64, f64)> {
        window.iter().map(|&k| (tr.t[k], f(k))).collect()
    };
    let measured = |kind: Kind, c: usize| -> Vec<(f64, f64)> {
        exp.signals
            .iter()
            .find(|s| s.kind == kind)
            .map(|s| {
                t_exp
                    .iter()
                    .zip(&s.values)
                    .map(|(&t, v)| (t, v[c]))
                    .collect()
            })
            .unwrap_or_default()
    };
    let mut angle = vec![
        Series {
            label: "measured",
            color: BLACK,
            points: measured(Kind::Joint(1), 0),
        },
        Series {
            label: "simulated",
            color: BLUE,
            points: sim(&|k| tr.phi[k][0].to_degrees()),
        },
    ];
    if !pneumatic {
        // The pneumatic actuator follows valves, not a target angle.
        angle.push(Series {
            label: "target",
            color: RED,
            points: sim(&|k| tr.phi_des[k][0].to_degrees()),
        });
    }
    angle.retain(|s| !s.points.is_empty());
    let title = if pneumatic {
        "Joint 1 angle: measured, simulated (fit)"
    } else {
        "Joint 1 angle: measured, simulated (fit), target"
    };
    panel(
        &panels[0],
        title,
        "simulated time t (s)",
        "phi1 (deg)",
        &angle,
    )?;
    // Joint 1's per-side quantities: measured (black, grey, brown, green)
    // where it is, and simulated (coloured).
    let measured_colors = [
        BLACK,
        RGBColor(120, 120, 120),
        RGBColor(140, 80, 20),
        RGBColor(60, 120, 60),
    ];
    type PerSide = (&'static str, &'static str, RGBColor, Kind);
    let sides = |what: &[PerSide], value: &dyn Fn(Kind, usize) -> f64| {
        // Measured first, so that the simulated lines are drawn over them.
        let mut out: Vec<Series> = Vec::new();
        for &(_, label, _, kind) in what {
            let points = measured(kind, 0);
            if !points.is_empty() {
                out.push(Series {
                    label,
                    color: measured_colors[out.len() % measured_colors.len()],
                    points,
                });
            }
        }
        out.extend(what.iter().map(|&(label, _, color, kind)| Series {
            label,
            color,
            points: sim(&|k| value(kind, k)),
        }));
        out
    };
    let value = |kind: Kind, k: usize| match kind {
        Kind::Muscle(j, s) => 1000.0 * tr.lm[k][j - 1][s],
        Kind::Spring(j, s) => 1000.0 * tr.ls[k][j - 1][s],
        Kind::Pressure(j, s) => tr.p[k][j - 1][s] / 1000.0,
        _ => f64::NAN,
    };
    let muscles: [PerSide; 2] = [
        ("muscle R", "muscle R measured", BLUE, Kind::Muscle(1, 0)),
        ("muscle L", "muscle L measured", RED, Kind::Muscle(1, 1)),
    ];
    let springs: [PerSide; 2] = [
        ("spring R", "spring R measured", CYAN, Kind::Spring(1, 0)),
        ("spring L", "spring L measured", MAGENTA, Kind::Spring(1, 1)),
    ];
    let mut next = 1;
    if pneumatic {
        let pressures: [PerSide; 2] = [
            (
                "pressure R",
                "pressure R measured",
                BLUE,
                Kind::Pressure(1, 0),
            ),
            (
                "pressure L",
                "pressure L measured",
                RED,
                Kind::Pressure(1, 1),
            ),
        ];
        panel(
            &panels[1],
            "Joint 1 muscle gauge pressures (simulated, fit; measured)",
            "simulated time t (s)",
            "gauge pressure (kPa)",
            &sides(&pressures, &value),
        )?;
        panel(
            &panels[2],
            "Joint 1 muscle lengths (simulated, fit; measured)",
            "simulated time t (s)",
            "length (mm)",
            &sides(&muscles, &value),
        )?;
        panel(
            &panels[3],
            "Joint 1 spring lengths (simulated, fit; measured)",
            "simulated time t (s)",
            "length (mm)",
            &sides(&springs, &value),
        )?;
        next = 4;
    } else {
        let both = [muscles, springs].concat();
        panel(
            &panels[1],
            "Joint 1 muscle and spring lengths (simulated, fit; measured)",
            "simulated time t (s)",
            "length (mm)",
            &sides(&both, &value),
        )?;
        next += 1;
    }
    let mut speed = vec![
        Series {
            label: "measured",
            color: BLACK,
            points: measured(Kind::Speed, 0),
        },
        Series {
            label: "simulated",
            color: BLUE,
            points: sim(&|k| tr.vt[k] * 1000.0),
        },
    ];
    speed.retain(|s| !s.points.is_empty());
    panel(
        &panels[next],
        "Forward speed",
        "simulated time t (s)",
        "v_t (mm/s)",
        &speed,
    )?;
    // The simulated path as the misfit compares it: carried into the
    // record's frame by the fitted transform (or, with no path measured,
    // from its first sample).
    let k0 = window.first().copied().unwrap_or(0);
    let frame = exp
        .signals
        .iter()
        .find(|s| s.kind == Kind::Com)
        .zip(r.transforms[i])
        .map(|(s, t)| (t, s.unit()));
    let (transform, com_unit) = frame.unwrap_or_else(|| {
        let shift = tr
            .com
            .get(k0)
            .map_or([0.0; 2], |c| [-1000.0 * c[0], -1000.0 * c[1]]);
        (
            Transform {
                shift,
                ..Transform::IDENTITY
            },
            "mm",
        )
    });
    let mut com = vec![
        Series {
            label: "measured",
            color: BLACK,
            points: {
                let x = measured(Kind::Com, 0);
                let y = measured(Kind::Com, 1);
                x.iter().zip(&y).map(|(a, b)| (a.1, b.1)).collect()
            },
        },
        Series {
            label: "simulated",
            color: BLUE,
            points: window
                .iter()
                .map(|&k| {
                    let p = transform.apply([1000.0 * tr.com[k][0], 1000.0 * tr.com[k][1]]);
                    (p[0], p[1])
                })
                .collect(),
        },
    ];
    com.retain(|s| !s.points.is_empty());
    panel(
        &panels[next + 1],
        &format!(
            "Centre of mass path, the record's frame (simulated: {})",
            exp.frame.name()
        ),
        &format!("x ({com_unit})"),
        &format!("y ({com_unit})"),
        &com,
    )?;
    root.present()?;
    Ok(())
}

/// Where the profile figure clips Δχ².
const CLIP: f64 = 25.0;

/// Each variable's misfit slice as Δχ² (the misfit's rise in units of the
/// estimated noise), the fit and ±1σ marked: across its bounds (top), and
/// across the fit ± 3σ (below; the slice's points there), where a well
/// determined variable's valley is narrower than a pixel of the bounds.
pub fn profile_figure(path: &Path, study: &FitStudy, r: &FitResult) -> Result<(), PlotError> {
    register_font();
    let d = study.variables.len();
    let cols = d.min(3);
    let rows = d.div_ceil(cols);
    crate::store::make_way(path)?;
    let root =
        BitMapBackend::new(path, (470 * cols as u32, 2 * 380 * rows as u32)).into_drawing_area();
    root.fill(&WHITE)?;
    let panels = root.split_evenly((2 * rows, cols));
    for (i, (v, e)) in study.variables.iter().zip(&r.estimates).enumerate() {
        let (row, col) = (i / cols, i % cols);
        let title = if e.not_identifiable.is_some() {
            format!("{} (not identifiable)", v.name)
        } else {
            v.name.clone()
        };
        let x_label = match v.key {
            Some(k) => format!("{} ({})", k.name, key_unit(k.name)),
            None => "time offset (s)".to_string(),
        };
        let sigma = (e.sigma.is_finite() && e.sigma < v.hi - v.lo).then_some(e.sigma);
        let whole = slice_series(e, (v.lo, v.hi), sigma);
        panel(
            &panels[2 * row * cols + col],
            &title,
            &x_label,
            "Δχ² from the fit (dimensionless)",
            &whole,
        )?;
        // Near the fit: the ±3σ slice and the profile's walk, whichever is wider.
        let mut near = sigma.map(|s| (e.value - 3.01 * s, e.value + 3.01 * s));
        for p in &e.profiled {
            let (a, b) = near.unwrap_or((p.0, p.0));
            near = Some((a.min(p.0), b.max(p.0)));
        }
        if let Some(near) = near.filter(|n| n.1 > n.0) {
            let mut zoom = slice_series(e, near, sigma);
            if !e.profiled.is_empty() {
                zoom.push(Series {
                    label: "profile (others re-optimised)",
                    color: GREEN,
                    points: e.profiled.iter().map(|p| (p.0, p.2.min(CLIP))).collect(),
                });
                zoom.push(Series {
                    label: "profile's 2σ level",
                    color: CYAN,
                    points: vec![(near.0, 4.0 * e.level), (near.1, 4.0 * e.level)],
                });
            }
            if zoom[0].points.len() >= 2 || !e.profiled.is_empty() {
                panel(
                    &panels[(2 * row + 1) * cols + col],
                    &format!("{} near the fit", v.name),
                    &x_label,
                    "Δχ² from the fit (dimensionless)",
                    &zoom,
                )?;
            }
        }
    }
    root.present()?;
    Ok(())
}

/// The series of one slice panel over `range`: the slice's points there
/// (Δχ² clipped at [`CLIP`]), Δχ² = 1, the fit and, with σ, fit ± 1σ.
fn slice_series(
    e: &super::Estimate,
    range: (f64, f64),
    sigma: Option<f64>,
) -> Vec<Series<'static>> {
    let profile: Vec<(f64, f64)> = e
        .profile
        .iter()
        .filter(|p| p.2.is_finite() && p.0 >= range.0 && p.0 <= range.1)
        .map(|p| (p.0, p.2.min(CLIP)))
        .collect();
    let bar = |x: f64| vec![(x, 0.0), (x, CLIP)];
    let mut series = vec![
        Series {
            label: "misfit slice",
            color: BLUE,
            points: profile,
        },
        Series {
            label: "Δχ² = 1",
            color: BLACK,
            points: vec![(range.0, 1.0), (range.1, 1.0)],
        },
        Series {
            label: "fit",
            color: RED,
            points: bar(e.value),
        },
    ];
    if let Some(sigma) = sigma {
        series.push(Series {
            label: "fit − 1σ",
            color: MAGENTA,
            points: bar(e.value - sigma),
        });
        series.push(Series {
            label: "fit + 1σ",
            color: MAGENTA,
            points: bar(e.value + sigma),
        });
    }
    series
}

/// A key's unit as its name states it (`kp_nm_per_rad` → N·m/rad), or
/// "dimensionless" (friction coefficients, κ, tolerances).
fn key_unit(name: &str) -> &'static str {
    match name {
        // Longest suffixes first: `k_n_per_mm` is in N/mm, not mm.
        n if n.ends_with("_n_per_mm") => "N/mm",
        n if n.ends_with("_mm_s") => "mm/s",
        n if n.ends_with("_mm") => "mm",
        n if n.ends_with("_nm_per_rad") => "N·m/rad",
        n if n.ends_with("_nms_per_rad") => "N·m·s/rad",
        n if n.ends_with("_deg") => "deg",
        n if n.ends_with("_hz") => "Hz",
        n if n.ends_with("_kg") => "kg",
        n if n.ends_with("_m_s2") => "m/s²",
        n if n.ends_with("_kpa") => "kPa",
        n if n.ends_with("_dm3_s_bar") => "dm³/(s·bar)",
        n if n.ends_with("_ml") => "mL",
        n if n.ends_with("_ms") => "ms",
        n if n.ends_with("_s") => "s",
        _ => "dimensionless",
    }
}

#[cfg(test)]
mod tests {
    use super::key_unit;

    #[test]
    fn every_fittable_key_has_its_unit_on_the_profile_axis() {
        use crate::scenario::{Kind, KEYS};
        for k in KEYS.iter().filter(|k| k.kind == Kind::Real) {
            let want = match k.name {
                "k_n_per_mm" => "N/mm",
                "eps_mm_s" => "mm/s",
                "kp_nm_per_rad" => "N·m/rad",
                "kd_nms_per_rad" => "N·m·s/rad",
                "m_kg" => "kg",
                "g_m_s2" => "m/s²",
                "frequency_hz" => "Hz",
                "joint_damping_nms_per_rad" => "N·m·s/rad",
                "supply_kpa" => "kPa",
                "c_dm3_s_bar" => "dm³/(s·bar)",
                "dead_ml" => "mL",
                "switch_ms" => "ms",
                n if n.ends_with("_deg") => "deg",
                n if n.ends_with("_mm") => "mm",
                n if n.ends_with("_s") => "s",
                "contraction_limit" | "mu_n" | "mu_f" | "mu_b" | "rtol" | "atol" | "duty"
                | "end_k" | "b" | "polytropic_n" => "dimensionless",
                other => panic!("`{other}`: which unit is its axis in?"),
            };
            assert_eq!(key_unit(k.name), want, "{}", k.path());
        }
    }
}
