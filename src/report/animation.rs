//! `simulate --animate FILE.gif`: the robot in motion, drawn from the f64
//! reference's snapshots. Links as outlines, each joint's two chains as
//! muscle (coloured by its state, or by its pressure with the pneumatic
//! actuator) and spring, the centre of mass trail, and a readout of time,
//! forward speed and the speed-up over real time.

use std::path::Path;

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::plot::PlotError;
use super::Snapshot;
use crate::model::chain::{self, SIDES};
use crate::model::kinematics::{joints, link_angles, right};
use crate::model::{Actuator, ChainState, Model};

/// Frame timing: `fps` frames a second, each `speedup` × its display time
/// of simulated time.
#[derive(Clone, Copy, Debug)]
pub struct Timing {
    pub fps: u32,
    pub speedup: f64,
}

impl Timing {
    /// A frame's display time as GIF stores it (whole hundredths of a second).
    pub fn delay_s(&self) -> f64 {
        ((100.0 / self.fps as f64).round().max(1.0)) / 100.0
    }

    /// Samples of `sample_s` between frames (at least 1).
    pub fn every(&self, sample_s: f64) -> u64 {
        ((self.speedup * self.delay_s() / sample_s).round() as u64).max(1)
    }

    /// The speed-up the frames really show, after rounding to samples and
    /// to GIF's hundredths.
    pub fn shown_speedup(&self, sample_s: f64) -> f64 {
        self.every(sample_s) as f64 * sample_s / self.delay_s()
    }
}

/// Width of the picture; the height follows the robot's extent.
const WIDTH: u32 = 640;
const TOP: i32 = 34;
const BOTTOM: i32 = 34;

fn state_colour(s: ChainState) -> RGBColor {
    match s {
        ChainState::Slack => RGBColor(190, 190, 190),
        ChainState::Passive => RGBColor(31, 119, 180),
        ChainState::Active => RGBColor(214, 39, 40),
        ChainState::Limit => RGBColor(148, 103, 189),
    }
}

/// White-blue to red over gauge pressure 0 … supply.
fn pressure_colour(f: f64) -> RGBColor {
    let f = f.clamp(0.0, 1.0);
    let lerp = |a: f64, b: f64| (a + f * (b - a)).round() as u8;
    RGBColor(lerp(160.0, 214.0), lerp(200.0, 39.0), lerp(230.0, 40.0))
}

/// A chain drawn: muscle anchor, junction, spring anchor (world, m), colour.
type Chain = ([f64; 2], [f64; 2], [f64; 2], RGBColor);

/// The drawing of one instant in the world frame (m): link outlines and
/// chains.
struct Pose {
    links: Vec<[[f64; 2]; 4]>,
    chains: Vec<Chain>,
}

fn pose(model: &Model, s: &Snapshot) -> Pose {
    let robot = &model.robot;
    let n = robot.dofs();
    let q = &s.y[..n];
    let theta = link_angles(q, robot.links);
    let joint = joints(q, robot.links, robot.h1);
    let links = (0..robot.links)
        .map(|i| {
            let (a, b) = (joint[i], joint[i + 1]);
            // Half the width along the link's right (body +x) direction.
            let side = right(theta[i].sin(), theta[i].cos());
            let r = [side[0] * robot.w, side[1] * robot.w];
            [
                [a[0] + r[0], a[1] + r[1]],
                [b[0] + r[0], b[1] + r[1]],
                [b[0] - r[0], b[1] - r[1]],
                [a[0] - r[0], a[1] - r[1]],
            ]
        })
        .collect();
    let mut chains = Vec::new();
    for (j, sides) in s.chains.iter().enumerate() {
        for (idx, c) in sides.iter().enumerate() {
            let (a, b) = chain::anchors(robot, SIDES[idx], joint[j + 1], theta[j], theta[j + 1]);
            let colour = match (model.actuator, s.muscles.get(j)) {
                (Actuator::Pneumatic, Some(m)) => {
                    pressure_colour(m[idx].gauge / model.pneumatic.supply)
                }
                _ => state_colour(c.state),
            };
            chains.push((a, c.p3, b, colour));
        }
    }
    Pose { links, chains }
}

/// Writes the animated GIF of `frames` (snapshots a frame apart).
pub fn write_gif(
    path: &Path,
    model: &Model,
    frames: &[Snapshot],
    timing: Timing,
    sample_s: f64,
) -> Result<(), PlotError> {
    super::plot::register_font();
    if frames.is_empty() {
        return Err("no frames to draw (the simulation recorded no sample)".into());
    }
    let poses: Vec<Pose> = frames.iter().map(|s| pose(model, s)).collect();
    // Screen axes: the robot's forward direction (world +y) to the right,
    // its right side (world +x) down; one scale for both.
    let to_uv = |p: [f64; 2]| (p[1], p[0]);
    // The robot's extent around its centre of mass, over every frame.
    let mut reach = [0.0f64; 2];
    let mut path_lo = [f64::INFINITY; 2];
    let mut path_hi = [f64::NEG_INFINITY; 2];
    for (s, p) in frames.iter().zip(&poses) {
        let (cu, cv) = to_uv(s.com);
        path_lo = [path_lo[0].min(cu), path_lo[1].min(cv)];
        path_hi = [path_hi[0].max(cu), path_hi[1].max(cv)];
        for c in p
            .links
            .iter()
            .flatten()
            .chain(p.chains.iter().map(|c| &c.1))
        {
            let (u, v) = to_uv(*c);
            reach = [reach[0].max((u - cu).abs()), reach[1].max((v - cv).abs())];
        }
    }
    if !(reach[0].is_finite()
        && reach[1].is_finite()
        && path_hi[0].is_finite()
        && path_hi[1].is_finite())
    {
        return Err("the robot's positions are not finite (a diverged design)".into());
    }
    // A camera that stays put when the path fits beside the robot, and
    // follows the centre of mass when the robot travels further.
    let travel = [path_hi[0] - path_lo[0], path_hi[1] - path_lo[1]];
    let follow = travel[0].max(travel[1]) > 0.5 * reach[0].max(reach[1]);
    let half = if follow {
        reach
    } else {
        [reach[0] + travel[0] / 2.0, reach[1] + travel[1] / 2.0]
    };
    let span = half[0].max(half[1]).max(1e-6);
    let (w_m, h_m) = (2.0 * half[0] + 0.16 * span, 2.0 * half[1] + 0.16 * span);
    let scale = WIDTH as f64 / w_m;
    let plot_h = ((h_m * scale).round() as i32).clamp(160, 480);
    let scale = scale.min(plot_h as f64 / h_m);
    let height = (plot_h + TOP + BOTTOM) as u32;
    let fixed = (
        (path_lo[0] + path_hi[0]) / 2.0,
        (path_lo[1] + path_hi[1]) / 2.0,
    );
    let centre = |s: &Snapshot| if follow { to_uv(s.com) } else { fixed };
    let px = |p: [f64; 2], c: (f64, f64)| -> (i32, i32) {
        let (u, v) = to_uv(p);
        (
            (WIDTH as f64 / 2.0 + (u - c.0) * scale).round() as i32,
            (TOP as f64 + plot_h as f64 / 2.0 + (v - c.1) * scale).round() as i32,
        )
    };
    // Ground lines fixed to the world, a round number of mm apart, so that
    // the motion shows against them.
    let grid_m = [0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0]
        .into_iter()
        .find(|g| w_m / g <= 12.0)
        .unwrap_or(1.0);
    let delay_ms = (timing.delay_s() * 1000.0).round() as u32;
    let shown = timing.shown_speedup(sample_s);
    let speed_label = format!("{shown:.3}")
        .trim_end_matches('0')
        .trim_end_matches('.')
        .to_string();
    let pneumatic = model.actuator == Actuator::Pneumatic;
    let root = BitMapBackend::gif(path, (WIDTH, height), delay_ms)?.into_drawing_area();
    let font = ("sans-serif", 15).into_font();
    let small = ("sans-serif", 13).into_font();
    let left = TextStyle::from(small.clone()).pos(Pos::new(HPos::Left, VPos::Center));
    let right = TextStyle::from(small).pos(Pos::new(HPos::Right, VPos::Center));
    // A scale bar of one grid spacing.
    let bar = (grid_m * scale).round() as i32;
    let grid_label = format!("{} mm", grid_m * 1000.0);
    for (k, (s, p)) in frames.iter().zip(&poses).enumerate() {
        root.fill(&WHITE)?;
        let c = centre(s);
        let px = |q: [f64; 2]| px(q, c);
        let (u0, v0) = (c.0 - w_m / 2.0, c.1 - h_m / 2.0);
        let line = RGBColor(225, 225, 225);
        let mut g = (u0 / grid_m).floor() * grid_m;
        while g <= u0 + w_m {
            let (x, _) = px([0.0, g]);
            root.draw(&PathElement::new(vec![(x, TOP), (x, TOP + plot_h)], line))?;
            g += grid_m;
        }
        let mut g = (v0 / grid_m).floor() * grid_m;
        while g <= v0 + h_m {
            let (_, y) = px([g, 0.0]);
            root.draw(&PathElement::new(vec![(0, y), (WIDTH as i32, y)], line))?;
            g += grid_m;
        }
        // The centre of mass trail so far, and where it is now.
        let trail: Vec<(i32, i32)> = frames[..=k].iter().map(|f| px(f.com)).collect();
        root.draw(&PathElement::new(
            trail,
            RGBColor(44, 160, 44).stroke_width(2),
        ))?;
        for outline in &p.links {
            let pts: Vec<(i32, i32)> = outline.iter().map(|&c| px(c)).collect();
            root.draw(&Polygon::new(
                pts.clone(),
                RGBColor(240, 240, 240).mix(0.9).filled(),
            ))?;
            let mut closed = pts;
            closed.push(closed[0]);
            root.draw(&PathElement::new(
                closed,
                RGBColor(110, 110, 110).stroke_width(1),
            ))?;
        }
        for &(a, p3, b, colour) in &p.chains {
            root.draw(&PathElement::new(
                vec![px(b), px(p3)],
                RGBColor(60, 60, 60).stroke_width(1),
            ))?;
            root.draw(&PathElement::new(
                vec![px(a), px(p3)],
                colour.stroke_width(5),
            ))?;
            root.draw(&Circle::new(px(p3), 2, BLACK.filled()))?;
        }
        root.draw(&Circle::new(px(s.com), 4, RGBColor(44, 160, 44).filled()))?;
        root.draw(&Text::new(
            format!(
                "t = {:5.2} s    forward speed {:7.2} mm/s    ×{} real time",
                s.t,
                s.vt * 1000.0,
                speed_label
            ),
            (10, 8),
            font.clone(),
        ))?;
        // Legend and scale bar.
        let y = height as i32 - BOTTOM / 2;
        let mut x = 10;
        if pneumatic {
            root.draw(&Text::new("muscle gauge pressure: 0", (x, y), left.clone()))?;
            x += 170;
            for i in 0..40 {
                root.draw(&Rectangle::new(
                    [(x + 3 * i, y - 6), (x + 3 * i + 3, y + 6)],
                    pressure_colour(i as f64 / 39.0).filled(),
                ))?;
            }
            x += 126;
            root.draw(&Text::new(
                format!("{:.0} kPa (supply)", model.pneumatic.supply / 1000.0),
                (x, y),
                left.clone(),
            ))?;
        } else {
            for (name, st) in [
                ("slack", ChainState::Slack),
                ("passive", ChainState::Passive),
                ("active", ChainState::Active),
                ("at limit", ChainState::Limit),
            ] {
                root.draw(&PathElement::new(
                    vec![(x, y), (x + 22, y)],
                    state_colour(st).stroke_width(4),
                ))?;
                root.draw(&Text::new(name, (x + 27, y), left.clone()))?;
                x += 95;
            }
        }
        let bx = WIDTH as i32 - 20 - bar;
        root.draw(&PathElement::new(
            vec![(bx, y), (bx + bar, y)],
            BLACK.stroke_width(2),
        ))?;
        root.draw(&Text::new(grid_label.as_str(), (bx - 6, y), right.clone()))?;
        root.present()?;
    }
    Ok(())
}

/// Simulates `scenario` on the f64 reference and writes its animation at
/// `timing`; returns the number of frames. Refuses the rk4 integrator
/// (its steps are not a time grid).
pub fn animate(
    path: &Path,
    scenario: &crate::scenario::Scenario,
    timing: Timing,
) -> Result<usize, PlotError> {
    if scenario.sim.integrator != crate::integration::Integrator::Stiff {
        return Err("an animation draws the stiff integrator's samples (a fixed time grid), not rk4's steps".into());
    }
    let sample_s = scenario.sim.sample_s;
    let every = timing.every(sample_s);
    let mut frames = Vec::new();
    super::trajectory::simulate_recording(scenario, every, true, |s| {
        if ((s.t / sample_s).round() as u64).is_multiple_of(every) {
            frames.push(s);
        }
    });
    write_gif(path, &scenario.model, &frames, timing, sample_s)?;
    Ok(frames.len())
}

/// The timing of a report's animation: 10 frames a second, sped up so that
/// the whole run plays in about 6 s (never slower than real time).
pub fn report_timing(duration_s: f64) -> Timing {
    Timing {
        fps: 10,
        speedup: (duration_s / 6.0).max(1.0),
    }
}
