//! Host twins of the shader's `Design` and `State` structs
//! (`shaders/simulate.wgsl`), for f32 and f64, built field by field from
//! the model's [`Params`] and read back into an [`Accumulator`].
//! `tests/gpu_layout.rs` compares sizes and offsets through naga.

use bytemuck::{Pod, Zeroable};

use crate::integration::outcome::code;
use crate::integration::stiff::FIRST_STEP;
use crate::integration::{SampleGrid, SimSettings};
use crate::metrics::{Accumulator, Sample};
use crate::model::pneumatic::{Air, P_A};
use crate::model::{Actuator, Params};
use crate::scenario::Scenario;

/// State arrays are sized for the largest variant: `[q, q̇]` of 16 + 2
/// coordinates and the 2 · 15 muscle pressures of the pneumatic actuator.
pub const STATE_LEN: usize = 2 * (16 + 2) + 2 * 15;

/// One design for the kernel, in f64 before conversion to its precision:
/// the model's numbers and the stiff integrator's settings.
#[derive(Clone, Copy, Debug)]
pub struct DesignParams {
    pub params: Params<f64>,
    pub rtol: f64,
    pub atol: f64,
    pub grid: SampleGrid,
    pub links: u32,
    pub max_steps: u32,
    /// A recorded target, if the design has one.
    pub gait: Option<&'static crate::model::recorded::RecordedGait>,
    /// Where its coefficients start in the chunk's coefficient buffer.
    pub gait_offset: u32,
    /// The pneumatic actuator's numbers, if the design runs on air.
    pub air: Option<Air<f64>>,
}

impl DesignParams {
    /// The design of `s`; `tolerance_floor` raises rtol and atol to what
    /// the kernel's precision can resolve (see [`super::F32_TOLERANCE_FLOOR`]).
    pub fn new(s: &Scenario, tolerance_floor: f64) -> Self {
        let sim: &SimSettings = &s.sim;
        Self {
            params: Params::of(&s.model),
            rtol: sim.rtol.max(tolerance_floor),
            atol: sim.atol.max(tolerance_floor),
            grid: SampleGrid::new(sim),
            links: s.model.robot.links as u32,
            max_steps: sim.max_steps.min(u32::MAX as u64) as u32,
            gait: s.model.gait.recorded,
            gait_offset: 0,
            air: (s.model.actuator == Actuator::Pneumatic).then(|| Air::of(&s.model)),
        }
    }

    /// The muscle pressures in the state (0 with the PD actuator).
    pub fn pressures(&self) -> usize {
        if self.air.is_some() {
            2 * (self.links as usize - 1)
        } else {
            0
        }
    }
}

/// What the evaluator needs of a design type: the recorded gaits'
/// coefficients in its precision (twin: `gait_coef` in the shader).
pub trait GpuDesign: Pod + for<'a> From<&'a DesignParams> {
    fn coefficients(c: &[f64]) -> Vec<u8>;
}

/// The coefficients of a chunk's recorded gaits, each design's `[a0, a1,
/// b1, …]` per joint one after another, with each design's offset set;
/// never empty (a storage binding needs a byte).
pub fn gait_coefficients(params: &mut [DesignParams]) -> Vec<f64> {
    let mut out = Vec::new();
    for p in params.iter_mut() {
        if let Some(g) = p.gait {
            p.gait_offset = out.len() as u32;
            for c in &g.fourier.coef {
                out.extend_from_slice(c);
            }
        }
    }
    if out.is_empty() {
        out.push(0.0);
    }
    out
}

/// What the evaluator needs of a state type: its start.
pub trait GpuState: Pod {
    fn initial(d: &DesignParams) -> Self;
}

/// A state read back from the device, in f64.
#[derive(Clone, Debug)]
pub struct StateHost {
    pub status: u32,
    pub at: f64,
    pub t: f64,
    pub steps: u32,
    pub rejected: u32,
    pub rhs: u32,
    pub acc: Accumulator<f64>,
}

macro_rules! gpu_layout {
    ($design:ident, $state:ident, $real:ty) => {
        /// The shader's `Design` for this precision.
        #[repr(C)]
        #[derive(Clone, Copy, Debug, Pod, Zeroable)]
        pub struct $design {
            pub h1: $real,
            pub h2: $real,
            pub w: $real,
            pub lm0: $real,
            pub ls0: $real,
            pub k: $real,
            pub m: $real,
            pub inertia: $real,
            pub contraction_limit: $real,
            pub mu_n: $real,
            pub mu_f: $real,
            pub mu_b: $real,
            pub eps: $real,
            pub g: $real,
            pub amplitude: $real,
            pub omega: $real,
            pub phase: $real,
            pub kp: $real,
            pub kd: $real,
            pub rtol: $real,
            pub atol: $real,
            pub sample_s: $real,
            pub gait_omega0: $real,
            pub gait_span: $real,
            pub k_e: $real,
            pub area: $real,
            pub muscle_a: $real,
            pub muscle_b: $real,
            pub eps_star: $real,
            pub volume_scale: $real,
            pub cos2: $real,
            pub supply: $real,
            pub conductance: $real,
            pub critical_ratio: $real,
            pub dead_volume: $real,
            pub polytropic: $real,
            pub duty: $real,
            pub switch_phase: $real,
            pub joint_damping: $real,
            pub links: u32,
            pub first: u32,
            pub last: u32,
            pub max_steps: u32,
            pub gait_harmonics: u32,
            pub gait_offset: u32,
            pub gait_repeat: u32,
            pub pneumatic: u32,
        }

        impl From<&DesignParams> for $design {
            fn from(d: &DesignParams) -> Self {
                let p = d.params.map(|x| x as $real);
                // A PD design's air numbers are never read; the defaults'
                // keep them finite.
                let air = d
                    .air
                    .unwrap_or_else(|| Air::of(&crate::model::Model::default()));
                let m = &air.muscle;
                let r = |x: f64| x as $real;
                Self {
                    h1: p.h1,
                    h2: p.h2,
                    w: p.w,
                    lm0: p.lm0,
                    ls0: p.ls0,
                    k: p.k,
                    m: p.m,
                    inertia: p.inertia,
                    contraction_limit: p.contraction_limit,
                    mu_n: p.mu_n,
                    mu_f: p.mu_f,
                    mu_b: p.mu_b,
                    eps: p.eps,
                    g: p.g,
                    amplitude: p.amplitude,
                    omega: p.omega,
                    phase: p.phase,
                    kp: p.kp,
                    kd: p.kd,
                    rtol: d.rtol as $real,
                    atol: d.atol as $real,
                    sample_s: d.grid.sample_s as $real,
                    gait_omega0: d.gait.map_or(0.0, |g| g.fourier.omega0) as $real,
                    gait_span: d.gait.map_or(0.0, |g| g.fourier.span) as $real,
                    k_e: r(m.k_e),
                    area: r(m.area),
                    muscle_a: r(m.a),
                    muscle_b: r(m.b),
                    eps_star: r(m.eps_star),
                    volume_scale: r(m.volume_scale),
                    cos2: r(m.cos2),
                    supply: r(air.supply),
                    conductance: r(air.conductance),
                    critical_ratio: r(air.critical_ratio),
                    dead_volume: r(air.dead_volume),
                    polytropic: r(air.polytropic),
                    duty: r(air.duty),
                    switch_phase: r(air.switch_phase),
                    joint_damping: r(air.joint_damping),
                    links: d.links,
                    first: d.grid.first as u32,
                    last: d.grid.last as u32,
                    max_steps: d.max_steps,
                    gait_harmonics: d.gait.map_or(0, |g| g.fourier.harmonics as u32),
                    gait_offset: d.gait_offset,
                    gait_repeat: d.gait.map_or(0, |g| g.fourier.repeat as u32),
                    pneumatic: u32::from(d.air.is_some()),
                }
            }
        }

        impl GpuDesign for $design {
            fn coefficients(c: &[f64]) -> Vec<u8> {
                let v: Vec<$real> = c.iter().map(|&x| x as $real).collect();
                bytemuck::cast_slice(&v).to_vec()
            }
        }

        /// The shader's `State` for this precision.
        #[repr(C)]
        #[derive(Clone, Copy, Debug, Pod, Zeroable)]
        pub struct $state {
            pub y: [$real; STATE_LEN],
            pub t: $real,
            pub h: $real,
            pub at: $real,
            pub acc_samples: $real,
            pub acc_vt: $real,
            pub acc_vn2: $real,
            pub acc_power: $real,
            pub acc_saturated: $real,
            pub last_vt: $real,
            pub last_vn2: $real,
            pub last_power: $real,
            pub last_saturated: $real,
            pub acc_air: $real,
            pub last_air: $real,
            pub last_t: $real,
            pub max_vt: $real,
            pub max_tension: $real,
            pub max_contraction: $real,
            pub max_joint: $real,
            pub max_pressure: $real,
            pub first_x: $real,
            pub first_y: $real,
            pub last_x: $real,
            pub last_y: $real,
            pub k: u32,
            pub steps: u32,
            pub rejected: u32,
            pub rhs: u32,
            pub grew: u32,
            pub status: u32,
        }

        impl GpuState for $state {
            /// At rest at the origin, the muscles at the atmosphere's
            /// pressure, before the first step (twin: `Stiff::start`).
            fn initial(d: &DesignParams) -> Self {
                let mut s = Self {
                    h: FIRST_STEP.min(d.grid.sample_s) as $real,
                    k: 1,
                    rhs: 1,
                    grew: 1,
                    status: code::RUNNING,
                    ..Self::zeroed()
                };
                let n = d.links as usize + 2;
                for p in &mut s.y[2 * n..2 * n + d.pressures()] {
                    *p = P_A as $real;
                }
                s
            }
        }

        impl From<&$state> for StateHost {
            fn from(s: &$state) -> Self {
                let f = |x: $real| x as f64;
                StateHost {
                    status: s.status,
                    at: f(s.at),
                    t: f(s.t),
                    steps: s.steps,
                    rejected: s.rejected,
                    rhs: s.rhs,
                    acc: Accumulator {
                        samples: f(s.acc_samples),
                        integral: Sample {
                            vt: f(s.acc_vt),
                            vn2: f(s.acc_vn2),
                            power: f(s.acc_power),
                            saturated: f(s.acc_saturated),
                            air: f(s.acc_air),
                        },
                        last: Sample {
                            vt: f(s.last_vt),
                            vn2: f(s.last_vn2),
                            power: f(s.last_power),
                            saturated: f(s.last_saturated),
                            air: f(s.last_air),
                        },
                        last_t: f(s.last_t),
                        max_vt: f(s.max_vt),
                        max_tension: f(s.max_tension),
                        max_contraction: f(s.max_contraction),
                        max_joint: f(s.max_joint),
                        max_pressure: f(s.max_pressure),
                        first_com: [f(s.first_x), f(s.first_y)],
                        last_com: [f(s.last_x), f(s.last_y)],
                    },
                }
            }
        }
    };
}

gpu_layout!(DesignF32, StateF32, f32);
gpu_layout!(DesignF64, StateF64, f64);
