//! The muscle–spring chain of docs/model.md §2: span and slope against anchors
//! built from link frames, the tension clamp, and all four states in one run.

use std::collections::HashSet;

use pamsnake::integration::{simulate_stiff, SimSettings};
use pamsnake::model::chain::{self, anchors, limit_tension, passive_tension, resolve, SIDES};
use pamsnake::model::{ChainState, Model, Params, Robot};

#[test]
fn span_and_slope_match_the_anchor_points() {
    let robot = Robot::default();
    for &s in &SIDES {
        for i in -40..=40 {
            let phi = i as f64 * 0.025; // ±1 rad
            let theta1 = 0.3;
            let (a, b) = anchors(&robot, s, [0.01, -0.02], theta1, theta1 + phi);
            let from_points = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
            let (d, dd) = chain::span(s, phi.sin(), phi.cos(), robot.w, robot.h2);
            assert!(
                (d - from_points).abs() < 1e-15,
                "d({phi}) = {d} vs {from_points}"
            );
            let h = 1e-6;
            let dp = chain::span(s, (phi + h).sin(), (phi + h).cos(), robot.w, robot.h2).0;
            let dm = chain::span(s, (phi - h).sin(), (phi - h).cos(), robot.w, robot.h2).0;
            assert!((dd - (dp - dm) / (2.0 * h)).abs() < 1e-8, "d'({phi})");
        }
    }
    // At φ = 0 both chains span 2 h2, and the slope is s·w.
    let (d, dd) = chain::span(1.0, 0.0, 1.0, robot.w, robot.h2);
    assert!((d - 2.0 * robot.h2).abs() < 1e-16 && (dd - robot.w).abs() < 1e-16);
}

#[test]
fn tension_is_clamped_between_passive_and_limit() {
    let model = Model::default();
    let (r, p) = (&model.robot, Params::of(&model));
    let rest = r.lm0 + r.ls0;
    // A passive chain: the controller does not activate it (its command is
    // then ignored).
    let passive = |d: f64| resolve(&p, d, 0.02, false, 0.0);
    let active = |d: f64, cmd: f64| resolve(&p, d, 0.02, true, cmd);
    // Slack below rest length, passive above it.
    assert_eq!(passive(rest - 1e-3).state(), ChainState::Slack);
    let taut = passive(rest + 2e-3);
    assert_eq!(taut.state(), ChainState::Passive);
    assert!(!taut.activated && !taut.contracting && !taut.limit);
    assert!((taut.tension - r.k * 2e-3).abs() < 1e-12);
    // An unactivated chain ignores whatever command it is handed.
    let ignored = resolve(&p, rest + 2e-3, 0.02, false, 100.0);
    assert_eq!(
        (ignored.state(), ignored.tension),
        (ChainState::Passive, taut.tension)
    );
    let d = rest + 1e-3;
    let (lo, hi) = (passive_tension(&p, d), limit_tension(&p, d));
    assert!(lo < hi);
    let small = active(d, 0.5 * lo);
    assert_eq!((small.state(), small.tension), (ChainState::Passive, lo));
    assert!(small.activated && !small.contracting);
    assert_eq!(small.contraction(&p), 0.0);
    let mid = active(d, 0.5 * (lo + hi));
    assert_eq!(
        (mid.state(), mid.tension),
        (ChainState::Active, 0.5 * (lo + hi))
    );
    assert!(mid.contracting && !mid.limit);
    let big = active(d, 10.0 * hi);
    assert_eq!((big.state(), big.tension), (ChainState::Limit, hi));
    assert!(big.contracting && big.limit);
    // At the limit the muscle is exactly (1 − κ) lm0 long.
    let (lm, ls) = big.lengths(&p);
    assert!(
        (lm - (1.0 - r.contraction_limit) * r.lm0).abs() < 1e-15 && (lm + ls - d).abs() < 1e-15
    );
    assert!((big.contraction(&p) - r.contraction_limit).abs() < 1e-12);
    // An active chain too short to pull even at the limit is slack.
    let short = active((1.0 - r.contraction_limit) * r.lm0 + r.ls0 - 1e-4, 5.0);
    assert_eq!((short.state(), short.tension), (ChainState::Slack, 0.0));
    assert!(!short.contracting && !short.limit);
}

#[test]
fn one_run_reaches_all_four_states() {
    let model = Model::default();
    let sim = SimSettings {
        duration: 4.0,
        settle: 1.0,
        ..SimSettings::default()
    };
    let mut seen = HashSet::new();
    // Every grid point from t = 0 (1 ms apart), with the stiff default.
    let o = simulate_stiff(&model, &sim, true, |_, _, d| {
        for sides in &d.probe.chains {
            for side in sides {
                seen.insert(side.state());
            }
        }
    });
    assert!(o.status.is_ok(), "{:?}", o.status);
    for state in [
        ChainState::Slack,
        ChainState::Passive,
        ChainState::Active,
        ChainState::Limit,
    ] {
        assert!(
            seen.contains(&state),
            "state {state:?} never reached; saw {seen:?}"
        );
    }
}
