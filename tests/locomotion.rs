//! Whole simulations at every supported size: finite, and the physics that
//! makes a snake advance (front/back friction anisotropy, a travelling wave).

use pamsnake::integration::{simulate, SimSettings, Status, StepRule};
use pamsnake::model::{Gait, Model};

fn model(links: usize) -> Model {
    let mut m = Model::default();
    m.robot.links = links;
    m.gait = Gait::for_links(links);
    m
}

#[test]
fn isotropic_tangential_friction_gives_no_net_speed_at_two_links() {
    let mut m = model(2);
    m.ground.mu_f = 0.1;
    m.ground.mu_b = 0.1;
    let o = simulate(
        &m,
        &SimSettings {
            duration: 4.0,
            settle: 1.0,
            ..Default::default()
        },
    );
    assert_eq!(o.status, Status::Ok);
    // By symmetry the forward speed is zero; what remains is rounding.
    assert!(
        o.metrics.mean_vt.abs() < 1e-9,
        "mean_vt = {}",
        o.metrics.mean_vt
    );
    // The anisotropic default, by contrast, advances.
    let o = simulate(
        &model(2),
        &SimSettings {
            duration: 4.0,
            settle: 1.0,
            ..Default::default()
        },
    );
    assert!(o.metrics.mean_vt > 1e-4, "mean_vt = {}", o.metrics.mean_vt);
}

#[test]
fn four_links_with_a_120_degree_wave_advance() {
    let m = model(4);
    assert!((m.gait.phase.to_degrees() - 120.0).abs() < 1e-12);
    let o = simulate(&m, &SimSettings::default());
    assert_eq!(o.status, Status::Ok);
    assert!(o.metrics.mean_vt > 1e-3, "mean_vt = {}", o.metrics.mean_vt);
    assert!(o.metrics.net_speed > 1e-3);
    assert!(o.metrics.cost_of_transport.is_finite() && o.metrics.cost_of_transport > 0.0);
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

/// Final state `[q, q̇]` of a run from rest.
fn final_state(m: &Model, sim: &SimSettings) -> (Vec<f64>, pamsnake::integration::Outcome) {
    let schedule = pamsnake::integration::Schedule::new(m, sim);
    let mut last = Vec::new();
    let y0 = vec![0.0; 2 * m.robot.dofs()];
    let o = pamsnake::integration::simulate_from(m, &schedule, &y0, |_, _, y, _| last = y.to_vec());
    (last, o)
}

#[test]
fn the_automatic_step_is_converged() {
    for links in [2, 4] {
        let base = SimSettings {
            duration: 3.0,
            settle: 1.0,
            ..Default::default()
        };
        let (ya, auto) = final_state(&model(links), &base);
        let half = SimSettings {
            dt: StepRule::Fixed(auto.schedule.dt / 2.0),
            ..base.clone()
        };
        let (yh, half) = final_state(&model(links), &half);
        assert!(auto.schedule.dt * auto.schedule.lambda <= 1.5);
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
    let m = model(4);
    let base = SimSettings {
        duration: 4.0,
        settle: 1.0,
        ..Default::default()
    };
    let coarse = simulate(
        &m,
        &SimSettings {
            dt: StepRule::Fixed(1e-4),
            ..base.clone()
        },
    );
    assert!(
        coarse.schedule.stiffness_warning().is_some(),
        "dt·λ = {}",
        1e-4 * coarse.schedule.lambda
    );
    let fine = simulate(&m, &base);
    assert!(fine.schedule.stiffness_warning().is_none());
    if let (pamsnake::integration::Status::Ok, true) = (coarse.status, fine.metrics.work > 0.0) {
        let rel = (coarse.metrics.work - fine.metrics.work).abs() / fine.metrics.work;
        assert!(
            rel > 0.01,
            "coarse step agreed to {rel}: the stiffness rule would be pointless"
        );
    }
}
