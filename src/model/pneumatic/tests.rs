//! Tests of docs/model.md §10, each against an independent closed form:
//! the chain's cases against a bisection on G written out from the
//! formulas, the force against virtual work, ε's derivatives against finite
//! differences, a sealed muscle against p V^n = const, choked filling and
//! venting against their line and exponential, and the lanes against f64
//! bit for bit.

use super::*;
use crate::real::Lanes;
use std::f64::consts::PI;

const K: f64 = 464.0;
const LS0: f64 = 0.015;

fn params(m: &Muscle) -> MuscleParams<f64> {
    MuscleParams::of(m)
}

/// The muscle's force written out from the formulas, independently of
/// the module: `A0 (p − P_a)⁺ (3 cot²θ0 (1 − k_e ε)² − csc²θ0)`.
fn force_direct(m: &Muscle, p: f64, eps: f64) -> f64 {
    let a = 3.0 * m.theta0.cos().powi(2) / m.theta0.sin().powi(2);
    let b = 1.0 / m.theta0.sin().powi(2);
    PI * m.r0.powi(2) * (p - P_A).max(0.0) * (a * (1.0 - m.k_e * eps).powi(2) - b)
}

/// Root of a decreasing function on [lo, hi] by bisection.
fn bisect(f: impl Fn(f64) -> f64, mut lo: f64, mut hi: f64) -> f64 {
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if f(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// ε* as the zero of the force at a high pressure, by bisection.
fn free_direct(m: &Muscle) -> f64 {
    bisect(|e| force_direct(m, P_A + 1e5, e), 0.0, 1.0 / m.k_e)
}

/// (T, ε, case) of a chain from §10's cases, the root by bisection on G.
fn chain_direct(m: &Muscle, d: f64, p: f64) -> (f64, f64, usize) {
    let dcap = d - m.lm0 - LS0;
    let free = free_direct(m);
    if K * dcap >= force_direct(m, p, 0.0) {
        (K * dcap.max(0.0), 0.0, 0)
    } else if dcap + m.lm0 * free <= 0.0 {
        (0.0, free, 1)
    } else {
        let g = |e: f64| force_direct(m, p, e) - K * (dcap + m.lm0 * e);
        let e = bisect(g, 0.0, free);
        (K * (dcap + m.lm0 * e), e, 2)
    }
}

#[test]
fn the_three_chain_cases_match_a_bisection_on_g() {
    let m = Muscle::default();
    let mp = params(&m);
    let mut seen = [0; 3];
    for p in [P_A - 1e3, P_A, P_A + 1e3, P_A + 5e4, P_A + 3e5] {
        for i in 0..=200 {
            let dcap = -0.03 + 0.04 * i as f64 / 200.0;
            let d = m.lm0 + LS0 + dcap;
            let (t, eps, case) = chain_direct(&m, d, p);
            seen[case] += 1;
            let c = chain_pneumatic(d, p, K, LS0, &mp);
            let scale = K * m.lm0;
            assert!(
                (c.tension - t).abs() <= 1e-10 * scale && (c.eps - eps).abs() <= 1e-12,
                "p={p} D={dcap}: T {} vs {t}, ε {} vs {eps}",
                c.tension,
                c.eps
            );
            assert_eq!(c.on_stop, case == 0, "p={p} D={dcap}");
            assert_eq!(c.out_of_stroke, case == 1, "p={p} D={dcap}");
            let vented = p <= P_A && case == 2;
            let want = if case == 1 || vented || t <= 0.0 {
                ChainState::Slack
            } else if case == 0 {
                ChainState::Passive
            } else {
                ChainState::Active
            };
            assert_eq!(c.state(), want, "p={p} D={dcap}: T={}", c.tension);
            if vented {
                // A vented muscle takes up the slack: ε = −D/lm0, T = 0.
                assert_eq!(c.tension, 0.0);
                assert!((c.eps + dcap / m.lm0).abs() < 1e-14);
            }
        }
    }
    assert!(seen.iter().all(|&n| n > 0), "cases seen: {seen:?}");
}

#[test]
fn tension_is_continuous_across_the_case_boundaries() {
    let m = Muscle::default();
    let mp = params(&m);
    let at = |dcap: f64, p: f64| chain_pneumatic(m.lm0 + LS0 + dcap, p, K, LS0, &mp);
    for p in [P_A + 1e3, P_A + 2e4, P_A + 3e5] {
        // On the stop above k D = F_m(p, 0), the root below.
        let stop = force_direct(&m, p, 0.0) / K;
        let (above, below) = (at(stop * (1.0 + 1e-12), p), at(stop * (1.0 - 1e-12), p));
        assert!(above.on_stop && !below.on_stop, "p={p}");
        let rel = (above.tension - below.tension).abs() / above.tension;
        assert!(rel < 1e-9, "p={p}: stop boundary {rel:e}");
        // Out of stroke below D = −lm0 ε*, the root above.
        let end = -m.lm0 * free_direct(&m);
        let delta = 1e-12 * m.lm0;
        let (inside, outside) = (at(end + delta, p), at(end - delta, p));
        assert!(outside.out_of_stroke && !inside.out_of_stroke, "p={p}");
        assert_eq!(outside.tension, 0.0);
        assert!(
            inside.tension < 1e-9 * K * m.lm0,
            "p={p}: {}",
            inside.tension
        );
        assert!((inside.eps - outside.eps).abs() < 1e-9, "p={p}");
        // Everywhere between: 0 ≤ dT/dD ≤ k, so no step jumps by more.
        let (n, lo, hi) = (20_000, end - 0.002, stop + 0.002);
        let step = (hi - lo) / n as f64;
        let mut last = at(lo, p).tension;
        for i in 1..=n {
            let t = at(lo + step * i as f64, p).tension;
            assert!(
                t >= last && t - last <= K * step * (1.0 + 1e-6),
                "p={p} i={i}"
            );
            last = t;
        }
    }
}

#[test]
fn force_is_pressure_times_volume_per_length_at_ke_one() {
    // Virtual work: F dL_shortening = (p − P_a) dV, so F = −(p − P_a) dV/dL
    // with L = lm0 (1 − ε) and V(L) = A0 (L − L³ cos²θ0 / lm0²) / sin²θ0.
    for deg in [10.0, 20.0, 25.0, 35.0, 45.0, 54.0] {
        let m = Muscle {
            k_e: 1.0,
            theta0: f64::to_radians(deg),
            ..Muscle::default()
        };
        let mp = params(&m);
        let (s2, c2, a0) = (m.theta0.sin().powi(2), m.theta0.cos().powi(2), m.area());
        let p = P_A + 2.5e5;
        for i in 0..=10 {
            let eps = m.free_contraction() * i as f64 / 10.0;
            let l = m.lm0 * (1.0 - eps);
            let dv_dl = a0 * (1.0 - 3.0 * l * l * c2 / (m.lm0 * m.lm0)) / s2;
            let scale = a0 * (p - P_A) * (mp.a + mp.b);
            let f = muscle_force(&mp, p, eps);
            assert!(
                (f + (p - P_A) * dv_dl).abs() <= 1e-12 * scale,
                "θ0={deg} ε={eps}: {f} vs {}",
                -(p - P_A) * dv_dl
            );
            // The module's slope is −lm0 dV/dL, and the volume's derivative.
            let slope = muscle_volume_slope(&mp, eps);
            assert!((slope + m.lm0 * dv_dl).abs() <= 1e-12 * a0 * m.lm0 / s2);
            let h = 1e-6;
            let fd = (muscle_volume(&mp, eps + h) - muscle_volume(&mp, eps - h)) / (2.0 * h);
            assert!(
                (fd - slope).abs() <= 1e-8 * a0 * m.lm0 / s2,
                "θ0={deg} ε={eps}"
            );
        }
        let v0 = muscle_volume(&mp, 0.0);
        assert!((v0 - a0 * m.lm0).abs() <= 1e-13 * a0 * m.lm0);
    }
}

#[test]
fn contraction_derivatives_match_finite_differences() {
    for m in [
        Muscle::default(),
        Muscle {
            theta0: 0.6,
            k_e: 1.0,
            r0: 0.007,
            lm0: 0.05,
        },
    ] {
        let mp = params(&m);
        let eps = |d: f64, p: f64| chain_pneumatic(d, p, K, LS0, &mp).eps;
        let mut checked = 0;
        for p in [P_A + 5e3, P_A + 5e4, P_A + 3e5] {
            for dcap in [-0.015, -0.008, -0.002, 0.0, 0.004] {
                let d = m.lm0 + LS0 + dcap;
                let c = chain_pneumatic(d, p, K, LS0, &mp);
                if !c.active || c.eps > 0.98 * mp.eps_star {
                    continue;
                }
                let (hd, hp) = (1e-6, 1.0);
                let fd_d = (eps(d + hd, p) - eps(d - hd, p)) / (2.0 * hd);
                let fd_p = (eps(d, p + hp) - eps(d, p - hp)) / (2.0 * hp);
                assert!(
                    (c.eps_d - fd_d).abs() <= 1e-6 * fd_d.abs(),
                    "p={p} D={dcap}: ε_d {} vs {fd_d}",
                    c.eps_d
                );
                assert!(
                    (c.eps_p - fd_p).abs() <= 1e-6 * fd_p.abs(),
                    "p={p} D={dcap}: ε_p {} vs {fd_p}",
                    c.eps_p
                );
                checked += 1;
            }
        }
        assert!(checked >= 10, "{checked} points checked");
        // On the stop and out of stroke ε does not move.
        for dcap in [0.5, -0.05] {
            let c = chain_pneumatic(m.lm0 + LS0 + dcap, P_A + 1e4, K, LS0, &mp);
            assert!(c.on_stop || c.out_of_stroke);
            assert_eq!((c.eps_d, c.eps_p), (0.0, 0.0));
        }
        // Vented and slack: ε = −D/lm0 follows d and not p.
        let c = chain_pneumatic(m.lm0 + LS0 - 0.005, P_A, K, LS0, &mp);
        assert!((c.eps_d + 1.0 / m.lm0).abs() < 1e-12 / m.lm0 && c.eps_p == 0.0);
    }
}

#[test]
fn a_sealed_muscle_keeps_p_v_to_the_n() {
    let m = Muscle::default();
    let mp = params(&m);
    let n = POLYTROPIC_INDEX;
    let (amp, omega) = (0.008, 2.0 * TAU);
    let span = |t: f64| {
        let (s, c) = (omega * t).sin_cos();
        (m.lm0 + LS0 + amp * s, amp * omega * c)
    };
    let volume = |d: f64, p: f64| {
        let c = chain_pneumatic(d, p, K, LS0, &mp);
        (c, muscle_volume(&mp, c.eps) + DEAD_VOLUME)
    };
    let rate = |t: f64, p: f64| {
        let (d, ddot) = span(t);
        let (c, v) = volume(d, p);
        assert!(c.active, "t={t}: the chain left the active range");
        let slope = muscle_volume_slope(&mp, c.eps);
        pressure_rate(p, 0.0, v, slope, c.eps_d, c.eps_p, ddot, n).0
    };
    let invariant = |t: f64, p: f64| p * volume(span(t).0, p).1.powf(n);
    // A soft muscle (low gauge pressure) so that ε, V and p swing wide.
    let (mut t, mut p, dt) = (0.0, P_A + 4e4, 1e-4);
    let start = invariant(t, p);
    let (mut pmin, mut pmax, mut worst) = (p, p, 0.0f64);
    for _ in 0..10_000 {
        let k1 = rate(t, p);
        let k2 = rate(t + 0.5 * dt, p + 0.5 * dt * k1);
        let k3 = rate(t + 0.5 * dt, p + 0.5 * dt * k2);
        let k4 = rate(t + dt, p + dt * k3);
        p += dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
        t += dt;
        let drift = (invariant(t, p) / start - 1.0).abs();
        assert!(drift < 1e-8, "t={t}: p V^n drifted by {drift:e}");
        worst = worst.max(drift);
        (pmin, pmax) = (pmin.min(p), pmax.max(p));
    }
    // The volume really changed: the test would see a wrong ε_d or ε_p.
    eprintln!("sealed: p in [{pmin:.0}, {pmax:.0}] Pa, p V^n within {worst:e}");
    assert!(pmax / pmin > 1.05, "p swung only {pmin}..{pmax} Pa");
}

/// RK4 steps of ṗ(p) from p0; calls `check(t, p)` after each.
fn rk4(f: impl Fn(f64) -> f64, p0: f64, dt: f64, steps: usize, mut check: impl FnMut(f64, f64)) {
    let mut p = p0;
    for i in 1..=steps {
        let k1 = f(p);
        let k2 = f(p + 0.5 * dt * k1);
        let k3 = f(p + 0.5 * dt * k2);
        let k4 = f(p + dt * k3);
        p += dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
        check(i as f64 * dt, p);
    }
}

#[test]
fn a_fixed_volume_fills_linearly_while_choked_then_settles_at_the_supply() {
    let mp = params(&Muscle::default());
    let v = muscle_volume(&mp, 0.0) + DEAD_VOLUME;
    let (ps, c, bc) = (P_A + SUPPLY_GAUGE_PA, CONDUCTANCE, CRITICAL_RATIO);
    assert!(P_A / ps < bc, "the test needs choked filling from P_a");
    for n in [1.0, POLYTROPIC_INDEX] {
        // ṗ of the fixed volume V whose valve weighs the supply u.
        let rate_at = |u: f64, p: f64| {
            let mdot = valve_flow(u, p, ps, c, bc).mdot;
            pressure_rate(p, mdot, v, 0.0, 0.0, 0.0, 0.0, n).0
        };
        let fill = |p: f64| rate_at(1.0, p);
        // Choked: ṁ = C ρ0 P_s, so ṗ = n R T0 C ρ0 P_s / V, a straight line.
        let slope = n * R_AIR * T0 * c * RHO0 * ps / v;
        let (mut last, mut choked, mut settled) = (P_A, 0, f64::NAN);
        rk4(fill, P_A, 1e-5, 30_000, |t, p| {
            if p <= bc * ps {
                let line = P_A + slope * t;
                assert!((p - line).abs() <= 1e-12 * ps, "n={n} t={t}: {p} vs {line}");
                choked += 1;
            }
            assert!(p >= last && p <= ps, "n={n} t={t}: {last} → {p}");
            (last, settled) = (p, p);
        });
        assert!(choked > 100, "n={n}: {choked} choked steps");
        assert!(ps - settled < 1e-6 * ps, "n={n}: ends at {settled}");

        // Venting through the exhaust, choked while P_a/p ≤ b_c:
        // ṁ = −C ρ0 p, so p = P_s exp(−n R T0 C ρ0 t / V).
        let vent = |p: f64| rate_at(0.0, p);
        let rate = n * R_AIR * T0 * c * RHO0 / v;
        let (mut last, mut choked, mut settled) = (ps, 0, f64::NAN);
        rk4(vent, ps, 1e-5, 30_000, |t, p| {
            if P_A / p <= bc {
                let curve = ps * (-rate * t).exp();
                assert!(
                    (p - curve).abs() <= 1e-10 * ps,
                    "n={n} t={t}: {p} vs {curve}"
                );
                choked += 1;
            }
            assert!(p <= last && p >= P_A, "n={n} t={t}: {last} → {p}");
            (last, settled) = (p, p);
        });
        assert!(choked > 100, "n={n}: {choked} choked venting steps");
        assert!(settled - P_A < 1e-6 * P_A, "n={n}: vents to {settled}");
    }
}

#[test]
fn flow_function_and_flow_directions() {
    for bc in [0.0, 0.3, 0.528] {
        let d = 1e-9;
        assert_eq!(psi(bc - d, bc), 1.0);
        assert!(1.0 - psi(bc + d, bc) < 1e-12, "b_c={bc}");
        let (below, above) = (psi(LAMINAR_RATIO - d, bc), psi(LAMINAR_RATIO + d, bc));
        assert!((below - above).abs() < 1e-6, "b_c={bc}: {below} vs {above}");
        assert_eq!(psi(1.0, bc), 0.0);
        assert_eq!(psi(1.5, bc), 0.0);
        // The ellipse, independently: ψ² + ((r − b_c)/(1 − b_c))² = 1.
        for r in [0.4, 0.6, 0.9, 0.99].into_iter().filter(|&r| r > bc) {
            let e = ((r - bc) / (1.0 - bc)).powi(2);
            assert!((psi(r, bc).powi(2) + e - 1.0).abs() < 1e-14, "r={r}");
        }
        // Linear beyond 0.999: halfway to 1 it is half ψ(0.999).
        let half = psi(0.5 * (LAMINAR_RATIO + 1.0), bc);
        assert!((half - 0.5 * psi(LAMINAR_RATIO, bc)).abs() < 1e-9);
    }
    let (c, bc) = (CONDUCTANCE, CRITICAL_RATIO);
    let ps = P_A + SUPPLY_GAUGE_PA;
    for (a, b) in [(ps, P_A), (2e5, 1.9e5), (P_A, P_A * 1.0005)] {
        assert_eq!(mass_flow(a, b, c, bc), -mass_flow(b, a, c, bc));
        assert!((mass_flow(a, b, c, bc) > 0.0) == (a > b));
    }
    assert_eq!(mass_flow(2e5, 2e5, c, bc), 0.0);
    // Filling draws from the supply; exhausting returns nothing to it.
    let p = 2e5;
    assert!(valve_flow(1.0, p, ps, c, bc).mdot > 0.0 && valve_flow(0.0, p, ps, c, bc).mdot < 0.0);
    assert_eq!(valve_flow(1.0, p, ps, c, bc).drawn, mass_flow(ps, p, c, bc));
    assert_eq!(valve_flow(0.7, ps + 1e4, ps, c, bc).drawn, 0.0);
    assert_eq!(valve_flow(0.0, p, ps, c, bc).drawn, 0.0);
    let choked = mass_flow(ps, P_A, c, bc);
    assert!((choked - c * RHO0 * ps).abs() <= 1e-15 * choked);
    // Isothermal exergy: ∫ from P_a to P_s of R T0 / p dp, by the midpoint rule.
    let n = 100_000;
    let h = (ps - P_A) / n as f64;
    let integral: f64 = (0..n)
        .map(|i| R_AIR * T0 / (P_A + h * (i as f64 + 0.5)) * h)
        .sum();
    assert!((exergy_per_kg(ps) - integral).abs() < 1e-8 * integral);
}

#[test]
fn valve_commands_are_continuous_and_follow_the_schedule() {
    let omega = PI;
    for duty in [0.5, 0.3, 0.8] {
        let w = omega * SWITCH_S;
        validate_schedule(duty, w).unwrap();
        let step = w / 200.0;
        let n = (4.0 * TAU / step) as usize;
        let mut last = valve_commands(-2.0 * TAU, duty, w);
        for i in 1..=n {
            let u = valve_commands(-2.0 * TAU + step * i as f64, duty, w);
            for s in 0..2 {
                let jump = (u[s] - last[s]).abs();
                // S' ≤ 3/2, so a step of w/200 moves u by at most 0.0075.
                assert!(jump <= 1.5 / 200.0 + 1e-12, "duty={duty} i={i}: {jump}");
                assert!((0.0..=1.0).contains(&u[s]));
            }
            last = u;
        }
        for (s, start) in [(0, PI), (1, 0.0)] {
            for period in [-3.0, 0.0, 1.0, 7.0] {
                let base = start + period * TAU;
                let u = |x: f64| valve_commands(base + x, duty, w)[s];
                assert_eq!(u(PI * duty), 1.0, "mid-interval");
                assert_eq!(u(TAU * duty + PI * (1.0 - duty)), 0.0, "mid-off");
                assert!(u(0.0) < 1e-12 && (u(w) - 1.0).abs() < 1e-12);
                assert!((u(0.5 * w) - 0.5).abs() < 1e-9, "S(1/2) = 1/2");
                let close = TAU * duty;
                assert!((u(close) - 1.0).abs() < 1e-12 && u(close + w) < 1e-12);
            }
        }
    }
    for (x, want) in [
        (0.0, 0.0),
        (7.0, 7.0 - TAU),
        (-1.0, TAU - 1.0),
        (1e4, 1e4 % TAU),
    ] {
        let got = wrap_phase(x);
        assert!(
            (got - want).abs() < 1e-11 && (0.0..TAU).contains(&got),
            "{x}: {got}"
        );
    }
}

#[test]
fn validation_names_the_reason() {
    assert!((MAX_BRAID_ANGLE - 2f64.sqrt().atan()).abs() < 1e-16);
    let m = Muscle::default();
    m.validate().unwrap();
    assert!(
        (m.free_contraction() - 0.290).abs() < 5e-4,
        "{}",
        m.free_contraction()
    );
    let bad = |f: &dyn Fn(&mut Muscle), word: &str| {
        let mut b = Muscle::default();
        f(&mut b);
        let e = b.validate().unwrap_err();
        assert!(e.contains(word), "{e}");
    };
    bad(&|b| b.theta0 = 0.0, "braid angle");
    bad(&|b| b.theta0 = MAX_BRAID_ANGLE, "cannot contract");
    bad(&|b| b.theta0 = f64::NAN, "braid angle");
    bad(&|b| b.r0 = 0.0, "r0");
    bad(&|b| b.k_e = -1.0, "k_e");
    bad(&|b| b.lm0 = 0.0, "lm0");
    bad(&|b| b.k_e = 0.2, "ε*");
    validate_schedule(0.5, 0.1).unwrap();
    assert!(validate_schedule(0.0, 0.1).unwrap_err().contains("duty"));
    assert!(validate_schedule(1.0, 0.1).unwrap_err().contains("duty"));
    assert!(validate_schedule(0.5, 0.0).unwrap_err().contains("> 0"));
    assert!(validate_schedule(0.01, 0.1).unwrap_err().contains("fit"));
    assert!(validate_schedule(0.99, 0.1).unwrap_err().contains("fit"));
    validate_flow(CONDUCTANCE, CRITICAL_RATIO).unwrap();
    assert!(validate_flow(-1.0, 0.3).unwrap_err().contains("C ="));
    assert!(validate_flow(1e-9, 0.999).unwrap_err().contains("b_c"));
}

/// Every function of the module at one set of inputs, masks as 0/1.
fn everything<R: Real>(m: &MuscleParams<R>, d: R, p: R, u: R, phase: R) -> Vec<R> {
    let (k, ls0) = (R::splat(K), R::splat(LS0));
    let (ps, c, bc) = (
        R::splat(P_A + SUPPLY_GAUGE_PA),
        R::splat(CONDUCTANCE),
        R::splat(CRITICAL_RATIO),
    );
    let flag = |b: R::Mask| R::select(b, R::splat(1.0), R::zero());
    let ch = chain_pneumatic(d, p, k, ls0, m);
    let v = muscle_volume(m, ch.eps) + R::splat(DEAD_VOLUME);
    let slope = muscle_volume_slope(m, ch.eps);
    let mdot = valve_flow(u, p, ps, c, bc).mdot;
    let duty = R::splat(0.4);
    let w = R::splat(PI * SWITCH_S * 10.0);
    let [right, left] = valve_commands(phase, duty, w);
    vec![
        muscle_force(m, p, ch.eps),
        v,
        slope,
        ch.tension,
        ch.eps,
        ch.eps_d,
        ch.eps_p,
        flag(ch.on_stop),
        flag(ch.out_of_stroke),
        flag(ch.slack),
        flag(ch.passive),
        flag(ch.active),
        psi(p / ps, bc),
        mass_flow(ps, p, c, bc),
        mdot,
        valve_flow(u, p, ps, c, bc).drawn,
        pressure_rate(
            p,
            mdot,
            v,
            slope,
            ch.eps_d,
            ch.eps_p,
            R::splat(0.03),
            R::splat(1.2),
        )
        .0,
        right,
        left,
        wrap_phase(phase),
    ]
}

#[test]
fn lanes_compute_the_f64_bits() {
    let muscles = [
        Muscle::default(),
        Muscle {
            theta0: 0.5,
            ..Muscle::default()
        },
        Muscle {
            lm0: 0.05,
            k_e: 1.0,
            ..Muscle::default()
        },
        Muscle {
            r0: 0.008,
            theta0: 0.3,
            ..Muscle::default()
        },
    ];
    // On the stop, vented with slack taken up, active, out of stroke.
    let dcaps = [0.004, -0.006, -0.003, -0.05];
    let ps = [P_A + 1e3, P_A - 500.0, P_A + 2.5e5, P_A + 4.1e5];
    let us = [0.0, 0.3, 1.0, 0.999];
    let phases = [0.01, 3.2, -40.0, 1e3];
    let mut lanes = MuscleParams::<Lanes<4>>::splat(&Muscle::default());
    let (mut d, mut p, mut u, mut ph) = (
        Lanes([0.0; 4]),
        Lanes([0.0; 4]),
        Lanes([0.0; 4]),
        Lanes([0.0; 4]),
    );
    for i in 0..4 {
        lanes.set_lane(i, &params(&muscles[i]));
        d.0[i] = muscles[i].lm0 + LS0 + dcaps[i];
        (p.0[i], u.0[i], ph.0[i]) = (ps[i], us[i], phases[i]);
    }
    let together = everything(&lanes, d, p, u, ph);
    let mut states = Vec::new();
    for i in 0..4 {
        let alone = everything(&params(&muscles[i]), d.0[i], ps[i], us[i], phases[i]);
        for (j, (a, l)) in alone.iter().zip(&together).enumerate() {
            assert!(a.is_finite(), "lane {i} output {j}: {a}");
            assert_eq!(
                a.to_bits(),
                l.0[i].to_bits(),
                "lane {i} output {j}: {a:e} vs {:e}",
                l.0[i]
            );
        }
        let c = chain_pneumatic(d.0[i], ps[i], K, LS0, &params(&muscles[i]));
        states.push((c.on_stop, c.out_of_stroke, c.state()));
    }
    // The lanes really hold the four different cases.
    assert_eq!(
        states,
        [
            (true, false, ChainState::Passive),
            (false, false, ChainState::Slack),
            (false, false, ChainState::Active),
            (false, true, ChainState::Slack),
        ]
    );
}
