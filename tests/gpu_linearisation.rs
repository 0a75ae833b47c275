//! The f64 kernel's linearisation is its CPU twin's: at random states, the
//! derivative f, the mass matrix M, the damping K and the position
//! Jacobian P from `linearise` in shaders/simulate.wgsl against
//! `Dynamics::linearise`, and the net force Q − b that each Newton
//! iteration evaluates (`MODE_NET_FORCE`) against `Dynamics::net_force`.
//! The agreement tests cannot see a wrong Jacobian: simplified Newton
//! converges with an approximate one (it costs iterations, and moves the
//! converged stages only within Newton's own tolerance), so this compares
//! the matrices themselves. Both sum by the same recursions over the
//! links (M, K and P from suffix sums, Q through the link forces); that
//! those are the model's M, K and P is checked on the CPU against the
//! kinetic energy, Lagrange's equations and finite differences
//! (tests/dynamics.rs, tests/jacobian.rs).

mod common;
mod kernel;

use pamsnake::backends::gpu::layout::{DesignF64, DesignParams};
use pamsnake::backends::gpu::shader;
use pamsnake::backends::Precision;
use pamsnake::model::Dynamics;
use pamsnake::rng::Rng;
use pamsnake::scenario::Scenario;

/// `[ok, f (2n + muscles), M (packed lower), K (packed lower), P (n×n),
/// Q − b (n), then per muscle ∂Q/∂p, ∂ṗ/∂φ, ∂ṗ/∂φ̇, ∂ṗ/∂p]` from the
/// device for `design` at `(t, y)`.
fn device_linearisation(
    ctx: &pamsnake::backends::gpu::GpuContext,
    design: &DesignF64,
    links: usize,
    t: f64,
    y: &[f64],
) -> Vec<f64> {
    let n = links + 2;
    let muscles = y.len() - 2 * n;
    let len = 1 + y.len() + n * (n + 1) + n * n + n + 4 * muscles;
    let src = format!(
        "{}\n@group(1) @binding(0) var<storage, read> probe_in: array<Real>;\n\
         @group(1) @binding(1) var<storage, read_write> probe_out: array<Real>;\n\
         @compute @workgroup_size(1) fn probe() {{\n\
           load_design(0u);\n\
           let n = d.links + 2u;\n\
           for (var c = 0u; c < state_len(); c++) {{ ys[c] = probe_in[1u + c]; }}\n\
           let ok = linearise(probe_in[0]);\n\
           probe_out[0] = select(Real(0.0), Real(1.0), ok);\n\
           var o = 1u;\n\
           for (var c = 0u; c < state_len(); c++) {{ probe_out[o] = dy[c]; o++; }}\n\
           for (var c = 0u; c < n * (n + 1u) / 2u; c++) {{ probe_out[o] = mass[c]; o++; }}\n\
           for (var c = 0u; c < n * (n + 1u) / 2u; c++) {{ probe_out[o] = damping[c]; o++; }}\n\
           for (var c = 0u; c < n * n; c++) {{ probe_out[o] = stiffness[c]; o++; }}\n\
           evaluate(probe_in[0], MODE_NET_FORCE);\n\
           for (var c = 0u; c < n; c++) {{ probe_out[o] = rhs[c]; o++; }}\n\
           for (var m = 0u; m < state_len() - 2u * n; m++) {{\n\
             probe_out[o] = air_force[m]; probe_out[o + 1u] = air_angle[m];\n\
             probe_out[o + 2u] = air_rate[m]; probe_out[o + 3u] = air_pressure[m]; o += 4u;\n\
           }}\n\
         }}\n",
        shader::simulate_source(Precision::F64, links)
    );
    let mut input = vec![t];
    input.extend_from_slice(y);
    let bytes = kernel::run(
        ctx,
        &src,
        "probe",
        &[
            (0, 0, bytemuck::bytes_of(design)),
            (0, 4, &[0u8; 8]),
            (1, 0, bytemuck::cast_slice(&input)),
        ],
        (1, 1),
        (len * 8) as u64,
        1,
    );
    bytemuck::cast_slice::<u8, f64>(&bytes).to_vec()
}

/// A state with the links sliding at a few ε (friction's slopes live
/// there), joints inside the side rule, at a random time.
fn state(rng: &mut Rng, n: usize, speed: f64) -> Vec<f64> {
    let mut y = vec![0.0; 2 * n];
    for angle in &mut y[2..n] {
        *angle = rng.range(-0.4, 0.4);
    }
    for rate in &mut y[n..] {
        *rate = rng.range(-speed, speed);
    }
    y
}

/// Largest difference between two matrices relative to the larger one's
/// largest entry.
fn apart(a: &[f64], b: &[f64]) -> f64 {
    let scale = a
        .iter()
        .chain(b)
        .fold(0.0f64, |m, x| m.max(x.abs()))
        .max(1e-300);
    a.iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
        / scale
}

#[test]
fn the_kernels_linearisation_is_the_references() {
    let Some(gpu) = common::gpu_or_skip(
        Precision::F64,
        "the_kernels_linearisation_is_the_references",
    ) else {
        return;
    };
    let mut rng = Rng::new(41);
    let mut worst = [0.0f64; 6];
    for links in [2, 3, 6, 9, 16] {
        let n = links + 2;
        let scenario = Scenario::with_links(links);
        let design = DesignF64::from(&DesignParams::new(&scenario, 0.0));
        let mut cpu = Dynamics::<f64>::new(&scenario.model);
        let eps = scenario.model.ground.eps;
        for trial in 0..12 {
            // From well inside friction's linear range to far outside it.
            let speed = eps * [0.5, 3.0, 30.0, 1e4][trial % 4];
            let y = state(&mut rng, n, speed);
            let t = rng.range(0.0, 4.0);
            let got = device_linearisation(gpu.context(), &design, links, t, &y);
            let mut f = vec![0.0; 2 * n];
            assert!(cpu.linearise(t, &y, &mut f));
            assert_eq!(got[0], 1.0, "N={links}: the kernel could not factorise M");
            let packed = |m: &[f64]| -> Vec<f64> {
                (0..n)
                    .flat_map(|a| (0..=a).map(move |b| m[a * n + b]))
                    .collect()
            };
            let tri = n * (n + 1) / 2;
            let (gf, rest) = got[1..].split_at(2 * n);
            let (gm, rest) = rest.split_at(tri);
            let (gk, rest) = rest.split_at(tri);
            let (gp, gq) = rest.split_at(n * n);
            // Off the joints' diagonal P is friction's analytic share alone.
            let off: Vec<(f64, f64)> = (0..n * n)
                .filter(|&i| i / n != i % n)
                .map(|i| (gp[i], cpu.lin.stiffness[i]))
                .collect();
            let (a, b): (Vec<f64>, Vec<f64>) = off.into_iter().unzip();
            let diffs = [
                apart(gf, &f),
                apart(gm, &packed(cpu.mass())),
                apart(gk, &packed(&cpu.lin.damping)),
                apart(gp, &cpu.lin.stiffness),
                apart(&a, &b),
                apart(gq, cpu.net_force(t, &y).0),
            ];
            for (w, d) in worst.iter_mut().zip(diffs) {
                *w = w.max(d);
            }
            let names = ["f", "M", "K", "P", "P off the diagonal", "Q − b"];
            for (k, d) in diffs.iter().enumerate() {
                // Rounding alone: on lavapipe 7.9e-15, 0, 3.5e-16, 2.3e-10,
                // 3.3e-16 and 3.6e-16 at N = 2–16 (and 6.4e-12, 6.8e-16,
                // 1.2e-14, 2.3e-10, 1.2e-15, 1.9e-15 when the kernel summed
                // link by link); the bounds leave room for a GPU compiler
                // that fuses multiply–adds. f passes through the solve with
                // M; P's joint diagonal is a forward difference over 1e-7
                // rad, which divides the rounding of the chains' forces by
                // the step.
                let bound = [1e-10, 1e-13, 1e-12, 1e-8, 1e-13, 1e-13][k];
                assert!(
                    *d <= bound,
                    "N={links} trial {trial}: {} differs by {d:e} of its scale",
                    names[k]
                );
            }
        }
    }
    let shown: Vec<String> = worst.iter().map(|w| format!("{w:.1e}")).collect();
    println!("worst relative differences (f, M, K, P, P off the diagonal, Q − b): {shown:?}");
}

/// The same for pneumatic designs (docs/model.md §10): f with the muscles'
/// ṗ, M, K, P, Q − b, and each muscle's couplings (∂Q/∂p, ∂ṗ/∂φ, ∂ṗ/∂φ̇,
/// ∂ṗ/∂p), at random states with the pressures anywhere from the
/// atmosphere's to above the supply and the valves anywhere in their
/// schedule.
#[test]
fn the_kernels_pneumatic_linearisation_is_the_references() {
    use pamsnake::model::pneumatic::P_A;
    use pamsnake::model::Actuator;
    let Some(gpu) = common::gpu_or_skip(
        Precision::F64,
        "the_kernels_pneumatic_linearisation_is_the_references",
    ) else {
        return;
    };
    let mut rng = Rng::new(43);
    let names = [
        "f (q, q̇)",
        "ṗ",
        "M",
        "K",
        "P",
        "Q − b",
        "∂Q/∂p",
        "∂ṗ/∂φ",
        "∂ṗ/∂φ̇",
        "∂ṗ/∂p",
    ];
    let mut worst = [0.0f64; 10];
    for links in [2, 3, 6, 16] {
        let n = links + 2;
        let muscles = 2 * (links - 1);
        let mut scenario = Scenario::with_links(links);
        scenario.model.actuator = Actuator::Pneumatic;
        scenario.model.gait.omega = rng.range(2.0, 12.0);
        let design = DesignF64::from(&DesignParams::new(&scenario, 0.0));
        let mut cpu = Dynamics::<f64>::new(&scenario.model);
        let eps = scenario.model.ground.eps;
        let supply = P_A + scenario.model.pneumatic.supply;
        for trial in 0..12 {
            let speed = eps * [0.5, 3.0, 30.0, 1e4][trial % 4];
            let mut y = state(&mut rng, n, speed);
            for m in 0..muscles {
                // Some vented, some at the supply, most between.
                y.push(match (trial + m) % 5 {
                    0 => P_A,
                    1 => supply,
                    _ => rng.range(P_A, supply + 50e3),
                });
            }
            let t = rng.range(0.0, 4.0);
            let got = device_linearisation(gpu.context(), &design, links, t, &y);
            let mut f = vec![0.0; y.len()];
            assert!(cpu.linearise(t, &y, &mut f));
            assert_eq!(got[0], 1.0, "N={links}: the kernel could not factorise M");
            let packed = |m: &[f64]| -> Vec<f64> {
                (0..n)
                    .flat_map(|a| (0..=a).map(move |b| m[a * n + b]))
                    .collect()
            };
            let tri = n * (n + 1) / 2;
            let (gf, rest) = got[1..].split_at(2 * n);
            let (gpdot, rest) = rest.split_at(muscles);
            let (gm, rest) = rest.split_at(tri);
            let (gk, rest) = rest.split_at(tri);
            let (gp, rest) = rest.split_at(n * n);
            let (gq, air) = rest.split_at(n);
            let lin_air = cpu.lin.air.clone();
            let field = |k: usize| -> (Vec<f64>, Vec<f64>) {
                let device = (0..muscles).map(|m| air[4 * m + k]).collect();
                let host = lin_air
                    .iter()
                    .map(|a| [a.force, a.angle, a.rate, a.pressure][k])
                    .collect();
                (device, host)
            };
            let (force, angle, rate, pressure) = (field(0), field(1), field(2), field(3));
            let diffs = [
                apart(gf, &f[..2 * n]),
                apart(gpdot, &f[2 * n..]),
                apart(gm, &packed(cpu.mass())),
                apart(gk, &packed(&cpu.lin.damping)),
                apart(gp, &cpu.lin.stiffness),
                apart(gq, cpu.net_force(t, &y).0),
                apart(&force.0, &force.1),
                apart(&angle.0, &angle.1),
                apart(&rate.0, &rate.1),
                apart(&pressure.0, &pressure.1),
            ];
            for (w, d) in worst.iter_mut().zip(diffs) {
                *w = w.max(d);
            }
            for (k, d) in diffs.iter().enumerate() {
                // Rounding alone (measured on lavapipe: the line printed
                // below); ∂ṗ/∂φ, ∂ṗ/∂p and P's joint diagonal are forward
                // differences, which divide the rounding by the step.
                let bound = [
                    1e-10, 1e-12, 1e-13, 1e-12, 1e-8, 1e-13, 1e-12, 1e-6, 1e-12, 1e-6,
                ][k];
                assert!(
                    *d <= bound,
                    "N={links} trial {trial}: {} differs by {d:e} of its scale",
                    names[k]
                );
            }
        }
    }
    let shown: Vec<String> = names
        .iter()
        .zip(worst)
        .map(|(n, w)| format!("{n} {w:.1e}"))
        .collect();
    println!("worst relative differences: {shown:?}");
}
