//! Mirror symmetry: reflecting the start and the gait (α → −α) reflects the
//! whole trajectory (x → −x, θ → −θ, φ → −φ), at every step.

use pamsnake::integration::{simulate_from, Schedule, SimSettings};
use pamsnake::model::{Gait, Model};

fn trajectory(model: &Model, y0: &[f64]) -> Vec<Vec<f64>> {
    let sim = SimSettings {
        duration: 1.5,
        settle: 0.5,
        ..SimSettings::default()
    };
    let schedule = Schedule::new(model, &sim);
    let mut out = Vec::new();
    simulate_from(model, &schedule, y0, |_, _, y, _| out.push(y.to_vec()));
    out
}

#[test]
fn mirrored_start_and_gait_give_the_mirrored_trajectory() {
    for links in [2, 3, 5] {
        let mut model = Model::default();
        model.robot.links = links;
        model.gait = Gait::for_links(links);
        let n = links + 2;
        let mut y0 = vec![0.0; 2 * n];
        y0[0] = 0.01;
        y0[2] = 0.2;
        y0[3] = -0.1;
        y0[n + 2] = 0.5;
        let mirror = |y: &[f64]| -> Vec<f64> {
            y.iter()
                .enumerate()
                .map(|(i, &v)| if i % n == 1 { v } else { -v })
                .collect()
        };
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
