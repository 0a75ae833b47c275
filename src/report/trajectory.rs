//! The trajectory CSV of `pamsnake simulate --trajectory`.

use std::io::Write;

use super::{cell, Snapshot};
use crate::integration::{
    over_budget, simulate_rk4, simulate_stiff, Integrator, Outcome, SampleGrid, Schedule,
};
use crate::model::Dynamics;
use crate::scenario::Scenario;

/// Simulates `scenario` on the f64 reference and hands `record` the
/// snapshot of every `every`-th sample (stiff) or step (rk4), and of the
/// last one: the rows of `simulate --trajectory`. With `recording` false
/// nothing is captured (the run is then the plain reference run).
pub fn simulate_recording(
    scenario: &Scenario,
    every: u64,
    recording: bool,
    mut record: impl FnMut(Snapshot),
) -> Outcome {
    let robot = &scenario.model.robot;
    let mut take = |t: f64, y: &[f64], dynamics: &Dynamics<f64>| {
        record(Snapshot::capture(t, y, robot, dynamics));
    };
    match scenario.sim.integrator {
        Integrator::Stiff => {
            let grid = SampleGrid::new(&scenario.sim);
            simulate_stiff(&scenario.model, &scenario.sim, recording, |t, y, d| {
                let k = (t / grid.sample_s).round() as u64;
                if recording && (k.is_multiple_of(every) || k == grid.last) {
                    take(t, y, d);
                }
            })
        }
        Integrator::Rk4 => {
            let schedule = Schedule::new(&scenario.model, &scenario.sim);
            if let Some(o) = over_budget(&schedule, &scenario.sim) {
                return o;
            }
            let initial = vec![0.0; 2 * robot.dofs()];
            simulate_rk4(&scenario.model, &schedule, &initial, |n, t, y, d| {
                if recording && (n.is_multiple_of(every) || n == schedule.n_steps) {
                    take(t, y, d);
                }
            })
        }
    }
}

/// Column names for `model`'s robot: with the pneumatic actuator, each
/// muscle's gauge pressure, contraction and valve command after the rest.
pub fn header(model: &crate::model::Model) -> Vec<String> {
    let links = model.robot.links;
    let joints = 1..links;
    let mut h: Vec<String> = ["t_s", "x_mm", "y_mm", "theta1_deg"]
        .map(String::from)
        .to_vec();
    h.extend(joints.clone().map(|j| format!("phi{j}_deg")));
    h.extend(["x_dot_mm_s", "y_dot_mm_s", "theta1_dot_deg_s"].map(String::from));
    h.extend(joints.clone().map(|j| format!("phi{j}_dot_deg_s")));
    h.extend(joints.clone().map(|j| format!("phi{j}_des_deg")));
    h.extend(joints.clone().map(|j| format!("tau{j}_nm")));
    for j in joints {
        for s in ["R", "L"] {
            for col in ["d", "lm", "ls"] {
                h.push(format!("{col}{j}{s}_mm"));
            }
            h.push(format!("tension{j}{s}_n"));
            h.push(format!("state{j}{s}"));
            h.push(format!("p3x{j}{s}_mm"));
            h.push(format!("p3y{j}{s}_mm"));
        }
    }
    h.extend(["cm_x_mm", "cm_y_mm", "heading_deg", "vt_mm_s"].map(String::from));
    if model.actuator == crate::model::Actuator::Pneumatic {
        for j in 1..links {
            for s in ["R", "L"] {
                h.push(format!("p{j}{s}_kpa"));
                h.push(format!("eps{j}{s}"));
                h.push(format!("u{j}{s}"));
            }
        }
    }
    h
}

/// One row, in the header's order and units.
pub fn row(s: &Snapshot) -> Vec<String> {
    let n = s.y.len() / 2;
    let mm = |x: f64| cell(x * 1000.0);
    let deg = |x: f64| cell(x.to_degrees());
    let mut r = vec![cell(s.t), mm(s.y[0]), mm(s.y[1])];
    r.extend(s.y[2..n].iter().map(|&x| deg(x)));
    r.extend([mm(s.y[n]), mm(s.y[n + 1])]);
    r.extend(s.y[n + 2..].iter().map(|&x| deg(x)));
    r.extend(s.phi_des.iter().map(|&x| deg(x)));
    r.extend(s.tau.iter().map(|&x| cell(x)));
    for sides in &s.chains {
        for c in sides {
            r.extend([
                mm(c.d),
                mm(c.lm),
                mm(c.ls),
                cell(c.tension),
                c.state.name().to_string(),
            ]);
            r.extend([mm(c.p3[0]), mm(c.p3[1])]);
        }
    }
    r.extend([mm(s.com[0]), mm(s.com[1]), deg(s.heading), mm(s.vt)]);
    for sides in &s.muscles {
        for m in sides {
            r.extend([cell(m.gauge / 1000.0), cell(m.eps), cell(m.u)]);
        }
    }
    r
}

/// Streams trajectory rows to a CSV file.
pub struct TrajectoryWriter<W: Write> {
    csv: csv::Writer<W>,
}

impl<W: Write> TrajectoryWriter<W> {
    pub fn new(out: W, model: &crate::model::Model) -> csv::Result<Self> {
        let mut csv = csv::Writer::from_writer(out);
        csv.write_record(header(model))?;
        Ok(Self { csv })
    }

    pub fn write(&mut self, s: &Snapshot) -> csv::Result<()> {
        self.csv.write_record(row(s))
    }

    pub fn finish(mut self) -> std::io::Result<()> {
        self.csv.flush()
    }
}
