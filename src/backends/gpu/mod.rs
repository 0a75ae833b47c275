//! The GPU backend: WGSL kernels (`shaders/`) through wgpu, one invocation
//! per design, integration split into time slices with the state kept on
//! the device.

mod context;
mod evaluator;
pub mod layout;
pub mod shader;

pub use context::{adapters, AdapterSummary, GpuContext};
pub use evaluator::{GpuEvaluator, F32_MAX_LINKS, F32_MIN_EPS, F32_TOLERANCE_FLOOR};

/// Largest link count the kernels serve (pipeline variants for 2, 4, 8, 16).
pub const MAX_LINKS: usize = 16;
/// The variants' link capacities; a design runs on the smallest that fits.
pub const LINK_BUCKETS: [usize; 4] = [2, 4, 8, 16];
