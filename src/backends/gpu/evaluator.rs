//! Batches on the GPU: designs grouped by link capacity, chunked to the
//! device's buffer limits, integrated in slices of a few adaptive steps per
//! dispatch (state kept on the device, each design at its own pace) until a
//! counter says none is running, so that no dispatch runs for seconds.

use bytemuck::{Pod, Zeroable};

use super::context::GpuContext;
use super::layout::{
    gait_coefficients, DesignF32, DesignF64, DesignParams, GpuDesign, GpuState, StateF32, StateF64,
    StateHost,
};
use super::{LINK_BUCKETS, MAX_LINKS};
use crate::backends::{BackendError, BackendKind, Evaluator, Precision, Progress};
use crate::integration::{Integrator, Outcome, SampleGrid, Stats, Status};
use crate::metrics::Metrics;
use crate::scenario::Scenario;

/// Invocations per workgroup, as in `@workgroup_size(64)`.
const WORKGROUP: u32 = 64;

/// The slice's uniform block: `Slice` in `shaders/simulate.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct SliceGpu {
    count: u32,
    attempts: u32,
    _pad: [u32; 2],
}

/// Step attempts per dispatch on llvmpipe, by link bucket. llvmpipe
/// silently stops executing a shader's loops after about 65 535 iterations
/// per invocation (gallivm's loop limiter), and it runs a SIMD group's
/// invocations as one vector program, so diverging designs add up their
/// paths' iterations. Measured with `cargo run --release --example
/// llvmpipe_loop_limit` (eight slightly different designs, 4 s, sampling
/// from 1 s, the samples read from the steps' dense output), a dispatch
/// finishes at most 36 / 19 (PD / pneumatic), 18 / 13, 14 / 13 and 5 / 5
/// attempts at N = 2, 3, 4, 8, and 1 / 1 at N = 16 over 0.4 s (one PD design alone over 0.2 s:
/// 58, 28 at N = 4, 10, 2), so these stay near 40% of the lowest (one
/// attempt at N = 16). A dispatch cut short anyway is caught by the canary:
/// an error, which `auto` turns into a rerun on the CPU.
pub const LLVMPIPE_SLICE_ATTEMPTS: [(usize, u32); 4] = [(2, 8), (4, 5), (8, 2), (16, 1)];

/// Step attempts per dispatch on hardware GPUs.
pub const SLICE_ATTEMPTS: u32 = 64;

/// The smallest rtol and atol an f32 kernel runs with: below them f32's
/// 6e-8 resolution is coarser than the Newton iteration's stopping test
/// (3% of the tolerance), which then stalls.
pub const F32_TOLERANCE_FLOOR: f64 = 1e-5;

/// The smallest friction regularisation ε (m/s) the f32 kernel serves. At
/// the default 1e-6 m/s its Newton iteration and error test drown in f32
/// roundoff of the link velocities (sums of terms far larger than ε):
/// measured on lavapipe, the module's 0.4 s took 41 600 steps and 23 400
/// rejections against the reference's 464 and 6, and slip_rms came out
/// 700× too large; at 1e-5 m/s it takes the reference's 419 steps.
pub const F32_MIN_EPS: f64 = 1e-5;

/// The most links the f32 kernel serves. `cargo run --release --example
/// f32_link_limit 16 SEED` (on lavapipe, 0.3 s, seeds 2026 and 7) found the
/// metric furthest from the reference at 0.20, 0.32, 0.47, 0.62, 0.95 and
/// 2.17 of its f32 tolerance at N = 8, 9, 10, 12, 14 and 16, with up to
/// 1.1, 1.0, 1.8, 5.4, 9.4 and 13× the reference's steps: the roundoff
/// grows with N, and from 12 links on it costs steps and most of the
/// tolerance. So the f32 kernel serves N ≤ 10.
pub const F32_MAX_LINKS: usize = 10;

/// The GPU backend.
pub struct GpuEvaluator {
    ctx: GpuContext,
    precision: Precision,
    /// Step attempts per design per dispatch (default `SLICE_ATTEMPTS`;
    /// on llvmpipe `LLVMPIPE_SLICE_ATTEMPTS`).
    pub slice_attempts: u32,
    /// Dispatches encoded per submission (default 8, 64 on llvmpipe);
    /// progress is reported per submission.
    pub dispatches_per_submit: usize,
    /// Whether the adapter is Mesa's llvmpipe (lavapipe), whose loop limit
    /// caps the slices (set false only to measure that limit).
    pub llvmpipe: bool,
    /// Most designs per chunk (default 2^18, further bounded by the device).
    pub max_chunk: usize,
    /// The most links the f32 kernel takes (default [`F32_MAX_LINKS`];
    /// raised only to measure that limit: `examples/f32_link_limit.rs`).
    pub f32_max_links: usize,
}

impl GpuEvaluator {
    pub fn new(precision: Precision, hardware_only: bool) -> Result<Self, BackendError> {
        let mut ctx = GpuContext::new(precision, hardware_only)?;
        // Compile the smallest variant now, so a broken driver fails here.
        ctx.pipeline(precision, LINK_BUCKETS[0])?;
        let llvmpipe = ctx.info.name.to_lowercase().contains("llvmpipe");
        Ok(Self {
            ctx,
            precision,
            slice_attempts: SLICE_ATTEMPTS,
            dispatches_per_submit: if llvmpipe { 64 } else { 8 },
            max_chunk: 1 << 18,
            llvmpipe,
            f32_max_links: F32_MAX_LINKS,
        })
    }

    /// Attempts per dispatch for designs of link bucket `bucket`.
    pub fn slice_attempts_for(&self, bucket: usize) -> u32 {
        let cap = LLVMPIPE_SLICE_ATTEMPTS
            .iter()
            .find(|(b, _)| *b >= bucket)
            .map_or(1, |(_, s)| *s);
        if self.llvmpipe {
            self.slice_attempts.min(cap)
        } else {
            self.slice_attempts
        }
    }

    /// The rtol/atol floor of this evaluator's precision.
    pub fn tolerance_floor(&self) -> f64 {
        match self.precision {
            Precision::F32 => F32_TOLERANCE_FLOOR,
            Precision::F64 => 0.0,
        }
    }

    pub fn context(&self) -> &GpuContext {
        &self.ctx
    }

    fn chunk_limit<S>(&self) -> usize {
        let size = std::mem::size_of::<S>() as u64;
        let by_binding = self.ctx.limits.max_storage_buffer_binding_size / size;
        let by_buffer = self.ctx.limits.max_buffer_size / size;
        let by_dispatch =
            self.ctx.limits.max_compute_workgroups_per_dimension as u64 * WORKGROUP as u64;
        by_binding
            .min(by_buffer)
            .min(by_dispatch)
            .min(self.max_chunk as u64)
            .max(1) as usize
    }

    /// Runs one chunk of designs of one link bucket to the end: submissions
    /// of several dispatches each, until no design is running.
    fn run_chunk<D, S>(
        &mut self,
        bucket: usize,
        params: &[DesignParams],
        progress: &mut dyn FnMut(usize, usize),
    ) -> Result<Vec<StateHost>, BackendError>
    where
        D: GpuDesign,
        S: GpuState,
        StateHost: for<'a> From<&'a S>,
    {
        use wgpu::util::DeviceExt;
        let precision = self.precision;
        let attempts = self.slice_attempts_for(bucket).max(1);
        self.ctx.pipeline(precision, bucket)?;
        let ctx = &self.ctx;
        let pipeline = ctx.pipeline_ref(precision, bucket);
        let mut params = params.to_vec();
        let coef = D::coefficients(&gait_coefficients(&mut params));
        let params = &params[..];
        let designs: Vec<D> = params.iter().map(D::from).collect();
        let states: Vec<S> = params.iter().map(S::initial).collect();
        let state_bytes = std::mem::size_of_val(states.as_slice()) as u64;
        let per_submit = self.dispatches_per_submit.max(1);
        // Every dispatch makes at least one attempt for every running
        // design, and a design makes at most max_steps attempts.
        let most_attempts = params.iter().map(|p| p.max_steps as u64).max().unwrap_or(1);
        let max_submits = most_attempts.div_ceil(attempts as u64 * per_submit as u64) + 2;
        let fail = |e: String| BackendError::DeviceLost(e);
        let (_design_buf, state_buf, slice_buf, running_buf, staging, count_staging, bind_group) =
            ctx.scoped(|| {
                let design_buf = ctx
                    .device
                    .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                        label: Some("designs"),
                        contents: bytemuck::cast_slice(&designs),
                        usage: wgpu::BufferUsages::STORAGE,
                    });
                let coef_buf = ctx
                    .device
                    .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                        label: Some("gait coefficients"),
                        contents: &coef,
                        usage: wgpu::BufferUsages::STORAGE,
                    });
                let state_buf = ctx
                    .device
                    .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                        label: Some("states"),
                        contents: bytemuck::cast_slice(&states),
                        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
                    });
                let slice_buf = ctx.device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("slice"),
                    size: std::mem::size_of::<SliceGpu>() as u64,
                    usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                    mapped_at_creation: false,
                });
                // How many designs are still running after the last dispatch.
                let running_buf = ctx.device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("running"),
                    size: 4,
                    usage: wgpu::BufferUsages::STORAGE
                        | wgpu::BufferUsages::COPY_SRC
                        | wgpu::BufferUsages::COPY_DST,
                    mapped_at_creation: false,
                });
                // Readback goes through staging buffers the CPU may map.
                let staging = ctx.device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("staging"),
                    size: state_bytes,
                    usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                    mapped_at_creation: false,
                });
                let count_staging = ctx.device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("running staging"),
                    size: 4,
                    usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                    mapped_at_creation: false,
                });
                let bind_group = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
                    label: Some("simulate"),
                    layout: ctx.bind_group_layout(),
                    entries: &[
                        wgpu::BindGroupEntry {
                            binding: 0,
                            resource: design_buf.as_entire_binding(),
                        },
                        wgpu::BindGroupEntry {
                            binding: 1,
                            resource: state_buf.as_entire_binding(),
                        },
                        wgpu::BindGroupEntry {
                            binding: 2,
                            resource: slice_buf.as_entire_binding(),
                        },
                        wgpu::BindGroupEntry {
                            binding: 3,
                            resource: running_buf.as_entire_binding(),
                        },
                        wgpu::BindGroupEntry {
                            binding: 4,
                            resource: coef_buf.as_entire_binding(),
                        },
                    ],
                });
                (
                    design_buf,
                    state_buf,
                    slice_buf,
                    running_buf,
                    staging,
                    count_staging,
                    bind_group,
                )
            })
            .map_err(fail)?;
        let groups = (params.len() as u32).div_ceil(WORKGROUP);
        let uniform = SliceGpu {
            count: params.len() as u32,
            attempts,
            _pad: [0; 2],
        };
        ctx.queue
            .write_buffer(&slice_buf, 0, bytemuck::bytes_of(&uniform));
        let mut submits = 0u64;
        loop {
            ctx.scoped(|| {
                let mut encoder = ctx.device.create_command_encoder(&Default::default());
                for i in 0..per_submit {
                    // Count the designs still running after the last dispatch only.
                    if i + 1 == per_submit {
                        encoder.clear_buffer(&running_buf, 0, None);
                    }
                    // Each dispatch advances every running design by up to
                    // `attempts` steps; the kernel keeps its place in `states`.
                    let mut pass = encoder.begin_compute_pass(&Default::default());
                    pass.set_pipeline(pipeline);
                    pass.set_bind_group(0, &bind_group, &[]);
                    pass.dispatch_workgroups(groups, 1, 1);
                }
                encoder.copy_buffer_to_buffer(&running_buf, 0, &count_staging, 0, 4);
                ctx.queue.submit([encoder.finish()]);
            })
            .map_err(fail)?;
            submits += 1;
            let running = read_back(ctx, &count_staging, |bytes| {
                u32::from_le_bytes(bytes[..4].try_into().expect("4 bytes"))
            })
            .map_err(fail)?;
            if let Some(lost) = ctx.lost() {
                return Err(fail(lost));
            }
            progress(params.len() - running as usize, params.len());
            if running == 0 || submits >= max_submits {
                break;
            }
        }
        ctx.scoped(|| {
            let mut encoder = ctx.device.create_command_encoder(&Default::default());
            encoder.copy_buffer_to_buffer(&state_buf, 0, &staging, 0, state_bytes);
            ctx.queue.submit([encoder.finish()]);
        })
        .map_err(fail)?;
        read_back(ctx, &staging, |bytes| {
            let states: &[S] = bytemuck::cast_slice(bytes);
            states.iter().map(StateHost::from).collect()
        })
        .map_err(fail)
    }
}

/// Maps `buffer` for reading once the queue has finished with it, reads it
/// through `read`, and unmaps it.
fn read_back<T>(
    ctx: &GpuContext,
    buffer: &wgpu::Buffer,
    read: impl FnOnce(&[u8]) -> T,
) -> Result<T, String> {
    let (tx, rx) = std::sync::mpsc::channel();
    buffer.map_async(wgpu::MapMode::Read, .., move |r| {
        let _ = tx.send(r);
    });
    // Wait for the queue and the map, so progress is real and no queue grows unbounded.
    ctx.device
        .poll(wgpu::PollType::wait_indefinitely())
        .map_err(|e| e.to_string())?;
    rx.recv()
        .map_err(|e| e.to_string())?
        .map_err(|e| e.to_string())?;
    let out = {
        let view = buffer.get_mapped_range(..).map_err(|e| e.to_string())?;
        read(&view)
    };
    buffer.unmap();
    Ok(out)
}

/// The final metrics from a state read back, by the reference's formulas.
/// A design the kernel flagged as faulted, or one still running after every
/// submission, means the driver cut the kernel short (as llvmpipe's loop
/// limiter does): an error, never a result.
fn outcome(state: &StateHost, scenario: &Scenario) -> Result<Outcome, BackendError> {
    let stats = Stats {
        integrator: Integrator::Stiff,
        steps: state.steps as u64,
        rejected_steps: state.rejected as u64,
        rhs_evaluations: state.rhs as u64,
        rk4: None,
    };
    let Some(status) = Status::from_code(state.status, state.at) else {
        return Err(BackendError::DeviceLost(format!(
            "the kernel could not finish a design (stopped at t = {} s after {} steps): \
             the driver cut the shader short (try fewer step attempts per dispatch)",
            state.t, state.steps
        )));
    };
    let metrics = if status.is_ok() {
        let grid = SampleGrid::new(&scenario.sim);
        state.acc.finish(&scenario.model, grid.sampled_time)
    } else {
        Metrics::nan()
    };
    Ok(Outcome {
        status,
        metrics,
        stats,
    })
}

impl Evaluator for GpuEvaluator {
    fn describe(&self) -> String {
        let i = &self.ctx.info;
        format!(
            "gpu {} on {} ({:?}, {:?})",
            self.precision.name(),
            i.name,
            i.backend,
            i.device_type
        )
    }

    fn kind(&self) -> BackendKind {
        BackendKind::Gpu
    }

    fn precision(&self) -> Precision {
        self.precision
    }

    fn device_name(&self) -> String {
        self.ctx.info.name.clone()
    }

    fn evaluate(
        &mut self,
        batch: &[Scenario],
        progress: &mut dyn FnMut(Progress),
    ) -> Result<Vec<Outcome>, BackendError> {
        if let Some(s) = batch.iter().find(|s| s.model.robot.links > MAX_LINKS) {
            return Err(BackendError::TooManyLinks {
                links: s.model.robot.links,
                max: MAX_LINKS,
            });
        }
        if batch.iter().any(|s| s.sim.integrator != Integrator::Stiff) {
            return Err(BackendError::Rk4OnGpu);
        }
        let floor = self.tolerance_floor();
        if self.precision == Precision::F32 {
            if let Some(s) = batch.iter().find(|s| s.model.ground.eps < F32_MIN_EPS) {
                return Err(BackendError::F32Eps {
                    eps: s.model.ground.eps,
                    min: F32_MIN_EPS,
                });
            }
            let most = self.f32_max_links;
            if let Some(s) = batch.iter().find(|s| s.model.robot.links > most) {
                return Err(BackendError::F32Links {
                    links: s.model.robot.links,
                    max: most,
                });
            }
        }
        let mut states: Vec<Option<StateHost>> = vec![None; batch.len()];
        let mut done = 0;
        for bucket in LINK_BUCKETS {
            let lower = LINK_BUCKETS
                .iter()
                .copied()
                .filter(|b| *b < bucket)
                .max()
                .unwrap_or(0);
            let members: Vec<usize> = (0..batch.len())
                .filter(|&i| (lower + 1..=bucket).contains(&batch[i].model.robot.links))
                .collect();
            let limit = match self.precision {
                Precision::F32 => self.chunk_limit::<StateF32>(),
                Precision::F64 => self.chunk_limit::<StateF64>(),
            };
            for chunk in members.chunks(limit) {
                let params: Vec<DesignParams> = chunk
                    .iter()
                    .map(|&i| DesignParams::new(&batch[i], floor))
                    .collect();
                let total = batch.len();
                let mut report = |slice, slices| {
                    progress(Progress {
                        designs_done: done,
                        designs_total: total,
                        slice,
                        slices,
                    })
                };
                let result = match self.precision {
                    Precision::F32 => {
                        self.run_chunk::<DesignF32, StateF32>(bucket, &params, &mut report)?
                    }
                    Precision::F64 => {
                        self.run_chunk::<DesignF64, StateF64>(bucket, &params, &mut report)?
                    }
                };
                for (&i, state) in chunk.iter().zip(result) {
                    states[i] = Some(state);
                }
                done += chunk.len();
                progress(Progress {
                    designs_done: done,
                    designs_total: total,
                    slice: 0,
                    slices: 0,
                });
            }
        }
        states
            .iter()
            .zip(batch)
            .map(|(state, s)| outcome(state.as_ref().expect("every design is in one bucket"), s))
            .collect()
    }
}
