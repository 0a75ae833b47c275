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
        contraction_limit,
        mu_n,
        mu_f,
        mu_b,
        eps,
        g,
        amplitude,
        omega,
        phase,
        kp,
        kd,
        rtol,
        atol,
        sample_s,
        gait_omega0,
        gait_span,
        k_e,
        area,
        muscle_a,
        muscle_b,
        eps_star,
        volume_scale,
        cos2,
        supply,
        conductance,
        critical_ratio,
        dead_volume,
        polytropic,
        duty,
        switch_phase,
        joint_damping,
        links,
        first,
        last,
        max_steps,
        gait_harmonics,
        gait_offset,
        gait_repeat,
        pneumatic
    );
}

#[test]
fn state_layout_matches_the_shader() {
    check_layout!(
        "State",
        StateF32,
        StateF64,
        y,
        t,
        h,
        at,
        acc_samples,
        acc_vt,
        acc_vn2,
        acc_power,
        acc_saturated,
        last_vt,
        last_vn2,
        last_power,
        last_saturated,
        acc_air,
        last_air,
        last_t,
        max_vt,
        max_tension,
        max_contraction,
        max_joint,
        max_pressure,
        first_x,
        first_y,
        last_x,
        last_y,
        k,
        steps,
        rejected,
        rhs,
        grew,
        status
    );
}

/// The design crosses to the shader field by field from the model's own
/// numbers: a swapped pair of fields would show here.
#[test]
fn design_fields_carry_the_models_numbers() {
    use pamsnake::backends::gpu::layout::DesignParams;
    use pamsnake::scenario::Scenario;
    let mut s = Scenario::default();
    s.model.robot.h1 = 0.101;
    s.model.robot.h2 = 0.0402;
    s.model.ground.mu_f = 0.061;
    s.model.ground.mu_b = 0.173;
    s.model.control.kp = 31.0;
    s.model.control.kd = 1.7;
    let d = DesignF64::from(&DesignParams::new(&s, 0.0));
    assert_eq!((d.h1, d.h2, d.mu_f, d.mu_b), (0.101, 0.0402, 0.061, 0.173));
    assert_eq!((d.kp, d.kd), (31.0, 1.7));
    assert_eq!(d.inertia, s.model.robot.inertia());
    assert_eq!((d.links, d.first, d.last), (2, 2000, 10000));
}

/// A pneumatic design crosses with its muscle, valve and schedule, and
/// starts with every muscle at the atmosphere's pressure.
#[test]
fn pneumatic_design_fields_carry_the_models_numbers() {
    use pamsnake::backends::gpu::layout::{DesignParams, GpuState};
    use pamsnake::model::pneumatic::{MuscleParams, P_A};
    use pamsnake::model::Actuator;
    use pamsnake::scenario::Scenario;
    let mut s = Scenario::default();
    s.model.robot.links = 3;
    s.model.actuator = Actuator::Pneumatic;
    s.model.pneumatic.r0 = 0.006;
    s.model.pneumatic.supply = 250e3;
    s.model.pneumatic.conductance = 2e-9;
    s.model.pneumatic.duty = 0.4;
    s.model.pneumatic.joint_damping = 0.03;
    let params = DesignParams::new(&s, 0.0);
    let d = DesignF64::from(&params);
    let m = MuscleParams::of(&s.model.pneumatic.muscle(s.model.robot.lm0));
    assert_eq!(d.pneumatic, 1);
    assert_eq!((d.area, d.muscle_a, d.muscle_b), (m.area, m.a, m.b));
    assert_eq!(
        (d.k_e, d.eps_star, d.volume_scale, d.cos2),
        (m.k_e, m.eps_star, m.volume_scale, m.cos2)
    );
    assert_eq!((d.supply, d.conductance), (P_A + 250e3, 2e-9));
    assert_eq!((d.duty, d.joint_damping), (0.4, 0.03));
    assert_eq!(
        d.switch_phase,
        s.model.gait.omega * s.model.pneumatic.switch_s
    );
    let start = StateF64::initial(&params);
    let n = 3 + 2;
    assert_eq!(&start.y[..2 * n], &[0.0; 10]);
    assert_eq!(&start.y[2 * n..2 * n + 4], &[P_A; 4]);
    assert_eq!(start.y[2 * n + 4], 0.0);
    s.model.actuator = Actuator::Pd;
    assert_eq!(DesignF64::from(&DesignParams::new(&s, 0.0)).pneumatic, 0);
}
