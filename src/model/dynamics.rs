//! The equations of motion `M(q) q̈ + b(q, q̇) = Q` (31) and the generalised
//! forces of chains and friction, evaluated without allocation.
//!
//! State layout: `y = [q, q̇]`, `q = [x, y, θ1, φ1, …, φ(N−1)]`; coordinate
//! index `2 + a` is the angle coordinate a (a = 0 is θ1, a = j is φj).

use super::chain::{self, ChainSide, SIDES};
use super::kinematics::{along, right};
use super::{control, friction, Model};
use crate::linalg::{cholesky_solve, NotPositiveDefinite};

/// What one evaluation saw: everything the metrics and outputs read.
#[derive(Clone, Debug, Default)]
pub struct Probe {
    /// Per joint j = 1…N−1 (index j−1): target angle and rate.
    pub target: Vec<(f64, f64)>,
    /// Per joint: PD torque τj (N·m).
    pub tau: Vec<f64>,
    /// Per joint: the right and left chains.
    pub chains: Vec<[ChainSide; 2]>,
    /// Per link: body-frame velocity of its centre `(v_n, v_t)` (m/s).
    pub link_velocity: Vec<[f64; 2]>,
    /// Heading `θ̄ = (1/N) Σ θi` (16) (rad).
    pub heading: f64,
    /// Tangential speed along the heading `v_t` (18) (m/s).
    pub vt: f64,
}

/// The model of one design with its evaluation buffers.
pub struct Dynamics {
    model: Model,
    wave: control::Wave,
    links: usize,
    n: usize,
    inertia: f64,
    theta: Vec<f64>,
    omega: Vec<f64>,
    trig: Vec<(f64, f64)>,
    /// `J_i` column by column: `jac[i * n + c]` is `∂c_i/∂q_c`.
    jac: Vec<[f64; 2]>,
    /// Centre velocities ċ_i.
    cdot: Vec<[f64; 2]>,
    /// Mass matrix, row-major n×n (lower triangle filled).
    mass: Vec<f64>,
    /// Schur complement of the translational block, row-major N×N.
    schur: Vec<f64>,
    /// Right-hand side `Q − b`, then q̈.
    rhs: Vec<f64>,
    /// The last evaluation's observations.
    pub probe: Probe,
}

impl Dynamics {
    pub fn new(model: &Model) -> Self {
        let links = model.robot.links;
        let n = links + 2;
        let joints = links - 1;
        Self {
            model: model.clone(),
            wave: control::Wave::new(&model.gait, joints),
            links,
            n,
            inertia: model.robot.inertia(),
            theta: vec![0.0; links],
            omega: vec![0.0; links],
            trig: vec![(0.0, 1.0); links],
            jac: vec![[0.0; 2]; links * n],
            cdot: vec![[0.0; 2]; links],
            mass: vec![0.0; n * n],
            schur: vec![0.0; links * links],
            rhs: vec![0.0; n],
            probe: Probe {
                target: vec![(0.0, 0.0); joints],
                tau: vec![0.0; joints],
                chains: vec![[ChainSide::default(); 2]; joints],
                link_velocity: vec![[0.0; 2]; links],
                ..Probe::default()
            },
        }
    }

    pub fn model(&self) -> &Model {
        &self.model
    }

    /// Number of generalised coordinates n = N + 2.
    pub fn dofs(&self) -> usize {
        self.n
    }

    /// The state derivative `dy = [q̇, q̈]` at time t, filling `self.probe`.
    pub fn derivative(
        &mut self,
        t: f64,
        y: &[f64],
        dy: &mut [f64],
    ) -> Result<(), NotPositiveDefinite> {
        let n = self.n;
        let (q, qd) = y.split_at(n);
        self.kinematics(q, qd);
        self.assemble_mass();
        self.assemble_bias();
        for r in self.rhs.iter_mut() {
            *r = -*r;
        }
        self.add_friction();
        self.add_chains(t, q, qd);
        self.observe_body();
        dy[..n].copy_from_slice(qd);
        self.solve_accelerations()?;
        dy[n..].copy_from_slice(&self.rhs);
        Ok(())
    }

    /// Solves `M q̈ = Q − b` in place of `rhs`. The translational block of M
    /// is always `N m I₂` (`Σ m J_iᵀ J_i` over identity columns), so (x, y)
    /// are eliminated first and only the N×N Schur complement
    /// `S = C − Bᵀ B / (N m)` of the angle block C is factorised.
    fn solve_accelerations(&mut self) -> Result<(), NotPositiveDefinite> {
        let (n, links) = (self.n, self.links);
        let total = self.mass[0];
        let (rx, ry) = (self.rhs[0], self.rhs[1]);
        for a in 0..links {
            let ba = [self.mass[(2 + a) * n], self.mass[(2 + a) * n + 1]];
            for b in 0..=a {
                let bb = [self.mass[(2 + b) * n], self.mass[(2 + b) * n + 1]];
                self.schur[a * links + b] =
                    self.mass[(2 + a) * n + 2 + b] - (ba[0] * bb[0] + ba[1] * bb[1]) / total;
            }
            self.rhs[2 + a] -= (ba[0] * rx + ba[1] * ry) / total;
        }
        cholesky_solve(&mut self.schur, links, &mut self.rhs[2..])?;
        let (mut sx, mut sy) = (rx, ry);
        for a in 0..links {
            sx -= self.mass[(2 + a) * n] * self.rhs[2 + a];
            sy -= self.mass[(2 + a) * n + 1] * self.rhs[2 + a];
        }
        self.rhs[0] = sx / total;
        self.rhs[1] = sy / total;
        Ok(())
    }

    /// The full (symmetric) mass matrix M(q), row-major.
    pub fn mass_matrix(&mut self, q: &[f64]) -> Vec<f64> {
        let zeros = vec![0.0; self.n];
        self.kinematics(q, &zeros);
        self.assemble_mass();
        let n = self.n;
        let mut m = self.mass.clone();
        for i in 0..n {
            for j in i + 1..n {
                m[i * n + j] = m[j * n + i];
            }
        }
        m
    }

    /// The centre Jacobians `J_i = ∂c_i/∂q` at `q`, one column `[∂c_x, ∂c_y]`
    /// per coordinate, for every link.
    pub fn centre_jacobians(&mut self, q: &[f64]) -> Vec<Vec<[f64; 2]>> {
        let zeros = vec![0.0; self.n];
        self.kinematics(q, &zeros);
        self.jac.chunks(self.n).map(<[_]>::to_vec).collect()
    }

    /// The velocity-dependent bias b(q, q̇) of (31).
    pub fn bias(&mut self, q: &[f64], qd: &[f64]) -> Vec<f64> {
        self.kinematics(q, qd);
        self.assemble_bias();
        self.rhs.clone()
    }

    /// Link angles and rates (2), (14), the Jacobians `J_i` and velocities ċ_i.
    fn kinematics(&mut self, q: &[f64], qd: &[f64]) {
        let (n, h1) = (self.n, self.model.robot.h1);
        let (mut th, mut om) = (q[2], qd[2]);
        for i in 0..self.links {
            if i > 0 {
                th += q[2 + i];
                om += qd[2 + i];
            }
            self.theta[i] = th;
            self.omega[i] = om;
            self.trig[i] = th.sin_cos();
        }
        // ∂c_i/∂(angle a) = Σ_{k=a}^{i−1} h1 u'(θk) + (h1/2) u'(θi) for a ≤ i,
        // with u'(θ) = (−cos θ, −sin θ); filled from a = i down to 0.
        for i in 0..self.links {
            let row = &mut self.jac[i * n..(i + 1) * n];
            row.fill([0.0; 2]);
            row[0] = [1.0, 0.0];
            row[1] = [0.0, 1.0];
            let (s, c) = self.trig[i];
            let mut acc = [-0.5 * h1 * c, -0.5 * h1 * s];
            for a in (0..=i).rev() {
                row[2 + a] = acc;
                if a > 0 {
                    let (s, c) = self.trig[a - 1];
                    acc = [acc[0] - h1 * c, acc[1] - h1 * s];
                }
            }
            let mut v = [0.0; 2];
            for (col, qdc) in row[..3 + i].iter().zip(qd) {
                v[0] += col[0] * qdc;
                v[1] += col[1] * qdc;
            }
            self.cdot[i] = v;
        }
    }

    /// `M = Σ_i (m J_iᵀ J_i + I j_iᵀ j_i)`, lower triangle.
    fn assemble_mass(&mut self) {
        let (n, m, inertia) = (self.n, self.model.robot.m, self.inertia);
        self.mass.fill(0.0);
        for i in 0..self.links {
            let row = &self.jac[i * n..(i + 1) * n];
            let cols = 3 + i;
            for a in 0..cols {
                for b in 0..=a {
                    let mut v = m * (row[a][0] * row[b][0] + row[a][1] * row[b][1]);
                    if a >= 2 && b >= 2 {
                        v += inertia;
                    }
                    self.mass[a * n + b] += v;
                }
            }
        }
    }

    /// `b = Σ_i m J_iᵀ (J̇_i q̇)`, with
    /// `J̇_i q̇ = −Σ_{k<i} h1 u(θk) θ̇k² − (h1/2) u(θi) θ̇i²`, into `rhs`.
    fn assemble_bias(&mut self) {
        let (n, m, h1) = (self.n, self.model.robot.m, self.model.robot.h1);
        self.rhs.fill(0.0);
        let mut acc = [0.0; 2];
        for i in 0..self.links {
            let (s, c) = self.trig[i];
            let u = along(s, c);
            let w2 = self.omega[i] * self.omega[i];
            let a = [acc[0] - 0.5 * h1 * u[0] * w2, acc[1] - 0.5 * h1 * u[1] * w2];
            let row = &self.jac[i * n..(i + 1) * n];
            for (r, col) in self.rhs.iter_mut().zip(&row[..3 + i]) {
                *r += m * (col[0] * a[0] + col[1] * a[1]);
            }
            acc = [acc[0] - h1 * u[0] * w2, acc[1] - h1 * u[1] * w2];
        }
    }

    /// Friction (22)–(24) at each centre: `Q += J_iᵀ R(θi) (f_n, f_t)`.
    fn add_friction(&mut self) {
        let (n, m) = (self.n, self.model.robot.m);
        for i in 0..self.links {
            let (s, c) = self.trig[i];
            let (r, u, v) = (right(s, c), along(s, c), self.cdot[i]);
            let vn = v[0] * r[0] + v[1] * r[1];
            let vt = v[0] * u[0] + v[1] * u[1];
            self.probe.link_velocity[i] = [vn, vt];
            let f = friction::body_force(&self.model.ground, m, vn, vt);
            let world = [f[0] * r[0] + f[1] * u[0], f[0] * r[1] + f[1] * u[1]];
            let row = &self.jac[i * n..(i + 1) * n];
            for (q, col) in self.rhs.iter_mut().zip(&row[..3 + i]) {
                *q += col[0] * world[0] + col[1] * world[1];
            }
        }
    }

    /// PD control (25)–(28) and the chains it drives: `Q_φj += −T_s ∂d_s/∂φ`.
    fn add_chains(&mut self, t: f64, q: &[f64], qd: &[f64]) {
        let robot = &self.model.robot;
        let clock = self.wave.clock(t);
        for j in 1..self.links {
            let (phi, phi_dot) = (q[2 + j], qd[2 + j]);
            let target = self.wave.target(j, clock);
            let tau = control::torque(&self.model.control, target, phi, phi_dot);
            let active = control::active_side(tau);
            // φj = θ(j+1) − θj: its sine and cosine from the links' (no new sin_cos).
            let ((s0, c0), (s1, c1)) = (self.trig[j - 1], self.trig[j]);
            let (sin_phi, cos_phi) = (s1 * c0 - c1 * s0, c1 * c0 + s1 * s0);
            let mut sides = [ChainSide::default(); 2];
            for (idx, side) in sides.iter_mut().enumerate() {
                let (d, dd) = chain::span(SIDES[idx], sin_phi, cos_phi, robot.w, robot.h2);
                let cmd = (active == Some(idx)).then(|| control::command(tau, dd));
                *side = chain::resolve(robot, d, dd, cmd);
                self.rhs[2 + j] -= side.tension * dd;
            }
            self.probe.target[j - 1] = target;
            self.probe.tau[j - 1] = tau;
            self.probe.chains[j - 1] = sides;
        }
    }

    /// Centre of mass, heading and forward speed (16)–(18).
    fn observe_body(&mut self) {
        let nl = self.links as f64;
        let mut v = [0.0; 2];
        for c in &self.cdot {
            v[0] += c[0];
            v[1] += c[1];
        }
        let heading = self.theta.iter().sum::<f64>() / nl;
        let v = [v[0] / nl, v[1] / nl];
        self.probe.heading = heading;
        self.probe.vt = v[1] * heading.cos() - v[0] * heading.sin();
    }

    /// Centre of mass `p = (1/N) Σ c_i` at `q` (kept out of the derivative,
    /// which never needs it).
    pub fn com(&self, q: &[f64]) -> [f64; 2] {
        let cs = super::kinematics::centres(q, self.links, self.model.robot.h1);
        let nl = self.links as f64;
        let s = cs.iter().fold([0.0; 2], |a, c| [a[0] + c[0], a[1] + c[1]]);
        [s[0] / nl, s[1] / nl]
    }
}
