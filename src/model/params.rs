//! Physical parameters of one robot on one ground under one controller (SI).

use std::f64::consts::PI;

use crate::real::Real;

/// The robot's morphology: N identical links and the chain pair at each joint.
#[derive(Clone, Debug, PartialEq)]
pub struct Robot {
    /// Number of links N ≥ 2 (default 2, the paper's module).
    pub links: usize,
    /// Link length h1 (m, default 0.1114).
    pub h1: f64,
    /// Distance from a joint to each chain anchor along the link, h2 (m, default 0.0407).
    pub h2: f64,
    /// Half width of a link, w (m, default 0.02597).
    pub w: f64,
    /// Muscle rest length lm0 (m, default 0.0664).
    pub lm0: f64,
    /// Spring rest length ls0 (m, default 0.015).
    pub ls0: f64,
    /// Spring stiffness k (N/m, default 464).
    pub k: f64,
    /// Mass of one link m (kg, default 0.082).
    pub m: f64,
    /// The muscle's contraction limit κ as a fraction of lm0 (default 0.25).
    pub contraction_limit: f64,
}

impl Default for Robot {
    /// The paper's current design (Table I), mm divided by 1000 exactly.
    fn default() -> Self {
        Self {
            links: 2,
            h1: 111.4 / 1000.0,
            h2: 40.7 / 1000.0,
            w: 25.97 / 1000.0,
            lm0: 66.4 / 1000.0,
            ls0: 15.0 / 1000.0,
            k: 0.464 * 1000.0,
            m: 0.082,
            contraction_limit: 0.25,
        }
    }
}

impl Robot {
    /// Moment of inertia of one link about its centre: a plate h1 long, 2w wide.
    pub fn inertia(&self) -> f64 {
        self.m * (self.h1 * self.h1 + 4.0 * self.w * self.w) / 12.0
    }

    /// Number of generalised coordinates, N + 2.
    pub fn dofs(&self) -> usize {
        self.links + 2
    }

    /// Residual of the design's equality constraint `2 h2 − lm0 − ls0` (m).
    pub fn equality_residual(&self) -> f64 {
        2.0 * self.h2 - self.lm0 - self.ls0
    }
}

/// Anisotropic, regularised Coulomb friction (docs/model.md §4).
#[derive(Clone, Debug, PartialEq)]
pub struct Ground {
    /// Sideways (normal) coefficient μn (default 0.5).
    pub mu_n: f64,
    /// Forward tangential coefficient μf (default 0.05).
    pub mu_f: f64,
    /// Backward tangential coefficient μb (default 0.15).
    pub mu_b: f64,
    /// Regularisation speed ε of `tanh(v/ε)` (m/s, default 1e-6: small next
    /// to the module's ~1 mm/s sliding speed, so results are within 5e-4 of
    /// the Coulomb limit; docs/model.md §4).
    pub eps: f64,
    /// Gravitational acceleration g (m/s², default 9.81).
    pub g: f64,
}

impl Default for Ground {
    fn default() -> Self {
        Self {
            mu_n: 0.5,
            mu_f: 0.05,
            mu_b: 0.15,
            eps: 1e-6,
            g: 9.81,
        }
    }
}

/// The travelling-wave joint target `φj,d = α sin(ω t + (j−1) β)` (docs/model.md §3).
#[derive(Clone, Debug, PartialEq)]
pub struct Gait {
    /// Amplitude α (rad, default π/12).
    pub amplitude: f64,
    /// Angular frequency ω (rad/s, default π).
    pub omega: f64,
    /// Phase lag β between neighbouring joints (rad, default 2π/(N−1)).
    pub phase: f64,
    /// A recorded target replacing the sine (`kind = "recorded"`; default none).
    pub recorded: Option<&'static crate::model::recorded::RecordedGait>,
}

impl Gait {
    /// The defaults for a robot of `links` links.
    pub fn for_links(links: usize) -> Self {
        Self {
            amplitude: PI / 12.0,
            omega: PI,
            phase: 2.0 * PI / (links.max(2) - 1) as f64,
            recorded: None,
        }
    }
}

/// PD joint-torque gains (docs/model.md §3).
#[derive(Clone, Debug, PartialEq)]
pub struct Control {
    /// Proportional gain kp (N·m/rad, default 29).
    pub kp: f64,
    /// Derivative gain kd (N·m·s/rad, default 1.2).
    pub kd: f64,
}

impl Default for Control {
    fn default() -> Self {
        Self { kp: 29.0, kd: 1.2 }
    }
}

/// Everything the equations of motion depend on.
/// How the muscles are driven: §3's PD torque law turned into commanded
/// tensions (the default), or §10's McKibben muscles on valves and air.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Actuator {
    #[default]
    Pd,
    Pneumatic,
}

impl Actuator {
    /// The names in scenario files, `[actuator] kind`.
    pub const NAMES: [&'static str; 2] = ["pd", "pneumatic"];

    pub fn name(self) -> &'static str {
        match self {
            Actuator::Pd => "pd",
            Actuator::Pneumatic => "pneumatic",
        }
    }

    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "pd" => Some(Actuator::Pd),
            "pneumatic" => Some(Actuator::Pneumatic),
            _ => None,
        }
    }
}

/// The pneumatic mode's parts (docs/model.md §10), SI: the muscle (beside
/// the robot's lm0), the valves and air, the schedule's duty and switching
/// time, and the joints' viscous damping. Read only when the actuator is
/// pneumatic.
#[derive(Clone, Debug, PartialEq)]
pub struct Pneumatic {
    /// Bladder radius r0 (m).
    pub r0: f64,
    /// Braid angle θ0 (rad).
    pub braid: f64,
    /// End-effect factor k_e.
    pub end_k: f64,
    /// Supply pressure above the atmosphere (Pa).
    pub supply: f64,
    /// Sonic conductance C (m³/(s·Pa)).
    pub conductance: f64,
    /// Critical pressure ratio b_c.
    pub critical_ratio: f64,
    /// Dead volume per muscle (m³).
    pub dead_volume: f64,
    /// Polytropic index n.
    pub polytropic: f64,
    /// Valve switching time (s).
    pub switch_s: f64,
    /// Share of a period each muscle's valve fills.
    pub duty: f64,
    /// Viscous joint damping c_j (N·m·s/rad).
    pub joint_damping: f64,
}

impl Default for Pneumatic {
    /// docs/model.md §10's defaults, converted as the scenario keys convert
    /// them (so a file that writes a default gives the same bits).
    fn default() -> Self {
        Self {
            r0: 5.0 / 1000.0,
            braid: 25.0 * PI / 180.0,
            end_k: 1.25,
            supply: 300.0 * 1000.0,
            conductance: 0.1 / 1e8,
            critical_ratio: 0.3,
            dead_volume: 1.0 / 1e6,
            polytropic: 1.2,
            switch_s: 5.0 / 1000.0,
            duty: 0.5,
            joint_damping: 0.02,
        }
    }
}

impl Pneumatic {
    /// The muscle of rest length `lm0`.
    pub fn muscle(&self, lm0: f64) -> super::pneumatic::Muscle {
        super::pneumatic::Muscle {
            lm0,
            r0: self.r0,
            theta0: self.braid,
            k_e: self.end_k,
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Model {
    pub robot: Robot,
    pub ground: Ground,
    pub gait: Gait,
    pub control: Control,
    pub actuator: Actuator,
    pub pneumatic: Pneumatic,
}

impl Default for Model {
    fn default() -> Self {
        let robot = Robot::default();
        Self {
            gait: Gait::for_links(robot.links),
            robot,
            ground: Ground::default(),
            control: Control::default(),
            actuator: Actuator::default(),
            pneumatic: Pneumatic::default(),
        }
    }
}

impl Model {
    /// The defaults with `links` links; the gait's phase lag follows N.
    pub fn with_links(links: usize) -> Self {
        let mut m = Model::default();
        m.robot.links = links;
        m.gait = Gait::for_links(links);
        m
    }
}

/// The per-design numbers the equations read, SI, in the arithmetic of the
/// integrator. One vocabulary for the Rust model and the WGSL kernel: the
/// shader's `Design` struct has these fields, in this order
/// (twin: `struct Design` in shaders/simulate.wgsl).
#[derive(Clone, Copy, Debug)]
pub struct Params<R> {
    pub h1: R,
    pub h2: R,
    pub w: R,
    pub lm0: R,
    pub ls0: R,
    pub k: R,
    pub m: R,
    pub inertia: R,
    pub contraction_limit: R,
    pub mu_n: R,
    pub mu_f: R,
    pub mu_b: R,
    pub eps: R,
    pub g: R,
    pub amplitude: R,
    pub omega: R,
    pub phase: R,
    pub kp: R,
    pub kd: R,
}

impl Params<f64> {
    /// The numbers of `model`.
    pub fn of(model: &Model) -> Self {
        let (r, g, w, c) = (&model.robot, &model.ground, &model.gait, &model.control);
        Params {
            h1: r.h1,
            h2: r.h2,
            w: r.w,
            lm0: r.lm0,
            ls0: r.ls0,
            k: r.k,
            m: r.m,
            inertia: r.inertia(),
            contraction_limit: r.contraction_limit,
            mu_n: g.mu_n,
            mu_f: g.mu_f,
            mu_b: g.mu_b,
            eps: g.eps,
            g: g.g,
            amplitude: w.amplitude,
            omega: w.omega,
            phase: w.phase,
            kp: c.kp,
            kd: c.kd,
        }
    }
}

/// How many numbers a design has.
pub const PARAMS: usize = 19;

/// `Params::fields` and its inverse from one list of the fields (in
/// declaration order; a missing or extra name does not compile).
macro_rules! params_as_array {
    ($($f:ident),*) => {
        impl<T: Copy> Params<T> {
            /// Every field, in declaration order.
            pub fn fields(&self) -> [T; PARAMS] {
                [$(self.$f),*]
            }

            /// The inverse of [`Params::fields`].
            pub fn from_fields(fields: [T; PARAMS]) -> Self {
                let [$($f),*] = fields;
                Params { $($f),* }
            }
        }
    };
}

params_as_array!(
    h1,
    h2,
    w,
    lm0,
    ls0,
    k,
    m,
    inertia,
    contraction_limit,
    mu_n,
    mu_f,
    mu_b,
    eps,
    g,
    amplitude,
    omega,
    phase,
    kp,
    kd
);

impl<T: Copy> Params<T> {
    /// Every field through `f` (a precision change, a splat into lanes).
    pub fn map<U: Copy>(&self, f: impl Fn(T) -> U) -> Params<U> {
        Params::from_fields(self.fields().map(f))
    }
}

impl<R: Real> Params<R> {
    /// The numbers of `model` in every lane.
    pub fn splat(model: &Model) -> Self {
        Params::of(model).map(R::splat)
    }

    /// Lane `i` takes the numbers of `p`.
    pub fn set_lane(&mut self, i: usize, p: &Params<f64>) {
        let mut fields = self.fields();
        for (dst, src) in fields.iter_mut().zip(p.fields()) {
            dst.set_lane(i, src);
        }
        *self = Params::from_fields(fields);
    }
}
