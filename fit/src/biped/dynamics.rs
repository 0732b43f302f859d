//! Equations of motion of the thesis biped per continuous domain, derived by hand with the
//! body-Jacobian method: for every rigid body b with COM p_b(q) and angle ψ_b(q),
//! D = Σ m JᵀJ + I j_ψ j_ψᵀ, C = Σ m JᵀJ̇ + I j_ψ j̇_ψᵀ (so Ḋ − 2C is skew), G = ∂V/∂q, and
//! B from the virtual work of the joint torques. Also: contact Jacobians of the feet, the
//! controlled coordinates and phase variable with their derivatives, energies, momenta and the
//! ground reaction force of each stance leg. Generic (num-dual) body positions are kept for
//! the automatic-differentiation checks of the Lagrangian in the tests.
//!
//! Coordinates (docs/MODEL.md): lab x forward, y up, ground y = 0. A leg or link angle φ is
//! that of the vector from its distal end to its proximal end, from the upward vertical,
//! positive when the proximal end is ahead: hip = toe + r (sin φ, cos φ). Generalised
//! coordinates: AS q = (x, y, φ_thigh, φ_shank), DS q = (x, y), US q = (x, y, φ_U); the stance
//! toes are pinned by construction, so no continuous phase has a holonomic constraint left.

use super::params::BipedParams;
use nalgebra::Matrix4;

/// Cholesky factor L (D = L Lᵀ) of the inertia matrix, for at most 4 coordinates; written out
/// because the generic nalgebra factorisation dominated the closed-loop evaluation time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Factor {
    l: [[f64; NQ]; NQ],
    n: usize,
}

impl Factor {
    /// Factorise the leading n × n block of `d`; `None` unless positive definite.
    pub fn new(d: &[[f64; NQ]; NQ], n: usize) -> Option<Self> {
        let mut l = [[0.0; NQ]; NQ];
        for j in 0..n {
            let mut diag = d[j][j];
            for k in 0..j {
                diag -= l[j][k] * l[j][k];
            }
            if diag.is_nan() || diag <= 0.0 {
                return None;
            }
            let ljj = diag.sqrt();
            l[j][j] = ljj;
            for i in j + 1..n {
                let mut v = d[i][j];
                for k in 0..j {
                    v -= l[i][k] * l[j][k];
                }
                l[i][j] = v / ljj;
            }
        }
        Some(Self { l, n })
    }

    /// D⁻¹ v (entries beyond n are zero).
    pub fn solve(&self, v: &[f64; NQ]) -> [f64; NQ] {
        let n = self.n;
        let mut x = [0.0; NQ];
        for i in 0..n {
            let mut s = v[i];
            for k in 0..i {
                s -= self.l[i][k] * x[k];
            }
            x[i] = s / self.l[i][i];
        }
        for i in (0..n).rev() {
            let mut s = x[i];
            for k in i + 1..n {
                s -= self.l[k][i] * x[k];
            }
            x[i] = s / self.l[i][i];
        }
        x
    }
}
use num_dual::DualNum;

/// Largest number of generalised coordinates (AS).
pub const NQ: usize = 4;

/// Continuous domain (the dynamics of DS1 and DS2 are the same).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Mode {
    /// Assisted-leg swing: unassisted SLIP stance, assisted two-link leg swinging.
    AssistedSwing,
    /// Double stance: two SLIP legs.
    DoubleStance,
    /// Unassisted-leg swing: assisted SLIP stance, unassisted rigid leg swinging.
    UnassistedSwing,
}

impl Mode {
    /// Number of generalised coordinates.
    pub fn ndof(self) -> usize {
        match self {
            Mode::AssistedSwing => 4,
            Mode::DoubleStance => 2,
            Mode::UnassistedSwing => 3,
        }
    }
}

/// Horizontal toe positions on the ground [m] (only those in stance are used).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Toes {
    /// Unassisted toe.
    pub unassisted: f64,
    /// Assisted toe.
    pub assisted: f64,
}

fn e(phi: f64) -> [f64; 2] {
    [phi.sin(), phi.cos()]
}
fn ep(phi: f64) -> [f64; 2] {
    [phi.cos(), -phi.sin()]
}

/// Kinematics of one stance SLIP leg (hip relative to its pinned toe).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StanceLeg {
    /// Toe x.
    pub toe: f64,
    /// Leg length |hip − toe|.
    pub r: f64,
    /// dr/dt.
    pub rd: f64,
    /// Unit vector toe → hip.
    pub u: [f64; 2],
    /// Unit normal (u_y, −u_x): direction of increasing φ.
    pub n: [f64; 2],
    /// Leg angle φ.
    pub phi: f64,
    /// dφ/dt.
    pub phid: f64,
    /// ∂φ/∂(x, y).
    pub jphi: [f64; 2],
    /// d/dt ∂φ/∂(x, y).
    pub jphid: [f64; 2],
    /// ∂(rod COM)/∂(x, y), symmetric 2 × 2 = I − c P.
    pub jrod: [[f64; 2]; 2],
    /// d/dt of `jrod`.
    pub jrodd: [[f64; 2]; 2],
    /// P = (I − u uᵀ)/r = ∂u/∂(x, y).
    pub p: [[f64; 2]; 2],
}

impl StanceLeg {
    /// Evaluate at hip (x, y), hip velocity (ẋ, ẏ), toe x, rod COM distance c from the hip.
    pub fn new(x: f64, y: f64, xd: f64, yd: f64, toe: f64, c: f64) -> Self {
        let d = [x - toe, y];
        let r = d[0].hypot(d[1]);
        let u = [d[0] / r, d[1] / r];
        let n = [u[1], -u[0]];
        let rd = u[0] * xd + u[1] * yd;
        let ud = [(xd - u[0] * rd) / r, (yd - u[1] * rd) / r];
        let nd = [ud[1], -ud[0]];
        let mut p = [[0.0; 2]; 2];
        let mut pd = [[0.0; 2]; 2];
        for i in 0..2 {
            for j in 0..2 {
                let id = if i == j { 1.0 } else { 0.0 };
                p[i][j] = (id - u[i] * u[j]) / r;
                pd[i][j] = -(ud[i] * u[j] + u[i] * ud[j]) / r - (id - u[i] * u[j]) * rd / (r * r);
            }
        }
        let mut jrod = [[0.0; 2]; 2];
        let mut jrodd = [[0.0; 2]; 2];
        for i in 0..2 {
            for j in 0..2 {
                let id = if i == j { 1.0 } else { 0.0 };
                jrod[i][j] = id - c * p[i][j];
                jrodd[i][j] = -c * pd[i][j];
            }
        }
        let jphi = [n[0] / r, n[1] / r];
        let jphid = [
            nd[0] / r - n[0] * rd / (r * r),
            nd[1] / r - n[1] * rd / (r * r),
        ];
        Self {
            toe,
            r,
            rd,
            u,
            n,
            phi: d[0].atan2(d[1]),
            phid: jphi[0] * xd + jphi[1] * yd,
            jphi,
            jphid,
            jrod,
            jrodd,
            p,
        }
    }
}

/// One rigid body's Jacobians (columns beyond `ndof` are zero).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct BodyJac {
    m: f64,
    i: f64,
    pos: [f64; 2],
    j: [[f64; NQ]; 2],
    jd: [[f64; NQ]; 2],
    jw: [f64; NQ],
    jwd: [f64; NQ],
}

/// Everything the simulator needs at one state of one domain. Entries beyond `n` are zero
/// (D is padded with the identity there so that it stays invertible).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Terms {
    /// Domain.
    pub mode: Mode,
    /// Number of coordinates.
    pub n: usize,
    /// Inertia matrix D(q).
    pub d: [[f64; NQ]; NQ],
    /// Coriolis and centrifugal forces C(q, q̇) q̇ (the matrix: `Dynamics::coriolis_matrix`).
    pub cqd: [f64; NQ],
    /// Gravity and spring forces G(q) = ∂V/∂q.
    pub g: [f64; NQ],
    /// Input matrix B(q): columns u1 (assisted hip), u2 (assisted knee), u3 (unassisted hip).
    pub b: [[f64; 3]; NQ],
    /// Kinetic energy.
    pub kinetic: f64,
    /// Gravitational potential energy (ground y = 0).
    pub gravity_energy: f64,
    /// Spring energy.
    pub spring_energy: f64,
    /// Total linear momentum.
    pub momentum: [f64; 2],
    /// Stance legs: unassisted (AS, DS), assisted (DS, US).
    pub stance_u: Option<StanceLeg>,
    /// Assisted stance leg.
    pub stance_a: Option<StanceLeg>,
}

/// Terms together with the body Jacobians they were built from (C matrix, momentum checks).
struct Full {
    terms: Terms,
    bodies: [BodyJac; 4],
    nb: usize,
    c: [[f64; NQ]; NQ],
}

fn body_acc(b: &BodyJac, n: usize, qd: &[f64; NQ], qdd: &[f64; NQ]) -> ([f64; 2], f64) {
    let mut a = [0.0; 2];
    let mut w = 0.0;
    for j in 0..n {
        a[0] += b.j[0][j] * qdd[j] + b.jd[0][j] * qd[j];
        a[1] += b.j[1][j] * qdd[j] + b.jd[1][j] * qd[j];
        w += b.jw[j] * qdd[j] + b.jwd[j] * qd[j];
    }
    (a, w)
}

/// Ground reaction force of one stance leg [N] (force of the ground on the toe).
pub type Grf = [f64; 2];

impl Terms {
    /// C(q, q̇) q̇ + G(q) at the q̇ these terms were built with (the argument is kept for
    /// the reader; it must be that q̇).
    pub fn h(&self, _qd: &[f64; NQ]) -> [f64; NQ] {
        let mut h = self.g;
        for i in 0..self.n {
            h[i] += self.cqd[i];
        }
        h
    }

    /// Total mechanical energy.
    pub fn energy(&self) -> f64 {
        self.kinetic + self.gravity_energy + self.spring_energy
    }

    /// Cholesky factor of D (`None` if D is not positive definite).
    pub fn factor(&self) -> Option<Factor> {
        Factor::new(&self.d, self.n)
    }

    /// D⁻¹ v with a given factor.
    pub fn solve_with(&self, f: &Factor, v: &[f64; NQ]) -> [f64; NQ] {
        f.solve(v)
    }

    /// Generalised accelerations for joint torques `u` = (u1, u2, u3): D q̈ = B u − C q̇ − G.
    pub fn accelerations_with(&self, f: &Factor, qd: &[f64; NQ], u: &[f64; 3]) -> [f64; NQ] {
        let h = self.h(qd);
        let mut rhs = [0.0; NQ];
        for i in 0..self.n {
            rhs[i] = -h[i] + self.b[i][0] * u[0] + self.b[i][1] * u[1] + self.b[i][2] * u[2];
        }
        self.solve_with(f, &rhs)
    }

    /// Generalised accelerations (factorising D); `None` if D is not positive definite.
    pub fn accelerations(&self, qd: &[f64; NQ], u: &[f64; 3]) -> Option<[f64; NQ]> {
        let f = self.factor()?;
        Some(self.accelerations_with(&f, qd, u))
    }

    /// D⁻¹ v (Cholesky).
    pub fn solve(&self, v: &[f64; NQ]) -> Option<[f64; NQ]> {
        let f = self.factor()?;
        Some(self.solve_with(&f, v))
    }

    /// D as a nalgebra matrix (padded with the identity).
    pub fn d_matrix(&self) -> Matrix4<f64> {
        Matrix4::from_fn(|i, j| self.d[i][j])
    }
}

/// The hand-derived model: immutable, shared by all runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dynamics {
    /// Parameters.
    pub params: BipedParams,
}

impl Dynamics {
    /// Wrap parameters.
    pub fn new(params: BipedParams) -> Self {
        Self { params }
    }

    /// All terms of domain `mode` at `(q, q̇)` with the stance toes at `toes`. No allocation.
    pub fn terms(&self, mode: Mode, toes: &Toes, q: &[f64; NQ], qd: &[f64; NQ]) -> Terms {
        self.build(mode, toes, q, qd, false).terms
    }

    /// The Coriolis matrix C(q, q̇) = Σ m JᵀJ̇ + I j_ψ j̇_ψᵀ (Ḋ − 2C skew-symmetric).
    pub fn coriolis_matrix(
        &self,
        mode: Mode,
        toes: &Toes,
        q: &[f64; NQ],
        qd: &[f64; NQ],
    ) -> [[f64; NQ]; NQ] {
        self.build(mode, toes, q, qd, true).c
    }

    /// Σ m_b (a_b + g ŷ) over all bodies for accelerations q̈: the total external force.
    pub fn total_external_force(
        &self,
        mode: Mode,
        toes: &Toes,
        q: &[f64; NQ],
        qd: &[f64; NQ],
        qdd: &[f64; NQ],
    ) -> [f64; 2] {
        let full = self.build(mode, toes, q, qd, false);
        let mut f = [0.0; 2];
        for b in &full.bodies[..full.nb] {
            let (a, _) = body_acc(b, full.terms.n, qd, qdd);
            f[0] += b.m * a[0];
            f[1] += b.m * (a[1] + self.params.gravity_m_s2);
        }
        f
    }

    fn build(&self, mode: Mode, toes: &Toes, q: &[f64; NQ], qd: &[f64; NQ], with_c: bool) -> Full {
        let p = &self.params;
        let n = mode.ndof();
        let (x, y, xd, yd) = (q[0], q[1], qd[0], qd[1]);
        let mut bodies = [BodyJac::default(); 4];
        let mut nb = 0;
        let mut push = |b: BodyJac| {
            bodies[nb] = b;
            nb += 1;
        };
        // hip point mass
        let mut hip = BodyJac {
            m: p.hip_mass_kg,
            pos: [x, y],
            ..Default::default()
        };
        hip.j[0][0] = 1.0;
        hip.j[1][1] = 1.0;
        push(hip);
        let rod = |leg: &StanceLeg| {
            let mut b = BodyJac {
                m: p.slip_mass_kg,
                i: p.slip_inertia_kg_m2,
                pos: [x - p.slip_com_m * leg.u[0], y - p.slip_com_m * leg.u[1]],
                ..Default::default()
            };
            for r in 0..2 {
                for c in 0..2 {
                    b.j[r][c] = leg.jrod[r][c];
                    b.jd[r][c] = leg.jrodd[r][c];
                }
                b.jw[r] = leg.jphi[r];
                b.jwd[r] = leg.jphid[r];
            }
            b
        };
        let swing_rod = |mass: f64, inertia: f64, com: f64, col: usize| {
            let phi = q[col];
            let mut b = BodyJac {
                m: mass,
                i: inertia,
                pos: [x - com * phi.sin(), y - com * phi.cos()],
                ..Default::default()
            };
            b.j[0][0] = 1.0;
            b.j[1][1] = 1.0;
            let (a, bb) = (ep(phi), e(phi));
            for r in 0..2 {
                b.j[r][col] = -com * a[r];
                b.jd[r][col] = com * bb[r] * qd[col];
            }
            b.jw[col] = 1.0;
            b
        };
        let mut stance_u = None;
        let mut stance_a = None;
        match mode {
            Mode::AssistedSwing => {
                let leg = StanceLeg::new(x, y, xd, yd, toes.unassisted, p.slip_com_m);
                push(rod(&leg));
                stance_u = Some(leg);
                push(swing_rod(
                    p.thigh_mass_kg,
                    p.thigh_inertia_kg_m2,
                    p.thigh_com_m,
                    2,
                ));
                // shank: hip − l1 e(φ1) − c2 e(φ2)
                let (p1, p2) = (q[2], q[3]);
                let mut b = BodyJac {
                    m: p.shank_mass_kg,
                    i: p.shank_inertia_kg_m2,
                    pos: [
                        x - p.thigh_length_m * p1.sin() - p.shank_com_m * p2.sin(),
                        y - p.thigh_length_m * p1.cos() - p.shank_com_m * p2.cos(),
                    ],
                    ..Default::default()
                };
                b.j[0][0] = 1.0;
                b.j[1][1] = 1.0;
                let (a1, e1, a2, e2) = (ep(p1), e(p1), ep(p2), e(p2));
                for r in 0..2 {
                    b.j[r][2] = -p.thigh_length_m * a1[r];
                    b.j[r][3] = -p.shank_com_m * a2[r];
                    b.jd[r][2] = p.thigh_length_m * e1[r] * qd[2];
                    b.jd[r][3] = p.shank_com_m * e2[r] * qd[3];
                }
                b.jw[3] = 1.0;
                push(b);
            }
            Mode::DoubleStance => {
                let lu = StanceLeg::new(x, y, xd, yd, toes.unassisted, p.slip_com_m);
                let la = StanceLeg::new(x, y, xd, yd, toes.assisted, p.slip_com_m);
                push(rod(&lu));
                push(rod(&la));
                stance_u = Some(lu);
                stance_a = Some(la);
            }
            Mode::UnassistedSwing => {
                let la = StanceLeg::new(x, y, xd, yd, toes.assisted, p.slip_com_m);
                push(rod(&la));
                stance_a = Some(la);
                push(swing_rod(
                    p.slip_mass_kg,
                    p.slip_inertia_kg_m2,
                    p.slip_com_m,
                    2,
                ));
            }
        }
        let mut d = [[0.0; NQ]; NQ];
        let mut c = [[0.0; NQ]; NQ];
        let mut cqd = [0.0; NQ];
        let mut g = [0.0; NQ];
        let mut momentum = [0.0; 2];
        let mut grav = 0.0;
        for b in &bodies[..nb] {
            // bias accelerations J̇ q̇ and j̇_ψ q̇ of this body
            let mut bias = [0.0; 2];
            let mut wbias = 0.0;
            for j in 0..n {
                bias[0] += b.jd[0][j] * qd[j];
                bias[1] += b.jd[1][j] * qd[j];
                wbias += b.jwd[j] * qd[j];
            }
            for i in 0..n {
                for j in i..n {
                    let dij = b.m * (b.j[0][i] * b.j[0][j] + b.j[1][i] * b.j[1][j])
                        + b.i * b.jw[i] * b.jw[j];
                    d[i][j] += dij;
                    if j != i {
                        d[j][i] += dij;
                    }
                }
                if with_c {
                    for j in 0..n {
                        c[i][j] += b.m * (b.j[0][i] * b.jd[0][j] + b.j[1][i] * b.jd[1][j])
                            + b.i * b.jw[i] * b.jwd[j];
                    }
                }
                cqd[i] += b.m * (b.j[0][i] * bias[0] + b.j[1][i] * bias[1]) + b.i * b.jw[i] * wbias;
                g[i] += b.m * p.gravity_m_s2 * b.j[1][i];
            }
            for (r, m) in momentum.iter_mut().enumerate() {
                for j in 0..n {
                    *m += b.m * b.j[r][j] * qd[j];
                }
            }
            grav += b.m * p.gravity_m_s2 * b.pos[1];
        }
        for (i, row) in d.iter_mut().enumerate().skip(n) {
            row[i] = 1.0;
        }
        let mut spring = 0.0;
        for leg in [stance_u, stance_a].iter().flatten() {
            let s = leg.r - p.rest_length_m;
            spring += 0.5 * p.stiffness_n_m * s * s;
            g[0] += p.stiffness_n_m * s * leg.u[0];
            g[1] += p.stiffness_n_m * s * leg.u[1];
        }
        let mut b = [[0.0; 3]; NQ];
        match mode {
            Mode::AssistedSwing => {
                let leg = stance_u.as_ref().map(|l| l.jphi).unwrap_or_default();
                // u1 on φ_thigh − φ_U, u2 on φ_shank − φ_thigh
                b[0][0] = -leg[0];
                b[1][0] = -leg[1];
                b[2][0] = 1.0;
                b[2][1] = -1.0;
                b[3][1] = 1.0;
            }
            Mode::UnassistedSwing => {
                let leg = stance_a.as_ref().map(|l| l.jphi).unwrap_or_default();
                // u3 on φ_U − φ_A
                b[0][2] = -leg[0];
                b[1][2] = -leg[1];
                b[2][2] = 1.0;
            }
            Mode::DoubleStance => {}
        }
        let mut kinetic = 0.0;
        for i in 0..n {
            for j in 0..n {
                kinetic += 0.5 * qd[i] * d[i][j] * qd[j];
            }
        }
        Full {
            terms: Terms {
                mode,
                n,
                d,
                cqd,
                g,
                b,
                kinetic,
                gravity_energy: grav,
                spring_energy: spring,
                momentum,
                stance_u,
                stance_a,
            },
            bodies,
            nb,
            c,
        }
    }

    /// Ground reaction force of the stance leg on `toe` (unassisted if `unassisted`), given the
    /// accelerations and torques, from the Lagrange equation of the relaxed toe coordinate:
    /// λ = m J_zᵀ(a + g ŷ) + I j_ψz ψ̈ + ∂V_s/∂z − Q_z.
    pub fn grf(
        &self,
        t: &Terms,
        unassisted: bool,
        qd: &[f64; NQ],
        qdd: &[f64; NQ],
        u: &[f64; 3],
    ) -> Option<Grf> {
        let p = &self.params;
        let leg = if unassisted { t.stance_u? } else { t.stance_a? };
        // rod accelerations from the leg's own Jacobians (they depend on the hip only)
        let mut a = [0.0; 2];
        for r in 0..2 {
            for k in 0..2 {
                a[r] += leg.jrod[r][k] * qdd[k] + leg.jrodd[r][k] * qd[k];
            }
        }
        let w = leg.jphi[0] * qdd[0]
            + leg.jphi[1] * qdd[1]
            + leg.jphid[0] * qd[0]
            + leg.jphid[1] * qd[1];
        let c = p.slip_com_m;
        let m = p.slip_mass_kg;
        let mut f = [0.0; 2];
        for (r, fr) in f.iter_mut().enumerate() {
            let jz = [c * leg.p[0][r], c * leg.p[1][r]];
            *fr = m * (jz[0] * a[0] + jz[1] * (a[1] + p.gravity_m_s2))
                - p.slip_inertia_kg_m2 * leg.jphi[r] * w
                - p.stiffness_n_m * (leg.r - p.rest_length_m) * leg.u[r];
            // torque acting on the stance leg's angle: ∂q_c/∂z = +∂φ/∂(x, y)
            let torque = match t.mode {
                Mode::AssistedSwing => u[0],
                Mode::UnassistedSwing => u[2],
                Mode::DoubleStance => 0.0,
            };
            *fr -= torque * leg.jphi[r];
        }
        Some(f)
    }

    /// Assisted foot position and its Jacobian (AS): hip − l1 e(φ1) − l2 e(φ2).
    pub fn assisted_foot(&self, q: &[f64; NQ]) -> ([f64; 2], [[f64; NQ]; 2]) {
        let p = &self.params;
        let (l1, l2) = (p.thigh_length_m, p.shank_length_m);
        let pos = [
            q[0] - l1 * q[2].sin() - l2 * q[3].sin(),
            q[1] - l1 * q[2].cos() - l2 * q[3].cos(),
        ];
        let (a1, a2) = (ep(q[2]), ep(q[3]));
        let mut j = [[0.0; NQ]; 2];
        for r in 0..2 {
            j[r][r] = 1.0;
            j[r][2] = -l1 * a1[r];
            j[r][3] = -l2 * a2[r];
        }
        (pos, j)
    }

    /// Unassisted foot position and its Jacobian (US): hip − l0 e(φ_U).
    pub fn unassisted_foot(&self, q: &[f64; NQ]) -> ([f64; 2], [[f64; NQ]; 2]) {
        let l0 = self.params.rest_length_m;
        let pos = [q[0] - l0 * q[2].sin(), q[1] - l0 * q[2].cos()];
        let a = ep(q[2]);
        let mut j = [[0.0; NQ]; 2];
        for r in 0..2 {
            j[r][r] = 1.0;
            j[r][2] = -l0 * a[r];
        }
        (pos, j)
    }
}

/// A body for the generic (automatic-differentiation) Lagrangian: COM, angle, mass, inertia.
#[derive(Debug, Clone, Copy)]
pub struct GenericBody<T> {
    /// COM position.
    pub pos: [T; 2],
    /// Orientation angle.
    pub angle: T,
    /// Mass.
    pub mass: f64,
    /// Inertia about the COM.
    pub inertia: f64,
}

/// Bodies and spring potential of domain `mode` at configuration `q`, generic over the scalar
/// (used only to check the hand-derived terms by AD). Returns (bodies, count, spring energy).
pub fn generic_bodies<T: DualNum<Primitive = f64> + Copy>(
    p: &BipedParams,
    mode: Mode,
    toes: &Toes,
    q: &[T],
) -> ([GenericBody<T>; 4], usize, T) {
    let zero = T::from(0.0);
    let mut out = [GenericBody {
        pos: [zero, zero],
        angle: zero,
        mass: 0.0,
        inertia: 0.0,
    }; 4];
    let (x, y) = (q[0], q[1]);
    out[0] = GenericBody {
        pos: [x, y],
        angle: zero,
        mass: p.hip_mass_kg,
        inertia: 0.0,
    };
    let stance = |toe: f64| {
        let dx = x - toe;
        let r = (dx * dx + y * y).sqrt();
        let c = p.slip_com_m;
        let body = GenericBody {
            pos: [x - dx * c / r, y - y * c / r],
            angle: dx.atan2(y),
            mass: p.slip_mass_kg,
            inertia: p.slip_inertia_kg_m2,
        };
        let s = r - p.rest_length_m;
        (body, s * s * (0.5 * p.stiffness_n_m))
    };
    let link = |base: [T; 2], phi: T, com: f64, mass: f64, inertia: f64| GenericBody {
        pos: [base[0] - phi.sin() * com, base[1] - phi.cos() * com],
        angle: phi,
        mass,
        inertia,
    };
    match mode {
        Mode::AssistedSwing => {
            let (rod, v) = stance(toes.unassisted);
            out[1] = rod;
            out[2] = link(
                [x, y],
                q[2],
                p.thigh_com_m,
                p.thigh_mass_kg,
                p.thigh_inertia_kg_m2,
            );
            let knee = [
                x - q[2].sin() * p.thigh_length_m,
                y - q[2].cos() * p.thigh_length_m,
            ];
            out[3] = link(
                knee,
                q[3],
                p.shank_com_m,
                p.shank_mass_kg,
                p.shank_inertia_kg_m2,
            );
            (out, 4, v)
        }
        Mode::DoubleStance => {
            let (ru, vu) = stance(toes.unassisted);
            let (ra, va) = stance(toes.assisted);
            out[1] = ru;
            out[2] = ra;
            (out, 3, vu + va)
        }
        Mode::UnassistedSwing => {
            let (ra, va) = stance(toes.assisted);
            out[1] = ra;
            out[2] = link(
                [x, y],
                q[2],
                p.slip_com_m,
                p.slip_mass_kg,
                p.slip_inertia_kg_m2,
            );
            (out, 3, va)
        }
    }
}

/// Lagrangian L = T − V at (q, q̇), generic over the scalar; velocities come from a dual number
/// in time (q + ε q̇), so nothing of the hand derivation enters.
pub fn generic_lagrangian<T: DualNum<Primitive = f64> + Copy>(
    p: &BipedParams,
    mode: Mode,
    toes: &Toes,
    q: &[T],
    qd: &[T],
) -> T {
    use num_dual::Dual;
    let n = mode.ndof();
    let mut qt = [Dual::from_re(T::from(0.0)); NQ];
    for i in 0..n {
        qt[i] = Dual::new(q[i], qd[i]);
    }
    let (bodies, nb, _) = generic_bodies(p, mode, toes, &qt[..n]);
    let (bq, _, spring) = generic_bodies(p, mode, toes, q);
    let mut l = T::from(0.0);
    for k in 0..nb {
        let b = &bodies[k];
        let (vx, vy, w) = (b.pos[0].eps, b.pos[1].eps, b.angle.eps);
        l += (vx * vx + vy * vy) * (0.5 * b.mass) + w * w * (0.5 * b.inertia);
        l -= bq[k].pos[1] * (b.mass * p.gravity_m_s2);
    }
    l - spring
}

#[cfg(test)]
mod tests {
    use super::*;
    use num_dual::{Dual2SVec64, Dual64, hessian};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A random well-posed state of `mode`: hip 0.85–0.99 m high within reach of the toes.
    fn random_state(rng: &mut ChaCha8Rng, mode: Mode) -> (Toes, [f64; NQ], [f64; NQ]) {
        let y = rng.random_range(0.85..0.99);
        let x = rng.random_range(-0.3..0.3);
        let reach = |rng: &mut ChaCha8Rng| {
            let r = rng.random_range(0.9..1.0f64).max(y + 1e-3);
            let s = (r * r - y * y).sqrt();
            (s, r)
        };
        let (su, _) = reach(rng);
        let (sa, _) = reach(rng);
        let toes = Toes {
            unassisted: x + su,
            assisted: x - sa,
        };
        let mut q = [0.0; NQ];
        let mut qd = [0.0; NQ];
        q[0] = x;
        q[1] = y;
        for i in 2..mode.ndof() {
            q[i] = rng.random_range(-1.0..1.0);
        }
        for v in qd.iter_mut().take(mode.ndof()) {
            *v = rng.random_range(-2.0..2.0);
        }
        (toes, q, qd)
    }

    const MODES: [Mode; 3] = [
        Mode::AssistedSwing,
        Mode::DoubleStance,
        Mode::UnassistedSwing,
    ];

    fn ad_terms<const Z: usize>(
        p: &BipedParams,
        mode: Mode,
        toes: &Toes,
        q: &[f64; NQ],
        qd: &[f64; NQ],
    ) -> (Vec<Vec<f64>>, Vec<f64>, Vec<f64>) {
        // z = (q, q̇); D = ∂²L/∂q̇², h = ∂²L/∂q̇∂q q̇ − ∂L/∂q, G = −∂L/∂q at q̇ = 0
        let n = Z / 2;
        let z = nalgebra::SVector::<f64, Z>::from_fn(|i, _| if i < n { q[i] } else { qd[i - n] });
        let lag = |z: nalgebra::SVector<Dual2SVec64<Z>, Z>| {
            let zq: Vec<_> = (0..n).map(|i| z[i]).collect();
            let zv: Vec<_> = (0..n).map(|i| z[n + i]).collect();
            generic_lagrangian(p, mode, toes, &zq, &zv)
        };
        let (_, grad, hess) = hessian(lag, &z);
        let d: Vec<Vec<f64>> = (0..n)
            .map(|i| (0..n).map(|j| hess[(n + i, n + j)]).collect())
            .collect();
        let h: Vec<f64> = (0..n)
            .map(|i| (0..n).map(|j| hess[(n + i, j)] * qd[j]).sum::<f64>() - grad[i])
            .collect();
        let mut z0 = z;
        for i in n..Z {
            z0[i] = 0.0;
        }
        let (_, g0, _) = hessian(lag, &z0);
        let g: Vec<f64> = (0..n).map(|i| -g0[i]).collect();
        (d, h, g)
    }

    fn rel(a: f64, b: f64, scale: f64) -> f64 {
        (a - b).abs() / scale
    }

    #[test]
    fn hand_terms_equal_automatic_differentiation_of_the_lagrangian() {
        let p = BipedParams::default();
        let dy = Dynamics::new(p);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut worst = 0.0f64;
        for mode in MODES {
            for _ in 0..100 {
                let (toes, q, qd) = random_state(&mut rng, mode);
                let t = dy.terms(mode, &toes, &q, &qd);
                let (d, h, g) = match mode.ndof() {
                    4 => ad_terms::<8>(&p, mode, &toes, &q, &qd),
                    3 => ad_terms::<6>(&p, mode, &toes, &q, &qd),
                    _ => ad_terms::<4>(&p, mode, &toes, &q, &qd),
                };
                let hh = t.h(&qd);
                let n = mode.ndof();
                let dscale = (0..n).map(|i| d[i][i].abs()).fold(0.0, f64::max);
                let hscale = h.iter().chain(g.iter()).fold(1.0f64, |a, v| a.max(v.abs()));
                for i in 0..n {
                    for j in 0..n {
                        worst = worst.max(rel(t.d[i][j], d[i][j], dscale));
                    }
                    worst = worst.max(rel(hh[i], h[i], hscale));
                    worst = worst.max(rel(t.g[i], g[i], hscale));
                }
            }
        }
        eprintln!("AD vs hand: largest relative difference {worst:e}");
        assert!(worst <= 1e-10, "largest relative difference {worst:e}");
    }

    #[test]
    fn inertia_is_spd_and_ddot_minus_2c_is_skew() {
        let p = BipedParams::default();
        let dy = Dynamics::new(p);
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for mode in MODES {
            for _ in 0..100 {
                let (toes, q, qd) = random_state(&mut rng, mode);
                let t = dy.terms(mode, &toes, &q, &qd);
                let n = mode.ndof();
                // symmetric, positive definite
                for i in 0..n {
                    for j in 0..n {
                        assert!((t.d[i][j] - t.d[j][i]).abs() <= 1e-14 * t.d[i][i].abs().max(1.0));
                    }
                }
                let eig = t.d_matrix().symmetric_eigenvalues();
                assert!(eig.iter().all(|&l| l > 1e-3), "{eig:?}");
                // Ḋ by forward-mode AD along q̇ of the generic Lagrangian's mass matrix:
                // D(q + εq̇) from the generic bodies (independent of the hand J̇)
                let ddot = ad_mass_matrix_rate(&p, mode, &toes, &q, &qd);
                let c = dy.coriolis_matrix(mode, &toes, &q, &qd);
                // the vector C q̇ the simulator uses is the matrix times q̇
                for i in 0..n {
                    let cq: f64 = (0..n).map(|j| c[i][j] * qd[j]).sum();
                    assert!((cq - t.cqd[i]).abs() <= 1e-12 * t.d[i][i].max(1.0) * 10.0);
                }
                let scale = (0..n).map(|i| t.d[i][i]).fold(0.0, f64::max)
                    * qd.iter().fold(1.0f64, |a, v| a.max(v.abs()));
                for i in 0..n {
                    for j in 0..n {
                        let nij = ddot[i][j] - 2.0 * c[i][j];
                        let nji = ddot[j][i] - 2.0 * c[j][i];
                        assert!(
                            (nij + nji).abs() <= 1e-10 * scale,
                            "{mode:?} {i}{j}: {nij} {nji}"
                        );
                    }
                }
                let quad: f64 = (0..n)
                    .flat_map(|i| (0..n).map(move |j| (i, j)))
                    .map(|(i, j)| qd[i] * (ddot[i][j] - 2.0 * c[i][j]) * qd[j])
                    .sum();
                assert!(quad.abs() <= 1e-10 * scale);
            }
        }
    }

    /// Ḋ = d/dt D(q(t)) with D_ij = Σ m ∂p/∂q_i·∂p/∂q_j + I ∂ψ/∂q_i ∂ψ/∂q_j, built from the
    /// generic body positions with nested duals: inner DualSVec for ∂/∂q, outer Dual64 for d/dt.
    fn ad_mass_matrix_rate(
        p: &BipedParams,
        mode: Mode,
        toes: &Toes,
        q: &[f64; NQ],
        qd: &[f64; NQ],
    ) -> [[f64; NQ]; NQ] {
        use num_dual::DualVec;
        type Dv = DualVec<Dual64, nalgebra::Const<4>>;
        let n = mode.ndof();
        let mut qv = [Dv::from_re(Dual64::from(0.0)); NQ];
        for i in 0..n {
            let mut v = Dv::from_re(Dual64::new(q[i], qd[i]));
            v.eps = num_dual::Derivative::some(nalgebra::SVector::<Dual64, 4>::from_fn(|k, _| {
                Dual64::from(if k == i { 1.0 } else { 0.0 })
            }));
            qv[i] = v;
        }
        let (bodies, nb, _) = generic_bodies(p, mode, toes, &qv[..n]);
        let mut out = [[0.0; NQ]; NQ];
        let grad = |v: &Dv| -> [Dual64; 4] {
            let g = v
                .eps
                .unwrap_generic(nalgebra::Const::<4>, nalgebra::Const::<1>);
            [g[0], g[1], g[2], g[3]]
        };
        for b in &bodies[..nb] {
            let (gx, gy, gw) = (grad(&b.pos[0]), grad(&b.pos[1]), grad(&b.angle));
            for i in 0..n {
                for j in 0..n {
                    let dij = (gx[i] * gx[j] + gy[i] * gy[j]) * b.mass + gw[i] * gw[j] * b.inertia;
                    out[i][j] += dij.eps;
                }
            }
        }
        out
    }

    #[test]
    fn grf_of_all_stance_legs_balances_the_momentum_rate() {
        // Σ_legs λ = Σ_b m_b (a_b + g ŷ): Newton's second law for the whole walker
        let p = BipedParams::default();
        let dy = Dynamics::new(p);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for mode in MODES {
            for _ in 0..100 {
                let (toes, q, qd) = random_state(&mut rng, mode);
                let u = [
                    rng.random_range(-50.0..50.0),
                    rng.random_range(-50.0..50.0),
                    rng.random_range(-50.0..50.0),
                ];
                let t = dy.terms(mode, &toes, &q, &qd);
                let qdd = t.accelerations(&qd, &u).unwrap();
                let total = dy.total_external_force(mode, &toes, &q, &qd, &qdd);
                let mut sum = [0.0; 2];
                for unassisted in [true, false] {
                    if let Some(f) = dy.grf(&t, unassisted, &qd, &qdd, &u) {
                        sum[0] += f[0];
                        sum[1] += f[1];
                    }
                }
                let scale = p.body_weight();
                assert!(
                    (sum[0] - total[0]).abs() <= 1e-10 * scale,
                    "{mode:?} {sum:?} {total:?}"
                );
                assert!(
                    (sum[1] - total[1]).abs() <= 1e-10 * scale,
                    "{mode:?} {sum:?} {total:?}"
                );
            }
        }
    }

    #[test]
    fn foot_jacobians_match_automatic_differentiation() {
        let p = BipedParams::default();
        let dy = Dynamics::new(p);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for _ in 0..100 {
            let (_, q, _) = random_state(&mut rng, Mode::AssistedSwing);
            let (_, j) = dy.assisted_foot(&q);
            for k in 0..4 {
                let f = |s: Dual64| {
                    let mut qq = [
                        Dual64::from(q[0]),
                        Dual64::from(q[1]),
                        Dual64::from(q[2]),
                        Dual64::from(q[3]),
                    ];
                    qq[k] += s;
                    let (l1, l2) = (p.thigh_length_m, p.shank_length_m);
                    [
                        qq[0] - qq[2].sin() * l1 - qq[3].sin() * l2,
                        qq[1] - qq[2].cos() * l1 - qq[3].cos() * l2,
                    ]
                };
                let v = f(Dual64::new(0.0, 1.0));
                assert!((v[0].eps - j[0][k]).abs() < 1e-14 && (v[1].eps - j[1][k]).abs() < 1e-14);
            }
        }
    }

    #[test]
    fn input_matrix_and_unassisted_foot_match_automatic_differentiation() {
        // B = (∂q_c/∂q)ᵀ with q_c built from the generic stance angle atan2(x − z, y):
        // AS q_c = (φ1 − φ_U, φ2 − φ1), US q_c = φ_U − φ_A
        let p = BipedParams::default();
        let dy = Dynamics::new(p);
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for mode in [Mode::AssistedSwing, Mode::UnassistedSwing] {
            for _ in 0..100 {
                let (toes, q, qd) = random_state(&mut rng, mode);
                let t = dy.terms(mode, &toes, &q, &qd);
                for k in 0..mode.ndof() {
                    let mut qq = q.map(Dual64::from);
                    qq[k] = Dual64::new(q[k], 1.0);
                    let stance = |toe: f64| (qq[0] - toe).atan2(qq[1]);
                    match mode {
                        Mode::AssistedSwing => {
                            let hip = qq[2] - stance(toes.unassisted);
                            let knee = qq[3] - qq[2];
                            assert!((t.b[k][0] - hip.eps).abs() < 1e-12);
                            assert!((t.b[k][1] - knee.eps).abs() < 1e-12);
                            assert_eq!(t.b[k][2], 0.0);
                        }
                        _ => {
                            let hip = qq[2] - stance(toes.assisted);
                            assert!((t.b[k][2] - hip.eps).abs() < 1e-12);
                            assert_eq!(t.b[k][0], 0.0);
                            let l0 = p.rest_length_m;
                            let foot = [qq[0] - qq[2].sin() * l0, qq[1] - qq[2].cos() * l0];
                            let (_, j) = dy.unassisted_foot(&q);
                            assert!((j[0][k] - foot[0].eps).abs() < 1e-14);
                            assert!((j[1][k] - foot[1].eps).abs() < 1e-14);
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn hand_cholesky_solves_like_nalgebra() {
        let dy = Dynamics::new(BipedParams::default());
        let mut rng = ChaCha8Rng::seed_from_u64(13);
        for mode in MODES {
            for _ in 0..100 {
                let (toes, q, qd) = random_state(&mut rng, mode);
                let t = dy.terms(mode, &toes, &q, &qd);
                let v = [1.0, -2.0, 0.5, 3.0];
                let mine = t.factor().unwrap().solve(&v);
                let reference = t
                    .d_matrix()
                    .cholesky()
                    .unwrap()
                    .solve(&nalgebra::Vector4::from_column_slice(&v));
                for i in 0..t.n {
                    assert!((mine[i] - reference[i]).abs() <= 1e-12 * reference[i].abs().max(1.0));
                }
            }
        }
    }
}
