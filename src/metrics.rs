//! The measured quantities of MODEL.md §6, accumulated sample by sample.

use crate::model::{Probe, Robot};

/// Every metric of MODEL.md §6, in SI units.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Metrics {
    /// Mean tangential speed along the heading, the forward speed (m/s).
    pub mean_vt: f64,
    /// Largest sampled v_t (m/s).
    pub peak_vt: f64,
    /// Distance between the first and last sampled centre of mass over the
    /// sampled time (m/s).
    pub net_speed: f64,
    /// Root mean square of the sideways speed v_n over (sample, link) (m/s).
    pub slip_rms: f64,
    /// Positive mechanical work of the activated chains (J).
    pub work: f64,
    /// `work / (N m g · mean_vt · (T − t_settle))`; infinite if the robot
    /// does not advance.
    pub cost_of_transport: f64,
    /// Largest chain tension, either side (N).
    pub max_tension: f64,
    /// Largest `(lm0 − lm)/lm0` over contracting chains (fraction).
    pub max_contraction: f64,
    /// Share of (sample, joint) pairs whose active chain is at its limit.
    pub saturated_fraction: f64,
}

/// Every metric: its name, its column in files (with the unit), and the
/// factor from SI to that unit. The one list that CSV, JSON and objectives use.
pub const COLUMNS: [(&str, &str, f64); 9] = [
    ("mean_vt", "mean_vt_mm_s", 1000.0),
    ("peak_vt", "peak_vt_mm_s", 1000.0),
    ("net_speed", "net_speed_mm_s", 1000.0),
    ("slip_rms", "slip_rms_mm_s", 1000.0),
    ("work", "work_j", 1.0),
    ("cost_of_transport", "cost_of_transport", 1.0),
    ("max_tension", "max_tension_n", 1.0),
    ("max_contraction", "max_contraction", 1.0),
    ("saturated_fraction", "saturated_fraction", 1.0),
];

impl Metrics {
    /// The metrics in the order of [`COLUMNS`], SI.
    pub fn values(&self) -> [f64; 9] {
        [
            self.mean_vt,
            self.peak_vt,
            self.net_speed,
            self.slip_rms,
            self.work,
            self.cost_of_transport,
            self.max_tension,
            self.max_contraction,
            self.saturated_fraction,
        ]
    }

    /// A metric by name, in its file unit (`mean_vt` in mm/s, …).
    pub fn in_file_units(&self, name: &str) -> Option<f64> {
        COLUMNS
            .iter()
            .zip(self.values())
            .find(|((n, _, _), _)| *n == name)
            .map(|((_, _, k), v)| v * k)
    }

    /// All metrics NaN: what a diverged design reports.
    pub fn nan() -> Self {
        let nan = f64::NAN;
        Metrics {
            mean_vt: nan,
            peak_vt: nan,
            net_speed: nan,
            slip_rms: nan,
            work: nan,
            cost_of_transport: nan,
            max_tension: nan,
            max_contraction: nan,
            saturated_fraction: nan,
        }
    }
}

/// Running sums over the samples `n·dt ≥ t_settle`.
#[derive(Clone, Debug, Default)]
pub struct Accumulator {
    pub samples: u64,
    pub sum_vt: f64,
    pub max_vt: f64,
    /// Σ v_n² over (sample, link).
    pub sum_vn2: f64,
    pub work: f64,
    pub max_tension: f64,
    pub max_contraction: f64,
    /// (sample, joint) pairs whose activated chain is at its limit.
    pub saturated: u64,
    pub first_com: Option<[f64; 2]>,
    pub last_com: [f64; 2],
}

impl Accumulator {
    /// Adds one sample: the probe of the evaluation at `(t_n, y_n)`, the joint
    /// rates `φ̇j` and, for the first and last samples, the centre of mass.
    pub fn add(&mut self, robot: &Robot, probe: &Probe, phi_dot: &[f64], dt: f64) {
        self.sum_vt += probe.vt;
        self.max_vt = if self.samples == 0 {
            probe.vt
        } else {
            self.max_vt.max(probe.vt)
        };
        self.samples += 1;
        for v in &probe.link_velocity {
            self.sum_vn2 += v[0] * v[0];
        }
        for (j, sides) in probe.chains.iter().enumerate() {
            for side in sides {
                self.max_tension = self.max_tension.max(side.tension);
                if let Some(c) = side.contraction(robot) {
                    self.max_contraction = self.max_contraction.max(c);
                }
            }
            if let Some(active) = sides.iter().find(|s| s.activated) {
                let power = -active.tension * active.dd * phi_dot[j];
                self.work += dt * power.max(0.0);
                if active.state == crate::model::ChainState::Limit {
                    self.saturated += 1;
                }
            }
        }
    }

    /// Records the centre of mass at a sample; the first call fixes the start.
    pub fn add_com(&mut self, com: [f64; 2]) {
        self.first_com.get_or_insert(com);
        self.last_com = com;
    }

    /// The metrics over `sampled_time = T − t_settle`.
    pub fn finish(&self, robot: &Robot, g: f64, sampled_time: f64) -> Metrics {
        let n = self.samples.max(1) as f64;
        let links = robot.links as f64;
        let mean_vt = self.sum_vt / n;
        let first = self.first_com.unwrap_or(self.last_com);
        let moved =
            ((self.last_com[0] - first[0]).powi(2) + (self.last_com[1] - first[1]).powi(2)).sqrt();
        let distance = mean_vt * sampled_time;
        let cost_of_transport = if distance > 1e-12 {
            self.work / (links * robot.m * g * distance)
        } else {
            f64::INFINITY
        };
        Metrics {
            mean_vt,
            peak_vt: self.max_vt,
            net_speed: moved / sampled_time,
            slip_rms: (self.sum_vn2 / (n * links)).sqrt(),
            work: self.work,
            cost_of_transport,
            max_tension: self.max_tension,
            max_contraction: self.max_contraction,
            saturated_fraction: self.saturated as f64 / (n * (links - 1.0)),
        }
    }
}
