//! Whole simulations at every supported size: finite, and the physics that
//! makes a snake advance (front/back friction anisotropy, a travelling wave).

use pamsnake::integration::{
    simulate, simulate_rk4, Integrator, Schedule, SimSettings, Status, StepRule,
};
use pamsnake::model::Model;

fn model(links: usize) -> Model {
    Model::with_links(links)
}

fn short() -> SimSettings {
    SimSettings {
        duration: 4.0,
        settle: 1.0,
        ..Default::default()
    }
}

#[test]
fn isotropic_tangential_friction_gives_no_net_speed_at_two_links() {
    let mut m = model(2);
    m.ground.mu_f = 0.1;
    m.ground.mu_b = 0.1;
    // The anisotropic default, by contrast, advances (0.94 mm/s measured).
    let moving = simulate(&model(2), &short());
    assert_eq!(moving.status, Status::Ok);
    assert!(
        moving.metrics.mean_vt > 1e-4,
        "mean_vt = {}",
        moving.metrics.mean_vt
    );
    // By symmetry the forward speed is zero. What the stiff integrator
    // leaves is its own error, which shrinks with the tolerance (measured:
    // −1.8e-7 m/s at the default rtol = atol = 2e-7, 1.9e-4 of the moving
    // design's speed; −7.4e-11 m/s at 1e-9): within 1e-3 of the moving
    // design's speed at the default tolerance, and at rounding level at a
    // tight one. (While steps were cut to land on every 1-ms sample the
    // default run was more accurate than its tolerance asked: −2.2e-8 m/s.)
    let default = SimSettings::default().rtol;
    for (tol, bound) in [(default, 1e-3 * moving.metrics.mean_vt), (1e-10, 1e-10)] {
        let o = simulate(
            &m,
            &SimSettings {
                rtol: tol,
                atol: tol,
                ..short()
            },
        );
        assert_eq!(o.status, Status::Ok);
        assert!(
            o.metrics.mean_vt.abs() < bound,
            "rtol {tol:e}: mean_vt = {}",
            o.metrics.mean_vt
        );
    }
}

#[test]
fn four_links_with_a_120_degree_wave_advance() {
    let m = model(4);
    assert!((m.gait.phase.to_degrees() - 120.0).abs() < 1e-12);
    // 4 s with 1 s settling (measured: mean_vt 4.26 mm/s, net speed 4.63 mm/s
    // at ε = 1 µm/s; 4.82 and 5.04 mm/s at the old ε = 1 mm/s).
    let o = simulate(&m, &short());
    assert_eq!(o.status, Status::Ok);
    assert!(o.metrics.mean_vt > 1e-3, "mean_vt = {}", o.metrics.mean_vt);
    assert!(o.metrics.net_speed > 1e-3);
    assert!(o.metrics.cost_of_transport.is_finite() && o.metrics.cost_of_transport > 0.0);
}

/// At the old ε = 1 mm/s, where RK4's automatic step is affordable, the two
/// integrators agree. Both are converged in time (the stiff one to 1e-6, RK4
/// with dt ≈ 40–50 µs); what differs is where the metrics are sampled: RK4
/// at its step ends, the stiff integrator on the 1 ms grid. The time means of
/// smooth quantities agree to ~1e-6 (measured ≤ 3.8e-6 at N = 4, slip_rms);
/// the work integrates the power, which has kinks where chains switch, so
/// its 1 ms trapezoid is ~1e-4 off (measured 1.2e-4 at N = 4, 1e-7 at N = 2).
#[test]
fn the_stiff_integrator_agrees_with_rk4() {
    for links in [2, 4] {
        let m = rk4_model(links);
        let stiff = simulate(&m, &short());
        let rk4 = simulate(
            &m,
            &SimSettings {
                integrator: Integrator::Rk4,
                ..short()
            },
        );
        assert!(stiff.status.is_ok() && rk4.status.is_ok());
        assert_eq!(stiff.stats.integrator, Integrator::Stiff);
        assert_eq!(rk4.stats.integrator, Integrator::Rk4);
        let (a, b) = (stiff.metrics, rk4.metrics);
        let rel = |x: f64, y: f64| (x - y).abs() / y.abs();
        for (name, x, y, tol) in [
            ("mean_vt", a.mean_vt, b.mean_vt, 2e-5),
            ("net_speed", a.net_speed, b.net_speed, 2e-5),
            ("peak_vt", a.peak_vt, b.peak_vt, 2e-5),
            ("slip_rms", a.slip_rms, b.slip_rms, 2e-5),
            ("max_tension", a.max_tension, b.max_tension, 2e-5),
            (
                "max_contraction",
                a.max_contraction,
                b.max_contraction,
                2e-5,
            ),
            ("work", a.work, b.work, 5e-4),
            (
                "cost_of_transport",
                a.cost_of_transport,
                b.cost_of_transport,
                5e-4,
            ),
        ] {
            assert!(
                rel(x, y) < tol,
                "N={links}: {name} stiff {x} vs RK4 {y} ({:.1e})",
                rel(x, y)
            );
        }
        assert_eq!(a.saturated_fraction, b.saturated_fraction);
    }
}

#[test]
fn every_size_runs_to_the_end_with_finite_metrics() {
    for links in [2, 3, 4, 8, 16] {
        let o = simulate(
            &model(links),
            &SimSettings {
                duration: 1.0,
                settle: 0.25,
                ..Default::default()
            },
        );
        assert_eq!(o.status, Status::Ok, "N={links}");
        let m = o.metrics;
        for (name, v) in [
            ("mean_vt", m.mean_vt),
            ("peak_vt", m.peak_vt),
            ("slip_rms", m.slip_rms),
            ("work", m.work),
            ("max_tension", m.max_tension),
        ] {
            assert!(v.is_finite(), "N={links}: {name} = {v}");
        }
        assert!(
            m.peak_vt >= m.mean_vt && m.work > 0.0 && m.max_tension > 0.0,
            "N={links}: {m:?}"
        );
        assert!((0.0..=1.0).contains(&m.saturated_fraction));
        assert!(m.max_contraction <= 0.25 + 1e-12);
    }
}

/// The model at the old ε = 1 mm/s, where RK4's automatic step
/// (dt·λ ≤ 1.5, λ ∝ 1/ε) is affordable.
fn rk4_model(links: usize) -> Model {
    let mut m = model(links);
    m.ground.eps = 1e-3;
    m
}

/// RK4 settings of `duration` and `settle` seconds.
fn rk4_sim(duration: f64, settle: f64) -> SimSettings {
    SimSettings {
        integrator: Integrator::Rk4,
        duration,
        settle,
        ..Default::default()
    }
}

/// RK4's grid of an outcome.
fn grid(o: &pamsnake::integration::Outcome) -> Schedule {
    o.stats.rk4.expect("an RK4 outcome has its grid")
}

/// Final state `[q, q̇]` of an RK4 run from rest.
fn final_state(m: &Model, sim: &SimSettings) -> (Vec<f64>, pamsnake::integration::Outcome) {
    let schedule = Schedule::new(m, sim);
    let mut last = Vec::new();
    let y0 = vec![0.0; 2 * m.robot.dofs()];
    let o = simulate_rk4(m, &schedule, &y0, |_, _, y, _| last = y.to_vec());
    (last, o)
}

#[test]
fn the_automatic_step_is_converged() {
    for links in [2, 4] {
        let base = rk4_sim(3.0, 1.0);
        let (ya, auto) = final_state(&rk4_model(links), &base);
        let half = SimSettings {
            dt: StepRule::Fixed(grid(&auto).dt / 2.0),
            ..base.clone()
        };
        let (yh, half) = final_state(&rk4_model(links), &half);
        assert!(grid(&auto).dt * grid(&auto).lambda <= 1.5);
        // The integration error: the state at T, a point of both grids, to
        // 1e-6 of a link length (measured: 1.4e-8 m at N = 4, 1e-10 m at N = 2).
        let n = links + 2;
        for i in 0..n {
            assert!(
                (ya[i] - yh[i]).abs() < 1e-7,
                "N={links}: q[{i}] {} vs {}",
                ya[i],
                yh[i]
            );
        }
        // The metrics also carry the sample mean's own O(dt / (T − t_settle))
        // quadrature error (both ends are samples), about 2e-5 here.
        let (a, h) = (auto.metrics, half.metrics);
        let rel = |x: f64, y: f64| (x - y).abs() / y.abs().max(1e-12);
        assert!(
            rel(a.mean_vt, h.mean_vt) < 5e-5,
            "N={links}: mean_vt {} vs {}",
            a.mean_vt,
            h.mean_vt
        );
        assert!(
            rel(a.work, h.work) < 5e-5,
            "N={links}: work {} vs {}",
            a.work,
            h.work
        );
    }
}

#[test]
fn a_step_beyond_the_stability_limit_is_flagged_and_wrong() {
    let m = rk4_model(4);
    let base = rk4_sim(4.0, 1.0);
    let coarse = simulate(
        &m,
        &SimSettings {
            dt: StepRule::Fixed(1e-4),
            ..base.clone()
        },
    );
    assert!(
        grid(&coarse).stiffness_warning().is_some(),
        "dt·λ = {}",
        1e-4 * grid(&coarse).lambda
    );
    let fine = simulate(&m, &base);
    assert!(grid(&fine).stiffness_warning().is_none());
    if let (pamsnake::integration::Status::Ok, true) = (coarse.status, fine.metrics.work > 0.0) {
        let rel = (coarse.metrics.work - fine.metrics.work).abs() / fine.metrics.work;
        assert!(
            rel > 0.01,
            "coarse step agreed to {rel}: the stiffness rule would be pointless"
        );
    }
}
