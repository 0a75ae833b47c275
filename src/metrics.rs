//! The measured quantities of docs/model.md §6, accumulated sample by sample.

use crate::model::{pneumatic, Actuator, Model, Params, Probe};
use crate::real::Real;

mod registry;
pub use registry::{metric, names, Metric, Sense, Tolerance, AIR_FLOOR, METRICS};

/// Every metric of docs/model.md §6, in SI units.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Metrics {
    /// Mean tangential speed along the heading, the forward speed (m/s).
    pub mean_vt: f64,
    /// Largest sampled v_t (m/s).
    pub peak_vt: f64,
    /// Distance between the first and last sampled centre of mass over the
    /// sampled time (m/s).
    pub net_speed: f64,
    /// Root of the time mean of `(1/N) Σ_i v_n,i²`, the sideways slip (m/s).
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
    /// Time share of joints whose active chain is at its limit (fraction).
    pub saturated_fraction: f64,
    /// Largest |φj| over the window's samples (rad), in both modes.
    pub max_joint: f64,
    /// Air drawn from the supply over the window, at normal density (m³);
    /// NaN with the PD actuator (so are the next three).
    pub air: f64,
    /// Its isothermal exergy, m R T0 ln(P_s/P_a) (J).
    pub exergy: f64,
    /// exergy / (N m g · distance).
    pub exergy_cost_of_transport: f64,
    /// Largest gauge pressure of any muscle over samples (Pa).
    pub max_pressure: f64,
}

impl Metrics {
    /// The metrics in the order of [`METRICS`], SI.
    pub fn values(&self) -> [f64; METRICS.len()] {
        METRICS.map(|m| (m.get)(self))
    }

    /// A metric by name, in its file unit (`mean_vt` in mm/s, …).
    pub fn in_file_units(&self, name: &str) -> Option<f64> {
        metric(name).map(|m| m.in_file_units(self))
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
            max_joint: nan,
            air: nan,
            exergy: nan,
            exergy_cost_of_transport: nan,
            max_pressure: nan,
        }
    }
}

/// The instantaneous quantities of one sample whose time means are metrics.
#[derive(Clone, Copy, Debug)]
pub struct Sample<R> {
    pub vt: R,
    /// `(1/N) Σ_i v_n,i²`.
    pub vn2: R,
    /// `Σ_j max(0, −T_a,j ∂d_a/∂φ φ̇j)`, the activated chains' power.
    pub power: R,
    /// Share of joints whose activated chain is at its limit.
    pub saturated: R,
    /// Air drawn from the supply by every muscle (kg/s; pneumatic only).
    pub air: R,
}

/// Trapezoidal time integrals and maxima over the samples `t_k ≥ t_settle`
/// (docs/model.md §6), lane by lane: each lane takes the samples its mask
/// lets in, so designs in one pack may sample at different moments.
#[derive(Clone, Debug)]
pub struct Accumulator<R: Real> {
    /// Samples taken.
    pub samples: R,
    /// `∫ a dt` of each sampled quantity.
    pub integral: Sample<R>,
    /// The last sample and its time.
    pub last: Sample<R>,
    pub last_t: R,
    pub max_vt: R,
    pub max_tension: R,
    pub max_contraction: R,
    /// Largest |φj| (rad).
    pub max_joint: R,
    /// Largest gauge pressure (Pa; pneumatic only).
    pub max_pressure: R,
    pub first_com: [R; 2],
    pub last_com: [R; 2],
}

impl<R: Real> Default for Accumulator<R> {
    fn default() -> Self {
        let z = R::zero();
        let zero = Sample {
            vt: z,
            vn2: z,
            power: z,
            saturated: z,
            air: z,
        };
        Self {
            samples: z,
            integral: zero,
            last: zero,
            last_t: z,
            max_vt: z,
            max_tension: z,
            max_contraction: z,
            max_joint: z,
            max_pressure: z,
            first_com: [z; 2],
            last_com: [z; 2],
        }
    }
}

impl<R: Real> Accumulator<R> {
    /// Adds the sample at time `t` in the lanes of `take`: the probe of the
    /// evaluation at `(t, y(t))`, the joint angles `φj` and rates `φ̇j`.
    #[inline(always)]
    pub fn add(&mut self, t: R, p: &Params<R>, probe: &Probe<R>, joints: [&[R]; 2], take: R::Mask) {
        let [phi, phi_dot] = joints;
        let z = R::zero();
        let links = R::splat(probe.link_velocity.len() as f64);
        let joints = R::splat(probe.chains.len() as f64);
        let mut now = Sample {
            vt: probe.vt,
            vn2: z,
            power: z,
            saturated: z,
            air: z,
        };
        for v in &probe.link_velocity {
            now.vn2 += v[0] * v[0];
        }
        now.vn2 = now.vn2 / links;
        let (mut max_tension, mut max_contraction) = (self.max_tension, self.max_contraction);
        for (sides, &rate) in probe.chains.iter().zip(phi_dot) {
            for side in sides {
                max_tension = max_tension.max(side.tension);
                max_contraction = max_contraction.max(side.contraction(p));
                let power = (-(side.tension * side.dd * rate)).max(z);
                now.power += R::select(side.activated, power, z);
                now.saturated += R::select(side.activated & side.limit, R::splat(1.0), z);
            }
        }
        now.saturated = now.saturated / joints;
        let mut max_joint = self.max_joint;
        for &x in phi {
            max_joint = max_joint.max(x.abs());
        }
        let mut max_pressure = self.max_pressure;
        for m in probe.muscles.iter().flatten() {
            now.air += m.drawn;
            max_pressure = max_pressure.max(m.pressure - R::splat(crate::model::pneumatic::P_A));
        }
        let first = self.samples.le(z);
        // Trapezoid over [last_t, t]; nothing before the first sample.
        let dt = R::select(first, z, t - self.last_t);
        let half = R::splat(0.5) * dt;
        let step = |acc: R, a: R, b: R| acc + half * (a + b);
        let integral = Sample {
            vt: step(self.integral.vt, self.last.vt, now.vt),
            vn2: step(self.integral.vn2, self.last.vn2, now.vn2),
            power: step(self.integral.power, self.last.power, now.power),
            saturated: step(self.integral.saturated, self.last.saturated, now.saturated),
            air: step(self.integral.air, self.last.air, now.air),
        };
        let keep = |new: R, old: R| R::select(take, new, old);
        self.integral = Sample {
            vt: keep(integral.vt, self.integral.vt),
            vn2: keep(integral.vn2, self.integral.vn2),
            power: keep(integral.power, self.integral.power),
            saturated: keep(integral.saturated, self.integral.saturated),
            air: keep(integral.air, self.integral.air),
        };
        self.last = Sample {
            vt: keep(now.vt, self.last.vt),
            vn2: keep(now.vn2, self.last.vn2),
            power: keep(now.power, self.last.power),
            saturated: keep(now.saturated, self.last.saturated),
            air: keep(now.air, self.last.air),
        };
        self.last_t = keep(t, self.last_t);
        let peak = R::select(first, now.vt, self.max_vt.max(now.vt));
        self.max_vt = keep(peak, self.max_vt);
        self.max_tension = keep(max_tension, self.max_tension);
        self.max_contraction = keep(max_contraction, self.max_contraction);
        self.max_joint = keep(max_joint, self.max_joint);
        self.max_pressure = keep(max_pressure, self.max_pressure);
        for c in 0..2 {
            self.first_com[c] = keep(
                R::select(first, probe.com[c], self.first_com[c]),
                self.first_com[c],
            );
            self.last_com[c] = keep(probe.com[c], self.last_com[c]);
        }
        self.samples = keep(self.samples + R::splat(1.0), self.samples);
    }
}

impl<R: Real> Accumulator<R> {
    /// Every field of `self` and `other` through `f`, into `Accumulator<U>`.
    #[inline(always)]
    fn zip<U: Real>(&self, other: &Self, f: impl Fn(R, R) -> U) -> Accumulator<U> {
        let s = |a: &Sample<R>, b: &Sample<R>| Sample {
            vt: f(a.vt, b.vt),
            vn2: f(a.vn2, b.vn2),
            power: f(a.power, b.power),
            saturated: f(a.saturated, b.saturated),
            air: f(a.air, b.air),
        };
        let pair = |a: [R; 2], b: [R; 2]| [f(a[0], b[0]), f(a[1], b[1])];
        Accumulator {
            samples: f(self.samples, other.samples),
            integral: s(&self.integral, &other.integral),
            last: s(&self.last, &other.last),
            last_t: f(self.last_t, other.last_t),
            max_vt: f(self.max_vt, other.max_vt),
            max_tension: f(self.max_tension, other.max_tension),
            max_contraction: f(self.max_contraction, other.max_contraction),
            max_joint: f(self.max_joint, other.max_joint),
            max_pressure: f(self.max_pressure, other.max_pressure),
            first_com: pair(self.first_com, other.first_com),
            last_com: pair(self.last_com, other.last_com),
        }
    }

    /// Clears the lanes of `lanes`: a new design starts there.
    #[inline(always)]
    pub fn clear(&mut self, lanes: R::Mask) {
        *self = self.zip(&Self::default(), |mine, zero| R::select(lanes, zero, mine));
    }

    /// Lane `i`'s sums alone.
    #[inline(always)]
    pub fn lane(&self, i: usize) -> Accumulator<f64> {
        self.zip(self, |a, _| a.lane(i))
    }
}

impl Accumulator<f64> {
    /// The metrics over `sampled_time = T − t_settle`.
    /// The metrics of `model`'s design over `sampled_time` (T − t_settle).
    pub fn finish(&self, model: &Model, sampled_time: f64) -> Metrics {
        let (robot, g) = (&model.robot, model.ground.g);
        let links = robot.links as f64;
        let mean_vt = self.integral.vt / sampled_time;
        let moved = ((self.last_com[0] - self.first_com[0]).powi(2)
            + (self.last_com[1] - self.first_com[1]).powi(2))
        .sqrt();
        let distance = mean_vt * sampled_time;
        // Per unit weight and distance; infinite when the robot does not advance.
        let per_distance = |energy: f64| {
            if distance > 1e-12 {
                energy / (links * robot.m * g * distance)
            } else {
                f64::INFINITY
            }
        };
        let (air, exergy, max_pressure) = match model.actuator {
            Actuator::Pd => (f64::NAN, f64::NAN, f64::NAN),
            Actuator::Pneumatic => {
                let supply = pneumatic::P_A + model.pneumatic.supply;
                (
                    self.integral.air / pneumatic::RHO0,
                    self.integral.air * pneumatic::exergy_per_kg(supply),
                    self.max_pressure,
                )
            }
        };
        Metrics {
            mean_vt,
            peak_vt: self.max_vt,
            net_speed: moved / sampled_time,
            slip_rms: (self.integral.vn2 / sampled_time).sqrt(),
            work: self.integral.power,
            cost_of_transport: per_distance(self.integral.power),
            max_tension: self.max_tension,
            max_contraction: self.max_contraction,
            saturated_fraction: self.integral.saturated / sampled_time,
            max_joint: self.max_joint,
            air,
            exergy,
            exergy_cost_of_transport: if exergy.is_nan() {
                f64::NAN
            } else {
                per_distance(exergy)
            },
            max_pressure,
        }
    }
}
