//! The equations of motion `M(q) q̈ + b(q, q̇) = Q` (31), the generalised
//! forces of chains and friction, and the Jacobian the stiff integrator
//! needs, evaluated without allocation and generic over the arithmetic.
//!
//! State layout: `y = [q, q̇]`, `q = [x, y, θ1, φ1, …, φ(N−1)]`; coordinate
//! index `2 + a` is the angle coordinate a (a = 0 is θ1, a = j is φj).
//! Twin: `evaluate` (behind `derivative`, `linearise` and `net_force`) and
//! the functions it calls in shaders/simulate.wgsl, in the same order.

use super::chain::{self, ChainSide, SIDES};
use super::kinematics::{along, right, to_world};
use super::linearisation::{self, LinkFriction, Suffix};
use super::pneumatic::{self, muscle_state, Air, MuscleState};
use super::{control, friction, Actuator, Model, Params};
use crate::linalg::{cholesky_factor, cholesky_solve_factored};
use crate::real::{Mask, Real};

/// What one evaluation saw: everything the metrics and outputs read.
#[derive(Clone, Debug)]
pub struct Probe<R: Real> {
    /// Per joint j = 1…N−1 (index j−1): target angle and rate.
    pub target: Vec<(R, R)>,
    /// Per joint: PD torque τj (N·m).
    pub tau: Vec<R>,
    /// Per joint: the right and left chains.
    pub chains: Vec<[ChainSide<R>; 2]>,
    /// Per joint, with the pneumatic actuator: the right and left muscles
    /// (pressure, chain, valve command, flow); empty with the PD one.
    pub muscles: Vec<[MuscleState<R>; 2]>,
    /// Per link: body-frame velocity of its centre `(v_n, v_t)` (m/s).
    pub link_velocity: Vec<[R; 2]>,
    /// Heading `θ̄ = (1/N) Σ θi` (16) (rad).
    pub heading: R,
    /// Centre of mass `p = (1/N) Σ c_i` (m).
    pub com: [R; 2],
    /// Tangential speed along the heading `v_t` (18) (m/s).
    pub vt: R,
}

/// The linearisation of the forces at one state, for the stiff integrator:
/// `K = −∂Q/∂q̇` (analytic: kd on joints whose chain follows the command,
/// friction's slope) and `P = −∂Q/∂q` (friction analytic: a link sliding
/// along itself at v_t that rotates slides sideways at ∓v_t θ̇, against the
/// stiff sideways friction, so P is not small and not symmetric; the
/// chains, whose force on φj depends on φj alone, by a forward difference
/// in φj: kp, the springs, the clamp; Q does not depend on x and y).
#[derive(Clone, Debug)]
pub struct Linearisation<R> {
    /// K, row-major n×n, lower triangle filled.
    pub damping: Vec<R>,
    /// P, row-major n×n, full.
    pub stiffness: Vec<R>,
    /// Per muscle (joint j's right and left at 2(j − 1) and 2(j − 1) + 1),
    /// with the pneumatic actuator: how its pressure and joint j's angle
    /// and rate move each other.
    pub air: Vec<AirCoupling<R>>,
}

/// One muscle's share of the linearisation (docs/model.md §10): its
/// pressure acts on Q_φj alone, and its ṗ depends on φj, φ̇j and its own p.
#[derive(Clone, Copy, Debug, Default)]
pub struct AirCoupling<R> {
    /// `∂Q_φj/∂p = −∂d/∂φ · k lm0 ε_p` (analytic).
    pub force: R,
    /// `∂ṗ/∂φj`, by a forward difference in φj (as P's chains).
    pub angle: R,
    /// `∂ṗ/∂φ̇j = ∂ṗ/∂ḋ · ∂d/∂φ` (analytic: ṗ is affine in ḋ).
    pub rate: R,
    /// `∂ṗ/∂p`, by a forward difference in p.
    pub pressure: R,
}

/// The pressure step of ṗ's forward difference, relative to max(p, P_a).
pub const PRESSURE_STEP: f64 = 1e-7;

/// The angle step of the chains' forward differences in P (rad).
pub const ANGLE_STEP: f64 = 1e-7;

/// `sin` and `cos` of a step δ by their series, exact to rounding for
/// δ ≤ 1e-4: the perturbed joint's `sin(φ + δ)` comes from the angle sum,
/// without a transcendental.
pub const fn step_sin_cos(step: f64) -> (f64, f64) {
    (step * (1.0 - step * step / 6.0), 1.0 - step * step / 2.0)
}

/// ṗ's one-sided difference from `here` to `ahead` (a step `forward`
/// away), or from `behind()` (its state and the step back) in the lanes
/// where `ahead` is in another chain case, since ṗ jumps between cases
/// ([`pneumatic::PneumaticChain::same_case`]); `behind` runs only if a lane
/// needs it.
#[inline(always)]
fn one_sided<R: Real>(
    here: &MuscleState<R>,
    ahead: &MuscleState<R>,
    forward: R,
    behind: impl FnOnce() -> (MuscleState<R>, R),
) -> R {
    let slope = (ahead.rate - here.rate) / forward;
    let same = here.chain.same_case(&ahead.chain);
    if same.all() {
        return slope;
    }
    let (behind, back) = behind();
    R::select(same, slope, (here.rate - behind.rate) / back)
}

/// What one evaluation computes (see the public methods that name them).
#[derive(Clone, Copy, PartialEq, Eq)]
enum Mode {
    Derivative,
    Linearise,
    NetForce,
    Probe,
}

/// The model of one design (or one pack of designs with the same link
/// count) with its evaluation buffers.
pub struct Dynamics<R: Real> {
    p: Params<R>,
    wave: control::Wave<R>,
    /// A recorded target replacing the sine wave, when the design has one.
    recorded: Option<crate::model::fourier::Wave<R>>,
    /// The pneumatic actuator's numbers, when the designs are pneumatic:
    /// then the state carries each muscle's absolute pressure after q̇.
    air: Option<Air<R>>,
    /// ṗ of every muscle at the last evaluation.
    pressure_rate: Vec<R>,
    links: usize,
    n: usize,
    theta: Vec<R>,
    omega: Vec<R>,
    trig: Vec<(R, R)>,
    /// The world force on each link at its centre (the bias's inertial
    /// share and friction) before it is mapped to `Q` by `J_iᵀ`.
    link_force: Vec<[R; 2]>,
    /// Centre velocities ċ_i.
    cdot: Vec<[R; 2]>,
    /// Mass matrix, row-major n×n (lower triangle filled).
    mass: Vec<R>,
    /// Schur complement of the translational block, row-major N×N.
    schur: Vec<R>,
    /// Right-hand side `Q − b`, then q̈.
    rhs: Vec<R>,
    /// Each link's friction at a linearisation, and the suffix sums that
    /// turn it into K and P.
    friction: Vec<LinkFriction<R>>,
    suffix: Vec<Suffix<R>>,
    /// Filled by [`Dynamics::linearise`].
    pub lin: Linearisation<R>,
    /// The last evaluation's observations.
    pub probe: Probe<R>,
}

impl<R: Real> Dynamics<R> {
    /// The dynamics of `model` in every lane.
    pub fn new(model: &Model) -> Self {
        let mut d = Self::with_params(Params::splat(model), model.robot.links);
        d.set_gait(&model.gait);
        if model.actuator == Actuator::Pneumatic {
            d.set_air(Air::splat(model));
        }
        d
    }

    /// Drives the muscles with air (docs/model.md §10): the state grows by
    /// one absolute pressure per muscle, 2(N − 1) after `[q, q̇]`.
    pub fn set_air(&mut self, air: Air<R>) {
        let muscles = 2 * (self.links - 1);
        let z = R::zero();
        self.air = Some(air);
        self.pressure_rate = vec![z; muscles];
        self.lin.air = vec![AirCoupling::default(); muscles];
        self.probe.muscles = vec![[MuscleState::default(); 2]; self.links - 1];
    }

    /// Lane `i` takes the pneumatic numbers `a` (after [`Dynamics::set_air`]).
    pub fn set_air_lane(&mut self, i: usize, a: &Air<f64>) {
        if let Some(air) = self.air.as_mut() {
            air.set_lane(i, a);
        }
    }

    /// Whether the muscles run on air.
    #[inline(always)]
    pub fn pneumatic(&self) -> bool {
        self.air.is_some()
    }

    /// The number of muscle pressures in the state (0 with the PD actuator).
    #[inline(always)]
    pub fn pressures(&self) -> usize {
        self.pressure_rate.len()
    }

    /// The state's length: `[q, q̇]` and the pressures.
    #[inline(always)]
    pub fn states(&self) -> usize {
        2 * self.n + self.pressures()
    }

    /// ṗ of every muscle at the last evaluation (also after
    /// [`Dynamics::net_force`]).
    #[inline(always)]
    pub fn pressure_rates(&self) -> &[R] {
        &self.pressure_rate
    }

    /// Follows `gait`'s recorded target, if it has one (the sine otherwise).
    pub fn set_gait(&mut self, gait: &crate::model::Gait) {
        self.recorded = gait
            .recorded
            .map(|r| crate::model::fourier::Wave::new(&r.fourier));
    }

    /// The dynamics of designs with these numbers and `links` links.
    pub fn with_params(p: Params<R>, links: usize) -> Self {
        let n = links + 2;
        let joints = links - 1;
        let z = R::zero();
        Self {
            wave: control::Wave::new(&p, joints),
            recorded: None,
            air: None,
            pressure_rate: Vec::new(),
            p,
            links,
            n,
            theta: vec![z; links],
            omega: vec![z; links],
            trig: vec![(z, R::splat(1.0)); links],
            link_force: vec![[z; 2]; links],
            cdot: vec![[z; 2]; links],
            mass: vec![z; n * n],
            schur: vec![z; links * links],
            rhs: vec![z; n],
            friction: vec![LinkFriction::default(); links],
            suffix: vec![Suffix::default(); links],
            lin: Linearisation {
                damping: vec![z; n * n],
                stiffness: vec![z; n * n],
                air: Vec::new(),
            },
            probe: Probe {
                target: vec![(z, z); joints],
                tau: vec![z; joints],
                chains: vec![[ChainSide::default(); 2]; joints],
                muscles: Vec::new(),
                link_velocity: vec![[z; 2]; links],
                heading: z,
                com: [z; 2],
                vt: z,
            },
        }
    }

    #[inline(always)]
    pub fn params(&self) -> &Params<R> {
        &self.p
    }

    /// Lane `i` takes the numbers `p` (its wave with them).
    pub fn set_lane(&mut self, i: usize, p: &Params<f64>) {
        self.p.set_lane(i, p);
        self.wave = control::Wave::new(&self.p, self.links - 1);
    }

    #[inline(always)]
    pub fn links(&self) -> usize {
        self.links
    }

    /// Number of generalised coordinates n = N + 2.
    #[inline(always)]
    pub fn dofs(&self) -> usize {
        self.n
    }

    /// The mass matrix of the last evaluation (row-major, lower triangle).
    #[inline(always)]
    pub fn mass(&self) -> &[R] {
        &self.mass
    }

    /// The state derivative `dy = [q̇, q̈, ṗ]` at time t, filling `self.probe`.
    /// The mask is clear in lanes whose mass matrix could not be factorised.
    #[inline(always)]
    pub fn derivative(&mut self, t: R, y: &[R], dy: &mut [R]) -> R::Mask {
        self.evaluate(t, y, dy, Mode::Derivative)
    }

    /// [`Dynamics::derivative`], and the linearisation `self.lin` at `(t, y)`;
    /// `self.mass()` is M(q) afterwards.
    #[inline(always)]
    pub fn linearise(&mut self, t: R, y: &[R], dy: &mut [R]) -> R::Mask {
        self.evaluate(t, y, dy, Mode::Linearise)
    }

    /// The net force `Q − b` and the mass matrix M(q) (row-major, lower
    /// triangle) at `(t, y)`, without solving for q̈: the stiff
    /// integrator's Newton iteration takes its residual in this form, so
    /// it factorises only its own iteration matrix, once per step. The
    /// probe's body observations (heading, centre, v_t) are not updated.
    #[inline(always)]
    pub fn net_force(&mut self, t: R, y: &[R]) -> (&[R], &[R]) {
        self.evaluate(t, y, &mut [], Mode::NetForce);
        (&self.rhs, &self.mass)
    }

    /// Fills `self.probe` at `(t, y)` without solving for q̈: the stiff
    /// integrator's samples inside a step.
    #[inline(always)]
    pub fn probe_at(&mut self, t: R, y: &[R]) {
        self.evaluate(t, y, &mut [], Mode::Probe);
    }

    /// The one evaluation behind [`Dynamics::derivative`],
    /// [`Dynamics::linearise`], [`Dynamics::net_force`] and
    /// [`Dynamics::probe_at`]. Not inlined
    /// into the integrators: it is compiled once per width, for that
    /// width's instruction set ([`Real::vectorised`]), which keeps the
    /// integrators' own inlined code, and the build, small.
    #[inline(never)]
    fn evaluate(&mut self, t: R, y: &[R], dy: &mut [R], mode: Mode) -> R::Mask {
        R::vectorised(
            #[inline(always)]
            || self.evaluate_inlined(t, y, dy, mode),
        )
    }

    #[inline(always)]
    fn evaluate_inlined(&mut self, t: R, y: &[R], dy: &mut [R], mode: Mode) -> R::Mask {
        let n = self.n;
        let (q, rest) = y.split_at(n);
        let (qd, pressures) = rest.split_at(n);
        let linearise = mode == Mode::Linearise;
        if linearise {
            self.lin.damping.fill(R::zero());
            self.lin.stiffness.fill(R::zero());
        }
        self.kinematics(q, qd);
        self.assemble_mass();
        self.bias_forces();
        self.add_friction(linearise);
        self.apply_link_forces();
        if self.air.is_some() {
            self.add_muscles(t, q, qd, pressures, linearise);
        } else {
            self.add_chains(t, q, qd, linearise);
        }
        if mode == Mode::NetForce {
            return R::Mask::splat(true);
        }
        self.observe_body(q);
        if mode == Mode::Probe {
            return R::Mask::splat(true);
        }
        dy[..n].copy_from_slice(qd);
        let ok = self.solve_accelerations();
        dy[n..2 * n].copy_from_slice(&self.rhs);
        dy[2 * n..].copy_from_slice(&self.pressure_rate);
        ok
    }

    /// The generalised force Q(t, q, q̇, p) of friction and chains, into `rhs`.
    #[inline(always)]
    fn forces(&mut self, t: R, q: &[R], qd: &[R], pressures: &[R]) {
        self.kinematics(q, qd);
        self.link_force.fill([R::zero(); 2]);
        self.add_friction(false);
        self.apply_link_forces();
        if self.air.is_some() {
            self.add_muscles(t, q, qd, pressures, false);
        } else {
            self.add_chains(t, q, qd, false);
        }
    }

    /// Solves `M q̈ = Q − b` in place of `rhs`. The translational block of M
    /// is always `N m I₂` (`Σ m J_iᵀ J_i` over identity columns), so (x, y)
    /// are eliminated first and only the N×N Schur complement
    /// `S = C − Bᵀ B / (N m)` of the angle block C is factorised.
    #[inline(always)]
    fn solve_accelerations(&mut self) -> R::Mask {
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
        let ok = cholesky_factor(&mut self.schur, links);
        cholesky_solve_factored(&self.schur, links, &mut self.rhs[2..]);
        let (mut sx, mut sy) = (rx, ry);
        for a in 0..links {
            sx -= self.mass[(2 + a) * n] * self.rhs[2 + a];
            sy -= self.mass[(2 + a) * n + 1] * self.rhs[2 + a];
        }
        self.rhs[0] = sx / total;
        self.rhs[1] = sy / total;
        ok
    }

    /// Link angles and rates (2), (14) and the centre velocities ċ_i, in
    /// O(N): with `r = (cos θ, sin θ)`, link i's centre moves at
    /// `ċ_i = (ẋ, ẏ) − Σ_{k<i} h1 θ̇k r_k − (h1/2) θ̇i r_i`.
    #[inline(always)]
    fn kinematics(&mut self, q: &[R], qd: &[R]) {
        let h1 = self.p.h1;
        let half = R::splat(0.5) * h1;
        let (mut th, mut om) = (q[2], qd[2]);
        let mut base = [qd[0], qd[1]];
        for i in 0..self.links {
            if i > 0 {
                th += q[2 + i];
                om += qd[2 + i];
            }
            self.theta[i] = th;
            self.omega[i] = om;
            let (s, c) = th.sin_cos();
            self.trig[i] = (s, c);
            let r = right(s, c);
            self.cdot[i] = [base[0] - half * om * r[0], base[1] - half * om * r[1]];
            base = [base[0] - h1 * om * r[0], base[1] - h1 * om * r[1]];
        }
    }

    /// `M = Σ_i (m J_iᵀ J_i + I j_iᵀ j_i)`, lower triangle, in O(N²) from
    /// suffix sums (a composite-rigid-body recursion): with `d_ia = c_i − p_a`
    /// the centre of link i seen from joint a (the pivot of angle a),
    /// `∂c_i/∂(angle a) = ẑ × d_ia`, so for a ≥ b
    /// `M_ab = m (E_a + D_a · g_ab) + (N − a) I`, `M_a,(x, y) = m ẑ × D_a`,
    /// where `D_a = Σ_{i≥a} d_ia`, `E_a = Σ_{i≥a} |d_ia|²` (from a = N−1
    /// down: `d_ia = d_i,a+1 + h1 u_a`) and `g_ab = p_a − p_b = h1 Σ_{b≤k<a} u_k`.
    #[inline(always)]
    fn assemble_mass(&mut self) {
        let (n, links) = (self.n, self.links);
        let (m, inertia, h1) = (self.p.m, self.p.inertia, self.p.h1);
        let half = R::splat(0.5) * h1;
        let z = R::zero();
        // Suffix sums D_a (in `row`, x then y, as pairs) and E_a, from the last link.
        let (mut dx, mut dy, mut e) = (z, z, z);
        for a in (0..links).rev() {
            let (s, c) = self.trig[a];
            let u = along(s, c);
            let behind = R::splat((links - 1 - a) as f64);
            // Links after a move by h1 u_a; link a's own centre is (h1/2) u_a away.
            e = e + R::splat(2.0) * h1 * (u[0] * dx + u[1] * dy) + behind * h1 * h1 + half * half;
            dx = dx + behind * h1 * u[0] + half * u[0];
            dy = dy + behind * h1 * u[1] + half * u[1];
            let count = R::splat((links - a) as f64);
            let ra = (2 + a) * n;
            // ẑ × D_a = (−D_a.y, D_a.x).
            self.mass[ra] = -(m * dy);
            self.mass[ra + 1] = m * dx;
            // Row a: M_ab for b = a, a−1, …, 0 with g_ab growing by h1 u_b.
            let (mut gx, mut gy) = (z, z);
            for b in (0..=a).rev() {
                if b < a {
                    let (s, c) = self.trig[b];
                    let u = along(s, c);
                    gx += h1 * u[0];
                    gy += h1 * u[1];
                }
                self.mass[ra + 2 + b] = m * (e + dx * gx + dy * gy) + count * inertia;
            }
        }
        let total = R::splat(links as f64) * m;
        self.mass[0] = total;
        self.mass[n] = z;
        self.mass[n + 1] = total;
    }

    /// The bias `b = Σ_i m J_iᵀ (J̇_i q̇)` as link forces `−m J̇_i q̇`, with
    /// `J̇_i q̇ = −Σ_{k<i} h1 u(θk) θ̇k² − (h1/2) u(θi) θ̇i²`, into
    /// `link_force` (which it resets).
    #[inline(always)]
    fn bias_forces(&mut self) {
        let (m, h1) = (self.p.m, self.p.h1);
        let half = R::splat(0.5) * h1;
        let mut acc = [R::zero(); 2];
        for i in 0..self.links {
            let (s, c) = self.trig[i];
            let u = along(s, c);
            let w2 = self.omega[i] * self.omega[i];
            let a = [acc[0] - half * u[0] * w2, acc[1] - half * u[1] * w2];
            self.link_force[i] = [-(m * a[0]), -(m * a[1])];
            acc = [acc[0] - h1 * u[0] * w2, acc[1] - h1 * u[1] * w2];
        }
    }

    /// `rhs = Σ_i J_iᵀ F_i` for the link forces F_i, in O(N): x and y take
    /// `Σ_i F_i`; since `∂c_i/∂(angle a) = −d'_ia` with `d'_ia = Σ_{k=a}^{i}
    /// ℓ_k r_k` (ℓ_k = h1, and h1/2 for k = i; `−d'_ia` is the `ẑ × d_ia`
    /// of `assemble_mass`), angle a takes
    /// `−Σ_{i≥a} d'_ia · F_i`, summed from the last link back by
    /// `d'_ia = d'_i,a+1 + h1 r_a`.
    #[inline(always)]
    fn apply_link_forces(&mut self) {
        let h1 = self.p.h1;
        let half = R::splat(0.5) * h1;
        let (mut sum, mut moment) = ([R::zero(); 2], R::zero());
        for a in (0..self.links).rev() {
            let (s, c) = self.trig[a];
            let r = right(s, c);
            let f = self.link_force[a];
            moment =
                moment + h1 * (r[0] * sum[0] + r[1] * sum[1]) + half * (r[0] * f[0] + r[1] * f[1]);
            sum = [sum[0] + f[0], sum[1] + f[1]];
            self.rhs[2 + a] = -moment;
        }
        self.rhs[0] = sum[0];
        self.rhs[1] = sum[1];
    }

    /// Friction (22)–(24) at each centre: the link force `R(θi) (f_n, f_t)`,
    /// added to `link_force` (which [`Dynamics::apply_link_forces`] maps to
    /// Q); with `linearise`, its share of K and P in O(N²)
    /// ([`linearisation::add_friction`]).
    #[inline(always)]
    fn add_friction(&mut self, linearise: bool) {
        for i in 0..self.links {
            let (s, c) = self.trig[i];
            let (r, u, v) = (right(s, c), along(s, c), self.cdot[i]);
            let vn = v[0] * r[0] + v[1] * r[1];
            let vt = v[0] * u[0] + v[1] * u[1];
            self.probe.link_velocity[i] = [vn, vt];
            let (f, slope) = friction::body_force(&self.p, vn, vt);
            let w = to_world(s, c, f);
            let lf = &mut self.link_force[i];
            lf[0] += w[0];
            lf[1] += w[1];
            if linearise {
                self.friction[i] = LinkFriction {
                    velocity: [vn, vt],
                    force: f,
                    slope,
                };
            }
        }
        if linearise {
            linearisation::add_friction(
                &self.friction,
                &self.trig,
                &self.omega,
                self.p.h1,
                &mut self.suffix,
                &mut self.lin.damping,
                &mut self.lin.stiffness,
            );
        }
    }

    /// PD control (25)–(28) and the chains it drives: `Q_φj += −T_s ∂d_s/∂φ`.
    /// Linearised: an active (unclamped) chain makes `Q_φj = τj`, so kd
    /// enters K; and since `Q_φj` depends on φj alone, P gains
    /// `−∂Q_φj/∂φj` by a forward difference in φj (the chains again at
    /// φj + δ, its sine and cosine from the angle sum).
    #[inline(always)]
    fn add_chains(&mut self, t: R, q: &[R], qd: &[R], linearise: bool) {
        let p = self.p;
        let clock = self.wave.clock(t);
        if let Some(r) = self.recorded.as_mut() {
            r.clock(t);
        }
        let n = self.n;
        let (sin_step, cos_step) = step_sin_cos(ANGLE_STEP);
        let (sin_step, cos_step) = (R::splat(sin_step), R::splat(cos_step));
        for j in 1..self.links {
            let (phi, phi_dot) = (q[2 + j], qd[2 + j]);
            let target = match &self.recorded {
                Some(r) => r.target(j),
                None => self.wave.target(j, clock),
            };
            let tau = control::torque(&p, target, phi, phi_dot);
            // φj = θ(j+1) − θj: its sine and cosine from the links' (no new sin_cos).
            let ((s0, c0), (s1, c1)) = (self.trig[j - 1], self.trig[j]);
            let (sin_phi, cos_phi) = (s1 * c0 - c1 * s0, c1 * c0 + s1 * s0);
            let sides = joint_chains(&p, tau, sin_phi, cos_phi);
            let c = 2 + j;
            for side in &sides {
                self.rhs[c] -= side.tension * side.dd;
            }
            if linearise {
                // An active, unclamped chain makes Q_φj = τj: kd damps the joint.
                let follows = sides
                    .iter()
                    .fold(R::Mask::splat(false), |m, s| m | (s.contracting & !s.limit));
                self.lin.damping[c * n + c] += R::select(follows, p.kd, R::zero());
                let stepped = phi + R::splat(ANGLE_STEP);
                // The step actually taken, exact in the arithmetic at hand.
                let taken = stepped - phi;
                let moved = joint_chains(
                    &p,
                    control::torque(&p, target, stepped, phi_dot),
                    sin_phi * cos_step + cos_phi * sin_step,
                    cos_phi * cos_step - sin_phi * sin_step,
                );
                let pull = |s: &[ChainSide<R>; 2]| s[0].tension * s[0].dd + s[1].tension * s[1].dd;
                self.lin.stiffness[c * n + c] += (pull(&moved) - pull(&sides)) / taken;
            }
            self.probe.target[j - 1] = target;
            self.probe.tau[j - 1] = tau;
            self.probe.chains[j - 1] = sides;
        }
    }

    /// The pneumatic actuator's chains (docs/model.md §10): each muscle's
    /// valve follows the schedule at joint j's phase `ψ_j = ω t + (j − 1) β`,
    /// its tension follows from its pressure and the span, and its pressure
    /// from the flow and the volume change; viscous damping on each joint.
    /// With `linearise`, K gains the damping, P the chains' slope in φj at
    /// fixed pressures (a forward difference, as in [`Dynamics::add_chains`]),
    /// and `lin.air` each muscle's couplings.
    #[inline(always)]
    fn add_muscles(&mut self, t: R, q: &[R], qd: &[R], pressures: &[R], linearise: bool) {
        let p = self.p;
        let Some(air) = self.air else { return };
        let n = self.n;
        let (sin_step, cos_step) = step_sin_cos(ANGLE_STEP);
        let (sin_step, cos_step) = (R::splat(sin_step), R::splat(cos_step));
        let half = R::splat(0.5);
        for j in 1..self.links {
            let phi_dot = qd[2 + j];
            let ((s0, c0), (s1, c1)) = (self.trig[j - 1], self.trig[j]);
            let (sin_phi, cos_phi) = (s1 * c0 - c1 * s0, c1 * c0 + s1 * s0);
            let phase = p.omega * t + R::splat((j - 1) as f64) * p.phase;
            let u = pneumatic::valve_commands(phase, air.duty, air.switch_phase);
            let c = 2 + j;
            let mut pull = R::zero();
            for idx in 0..2 {
                let m = 2 * (j - 1) + idx;
                let (d, dd) = chain::span(SIDES[idx], sin_phi, cos_phi, p.w, p.h2);
                let state = muscle_state(&air, d, dd * phi_dot, pressures[m], u[idx], p.k, p.ls0);
                let tension = state.chain.tension;
                self.rhs[c] -= tension * dd;
                pull += tension * dd;
                self.pressure_rate[m] = state.rate;
                self.probe.chains[j - 1][idx] = ChainSide {
                    d,
                    dd,
                    tension,
                    activated: u[idx].ge(half),
                    contracting: state.chain.active,
                    limit: state.chain.out_of_stroke,
                };
                self.probe.muscles[j - 1][idx] = state;
            }
            if linearise {
                // The step actually taken, exact in the arithmetic at hand.
                let taken = (q[2 + j] + R::splat(ANGLE_STEP)) - q[2 + j];
                let (stepped_sin, stepped_cos) = (
                    sin_phi * cos_step + cos_phi * sin_step,
                    cos_phi * cos_step - sin_phi * sin_step,
                );
                // ṗ's slopes are one-sided differences taken forward, or
                // backward where the forward point lies in another chain
                // case (ṗ jumps there: `PneumaticChain::same_case`).
                let mut pull_moved = R::zero();
                for idx in 0..2 {
                    let m = 2 * (j - 1) + idx;
                    let (pressure, state) = (pressures[m], self.probe.muscles[j - 1][idx]);
                    let (d, dd) = (
                        self.probe.chains[j - 1][idx].d,
                        self.probe.chains[j - 1][idx].dd,
                    );
                    let at = |d: R, dd: R, pressure: R| {
                        muscle_state(&air, d, dd * phi_dot, pressure, u[idx], p.k, p.ls0)
                    };
                    let (d2, dd2) = chain::span(SIDES[idx], stepped_sin, stepped_cos, p.w, p.h2);
                    let moved = at(d2, dd2, pressure);
                    pull_moved += moved.chain.tension * dd2;
                    let angle = one_sided(&state, &moved, taken, || {
                        let (back_sin, back_cos) = (
                            sin_phi * cos_step - cos_phi * sin_step,
                            cos_phi * cos_step + sin_phi * sin_step,
                        );
                        let (d0, dd0) = chain::span(SIDES[idx], back_sin, back_cos, p.w, p.h2);
                        let taken_back = q[2 + j] - (q[2 + j] - R::splat(ANGLE_STEP));
                        (at(d0, dd0, pressure), taken_back)
                    });
                    let step =
                        pressure.abs().max(R::splat(pneumatic::P_A)) * R::splat(PRESSURE_STEP);
                    let raised = pressure + step;
                    let slope = one_sided(&state, &at(d, dd, raised), raised - pressure, || {
                        let lowered = pressure - step;
                        (at(d, dd, lowered), pressure - lowered)
                    });
                    self.lin.air[m] = AirCoupling {
                        force: -(dd * p.k * air.muscle.lm0 * state.chain.eps_p),
                        angle,
                        rate: state.rate_ddot * dd,
                        pressure: slope,
                    };
                }
                self.lin.stiffness[c * n + c] += (pull_moved - pull) / taken;
            }
            self.rhs[c] -= air.joint_damping * phi_dot;
            if linearise {
                self.lin.damping[c * n + c] += air.joint_damping;
            }
            self.probe.target[j - 1] = (R::zero(), R::zero());
            self.probe.tau[j - 1] = R::zero();
        }
    }

    /// Heading, centre of mass and forward speed (16)–(18).
    #[inline(always)]
    fn observe_body(&mut self, q: &[R]) {
        let nl = R::splat(self.links as f64);
        let half = R::splat(0.5) * self.p.h1;
        let (mut v, mut c, mut heading) = ([R::zero(); 2], [R::zero(); 2], R::zero());
        let mut joint = [q[0], q[1]];
        for i in 0..self.links {
            v[0] += self.cdot[i][0];
            v[1] += self.cdot[i][1];
            heading += self.theta[i];
            let (s, co) = self.trig[i];
            let u = along(s, co);
            c[0] += joint[0] + half * u[0];
            c[1] += joint[1] + half * u[1];
            joint = [joint[0] + self.p.h1 * u[0], joint[1] + self.p.h1 * u[1]];
        }
        let heading = heading / nl;
        let v = [v[0] / nl, v[1] / nl];
        let (sh, ch) = heading.sin_cos();
        self.probe.heading = heading;
        self.probe.com = [c[0] / nl, c[1] / nl];
        self.probe.vt = v[1] * ch - v[0] * sh;
    }
}

/// The right and left chains of a joint at angle φ (from its sine and
/// cosine) under the PD torque `tau`.
#[inline(always)]
fn joint_chains<R: Real>(p: &Params<R>, tau: R, sin_phi: R, cos_phi: R) -> [ChainSide<R>; 2] {
    let active = control::active_sides(tau);
    std::array::from_fn(|idx| {
        let (d, dd) = chain::span(SIDES[idx], sin_phi, cos_phi, p.w, p.h2);
        chain::resolve(p, d, dd, active[idx], control::command(tau, dd))
    })
}

impl Dynamics<f64> {
    /// The full (symmetric) mass matrix M(q), row-major.
    pub fn mass_matrix(&mut self, q: &[f64]) -> Vec<f64> {
        let zeros = vec![0.0; self.n];
        self.kinematics(q, &zeros);
        self.assemble_mass();
        symmetric(&self.mass, self.n)
    }

    /// The centre Jacobians `J_i = ∂c_i/∂q` at `q`, one column `[∂c_x, ∂c_y]`
    /// per coordinate, for every link: the identity for x and y, and
    /// `−Σ_{k=a}^{i} ℓ_k (cos θk, sin θk)` for angle a ≤ i (the evaluations
    /// never form them).
    pub fn centre_jacobians(&mut self, q: &[f64]) -> Vec<Vec<[f64; 2]>> {
        let zeros = vec![0.0; self.n];
        self.kinematics(q, &zeros);
        let (n, h1) = (self.n, self.p.h1);
        (0..self.links)
            .map(|i| {
                let mut row = vec![[0.0; 2]; n];
                row[0] = [1.0, 0.0];
                row[1] = [0.0, 1.0];
                let (s, c) = self.trig[i];
                let mut acc = [-(0.5 * h1 * c), -(0.5 * h1 * s)];
                for a in (0..=i).rev() {
                    row[2 + a] = acc;
                    if a > 0 {
                        let (s, c) = self.trig[a - 1];
                        acc = [acc[0] - h1 * c, acc[1] - h1 * s];
                    }
                }
                row
            })
            .collect()
    }

    /// The velocity-dependent bias b(q, q̇) of (31).
    pub fn bias(&mut self, q: &[f64], qd: &[f64]) -> Vec<f64> {
        self.kinematics(q, qd);
        self.bias_forces();
        self.apply_link_forces();
        self.rhs.iter().map(|r| -r).collect()
    }

    /// The generalised force Q(t, q, q̇) alone (friction and chains), for
    /// checking the linearisation against finite differences.
    pub fn generalised_force(&mut self, t: f64, y: &[f64]) -> Vec<f64> {
        let (q, rest) = y.split_at(self.n);
        let (qd, pressures) = rest.split_at(self.n);
        self.forces(t, q, qd, pressures);
        self.rhs.clone()
    }

    /// `K = −∂Q/∂q̇` and `P = −∂Q/∂q`, both full, at `(t, y)`.
    pub fn linearisation(&mut self, t: f64, y: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let mut dy = vec![0.0; self.states()];
        self.linearise(t, y, &mut dy);
        (
            symmetric(&self.lin.damping, self.n),
            self.lin.stiffness.clone(),
        )
    }
}

/// A full symmetric matrix from its lower triangle (row-major n×n).
pub fn symmetric(lower: &[f64], n: usize) -> Vec<f64> {
    let mut m = lower.to_vec();
    for i in 0..n {
        for j in i + 1..n {
            m[i * n + j] = m[j * n + i];
        }
    }
    m
}
