//! Runs one entry point of a WGSL source on the device, for the tests that
//! check kernel functions against their CPU twins.

use pamsnake::backends::gpu::{shader, GpuContext};
use wgpu::util::DeviceExt;

/// Validates `source`, runs its `entry` over `workgroups` workgroups with
/// each `(group, binding, bytes)` of `inputs` as a read-only storage buffer
/// and a storage buffer of `out_bytes` bytes at `out = (group, binding)`,
/// and returns that buffer's contents.
pub fn run(
    ctx: &GpuContext,
    source: &str,
    entry: &str,
    inputs: &[(u32, u32, &[u8])],
    out: (u32, u32),
    out_bytes: u64,
    workgroups: u32,
) -> Vec<u8> {
    shader::validate(source).unwrap();
    let dev = &ctx.device;
    let module = dev.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: None,
        source: wgpu::ShaderSource::Wgsl(source.into()),
    });
    let pipeline = dev.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: None,
        layout: None,
        module: &module,
        entry_point: Some(entry),
        compilation_options: Default::default(),
        cache: None,
    });
    let buffers: Vec<(u32, u32, wgpu::Buffer)> = inputs
        .iter()
        .map(|&(group, binding, bytes)| {
            let buffer = dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: None,
                contents: bytes,
                usage: wgpu::BufferUsages::STORAGE,
            });
            (group, binding, buffer)
        })
        .collect();
    let output = dev.create_buffer(&wgpu::BufferDescriptor {
        label: None,
        size: out_bytes,
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
        mapped_at_creation: false,
    });
    let staging = dev.create_buffer(&wgpu::BufferDescriptor {
        label: None,
        size: out_bytes,
        usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
        mapped_at_creation: false,
    });
    let groups = buffers.iter().map(|b| b.0).chain([out.0]).max().unwrap() + 1;
    let bind_groups: Vec<wgpu::BindGroup> = (0..groups)
        .map(|group| {
            let entries: Vec<wgpu::BindGroupEntry> = buffers
                .iter()
                .map(|(g, b, buffer)| (*g, *b, buffer))
                .chain([(out.0, out.1, &output)])
                .filter(|&(g, _, _)| g == group)
                .map(|(_, binding, buffer)| wgpu::BindGroupEntry {
                    binding,
                    resource: buffer.as_entire_binding(),
                })
                .collect();
            dev.create_bind_group(&wgpu::BindGroupDescriptor {
                label: None,
                layout: &pipeline.get_bind_group_layout(group),
                entries: &entries,
            })
        })
        .collect();
    let mut enc = dev.create_command_encoder(&Default::default());
    {
        let mut pass = enc.begin_compute_pass(&Default::default());
        pass.set_pipeline(&pipeline);
        for (group, bind) in bind_groups.iter().enumerate() {
            pass.set_bind_group(group as u32, bind, &[]);
        }
        pass.dispatch_workgroups(workgroups, 1, 1);
    }
    enc.copy_buffer_to_buffer(&output, 0, &staging, 0, out_bytes);
    ctx.queue.submit([enc.finish()]);
    staging.map_async(wgpu::MapMode::Read, .., |r| r.unwrap());
    dev.poll(wgpu::PollType::wait_indefinitely()).unwrap();
    staging.get_mapped_range(..).unwrap().to_vec()
}
