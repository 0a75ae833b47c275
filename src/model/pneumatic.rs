//! Pneumatic actuation (docs/model.md §10): McKibben muscles whose force
//! follows from their pressure, ISO 6358 valve flow, the polytropic
//! pressure rate and the valve schedule.
//!
//! Pure functions over [`Real`], branch-free on values (every lane evaluates
//! every case and `select` keeps its own), so f64 and the SIMD lanes compute
//! the same bits. Nothing here integrates or holds state.
//!
//! References: B. Tondu, P. Lopez, *Modeling and control of McKibben
//! artificial muscle robot actuators*, IEEE Control Syst. 20(2), 2000
//! (force); C.-P. Chou, B. Hannaford, *Measurement and modeling of McKibben
//! pneumatic artificial muscles*, IEEE T-RA 12(1), 1996 (volume);
//! ISO 6358-1/-2 (flow through a sonic conductance).

use std::f64::consts::TAU;

use super::chain::ChainState;
use crate::real::math::round_even;
use crate::real::Mask;
use crate::real::Real;

/// Atmospheric pressure P_a (Pa): where every muscle starts and exhausts to.
pub const P_A: f64 = 101_325.0;
/// Specific gas constant of air R (J/(kg·K)).
pub const R_AIR: f64 = 287.05;
/// Supply temperature T0 (K); the supply is isothermal.
pub const T0: f64 = 293.15;
/// Air density at ISO 6358's reference conditions ρ0 (kg/m³): turns the
/// sonic conductance into a mass flow, and kg into normal litres.
pub const RHO0: f64 = 1.185;
/// Pressure ratio beyond which ψ falls linearly to 0 at r = 1 (ISO 6358-2's
/// laminar end), so the flow stays Lipschitz in the pressures.
pub const LAMINAR_RATIO: f64 = 0.999;
/// Braid angle atan(√2) ≈ 54.7356° (rad): at it and beyond, a = b and a
/// McKibben muscle cannot contract.
pub const MAX_BRAID_ANGLE: f64 = 0.955_316_618_124_509_3;

/// Default supply pressure above atmosphere (Pa gauge).
pub const SUPPLY_GAUGE_PA: f64 = 300e3;
/// Default sonic conductance C (m³/(s·Pa)): 0.1 dm³/(s·bar).
pub const CONDUCTANCE: f64 = 1e-9;
/// Default critical pressure ratio b_c.
pub const CRITICAL_RATIO: f64 = 0.3;
/// Default dead volume per muscle V_dead (m³): 1 mL of tubing and fittings.
pub const DEAD_VOLUME: f64 = 1e-6;
/// Default polytropic index n.
pub const POLYTROPIC_INDEX: f64 = 1.2;
/// Default fraction of a period each muscle's valve fills.
pub const DUTY: f64 = 0.5;
/// Default valve switching time (s); as a phase, w = ω · this.
pub const SWITCH_S: f64 = 0.005;
/// Default viscous joint damping c_j (N·m·s/rad): the muscles' hysteresis
/// and the bearing; without it the module swings past 200°.
pub const JOINT_DAMPING: f64 = 0.02;

/// A McKibben muscle's constants (SI).
#[derive(Clone, Debug, PartialEq)]
pub struct Muscle {
    /// Rest length lm0 (m, default 0.0664, the design's); the braid keeps
    /// the muscle from growing longer.
    pub lm0: f64,
    /// Bladder radius r0 (m, default 0.005).
    pub r0: f64,
    /// Braid angle θ0 at rest (rad, default 25°).
    pub theta0: f64,
    /// End-effect factor k_e (default 1.25).
    pub k_e: f64,
}

impl Default for Muscle {
    fn default() -> Self {
        Self {
            lm0: 66.4 / 1000.0,
            r0: 5.0 / 1000.0,
            theta0: 25.0 * std::f64::consts::PI / 180.0,
            k_e: 1.25,
        }
    }
}

impl Muscle {
    /// Tondu's `a = 3 / tan² θ0`.
    pub fn a(&self) -> f64 {
        3.0 / self.theta0.tan().powi(2)
    }

    /// Tondu's `b = 1 / sin² θ0`.
    pub fn b(&self) -> f64 {
        1.0 / self.theta0.sin().powi(2)
    }

    /// Bladder cross-section `A0 = π r0²` (m²).
    pub fn area(&self) -> f64 {
        std::f64::consts::PI * self.r0 * self.r0
    }

    /// Free contraction `ε* = (1 − sqrt(b/a)) / k_e`, where the force vanishes.
    pub fn free_contraction(&self) -> f64 {
        (1.0 - (self.b() / self.a()).sqrt()) / self.k_e
    }

    /// Whether the constants make a muscle that contracts; the reason if not.
    pub fn validate(&self) -> Result<(), String> {
        let deg = MAX_BRAID_ANGLE.to_degrees();
        if !(self.theta0 > 0.0 && self.theta0 < MAX_BRAID_ANGLE) {
            return Err(format!(
                "muscle braid angle θ0 = {}° must be in (0°, {deg:.4}°): at atan(√2) \
                 and beyond the muscle cannot contract",
                self.theta0.to_degrees()
            ));
        }
        for (name, x) in [
            ("bladder radius r0", self.r0),
            ("end-effect factor k_e", self.k_e),
            ("rest length lm0", self.lm0),
        ] {
            if !(x > 0.0 && x.is_finite()) {
                return Err(format!("muscle {name} = {x} must be finite and > 0"));
            }
        }
        let free = self.free_contraction();
        if free >= 1.0 {
            return Err(format!(
                "muscle free contraction ε* = (1 − sqrt(b/a))/k_e = {free} must be < 1 \
                 (k_e = {} is too small for θ0 = {}°)",
                self.k_e,
                self.theta0.to_degrees()
            ));
        }
        Ok(())
    }
}

/// A muscle's numbers in the arithmetic of the integrator, derived once.
#[derive(Clone, Copy, Debug)]
pub struct MuscleParams<R> {
    /// Rest length lm0 (m).
    pub lm0: R,
    /// End-effect factor k_e.
    pub k_e: R,
    /// `A0 = π r0²` (m²).
    pub area: R,
    /// `a = 3 / tan² θ0`.
    pub a: R,
    /// `b = 1 / sin² θ0`.
    pub b: R,
    /// Free contraction ε*.
    pub eps_star: R,
    /// `A0 lm0 / sin² θ0` (m³), the volume's scale.
    pub volume_scale: R,
    /// `cos² θ0`.
    pub cos2: R,
}

impl MuscleParams<f64> {
    /// The numbers of `m`.
    pub fn of(m: &Muscle) -> Self {
        let sin2 = m.theta0.sin().powi(2);
        Self {
            lm0: m.lm0,
            k_e: m.k_e,
            area: m.area(),
            a: m.a(),
            b: m.b(),
            eps_star: m.free_contraction(),
            volume_scale: m.area() * m.lm0 / sin2,
            cos2: m.theta0.cos().powi(2),
        }
    }
}

impl<T: Copy> MuscleParams<T> {
    /// Every field, in declaration order.
    fn fields(&self) -> [T; 8] {
        [
            self.lm0,
            self.k_e,
            self.area,
            self.a,
            self.b,
            self.eps_star,
            self.volume_scale,
            self.cos2,
        ]
    }

    /// The inverse of `fields`.
    fn from_fields([lm0, k_e, area, a, b, eps_star, volume_scale, cos2]: [T; 8]) -> Self {
        Self {
            lm0,
            k_e,
            area,
            a,
            b,
            eps_star,
            volume_scale,
            cos2,
        }
    }
}

impl<R: Real> MuscleParams<R> {
    /// The numbers of `m` in every lane.
    pub fn splat(m: &Muscle) -> Self {
        Self::from_fields(MuscleParams::of(m).fields().map(R::splat))
    }

    /// Lane `i` takes the numbers of `m`.
    pub fn set_lane(&mut self, i: usize, m: &MuscleParams<f64>) {
        let mut fields = self.fields();
        for (dst, src) in fields.iter_mut().zip(m.fields()) {
            dst.set_lane(i, src);
        }
        *self = Self::from_fields(fields);
    }
}

/// Muscle tension (Tondu–Lopez) `F_m = A0 (p − P_a)⁺ (a (1 − k_e ε)² − b)`
/// (N) at absolute pressure p and contraction ε; a vented muscle pulls
/// nothing, and F_m = 0 at ε = ε*.
#[inline(always)]
pub fn muscle_force<R: Real>(m: &MuscleParams<R>, p: R, eps: R) -> R {
    let x = R::splat(1.0) - m.k_e * eps;
    m.area * (p - R::splat(P_A)).max(R::zero()) * (m.a * x * x - m.b)
}

/// Muscle volume (Chou–Hannaford)
/// `V_m = A0 lm0 (1 − ε) (1 − (1 − ε)² cos² θ0) / sin² θ0` (m³), A0 lm0 at rest.
#[inline(always)]
pub fn muscle_volume<R: Real>(m: &MuscleParams<R>, eps: R) -> R {
    let x = R::splat(1.0) - eps;
    m.volume_scale * x * (R::splat(1.0) - x * x * m.cos2)
}

/// `dV_m/dε = −A0 lm0 (1 − 3 (1 − ε)² cos² θ0) / sin² θ0` (m³): positive
/// while contracting inflates the muscle.
#[inline(always)]
pub fn muscle_volume_slope<R: Real>(m: &MuscleParams<R>, eps: R) -> R {
    let x = R::splat(1.0) - eps;
    -(m.volume_scale * (R::splat(1.0) - R::splat(3.0) * x * x * m.cos2))
}

/// A pneumatic chain (muscle in series with the spring) at one instant.
#[derive(Clone, Copy, Debug)]
pub struct PneumaticChain<R: Real> {
    /// Tension T ≥ 0 (N), the same in muscle and spring.
    pub tension: R,
    /// Muscle contraction ε = (lm0 − lm)/lm0 in [0, ε*].
    pub eps: R,
    /// ∂ε/∂d (1/m): the contraction's answer to the anchor span.
    pub eps_d: R,
    /// ∂ε/∂p (1/Pa): the contraction's answer to the pressure.
    pub eps_p: R,
    /// The muscle is on its stop (ε = 0, first case).
    pub on_stop: R::Mask,
    /// The muscle ran out of stroke (ε = ε*, T = 0; second case).
    pub out_of_stroke: R::Mask,
    /// T = 0.
    pub slack: R::Mask,
    /// On the stop and taut.
    pub passive: R::Mask,
    /// Neither slack nor passive: the muscle sets the tension.
    pub active: R::Mask,
    /// The third case: ε follows the span (ε_d ≠ 0).
    pub follows: R::Mask,
    /// Above the atmosphere: in the third case ε follows p too (ε_p ≠ 0).
    pub pressurised: R::Mask,
}

impl<R: Real> PneumaticChain<R> {
    /// Whether `other` is in this chain's case, so that ṗ is smooth from
    /// one to the other: ṗ jumps where ε_d or ε_p switch on or off (a
    /// muscle leaving its stop, running out of stroke, filling from the
    /// atmosphere), and a difference quotient across such a jump is not a
    /// slope (docs/model.md §10).
    #[inline(always)]
    pub fn same_case(&self, other: &Self) -> R::Mask {
        let same = |a: R::Mask, b: R::Mask| (a & b) | (!a & !b);
        same(self.follows, other.follows) & same(self.pressurised, other.pressurised)
    }
}

impl PneumaticChain<f64> {
    /// The chain's state in §2's vocabulary (a pneumatic chain has no limit
    /// state: out of stroke is slack).
    pub fn state(&self) -> ChainState {
        if self.slack {
            ChainState::Slack
        } else if self.passive {
            ChainState::Passive
        } else {
            ChainState::Active
        }
    }
}

/// Resolves a chain of anchor span d, muscle pressure p (absolute), spring
/// stiffness k and rest length ls0 (docs/model.md §10). With
/// `D = d − lm0 − ls0`, the spring pulls `k (D + lm0 ε)`, and:
/// - `k D ≥ F_m(p, 0)`: on the stop, ε = 0, `T = k max(D, 0)`;
/// - else `D + lm0 ε* ≤ 0`: out of stroke, ε = ε*, T = 0;
/// - else ε is the root in [0, ε*] of `G(ε) = F_m(p, ε) − k (D + lm0 ε)`,
///   `A ε² − B ε + C` with `c = A0 (p − P_a)⁺ a`, `A = c k_e²`,
///   `B = 2 c k_e + k lm0`, `C = c − A0 (p − P_a)⁺ b − k D`, in the stable
///   form `2C / (B + sqrt(B² − 4AC))`, and `T = k (D + lm0 ε)` (0 for a
///   vented muscle, which only takes up the slack).
///
/// ε is algebraic in (d, p); its derivatives there are the implicit ones,
/// `ε_d = k / G_ε` and `ε_p = −G_p / G_ε`, and 0 in the other two cases.
/// Every lane evaluates all three cases; the root's inputs are guarded so
/// that an unselected case never makes a NaN.
#[inline(always)]
pub fn chain_pneumatic<R: Real>(
    d: R,
    p: R,
    k: R,
    ls0: R,
    m: &MuscleParams<R>,
) -> PneumaticChain<R> {
    let (zero, one, two) = (R::zero(), R::splat(1.0), R::splat(2.0));
    let gauge = (p - R::splat(P_A)).max(zero);
    let pressurised = gauge.gt(zero);
    let dd = d - m.lm0 - ls0;
    let on_stop = (k * dd).ge(muscle_force(m, p, zero));
    let out_of_stroke = !on_stop & (dd + m.lm0 * m.eps_star).le(zero);
    let root_case = !(on_stop | out_of_stroke);

    // The root: B ≥ k lm0 > 0 and the discriminant is clamped, so the
    // quotient is finite in every lane; the clamp to [0, ε*] keeps G_ε
    // below −k lm0 (1 − k_e ε ≥ sqrt(b/a) > 0).
    let c = m.area * gauge * m.a;
    let qa = c * m.k_e * m.k_e;
    let qb = two * c * m.k_e + k * m.lm0;
    let qc = c - m.area * gauge * m.b - k * dd;
    let disc = (qb * qb - R::splat(4.0) * qa * qc).max(zero);
    let root = (two * qc / (qb + disc.sqrt())).max(zero).min(m.eps_star);
    let t_root = R::select(pressurised, (k * (dd + m.lm0 * root)).max(zero), zero);

    // G_ε = −2 A0 (p − P_a)⁺ a k_e (1 − k_e ε) − k lm0, G_p = ∂F_m/∂p.
    let x = one - m.k_e * root;
    let g_eps = -(two * c * m.k_e * x) - k * m.lm0;
    let g_p = R::select(pressurised, m.area * (m.a * x * x - m.b), zero);

    let tension = R::select(
        on_stop,
        k * dd.max(zero),
        R::select(out_of_stroke, zero, t_root),
    );
    let slack = tension.le(zero);
    let passive = on_stop & !slack;
    PneumaticChain {
        tension,
        eps: R::select(on_stop, zero, R::select(out_of_stroke, m.eps_star, root)),
        eps_d: R::select(root_case, k / g_eps, zero),
        eps_p: R::select(root_case, -(g_p / g_eps), zero),
        on_stop,
        out_of_stroke,
        slack,
        passive,
        active: !(slack | passive),
        follows: root_case,
        pressurised,
    }
}

/// ISO 6358's flow function of the pressure ratio r = p_d/p_u: 1 (choked)
/// for r ≤ b_c, `sqrt(1 − ((r − b_c)/(1 − b_c))²)` up to r = 0.999, then
/// linear to 0 at r = 1 (0 beyond). Needs 0 ≤ b_c < 0.999.
#[inline(always)]
pub fn psi<R: Real>(r: R, b_c: R) -> R {
    let (zero, one) = (R::zero(), R::splat(1.0));
    let laminar = R::splat(LAMINAR_RATIO);
    let s = ((r.min(laminar) - b_c) / (one - b_c)).max(zero);
    let subsonic = (one - s * s).max(zero).sqrt();
    let tail = (one - r).max(zero) / R::splat(1.0 - LAMINAR_RATIO);
    R::select(r.gt(laminar), subsonic * tail, subsonic)
}

/// Mass flow (kg/s) through sonic conductance C (m³/(s·Pa)) between
/// absolute pressures p_u and p_d, `C ρ0 p_hi ψ(p_lo/p_hi)` from the higher
/// to the lower: positive when air goes from p_u to p_d, negative when back.
#[inline(always)]
pub fn mass_flow<R: Real>(p_u: R, p_d: R, c: R, b_c: R) -> R {
    let hi = p_u.max(p_d);
    let lo = p_u.min(p_d);
    let r = lo / hi.max(R::splat(f64::MIN_POSITIVE));
    let magnitude = c * R::splat(RHO0) * hi * psi(r, b_c);
    R::select(p_u.ge(p_d), magnitude, -magnitude)
}

/// What a muscle's valve lets through (kg/s).
#[derive(Clone, Copy, Debug)]
pub struct ValveFlow<R> {
    /// Net mass flow into the muscle (negative while exhausting).
    pub mdot: R,
    /// Air drawn from the supply: what the compressor delivers (a muscle
    /// above the supply does not give any back).
    pub drawn: R,
}

/// The flows of a muscle at p whose valve gives the supply P_s the weight
/// u ∈ [0, 1] and the atmosphere 1 − u:
/// `ṁ_in = u ṁ(P_s → p) + (1 − u) ṁ(P_a → p)` and the draw
/// `u max(ṁ(P_s → p), 0)`, the supply's flow computed once for both.
#[inline(always)]
pub fn valve_flow<R: Real>(u: R, p: R, p_s: R, c: R, b_c: R) -> ValveFlow<R> {
    let supply = mass_flow(p_s, p, c, b_c);
    ValveFlow {
        mdot: u * supply + (R::splat(1.0) - u) * mass_flow(R::splat(P_A), p, c, b_c),
        drawn: u * supply.max(R::zero()),
    }
}

/// Isothermal exergy of a kilogram of supply air, `R T0 ln(P_s/P_a)` (J/kg).
pub fn exergy_per_kg(p_s: f64) -> f64 {
    R_AIR * T0 * (p_s / P_A).ln()
}

/// Polytropic pressure rate (Pa/s) of gas in `V = V_m(ε) + V_dead`:
/// `ṗ = (n/V)(R T0 ṁ_in − p V̇)` with `V̇ = V_m'(ε) (ε_d ḋ + ε_p ṗ)`; ε is
/// algebraic in (d, p), so ṗ appears on both sides, linearly, and
///
/// `ṗ = (n R T0 ṁ_in / V − (n p / V) V_m' ε_d ḋ) / (1 + (n p / V) V_m' ε_p)`.
///
/// `vm_prime` is `dV_m/dε` at the chain's ε, `ddot` the span's rate ḋ.
/// Returns ṗ and `∂ṗ/∂ḋ = −(n p / V) V_m' ε_d / (1 + (n p / V) V_m' ε_p)`
/// (ṗ is affine in ḋ), which share the denominator.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn pressure_rate<R: Real>(
    p: R,
    mdot_in: R,
    v: R,
    vm_prime: R,
    eps_d: R,
    eps_p: R,
    ddot: R,
    n: R,
) -> (R, R) {
    let npv = n * p / v;
    let denominator = R::splat(1.0) + npv * vm_prime * eps_p;
    let rate_ddot = -(npv * vm_prime * eps_d) / denominator;
    let rate =
        (n * R::splat(R_AIR * T0) * mdot_in / v - npv * vm_prime * eps_d * ddot) / denominator;
    (rate, rate_ddot)
}

/// `S(s) = 3s² − 2s³` with s clamped to [0, 1]: the valve's opening curve.
#[inline(always)]
pub fn smoothstep<R: Real>(s: R) -> R {
    let s = s.max(R::zero()).min(R::splat(1.0));
    s * s * (R::splat(3.0) - R::splat(2.0) * s)
}

/// `x mod 2π` in [0, 2π), for |x| < 2^51 · 2π: floor by rounding to the
/// nearest whole number and stepping down where that rounded up.
#[inline(always)]
pub fn wrap_phase<R: Real>(x: R) -> R {
    let tau = R::splat(TAU);
    let q = x / tau;
    let near = round_even(q);
    let floor = R::select(near.gt(q), near - R::splat(1.0), near);
    let r = x - tau * floor;
    // The product's rounding can leave r a hair outside [0, 2π).
    let r = R::select(r.lt(R::zero()), r + tau, r);
    R::select(r.ge(tau), r - tau, r)
}

/// Fill command u ∈ [0, 1] of a muscle whose fill interval starts at phase
/// `start` and lasts 2π·duty per period, switching over a phase w:
/// with `x = (ψ − start) mod 2π`, `u = S(x/w)` for x < 2π·duty (opening),
/// else `1 − S((x − 2π·duty)/w)` (closing). Continuous in ψ when
/// [`validate_schedule`] accepts (duty, w).
#[inline(always)]
pub fn valve_command<R: Real>(psi_phase: R, start: R, duty: R, w: R) -> R {
    let x = wrap_phase(psi_phase - start);
    let on = R::splat(TAU) * duty;
    let opening = smoothstep(x / w);
    let closing = R::splat(1.0) - smoothstep((x - on) / w);
    R::select(x.lt(on), opening, closing)
}

/// Fill commands of joint j's muscles at its phase ψ_j, in [`super::chain::SIDES`]
/// order: the right muscle (s = +1) fills from ψ ≡ π, the left (s = −1)
/// from ψ ≡ 0.
#[inline(always)]
pub fn valve_commands<R: Real>(psi_phase: R, duty: R, w: R) -> [R; 2] {
    [
        valve_command(psi_phase, R::splat(std::f64::consts::PI), duty, w),
        valve_command(psi_phase, R::zero(), duty, w),
    ]
}

/// Whether a schedule fits: 0 < duty < 1 and a switching phase w with
/// 0 < w ≤ 2π·duty and w ≤ 2π(1 − duty) (an opening that does not overlap
/// the closing); the reason if not.
pub fn validate_schedule(duty: f64, w: f64) -> Result<(), String> {
    if !(duty > 0.0 && duty < 1.0) {
        return Err(format!("valve duty = {duty} must be in (0, 1)"));
    }
    if !(w > 0.0 && w.is_finite()) {
        return Err(format!(
            "valve switching phase w = ω·switch_ms = {w} rad must be finite and > 0"
        ));
    }
    let (on, off) = (TAU * duty, TAU * (1.0 - duty));
    if w > on || w > off {
        return Err(format!(
            "valve switching phase w = ω·switch_ms = {w} rad must fit the fill \
             interval 2π·duty = {on} rad and the rest 2π(1 − duty) = {off} rad"
        ));
    }
    Ok(())
}

/// Whether a valve's flow constants are usable: C ≥ 0 (m³/(s·Pa)) and
/// 0 ≤ b_c < 0.999; the reason if not.
pub fn validate_flow(conductance: f64, b_c: f64) -> Result<(), String> {
    if !(conductance >= 0.0 && conductance.is_finite()) {
        return Err(format!(
            "valve sonic conductance C = {conductance} m³/(s·Pa) must be finite and ≥ 0"
        ));
    }
    if !(0.0..LAMINAR_RATIO).contains(&b_c) {
        return Err(format!(
            "valve critical pressure ratio b_c = {b_c} must be in [0, {LAMINAR_RATIO})"
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests;

/// The pneumatic actuator's numbers per lane (SI; the supply absolute), as
/// the dynamics read them.
#[derive(Clone, Copy, Debug)]
pub struct Air<R> {
    pub muscle: MuscleParams<R>,
    /// Absolute supply pressure P_s = P_a + supply (Pa).
    pub supply: R,
    pub conductance: R,
    pub critical_ratio: R,
    pub dead_volume: R,
    pub polytropic: R,
    pub duty: R,
    /// The switching time as a phase, `w = ω · switch_s` (rad).
    pub switch_phase: R,
    pub joint_damping: R,
}

impl Air<f64> {
    /// The numbers of `model`'s pneumatic actuator.
    pub fn of(model: &crate::model::Model) -> Self {
        let a = &model.pneumatic;
        Air {
            muscle: MuscleParams::of(&a.muscle(model.robot.lm0)),
            supply: P_A + a.supply,
            conductance: a.conductance,
            critical_ratio: a.critical_ratio,
            dead_volume: a.dead_volume,
            polytropic: a.polytropic,
            duty: a.duty,
            switch_phase: model.gait.omega * a.switch_s,
            joint_damping: a.joint_damping,
        }
    }
}

impl<R: Real> Air<R> {
    /// The numbers of `model` in every lane.
    pub fn splat(model: &crate::model::Model) -> Self {
        let a = Air::of(model);
        Air {
            muscle: MuscleParams::from_fields(a.muscle.fields().map(R::splat)),
            supply: R::splat(a.supply),
            conductance: R::splat(a.conductance),
            critical_ratio: R::splat(a.critical_ratio),
            dead_volume: R::splat(a.dead_volume),
            polytropic: R::splat(a.polytropic),
            duty: R::splat(a.duty),
            switch_phase: R::splat(a.switch_phase),
            joint_damping: R::splat(a.joint_damping),
        }
    }

    /// Lane `i` takes the numbers `a`.
    pub fn set_lane(&mut self, i: usize, a: &Air<f64>) {
        self.muscle.set_lane(i, &a.muscle);
        for (dst, src) in [
            (&mut self.supply, a.supply),
            (&mut self.conductance, a.conductance),
            (&mut self.critical_ratio, a.critical_ratio),
            (&mut self.dead_volume, a.dead_volume),
            (&mut self.polytropic, a.polytropic),
            (&mut self.duty, a.duty),
            (&mut self.switch_phase, a.switch_phase),
            (&mut self.joint_damping, a.joint_damping),
        ] {
            dst.set_lane(i, src);
        }
    }
}

/// One muscle at one instant: its chain, valve command and pressure rate.
#[derive(Clone, Copy, Debug)]
pub struct MuscleState<R: Real> {
    /// Absolute pressure p (Pa).
    pub pressure: R,
    pub chain: PneumaticChain<R>,
    /// Fill command u ∈ [0, 1].
    pub u: R,
    /// Mass flow into the muscle (kg/s; negative: exhaust).
    pub mdot: R,
    /// Air drawn from the supply (kg/s), [`ValveFlow::drawn`].
    pub drawn: R,
    /// ṗ (Pa/s).
    pub rate: R,
    /// ∂ṗ/∂ḋ: ṗ is affine in the span's rate.
    pub rate_ddot: R,
}

/// Muscle at absolute pressure `p` in a chain of span `d` changing at
/// `ddot`, with spring (k, ls0), under fill command `u`: the chain's
/// tension and contraction, the flow its valve lets through and ṗ, the
/// closed form of §10 (V = V_m(ε) + V_dead, V̇ = V_m'(ε) ε̇).
#[inline(always)]
pub fn muscle_state<R: Real>(
    air: &Air<R>,
    d: R,
    ddot: R,
    p: R,
    u: R,
    k: R,
    ls0: R,
) -> MuscleState<R> {
    let m = &air.muscle;
    let chain = chain_pneumatic(d, p, k, ls0, m);
    let flow = valve_flow(u, p, air.supply, air.conductance, air.critical_ratio);
    let v = muscle_volume(m, chain.eps) + air.dead_volume;
    let vm_prime = muscle_volume_slope(m, chain.eps);
    let (rate, rate_ddot) = pressure_rate(
        p,
        flow.mdot,
        v,
        vm_prime,
        chain.eps_d,
        chain.eps_p,
        ddot,
        air.polytropic,
    );
    MuscleState {
        pressure: p,
        chain,
        u,
        mdot: flow.mdot,
        drawn: flow.drawn,
        rate,
        rate_ddot,
    }
}

impl<R: Real> Default for PneumaticChain<R> {
    fn default() -> Self {
        let no = R::Mask::splat(false);
        Self {
            tension: R::zero(),
            eps: R::zero(),
            eps_d: R::zero(),
            eps_p: R::zero(),
            on_stop: no,
            out_of_stroke: no,
            slack: R::Mask::splat(true),
            passive: no,
            active: no,
            follows: no,
            pressurised: no,
        }
    }
}

impl<R: Real> Default for MuscleState<R> {
    fn default() -> Self {
        Self {
            pressure: R::splat(P_A),
            chain: PneumaticChain::default(),
            u: R::zero(),
            mdot: R::zero(),
            drawn: R::zero(),
            rate: R::zero(),
            rate_ddot: R::zero(),
        }
    }
}
