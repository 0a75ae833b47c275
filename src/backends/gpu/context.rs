//! One wgpu device with its compute pipelines, built once and reused across
//! dispatches; adapter discovery for `pamsnake devices`.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use super::super::{BackendError, Precision};
use super::shader;

/// What `pamsnake devices` shows of an adapter.
#[derive(Clone, Debug, serde::Serialize)]
pub struct AdapterSummary {
    pub name: String,
    pub backend: String,
    pub device_type: String,
    pub driver: String,
    pub shader_f64: bool,
    pub max_storage_buffer_binding_size: u64,
    pub max_buffer_size: u64,
    pub max_compute_workgroups_per_dimension: u32,
    pub max_compute_invocations_per_workgroup: u32,
}

fn instance() -> wgpu::Instance {
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
    // Compute with f64 needs Vulkan, Metal or DX12; GL adds nothing here.
    desc.backends = wgpu::Backends::from_env()
        .unwrap_or(wgpu::Backends::VULKAN | wgpu::Backends::METAL | wgpu::Backends::DX12);
    wgpu::Instance::new(desc)
}

fn summary(adapter: &wgpu::Adapter) -> AdapterSummary {
    let info = adapter.get_info();
    let limits = adapter.limits();
    AdapterSummary {
        name: info.name.clone(),
        backend: format!("{:?}", info.backend),
        device_type: format!("{:?}", info.device_type),
        driver: format!("{} {}", info.driver, info.driver_info)
            .trim()
            .to_string(),
        shader_f64: adapter.features().contains(wgpu::Features::SHADER_F64),
        max_storage_buffer_binding_size: limits.max_storage_buffer_binding_size,
        max_buffer_size: limits.max_buffer_size,
        max_compute_workgroups_per_dimension: limits.max_compute_workgroups_per_dimension,
        max_compute_invocations_per_workgroup: limits.max_compute_invocations_per_workgroup,
    }
}

/// Every adapter wgpu can see.
pub fn adapters() -> Vec<AdapterSummary> {
    pollster::block_on(instance().enumerate_adapters(wgpu::Backends::all()))
        .iter()
        .map(summary)
        .collect()
}

/// Preference order: discrete, integrated, virtual, other, software.
fn rank(t: wgpu::DeviceType) -> u8 {
    match t {
        wgpu::DeviceType::DiscreteGpu => 0,
        wgpu::DeviceType::IntegratedGpu => 1,
        wgpu::DeviceType::VirtualGpu => 2,
        wgpu::DeviceType::Other => 3,
        wgpu::DeviceType::Cpu => 4,
    }
}

/// A device, its queue and the pipelines built on it so far.
pub struct GpuContext {
    pub info: wgpu::AdapterInfo,
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub limits: wgpu::Limits,
    pub shader_f64: bool,
    layout: wgpu::BindGroupLayout,
    pipeline_layout: wgpu::PipelineLayout,
    pipelines: HashMap<(Precision, usize), wgpu::ComputePipeline>,
    lost: Arc<Mutex<Option<String>>>,
}

impl GpuContext {
    /// Opens the best adapter for `precision` (`PAMSNAKE_ADAPTER=substring`
    /// picks one by name). With `hardware_only`, software adapters
    /// (lavapipe) are not considered.
    pub fn new(precision: Precision, hardware_only: bool) -> Result<Self, BackendError> {
        let mut candidates =
            pollster::block_on(instance().enumerate_adapters(wgpu::Backends::all()));
        let seen: Vec<String> = candidates
            .iter()
            .map(|a| format!("{} ({:?})", a.get_info().name, a.get_info().device_type))
            .collect();
        let none = |why: &str| {
            BackendError::NoAdapter(if seen.is_empty() {
                "wgpu saw none; install a Vulkan driver (`apt-get install mesa-vulkan-drivers libvulkan1` \
                 gives the software one) or use --backend cpu"
                    .to_string()
            } else {
                format!("{why}; wgpu saw {}", seen.join(", "))
            })
        };
        if let Ok(want) = std::env::var("PAMSNAKE_ADAPTER") {
            let want = want.to_lowercase();
            candidates.retain(|a| a.get_info().name.to_lowercase().contains(&want));
        }
        if hardware_only {
            candidates.retain(|a| a.get_info().device_type != wgpu::DeviceType::Cpu);
        }
        candidates.sort_by_key(|a| rank(a.get_info().device_type));
        let why = if hardware_only {
            "none is a hardware GPU (software adapters need --backend gpu)"
        } else {
            "none matches PAMSNAKE_ADAPTER"
        };
        let first = candidates.first().ok_or_else(|| none(why))?.get_info().name;
        let has_f64 = |a: &wgpu::Adapter| a.features().contains(wgpu::Features::SHADER_F64);
        let adapter = match precision {
            Precision::F32 => candidates.into_iter().next(),
            Precision::F64 => candidates.into_iter().find(has_f64),
        }
        .ok_or(BackendError::NoF64 { adapter: first })?;
        let shader_f64 = has_f64(&adapter);
        let features = if shader_f64 {
            wgpu::Features::SHADER_F64
        } else {
            wgpu::Features::empty()
        };
        let limits = adapter.limits();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("pamsnake"),
            required_features: features,
            required_limits: limits.clone(),
            experimental_features: wgpu::ExperimentalFeatures::disabled(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: wgpu::Trace::Off,
        }))
        .map_err(|e| BackendError::RequestDevice(e.to_string()))?;
        let lost = Arc::new(Mutex::new(None));
        let flag = lost.clone();
        device.set_device_lost_callback(move |reason, message| {
            if let Ok(mut l) = flag.lock() {
                *l = Some(format!("{reason:?}: {message}"));
            }
        });
        let storage = |binding, read_only| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Storage { read_only },
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        };
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("simulate"),
            entries: &[
                storage(0, true),
                storage(1, false),
                storage(3, false),
                storage(4, true),
                wgpu::BindGroupLayoutEntry {
                    binding: 2,
                    visibility: wgpu::ShaderStages::COMPUTE,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    count: None,
                },
            ],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("simulate"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        Ok(Self {
            info: adapter.get_info(),
            device,
            queue,
            limits,
            shader_f64,
            layout,
            pipeline_layout,
            pipelines: HashMap::new(),
            lost,
        })
    }

    pub fn bind_group_layout(&self) -> &wgpu::BindGroupLayout {
        &self.layout
    }

    /// The error that ended the device, if it is lost.
    pub fn lost(&self) -> Option<String> {
        self.lost.lock().ok().and_then(|l| l.clone())
    }

    /// Runs `f` inside error scopes, so that a validation, out-of-memory or
    /// internal error becomes an `Err` instead of wgpu's default panic.
    pub fn scoped<T>(&self, f: impl FnOnce() -> T) -> Result<T, String> {
        let oom = self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let internal = self.device.push_error_scope(wgpu::ErrorFilter::Internal);
        let validation = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let out = f();
        let errors = [validation.pop(), internal.pop(), oom.pop()].map(pollster::block_on);
        match errors.into_iter().flatten().next() {
            Some(e) => Err(e.to_string()),
            None => Ok(out),
        }
    }

    /// A pipeline already built by [`GpuContext::pipeline`].
    pub fn pipeline_ref(&self, precision: Precision, bucket: usize) -> &wgpu::ComputePipeline {
        &self.pipelines[&(precision, bucket)]
    }

    /// The simulation pipeline for `precision` and link capacity `bucket`,
    /// compiled on first use.
    pub fn pipeline(
        &mut self,
        precision: Precision,
        bucket: usize,
    ) -> Result<&wgpu::ComputePipeline, BackendError> {
        if precision == Precision::F64 && !self.shader_f64 {
            return Err(BackendError::NoF64 {
                adapter: self.info.name.clone(),
            });
        }
        if !self.pipelines.contains_key(&(precision, bucket)) {
            let source = shader::simulate_source(precision, bucket);
            shader::validate(&source).map_err(BackendError::Shader)?;
            let pipeline = self
                .scoped(|| {
                    let module = self
                        .device
                        .create_shader_module(wgpu::ShaderModuleDescriptor {
                            label: Some("simulate"),
                            source: wgpu::ShaderSource::Wgsl(source.into()),
                        });
                    self.device
                        .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                            label: Some("simulate"),
                            layout: Some(&self.pipeline_layout),
                            module: &module,
                            entry_point: Some("main"),
                            compilation_options: Default::default(),
                            cache: None,
                        })
                })
                .map_err(BackendError::Shader)?;
            self.pipelines.insert((precision, bucket), pipeline);
        }
        Ok(&self.pipelines[&(precision, bucket)])
    }
}
