//! The host structs in src/backends/gpu/layout.rs have the byte layout naga
//! computes for the shader's `Design` and `State`, field by field, for both
//! precisions. Runs everywhere (no GPU needed).

use pamsnake::backends::gpu::layout::{DesignF32, DesignF64, StateF32, StateF64};
use pamsnake::backends::gpu::{shader, LINK_BUCKETS};
use pamsnake::backends::Precision;

/// (name, offset) of each member of struct `name`, and its size.
fn wgsl_layout(precision: Precision, name: &str) -> (Vec<(String, u32)>, u32) {
    let src = shader::simulate_source(precision, LINK_BUCKETS[0]);
    let (module, _) = shader::validate(&src).unwrap();
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(module.to_ctx()).unwrap();
    let (handle, ty) = module
        .types
        .iter()
        .find(|(_, t)| t.name.as_deref() == Some(name))
        .expect("struct in shader");
    let naga::TypeInner::Struct { members, .. } = &ty.inner else {
        panic!("{name} is not a struct")
    };
    let fields = members
        .iter()
        .map(|m| (m.name.clone().unwrap(), m.offset))
        .collect();
    (fields, layouter[handle].size)
}

/// Checks that `$f32` and `$f64` have the field offsets and size naga
/// computes for the shader struct `$wgsl`, fields listed once.
macro_rules! check_layout {
    ($wgsl:literal, $f32:ty, $f64:ty, $($f:ident),*) => {
        for (p, host, size) in [
            (Precision::F32, vec![$((stringify!($f).to_string(), std::mem::offset_of!($f32, $f) as u32)),*], std::mem::size_of::<$f32>()),
            (Precision::F64, vec![$((stringify!($f).to_string(), std::mem::offset_of!($f64, $f) as u32)),*], std::mem::size_of::<$f64>()),
        ] {
            let (wgsl, wsize) = wgsl_layout(p, $wgsl);
            assert_eq!(host, wgsl, "{} {}", p.name(), $wgsl);
            assert_eq!(size as u32, wsize, "{} {} size", p.name(), $wgsl);
        }
    };
}

#[test]
fn design_layout_matches_the_shader() {
    check_layout!(
        "Design",
        DesignF32,
        DesignF64,
        h1,
        h2,
        w,
        lm0,
        ls0,
        k,
        m,
        inertia,
        kappa,
        mu_n,
        mu_f,
        mu_b,
        eps,
        g,
        alpha,
        omega,
        beta,
        kp,
        kd,
        dt,
        links,
        n_steps,
        first_sample,
        _pad
    );
}

#[test]
fn state_layout_matches_the_shader() {
    check_layout!(
        "State",
        StateF32,
        StateF64,
        y,
        sum_vt,
        sum_vn2,
        work,
        max_vt,
        max_tension,
        max_contraction,
        first_x,
        first_y,
        last_x,
        last_y,
        diverged_at,
        step,
        samples,
        saturated,
        status
    );
}
