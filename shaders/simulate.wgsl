// One invocation simulates one design: MODEL.md §1–§6, classical RK4, the
// samples of §6. Mirrors the f64 CPU reference (src/model/, src/integration/,
// src/metrics.rs), section by section; equation numbers are the paper's.
//
// Prepended at load time (src/backends/gpu/shader.rs):
//   - real_f32.wgsl or real_f64.wgsl: `alias Real`, REAL_BIG, r_sin, r_cos, r_tanh;
//   - `const MAX_LINKS: u32 = …;`, the largest N this pipeline variant serves.
//
// State layout: y = [q, q̇], q = [x, y, θ1, φ1 … φ(N−1)], n = N + 2.

const MAX_DOFS: u32 = MAX_LINKS + 2u;
const MAX_STATE: u32 = 2u * MAX_DOFS;
const MAX_PACKED: u32 = MAX_DOFS * (MAX_DOFS + 1u) / 2u;
const MAX_SCHUR: u32 = MAX_LINKS * (MAX_LINKS + 1u) / 2u;

const STATUS_RUNNING: u32 = 0u;
const STATUS_DONE: u32 = 1u;
const STATUS_DIVERGED: u32 = 2u;
// The driver stopped running the shader's loops (llvmpipe does after about
// 65 535 iterations per invocation): the state is garbage, never a result.
const STATUS_FAULT: u32 = 3u;

// One design, SI. Must be kept in sync with `DesignGpu` in
// src/backends/gpu/layout.rs (a test compares the layouts).
struct Design {
    h1: Real, h2: Real, w: Real, lm0: Real, ls0: Real, k: Real, m: Real, inertia: Real,
    kappa: Real, mu_n: Real, mu_f: Real, mu_b: Real, eps: Real, g: Real,
    alpha: Real, omega: Real, beta: Real, kp: Real, kd: Real, dt: Real,
    links: u32, n_steps: u32, first_sample: u32, _pad: u32,
}

// Where a design's integration stands between dispatches. Must be kept in
// sync with `StateF32`/`StateF64` in src/backends/gpu/layout.rs.
struct State {
    y: array<Real, 36>,
    sum_vt: Real,
    sum_vn2: Real,
    work: Real,
    max_vt: Real, max_tension: Real, max_contraction: Real,
    first_x: Real, first_y: Real, last_x: Real, last_y: Real,
    diverged_at: Real,
    step: u32, samples: u32, saturated: u32, status: u32,
}

struct Slice {
    count: u32,
    steps: u32,
    _pad0: u32,
    _pad1: u32,
}

@group(0) @binding(0) var<storage, read> designs: array<Design>;
@group(0) @binding(1) var<storage, read_write> states: array<State>;
@group(0) @binding(2) var<uniform> slice: Slice;

// ---- per-invocation workspace ----
var<private> d: Design;
var<private> ys: array<Real, MAX_STATE>;     // the stage's state
var<private> dy: array<Real, MAX_STATE>;     // its derivative
// y_n = base + inc: the state at the dispatch's start plus what this
// dispatch has added. The increment stays small, so in f32 the steps'
// rounding errors do not pile up in positions and angles: the state is
// rounded once per dispatch, not once per step. (Kahan compensation would
// do the same, but shader compilers fold `(a + b) − a` to `b`; measured on
// lavapipe, it changed nothing.)
var<private> y: array<Real, MAX_STATE>;
var<private> base: array<Real, MAX_STATE>;
var<private> inc: array<Real, MAX_STATE>;
var<private> kacc: array<Real, MAX_STATE>;   // k1 + 2 k2 + 2 k3 + k4
var<private> sin_t: array<Real, MAX_LINKS>;  // sin θi
var<private> cos_t: array<Real, MAX_LINKS>;  // cos θi
var<private> off_s: array<Real, MAX_LINKS>;  // sin (j−1)β
var<private> off_c: array<Real, MAX_LINKS>;  // cos (j−1)β
var<private> col: array<vec2<Real>, MAX_DOFS>; // columns of J_i: x, y, then angles
var<private> mass: array<Real, MAX_PACKED>;  // M, packed lower triangle
var<private> schur: array<Real, MAX_SCHUR>;  // its Schur complement
var<private> rhs: array<Real, MAX_DOFS>;     // Q − b, then q̈
// The probe: what the evaluation at a sample instant reports.
var<private> p_vt: Real;
var<private> p_vn2: Real;
var<private> p_work: Real;
var<private> p_max_tension: Real;
var<private> p_max_contraction: Real;
var<private> p_saturated: u32;

fn packed(a: u32, b: u32) -> u32 { return a * (a + 1u) / 2u + b; }


// ---- MODEL.md §2: one chain's tension, state and contributions ----
// Returns (tension, ∂d/∂φ); adds to the probe's work, saturation and maxima.
fn chain(s: Real, sin_phi: Real, cos_phi: Real, tau: Real, activated: bool, phi_dot: Real) -> vec2<Real> {
    let d2 = 2.0 * d.w * d.w * (1.0 - cos_phi) + 2.0 * d.h2 * d.h2 * (1.0 + cos_phi) + 4.0 * s * d.w * d.h2 * sin_phi;
    let span = sqrt(d2);
    let slope = ((d.w * d.w - d.h2 * d.h2) * sin_phi + 2.0 * s * d.w * d.h2 * cos_phi) / span;
    let t_passive = d.k * max(0.0, span - d.lm0 - d.ls0);
    if (!activated) {
        p_max_tension = max(p_max_tension, t_passive);
        return vec2<Real>(t_passive, slope);
    }
    let t_max = d.k * max(0.0, span - (1.0 - d.kappa) * d.lm0 - d.ls0);
    var cmd: Real = 0.0;
    if (abs(slope) >= 1e-9) { cmd = abs(tau) / abs(slope); }          // (28)
    let tension = max(min(cmd, t_max), t_passive);
    p_max_tension = max(p_max_tension, tension);
    if (t_max > 0.0 && (cmd >= t_max || cmd > t_passive)) {           // active or limit
        let lm = span - (d.ls0 + tension / d.k);
        p_max_contraction = max(p_max_contraction, (d.lm0 - lm) / d.lm0);
        if (cmd >= t_max) { p_saturated += 1u; }
    }
    p_work += max(0.0, -tension * slope * phi_dot);
    return vec2<Real>(tension, slope);
}

// ---- the derivative dy = f(t, ys); false if M cannot be factorised ----
fn evaluate(t: Real, sample: bool) -> bool {
    let nl = d.links;
    let n = nl + 2u;
    let half = 0.5 * d.h1;
    // Link angles (2) and their trigonometry.
    var th = ys[2];
    var heading: Real = 0.0;
    for (var i = 0u; i < nl; i++) {
        if (i > 0u) { th += ys[2u + i]; }
        sin_t[i] = r_sin(th);
        cos_t[i] = r_cos(th);
        heading += th;
    }
    for (var c = 0u; c < n * (n + 1u) / 2u; c++) { mass[c] = 0.0; }
    for (var c = 0u; c < n; c++) { rhs[c] = 0.0; }
    p_vn2 = 0.0;
    p_work = 0.0;
    p_max_tension = 0.0;
    p_max_contraction = 0.0;
    p_saturated = 0u;

    // §1 and §4, link by link. col[c] is ∂c_i/∂q_c: the identity for x and
    // y; for angle a (c = 2 + a), updated from link i−1:
    // col[2+a] += (h1/2)(u'(θ(i−1)) + u'(θi)) for a < i, col[2+i] =
    // (h1/2) u'(θi), u' = (−cos, −sin).
    col[0] = vec2<Real>(1.0, 0.0);
    col[1] = vec2<Real>(0.0, 1.0);
    var acc_b = vec2<Real>(0.0, 0.0);  // Σ_{k<i} −h1 u(θk) θ̇k²
    var vsum = vec2<Real>(0.0, 0.0);   // Σ ċ_i
    var omega: Real = ys[n + 2u];
    var e_prev = vec2<Real>(0.0, 0.0);
    for (var i = 0u; i < nl; i++) {
        if (i > 0u) { omega += ys[n + 2u + i]; }
        let s = sin_t[i];
        let c = cos_t[i];
        let e_half = vec2<Real>(-half * c, -half * s);
        for (var a = 0u; a < i; a++) { col[2u + a] += e_prev + e_half; }
        col[2u + i] = e_half;
        e_prev = e_half;
        let cols = 3u + i;
        // Centre velocity ċ_i = J_i q̇.
        var v = vec2<Real>(ys[n], ys[n + 1u]);
        for (var a = 0u; a <= i; a++) { v += col[2u + a] * ys[n + 2u + a]; }
        // Mass matrix M += m J_iᵀ J_i + I j_iᵀ j_i (31).
        for (var a = 0u; a < cols; a++) {
            for (var b = 0u; b <= a; b++) {
                let inertia = select(0.0, d.inertia, b >= 2u);
                mass[packed(a, b)] += d.m * dot(col[a], col[b]) + inertia;
            }
        }
        // Bias acceleration J̇_i q̇ = acc_b − (h1/2) u(θi) θ̇i².
        let u = vec2<Real>(-s, c);
        let r = vec2<Real>(c, s);
        let w2 = omega * omega;
        let acc_i = acc_b - half * w2 * u;
        acc_b -= d.h1 * w2 * u;
        // Friction (22)–(24) in the body frame, applied at c_i.
        let vn = dot(v, r);
        let vt = dot(v, u);
        let weight = d.m * d.g;
        let sgn_t = r_tanh(vt / d.eps);
        let mu_t = 0.5 * (d.mu_f + d.mu_b) + 0.5 * (d.mu_f - d.mu_b) * sgn_t;
        let force = -d.mu_n * weight * r_tanh(vn / d.eps) * r - mu_t * weight * sgn_t * u;
        // rhs += J_iᵀ (F_i − m J̇_i q̇).
        let net = force - d.m * acc_i;
        for (var a = 0u; a < cols; a++) { rhs[a] += dot(col[a], net); }
        p_vn2 += vn * vn;
        vsum += v;
    }

    // §3 control and §2 chains, joint by joint.
    let wt = d.omega * t;
    let clock_s = r_sin(wt);
    let clock_c = r_cos(wt);
    for (var j = 1u; j < nl; j++) {
        let phi = ys[2u + j];
        let phi_dot = ys[n + 2u + j];
        let sw = clock_s * off_c[j - 1u] + clock_c * off_s[j - 1u];   // sin(ωt + (j−1)β)
        let cw = clock_c * off_c[j - 1u] - clock_s * off_s[j - 1u];   // cos(ωt + (j−1)β)
        let tau = d.kp * (d.alpha * sw - phi) + d.kd * (d.alpha * d.omega * cw - phi_dot);  // (25)
        // φj = θ(j+1) − θj.
        let sin_phi = sin_t[j] * cos_t[j - 1u] - cos_t[j] * sin_t[j - 1u];
        let cos_phi = cos_t[j] * cos_t[j - 1u] + sin_t[j] * sin_t[j - 1u];
        let right = chain(1.0, sin_phi, cos_phi, tau, tau < 0.0, phi_dot);
        let left = chain(-1.0, sin_phi, cos_phi, tau, tau > 0.0, phi_dot);
        rhs[2u + j] -= right.x * right.y + left.x * left.y;
    }

    if (sample) {
        let mean_heading = heading / Real(nl);
        let pv = vsum / Real(nl);
        p_vt = pv.y * r_cos(mean_heading) - pv.x * r_sin(mean_heading);   // (18)
    }

    // Solve M q̈ = Q − b: eliminate (x, y), whose block is N m I₂, then
    // Cholesky on the N×N Schur complement S = C − Bᵀ B / (N m).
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
    return true;
}

// Centre of mass of the robot at ys: (1/N) Σ c_i (11).
fn centre_of_mass() -> vec2<Real> {
    var p = vec2<Real>(ys[0], ys[1]);
    var sum = vec2<Real>(0.0, 0.0);
    var th: Real = ys[2];
    for (var i = 0u; i < d.links; i++) {
        if (i > 0u) { th += ys[2u + i]; }
        let u = vec2<Real>(-r_sin(th), r_cos(th));
        sum += p + 0.5 * d.h1 * u;
        p += d.h1 * u;
    }
    return sum / Real(d.links);
}

// Whether loops still run: a loop the compiler cannot fold must run
// `links` times. Checked before any status is reported, because a driver
// that cuts loops short first corrupts the state (a skipped zeroing loop
// looks like a divergence).
fn loops_still_run() -> bool {
    var k = 0u;
    for (var i = 0u; i < d.links; i++) { k += 1u; }
    return k == d.links;
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let idx = gid.x;
    if (idx >= slice.count) { return; }
    var st = states[idx];
    if (st.status != STATUS_RUNNING) { return; }
    d = designs[idx];
    let n = d.links + 2u;
    let dim = 2u * n;
    for (var j = 0u; j + 1u < d.links; j++) {
        off_s[j] = r_sin(Real(j) * d.beta);
        off_c[j] = r_cos(Real(j) * d.beta);
    }
    for (var c = 0u; c < dim; c++) {
        y[c] = st.y[c];
        base[c] = st.y[c];
        inc[c] = 0.0;
    }
    // Sums over this dispatch's samples, added to the totals once at the
    // end (blocked summation, for the same reason as base + inc).
    var part_vt: Real = 0.0;
    var part_vn2: Real = 0.0;
    var part_work: Real = 0.0;
    let dt = d.dt;
    let last = min(st.step + slice.steps, d.n_steps + 1u);
    var step = st.step;
    loop {
        if (step >= last) { break; }
        let t = Real(step) * dt;
        let sampled = step >= d.first_sample;
        // Stage 1 at (t_n, y_n) is also the sample of step n.
        for (var c = 0u; c < dim; c++) { ys[c] = y[c]; }
        if (!evaluate(t, sampled)) { st.status = STATUS_DIVERGED; st.diverged_at = t; break; }
        if (sampled) {
            part_vt += p_vt;
            part_vn2 += p_vn2;
            part_work += dt * p_work;
            if (st.samples == 0u) { st.max_vt = p_vt; } else { st.max_vt = max(st.max_vt, p_vt); }
            st.max_tension = max(st.max_tension, p_max_tension);
            st.max_contraction = max(st.max_contraction, p_max_contraction);
            st.saturated += p_saturated;
            st.samples += 1u;
            if (step == d.first_sample || step == d.n_steps) {
                let p = centre_of_mass();
                if (step == d.first_sample) { st.first_x = p.x; st.first_y = p.y; }
                st.last_x = p.x;
                st.last_y = p.y;
            }
        }
        if (step == d.n_steps) { st.status = STATUS_DONE; break; }
        for (var c = 0u; c < dim; c++) { kacc[c] = dy[c]; ys[c] = y[c] + 0.5 * dt * dy[c]; }
        if (!evaluate(t + 0.5 * dt, false)) { st.status = STATUS_DIVERGED; st.diverged_at = t + 0.5 * dt; break; }
        for (var c = 0u; c < dim; c++) { kacc[c] += 2.0 * dy[c]; ys[c] = y[c] + 0.5 * dt * dy[c]; }
        if (!evaluate(t + 0.5 * dt, false)) { st.status = STATUS_DIVERGED; st.diverged_at = t + 0.5 * dt; break; }
        for (var c = 0u; c < dim; c++) { kacc[c] += 2.0 * dy[c]; ys[c] = y[c] + dt * dy[c]; }
        if (!evaluate(t + dt, false)) { st.status = STATUS_DIVERGED; st.diverged_at = t + dt; break; }
        var finite = true;
        for (var c = 0u; c < dim; c++) {
            // y += dt/6 (k1 + 2 k2 + 2 k3 + k4), as base + inc.
            inc[c] += dt / 6.0 * (kacc[c] + dy[c]);
            y[c] = base[c] + inc[c];
            finite = finite && abs(y[c]) <= REAL_BIG;
        }
        if (!finite) { st.status = STATUS_DIVERGED; st.diverged_at = Real(step + 1u) * dt; break; }
        step += 1u;
    }
    if (!loops_still_run()) { st.status = STATUS_FAULT; }
    if (st.status == STATUS_RUNNING) { st.step = step; }
    for (var c = 0u; c < dim; c++) {
        st.y[c] = y[c];
    }
    st.sum_vt += part_vt;
    st.sum_vn2 += part_vn2;
    st.work += part_work;
    states[idx] = st;
}
