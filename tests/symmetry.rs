//! Mirror symmetry: reflecting the start and the gait (α → −α) reflects the
//! whole trajectory (x → −x, θ → −θ, φ → −φ), at every step of RK4 from a
//! general start, and at every sample of the stiff integrator from rest.

use pamsnake::integration::{simulate_rk4, simulate_stiff, Integrator, Schedule, SimSettings};
use pamsnake::model::Model;

fn sim() -> SimSettings {
    SimSettings {
        duration: 1.5,
        settle: 0.5,
        ..SimSettings::default()
    }
}

/// RK4 from `y0`, every step end. At the old ε = 1 mm/s, where RK4's
/// automatic step is affordable (dt·λ ≤ 1.5 with λ ∝ 1/ε).
fn trajectory(model: &Model, y0: &[f64]) -> Vec<Vec<f64>> {
    let mut model = model.clone();
    model.ground.eps = 1e-3;
    let sim = SimSettings {
        integrator: Integrator::Rk4,
        ..sim()
    };
    let schedule = Schedule::new(&model, &sim);
    let mut out = Vec::new();
    simulate_rk4(&model, &schedule, y0, |_, _, y, _| out.push(y.to_vec()));
    out
}

fn model(links: usize) -> Model {
    Model::with_links(links)
}

fn mirror(y: &[f64], n: usize) -> Vec<f64> {
    y.iter()
        .enumerate()
        .map(|(i, &v)| if i % n == 1 { v } else { -v })
        .collect()
}

#[test]
fn mirrored_start_and_gait_give_the_mirrored_trajectory() {
    for links in [2, 3, 5] {
        let model = model(links);
        let n = links + 2;
        let mut y0 = vec![0.0; 2 * n];
        y0[0] = 0.01;
        y0[2] = 0.2;
        y0[3] = -0.1;
        y0[n + 2] = 0.5;
        let mirror = |y: &[f64]| mirror(y, n);
        let a = trajectory(&model, &y0);
        let mut mirrored = model.clone();
        mirrored.gait.amplitude = -model.gait.amplitude;
        let b = trajectory(&mirrored, &mirror(&y0));
        assert_eq!(a.len(), b.len());
        let mut worst = 0.0f64;
        for (ya, yb) in a.iter().zip(&b) {
            for (u, v) in mirror(ya).iter().zip(yb) {
                worst = worst.max((u - v).abs());
            }
        }
        assert!(worst < 1e-9, "N={links}: mirror differs by {worst}");
        // And the motion is not trivially symmetric by itself.
        assert!(a.last().unwrap()[0].abs() > 1e-6);
    }
}

/// The stiff integrator from rest: the mirrored design's samples are the
/// mirrored samples to within the integration tolerance. Not to rounding,
/// as RK4's are: P's chain share is a forward difference in each joint's
/// angle (+1e-7 rad), which the mirror turns into a backward one, so the Newton
/// matrices, the converged stages and at times the accepted steps differ.
/// Measured, as the worst difference over the run relative to each
/// component's largest magnitude: 1.8e-6, 1.0e-5 (N = 3) and 4.2e-6
/// at the default rtol = atol = 2e-7 for N = 2, 3, 5, and 6.2e-10, 3.3e-9 and
/// 8.6e-10 at 1e-10 (the samples come from the steps' dense output); a broken mirror (a sign in one chain or one friction
/// side) is an O(1) difference.
#[test]
fn the_stiff_integrator_keeps_the_mirror_symmetry() {
    for (tol, bound) in [(SimSettings::default().rtol, 3e-5), (1e-10, 1e-8)] {
        for links in [2, 3, 5] {
            let model = model(links);
            let n = links + 2;
            let sim = SimSettings {
                rtol: tol,
                atol: tol,
                ..sim()
            };
            let run = |m: &Model| {
                let mut out = Vec::new();
                let o = simulate_stiff(m, &sim, true, |t, y, _| out.push((t, y.to_vec())));
                assert!(o.status.is_ok(), "N={links}: {:?}", o.status);
                (out, o)
            };
            let (a, oa) = run(&model);
            let mut mirrored = model.clone();
            mirrored.gait.amplitude = -model.gait.amplitude;
            let (b, ob) = run(&mirrored);
            assert_eq!(a.len(), 1501, "every 1 ms grid point from t = 0");
            assert_eq!(a.len(), b.len());
            let mut range = vec![0.0f64; 2 * n];
            for (_, y) in &a {
                for (r, v) in range.iter_mut().zip(y) {
                    *r = r.max(v.abs());
                }
            }
            let mut worst = 0.0f64;
            for ((ta, ya), (tb, yb)) in a.iter().zip(&b) {
                assert_eq!(ta, tb);
                for ((u, v), r) in mirror(ya, n).iter().zip(yb).zip(&range) {
                    worst = worst.max((u - v).abs() / r);
                }
            }
            println!("tol {tol:e} N={links}: worst relative mirror difference {worst:.2e}");
            assert!(
                worst < bound,
                "tol {tol:e} N={links}: mirror differs by {worst:.2e} of the range"
            );
            // The motion is not trivially symmetric by itself, and the
            // forward speed keeps its sign under the mirror.
            assert!(a.last().unwrap().1[0].abs() > 1e-6);
            let (va, vb) = (oa.metrics.mean_vt, ob.metrics.mean_vt);
            assert!(
                va > 0.0 && (va - vb).abs() < bound * va,
                "N={links}: mean_vt {va} vs {vb}"
            );
        }
    }
}
