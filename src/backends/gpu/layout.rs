//! Host twins of the shader's `Design` and `State` structs
//! (`shaders/simulate.wgsl`), for f32 and f64. Must be kept in sync with the
//! WGSL; `tests/gpu_layout.rs` compares sizes and offsets through naga.

use bytemuck::{Pod, Zeroable};

use crate::integration::Schedule;
use crate::metrics::Accumulator;
use crate::scenario::Scenario;

/// State arrays are sized for the largest variant: 2 (16 + 2).
pub const STATE_LEN: usize = 36;

pub const STATUS_RUNNING: u32 = 0;
pub const STATUS_DONE: u32 = 1;
pub const STATUS_DIVERGED: u32 = 2;
pub const STATUS_FAULT: u32 = 3;

/// The per-design parameters in f64, before conversion to the kernel's precision.
#[derive(Clone, Copy, Debug)]
pub struct DesignParams {
    pub reals: [f64; 20],
    pub links: u32,
    pub n_steps: u32,
    pub first_sample: u32,
}

impl DesignParams {
    /// SI parameters of `s` on `schedule`, in the struct's field order.
    pub fn new(s: &Scenario, schedule: &Schedule) -> Self {
        let (r, g, w, c) = (
            &s.model.robot,
            &s.model.ground,
            &s.model.gait,
            &s.model.control,
        );
        Self {
            reals: [
                r.h1,
                r.h2,
                r.w,
                r.lm0,
                r.ls0,
                r.k,
                r.m,
                r.inertia(),
                r.contraction_limit,
                g.mu_n,
                g.mu_f,
                g.mu_b,
                g.eps,
                g.g,
                w.amplitude,
                w.omega,
                w.phase,
                c.kp,
                c.kd,
                schedule.dt,
            ],
            links: r.links as u32,
            n_steps: schedule.n_steps as u32,
            first_sample: schedule.first_sample as u32,
        }
    }
}

/// A state read back from the device, in f64.
#[derive(Clone, Debug)]
pub struct StateHost {
    pub status: u32,
    pub diverged_at: f64,
    pub step: u32,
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
            pub kappa: $real,
            pub mu_n: $real,
            pub mu_f: $real,
            pub mu_b: $real,
            pub eps: $real,
            pub g: $real,
            pub alpha: $real,
            pub omega: $real,
            pub beta: $real,
            pub kp: $real,
            pub kd: $real,
            pub dt: $real,
            pub links: u32,
            pub n_steps: u32,
            pub first_sample: u32,
            pub _pad: u32,
        }

        impl From<&DesignParams> for $design {
            fn from(p: &DesignParams) -> Self {
                let r = p.reals.map(|x| x as $real);
                Self {
                    h1: r[0],
                    h2: r[1],
                    w: r[2],
                    lm0: r[3],
                    ls0: r[4],
                    k: r[5],
                    m: r[6],
                    inertia: r[7],
                    kappa: r[8],
                    mu_n: r[9],
                    mu_f: r[10],
                    mu_b: r[11],
                    eps: r[12],
                    g: r[13],
                    alpha: r[14],
                    omega: r[15],
                    beta: r[16],
                    kp: r[17],
                    kd: r[18],
                    dt: r[19],
                    links: p.links,
                    n_steps: p.n_steps,
                    first_sample: p.first_sample,
                    _pad: 0,
                }
            }
        }

        /// The shader's `State` for this precision.
        #[repr(C)]
        #[derive(Clone, Copy, Debug, Pod, Zeroable)]
        pub struct $state {
            pub y: [$real; STATE_LEN],
            pub sum_vt: $real,
            pub sum_vn2: $real,
            pub work: $real,
            pub max_vt: $real,
            pub max_tension: $real,
            pub max_contraction: $real,
            pub first_x: $real,
            pub first_y: $real,
            pub last_x: $real,
            pub last_y: $real,
            pub diverged_at: $real,
            pub step: u32,
            pub samples: u32,
            pub saturated: u32,
            pub status: u32,
        }

        impl From<&$state> for StateHost {
            fn from(s: &$state) -> Self {
                let f = |x: $real| x as f64;
                StateHost {
                    status: s.status,
                    diverged_at: f(s.diverged_at),
                    step: s.step,
                    acc: Accumulator::default(),
                }
            }
        }
    };
}

gpu_layout!(DesignF32, StateF32, f32);
gpu_layout!(DesignF64, StateF64, f64);
