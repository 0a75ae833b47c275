//! Planar kinematics of docs/model.md §1: link angles (2), joints, centres of
//! mass (11)–(12) and their Jacobians.
//!
//! In its body frame each link points along +y and +x is its right side, so a
//! link at world angle θ points along `u(θ) = (−sin θ, cos θ)` and its right
//! side is `r(θ) = (cos θ, sin θ)`.

use crate::real::Real;

/// World direction of a link at angle θ, `u(θ) = (−sin θ, cos θ)`.
#[inline(always)]
pub fn along<R: Real>(sin: R, cos: R) -> [R; 2] {
    [-sin, cos]
}

/// World direction of a link's right side (body +x), `(cos θ, sin θ)`.
#[inline(always)]
pub fn right<R: Real>(sin: R, cos: R) -> [R; 2] {
    [cos, sin]
}

/// Body-frame vector `(bx, by)` of a link at angle θ, in world coordinates:
/// `R(θ) (bx, by) = bx r(θ) + by u(θ)`.
#[inline(always)]
pub fn to_world<R: Real>(sin: R, cos: R, body: [R; 2]) -> [R; 2] {
    [body[0] * cos - body[1] * sin, body[0] * sin + body[1] * cos]
}

/// World angle of every link, `θi = θ1 + Σ_{k<i} φk` (2), from `q`.
pub fn link_angles(q: &[f64], links: usize) -> Vec<f64> {
    let mut theta = Vec::with_capacity(links);
    let mut acc = q[2];
    theta.push(acc);
    for phi in &q[3..2 + links] {
        acc += phi;
        theta.push(acc);
    }
    theta
}

/// Joint positions j0 (the tail end of link 1) … jN (the head's tip).
pub fn joints(q: &[f64], links: usize, h1: f64) -> Vec<[f64; 2]> {
    let mut p = [q[0], q[1]];
    let mut out = vec![p];
    for theta in link_angles(q, links) {
        let u = along(theta.sin(), theta.cos());
        p = [p[0] + h1 * u[0], p[1] + h1 * u[1]];
        out.push(p);
    }
    out
}

/// Centres of mass `c_i = (x, y) + Σ_{k<i} h1 u(θk) + (h1/2) u(θi)` (11).
pub fn centres(q: &[f64], links: usize, h1: f64) -> Vec<[f64; 2]> {
    let joints = joints(q, links, h1);
    joints
        .windows(2)
        .map(|w| [(w[0][0] + w[1][0]) / 2.0, (w[0][1] + w[1][1]) / 2.0])
        .collect()
}
