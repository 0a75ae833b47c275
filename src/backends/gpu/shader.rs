//! Assembles the WGSL of each kernel variant and validates it with naga.
//!
//! A variant is a precision prelude (`shaders/real_f32.wgsl` or
//! `real_f64.wgsl`), the generated `MAX_LINKS` constant and the kernel body
//! `shaders/simulate.wgsl`.

use super::super::Precision;

pub const SIMULATE: &str = include_str!("../../../shaders/simulate.wgsl");
pub const REAL_F32: &str = include_str!("../../../shaders/real_f32.wgsl");
pub const REAL_F64: &str = include_str!("../../../shaders/real_f64.wgsl");

/// The precision prelude alone (for kernels that test the math functions).
pub fn prelude(precision: Precision) -> &'static str {
    match precision {
        Precision::F32 => REAL_F32,
        Precision::F64 => REAL_F64,
    }
}

/// The simulation kernel for `precision` serving up to `max_links` links.
pub fn simulate_source(precision: Precision, max_links: usize) -> String {
    format!(
        "{}\nconst MAX_LINKS: u32 = {max_links}u;\n\n{}",
        prelude(precision),
        SIMULATE
    )
}

/// Parses and validates WGSL as wgpu would, with f64 allowed.
pub fn validate(source: &str) -> Result<(naga::Module, naga::valid::ModuleInfo), String> {
    let module = naga::front::wgsl::parse_str(source).map_err(|e| e.emit_to_string(source))?;
    let info = naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::all(),
    )
    .validate(&module)
    .map_err(|e| e.emit_to_string(source))?;
    Ok((module, info))
}
