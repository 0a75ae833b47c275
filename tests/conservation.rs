//! With no friction, no control and no springs the robot is a free
//! multibody: RK4 must conserve energy, linear and angular momentum to its
//! order, and the energy error must fall about 16× when dt halves.

use pamsnake::integration::{simulate_rk4, Schedule, Status};
use pamsnake::model::{Dynamics, Model};

fn free_model(links: usize) -> Model {
    let mut m = Model::with_links(links);
    m.robot.k = 0.0;
    m.ground.mu_n = 0.0;
    m.ground.mu_f = 0.0;
    m.ground.mu_b = 0.0;
    m.control.kp = 0.0;
    m.control.kd = 0.0;
    m
}

/// Kinetic energy, linear momentum and angular momentum about the origin.
fn invariants(m: &Model, y: &[f64]) -> (f64, [f64; 2], f64) {
    let n = m.robot.dofs();
    let (q, qd) = y.split_at(n);
    let mut d = Dynamics::new(m);
    let mass = d.mass_matrix(q);
    let energy = 0.5
        * (0..n)
            .map(|i| (0..n).map(|j| qd[i] * mass[i * n + j] * qd[j]).sum::<f64>())
            .sum::<f64>();
    let centres = pamsnake::model::kinematics::centres(q, m.robot.links, m.robot.h1);
    let (mut p, mut l) = ([0.0; 2], 0.0);
    let mut w = 0.0;
    for (i, jac) in d.centre_jacobians(q).iter().enumerate() {
        let v = jac
            .iter()
            .zip(qd)
            .fold([0.0; 2], |a, (c, s)| [a[0] + c[0] * s, a[1] + c[1] * s]);
        p = [p[0] + m.robot.m * v[0], p[1] + m.robot.m * v[1]];
        w += qd[2 + i]; // θ̇i = θ̇1 + Σ_{k<i} φ̇k
        l += m.robot.m * (centres[i][0] * v[1] - centres[i][1] * v[0]) + m.robot.inertia() * w;
    }
    (energy, p, l)
}

fn run(m: &Model, dt: f64, duration: f64, initial: &[f64]) -> Vec<f64> {
    let n_steps = (duration / dt).round() as u64;
    let schedule = Schedule {
        dt,
        n_steps,
        first_sample: 0,
        lambda: 0.0,
        sampled_time: duration,
    };
    let mut last = initial.to_vec();
    let o = simulate_rk4(m, &schedule, initial, |_, _, y, _| last = y.to_vec());
    assert_eq!(o.status, Status::Ok);
    last
}

#[test]
fn energy_and_momentum_are_conserved_to_fourth_order() {
    for links in [2, 4] {
        let m = free_model(links);
        let n = m.robot.dofs();
        let mut y0 = vec![0.0; 2 * n];
        y0[n] = 0.05;
        y0[n + 1] = -0.02;
        y0[n + 2] = 1.5;
        for j in 1..links {
            y0[2 + j] = 0.3 * j as f64;
            y0[n + 2 + j] = if j % 2 == 0 { 3.0 } else { -2.5 };
        }
        let (e0, p0, l0) = invariants(&m, &y0);
        let mut errors = Vec::new();
        for dt in [4e-3, 2e-3, 1e-3] {
            let y = run(&m, dt, 2.0, &y0);
            let (e, p, l) = invariants(&m, &y);
            let e_err = (e - e0).abs() / e0;
            // Momenta are nonlinear in (q, q̇), so RK4 keeps them to its order.
            let p_scale = p0[0].hypot(p0[1]);
            assert!(
                (p[0] - p0[0]).hypot(p[1] - p0[1]) < 1e-8 * p_scale,
                "N={links} p {p:?} vs {p0:?}"
            );
            assert!(
                (l - l0).abs() < 1e-5 * l0.abs().max(1e-3),
                "N={links} L {l} vs {l0}"
            );
            errors.push(e_err);
        }
        assert!(errors[2] < 1e-6, "N={links} energy error {errors:?}");
        for w in errors.windows(2) {
            let ratio = w[0] / w[1];
            assert!(
                (10.0..26.0).contains(&ratio),
                "N={links}: energy error ratio {ratio} (errors {errors:?}), expected ~16"
            );
        }
    }
}
