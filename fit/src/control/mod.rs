//! Swing-leg controllers (thesis §2.3 and §2.4.1): the interlimb-coordination controller
//! (virtual constraints y = q_c − h_d(θ) with Bézier h_d, input–output linearisation and the
//! PD law of eqs. 49–51), the set-point controller (a set point along a discretised nominal
//! trajectory, eqs. 56–62, held at a fixed rate or continuous on a smooth path through it,
//! [`path`]) and the passive controller (zero torque).
//!
//! Controlled coordinates and phase variable, as in eqs. 44–45 (docs/MODEL.md):
//! AS q_c = (φ_thigh − φ_U, φ_shank − φ_thigh) (assisted hip, assisted knee flexion), θ = φ_U;
//! US q_c = φ_U − φ_A (unassisted hip), θ = φ_A; φ of a stance leg is its SLIP angle.

pub mod bezier;
pub mod path;

use crate::biped::{Factor, Mode, NQ, Terms};
use bezier::Bezier;
use serde::{Deserialize, Serialize};

/// PD gains of eq. 51: v = −(Kd/ε) ẏ − (Kp/ε²) y.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gains {
    /// Kp.
    pub kp: f64,
    /// Kd.
    pub kd: f64,
    /// ε.
    pub epsilon: f64,
}

impl Default for Gains {
    fn default() -> Self {
        Self {
            kp: 1.0,
            kd: 2.0,
            epsilon: 0.1,
        }
    }
}

/// Desired coordination pattern of one swing: one Bézier row per controlled joint in the
/// normalised phase s = (θ − θ_s)/(θ_f − θ_s) (eq. 53).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SwingPattern {
    /// Coefficients α per joint [rad] (AS: hip, knee; US: hip).
    pub coefficients: Vec<Vec<f64>>,
    /// θ_s [rad].
    pub theta_start_rad: f64,
    /// θ_f [rad].
    pub theta_end_rad: f64,
    /// Set α_0, α_1 and θ_s from the state at the start of each swing, so that y = ẏ = 0
    /// there (the orbit then does not depend on the gains).
    #[serde(default)]
    pub match_start: bool,
}

/// Why no torque could be computed.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ControlError {
    /// The decoupling matrix L_g L_f h is singular.
    #[error("singular decoupling matrix (det {det:e})")]
    SingularDecoupling {
        /// determinant
        det: f64,
    },
    /// The inertia matrix is not positive definite.
    #[error("inertia matrix not positive definite")]
    SingularInertia,
    /// θ_f = θ_s, a pattern with wrong row count, or a bad coefficient.
    #[error("invalid coordination pattern: {0}")]
    BadPattern(&'static str),
}

/// Smallest |det L_gL_f h| accepted.
pub const MIN_DECOUPLING_DET: f64 = 1e-8;

/// Controlled coordinates and phase variable of a swing domain with their derivatives.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SwingCoordinates {
    /// Number of controlled joints (AS 2, US 1).
    pub n: usize,
    /// q_c.
    pub qc: [f64; 2],
    /// q̇_c.
    pub qcd: [f64; 2],
    /// ∂q_c/∂q.
    pub jqc: [[f64; NQ]; 2],
    /// q̇ᵀ ∇²q_c q̇.
    pub qc_bias: [f64; 2],
    /// θ.
    pub theta: f64,
    /// θ̇.
    pub thetad: f64,
    /// ∂θ/∂q.
    pub jtheta: [f64; NQ],
    /// q̇ᵀ ∇²θ q̇.
    pub theta_bias: f64,
    /// Inputs driving q_c (indices into (u1, u2, u3)).
    pub inputs: [usize; 2],
}

impl SwingCoordinates {
    /// For the swing domains; `None` in double stance.
    pub fn of(t: &Terms, q: &[f64; NQ], qd: &[f64; NQ]) -> Option<Self> {
        let mut c = Self::default();
        let leg = match t.mode {
            Mode::AssistedSwing => t.stance_u?,
            Mode::UnassistedSwing => t.stance_a?,
            Mode::DoubleStance => return None,
        };
        c.theta = leg.phi;
        c.thetad = leg.phid;
        c.jtheta = [leg.jphi[0], leg.jphi[1], 0.0, 0.0];
        c.theta_bias = leg.jphid[0] * qd[0] + leg.jphid[1] * qd[1];
        match t.mode {
            Mode::AssistedSwing => {
                c.n = 2;
                c.qc = [q[2] - leg.phi, q[3] - q[2]];
                c.qcd = [qd[2] - leg.phid, qd[3] - qd[2]];
                c.jqc = [
                    [-leg.jphi[0], -leg.jphi[1], 1.0, 0.0],
                    [0.0, 0.0, -1.0, 1.0],
                ];
                c.qc_bias = [-c.theta_bias, 0.0];
                c.inputs = [0, 1];
            }
            _ => {
                c.n = 1;
                c.qc = [q[2] - leg.phi, 0.0];
                c.qcd = [qd[2] - leg.phid, 0.0];
                c.jqc = [[-leg.jphi[0], -leg.jphi[1], 1.0, 0.0], [0.0; NQ]];
                c.qc_bias = [-c.theta_bias, 0.0];
                c.inputs = [2, 0];
            }
        }
        Some(c)
    }
}

/// An output y = h(q) with ẏ, ∂h/∂q and q̇ᵀ∇²h q̇, per controlled joint.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Output {
    /// y.
    pub y: [f64; 2],
    /// ẏ.
    pub yd: [f64; 2],
    /// ∂h/∂q.
    pub jac: [[f64; NQ]; 2],
    /// q̇ᵀ ∇²h q̇.
    pub bias: [f64; 2],
}

/// Input–output linearisation (eqs. 46–49): returns u (u1, u2, u3) with
/// u_active = (L_gL_f h)⁻¹ (w − L_f²h), and det(L_gL_f h).
pub fn io_linearise(
    t: &Terms,
    f: &Factor,
    qd: &[f64; NQ],
    sc: &SwingCoordinates,
    out: &Output,
    w: &[f64; 2],
) -> Result<([f64; 3], f64), ControlError> {
    let n = t.n;
    let h = t.h(qd);
    let dinv_h = t.solve_with(f, &h);
    let mut lglf = [[0.0; 2]; 2];
    for (k, &inp) in sc.inputs.iter().enumerate().take(sc.n) {
        let col = [t.b[0][inp], t.b[1][inp], t.b[2][inp], t.b[3][inp]];
        let dinv_b = t.solve_with(f, &col);
        for i in 0..sc.n {
            lglf[i][k] = (0..n).map(|j| out.jac[i][j] * dinv_b[j]).sum();
        }
    }
    let mut lf2 = [0.0; 2];
    for i in 0..sc.n {
        lf2[i] = out.bias[i] - (0..n).map(|j| out.jac[i][j] * dinv_h[j]).sum::<f64>();
    }
    let mut u = [0.0; 3];
    let det;
    if sc.n == 2 {
        det = lglf[0][0] * lglf[1][1] - lglf[0][1] * lglf[1][0];
        if det.is_nan() || det.abs() < MIN_DECOUPLING_DET {
            return Err(ControlError::SingularDecoupling { det });
        }
        let r = [w[0] - lf2[0], w[1] - lf2[1]];
        u[sc.inputs[0]] = (lglf[1][1] * r[0] - lglf[0][1] * r[1]) / det;
        u[sc.inputs[1]] = (-lglf[1][0] * r[0] + lglf[0][0] * r[1]) / det;
    } else {
        det = lglf[0][0];
        if det.is_nan() || det.abs() < MIN_DECOUPLING_DET {
            return Err(ControlError::SingularDecoupling { det });
        }
        u[sc.inputs[0]] = (w[0] - lf2[0]) / det;
    }
    Ok((u, det))
}

/// The Bézier pattern in force during one swing (built at the start of the swing).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActiveSwing {
    /// One polynomial per controlled joint.
    pub rows: [Bezier; 2],
    /// Number of rows.
    pub n: usize,
    /// θ_s.
    pub theta_s: f64,
    /// θ_f.
    pub theta_f: f64,
}

impl ActiveSwing {
    /// From a pattern; with `match_start`, α_0, α_1 and θ_s come from the swing's first state.
    pub fn start(
        pattern: &SwingPattern,
        expected_rows: usize,
        sc: &SwingCoordinates,
    ) -> Result<Self, ControlError> {
        if pattern.coefficients.len() != expected_rows {
            return Err(ControlError::BadPattern("wrong number of Bézier rows"));
        }
        let mut rows =
            [Bezier::new(&[0.0, 0.0]).ok_or(ControlError::BadPattern("coefficients"))?; 2];
        for (i, c) in pattern.coefficients.iter().enumerate() {
            rows[i] = Bezier::new(c).ok_or(ControlError::BadPattern("degree 1..=10, finite"))?;
        }
        let theta_s = if pattern.match_start {
            sc.theta
        } else {
            pattern.theta_start_rad
        };
        let theta_f = pattern.theta_end_rad;
        let dtheta = theta_f - theta_s;
        if dtheta.is_nan() || dtheta.abs() <= 1e-9 {
            return Err(ControlError::BadPattern("theta_end equals theta_start"));
        }
        if pattern.match_start {
            for (i, row) in rows.iter_mut().enumerate().take(expected_rows) {
                let m = row.degree as f64;
                row.alpha[0] = sc.qc[i];
                // ẏ = q̇_c − b'(0) θ̇/Δθ = 0 with b'(0) = M (α1 − α0)
                row.alpha[1] = if sc.thetad.abs() > 1e-12 {
                    sc.qc[i] + sc.qcd[i] * dtheta / (m * sc.thetad)
                } else {
                    sc.qc[i]
                };
                row.refresh();
            }
        }
        Ok(Self {
            rows,
            n: expected_rows,
            theta_s,
            theta_f,
        })
    }

    /// Normalised phase s.
    pub fn phase(&self, theta: f64) -> f64 {
        (theta - self.theta_s) / (self.theta_f - self.theta_s)
    }

    /// Virtual-constraint output y = q_c − b(s(θ)) with its derivatives.
    pub fn output(&self, sc: &SwingCoordinates) -> Output {
        let dth = self.theta_f - self.theta_s;
        let s = self.phase(sc.theta);
        let sd = sc.thetad / dth;
        let mut o = Output::default();
        for i in 0..self.n {
            let (b, db, ddb) = self.rows[i].eval(s);
            o.y[i] = sc.qc[i] - b;
            o.yd[i] = sc.qcd[i] - db * sd;
            for j in 0..NQ {
                o.jac[i][j] = sc.jqc[i][j] - db / dth * sc.jtheta[j];
            }
            o.bias[i] = sc.qc_bias[i] - (ddb * sd * sd + db * sc.theta_bias / dth);
        }
        o
    }
}

/// Interlimb-coordination controller.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Coordination {
    /// Assisted swing: rows (hip, knee) against the unassisted leg angle.
    pub assisted: SwingPattern,
    /// Unassisted swing: row (hip) against the assisted leg angle.
    pub unassisted: SwingPattern,
    /// PD gains.
    #[serde(default)]
    pub gains: Gains,
    /// Optional torque limit [N m] (none: exact input–output linearisation).
    #[serde(default)]
    pub torque_limit_nm: Option<f64>,
}

/// A discretised nominal swing: q_c, q̇_c, q̈_c at N points (eq. 58).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct NominalSwing {
    /// Positions Q_d.
    pub q: Vec<[f64; 2]>,
    /// Velocities V_d.
    pub v: Vec<[f64; 2]>,
    /// Accelerations A_d.
    pub a: Vec<[f64; 2]>,
    /// The same swing as one smooth path in time, for the continuous set point
    /// ([`NominalSwing::project`]); derived from the samples, so not serialised (boxed: it
    /// is larger than the rest of the controller).
    #[serde(skip)]
    pub path: Option<Box<path::SmoothPath>>,
}

impl NominalSwing {
    /// From samples at times `t_s` of `rows` joints, with the smooth path of the continuous
    /// set point fitted to their positions and velocities (none if the times do not increase
    /// or there are fewer than two samples).
    pub fn new(
        t_s: &[f64],
        q: Vec<[f64; 2]>,
        v: Vec<[f64; 2]>,
        a: Vec<[f64; 2]>,
        rows: usize,
    ) -> Self {
        let path = path::SmoothPath::fit(t_s, &q, &v, rows).map(Box::new);
        Self { q, v, a, path }
    }

    /// The set point S_d* (eq. 59) for (q_c, q̇_c): from `from` (this swing's last set point,
    /// 0 at its start), walk forward along the path while the distance
    /// |q_c − Q_d|² + τ²|q̇_c − V_d|² falls, and stop at the first point where it no longer
    /// does. τ = ε·Kd/Kp, the time constant of the PD law's own error
    /// (v = −(Kp/ε²)(y + τẏ)). Why not the thesis's closest point in q_c over the whole path:
    /// a swing whose joint moves one way and then back passes positions twice, and the
    /// whole-path search then jumps between the two branches or sticks at the turning point.
    /// The unassisted hip of the recorded stable gait dips, rises 3 mrad and then swings
    /// forward: with the whole-path search in q_c it was held at that turning point ± 3 mrad
    /// through the whole 0.65 s swing (then a friction failure); with a forward-only search
    /// in q_c it jumped past the rise at once (the branches are 3 mrad apart, the velocities
    /// 0.1 rad/s) and swung 80 ms early. Walking along the path from the last set point in
    /// (q_c, q̇_c) follows each branch in turn: from the nominal state the first unassisted
    /// swing then stays within 0.011 rad of the recorded one (docs/scenarios.md).
    pub fn track(
        &self,
        qc: &[f64; 2],
        qcd: &[f64; 2],
        n: usize,
        tau_s: f64,
        from: usize,
    ) -> Option<usize> {
        let d = |k: usize| -> f64 {
            let (p, v) = (&self.q[k], &self.v[k]);
            (0..n)
                .map(|i| (qc[i] - p[i]).powi(2) + (tau_s * (qcd[i] - v[i])).powi(2))
                .sum()
        };
        if from >= self.q.len() {
            return None;
        }
        let mut k = from;
        while k + 1 < self.q.len() && d(k + 1) < d(k) {
            k += 1;
        }
        Some(k)
    }

    /// The continuous set point (Q_d, V_d, A_d): the point of the swing's smooth path
    /// ([`path::SmoothPath`]) nearest to (q_c, q̇_c) in the metric of [`NominalSwing::track`],
    /// over the whole swing. Stateless, so the closed-loop vector field is a function of the
    /// state alone, and smooth wherever the nearest point is unique; the velocity term keeps
    /// the two branches of a joint that turns back apart (they pass the same positions with
    /// opposite velocities). `None` without a path.
    pub fn project(&self, qc: &[f64; 2], qcd: &[f64; 2], tau_s: f64) -> Option<[[f64; 2]; 3]> {
        self.path
            .as_ref()
            .map(|p| p.nearest(&self.q, &self.v, qc, qcd, tau_s))
    }
}

/// Set-point controller: the set point along the nominal path, PD with the same gains; held at
/// `rate_hz` (`NominalSwing::track`) or continuous (`NominalSwing::project`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SetPoint {
    /// Nominal assisted swing (hip, knee).
    pub assisted: NominalSwing,
    /// Nominal unassisted swing (hip).
    pub unassisted: NominalSwing,
    /// PD gains.
    #[serde(default)]
    pub gains: Gains,
    /// Zero-order-hold rate [Hz] (a robot's servo loop: the set point and the torque are
    /// latched every 1/rate); `None`: continuous, the set point re-projected at every
    /// evaluation of the vector field ([`NominalSwing::project`]; the thesis's "at each
    /// iteration in the simulation", and the idealisation the coordination controller has).
    pub rate_hz: Option<f64>,
    /// Optional torque limit [N m].
    #[serde(default)]
    pub torque_limit_nm: Option<f64>,
    /// τ [s] of the nearest-point metric ‖q_c − Q_d‖² + τ²‖q̇_c − V_d‖² ([`Self::metric_tau_s`]).
    /// `None`: ε·Kd/Kp, the PD law's own time constant (docs/MODEL.md choice 13); towards 0
    /// the thesis's eq. 59, nearest in position alone.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub metric_tau_s: Option<f64>,
}

/// The set point's default metric τ = ε·Kd/Kp [s] (docs/MODEL.md choice 13).
pub fn default_metric_tau_s(g: &Gains) -> f64 {
    g.epsilon * g.kd / g.kp
}

/// What a set-point metric τ must be, for error messages ([`valid_metric_tau_s`]).
pub const METRIC_TAU_EXPECTED: &str = "a finite τ ≥ 0 s";

/// Check a set-point metric τ: finite and ≥ 0 [s].
pub fn valid_metric_tau_s(tau_s: f64) -> bool {
    tau_s.is_finite() && tau_s >= 0.0
}

/// Check an optional τ, the error saying what was expected and found.
pub fn check_metric_tau_s(tau_s: Option<f64>) -> Result<(), String> {
    match tau_s {
        Some(t) if !valid_metric_tau_s(t) => {
            Err(format!("expected {METRIC_TAU_EXPECTED}, found {t}"))
        }
        _ => Ok(()),
    }
}

impl SetPoint {
    /// The τ [s] the nearest point is taken with: `metric_tau_s`, or ε·Kd/Kp without one.
    pub fn metric_tau_s(&self) -> f64 {
        self.metric_tau_s
            .unwrap_or_else(|| default_metric_tau_s(&self.gains))
    }

    /// The set-point controller of a nominal gait (thesis eqs. 56–58): its recorded samples of
    /// the assisted swing (AS: hip q3, knee q4) and the unassisted swing (US: hip φ_U − φ_A),
    /// with velocities from the recorded rates and accelerations by central differences.
    /// Record the nominal run finely (e.g. `sample_period_s = 0.001`): the held controller's
    /// set point is one of these points ([`NominalSwing::track`]); the continuous one's is on
    /// the smooth path fitted to them ([`NominalSwing::project`]).
    pub fn from_nominal(
        samples: &[crate::biped::Sample],
        gains: Gains,
        rate_hz: Option<f64>,
    ) -> SetPoint {
        use crate::biped::PhaseName;
        let mk = |phase: PhaseName, assisted: bool| {
            let s: Vec<&crate::biped::Sample> =
                samples.iter().filter(|s| s.phase == phase).collect();
            let qc = |s: &crate::biped::Sample| {
                if assisted {
                    [
                        s.phi_thigh_rad - s.phi_unassisted_rad,
                        s.phi_shank_rad - s.phi_thigh_rad,
                    ]
                } else {
                    [s.phi_unassisted_rad - s.phi_thigh_rad, 0.0]
                }
            };
            let qcd = |s: &crate::biped::Sample| {
                if assisted {
                    [
                        s.phid_thigh_rad_s - s.phid_unassisted_rad_s,
                        s.phid_shank_rad_s - s.phid_thigh_rad_s,
                    ]
                } else {
                    [s.phid_unassisted_rad_s - s.phid_thigh_rad_s, 0.0]
                }
            };
            let (mut t, mut q, mut v, mut acc) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
            for k in 1..s.len().saturating_sub(1) {
                t.push(s[k].t_s);
                let dt = s[k + 1].t_s - s[k - 1].t_s;
                let (a, b) = (qcd(s[k + 1]), qcd(s[k - 1]));
                q.push(qc(s[k]));
                v.push(qcd(s[k]));
                acc.push([(a[0] - b[0]) / dt, (a[1] - b[1]) / dt]);
            }
            // the path is fitted to the kept points only, as a loaded export's is, so that
            // both give the same controller (it reaches the dropped end points by
            // extrapolation)
            NominalSwing::new(&t, q, v, acc, if assisted { 2 } else { 1 })
        };
        SetPoint {
            assisted: mk(PhaseName::AS, true),
            unassisted: mk(PhaseName::US, false),
            gains,
            rate_hz,
            torque_limit_nm: None,
            metric_tau_s: None,
        }
    }
}

/// The controller of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Controller {
    /// Zero torque.
    Passive,
    /// Interlimb coordination (§2.3).
    Coordination(Coordination),
    /// Set-point tracking (§2.4.1).
    SetPoint(SetPoint),
}

fn saturate(u: &mut [f64; 3], limit: Option<f64>) {
    if let Some(l) = limit {
        for v in u.iter_mut() {
            *v = v.clamp(-l, l);
        }
    }
}

impl Controller {
    /// Zero-order-hold period, if the controller is discontinuous.
    pub fn zoh_period(&self) -> Option<f64> {
        match self {
            Controller::SetPoint(s) => s.rate_hz.map(|r| 1.0 / r),
            _ => None,
        }
    }

    /// Build the swing's pattern at its first state (coordination only).
    pub fn start_swing(
        &self,
        t: &Terms,
        q: &[f64; NQ],
        qd: &[f64; NQ],
    ) -> Result<Option<ActiveSwing>, ControlError> {
        let Controller::Coordination(c) = self else {
            return Ok(None);
        };
        let Some(sc) = SwingCoordinates::of(t, q, qd) else {
            return Ok(None);
        };
        let (pat, rows) = match t.mode {
            Mode::AssistedSwing => (&c.assisted, 2),
            _ => (&c.unassisted, 1),
        };
        ActiveSwing::start(pat, rows, &sc).map(Some)
    }

    /// Joint torques (u1, u2, u3) and det(L_gL_f h) (1 where no output is enforced).
    /// `set_point` is the set-point controller's index along the nominal swing: the last one
    /// of this swing on entry (0 at its start), the one used on return; the other
    /// controllers leave it alone.
    pub fn torque(
        &self,
        t: &Terms,
        f: &Factor,
        q: &[f64; NQ],
        qd: &[f64; NQ],
        swing: Option<&ActiveSwing>,
        set_point: &mut usize,
    ) -> Result<([f64; 3], f64), ControlError> {
        let Some(sc) = SwingCoordinates::of(t, q, qd) else {
            return Ok(([0.0; 3], 1.0));
        };
        match self {
            Controller::Passive => Ok(([0.0; 3], 1.0)),
            Controller::Coordination(c) => {
                let Some(sw) = swing else {
                    return Err(ControlError::BadPattern("swing pattern not started"));
                };
                let o = sw.output(&sc);
                let g = c.gains;
                let mut w = [0.0; 2];
                for i in 0..sc.n {
                    w[i] = -g.kd / g.epsilon * o.yd[i] - g.kp / (g.epsilon * g.epsilon) * o.y[i];
                }
                let (mut u, det) = io_linearise(t, f, qd, &sc, &o, &w)?;
                saturate(&mut u, c.torque_limit_nm);
                Ok((u, det))
            }
            Controller::SetPoint(s) => {
                let nominal = if t.mode == Mode::AssistedSwing {
                    &s.assisted
                } else {
                    &s.unassisted
                };
                let g = s.gains;
                let tau_s = s.metric_tau_s();
                let sp =
                    match s.rate_hz {
                        Some(_) => {
                            let k = nominal
                                .track(&sc.qc, &sc.qcd, sc.n, tau_s, *set_point)
                                .ok_or(ControlError::BadPattern("empty nominal trajectory"))?;
                            *set_point = k;
                            [nominal.q[k], nominal.v[k], nominal.a[k]]
                        }
                        None => nominal.project(&sc.qc, &sc.qcd, tau_s).ok_or(
                            ControlError::BadPattern("nominal trajectory without a path"),
                        )?,
                    };
                let mut o = Output {
                    jac: sc.jqc,
                    bias: sc.qc_bias,
                    ..Default::default()
                };
                let mut w = [0.0; 2];
                for i in 0..sc.n {
                    o.y[i] = sc.qc[i] - sp[0][i];
                    o.yd[i] = sc.qcd[i] - sp[1][i];
                    w[i] = sp[2][i]
                        - g.kd / g.epsilon * o.yd[i]
                        - g.kp / (g.epsilon * g.epsilon) * o.y[i];
                }
                let (mut u, det) = io_linearise(t, f, qd, &sc, &o, &w)?;
                saturate(&mut u, s.torque_limit_nm);
                Ok((u, det))
            }
        }
    }
}

impl Coordination {
    /// A reference coordination pattern: gait "G3" of research/biped-spike.md (the prototype
    /// of this model), converted to this crate's sign conventions (angles there are measured
    /// from the downward vertical with the foot ahead positive, so hip coefficients and phase
    /// limits change sign; the knee row is unchanged). Degree 5, α_0, α_1 and θ_s matched at
    /// the start of each swing, Kp = 1, Kd = 2, ε = 0.1.
    pub fn reference() -> Self {
        Self {
            assisted: SwingPattern {
                coefficients: vec![
                    vec![0.460, 0.465, -1.119, -1.199, -0.527, -0.723],
                    vec![0.0, 0.0, 2.115, 0.816, 0.0, 0.0],
                ],
                theta_start_rad: -0.2008,
                theta_end_rad: 0.540,
                match_start: true,
            },
            unassisted: SwingPattern {
                coefficients: vec![vec![0.480, 0.457, -0.440, -0.791, -0.966, -0.516]],
                theta_start_rad: -0.1606,
                theta_end_rad: 0.1442,
                match_start: true,
            },
            gains: Gains::default(),
            torque_limit_nm: None,
        }
    }

    /// Section state (x − z_U, y, ẋ, ẏ) of G3's fixed point on S_AL in the prototype.
    pub const REFERENCE_SECTION: [f64; 4] = [-0.1968, 0.9666, 1.1589, -0.1472];
}

#[cfg(test)]
mod tests {
    use super::*;

    /// q(t) = sin(2πt), t ∈ [0, 1] at 1 ms: the joint rises to 1 at t = 0.25 and comes back.
    fn turning_path() -> NominalSwing {
        let mut n = NominalSwing::default();
        for k in 0..=1000 {
            let t = k as f64 * 1e-3;
            let w = 2.0 * std::f64::consts::PI;
            n.q.push([(w * t).sin(), 0.0]);
            n.v.push([w * (w * t).cos(), 0.0]);
            n.a.push([-w * w * (w * t).sin(), 0.0]);
        }
        n
    }

    #[test]
    fn the_set_point_walks_the_path_point_by_point() {
        // fed the path's own states in order, the set point is each point in turn, across
        // both turning points (t = 0.25 and 0.75)
        let n = turning_path();
        let mut k = 0;
        for j in 0..n.q.len() {
            k = n.track(&n.q[j], &n.v[j], 1, 0.2, k).unwrap();
            assert_eq!(k, j);
        }
    }

    #[test]
    fn the_set_point_keeps_to_its_branch_of_a_path_that_turns_back() {
        // q = sin(2π·0.2) on the way up (t = 0.2) is also q on the way down (t = 0.3): the
        // position alone cannot tell them apart, the velocity (±2π cos(0.4π)) can
        let n = turning_path();
        let up = 200;
        let down = 300;
        assert!((n.q[up][0] - n.q[down][0]).abs() < 1e-12);
        let from_start = n.track(&n.q[up], &n.v[up], 1, 0.2, 0).unwrap();
        assert_eq!(from_start, up);
        let from_past = n.track(&n.q[down], &n.v[down], 1, 0.2, 250).unwrap();
        assert_eq!(from_past, down);
        // a point already passed is not gone back to
        assert_eq!(n.track(&n.q[up], &n.v[up], 1, 0.2, 400).unwrap(), 400);
        assert_eq!(n.track(&n.q[0], &n.v[0], 1, 0.2, n.q.len()), None);
    }

    #[test]
    fn the_metric_s_tau_decides_which_branch_a_descending_state_takes() {
        // at the up-branch's position q(0.2) but descending as at t = 0.3: nearest in position
        // alone (τ = 0, the thesis's eq. 59) the walk from the start stops at t = 0.2, where the
        // position distance is 0 and then grows; with τ = 0.2 s the velocity gap keeps it
        // walking to t = 0.3, where both match
        let n = turning_path();
        let (q, v) = (n.q[200], n.v[300]);
        assert_eq!(n.track(&q, &v, 1, 0.0, 0), Some(200));
        assert_eq!(n.track(&q, &v, 1, 0.2, 0), Some(300));
        // the controller's τ: its own, else ε·Kd/Kp (default gains: 0.1 × 2 / 1 s)
        let mut sp = SetPoint {
            assisted: n.clone(),
            unassisted: n,
            gains: Gains::default(),
            rate_hz: Some(1000.0),
            torque_limit_nm: None,
            metric_tau_s: None,
        };
        assert_eq!(sp.metric_tau_s(), 0.2);
        sp.metric_tau_s = Some(0.0);
        assert_eq!(sp.metric_tau_s(), 0.0);
        assert!(!valid_metric_tau_s(-1e-3) && !valid_metric_tau_s(f64::NAN));
    }
}
