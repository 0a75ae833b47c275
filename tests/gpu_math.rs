//! The f64 kernel's own sin, cos and tanh (shaders/real_f64.wgsl) against
//! Rust's f64 functions, run on the device; and the f32 prelude's, which are
//! the hardware's. Also shows why they exist: WGSL's f64 builtins are
//! garbage on Vulkan (gfx-rs/wgpu#6087).

mod common;
mod kernel;

use pamsnake::backends::gpu::{shader, GpuContext};
use pamsnake::backends::Precision;

/// Runs `out[i] = (r_sin(x), r_cos(x), r_tanh(x))` for every input on the device.
fn run(ctx: &GpuContext, precision: Precision, xs: &[f64]) -> Vec<[f64; 3]> {
    let src = format!(
        "{}\n@group(0) @binding(0) var<storage, read> xs: array<Real>;\n\
         @group(0) @binding(1) var<storage, read_write> out: array<Real>;\n\
         @compute @workgroup_size(64) fn main(@builtin(global_invocation_id) g: vec3<u32>) {{\n\
           if (g.x >= arrayLength(&xs)) {{ return; }}\n\
           let x = xs[g.x];\n\
           out[3u * g.x] = r_sin(x); out[3u * g.x + 1u] = r_cos(x); out[3u * g.x + 2u] = r_tanh(x);\n\
         }}\n",
        shader::prelude(precision)
    );
    let input: Vec<u8> = match precision {
        Precision::F32 => {
            bytemuck::cast_slice(&xs.iter().map(|&x| x as f32).collect::<Vec<_>>()).to_vec()
        }
        Precision::F64 => bytemuck::cast_slice(xs).to_vec(),
    };
    let width = if precision == Precision::F32 { 4 } else { 8 };
    let bytes = kernel::run(
        ctx,
        &src,
        "main",
        &[(0, 0, &input)],
        (0, 1),
        (3 * xs.len() * width) as u64,
        (xs.len() as u32).div_ceil(64),
    );
    let vals: Vec<f64> = match precision {
        Precision::F32 => bytemuck::cast_slice::<u8, f32>(&bytes)
            .iter()
            .map(|&v| v as f64)
            .collect(),
        Precision::F64 => bytemuck::cast_slice::<u8, f64>(&bytes).to_vec(),
    };
    vals.chunks(3).map(|c| [c[0], c[1], c[2]]).collect()
}

fn inputs() -> Vec<f64> {
    let mut xs: Vec<f64> = (-2000..=2000).map(|i| i as f64 * 0.01).collect(); // ±20 rad
    xs.extend((-300..=300).map(|i| i as f64 * 1.7)); // up to ±510 rad: long runs at high ω
    xs.extend([
        0.0, 1e-300, -1e-12, 1e-7, 3e-4, 0.3465, 0.3466, 19.0, 19.5, 40.0, -40.0, 700.0, -1e4,
    ]);
    xs.extend((0..200).map(|i| std::f64::consts::FRAC_PI_4 * (i as f64 - 100.0)));
    xs
}

#[test]
fn f64_transcendentals_match_rust() {
    let Some(gpu) = common::gpu_or_skip(Precision::F64, "f64_transcendentals_match_rust") else {
        return;
    };
    let xs = inputs();
    let out = run(gpu.context(), Precision::F64, &xs);
    let mut worst = [0.0f64; 3];
    let (mut identical, mut worst_ulps) = ([0usize; 3], [0u64; 3]);
    for (x, got) in xs.iter().zip(&out) {
        // The twin of src/real/math.rs: the same formulas as the CPU's own,
        // so at most the last bit differs (a device compiler may fuse a
        // multiply-add that the CPU rounds twice; lavapipe does in tanh).
        let (s, c) = pamsnake::real::math::sin_cos(*x);
        let ours = [s, c, pamsnake::real::math::tanh(*x)];
        for k in 0..3 {
            let apart = pamsnake::real::math::ulps(got[k], ours[k]);
            identical[k] += (apart == 0) as usize;
            worst_ulps[k] = worst_ulps[k].max(apart);
            assert!(
                apart <= 1,
                "k={k} x={x}: device {:e}, CPU {:e}",
                got[k],
                ours[k]
            );
        }
        let want = [x.sin(), x.cos(), x.tanh()];
        for k in 0..3 {
            // Absolute error for sin/cos (values ≤ 1; reduction of |x| ≤ 1e4
            // costs ~|x|·1e-21); relative error for tanh (it is odd and
            // tiny near 0, where friction uses it).
            let err = if k == 2 {
                (got[k] - want[k]).abs() / want[k].abs().max(1e-300)
            } else {
                (got[k] - want[k]).abs()
            };
            worst[k] = worst[k].max(err);
            assert!(
                err < 4e-16 * (1.0 + x.abs() * 1e-3),
                "k={k} x={x}: {} vs {}",
                got[k],
                want[k]
            );
        }
    }
    eprintln!(
        "worst errors: sin {:e}, cos {:e}, tanh (relative) {:e}; bit-identical to the CPU's \
         sin/cos/tanh in {identical:?} of {} (worst {worst_ulps:?} ulps)",
        worst[0],
        worst[1],
        worst[2],
        xs.len()
    );
}

#[test]
fn f32_transcendentals_are_the_hardwares() {
    let Some(gpu) = common::gpu_or_skip(Precision::F32, "f32_transcendentals_are_the_hardwares")
    else {
        return;
    };
    let xs: Vec<f64> = (-2000..=2000).map(|i| i as f64 * 0.01).collect();
    let out = run(gpu.context(), Precision::F32, &xs);
    for (x, got) in xs.iter().zip(&out) {
        let want = [x.sin(), x.cos(), x.tanh()];
        for k in 0..3 {
            assert!(
                (got[k] - want[k]).abs() < 2e-6,
                "k={k} x={x}: {} vs {}",
                got[k],
                want[k]
            );
        }
    }
}
