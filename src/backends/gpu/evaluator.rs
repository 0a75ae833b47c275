//! Batches on the GPU: designs grouped by link capacity, chunked to the
//! device's buffer limits, integrated in time slices (several dispatches,
//! state kept on the device) so that no dispatch runs for seconds.

use bytemuck::{Pod, Zeroable};
use rayon::prelude::*;

use super::context::GpuContext;
use super::layout::{
    DesignF32, DesignF64, DesignParams, StateF32, StateF64, StateHost, STATUS_DIVERGED, STATUS_DONE,
};
use super::{LINK_BUCKETS, MAX_LINKS};
use crate::backends::{BackendError, BackendKind, Evaluator, Precision, Progress};
use crate::integration::{Outcome, Schedule, Status};
use crate::metrics::Metrics;
use crate::scenario::Scenario;

/// Invocations per workgroup, as in `@workgroup_size(64)`.
const WORKGROUP: u32 = 64;

/// The slice's uniform block: `Slice` in `shaders/simulate.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct SliceGpu {
    count: u32,
    steps: u32,
    _pad: [u32; 2],
}

/// Steps per dispatch on llvmpipe, by link bucket. llvmpipe silently stops
/// executing a shader's loops after about 65 535 iterations per invocation
/// (gallivm's loop limiter), which here means after 118, 52, 17 and 4 RK4
/// steps at N = 2, 4, 8, 16 (measured with `cargo run --example
/// llvmpipe_loop_limit`); these slices stay at 40% of that.
pub const LLVMPIPE_SLICE_STEPS: [(usize, u32); 4] = [(2, 48), (4, 20), (8, 6), (16, 1)];

/// The GPU backend.
pub struct GpuEvaluator {
    ctx: GpuContext,
    precision: Precision,
    /// RK4 steps per dispatch (default 1000; on llvmpipe see
    /// [`LLVMPIPE_SLICE_STEPS`]).
    pub slice_steps: u32,
    /// Dispatches encoded per submission (default 8, 64 on llvmpipe);
    /// progress is reported per submission.
    pub dispatches_per_submit: usize,
    /// Whether the adapter is Mesa's llvmpipe (lavapipe), whose loop limit
    /// caps the slices (set false only to measure that limit).
    pub llvmpipe: bool,
    /// Most designs per chunk (default 2^18, further bounded by the device).
    pub max_chunk: usize,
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
            slice_steps: 1000,
            dispatches_per_submit: if llvmpipe { 64 } else { 8 },
            max_chunk: 1 << 18,
            llvmpipe,
        })
    }

    /// Steps per dispatch for designs of link bucket `bucket`.
    pub fn slice_steps_for(&self, bucket: usize) -> u32 {
        let cap = LLVMPIPE_SLICE_STEPS
            .iter()
            .find(|(b, _)| *b >= bucket)
            .map_or(1, |(_, s)| *s);
        if self.llvmpipe {
            self.slice_steps.min(cap)
        } else {
            self.slice_steps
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

    /// Runs one chunk of designs of one link bucket to the end.
    fn run_chunk<D, S>(
        &mut self,
        bucket: usize,
        params: &[DesignParams],
        progress: &mut dyn FnMut(usize, usize),
    ) -> Result<Vec<StateHost>, BackendError>
    where
        D: Pod + for<'a> From<&'a DesignParams>,
        S: Pod,
        StateHost: for<'a> From<&'a S>,
    {
        use wgpu::util::DeviceExt;
        let precision = self.precision;
        let slice_steps = self.slice_steps_for(bucket).max(1);
        self.ctx.pipeline(precision, bucket)?;
        let ctx = &self.ctx;
        let pipeline = ctx.pipeline_ref(precision, bucket);
        let designs: Vec<D> = params.iter().map(D::from).collect();
        let states = vec![S::zeroed(); params.len()];
        let state_bytes = std::mem::size_of_val(states.as_slice()) as u64;
        let longest = params
            .iter()
            .map(|p| p.n_steps as u64 + 1)
            .max()
            .unwrap_or(1);
        let slices = longest.div_ceil(slice_steps as u64) as usize;
        let per_submit = self.dispatches_per_submit.max(1);
        let submits = slices.div_ceil(per_submit);
        let fail = |e: String| BackendError::DeviceLost(e);
        // The design buffer is only bound; holding it keeps it alive until readback.
        let (_design_buf, state_buf, slice_buf, staging, bind_group) = ctx
            .scoped(|| {
                let design_buf = ctx
                    .device
                    .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                        label: Some("designs"),
                        contents: bytemuck::cast_slice(&designs),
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
                // Readback goes through a staging buffer the CPU may map.
                let staging = ctx.device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("staging"),
                    size: state_bytes,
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
                    ],
                });
                (design_buf, state_buf, slice_buf, staging, bind_group)
            })
            .map_err(fail)?;
        let groups = (params.len() as u32).div_ceil(WORKGROUP);
        let uniform = SliceGpu {
            count: params.len() as u32,
            steps: slice_steps,
            _pad: [0; 2],
        };
        ctx.queue
            .write_buffer(&slice_buf, 0, bytemuck::bytes_of(&uniform));
        for submit in 0..submits {
            let first = submit * per_submit;
            let count = per_submit.min(slices - first);
            ctx.scoped(|| {
                let mut encoder = ctx.device.create_command_encoder(&Default::default());
                {
                    // Each dispatch advances every design by one slice; the
                    // kernel keeps its place in the state buffer.
                    let mut pass = encoder.begin_compute_pass(&Default::default());
                    pass.set_pipeline(pipeline);
                    pass.set_bind_group(0, &bind_group, &[]);
                    for _ in 0..count {
                        pass.dispatch_workgroups(groups, 1, 1);
                    }
                }
                if submit + 1 == submits {
                    encoder.copy_buffer_to_buffer(&state_buf, 0, &staging, 0, state_bytes);
                }
                ctx.queue.submit([encoder.finish()]);
            })
            .map_err(fail)?;
            // Wait for the submission, so progress is real and no queue grows unbounded.
            ctx.device
                .poll(wgpu::PollType::wait_indefinitely())
                .map_err(|e| fail(e.to_string()))?;
            if let Some(lost) = ctx.lost() {
                return Err(fail(lost));
            }
            progress(first + count, slices);
        }
        // Map the staging buffer, wait for the map, read, unmap.
        let (tx, rx) = std::sync::mpsc::channel();
        staging.map_async(wgpu::MapMode::Read, .., move |r| {
            let _ = tx.send(r);
        });
        ctx.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| fail(e.to_string()))?;
        rx.recv()
            .map_err(|e| fail(e.to_string()))?
            .map_err(|e| fail(e.to_string()))?;
        let out = {
            let view = staging
                .get_mapped_range(..)
                .map_err(|e| fail(e.to_string()))?;
            let states: &[S] = bytemuck::cast_slice(&view);
            states.iter().map(StateHost::from).collect()
        };
        staging.unmap();
        Ok(out)
    }
}

/// The final metrics from a state read back, by the reference's formulas.
/// A design the kernel flagged as faulted, or one still running after every
/// slice, means the driver cut the kernel short (as llvmpipe's loop limiter
/// does): an error, never a result.
fn outcome(
    state: &StateHost,
    scenario: &Scenario,
    schedule: &Schedule,
) -> Result<Outcome, BackendError> {
    match state.status {
        STATUS_DONE => Ok(Outcome {
            status: Status::Ok,
            metrics: state.acc.finish(&scenario.model.robot, scenario.model.ground.g, schedule.sampled_time),
            stats: crate::integration::Stats { integrator: crate::integration::Integrator::Rk4, steps: 0, rejected_steps: 0, rhs_evaluations: 0, rk4: Some(*schedule) },
        }),
        STATUS_DIVERGED => Ok(Outcome { status: Status::Diverged { at: state.diverged_at }, metrics: Metrics::nan(), stats: crate::integration::Stats { integrator: crate::integration::Integrator::Rk4, steps: 0, rejected_steps: 0, rhs_evaluations: 0, rk4: Some(*schedule) } }),
        _ => Err(BackendError::DeviceLost(format!(
            "the kernel could not finish a design (at step {} of {}): the driver cut the shader short \
             (try a smaller slice with fewer steps per dispatch)",
            state.step, schedule.n_steps
        ))),
    }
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
        let schedules: Vec<Schedule> = batch
            .par_iter()
            .map(|s| Schedule::new(&s.model, &s.sim))
            .collect();
        if let Some((i, _)) = schedules
            .iter()
            .enumerate()
            .find(|(_, s)| s.n_steps >= u32::MAX as u64)
        {
            return Err(BackendError::Shader(format!(
                "design {i} needs more than 2^32 steps"
            )));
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
                    .map(|&i| DesignParams::new(&batch[i], &schedules[i]))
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
            .zip(&schedules)
            .map(|((state, s), schedule)| {
                outcome(
                    state.as_ref().expect("every design is in one bucket"),
                    s,
                    schedule,
                )
            })
            .collect()
    }
}
