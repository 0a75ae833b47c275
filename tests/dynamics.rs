//! The equations of motion against an independent derivation: M(q) is
//! symmetric positive definite and equals the Hessian of the kinetic energy
//! in q̇, and the bias equals `Ṁ q̇ − ∂T/∂q`, both by finite differences of
//! a kinetic energy built here from link positions alone.

use pamsnake::model::{Dynamics, Model};
use pamsnake::rng::Rng;

fn model(links: usize) -> Model {
    Model::with_links(links)
}

/// Centres of mass from first principles: walk the links.
fn centres(q: &[f64], links: usize, h1: f64) -> Vec<[f64; 2]> {
    let (mut p, mut th) = ([q[0], q[1]], q[2]);
    let mut out = Vec::new();
    for i in 0..links {
        if i > 0 {
            th += q[2 + i];
        }
        let u = [-th.sin(), th.cos()];
        out.push([p[0] + 0.5 * h1 * u[0], p[1] + 0.5 * h1 * u[1]]);
        p = [p[0] + h1 * u[0], p[1] + h1 * u[1]];
    }
    out
}

/// `T = ½ Σ (m |ċ_i|² + I θ̇i²)`, ċ_i by central differences of positions.
fn kinetic(m: &Model, q: &[f64], qd: &[f64]) -> f64 {
    let r = &m.robot;
    let h = 1e-6;
    let plus: Vec<f64> = q.iter().zip(qd).map(|(a, b)| a + h * b).collect();
    let minus: Vec<f64> = q.iter().zip(qd).map(|(a, b)| a - h * b).collect();
    let (cp, cm) = (
        centres(&plus, r.links, r.h1),
        centres(&minus, r.links, r.h1),
    );
    let mut t = 0.0;
    for i in 0..r.links {
        let v = [
            (cp[i][0] - cm[i][0]) / (2.0 * h),
            (cp[i][1] - cm[i][1]) / (2.0 * h),
        ];
        t += 0.5 * r.m * (v[0] * v[0] + v[1] * v[1]);
    }
    // Link rates θ̇i = θ̇1 + Σ_{k<i} φ̇k.
    let mut w = qd[2];
    for i in 0..r.links {
        if i > 0 {
            w += qd[2 + i];
        }
        t += 0.5 * r.inertia() * w * w;
    }
    t
}

/// M by polarisation of the quadratic form T(q, ·).
fn mass_from_energy(m: &Model, q: &[f64]) -> Vec<f64> {
    let n = q.len();
    let e = |a: usize, b: Option<usize>| {
        let mut v = vec![0.0; n];
        v[a] += 1.0;
        if let Some(b) = b {
            v[b] += 1.0;
        }
        v
    };
    let mut out = vec![0.0; n * n];
    for a in 0..n {
        for b in 0..n {
            out[a * n + b] = if a == b {
                2.0 * kinetic(m, q, &e(a, None))
            } else {
                kinetic(m, q, &e(a, Some(b)))
                    - kinetic(m, q, &e(a, None))
                    - kinetic(m, q, &e(b, None))
            };
        }
    }
    out
}

fn random_state(rng: &mut Rng, n: usize) -> (Vec<f64>, Vec<f64>) {
    let q = (0..n)
        .map(|i| {
            if i < 2 {
                rng.range(-0.5, 0.5)
            } else {
                rng.range(-1.0, 1.0)
            }
        })
        .collect();
    let qd = (0..n).map(|_| rng.range(-2.0, 2.0)).collect();
    (q, qd)
}

#[test]
fn mass_matrix_is_spd_and_matches_the_kinetic_energy() {
    let mut rng = Rng::new(11);
    for links in [2, 3, 4, 5, 8, 16] {
        let m = model(links);
        let mut dynamics = Dynamics::new(&m);
        let n = links + 2;
        for _ in 0..5 {
            let (q, _) = random_state(&mut rng, n);
            let mass = dynamics.mass_matrix(&q);
            let reference = mass_from_energy(&m, &q);
            let scale = mass.iter().fold(0.0f64, |a, x| a.max(x.abs()));
            for a in 0..n {
                for b in 0..n {
                    assert_eq!(
                        mass[a * n + b],
                        mass[b * n + a],
                        "M not symmetric at N={links}"
                    );
                    let err = (mass[a * n + b] - reference[a * n + b]).abs();
                    assert!(
                        err < 1e-7 * scale,
                        "N={links} M[{a}][{b}] = {} vs {}",
                        mass[a * n + b],
                        reference[a * n + b]
                    );
                }
            }
            let chol = nalgebra::DMatrix::from_row_slice(n, n, &mass).cholesky();
            assert!(chol.is_some(), "M not positive definite at N={links}");
        }
    }
}

#[test]
fn bias_matches_lagrange_from_finite_differences() {
    let mut rng = Rng::new(12);
    for links in [2, 3, 4, 6, 8] {
        let m = model(links);
        let mut dynamics = Dynamics::new(&m);
        let n = links + 2;
        for _ in 0..3 {
            let (q, qd) = random_state(&mut rng, n);
            let bias = dynamics.bias(&q, &qd);
            // b = Ṁ q̇ − ∂T/∂q, with Ṁ = dM/dq · q̇ along the motion; M itself is
            // checked against the energy above.
            let h = 1e-5;
            let shift = |s: f64| {
                q.iter()
                    .zip(&qd)
                    .map(|(a, b)| a + s * h * b)
                    .collect::<Vec<_>>()
            };
            let (mp, mm) = (
                dynamics.mass_matrix(&shift(1.0)),
                dynamics.mass_matrix(&shift(-1.0)),
            );
            let mut reference = vec![0.0; n];
            for a in 0..n {
                for b in 0..n {
                    reference[a] += (mp[a * n + b] - mm[a * n + b]) / (2.0 * h) * qd[b];
                }
                let mut qp = q.clone();
                let mut qm = q.clone();
                qp[a] += h;
                qm[a] -= h;
                let mut energy = |q: &[f64]| {
                    let mm = dynamics.mass_matrix(q);
                    0.5 * (0..n)
                        .map(|i| (0..n).map(|j| qd[i] * mm[i * n + j] * qd[j]).sum::<f64>())
                        .sum::<f64>()
                };
                reference[a] -= (energy(&qp) - energy(&qm)) / (2.0 * h);
            }
            let scale = reference.iter().fold(1e-3f64, |a, x| a.max(x.abs()));
            for a in 0..n {
                assert!(
                    (bias[a] - reference[a]).abs() < 1e-6 * scale,
                    "N={links} b[{a}] = {} vs {}",
                    bias[a],
                    reference[a]
                );
            }
        }
    }
}

/// The stiff integrator's Newton iteration evaluates `net_force` (Q − b and
/// M, no solve) where RK4 evaluates `derivative` (q̈ = M⁻¹(Q − b)): the two
/// must describe the same equations, `M q̈ = Q − b`, at any state and time.
#[test]
fn net_force_and_derivative_describe_the_same_equations() {
    let mut rng = Rng::new(23);
    for links in [2, 3, 8, 16] {
        let m = model(links);
        let mut dynamics = Dynamics::new(&m);
        let n = links + 2;
        for _ in 0..5 {
            let (q, qd) = random_state(&mut rng, n);
            // Slow enough that some links stick and some slide.
            let y: Vec<f64> = q
                .iter()
                .copied()
                .chain(qd.iter().map(|v| v * 1e-3))
                .collect();
            let t = rng.range(0.0, 2.0);
            let mut dy = vec![0.0; 2 * n];
            assert!(dynamics.derivative(t, &y, &mut dy));
            let (force, lower) = dynamics.net_force(t, &y);
            let mass = nalgebra::DMatrix::from_fn(n, n, |a, b| lower[a.max(b) * n + a.min(b)]);
            let force = nalgebra::DVector::from_column_slice(force);
            let accel = nalgebra::DVector::from_column_slice(&dy[n..]);
            assert_eq!(&dy[..n], &y[n..], "q̇ is not passed through");
            let residual = &mass * &accel - &force;
            let scale = force.amax().max((&mass * &accel).amax());
            assert!(
                residual.amax() < 1e-12 * scale,
                "N={links}: |M q̈ − (Q − b)| = {:e} of {scale:e}",
                residual.amax()
            );
        }
    }
}
