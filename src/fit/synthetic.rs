//! Synthetic experiments: what a tracking file would hold for a robot of
//! known parameters, with Gaussian noise, in a messy layout (`;`, decimal
//! commas, a units row, a gap). The shipped example and the fit tests use it.

use super::{Trace, Transform};
use crate::rng::Rng;
use crate::scenario::Scenario;

/// Standard deviations of the measurement noise, file units.
#[derive(Clone, Copy, Debug)]
pub struct Noise {
    pub angle_deg: f64,
    pub com_mm: f64,
    pub vt_mm_s: f64,
}

/// The file's column headers: time, then per joint the commanded target and
/// the measured angle, then the centre of mass and the forward speed.
pub fn headers(joints: usize) -> Vec<String> {
    let mut h = vec!["Time".to_string()];
    h.extend((1..=joints).map(|j| format!("Target {j}")));
    h.extend((1..=joints).map(|j| format!("Angle {j}")));
    h.extend(["CoM x", "CoM y", "Speed"].map(String::from));
    h
}

/// A tracking file of `truth` sampled every `dt` s from 0 to its duration,
/// with `noise` (seed `seed`) and blank cells in "Angle 1" at the data rows
/// in `gap`. None if the simulation fails.
pub fn experiment_csv(
    truth: &Scenario,
    dt: f64,
    noise: Noise,
    seed: u64,
    gap: std::ops::Range<usize>,
) -> Option<String> {
    experiment_csv_seen(truth, dt, noise, seed, gap, Transform::IDENTITY)
}

/// [`experiment_csv`] as a camera sees it: the centre of mass written as
/// `camera.apply(model mm)` (the camera's origin, axes and, with a scale,
/// pixels). Same seed, same noisy path, only seen from elsewhere.
pub fn experiment_csv_seen(
    truth: &Scenario,
    dt: f64,
    noise: Noise,
    seed: u64,
    gap: std::ops::Range<usize>,
    camera: Transform,
) -> Option<String> {
    let trace = Trace::of(truth)?;
    let joints = truth.model.robot.links - 1;
    let mut rng = Rng::new(seed);
    let cell = |x: f64, digits: usize| format!("{x:.digits$}").replace('.', ",");
    let mut out = headers(joints).join(";") + "\n";
    let mut units = vec!["s".to_string()];
    units.extend(std::iter::repeat_n("deg".to_string(), 2 * joints));
    units.extend(["mm", "mm", "mm/s"].map(String::from));
    out += &(units.join(";") + "\n");
    let rows = (truth.sim.duration / dt + 1e-9).floor() as usize;
    for i in 0..=rows {
        let t = i as f64 * dt;
        let mut row = vec![cell(t, 4)];
        for j in 0..joints {
            // The commanded target is known exactly.
            row.push(cell(trace.at(t, |k| trace.phi_des[k][j]).to_degrees(), 5));
        }
        for j in 0..joints {
            let phi =
                trace.at(t, |k| trace.phi[k][j]).to_degrees() + noise.angle_deg * rng.normal();
            row.push(if j == 0 && gap.contains(&i) {
                String::new()
            } else {
                cell(phi, 4)
            });
        }
        // Noise in the floor's frame, then seen: a moved camera sees the
        // same noisy path.
        let com =
            [0, 1].map(|c| trace.at(t, |k| trace.com[k][c]) * 1000.0 + noise.com_mm * rng.normal());
        for x in camera.apply(com) {
            row.push(cell(x, 4));
        }
        row.push(cell(
            trace.at(t, |k| trace.vt[k]) * 1000.0 + noise.vt_mm_s * rng.normal(),
            4,
        ));
        out += &(row.join(";") + "\n");
    }
    Some(out)
}

/// Standard deviations of the noise of a record of the muscles (file units):
/// joint angles and muscle and spring lengths from a tracker following the
/// junction points, and gauge pressures from transducers on the muscles.
#[derive(Clone, Copy, Debug)]
pub struct MuscleNoise {
    pub angle_deg: f64,
    pub length_mm: f64,
    pub pressure_kpa: f64,
}

/// The headers of [`muscle_csv`]'s file: time, per joint the angle, then
/// per joint and side (right, left) the muscle and spring lengths, then,
/// with pressures, per joint and side the gauge pressure.
pub fn muscle_headers(joints: usize, pressures: bool) -> Vec<String> {
    use super::signals::SIDE_NAMES;
    let mut h = vec!["Time".to_string()];
    h.extend((1..=joints).map(|j| format!("Angle {j}")));
    for j in 1..=joints {
        for side in SIDE_NAMES {
            h.push(format!("Muscle {j} {side}"));
            h.push(format!("Spring {j} {side}"));
        }
    }
    if pressures {
        for j in 1..=joints {
            for side in SIDE_NAMES {
                h.push(format!("Pressure {j} {side}"));
            }
        }
    }
    h
}

/// A record of `truth`'s muscles sampled every `dt` s, as a tracker and
/// pressure transducers would write it (`,`-delimited, a units row): the
/// recording starts at simulated time `start_s` and its clock reads 0
/// there, so the experiment's `offset_s` that maps it onto the simulation
/// is `start_s`. Pressures are written when the actuator is pneumatic.
/// Gaussian noise `noise`, seed `seed`. None if the simulation fails.
pub fn muscle_csv(
    truth: &Scenario,
    dt: f64,
    noise: MuscleNoise,
    seed: u64,
    start_s: f64,
) -> Option<String> {
    let trace = Trace::of(truth)?;
    let joints = truth.model.robot.links - 1;
    let pressures = truth.model.actuator == crate::model::Actuator::Pneumatic;
    let mut rng = Rng::new(seed);
    let mut out = muscle_headers(joints, pressures).join(",") + "\n";
    let mut units = vec!["s".to_string()];
    units.extend(std::iter::repeat_n("deg".to_string(), joints));
    units.extend(std::iter::repeat_n("mm".to_string(), 4 * joints));
    if pressures {
        units.extend(std::iter::repeat_n("kPa".to_string(), 2 * joints));
    }
    out += &(units.join(",") + "\n");
    let rows = ((truth.sim.duration - start_s) / dt + 1e-9).floor() as usize;
    for i in 0..=rows {
        let t_file = i as f64 * dt;
        let t = start_s + t_file;
        let mut row = vec![format!("{t_file:.4}")];
        let mut noisy =
            |x: f64, sd: f64, digits: usize| format!("{:.digits$}", x + sd * rng.normal());
        for j in 0..joints {
            let phi = trace.at(t, |k| trace.phi[k][j]).to_degrees();
            row.push(noisy(phi, noise.angle_deg, 4));
        }
        for j in 0..joints {
            for s in 0..2 {
                let lm = trace.at(t, |k| trace.lm[k][j][s]) * 1000.0;
                let ls = trace.at(t, |k| trace.ls[k][j][s]) * 1000.0;
                row.push(noisy(lm, noise.length_mm, 4));
                row.push(noisy(ls, noise.length_mm, 4));
            }
        }
        if pressures {
            for j in 0..joints {
                for s in 0..2 {
                    let p = trace.at(t, |k| trace.p[k][j][s]) / 1000.0;
                    row.push(noisy(p, noise.pressure_kpa, 3));
                }
            }
        }
        out += &(row.join(",") + "\n");
    }
    Some(out)
}
