//! The stiff integrator's linearisation is the derivative of the forces:
//! `K = −∂Q/∂q̇` (damping and friction) and the diagonal of `P = −∂Q/∂q`
//! on the joints (kp and the chains' springs), checked against central
//! finite differences away from the kinks of the model.

use pamsnake::model::{Dynamics, Model};
use pamsnake::rng::Rng;

fn model(links: usize, eps: f64) -> Model {
    let mut m = Model::with_links(links);
    m.ground.eps = eps;
    m
}

/// A state with every link sliding fast enough that tanh is smooth at the
/// finite-difference scale, and joints inside the side rule.
fn state(rng: &mut Rng, n: usize, speed: f64) -> Vec<f64> {
    let mut y = vec![0.0; 2 * n];
    for c in 2..n {
        y[c] = rng.range(-0.3, 0.3);
    }
    y[n] = rng.range(-speed, speed);
    y[n + 1] = rng.range(-speed, speed);
    for c in n + 2..2 * n {
        y[c] = rng.range(-10.0 * speed, 10.0 * speed);
    }
    y
}

#[test]
fn the_velocity_jacobian_is_minus_the_force_slope() {
    let mut rng = Rng::new(7);
    for links in [2, 3, 5, 8] {
        // ε large enough that the slope is resolved by a 1e-7 difference.
        let m = model(links, 0.02);
        let n = m.robot.dofs();
        let mut d = Dynamics::<f64>::new(&m);
        for _ in 0..5 {
            let y = state(&mut rng, n, 0.02);
            let t = rng.range(0.0, 2.0);
            let (k, _) = d.linearisation(t, &y);
            let scale = k.iter().fold(0.0f64, |a, x| a.max(x.abs()));
            for c in 0..n {
                let h = 1e-7;
                let (mut yp, mut ym) = (y.clone(), y.clone());
                yp[n + c] += h;
                ym[n + c] -= h;
                let (qp, qm) = (d.forces(t, &yp), d.forces(t, &ym));
                for r in 0..n {
                    let fd = -(qp[r] - qm[r]) / (2.0 * h);
                    let err = (fd - k[r * n + c]).abs();
                    // The tangential slope is clipped at 0 where μt·s decreases.
                    assert!(
                        err <= 1e-5 * scale,
                        "N={links} K[{r},{c}] = {} but −∂Q/∂q̇ = {fd} (scale {scale})",
                        k[r * n + c]
                    );
                }
            }
        }
    }
}

#[test]
fn the_joint_stiffness_is_minus_the_force_slope_in_the_angle() {
    let mut rng = Rng::new(11);
    for links in [2, 4] {
        // P leaves out friction's dependence on the angles (it acts through
        // the velocities, which K covers), so friction is off here.
        let mut m = model(links, 1e-3);
        (m.ground.mu_n, m.ground.mu_f, m.ground.mu_b) = (0.0, 0.0, 0.0);
        let n = m.robot.dofs();
        let mut d = Dynamics::<f64>::new(&m);
        let mut checked = 0;
        for _ in 0..40 {
            let y = state(&mut rng, n, 0.02);
            let t = rng.range(0.0, 2.0);
            let (_, p) = d.linearisation(t, &y);
            for j in 1..links {
                let c = 2 + j;
                let h = 1e-7;
                let (mut yp, mut ym) = (y.clone(), y.clone());
                yp[c] += h;
                ym[c] -= h;
                let (qp, qm) = (d.forces(t, &yp), d.forces(t, &ym));
                let fd = -(qp[c] - qm[c]) / (2.0 * h);
                // P is exact where the slope is positive, 0 where it is not.
                let err = (fd.max(0.0) - p[c]).abs();
                assert!(
                    err <= 1e-5 * fd.abs().max(1.0),
                    "N={links} P[{c}] = {} but −∂Q/∂φ = {fd}",
                    p[c]
                );
                checked += 1;
            }
        }
        assert!(checked > 0);
    }
}
