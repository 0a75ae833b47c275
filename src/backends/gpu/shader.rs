//! Assembles the WGSL of each kernel variant and validates it with naga.
//!
//! A variant is a precision prelude (`shaders/real_f32.wgsl` or
//! `real_f64.wgsl`), the generated constants shared with the CPU twin
//! (`MAX_LINKS`, the tableau, the controller's numbers) and the kernel body
//! `shaders/simulate.wgsl`.

use super::super::Precision;

pub const SIMULATE: &str = include_str!("../../../shaders/simulate.wgsl");
pub const REAL_F32: &str = include_str!("../../../shaders/real_f32.wgsl");
pub const REAL_F64: &str = include_str!("../../../shaders/real_f64.wgsl");

/// The precision prelude alone (for kernels that test the math functions);
/// the f64 one with its constants written from src/real/math.rs.
pub fn prelude(precision: Precision) -> String {
    match precision {
        Precision::F32 => REAL_F32.to_string(),
        Precision::F64 => format!("{}{REAL_F64}", crate::real::math::wgsl_constants()),
    }
}

/// The constants the kernel shares with the CPU twin, written from the Rust
/// ones (src/integration/stiff.rs), so the two cannot drift apart.
pub fn shared_constants(precision: Precision, max_links: usize) -> String {
    use crate::integration::outcome::code;
    use crate::integration::stiff::*;
    let tab = Tableau::kvaerno3();
    let dense = Dense::of(&tab);
    let real = |x: f64| format!("{x:e}");
    let row = |r: &[f64; 4]| {
        format!(
            "array<Real, 4>({})",
            r.iter().map(|&x| real(x)).collect::<Vec<_>>().join(", ")
        )
    };
    let max_harmonics = crate::model::fourier::MAX_HARMONICS;
    let angle_step = match precision {
        Precision::F64 => crate::model::dynamics::ANGLE_STEP,
        Precision::F32 => ANGLE_STEP_F32,
    };
    let (sin_step, cos_step) = crate::model::dynamics::step_sin_cos(angle_step);
    let (pressure_step, tiny) = match precision {
        Precision::F64 => (crate::model::dynamics::PRESSURE_STEP, f64::MIN_POSITIVE),
        Precision::F32 => (PRESSURE_STEP_F32, f32::MIN_POSITIVE as f64),
    };
    use crate::model::pneumatic as air;
    format!(
        "const MAX_LINKS: u32 = {max_links}u;\n\
         const MAX_HARMONICS: u32 = {max_harmonics}u;\n\
         const STATUS_RUNNING: u32 = {running}u;\n\
         const STATUS_DONE: u32 = {done}u;\n\
         const STATUS_DIVERGED: u32 = {diverged}u;\n\
         const STATUS_STEP_LIMIT: u32 = {limit}u;\n\
         const STATUS_UNDERFLOW: u32 = {underflow_code}u;\n\
         const STATUS_FAULT: u32 = {fault}u;\n\
         const GAMMA: Real = {gamma};\n\
         const DENSE_C2: Real = {dense_c2};\n\
         const DENSE_INV_C2M1: Real = {dense_inv_c2m1};\n\
         const DENSE_INV_C2: Real = {dense_inv_c2};\n\
         const LAND_EVERY_SAMPLE: bool = {land_every};\n\
         var<private> tab_c: array<Real, 4> = {c};\n\
         var<private> tab_a: array<array<Real, 4>, 4> = array<array<Real, 4>, 4>({a});\n\
         const NEWTON_ITERATIONS: u32 = {iters}u;\n\
         const NEWTON_TOL: Real = {ntol};\n\
         const NEWTON_RATE: Real = {nrate};\n\
         const NEWTON_SHRINK: Real = {nshrink};\n\
         const SAFETY: Real = {safety};\n\
         const SHRINK: Real = {shrink};\n\
         const GROW: Real = {grow};\n\
         const UNDERFLOW: Real = {underflow};\n\
         const ANGLE_STEP: Real = {angle};\n\
         const SIN_STEP: Real = {sin_step};\n\
         const COS_STEP: Real = {cos_step};\n\
         const PRESSURE_STEP: Real = {pressure_step};\n\
         const REAL_TINY: Real = {tiny};\n\
         const P_A: Real = {p_a};\n\
         const R_T0: Real = {r_t0};\n\
         const RHO0: Real = {rho0};\n\
         const LAMINAR_RATIO: Real = {laminar};\n\
         const LAMINAR_TAIL: Real = {tail};\n\
         const PI: Real = {pi};\n\
         const TAU: Real = {tau};\n",
        running = code::RUNNING,
        done = code::DONE,
        diverged = code::DIVERGED,
        limit = code::STEP_LIMIT,
        underflow_code = code::UNDERFLOW,
        fault = code::FAULT,
        gamma = real(tab.gamma),
        dense_c2 = real(dense.c2),
        dense_inv_c2m1 = real(dense.inv_c2m1),
        dense_inv_c2 = real(dense.inv_c2),
        // The f32 kernel's steps land on every point of the sample grid, as
        // all steps did before the dense output: at f32's tolerance floor
        // (1e-5) free steps grow until the dense output's error is beyond
        // f32's check tolerances (work 7.5e-3, a pneumatic design's slip_rms
        // 0.13 against the reference); a sample on a step's end is that
        // step's state exactly. The CPU has no f32 path to twin.
        land_every = precision == Precision::F32,
        c = row(&tab.c),
        a = tab.a.iter().map(row).collect::<Vec<_>>().join(", "),
        iters = NEWTON_ITERATIONS,
        ntol = real(NEWTON_TOL),
        nrate = real(NEWTON_RATE),
        nshrink = real(NEWTON_SHRINK),
        safety = real(SAFETY),
        shrink = real(SHRINK),
        grow = real(GROW),
        underflow = real(UNDERFLOW),
        angle = real(angle_step),
        sin_step = real(sin_step),
        cos_step = real(cos_step),
        pressure_step = real(pressure_step),
        tiny = real(tiny),
        p_a = real(air::P_A),
        r_t0 = real(air::R_AIR * air::T0),
        rho0 = real(air::RHO0),
        laminar = real(air::LAMINAR_RATIO),
        tail = real(1.0 - air::LAMINAR_RATIO),
        pi = real(std::f64::consts::PI),
        tau = real(std::f64::consts::TAU),
    )
}

/// The simulation kernel for `precision` serving up to `max_links` links.
pub fn simulate_source(precision: Precision, max_links: usize) -> String {
    format!(
        "{}\n{}\n{}",
        prelude(precision),
        shared_constants(precision, max_links),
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
