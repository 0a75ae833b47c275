//! `pamsnake devices`: the adapters wgpu sees, with what matters here.

use crate::backends::gpu::adapters;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Print a JSON list instead of a table.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let list = adapters();
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&list)?);
        return Ok(());
    }
    if list.is_empty() {
        outln!("no GPU adapters found: install a Vulkan driver (for a software one, `apt-get install mesa-vulkan-drivers libvulkan1`); the cpu backend always works");
        return Ok(());
    }
    for (i, a) in list.iter().enumerate() {
        outln!("[{i}] {} ({}, {})", a.name, a.backend, a.device_type);
        outln!("    driver: {}", a.driver);
        outln!(
            "    SHADER_F64: {}",
            if a.shader_f64 {
                "yes (f64 kernel available)"
            } else {
                "no (f32 only)"
            }
        );
        outln!(
            "    limits: storage binding {} MiB, buffer {} MiB, {} workgroups/dim, {} invocations/workgroup",
            a.max_storage_buffer_binding_size >> 20,
            a.max_buffer_size >> 20,
            a.max_compute_workgroups_per_dimension,
            a.max_compute_invocations_per_workgroup
        );
    }
    Ok(())
}
