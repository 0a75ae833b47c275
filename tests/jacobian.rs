//! The stiff integrator's linearisation is the derivative of the forces:
//! `K = −∂Q/∂q̇` (damping and friction) and `P = −∂Q/∂q` (kp, the chains'
//! springs and friction turning with the links), checked against central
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
    for angle in &mut y[2..n] {
        *angle = rng.range(-0.3, 0.3);
    }
    y[n] = rng.range(-speed, speed);
    y[n + 1] = rng.range(-speed, speed);
    for rate in &mut y[n + 2..] {
        *rate = rng.range(-10.0 * speed, 10.0 * speed);
    }
    y
}

#[test]
fn the_velocity_jacobian_is_minus_the_force_slope() {
    let mut rng = Rng::new(7);
    for links in [2, 3, 5, 8, 16] {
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
                let (qp, qm) = (d.generalised_force(t, &yp), d.generalised_force(t, &ym));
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
fn the_position_jacobian_is_minus_the_force_slope_in_the_angles() {
    let mut rng = Rng::new(11);
    // P is full (row-major n×n; columns 2…n−1, Q does not depend on x and
    // y): friction's share analytic, the chains' a forward difference in
    // their joint's angle. Checked against a central difference: kp and the
    // chains' springs on the joints alone (friction off), then with
    // friction turning with the links too, at the paper's coefficients and
    // with μb > 3 μf, where the tangential slope is negative (K clips it, P
    // must not).
    for (friction, mu) in [
        (false, [0.0; 3]),
        (true, [0.5, 0.05, 0.15]),
        (true, [0.5, 0.05, 0.4]),
    ] {
        for links in [2, 4, 9, 16] {
            let mut m = model(links, 1e-3);
            (m.ground.mu_n, m.ground.mu_f, m.ground.mu_b) = (mu[0], mu[1], mu[2]);
            let n = m.robot.dofs();
            let mut d = Dynamics::<f64>::new(&m);
            let mut checked = 0;
            for _ in 0..40 {
                let y = state(&mut rng, n, 0.02);
                let t = rng.range(0.0, 2.0);
                let (_, p) = d.linearisation(t, &y);
                for c in 0..n {
                    let h = 1e-7;
                    let (mut yp, mut ym) = (y.clone(), y.clone());
                    yp[c] += h;
                    ym[c] -= h;
                    let (qp, qm) = (d.generalised_force(t, &yp), d.generalised_force(t, &ym));
                    // The curvature ∂²Q/∂q², on a coarser step, for the
                    // forward difference's own error (h/2)·|∂²Q/∂q²|: with
                    // friction at ε = 1 mm/s it is ~1e-5 here.
                    let wide = 1e-4;
                    let (mut yw, mut yv) = (y.clone(), y.clone());
                    yw[c] += wide;
                    yv[c] -= wide;
                    let (qw, qv) = (d.generalised_force(t, &yw), d.generalised_force(t, &yv));
                    let q0 = d.generalised_force(t, &y);
                    for r in 0..n {
                        let fd = -(qp[r] - qm[r]) / (2.0 * h);
                        let curvature = (qw[r] - 2.0 * q0[r] + qv[r]).abs() / (wide * wide);
                        let err = (fd - p[r * n + c]).abs();
                        // Away from a kink (a chain turning slack, a side
                        // switching) the forward difference is O(h) off.
                        assert!(
                            err <= 1e-5 * fd.abs().max(1.0) + 0.75 * h * curvature,
                            "N={links} friction {friction} {mu:?}: P[{r},{c}] = {} but −∂Q/∂q = {fd}",
                            p[r * n + c]
                        );
                        if c < 2 {
                            assert_eq!(p[r * n + c], 0.0, "Q does not depend on x, y");
                        }
                    }
                    checked += 1;
                }
            }
            assert!(checked > 0);
        }
    }
}
