//! Friction's share of the stiff integrator's linearisation, `K = −∂Q/∂q̇`
//! and `P = −∂Q/∂q`, in O(N²) from suffix sums over the links (the
//! recursion of the mass matrix's composite rigid bodies, applied to the
//! friction slopes), instead of a rank-one update of size i per link,
//! which is O(N³) (docs/model.md §5).
//!
//! Notation: link i's right and along directions `r_i = (cos θi, sin θi)`
//! and `u_i = (−sin θi, cos θi)`; `ℓ_k = h1` for k < i and h1/2 for k = i;
//! `d_ia = Σ_{k=a}^{i} ℓ_k r_k` for a ≤ i, so that the centre Jacobian is
//! `J_i[a] = −d_ia` in angle a (and the identity in x, y), and
//! `d_ib = d_ia + g_ab` with `g_ab = Σ_{k=b}^{a−1} h1 r_k` for b < a.
//!
//! - **K**: with `A_i = k_n r_i r_iᵀ + k_t u_i u_iᵀ` (friction's damping
//!   slopes), `K_ab = Σ_{i≥a} d_iaᵀ A_i d_ib = E_a + m_a · g_ab` for b ≤ a,
//!   `E_a = Σ_{i≥a} d_iaᵀ A_i d_ia`, `m_a = Σ_{i≥a} A_i d_ia`; and
//!   `K_a,(x,y) = −m_a`, `K_(x,y),(x,y) = Σ_i A_i`.
//! - **P**: with `∂ċ_i/∂q_a = A_i(a) = −Σ_{k=a}^{i} ℓ_k θ̇k u_k`, the world
//!   force's derivative is `∂w_i/∂q_a = ω_i − B_i A_i(a)`, where
//!   `B_i = s_n r_i r_iᵀ + s_t u_i u_iᵀ` (the slopes as they are) and
//!   `ω_i = (f_n + s_t v_n) u_i − (s_n v_t + f_t) r_i` (from `∂r/∂θ = u`,
//!   `∂u/∂θ = −r`, `∂v_n/∂q_a = v_t + r_i·A_i(a)`, `∂v_t/∂q_a = −v_n +
//!   u_i·A_i(a)` and `∂f = −slope · ∂v`, for a ≤ i); and the Jacobian's
//!   own turn gives `∂J_i[b]/∂q_a · w_i = −Σ_{k≥max(a,b)} ℓ_k u_k · w_i`,
//!   whose sum over i is `T_max(a,b)`. Then, with `X_a = Σ_{i≥a}
//!   ∂w_i/∂q_a · d_ia`, `Y_a = Σ_{i≥a} B_i d_ia` and `Z_a = Σ_{i≥a}
//!   ∂w_i/∂q_a`:
//!   `P_ba = X_b − Y_b · α_ab − T_b` for b ≥ a (`α_ab = −Σ_{k=a}^{b−1}
//!   h1 θ̇k u_k`), `P_ba = X_a + Z_a · g_ab − T_a` for b < a, and
//!   `P_(x,y),a = −Z_a`.
//!
//! Every suffix sum moves from a + 1 to a by the shifts `d_ia = d_i,a+1 +
//! h1 r_a` and `A_i(a) = A_i(a+1) − h1 θ̇a u_a` (i > a), then takes link a's
//! own term. Twin: `friction_linearisation` in shaders/simulate.wgsl.

use super::friction::damping_slope;
use super::kinematics::{along, right, to_world};
use crate::real::Real;

/// One link's friction at the linearisation point (its angle and rate are
/// the dynamics' own).
#[derive(Clone, Copy, Debug, Default)]
pub struct LinkFriction<R> {
    /// Body-frame velocity `(v_n, v_t)` and force `(f_n, f_t)`.
    pub velocity: [R; 2],
    pub force: [R; 2],
    /// The force's slopes `(−∂f_n/∂v_n, −∂f_t/∂v_t)` as P takes them (K
    /// takes them through [`damping_slope`]).
    pub slope: [R; 2],
}

/// A symmetric 2×2 matrix `[xx, xy, yy]`.
type Sym<R> = [R; 3];

#[inline(always)]
fn outer<R: Real>(kr: R, r: [R; 2], ku: R, u: [R; 2]) -> Sym<R> {
    [
        kr * r[0] * r[0] + ku * u[0] * u[0],
        kr * r[0] * r[1] + ku * u[0] * u[1],
        kr * r[1] * r[1] + ku * u[1] * u[1],
    ]
}

#[inline(always)]
fn apply<R: Real>(s: Sym<R>, v: [R; 2]) -> [R; 2] {
    [s[0] * v[0] + s[1] * v[1], s[1] * v[0] + s[2] * v[1]]
}

#[inline(always)]
fn dot<R: Real>(a: [R; 2], b: [R; 2]) -> R {
    a[0] * b[0] + a[1] * b[1]
}

#[inline(always)]
fn add<R: Real>(a: [R; 2], b: [R; 2]) -> [R; 2] {
    [a[0] + b[0], a[1] + b[1]]
}

#[inline(always)]
fn scaled<R: Real>(k: R, v: [R; 2]) -> [R; 2] {
    [k * v[0], k * v[1]]
}

/// The suffix sums at angle a (see the module's notes), and the shifts
/// that move the links after a from a + 1 to a: `h1 r_a` in d and
/// `−h1 θ̇a u_a` in A (the fills below walk the same steps).
#[derive(Clone, Copy, Default)]
pub struct Suffix<R> {
    e: R,
    m: [R; 2],
    x: R,
    y: [R; 2],
    z: [R; 2],
    t: R,
    step: [R; 2],
    turn: [R; 2],
}

/// Adds friction's K (lower triangle) and P (full) of the links `links`,
/// at angles with sines and cosines `trig` turning at `rate`, to `damping`
/// and `stiffness` (row-major n×n, n = links + 2), with `sums` as scratch
/// (one per link). O(N²).
#[inline(always)]
pub fn add_friction<R: Real>(
    links: &[LinkFriction<R>],
    trig: &[(R, R)],
    rate: &[R],
    h1: R,
    sums: &mut [Suffix<R>],
    damping: &mut [R],
    stiffness: &mut [R],
) {
    let count = links.len();
    let sums = &mut sums[..count];
    let n = count + 2;
    let z = R::zero();
    let half = R::splat(0.5) * h1;
    // Running sums over i > a, moved to i ≥ a at each a.
    let (mut sa, mut sb) = ([z; 3], [z; 3]);
    let (mut m, mut e) = ([z; 2], z);
    let (mut x, mut y, mut c, mut omega) = (z, [z; 2], [z; 2], [z; 2]);
    let (mut t, mut w_sum) = (z, [z; 2]);
    for a in (0..count).rev() {
        let l = &links[a];
        let (sin, cos) = trig[a];
        let (r, u, rate) = (right(sin, cos), along(sin, cos), rate[a]);
        // The shifts from a + 1 to a of the links after a.
        let dd = scaled(h1, r);
        let da = scaled(-(h1 * rate), u);
        let sa_dd = apply(sa, dd);
        e = e + R::splat(2.0) * dot(dd, m) + dot(dd, sa_dd);
        m = add(m, sa_dd);
        let sb_dd = apply(sb, dd);
        let z_after = [omega[0] - c[0], omega[1] - c[1]];
        x = x + dot(z_after, dd) - dot(da, y) - dot(da, sb_dd);
        y = add(y, sb_dd);
        c = add(c, apply(sb, da));
        t -= h1 * dot(u, w_sum);
        // Link a's own term: d_aa = (h1/2) r_a, A_a(a) = −(h1/2) θ̇a u_a.
        let d_own = scaled(half, r);
        let turn_own = scaled(-(half * rate), u);
        let k = damping_slope(l.slope);
        let a_own = outer(k[0], r, k[1], u);
        let b_own = outer(l.slope[0], r, l.slope[1], u);
        let [vn, vt] = l.velocity;
        let [fn_, ft] = l.force;
        let om = add(
            scaled(fn_ + l.slope[1] * vn, u),
            scaled(-(l.slope[0] * vt) - ft, r),
        );
        let w = to_world(sin, cos, l.force);
        let a_d = apply(a_own, d_own);
        e += dot(d_own, a_d);
        m = add(m, a_d);
        let b_turn = apply(b_own, turn_own);
        let dw_own = [om[0] - b_turn[0], om[1] - b_turn[1]];
        x += dot(dw_own, d_own);
        y = add(y, apply(b_own, d_own));
        c = add(c, b_turn);
        omega = add(omega, om);
        t -= half * dot(u, w);
        w_sum = add(w_sum, w);
        for (k, v) in sa.iter_mut().zip(a_own) {
            *k += v;
        }
        for (k, v) in sb.iter_mut().zip(b_own) {
            *k += v;
        }
        sums[a] = Suffix {
            e,
            m,
            x,
            y,
            z: [omega[0] - c[0], omega[1] - c[1]],
            t,
            step: dd,
            turn: da,
        };
    }
    // K: the translational block, then row a = 2 + angle.
    damping[0] += sa[0];
    damping[n] += sa[1];
    damping[n + 1] += sa[2];
    for (a, s) in sums.iter().enumerate() {
        let row = (2 + a) * n;
        damping[row] -= s.m[0];
        damping[row + 1] -= s.m[1];
        let mut g = [z; 2];
        for b in (0..=a).rev() {
            if b < a {
                g = add(g, sums[b].step);
            }
            damping[row + 2 + b] += s.e + dot(s.m, g);
        }
    }
    // P: row b = 2 + angle, column 2 + a; the x and y rows.
    for (a, s) in sums.iter().enumerate() {
        stiffness[2 + a] -= s.z[0];
        stiffness[n + 2 + a] -= s.z[1];
    }
    for (b, s) in sums.iter().enumerate() {
        let row = (2 + b) * n + 2;
        // a ≤ b, from b down: α_ab grows by −h1 θ̇a u_a.
        let mut alpha = [z; 2];
        for a in (0..=b).rev() {
            if a < b {
                alpha = add(alpha, sums[a].turn);
            }
            stiffness[row + a] += s.x - dot(s.y, alpha) - s.t;
        }
        // a > b, from b + 1 up: g_ab grows by h1 r_(a−1).
        let mut g = [z; 2];
        for a in b + 1..count {
            g = add(g, sums[a - 1].step);
            let sa = &sums[a];
            stiffness[row + a] += sa.x + dot(sa.z, g) - sa.t;
        }
    }
}
