//! The pneumatic actuator (docs/model.md §10) in the whole model: the
//! reference against numbers of an independent implementation, the static
//! joint angle against an independently found root, every lane width bit
//! for bit against the reference, and the scenario rules.

use std::process::Command;

use pamsnake::backends::cpu::{CpuEvaluator, Isa};
use pamsnake::backends::Evaluator;
use pamsnake::integration::{simulate, simulate_stiff, Outcome, Status};
use pamsnake::model::chain::{span, SIDES};
use pamsnake::model::pneumatic::{chain_pneumatic, MuscleParams, P_A};
use pamsnake::model::Actuator;
use pamsnake::scenario::Scenario;

fn pneumatic(links: usize) -> Scenario {
    let mut s = Scenario::with_links(links);
    s.model.actuator = Actuator::Pneumatic;
    s.sim.duration = 4.0;
    s.sim.settle = 1.0;
    s
}

fn ok(o: &Outcome) {
    assert_eq!(o.status, Status::Ok, "{o:?}");
}

/// docs/model.md §10 quotes an independent implementation (Radau, rtol
/// 1e-10; T 4 s, settle 1 s): the paper's module moves at 2.91 mm/s with
/// |φ| ≤ 27°, N = 4 at 51 mm/s, the box's upper corner at 8.44 mm/s
/// swinging to 105°. The quoted digits bound the agreement.
#[test]
fn the_module_and_four_links_move_as_an_independent_implementation_found() {
    // The module, N = 4, and the box corner PD mode's optimiser picks
    // (h1 150, w 15, lm0 80, ls0 25 mm, k 0.04 N/mm, m 0.06 kg), which the
    // independent implementation measured at 8.44 mm/s swinging to 105°.
    let corner = |s: &mut Scenario| {
        let r = &mut s.model.robot;
        (r.h1, r.w, r.lm0, r.ls0, r.h2) = (0.150, 0.015, 0.080, 0.025, 0.0525);
        (r.k, r.m) = (40.0, 0.06);
    };
    for (links, speed_mm_s, digits, at_corner) in [
        (2, 2.91, 0.005, false),
        (4, 51.0, 0.5, false),
        (2, 8.44, 0.005, true),
    ] {
        let mut s = pneumatic(links);
        if at_corner {
            corner(&mut s);
        }
        let mut peak: f64 = 0.0;
        let o = simulate_stiff(&s.model, &s.sim, false, |_, y, _| {
            for phi in &y[3..2 + links] {
                peak = peak.max(phi.abs());
            }
        });
        ok(&o);
        let v = o.metrics.mean_vt * 1000.0;
        assert!(
            // Half a unit in the quoted last digit, plus the 1e-4 the
            // reference may differ from a tight solution.
            (v - speed_mm_s).abs() <= digits + 1e-4 * speed_mm_s,
            "N = {links}: {v} mm/s, the independent implementation {speed_mm_s}"
        );
        let peak = peak.to_degrees();
        if at_corner {
            assert!((peak - 105.0).abs() < 0.5, "the corner swings to {peak}°");
        } else if links == 2 {
            assert!(peak <= 27.5, "|φ| reached {peak}°");
        }
    }
}

/// With the valves held (a 100-s period: the left muscle fills for the
/// first 50 s, the right is vented), the joint settles where the chains'
/// torques balance: the left chain at supply pressure against the right
/// vented one. The root is found here by bisection on the static balance
/// of the chains alone (the module's chain solution is itself checked
/// against a bisection in model::pneumatic's tests).
#[test]
fn a_held_valve_settles_the_joint_at_the_static_balance() {
    let mut s = pneumatic(2);
    s.model.gait.omega = 2.0 * std::f64::consts::PI * 0.01;
    // Without friction (which near rest would only let the joint creep
    // there over hours) the joint damping settles it within a second.
    s.model.ground.mu_n = 0.0;
    s.model.ground.mu_f = 0.0;
    s.model.ground.mu_b = 0.0;
    s.sim.duration = 20.0;
    s.sim.settle = 19.0;
    let mut last = Vec::new();
    let o = simulate_stiff(&s.model, &s.sim, false, |_, y, _| last = y.to_vec());
    ok(&o);
    let phi_end = last[3];
    let r = &s.model.robot;
    let a = &s.model.pneumatic;
    let muscle = MuscleParams::of(&a.muscle(r.lm0));
    let supply = P_A + a.supply;
    // Q_φ = −Σ T_s ∂d_s/∂φ: the left muscle at supply, the right vented.
    let torque = |phi: f64| {
        let (sin, cos) = phi.sin_cos();
        SIDES
            .iter()
            .zip([P_A, supply])
            .map(|(&side, p)| {
                let (d, dd) = span(side, sin, cos, r.w, r.h2);
                -chain_pneumatic(d, p, r.k, r.ls0, &muscle).tension * dd
            })
            .sum::<f64>()
    };
    let (mut lo, mut hi) = (0.0, 1.0);
    assert!(torque(lo) > 0.0 && torque(hi) < 0.0, "no sign change");
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if torque(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let root = 0.5 * (lo + hi);
    assert!(
        (phi_end - root).abs() < 1e-4,
        "the joint rests at {phi_end} rad, the static balance is at {root} rad"
    );
    // Both pressures are where the valves hold them.
    let p = &last[2 * r.dofs()..];
    assert!((p[1] - supply).abs() < 1.0, "left muscle at {} Pa", p[1]);
    assert!((p[0] - P_A).abs() < 1.0, "right muscle at {} Pa", p[0]);
}

/// Every lane width the CPU runs gives the scalar reference's bits, over
/// pneumatic designs of two link counts and other muscles, valves, supply
/// and schedules, on one and two threads.
#[test]
fn every_lane_width_gives_the_references_bits_in_pneumatic_mode() {
    let mut batch = Vec::new();
    for i in 0..12 {
        let mut s = pneumatic([2, 3][i % 2]);
        s.sim.duration = 1.2;
        s.sim.settle = 0.4;
        let x = i as f64 / 11.0;
        s.model.pneumatic.r0 = (4.0 + 3.0 * x) / 1000.0;
        s.model.pneumatic.supply = (150.0 + 300.0 * x) * 1000.0;
        s.model.pneumatic.conductance = (0.05 + 0.4 * (1.0 - x)) / 1e8;
        s.model.pneumatic.duty = 0.35 + 0.3 * x;
        s.model.robot.k = (0.2 + 0.6 * x) * 1000.0;
        batch.push(s);
    }
    // A PD design in the same batch goes its own way.
    batch.push(Scenario::with_links(2));
    let want: Vec<Outcome> = batch.iter().map(|s| simulate(&s.model, &s.sim)).collect();
    for o in &want {
        ok(o);
    }
    for isa in Isa::supported() {
        for threads in [1, 2] {
            let got = CpuEvaluator::new(Some(threads), isa)
                .evaluate(&batch, &mut |_| {})
                .unwrap();
            for (i, (g, w)) in got.iter().zip(&want).enumerate() {
                let bits = |o: &Outcome| o.metrics.values().map(f64::to_bits);
                assert!(
                    g.status == w.status && g.stats == w.stats && bits(g) == bits(w),
                    "{isa}, {threads} thread(s): design {i} differs\n{g:?}\n{w:?}"
                );
            }
        }
    }
}

/// RK4 at a small step and the stiff integrator agree on a pneumatic design
/// (ε raised so that RK4 is affordable): two integrators, one model.
#[test]
fn rk4_and_the_stiff_integrator_agree_in_pneumatic_mode() {
    let mut s = pneumatic(2);
    s.model.ground.eps = 1e-3;
    s.sim.duration = 1.5;
    s.sim.settle = 0.5;
    let stiff = simulate(&s.model, &s.sim);
    s.sim.integrator = pamsnake::integration::Integrator::Rk4;
    s.sim.dt = pamsnake::integration::StepRule::Fixed(2e-5);
    s.sim.sample_s = 2e-5;
    let rk4 = simulate(&s.model, &s.sim);
    ok(&stiff);
    ok(&rk4);
    let (a, b) = (stiff.metrics.mean_vt, rk4.metrics.mean_vt);
    assert!(
        (a - b).abs() <= 1e-3 * a.abs().max(1e-4),
        "stiff {a} m/s, rk4 {b} m/s"
    );
    let (a, b) = (stiff.metrics.max_tension, rk4.metrics.max_tension);
    assert!((a - b).abs() <= 1e-3 * a, "max tension: stiff {a}, rk4 {b}");
}

fn pamsnake(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_pamsnake"))
        .args(args)
        .output()
        .unwrap()
}

/// Exit 2 and a message containing `wanted`.
fn refused(args: &[&str], wanted: &str) {
    let o = pamsnake(args);
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {e}");
    assert!(e.contains(wanted), "{args:?}: {wanted:?} not in {e}");
}

#[test]
fn keys_of_the_other_actuator_and_values_that_break_the_model_are_refused() {
    let air = "actuator.kind=\"pneumatic\"";
    refused(
        &["simulate", "--set", "muscle.r0_mm=6"],
        "`muscle.r0_mm` is read only with `actuator.kind = \"pneumatic\"`",
    );
    refused(
        &["simulate", "--set", "valve.supply_kpa=200"],
        "this scenario's actuator is \"pd\"",
    );
    refused(
        &[
            "simulate",
            "--set",
            air,
            "--set",
            "control.kp_nm_per_rad=10",
        ],
        "`control.kp_nm_per_rad` is read only with `actuator.kind = \"pd\"`",
    );
    refused(
        &["simulate", "--set", air, "--set", "gait.amplitude_deg=10"],
        "read only with `actuator.kind = \"pd\"`",
    );
    refused(
        &["simulate", "--set", air, "--set", "muscle.braid_deg=60"],
        "does not contract",
    );
    refused(
        &["simulate", "--set", air, "--set", "valve.supply_kpa=0"],
        "`valve.supply_kpa` must be positive",
    );
    refused(
        &["simulate", "--set", air, "--set", "valve.dead_ml=-1"],
        "`valve.dead_ml` must be positive",
    );
    refused(
        &["simulate", "--set", air, "--set", "valve.switch_ms=1500"],
        "does not fit the schedule",
    );
    refused(
        &["simulate", "--set", air, "--set", "gait.duty=1"],
        "`gait.duty` must lie in (0, 1)",
    );
}

#[test]
fn a_pneumatic_trajectory_carries_pressure_contraction_and_valve() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("t.csv");
    let o = pamsnake(&[
        "simulate",
        "--set",
        "actuator.kind=\"pneumatic\"",
        "--set",
        "sim.duration_s=1",
        "--set",
        "sim.settle_s=0.5",
        "--trajectory",
        csv.to_str().unwrap(),
        "--every",
        "10",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut r = csv::Reader::from_path(&csv).unwrap();
    let h = r.headers().unwrap().clone();
    let col = |n: &str| {
        h.iter()
            .position(|c| c == n)
            .unwrap_or_else(|| panic!("{n} in {h:?}"))
    };
    let (p, u) = (col("p1L_kpa"), col("u1L"));
    let rows: Vec<csv::StringRecord> = r.records().map(Result::unwrap).collect();
    let num = |rec: &csv::StringRecord, c: usize| rec[c].parse::<f64>().unwrap();
    // The left valve fills from t = 0: its pressure climbs toward 300 kPa gauge.
    let peak = rows.iter().map(|x| num(x, p)).fold(0.0, f64::max);
    assert!(
        peak > 50.0 && peak <= 300.0 + 1e-9,
        "left gauge peak {peak} kPa"
    );
    assert!(rows.iter().all(|x| (0.0..=1.0).contains(&num(x, u))));
    assert_eq!(num(&rows[0], p), 0.0);
}

/// At the defaults every metric is within 1e-4 (relative; speeds against a
/// 1e-3 mm/s floor; the saturated share absolute, 2e-3) of a tight
/// solution of the same model (rtol, atol 1e-10), for N = 2 and 4, and for
/// the slowest valve at the highest supply of the pneumatic studies.
#[test]
fn every_metric_is_within_1e_4_of_a_tight_run_in_pneumatic_mode() {
    let mut designs = vec![pneumatic(2), pneumatic(4)];
    let mut slow = pneumatic(2);
    slow.model.pneumatic.conductance = 0.02 / 1e8;
    slow.model.pneumatic.supply = 600e3;
    designs.push(slow);
    for s in designs {
        let a = simulate(&s.model, &s.sim);
        let mut tight = s.sim;
        tight.rtol = 1e-10;
        tight.atol = 1e-10;
        tight.max_steps = 1_000_000_000;
        let r = simulate(&s.model, &tight);
        ok(&a);
        ok(&r);
        assert!(r.stats.steps > 2 * a.stats.steps, "{:?}", r.stats);
        for m in &pamsnake::metrics::METRICS {
            let (x, y) = ((m.get)(&a.metrics), (m.get)(&r.metrics));
            let (err, bound) = match (m.name, m.unit) {
                ("saturated_fraction", _) => ((x - y).abs(), 2e-3),
                (_, "mm/s") => ((x - y).abs() / y.abs().max(1e-6), 1e-4),
                _ => ((x - y).abs() / y.abs().max(f64::MIN_POSITIVE), 1e-4),
            };
            assert!(
                err <= bound,
                "N = {} C = {:.3} supply {} kPa: {} off by {err:.2e}: {x} vs {y}",
                s.model.robot.links,
                s.model.pneumatic.conductance * 1e8,
                s.model.pneumatic.supply / 1e3,
                m.name
            );
        }
    }
}

/// At rest each muscle is at P_a on its chain's case boundary, where ṗ
/// jumps (on the stop ε_p = 0; once pressurised the muscle contracts as it
/// fills and ṗ drops ~300×). The linearisation's ∂ṗ/∂p must be the slope
/// inside the rest state's case, not the jump's difference quotient
/// (−5.6e8 /s here), which made Newton accept its first, vanishing update
/// and the first step inject 45 Pa of air (a slow design's mean_vt off
/// 29%). Closed forms: the right muscle fills choked from the supply
/// (P_a/P_s < b_c), so ṁ and ṗ do not depend on p; the left one is vented,
/// on the laminar end of ψ, `∂ṁ/∂p = −C ρ0 ψ(0.999)/0.001`, and
/// `∂ṗ/∂p = n R T0 ∂ṁ/∂p / (A0 lm0 + V_dead)`.
#[test]
fn pressure_slopes_at_rest_are_taken_inside_the_chains_case() {
    use pamsnake::model::pneumatic::{psi, LAMINAR_RATIO, RHO0, R_AIR, T0};
    use pamsnake::model::Dynamics;
    let s = pneumatic(2);
    let a = &s.model.pneumatic;
    let n = 4;
    let mut y = vec![0.0; 2 * n];
    y.extend([P_A, P_A]);
    let mut dy = vec![0.0; y.len()];
    let mut dynamics = Dynamics::<f64>::new(&s.model);
    assert!(dynamics.linearise(0.0, &y, &mut dy));
    let scale = dy[2 * n] / P_A;
    assert!(
        scale > 10.0,
        "the right valve fills at rest: ṗ = {}",
        dy[2 * n]
    );
    let right = dynamics.lin.air[0].pressure;
    assert!(right.abs() <= 1e-9 * scale, "right: ∂ṗ/∂p = {right:e}");
    let area = std::f64::consts::PI * a.r0 * a.r0;
    let volume = area * s.model.robot.lm0 + a.dead_volume;
    let slope =
        -(a.conductance * RHO0 * psi(LAMINAR_RATIO, a.critical_ratio)) / (1.0 - LAMINAR_RATIO);
    let expected = a.polytropic * R_AIR * T0 * slope / volume;
    let left = dynamics.lin.air[1].pressure;
    assert!(
        (left - expected).abs() <= 1e-6 * expected.abs(),
        "left: ∂ṗ/∂p = {left:e}, closed form {expected:e}"
    );
}

/// Away from the defaults, at the default tolerance: 30 random designs of
/// the pneumatic studies' box (N = 2 and 4, 2 s; `random_batch_of`, seed
/// 2026) against the same designs at rtol = atol = 1e-9. Measured: mean_vt
/// within 4.1e-3 on all, beyond 1e-3 on one, beyond 1e-4 on 7 (before ṗ's
/// slopes stayed inside the chain's case: 0.29, 4 and 14). What remains is
/// the start: the state leaves the stop's case in the first step, whose
/// error the controller bounds to about the tolerance (~1 Pa), and a slow
/// design's heading remembers it (1 Pa of initial air moves design 24's
/// mean_vt by 3.8e-3; docs/model.md §10).
#[test]
fn random_pneumatic_designs_are_near_a_tight_run_at_the_default_tolerance() {
    use pamsnake::backends::check::random_batch_of;
    let mut batch = random_batch_of(2026, 30, &[2, 4], 2.0, &[Actuator::Pneumatic]);
    for s in &mut batch {
        s.sim.max_steps = 10_000_000;
    }
    let mut cpu = CpuEvaluator::new(None, Isa::widest());
    let loose = cpu.evaluate(&batch, &mut |_| {}).unwrap();
    for s in &mut batch {
        (s.sim.rtol, s.sim.atol) = (1e-9, 1e-9);
    }
    let tight = cpu.evaluate(&batch, &mut |_| {}).unwrap();
    let mut errors: Vec<f64> = loose
        .iter()
        .zip(&tight)
        .map(|(a, r)| {
            ok(a);
            ok(r);
            (a.metrics.mean_vt - r.metrics.mean_vt).abs() / r.metrics.mean_vt.abs()
        })
        .collect();
    errors.sort_by(f64::total_cmp);
    let shown: Vec<String> = errors.iter().map(|e| format!("{e:.1e}")).collect();
    eprintln!("mean_vt's relative errors, sorted: {}", shown.join(" "));
    assert!(errors[29] <= 1e-2, "worst {:e}", errors[29]);
    assert!(errors[27] <= 1e-3, "third worst {:e}", errors[27]);
    assert!(errors[20] <= 1e-4, "tenth worst {:e}", errors[20]);
}
