//! Batched evaluation: many designs in, one [`Outcome`] per design out,
//! behind one interface with two backends — `cpu` (rayon over f64 SIMD
//! lanes, each lane the f64 reference) and `gpu` (WGSL through wgpu, one
//! invocation per design).
//!
//! Results never depend on batch order or size: every design is integrated
//! on its own, and a diverged design stays in its slot.

pub mod check;
pub mod cpu;
pub mod gpu;

use crate::integration::Outcome;
use crate::scenario::Scenario;

/// Which backend evaluates (`--backend`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum BackendKind {
    /// A hardware GPU if there is one, otherwise the CPU.
    Auto,
    /// rayon over the f64 reference.
    Cpu,
    /// WGSL kernels on any wgpu adapter, software ones (lavapipe) included.
    Gpu,
}

/// Arithmetic of the GPU kernels (`--precision`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    F32,
    F64,
}

impl Precision {
    pub fn name(self) -> &'static str {
        match self {
            Precision::F32 => "f32",
            Precision::F64 => "f64",
        }
    }
}

/// Progress of a batch: designs finished and, within the current chunk,
/// time slices done.
#[derive(Clone, Copy, Debug, Default)]
pub struct Progress {
    pub designs_done: usize,
    pub designs_total: usize,
    pub slice: usize,
    pub slices: usize,
}

/// Why a backend could not evaluate.
#[derive(Debug, thiserror::Error)]
pub enum BackendError {
    #[error("no usable GPU adapter: {0}")]
    NoAdapter(String),
    #[error("the adapter {adapter} lacks SHADER_F64, so it cannot run the f64 kernel; use --precision f32 or --backend cpu")]
    NoF64 { adapter: String },
    #[error("the GPU kernels support at most {max} links; this batch has a design with {links} (use --backend cpu)")]
    TooManyLinks { links: usize, max: usize },
    #[error(
        "the GPU kernels run the stiff integrator; sim.integrator = \"rk4\" runs on --backend cpu"
    )]
    Rk4OnGpu,
    #[error("the f32 kernel serves ε ≥ {min:e} m/s (ground.eps_mm_s ≥ {}), not ε = {eps:e} m/s: f32 cannot resolve velocities that small beside the links' own; use --precision f64", min * 1000.0)]
    F32Eps { eps: f64, min: f64 },
    #[error("the f32 kernel serves at most {max} links, not {links}: its roundoff grows with the links, and at 16 it moved net_speed by up to 6.6e-3 of the f64 reference's (measured on lavapipe), beyond its tolerance; use --precision f64")]
    F32Links { links: usize, max: usize },
    #[error(
        "the CPU backend is the f64 reference; it has no f32 mode (use --backend gpu for f32)"
    )]
    CpuIsF64,
    #[error("could not open the GPU device: {0}")]
    RequestDevice(String),
    #[error("the shader failed to compile: {0}")]
    Shader(String),
    #[error("the GPU device was lost or failed during the run: {0}")]
    DeviceLost(String),
}

/// An evaluator of design batches.
pub trait Evaluator {
    /// One line: backend, precision, device.
    fn describe(&self) -> String;
    /// The backend kind actually in use (never `Auto`).
    fn kind(&self) -> BackendKind;
    fn precision(&self) -> Precision;
    /// The device's name (adapter or CPU with thread count).
    fn device_name(&self) -> String;
    /// Simulates every design; outcome i belongs to `batch[i]`.
    fn evaluate(
        &mut self,
        batch: &[Scenario],
        progress: &mut dyn FnMut(Progress),
    ) -> Result<Vec<Outcome>, BackendError>;
    /// For the last batch on CPU lanes: the share of the evaluations the
    /// lanes computed that a running design needed (1 on one lane; less
    /// where lanes wait masked for their neighbours). None elsewhere.
    fn lane_use(&self) -> Option<f64> {
        None
    }
}

/// What the user asked for.
#[derive(Clone, Copy, Debug)]
pub struct Request {
    pub backend: BackendKind,
    /// None: f64 (the stiff integrator's tolerances need it; f32 is opt-in).
    pub precision: Option<Precision>,
    /// CPU worker threads (None: all cores).
    pub threads: Option<usize>,
    /// The CPU's lane width (None: the widest the CPU runs).
    pub lanes: Option<cpu::Isa>,
}

impl Request {
    /// The CPU's lane width.
    pub fn lanes(&self) -> cpu::Isa {
        self.lanes.unwrap_or_else(cpu::Isa::widest)
    }
}

/// Opens the requested backend. `auto` takes a hardware GPU adapter when
/// there is one and the CPU otherwise (a software adapter such as lavapipe
/// is slower than the CPU backend, so it is used only on `--backend gpu`);
/// the returned note says which, in one line.
pub fn open(request: Request) -> Result<(Box<dyn Evaluator>, Option<String>), BackendError> {
    let cpu = |why: Option<String>| -> (Box<dyn Evaluator>, Option<String>) {
        let e = cpu::CpuEvaluator::new(request.threads, request.lanes());
        let note = why.map(|w| format!("{w}; using {}", e.describe()));
        (Box::new(e), note)
    };
    match request.backend {
        BackendKind::Cpu if request.precision == Some(Precision::F32) => {
            Err(BackendError::CpuIsF64)
        }
        BackendKind::Cpu => Ok(cpu(None)),
        BackendKind::Gpu => {
            let e = gpu::GpuEvaluator::new(request.precision.unwrap_or(Precision::F64), false)?;
            Ok((Box::new(e), None))
        }
        BackendKind::Auto => {
            match gpu::GpuEvaluator::new(request.precision.unwrap_or(Precision::F64), true) {
                Ok(e) => {
                    let note = format!("backend auto: using {}", e.describe());
                    let fallback =
                        Fallback::new(e, cpu::CpuEvaluator::new(request.threads, request.lanes()));
                    Ok((Box::new(fallback), Some(note)))
                }
                // The f64 reference is at least as precise as any requested precision.
                Err(err) => Ok(cpu(Some(format!(
                    "backend auto: no usable hardware GPU ({err})"
                )))),
            }
        }
    }
}

/// `auto`'s evaluator: the GPU while it works, the CPU reference from the
/// first batch the GPU cannot run (a lost device, a kernel the driver cut
/// short, more links than the kernels serve). The batch is then rerun on
/// the CPU, so no result is lost, and one warning says so.
pub struct Fallback {
    gpu: Option<gpu::GpuEvaluator>,
    cpu: cpu::CpuEvaluator,
}

impl Fallback {
    pub fn new(gpu: gpu::GpuEvaluator, cpu: cpu::CpuEvaluator) -> Self {
        Self {
            gpu: Some(gpu),
            cpu,
        }
    }

    fn active(&self) -> &dyn Evaluator {
        match &self.gpu {
            Some(g) => g,
            None => &self.cpu,
        }
    }
}

impl Evaluator for Fallback {
    fn describe(&self) -> String {
        self.active().describe()
    }

    fn kind(&self) -> BackendKind {
        self.active().kind()
    }

    fn precision(&self) -> Precision {
        self.active().precision()
    }

    fn device_name(&self) -> String {
        self.active().device_name()
    }

    fn evaluate(
        &mut self,
        batch: &[Scenario],
        progress: &mut dyn FnMut(Progress),
    ) -> Result<Vec<Outcome>, BackendError> {
        if let Some(g) = self.gpu.as_mut() {
            match g.evaluate(batch, progress) {
                Ok(out) => return Ok(out),
                Err(e @ (BackendError::DeviceLost(_) | BackendError::Shader(_))) => {
                    errln!(
                        "warning: the GPU failed ({e}); backend auto continues on the {}",
                        self.cpu.describe()
                    );
                    self.gpu = None;
                }
                Err(BackendError::TooManyLinks { .. } | BackendError::Rk4OnGpu) => {
                    return self.cpu.evaluate(batch, progress)
                }
                Err(e) => return Err(e),
            }
        }
        self.cpu.evaluate(batch, progress)
    }
}
