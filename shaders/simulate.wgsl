// One invocation simulates one design: the model of docs/model.md §1–§6
// with the stiff integrator (Kværnø's ESDIRK 3(2), simplified Newton, samples
// from the steps' dense output) and the trapezoidal time means. The twin of
// the f64 CPU reference: every function here is named after its Rust twin
// and comes in the same order (a `twin:` line names it); symbols are the
// Rust ones (`Params` fields, `damping` K, `stiffness` P, `w` W).
//
// Prepended at load time (src/backends/gpu/shader.rs):
//   - real_f32.wgsl or real_f64.wgsl: `alias Real`, REAL_BIG, r_sin, r_cos, r_tanh;
//   - `MAX_LINKS`, the status codes, the tableau and the controller's constants, generated
//     from src/integration/stiff.rs (one source for both twins).
//
// State layout: y = [q, q̇, p], q = [x, y, θ1, φ1 … φ(N−1)], n = N + 2;
// p, with the pneumatic actuator (docs/model.md §10), the 2(N − 1) muscles'
// absolute pressures, joint j's right then left muscle at 2(j − 1).

const MAX_DOFS: u32 = MAX_LINKS + 2u;
const MAX_MUSCLES: u32 = 2u * MAX_LINKS;  // 2(N − 1), and never 0
const MAX_STATE: u32 = 2u * MAX_DOFS + MAX_MUSCLES;
const MAX_PACKED: u32 = MAX_DOFS * (MAX_DOFS + 1u) / 2u;
const MAX_SCHUR: u32 = MAX_LINKS * (MAX_LINKS + 1u) / 2u;
const MAX_SQUARE: u32 = MAX_DOFS * MAX_DOFS;

// STATUS_RUNNING … STATUS_FAULT are generated from the host's
// `integration::outcome::code`. STATUS_FAULT: the driver stopped running the
// shader's loops (llvmpipe does after about 65 535 iterations per
// invocation): the state is garbage, never a result.

// What `evaluate` computes.
const MODE_LINEARISE: u32 = 1u;  // dy = f(t, ys), the probe, K into `damping` and P into `stiffness`
const MODE_NET_FORCE: u32 = 2u;  // `mass` and `rhs` = Q − b only: no solve, no body observations
const MODE_PROBE: u32 = 3u;      // the probe and body observations: no solve (samples inside a step)
// Samples' probes per step attempt in a dispatch's budget: an attempt is at
// least 3 net forces and a linearisation.
const PROBES_PER_ATTEMPT: u32 = 4u;

// One design, SI. twin: `Params` (src/model/params.rs) and the stiff
// integrator's `Control`; host twin `DesignF32`/`DesignF64` in
// src/backends/gpu/layout.rs (tests/gpu_layout.rs compares them via naga).
struct Design {
    h1: Real, h2: Real, w: Real, lm0: Real, ls0: Real, k: Real, m: Real, inertia: Real,
    contraction_limit: Real, mu_n: Real, mu_f: Real, mu_b: Real, eps: Real, g: Real,
    amplitude: Real, omega: Real, phase: Real, kp: Real, kd: Real,
    rtol: Real, atol: Real, sample_s: Real,
    // A recorded target (gait_harmonics > 0): twin `gait::Wave` (src/gait/fourier.rs).
    gait_omega0: Real, gait_span: Real,
    // The pneumatic actuator (pneumatic = 1): twin `pneumatic::Air` with its
    // `MuscleParams` (the muscle's rest length is lm0); supply absolute.
    k_e: Real, area: Real, muscle_a: Real, muscle_b: Real, eps_star: Real,
    volume_scale: Real, cos2: Real,
    supply: Real, conductance: Real, critical_ratio: Real, dead_volume: Real,
    polytropic: Real, duty: Real, switch_phase: Real, joint_damping: Real,
    links: u32, first: u32, last: u32, max_steps: u32,
    gait_harmonics: u32, gait_offset: u32, gait_repeat: u32, pneumatic: u32,
}

// Where a design's integration stands between dispatches. twin: the locals
// of `Stiff::run` and `Accumulator` (src/metrics.rs); host twin
// `StateF32`/`StateF64`.
struct State {
    y: array<Real, 66>,
    t: Real,
    h: Real,
    at: Real,
    acc_samples: Real,
    acc_vt: Real, acc_vn2: Real, acc_power: Real, acc_saturated: Real,
    last_vt: Real, last_vn2: Real, last_power: Real, last_saturated: Real,
    acc_air: Real, last_air: Real,
    last_t: Real,
    max_vt: Real, max_tension: Real, max_contraction: Real, max_joint: Real,
    max_pressure: Real,
    first_x: Real, first_y: Real, last_x: Real, last_y: Real,
    k: u32,
    steps: u32,
    rejected: u32,
    rhs: u32,
    grew: u32,
    status: u32,
}

struct Slice {
    count: u32,
    attempts: u32,
    _pad0: u32,
    _pad1: u32,
}

@group(0) @binding(0) var<storage, read> designs: array<Design>;
@group(0) @binding(1) var<storage, read_write> states: array<State>;
@group(0) @binding(2) var<uniform> slice: Slice;
@group(0) @binding(3) var<storage, read_write> running: atomic<u32>;
// The recorded gaits' series, per design from `gait_offset`: per joint
// [a0, a1, b1, …, aK, bK]. host twin: `gait_coefficients` (layout.rs).
@group(0) @binding(4) var<storage, read> gait_coef: array<Real>;

// ---- per-invocation workspace ----
var<private> d: Design;
var<private> st: State;
var<private> ys: array<Real, MAX_STATE>;     // the state `evaluate` reads
var<private> dy: array<Real, MAX_STATE>;     // its derivative
var<private> y: array<Real, MAX_STATE>;      // y_n, the linearisation point
var<private> f: array<Real, MAX_STATE>;      // f(t_n, y_n)
var<private> y1: array<Real, MAX_STATE>;     // the step's result
var<private> base: array<Real, MAX_STATE>;   // y + h Σ a_ij F_j
var<private> weight: array<Real, MAX_STATE>; // 1 / (atol·scale + rtol·|y|)
var<private> u: array<array<Real, MAX_STATE>, 4>;  // stage derivatives F_i
var<private> mid: array<Real, MAX_STATE>;    // the stage value Y_2, for the dense output
var<private> sin_t: array<Real, MAX_LINKS>;
var<private> cos_t: array<Real, MAX_LINKS>;
var<private> omega_t: array<Real, MAX_LINKS>;  // θ̇i
var<private> cdot: array<vec2<Real>, MAX_LINKS>;        // centre velocities ċ_i
var<private> link_force: array<vec2<Real>, MAX_LINKS>;  // world force at each centre
// Each link's friction at a linearisation, and the suffix sums that turn
// it into K and P (twins: `model::linearisation::{LinkFriction, Suffix}`).
struct LinkFriction {
    velocity: vec2<Real>,
    force: vec2<Real>,
    slope: vec2<Real>,
}
struct Suffix {
    e: Real,
    m: vec2<Real>,
    x: Real,
    y: vec2<Real>,
    z: vec2<Real>,
    t: Real,
    step: vec2<Real>,
    turn: vec2<Real>,
}
var<private> link_friction: array<LinkFriction, MAX_LINKS>;
var<private> suffix: array<Suffix, MAX_LINKS>;
var<private> off_s: array<Real, MAX_LINKS>;  // sin (j−1)β
var<private> harm_c: array<Real, MAX_HARMONICS>;  // cos kθ of the recorded series
var<private> harm_s: array<Real, MAX_HARMONICS>;  // sin kθ
var<private> off_c: array<Real, MAX_LINKS>;  // cos (j−1)β
var<private> mass: array<Real, MAX_PACKED>;  // M of the last evaluation, packed lower
var<private> schur: array<Real, MAX_SCHUR>;
var<private> rhs: array<Real, MAX_DOFS>;     // Q − b, then q̈ (or Q alone)
var<private> damping: array<Real, MAX_PACKED>;   // K being assembled, packed lower
// The linearisation at (t_n, y_n): M, K (packed lower) and P (full).
var<private> lin_mass: array<Real, MAX_PACKED>;
var<private> lin_damping: array<Real, MAX_PACKED>;
var<private> stiffness: array<Real, MAX_SQUARE>;
var<private> w: array<Real, MAX_SQUARE>;     // W = M/(hγ) + K + hγP, then its LU
var<private> sol: array<Real, MAX_DOFS>;
// The muscles (pneumatic): ṗ of the last evaluation, and the couplings of
// the linearisation (twin: `AirCoupling`, written by `linearise` only, so
// they stay those of (t_n, y_n) as P does), with each muscle's eliminated
// pivot 1/(1 − hγ ∂ṗ/∂p) of the step being tried.
var<private> pressure_rates: array<Real, MAX_MUSCLES>;
var<private> air_force: array<Real, MAX_MUSCLES>;     // ∂Q_φj/∂p
var<private> air_angle: array<Real, MAX_MUSCLES>;     // ∂ṗ/∂φj
var<private> air_rate: array<Real, MAX_MUSCLES>;      // ∂ṗ/∂φ̇j
var<private> air_pressure: array<Real, MAX_MUSCLES>;  // ∂ṗ/∂p
var<private> air_pivot: array<Real, MAX_MUSCLES>;
// The probe: what the last evaluation saw, for the metrics.
var<private> p_vt: Real;
var<private> p_vn2: Real;
var<private> p_power: Real;
var<private> p_saturated: Real;
var<private> p_max_tension: Real;
var<private> p_max_contraction: Real;
var<private> p_com: vec2<Real>;
var<private> p_air: Real;           // air drawn from the supply (kg/s)
var<private> p_max_pressure: Real;  // largest gauge pressure (Pa)

// The length of the state: [q, q̇] and the pressures.
fn state_len() -> u32 {
    var muscles = 0u;
    if (d.pneumatic != 0u) { muscles = 2u * (d.links - 1u); }
    return 2u * (d.links + 2u) + muscles;
}

fn packed(a: u32, b: u32) -> u32 { return a * (a + 1u) / 2u + b; }
// Element (a, b) of a symmetric matrix stored as a packed lower triangle.
fn sym(a: u32, b: u32) -> u32 { if (b <= a) { return packed(a, b); } return packed(b, a); }

// ---- §2: the chain at one joint ----
// twin: `chain::span` — anchor span d and ∂d/∂φ for side s.
fn chain_span(s: Real, sin_phi: Real, cos_phi: Real) -> vec2<Real> {
    let d2 = 2.0 * d.w * d.w * (1.0 - cos_phi) + 2.0 * d.h2 * d.h2 * (1.0 + cos_phi) + 4.0 * s * d.w * d.h2 * sin_phi;
    let span = sqrt(d2);
    return vec2<Real>(span, ((d.w * d.w - d.h2 * d.h2) * sin_phi + 2.0 * s * d.w * d.h2 * cos_phi) / span);
}

// twin: `chain::resolve` (with `control::command` and the metrics'
// per-chain terms of `Accumulator::add`). Returns (tension, follows), where
// follows is 1 for an active, unclamped chain (Q_φ = τ, so kd damps).
fn chain_resolve(sd: vec2<Real>, tau: Real, activated: bool, phi_dot: Real) -> vec2<Real> {
    let span = sd.x;
    let slope = sd.y;
    let bounds = chain_bounds(span);
    let passive = bounds.x;
    let limit_t = bounds.y;
    let cmd = chain_command(tau, slope);
    let tension = chain_tension(bounds, cmd, activated);
    let live = activated && limit_t > 0.0;
    let limit = live && cmd >= limit_t;
    let contracting = limit || (live && cmd > passive);
    p_max_tension = max(p_max_tension, tension);
    if (contracting) {
        let lm = span - (d.ls0 + tension / d.k);
        p_max_contraction = max(p_max_contraction, (d.lm0 - lm) / d.lm0);
    }
    if (activated) {
        p_power += max(0.0, -(tension * slope * phi_dot));
        if (limit) { p_saturated += 1.0; }
    }
    return vec2<Real>(tension, select(Real(0.0), Real(1.0), contracting && !limit));
}

// twin: `control::command` (28).
fn chain_command(tau: Real, slope: Real) -> Real {
    if (abs(slope) >= 1e-9) { return abs(tau) / abs(slope); }
    return 0.0;
}

// twin: `chain::passive_tension` and `chain::limit_tension` at span d.
fn chain_bounds(span: Real) -> vec2<Real> {
    return vec2<Real>(d.k * max(0.0, span - d.lm0 - d.ls0),
                      d.k * max(0.0, span - (1.0 - d.contraction_limit) * d.lm0 - d.ls0));
}

// twin: `chain::resolve`'s tension: passive, or the command clamped to
// [passive, limit] where activated.
fn chain_tension(bounds: vec2<Real>, cmd: Real, activated: bool) -> Real {
    if (!activated) { return bounds.x; }
    return max(min(cmd, bounds.y), bounds.x);
}

// twin: `control::active_sides` — the side rule: torque τ < 0 activates
// the right chain (s = +1), τ > 0 the left (s = −1).
fn chain_activated(s: Real, tau: Real) -> bool {
    if (s > 0.0) { return tau < 0.0; }
    return tau > 0.0;
}

// T·∂d/∂φ of side s at φ (from its sine and cosine) under torque tau,
// without the probe: the chains' share of −Q_φ, for P's forward difference.
fn chain_pull(s: Real, sin_phi: Real, cos_phi: Real, tau: Real) -> Real {
    let sd = chain_span(s, sin_phi, cos_phi);
    return chain_tension(chain_bounds(sd.x), chain_command(tau, sd.y), chain_activated(s, tau)) * sd.y;
}

// ---- §10: pneumatic muscles ----
// twins: the functions of the same names in src/model/pneumatic.rs, on the
// design's `Air` numbers (`d`).

// twin: `muscle_force` — Tondu–Lopez F_m = A0 (p − P_a)⁺ (a (1 − k_e ε)² − b).
fn muscle_force(p: Real, eps: Real) -> Real {
    let x = 1.0 - d.k_e * eps;
    return d.area * max(p - P_A, 0.0) * (d.muscle_a * x * x - d.muscle_b);
}

// twin: `muscle_volume` — Chou–Hannaford V_m(ε).
fn muscle_volume(eps: Real) -> Real {
    let x = 1.0 - eps;
    return d.volume_scale * x * (1.0 - x * x * d.cos2);
}

// twin: `muscle_volume_slope` — dV_m/dε.
fn muscle_volume_slope(eps: Real) -> Real {
    let x = 1.0 - eps;
    return -(d.volume_scale * (1.0 - 3.0 * x * x * d.cos2));
}

// twin: `PneumaticChain`.
struct PneumaticChain {
    tension: Real,
    eps: Real,
    eps_d: Real,
    eps_p: Real,
    out_of_stroke: bool,
    is_active: bool,  // `active`, a reserved word in WGSL
    follows: bool,
    pressurised: bool,
}

// twin: `PneumaticChain::same_case` — whether ṗ is smooth between the two
// chains' states (it jumps where ε_d or ε_p switch on or off).
fn same_case(a: PneumaticChain, b: PneumaticChain) -> bool {
    return a.follows == b.follows && a.pressurised == b.pressurised;
}

// twin: `chain_pneumatic` — the muscle in series with the spring at span
// `span` and absolute pressure p: on the stop, out of stroke, or the root of
// G(ε) = F_m(p, ε) − k (D + lm0 ε) in its stable form; ε's implicit slopes.
fn chain_pneumatic(span: Real, p: Real) -> PneumaticChain {
    let gauge = max(p - P_A, 0.0);
    let pressurised = gauge > 0.0;
    let dd = span - d.lm0 - d.ls0;
    let on_stop = d.k * dd >= muscle_force(p, 0.0);
    let out_of_stroke = !on_stop && dd + d.lm0 * d.eps_star <= 0.0;
    let root_case = !(on_stop || out_of_stroke);
    let c = d.area * gauge * d.muscle_a;
    let qa = c * d.k_e * d.k_e;
    let qb = 2.0 * c * d.k_e + d.k * d.lm0;
    let qc = c - d.area * gauge * d.muscle_b - d.k * dd;
    let disc = max(qb * qb - 4.0 * qa * qc, 0.0);
    let root = min(max(2.0 * qc / (qb + sqrt(disc)), 0.0), d.eps_star);
    let t_root = select(Real(0.0), max(d.k * (dd + d.lm0 * root), 0.0), pressurised);
    let x = 1.0 - d.k_e * root;
    let g_eps = -(2.0 * c * d.k_e * x) - d.k * d.lm0;
    let g_p = select(Real(0.0), d.area * (d.muscle_a * x * x - d.muscle_b), pressurised);
    var tension = t_root;
    if (out_of_stroke) { tension = 0.0; }
    if (on_stop) { tension = d.k * max(dd, 0.0); }
    let slack = tension <= 0.0;
    let passive = on_stop && !slack;
    var eps = root;
    if (out_of_stroke) { eps = d.eps_star; }
    if (on_stop) { eps = 0.0; }
    return PneumaticChain(
        tension,
        eps,
        select(Real(0.0), d.k / g_eps, root_case),
        select(Real(0.0), -(g_p / g_eps), root_case),
        out_of_stroke,
        !(slack || passive),
        root_case,
        pressurised,
    );
}

// twin: `psi` — ISO 6358's flow function of the pressure ratio, with the
// laminar end.
fn psi(r: Real) -> Real {
    let s = max((min(r, LAMINAR_RATIO) - d.critical_ratio) / (1.0 - d.critical_ratio), 0.0);
    let subsonic = sqrt(max(1.0 - s * s, 0.0));
    let tail = max(1.0 - r, 0.0) / LAMINAR_TAIL;
    return select(subsonic, subsonic * tail, r > LAMINAR_RATIO);
}

// twin: `mass_flow` — kg/s from p_u to p_d through the valve (negative: back).
fn mass_flow(p_u: Real, p_d: Real) -> Real {
    let hi = max(p_u, p_d);
    let lo = min(p_u, p_d);
    let r = lo / max(hi, REAL_TINY);
    let magnitude = d.conductance * RHO0 * hi * psi(r);
    return select(-magnitude, magnitude, p_u >= p_d);
}

// twin: `valve_flow` — (net mass flow into a muscle at p whose valve weighs
// the supply u and the atmosphere 1 − u, air drawn from the supply), the
// supply's flow computed once for both.
fn valve_flow(u: Real, p: Real) -> vec2<Real> {
    let supply = mass_flow(d.supply, p);
    return vec2<Real>(u * supply + (1.0 - u) * mass_flow(P_A, p), u * max(supply, 0.0));
}

// twin: `smoothstep` — S(s) = 3s² − 2s³ on s clamped to [0, 1].
fn smoothstep(s: Real) -> Real {
    let c = min(max(s, 0.0), 1.0);
    return c * c * (3.0 - 2.0 * c);
}

// twin: `wrap_phase` — x mod 2π in [0, 2π).
fn wrap_phase(x: Real) -> Real {
    let q = x / TAU;
    let near = round(q);
    let fl = select(near, near - 1.0, near > q);
    var r = x - TAU * fl;
    if (r < 0.0) { r += TAU; }
    if (r >= TAU) { r -= TAU; }
    return r;
}

// twin: `valve_command` — the fill command of a muscle whose fill interval
// starts at phase `start`: opening over w, open for 2π·duty, closing over w.
fn valve_command(phase: Real, start: Real) -> Real {
    let x = wrap_phase(phase - start);
    let on = TAU * d.duty;
    let w = d.switch_phase;
    return select(1.0 - smoothstep((x - on) / w), smoothstep(x / w), x < on);
}

// twin: `MuscleState`.
struct MuscleState {
    chain: PneumaticChain,
    drawn: Real,
    rate: Real,
    rate_ddot: Real,
}

// twin: `pressure_rate` — the polytropic (ṗ, ∂ṗ/∂ḋ) of gas in V = V_m(ε) +
// V_dead with the volume change solved in closed form.
fn pressure_rate(p: Real, mdot: Real, v: Real, vm_prime: Real, eps_d: Real, eps_p: Real, ddot: Real) -> vec2<Real> {
    let n = d.polytropic;
    let npv = n * p / v;
    let denominator = 1.0 + npv * vm_prime * eps_p;
    let rate_ddot = -(npv * vm_prime * eps_d) / denominator;
    let rate = (n * R_T0 * mdot / v - npv * vm_prime * eps_d * ddot) / denominator;
    return vec2<Real>(rate, rate_ddot);
}

// twin: `muscle_state` — the chain at span `span` (changing at `ddot`) and
// pressure p under command u, its valve's flows and ṗ.
fn muscle_state(span: Real, ddot: Real, p: Real, u: Real) -> MuscleState {
    let chain = chain_pneumatic(span, p);
    let flow = valve_flow(u, p);
    let v = muscle_volume(chain.eps) + d.dead_volume;
    let rate = pressure_rate(p, flow.x, v, muscle_volume_slope(chain.eps), chain.eps_d, chain.eps_p, ddot);
    return MuscleState(chain, flow.y, rate.x, rate.y);
}

// What one muscle's state adds to the probe (twin: the per-chain terms of
// `Accumulator::add` on `ChainSide` and `MuscleState`): its tension and
// contraction, its pull's power and saturation while its valve fills
// (u ≥ 1/2), its supply draw and gauge pressure.
fn observe_muscle(ms: MuscleState, span: Real, slope: Real, u: Real, phi_dot: Real, p: Real) {
    let tension = ms.chain.tension;
    p_max_tension = max(p_max_tension, tension);
    if (ms.chain.is_active) {
        let lm = span - (d.ls0 + tension / d.k);
        p_max_contraction = max(p_max_contraction, (d.lm0 - lm) / d.lm0);
    }
    if (u >= 0.5) {
        p_power += max(0.0, -(tension * slope * phi_dot));
        if (ms.chain.out_of_stroke) { p_saturated += 1.0; }
    }
    p_air += ms.drawn;
    p_max_pressure = max(p_max_pressure, p - P_A);
}

// twin: `Dynamics::add_muscles` — each joint's muscles on the valve
// schedule at its phase ψj = ωt + (j − 1)β (the right fills from ψ ≡ π, the
// left from ψ ≡ 0), their pull on Q_φj, their ṗ into `pressure_rates`, and
// the joint's viscous damping. With `linearise`: K gains the damping, P the
// pull's forward difference in φj at fixed pressures, and the air_*
// couplings each muscle's.
fn add_muscles(t: Real, linearise: bool) {
    let nl = d.links;
    let n = nl + 2u;
    for (var j = 1u; j < nl; j++) {
        let phi = ys[2u + j];
        let phi_dot = ys[n + 2u + j];
        let sin_phi = sin_t[j] * cos_t[j - 1u] - cos_t[j] * sin_t[j - 1u];
        let cos_phi = cos_t[j] * cos_t[j - 1u] + sin_t[j] * sin_t[j - 1u];
        let phase = d.omega * t + Real(j - 1u) * d.phase;
        let c = 2u + j;
        var pull: Real = 0.0;
        var sd: array<vec2<Real>, 2>;
        var state: array<MuscleState, 2>;
        var cmd: array<Real, 2>;
        for (var side = 0u; side < 2u; side++) {
            let m = 2u * (j - 1u) + side;
            let s = select(Real(-1.0), Real(1.0), side == 0u);
            cmd[side] = valve_command(phase, select(Real(0.0), PI, side == 0u));
            sd[side] = chain_span(s, sin_phi, cos_phi);
            let p = ys[2u * n + m];
            state[side] = muscle_state(sd[side].x, sd[side].y * phi_dot, p, cmd[side]);
            let tension = state[side].chain.tension;
            rhs[c] -= tension * sd[side].y;
            pull += tension * sd[side].y;
            pressure_rates[m] = state[side].rate;
            observe_muscle(state[side], sd[side].x, sd[side].y, cmd[side], phi_dot, p);
        }
        if (linearise) {
            let taken = (phi + ANGLE_STEP) - phi;
            let sin_m = sin_phi * COS_STEP + cos_phi * SIN_STEP;
            let cos_m = cos_phi * COS_STEP - sin_phi * SIN_STEP;
            var pull_moved: Real = 0.0;
            for (var side = 0u; side < 2u; side++) {
                let m = 2u * (j - 1u) + side;
                let s = select(Real(-1.0), Real(1.0), side == 0u);
                let p = ys[2u * n + m];
                let here = state[side];
                let sd2 = chain_span(s, sin_m, cos_m);
                let moved = muscle_state(sd2.x, sd2.y * phi_dot, p, cmd[side]);
                pull_moved += moved.chain.tension * sd2.y;
                let step = max(abs(p), P_A) * PRESSURE_STEP;
                let raised = p + step;
                let pumped = muscle_state(sd[side].x, sd[side].y * phi_dot, raised, cmd[side]);
                air_force[m] = -(sd[side].y * d.k * d.lm0 * here.chain.eps_p);
                air_rate[m] = here.rate_ddot * sd[side].y;
                // ṗ's slopes (twin: `one_sided`): forward differences, or
                // backward where the forward point lies in another chain
                // case, computed only then.
                air_angle[m] = (moved.rate - here.rate) / taken;
                if (!same_case(here.chain, moved.chain)) {
                    let sd0 = chain_span(s, sin_phi * COS_STEP - cos_phi * SIN_STEP, cos_phi * COS_STEP + sin_phi * SIN_STEP);
                    let back = muscle_state(sd0.x, sd0.y * phi_dot, p, cmd[side]);
                    air_angle[m] = (here.rate - back.rate) / (phi - (phi - ANGLE_STEP));
                }
                air_pressure[m] = (pumped.rate - here.rate) / (raised - p);
                if (!same_case(here.chain, pumped.chain)) {
                    let lowered = p - step;
                    let bled = muscle_state(sd[side].x, sd[side].y * phi_dot, lowered, cmd[side]);
                    air_pressure[m] = (here.rate - bled.rate) / (p - lowered);
                }
            }
            stiffness[c * n + c] += (pull_moved - pull) / taken;
        }
        rhs[c] -= d.joint_damping * phi_dot;
        if (linearise) { damping[packed(c, c)] += d.joint_damping; }
    }
}

// ---- §4: friction ----
// twin: `friction::body_force` — the body-frame force (f_n, f_t) and its
// slopes (−∂f_n/∂v_n, −∂f_t/∂v_t); K clips the second at 0
// (`friction::damping_slope`), P does not.
fn friction(vn: Real, vt: Real) -> vec4<Real> {
    let weight_n = d.m * d.g;
    let s_n = r_tanh(vn / d.eps);
    let s_t = r_tanh(vt / d.eps);
    let mean = 0.5 * (d.mu_f + d.mu_b);
    let skew = 0.5 * (d.mu_f - d.mu_b);
    let mu_t = mean + skew * s_t;
    let slope_n = d.mu_n * weight_n * (1.0 - s_n * s_n) / d.eps;
    let slope_t = weight_n * (mean + 2.0 * skew * s_t) * (1.0 - s_t * s_t) / d.eps;
    return vec4<Real>(-d.mu_n * weight_n * s_n, -mu_t * weight_n * s_t, slope_n, slope_t);
}

// twin: `friction::damping_slope` — the slopes as K takes them.
fn damping_slope(slope: vec2<Real>) -> vec2<Real> { return vec2<Real>(slope.x, max(slope.y, 0.0)); }

// ---- §1–§4: the equations of motion ----
// twins: the `Dynamics` functions of the same names (src/model/dynamics.rs)
// and `model::linearisation::add_friction`: the same recursions over the
// links, in the same order of operations.

fn dot2(a: vec2<Real>, b: vec2<Real>) -> Real { return a.x * b.x + a.y * b.y; }

// A symmetric 2×2 matrix as (xx, xy, yy): kr r rᵀ + ku u uᵀ, and its product with v.
fn sym_outer(kr: Real, r: vec2<Real>, ku: Real, ua: vec2<Real>) -> vec3<Real> {
    return vec3<Real>(kr * r.x * r.x + ku * ua.x * ua.x, kr * r.x * r.y + ku * ua.x * ua.y, kr * r.y * r.y + ku * ua.y * ua.y);
}

fn sym_apply(s: vec3<Real>, v: vec2<Real>) -> vec2<Real> {
    return vec2<Real>(s.x * v.x + s.y * v.y, s.y * v.x + s.z * v.y);
}

// kinematics: link angles and rates (2), (14), their trigonometry and the
// centre velocities ċ_i = (ẋ, ẏ) − Σ_{k<i} h1 θ̇k r_k − (h1/2) θ̇i r_i, in
// O(N). Returns Σ θi.
fn kinematics() -> Real {
    let nl = d.links;
    let n = nl + 2u;
    let half = 0.5 * d.h1;
    var th = ys[2];
    var om = ys[n + 2u];
    var heading: Real = 0.0;
    var moving = vec2<Real>(ys[n], ys[n + 1u]);
    for (var i = 0u; i < nl; i++) {
        if (i > 0u) {
            th += ys[2u + i];
            om += ys[n + 2u + i];
        }
        omega_t[i] = om;
        heading += th;
        let s = r_sin(th);
        let c = r_cos(th);
        sin_t[i] = s;
        cos_t[i] = c;
        let r = vec2<Real>(c, s);
        cdot[i] = moving - half * om * r;
        moving = moving - d.h1 * om * r;
    }
    return heading;
}

// assemble_mass: M = Σ_i (m J_iᵀ J_i + I j_iᵀ j_i) (31), packed lower, in
// O(N²) from the suffix sums D_a = Σ_{i≥a} d_ia and E_a = Σ_{i≥a} |d_ia|²
// (a composite-rigid-body recursion; d_ia = c_i − p_a): for a ≥ b,
// M_ab = m (E_a + D_a · g_ab) + (N − a) I with g_ab = h1 Σ_{b≤k<a} u_k, and
// M_a,(x, y) = m ẑ × D_a.
fn assemble_mass() {
    let nl = d.links;
    let h1 = d.h1;
    let half = 0.5 * h1;
    var dsum = vec2<Real>(0.0, 0.0);
    var e: Real = 0.0;
    for (var back = 0u; back < nl; back++) {
        let a = nl - 1u - back;
        let ua = vec2<Real>(-sin_t[a], cos_t[a]);
        let behind = Real(back);
        // Links after a move by h1 u_a; link a's own centre is (h1/2) u_a away.
        e = e + 2.0 * h1 * (ua.x * dsum.x + ua.y * dsum.y) + behind * h1 * h1 + half * half;
        dsum = dsum + behind * h1 * ua + half * ua;
        let count = Real(nl - a);
        let ra = 2u + a;
        mass[packed(ra, 0u)] = -(d.m * dsum.y);
        mass[packed(ra, 1u)] = d.m * dsum.x;
        // Row a: M_ab for b = a, a−1, …, 0 with g_ab growing by h1 u_b.
        var g = vec2<Real>(0.0, 0.0);
        for (var k = 0u; k <= a; k++) {
            let b = a - k;
            if (b < a) { g += h1 * vec2<Real>(-sin_t[b], cos_t[b]); }
            mass[packed(ra, 2u + b)] = d.m * (e + dsum.x * g.x + dsum.y * g.y) + count * d.inertia;
        }
    }
    let total = Real(nl) * d.m;
    mass[packed(0u, 0u)] = total;
    mass[packed(1u, 0u)] = 0.0;
    mass[packed(1u, 1u)] = total;
}

// bias_forces: the bias b = Σ_i m J_iᵀ (J̇_i q̇) as link forces −m J̇_i q̇,
// J̇_i q̇ = −Σ_{k<i} h1 u(θk) θ̇k² − (h1/2) u(θi) θ̇i², into `link_force`.
fn bias_forces() {
    let half = 0.5 * d.h1;
    var acc = vec2<Real>(0.0, 0.0);
    for (var i = 0u; i < d.links; i++) {
        let ua = vec2<Real>(-sin_t[i], cos_t[i]);
        let w2 = omega_t[i] * omega_t[i];
        link_force[i] = -(d.m * (acc - half * ua * w2));
        acc = acc - d.h1 * ua * w2;
    }
}

// add_friction: friction (22)–(24) at each centre, added to `link_force`;
// with `linearise`, its share of K and P (friction_linearisation).
fn add_friction(linearise: bool) {
    for (var i = 0u; i < d.links; i++) {
        let r = vec2<Real>(cos_t[i], sin_t[i]);
        let ua = vec2<Real>(-sin_t[i], cos_t[i]);
        let v = cdot[i];
        let vn = dot2(v, r);
        let vt = dot2(v, ua);
        p_vn2 += vn * vn;
        let fr = friction(vn, vt);
        link_force[i] += fr.x * r + fr.y * ua;
        if (linearise) {
            link_friction[i] = LinkFriction(vec2<Real>(vn, vt), fr.xy, fr.zw);
        }
    }
    if (linearise) { friction_linearisation(); }
}

// twin: `model::linearisation::add_friction` — friction's K (packed lower)
// and P (full) in O(N²) from suffix sums over the links, from the last
// link back (docs/model.md §5 gives the sums and their shifts).
fn friction_linearisation() {
    let nl = d.links;
    let n = nl + 2u;
    let h1 = d.h1;
    let half = 0.5 * h1;
    let none = vec2<Real>(0.0, 0.0);
    var sa = vec3<Real>(0.0, 0.0, 0.0);
    var sb = vec3<Real>(0.0, 0.0, 0.0);
    var m = none;
    var e: Real = 0.0;
    var x: Real = 0.0;
    var yy = none;
    var c = none;
    var omega = none;
    var t: Real = 0.0;
    var w_sum = none;
    for (var back = 0u; back < nl; back++) {
        let a = nl - 1u - back;
        let l = link_friction[a];
        let r = vec2<Real>(cos_t[a], sin_t[a]);
        let ua = vec2<Real>(-sin_t[a], cos_t[a]);
        let rate = omega_t[a];
        // The shifts from a + 1 to a of the links after a.
        let dd = h1 * r;
        let da = -(h1 * rate) * ua;
        let sa_dd = sym_apply(sa, dd);
        e = e + 2.0 * dot2(dd, m) + dot2(dd, sa_dd);
        m = m + sa_dd;
        let sb_dd = sym_apply(sb, dd);
        let z_after = omega - c;
        x = x + dot2(z_after, dd) - dot2(da, yy) - dot2(da, sb_dd);
        yy = yy + sb_dd;
        c = c + sym_apply(sb, da);
        t -= h1 * dot2(ua, w_sum);
        // Link a's own term: d_aa = (h1/2) r_a, A_a(a) = −(h1/2) θ̇a u_a.
        let d_own = half * r;
        let turn_own = -(half * rate) * ua;
        let k = damping_slope(l.slope);
        let a_own = sym_outer(k.x, r, k.y, ua);
        let b_own = sym_outer(l.slope.x, r, l.slope.y, ua);
        let om = (l.force.x + l.slope.y * l.velocity.x) * ua + (-(l.slope.x * l.velocity.y) - l.force.y) * r;
        let world = l.force.x * r + l.force.y * ua;
        let a_d = sym_apply(a_own, d_own);
        e += dot2(d_own, a_d);
        m = m + a_d;
        let b_turn = sym_apply(b_own, turn_own);
        x += dot2(om - b_turn, d_own);
        yy = yy + sym_apply(b_own, d_own);
        c = c + b_turn;
        omega = omega + om;
        t -= half * dot2(ua, world);
        w_sum = w_sum + world;
        sa = sa + a_own;
        sb = sb + b_own;
        suffix[a] = Suffix(e, m, x, yy, omega - c, t, dd, da);
    }
    // K: the translational block, then row 2 + a.
    damping[packed(0u, 0u)] += sa.x;
    damping[packed(1u, 0u)] += sa.y;
    damping[packed(1u, 1u)] += sa.z;
    for (var a = 0u; a < nl; a++) {
        let s = suffix[a];
        damping[packed(2u + a, 0u)] -= s.m.x;
        damping[packed(2u + a, 1u)] -= s.m.y;
        var g = none;
        for (var k = 0u; k <= a; k++) {
            let b = a - k;
            if (b < a) { g = g + suffix[b].step; }
            damping[packed(2u + a, 2u + b)] += s.e + dot2(s.m, g);
        }
    }
    // P: the x and y rows, then row 2 + b, column 2 + a.
    for (var a = 0u; a < nl; a++) {
        stiffness[2u + a] -= suffix[a].z.x;
        stiffness[n + 2u + a] -= suffix[a].z.y;
    }
    for (var b = 0u; b < nl; b++) {
        let s = suffix[b];
        let row = (2u + b) * n + 2u;
        // a ≤ b, from b down: α_ab grows by −h1 θ̇a u_a.
        var alpha = none;
        for (var k = 0u; k <= b; k++) {
            let a = b - k;
            if (a < b) { alpha = alpha + suffix[a].turn; }
            stiffness[row + a] += s.x - dot2(s.y, alpha) - s.t;
        }
        // a > b, from b + 1 up: g_ab grows by h1 r_(a−1).
        var g = none;
        for (var a = b + 1u; a < nl; a++) {
            g = g + suffix[a - 1u].step;
            let sa2 = suffix[a];
            stiffness[row + a] += sa2.x + dot2(sa2.z, g) - sa2.t;
        }
    }
}

// apply_link_forces: Q = Σ_i J_iᵀ F_i for the link forces, in O(N): x and
// y take Σ_i F_i, angle a takes −Σ_{i≥a} d'_ia · F_i (d'_ia = Σ_{k=a}^{i}
// ℓ_k r_k), summed from the last link back by d'_ia = d'_i,a+1 + h1 r_a.
fn apply_link_forces() {
    let nl = d.links;
    let half = 0.5 * d.h1;
    var sum = vec2<Real>(0.0, 0.0);
    var moment: Real = 0.0;
    for (var back = 0u; back < nl; back++) {
        let a = nl - 1u - back;
        let r = vec2<Real>(cos_t[a], sin_t[a]);
        let fa = link_force[a];
        moment = moment + d.h1 * (r.x * sum.x + r.y * sum.y) + half * (r.x * fa.x + r.y * fa.y);
        sum = sum + fa;
        rhs[2u + a] = -moment;
    }
    rhs[0] = sum.x;
    rhs[1] = sum.y;
}

// twin: `Dynamics::add_chains` — §3 control and §2 chains, joint by joint.
fn add_chains(t: Real, linearise: bool) {
    let nl = d.links;
    let n = nl + 2u;
    let wt = d.omega * t;
    let clock_s = r_sin(wt);
    let clock_c = r_cos(wt);
    // gait::Wave::clock: the recorded series' harmonics at t, shared by every joint.
    let nh = d.gait_harmonics;
    var rate_on: Real = 1.0;
    if (nh > 0u) {
        var tau = t;
        if (d.gait_repeat == 0u) {
            if (t < 0.0 || t > d.gait_span) { rate_on = 0.0; }
            tau = min(max(t, 0.0), d.gait_span);
        }
        let th = d.gait_omega0 * tau;
        let s1 = r_sin(th);
        let c1 = r_cos(th);
        var hc = c1;
        var hs = s1;
        for (var k = 0u; k < nh; k++) {
            harm_c[k] = hc;
            harm_s[k] = hs;
            let next_c = hc * c1 - hs * s1;
            hs = hs * c1 + hc * s1;
            hc = next_c;
        }
    }
    for (var j = 1u; j < nl; j++) {
        let phi = ys[2u + j];
        let phi_dot = ys[n + 2u + j];
        let sw = clock_s * off_c[j - 1u] + clock_c * off_s[j - 1u];   // sin(ωt + (j−1)β)
        let cw = clock_c * off_c[j - 1u] - clock_s * off_s[j - 1u];   // cos(ωt + (j−1)β)
        var phi_d = d.amplitude * sw;
        var phi_d_dot = d.amplitude * d.omega * cw;
        if (nh > 0u) {
            // gait::Wave::target.
            let base = d.gait_offset + (j - 1u) * (2u * nh + 1u);
            phi_d = gait_coef[base];
            var rate: Real = 0.0;
            for (var k = 0u; k < nh; k++) {
                let a = gait_coef[base + 1u + 2u * k];
                let b = gait_coef[base + 2u + 2u * k];
                phi_d += a * harm_c[k] + b * harm_s[k];
                rate += Real(k + 1u) * (b * harm_c[k] - a * harm_s[k]);
            }
            phi_d_dot = rate * d.gait_omega0 * rate_on;
        }
        let tau = d.kp * (phi_d - phi) + d.kd * (phi_d_dot - phi_dot);  // (25)
        // φj = θ(j+1) − θj.
        let sin_phi = sin_t[j] * cos_t[j - 1u] - cos_t[j] * sin_t[j - 1u];
        let cos_phi = cos_t[j] * cos_t[j - 1u] + sin_t[j] * sin_t[j - 1u];
        let sd_r = chain_span(1.0, sin_phi, cos_phi);
        let sd_l = chain_span(-1.0, sin_phi, cos_phi);
        let right = chain_resolve(sd_r, tau, chain_activated(1.0, tau), phi_dot);
        let left = chain_resolve(sd_l, tau, chain_activated(-1.0, tau), phi_dot);
        rhs[2u + j] -= right.x * sd_r.y + left.x * sd_l.y;
        if (linearise) {
            let c = 2u + j;
            if ((right.y + left.y) > 0.0) { damping[packed(c, c)] += d.kd; }
            // P's chain share: a forward difference in φj alone.
            let stepped = phi + ANGLE_STEP;
            let taken = stepped - phi;
            let sin_m = sin_phi * COS_STEP + cos_phi * SIN_STEP;
            let cos_m = cos_phi * COS_STEP - sin_phi * SIN_STEP;
            let tau_m = d.kp * (phi_d - stepped) + d.kd * (phi_d_dot - phi_dot);
            let moved = chain_pull(1.0, sin_m, cos_m, tau_m) + chain_pull(-1.0, sin_m, cos_m, tau_m);
            let here = right.x * sd_r.y + left.x * sd_l.y;
            stiffness[c * n + c] += (moved - here) / taken;
        }
    }
}

// twin: `Dynamics::evaluate` — kinematics, assemble_mass, bias_forces,
// add_friction (with its linearisation), apply_link_forces, add_chains,
// observe_body, solve_accelerations, on `ys`. Returns false if M cannot be
// factorised; MODE_NET_FORCE stops before observe_body and solves nothing.
fn evaluate(t: Real, mode: u32) -> bool {
    let nl = d.links;
    let n = nl + 2u;
    let half = 0.5 * d.h1;
    let linearise = mode == MODE_LINEARISE;
    if (linearise) {
        for (var c = 0u; c < n * (n + 1u) / 2u; c++) { damping[c] = 0.0; }
        for (var c = 0u; c < n * n; c++) { stiffness[c] = 0.0; }
    }
    p_vn2 = 0.0;
    p_power = 0.0;
    p_saturated = 0.0;
    p_max_tension = 0.0;
    p_max_contraction = 0.0;
    p_air = 0.0;
    p_max_pressure = 0.0;
    let heading = kinematics();
    assemble_mass();
    bias_forces();
    add_friction(linearise);
    apply_link_forces();

    if (d.pneumatic != 0u) { add_muscles(t, linearise); } else { add_chains(t, linearise); }

    if (mode == MODE_NET_FORCE) { return true; }

    // observe_body: heading, centre of mass and forward speed (16)–(18).
    var vsum = vec2<Real>(0.0, 0.0);
    var csum = vec2<Real>(0.0, 0.0);
    var joint = vec2<Real>(ys[0], ys[1]);
    for (var i = 0u; i < nl; i++) {
        vsum += cdot[i];
        let ua = vec2<Real>(-sin_t[i], cos_t[i]);
        csum += joint + half * ua;
        joint += d.h1 * ua;
    }
    let mean_heading = heading / Real(nl);
    let pv = vsum / Real(nl);
    p_com = csum / Real(nl);
    p_vt = pv.y * r_cos(mean_heading) - pv.x * r_sin(mean_heading);
    p_vn2 = p_vn2 / Real(nl);
    p_saturated = p_saturated / Real(nl - 1u);
    if (mode == MODE_PROBE) { return true; }

    // solve_accelerations: M q̈ = Q − b with (x, y) eliminated first (their
    // block is N m I₂), then Cholesky on the N×N Schur complement.
    let total = mass[0];
    let rx = rhs[0];
    let ry = rhs[1];
    for (var a = 0u; a < nl; a++) {
        let ba = vec2<Real>(mass[packed(2u + a, 0u)], mass[packed(2u + a, 1u)]);
        for (var b = 0u; b <= a; b++) {
            let bb = vec2<Real>(mass[packed(2u + b, 0u)], mass[packed(2u + b, 1u)]);
            schur[packed(a, b)] = mass[packed(2u + a, 2u + b)] - dot(ba, bb) / total;
        }
        rhs[2u + a] -= dot(ba, vec2<Real>(rx, ry)) / total;
    }
    for (var j = 0u; j < nl; j++) {
        var diag = schur[packed(j, j)];
        for (var k = 0u; k < j; k++) { diag -= schur[packed(j, k)] * schur[packed(j, k)]; }
        if (!(diag > 0.0) || !(diag <= REAL_BIG)) { return false; }
        let l_jj = sqrt(diag);
        schur[packed(j, j)] = l_jj;
        for (var i = j + 1u; i < nl; i++) {
            var s = schur[packed(i, j)];
            for (var k = 0u; k < j; k++) { s -= schur[packed(i, k)] * schur[packed(j, k)]; }
            schur[packed(i, j)] = s / l_jj;
        }
    }
    for (var i = 0u; i < nl; i++) {
        var s = rhs[2u + i];
        for (var k = 0u; k < i; k++) { s -= schur[packed(i, k)] * rhs[2u + k]; }
        rhs[2u + i] = s / schur[packed(i, i)];
    }
    for (var ii = 0u; ii < nl; ii++) {
        let i = nl - 1u - ii;
        var s = rhs[2u + i];
        for (var k = i + 1u; k < nl; k++) { s -= schur[packed(k, i)] * rhs[2u + k]; }
        rhs[2u + i] = s / schur[packed(i, i)];
    }
    var sx = rx;
    var sy = ry;
    for (var a = 0u; a < nl; a++) {
        sx -= mass[packed(2u + a, 0u)] * rhs[2u + a];
        sy -= mass[packed(2u + a, 1u)] * rhs[2u + a];
    }
    rhs[0] = sx / total;
    rhs[1] = sy / total;
    for (var c = 0u; c < n; c++) {
        dy[c] = ys[n + c];
        dy[n + c] = rhs[c];
    }
    for (var c = 2u * n; c < state_len(); c++) { dy[c] = pressure_rates[c - 2u * n]; }
    return true;
}

// twin: `Dynamics::linearise` — f, M, K and P at (t, ys) (into `dy`,
// `mass`, `damping`, `stiffness`).
fn linearise(t: Real) -> bool {
    return evaluate(t, MODE_LINEARISE);
}

// twin: `Stiff::keep_linearisation` — the new linearisation point.
fn keep_linearisation() {
    let n = d.links + 2u;
    for (var c = 0u; c < n * (n + 1u) / 2u; c++) {
        lin_mass[c] = mass[c];
        lin_damping[c] = damping[c];
    }
}

// twin: `Accumulator::add` — the sample at t_k from the probe.
fn accumulate(tk: Real) {
    let first = st.acc_samples <= 0.0;
    if (!first) {
        let half_dt = 0.5 * (tk - st.last_t);
        st.acc_vt += half_dt * (st.last_vt + p_vt);
        st.acc_vn2 += half_dt * (st.last_vn2 + p_vn2);
        st.acc_power += half_dt * (st.last_power + p_power);
        st.acc_saturated += half_dt * (st.last_saturated + p_saturated);
        st.acc_air += half_dt * (st.last_air + p_air);
        st.max_vt = max(st.max_vt, p_vt);
    } else {
        st.max_vt = p_vt;
        st.first_x = p_com.x;
        st.first_y = p_com.y;
    }
    st.last_vt = p_vt;
    st.last_vn2 = p_vn2;
    st.last_power = p_power;
    st.last_saturated = p_saturated;
    st.last_air = p_air;
    st.last_t = tk;
    st.max_tension = max(st.max_tension, p_max_tension);
    st.max_contraction = max(st.max_contraction, p_max_contraction);
    st.max_pressure = max(st.max_pressure, p_max_pressure);
    // twin: `max_joint` — the largest |φj| of the sampled state (in ys).
    for (var j = 1u; j < d.links; j++) { st.max_joint = max(st.max_joint, abs(ys[2u + j])); }
    st.last_x = p_com.x;
    st.last_y = p_com.y;
    st.acc_samples += 1.0;
}

// twin: `Stiff::attempt` — one step of size h from (t, y) into y1: returns
// (scaled error norm, factorised, converged) and counts right-hand sides.
fn stiff_attempt(t: Real, h: Real) -> vec3<Real> {
    let n = d.links + 2u;
    let dim = state_len();
    let muscles = dim - 2u * n;
    let hg = h * GAMMA;
    let inv_hg = 1.0 / hg;
    for (var a = 0u; a < n; a++) {
        for (var b = 0u; b < n; b++) {
            w[a * n + b] = lin_mass[sym(a, b)] * inv_hg + lin_damping[sym(a, b)] + hg * stiffness[a * n + b];
        }
    }
    // With air, each muscle's pressure eliminated: W on its joint loses
    // hγ E (∂ṗ/∂φ̇ + hγ ∂ṗ/∂φ) / (1 − hγ ∂ṗ/∂p).
    for (var m = 0u; m < muscles; m++) {
        let c = 3u + m / 2u;
        let pivot = 1.0 / (1.0 - hg * air_pressure[m]);
        air_pivot[m] = pivot;
        w[c * n + c] -= hg * air_force[m] * (air_rate[m] + hg * air_angle[m]) * pivot;
    }
    // lu_factor, no pivoting.
    var ok = true;
    for (var k = 0u; k < n; k++) {
        var pivot = w[k * n + k];
        if (!(abs(pivot) > 0.0) || !(abs(pivot) <= REAL_BIG)) { ok = false; pivot = 1.0; }
        w[k * n + k] = pivot;
        for (var i = k + 1u; i < n; i++) {
            let l = w[i * n + k] / pivot;
            w[i * n + k] = l;
            for (var j = k + 1u; j < n; j++) { w[i * n + j] -= l * w[k * n + j]; }
        }
    }
    var converged = true;
    for (var c = 0u; c < dim; c++) {
        // Lengths scale with h1, angles with 1 rad, pressures with P_a.
        var scale: Real = 1.0;
        if (c >= 2u * n) { scale = P_A; } else if (c % n < 2u) { scale = d.h1; }
        weight[c] = 1.0 / (d.atol * scale + d.rtol * abs(y[c]));
        u[0][c] = f[c];
    }
    for (var i = 1u; i < 4u; i++) {
        for (var c = 0u; c < dim; c++) {
            var b = y[c];
            for (var j = 0u; j < i; j++) { b += h * tab_a[i][j] * u[j][c]; }
            base[c] = b;
            ys[c] = b + hg * u[i - 1u][c];
        }
        let ti = t + tab_c[i] * h;
        var done = false;
        var last: Real = REAL_BIG;
        for (var it = 0u; it < NEWTON_ITERATIONS; it++) {
            if (!(converged && ok && !done)) { break; }
            // The residual in force form (twin: `Dynamics::net_force`):
            // W Δ_v = Q − b + M(Z)(base_v − Z_v)/(hγ) − P g_q.
            evaluate(ti, MODE_NET_FORCE);
            st.rhs += 1u;
            for (var c = 0u; c < n; c++) {
                dy[c] = base[c] + hg * ys[n + c] - ys[c];
                dy[n + c] = (base[n + c] - ys[n + c]) * inv_hg;
            }
            for (var a = 0u; a < n; a++) {
                var mv: Real = 0.0;
                var pq: Real = 0.0;
                for (var b = 0u; b < n; b++) {
                    mv += mass[sym(a, b)] * dy[n + b];
                }
                for (var b = 0u; b < n; b++) {
                    pq += stiffness[a * n + b] * dy[b];
                }
                sol[a] = rhs[a] + mv - pq;
            }
            // g_p = base_p + hγ ṗ(Z) − Z_p, and the pressures' share
            // E (g_p + hγ ∂ṗ/∂φ g_q) / (1 − hγ ∂ṗ/∂p).
            for (var m = 0u; m < muscles; m++) {
                let s = 2u * n + m;
                dy[s] = base[s] + hg * pressure_rates[m] - ys[s];
                let c = 3u + m / 2u;
                sol[c] += air_force[m] * (dy[s] + hg * air_angle[m] * dy[c]) * air_pivot[m];
            }
            // lu_solve.
            for (var a = 0u; a < n; a++) {
                var s = sol[a];
                for (var k = 0u; k < a; k++) { s -= w[a * n + k] * sol[k]; }
                sol[a] = s;
            }
            for (var aa = 0u; aa < n; aa++) {
                let a = n - 1u - aa;
                var s = sol[a];
                for (var k = a + 1u; k < n; k++) { s -= w[a * n + k] * sol[k]; }
                sol[a] = s / w[a * n + a];
            }
            var sum: Real = 0.0;
            for (var m = 0u; m < muscles; m++) {
                let c = 3u + m / 2u;
                let s = 2u * n + m;
                let dv = sol[c];
                let dp = (dy[s] + hg * air_angle[m] * dy[c] + hg * (hg * air_angle[m] + air_rate[m]) * dv) * air_pivot[m];
                ys[s] += dp;
                let r = dp * weight[s];
                sum += r * r;
            }
            for (var a = 0u; a < n; a++) {
                let dv = sol[a];
                let dq = dy[a] + hg * dv;
                ys[a] += dq;
                ys[n + a] += dv;
                let rq = dq * weight[a];
                let rv = dv * weight[n + a];
                sum += rq * rq;
                sum += rv * rv;
            }
            let norm = sqrt(sum / Real(dim));
            let known = last < REAL_BIG;
            let rate = norm / last;
            var left = norm;
            if (known && rate < 1.0) { left = rate / (1.0 - rate) * norm; }
            // Not shrinking, or not finite: stalled.
            if ((known && rate >= NEWTON_RATE) || !(norm <= REAL_BIG)) { converged = false; }
            if (norm <= 1e-3 * NEWTON_TOL || left <= NEWTON_TOL) { done = true; }
            last = norm;
        }
        converged = converged && done;
        for (var c = 0u; c < dim; c++) { u[i][c] = (ys[c] - base[c]) * inv_hg; }
        if (i == 1u) { for (var c = 0u; c < dim; c++) { mid[c] = ys[c]; } }
        if (i == 2u) { for (var c = 0u; c < dim; c++) { y1[c] = ys[c]; } }
    }
    var sum: Real = 0.0;
    for (var c = 0u; c < dim; c++) {
        let r = (ys[c] - y1[c]) * weight[c];
        sum += r * r;
        y1[c] = ys[c];
    }
    return vec3<Real>(sqrt(sum / Real(dim)), select(Real(0.0), Real(1.0), ok), select(Real(0.0), Real(1.0), converged));
}

// twin: `Stiff::sample_at` — the probe of the last evaluation is the sample
// at grid point k.
fn stiff_sample(tk: Real, k: u32) {
    if (k >= d.first) { accumulate(tk); }
}

// twin: `Dense::at` — the step's dense output, the quadratic through the
// stage values y_n (θ = 0), Y_2 (θ = c_2) and y_{n+1} (θ = 1).
fn dense_output(theta: Real, y0: Real, ym: Real, y1v: Real) -> Real {
    let a = (ym - y1v) * DENSE_INV_C2M1;
    let b = (ym - y0) * DENSE_INV_C2;
    return y1v + (theta - 1.0) * (a + (theta - DENSE_C2) * (a - b));
}

// twin: `Stiff::sample_step` — the grid points inside the accepted step
// from t to t1, each from the dense output with its probe evaluated there.
// Returns the probes evaluated (they count against the dispatch's budget).
fn stiff_sample_step(t: Real, t1: Real) -> u32 {
    let dim = state_len();
    let span = t1 - t;
    var probes = 0u;
    loop {
        let tk = Real(st.k) * d.sample_s;
        if (st.k > d.last || !(tk <= t1)) { break; }
        // Points before the first sample are not evaluated.
        if (st.k >= d.first) {
            let theta = (tk - t) / span;
            for (var c = 0u; c < dim; c++) { ys[c] = dense_output(theta, y[c], mid[c], y1[c]); }
            evaluate(tk, MODE_PROBE);
            st.rhs += 1u;
            probes += 1u;
            stiff_sample(tk, st.k);
        }
        st.k += 1u;
    }
    return probes;
}

// Whether loops still run: a loop the compiler cannot fold must run
// `links` times. Checked before any status is reported, because a driver
// that cuts loops short first corrupts the state.
fn loops_still_run() -> bool {
    var k = 0u;
    for (var i = 0u; i < d.links; i++) { k += 1u; }
    return k == d.links;
}

// twin: `Stiff::run`, resumable: up to `slice.attempts` step attempts per
// dispatch, the integration's place kept in `states`.
// Design idx into `d`, with its wave's phase offsets (twin: `control::Wave::new`).
fn load_design(idx: u32) {
    d = designs[idx];
    for (var j = 0u; j + 1u < d.links; j++) {
        off_s[j] = r_sin(Real(j) * d.phase);
        off_c[j] = r_cos(Real(j) * d.phase);
    }
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let idx = gid.x;
    if (idx >= slice.count) { return; }
    st = states[idx];
    if (st.status != STATUS_RUNNING) { return; }
    load_design(idx);
    let dim = state_len();
    var t = st.t;
    var h = st.h;
    // The linearisation point (t, y): recomputed at each dispatch's start
    // (the same inputs give the same numbers), counted once by the CPU twin.
    for (var c = 0u; c < dim; c++) { y[c] = st.y[c]; ys[c] = y[c]; }
    if (!linearise(t)) { st.status = STATUS_DIVERGED; st.at = t; }
    for (var c = 0u; c < dim; c++) { f[c] = dy[c]; }
    keep_linearisation();
    let fresh = st.steps == 0u && st.rejected == 0u && st.k == 1u && st.acc_samples <= 0.0;
    if (st.status == STATUS_RUNNING && fresh) { stiff_sample(t, 0u); }
    // A grid with no point after t = 0 is done at the start.
    if (st.status == STATUS_RUNNING && st.k > d.last) { st.status = STATUS_DONE; }
    // The dispatch's budget, in step attempts; PROBES_PER_ATTEMPT samples'
    // probes count as one (llvmpipe's loop limiter counts every iteration).
    var attempts = 0u;
    var probes = 0u;
    loop {
        if (st.status != STATUS_RUNNING || attempts * PROBES_PER_ATTEMPT + probes >= slice.attempts * PROBES_PER_ATTEMPT) { break; }
        if (st.steps + st.rejected >= d.max_steps) { st.status = STATUS_STEP_LIMIT; st.at = t; break; }
        attempts += 1u;
        // Only the last step is cut, to end on the grid's last point (f64);
        // f32 steps land on every grid point (LAND_EVERY_SAMPLE).
        var t_land = Real(d.last) * d.sample_s;
        if (LAND_EVERY_SAMPLE) { t_land = Real(st.k) * d.sample_s; }
        let lands = 1.1 * h >= t_land - t;
        var h_try = h;
        if (lands) { h_try = t_land - t; }
        let res = stiff_attempt(t, h_try);
        let ok = res.y > 0.5;
        let converged = res.z > 0.5;
        var t1 = t + h_try;
        if (lands) { t1 = t_land; }
        let accept = ok && converged && res.x <= 1.0;
        if (!ok) { st.status = STATUS_DIVERGED; st.at = t; }
        var moved = false;
        if (accept) {
            st.steps += 1u;
            probes += stiff_sample_step(t, t1);
            if (st.k > d.last) {
                st.status = STATUS_DONE;
                moved = true;
            } else {
                for (var c = 0u; c < dim; c++) { ys[c] = y1[c]; }
                let ok1 = linearise(t1);
                st.rhs += 1u;
                if (!ok1) { st.status = STATUS_DIVERGED; st.at = t1; }
                moved = ok1;
                if (moved) {
                    for (var c = 0u; c < dim; c++) { y[c] = y1[c]; f[c] = dy[c]; }
                    keep_linearisation();
                }
            }
        }
        if (moved) { t = t1; }
        if (ok && !accept) { st.rejected += 1u; }
        // The error test's proposal; a step cut short to land keeps h.
        var err = res.x;
        if (!(err <= REAL_BIG)) { err = 1e30; }
        var proposal = SAFETY / sqrt(sqrt(max(err, 1e-30)));
        if (!converged) { proposal = NEWTON_SHRINK; }
        var cap: Real = 1.0;
        if (st.grew != 0u) { cap = GROW; }
        var next = h_try * min(max(proposal, SHRINK), cap);
        if (moved && lands) { next = max(next, h); }
        h = next;
        st.grew = select(0u, 1u, accept);
        if (st.status == STATUS_RUNNING && h < UNDERFLOW * max(abs(t), 1.0)) { st.status = STATUS_UNDERFLOW; st.at = t; }
    }
    if (!loops_still_run()) { st.status = STATUS_FAULT; }
    st.t = t;
    st.h = h;
    for (var c = 0u; c < dim; c++) { st.y[c] = y[c]; }
    if (st.status == STATUS_RUNNING) { atomicAdd(&running, 1u); }
    states[idx] = st;
}
