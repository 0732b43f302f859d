//! Runs of the biped: from a state on the AL section, N steps through
//! AS → AI → DS1 → UL → US → UI → DS2 → AL, with optional joint deviations at the first AL and
//! push-off impulses at UL from step K; per-sample rows, per-step records and typed failures
//! (never a panic, never a NaN in the output). Also the return map on S_AL and its fixed
//! points.

use super::dynamics::{Dynamics, Mode, NQ, Toes};
use super::impact::{as_to_ds, ds_to_as, ds_to_us, us_to_ds};
use super::params::TouchdownModel;
use super::phases::{BipedDomain, GuardKind, NX, split};
use crate::control::{ActiveSwing, ControlError, Controller, Coordination, SwingPattern};
use crate::hybrid::{
    DenseStep, DomainEnd, Dopri5, EventSettings, HybridError, Settings, run_domain,
};
use crate::poincare::{
    FixedPoint, NewtonOptions, PoincareError, fixed_point_parallel, jacobian_parallel, spectrum,
};
use serde::{Deserialize, Serialize};

/// Phase label of a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum PhaseName {
    /// Assisted-leg swing.
    AS,
    /// First double stance (after AI).
    DS1,
    /// Unassisted-leg swing.
    US,
    /// Second double stance (after UI).
    DS2,
}

/// Largest impulse a compliant touchdown may apply across the leg without the foot slipping
/// [body-weight seconds] (docs/MODEL.md, "Touchdown").
pub const COMPLIANT_SLIP_BW_S: f64 = 0.002;

/// What the first swing does when a deviation at AL puts its foot below the ground.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StartBelowGround {
    /// A toe scuff at t = 0: a foot cannot start inside the ground (default).
    #[default]
    Scuff,
    /// The foot passes up through the ground, as a swing foot with no ground contact would;
    /// its touchdown is watched once it has risen above the ground (the touchdown guard
    /// needs a positive height before it can fall through zero). The thesis's Figure 10
    /// needs this: its coordination range reaches a hip deviation of −100 %, which lays the
    /// straight assisted leg (l0) along the unassisted one (compressed to r_U < l0), so its
    /// foot starts (l0 − r_U)·cos φ_U below the ground (docs/scenarios.md).
    PassThrough,
}

/// The first AS configuration with Scenario I's deviation (thesis §2.4.2): the assisted hip
/// q3 = φ_thigh − φ_U scaled by (1 + hip_pct/100), the knee q4 = φ_shank − φ_thigh shifted
/// by knee_deg; the hip point stays where it is.
pub fn deviate(qa: &[f64; NQ], phi_u: f64, hip_pct: f64, knee_deg: f64) -> [f64; NQ] {
    let mut q = *qa;
    let (hip, knee) = (qa[2] - phi_u, qa[3] - qa[2]);
    q[2] = phi_u + hip * (1.0 + hip_pct / 100.0);
    q[3] = q[2] + knee + knee_deg.to_radians();
    q
}

/// Options of one run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunOptions {
    /// Number of steps (one step = a swing and the double stance after it).
    pub steps: usize,
    /// Integration tolerance (rtol = atol).
    pub tolerance: f64,
    /// Output sampling period [s]; 0 for no per-sample rows.
    pub sample_period_s: f64,
    /// Deviation of the assisted hip angle at the first AL, % of its nominal value.
    pub hip_deviation_pct: f64,
    /// Deviation of the assisted knee angle at the first AL [deg].
    pub knee_deviation_deg: f64,
    /// Push-off impulse at UL along the unassisted leg [body-weight seconds].
    pub push_off_bw_s: f64,
    /// If > 0: instead of a fixed period, record this many samples per phase at equal
    /// fractions of its duration, both ends included (samples then move smoothly with the
    /// gait's parameters, which gait design's finite differences need).
    pub samples_per_phase: usize,
    /// First step (0-based, counting every step) at whose UL the push-off is applied.
    pub push_off_from_step: usize,
    /// A phase longer than this is a step timeout [s].
    pub phase_timeout_s: f64,
    /// Physical contact checks (default on). Off gives the rules of the prototype in
    /// research/biped-spike.md, which its gait G3 needs: the assisted foot may dip below the
    /// ground in mid-swing (AI then needs the foot ahead of the hip and s > 0.5), touchdown
    /// impulses and stance forces are not checked for sign and friction, and a leg that lands
    /// may be pulled (spring in tension) instead of failing when it would unload at once
    /// (r̈ > 0). Falls, flight in single stance, grazing, timeouts and singular decoupling
    /// are failures either way.
    pub contact_checks: bool,
    /// A first assisted swing whose deviated foot starts below the ground: a toe scuff at
    /// t = 0, or let it pass through ([`StartBelowGround`]).
    pub start_below_ground: StartBelowGround,
    /// Without contact checks: the least phase s of the assisted swing at which its foot,
    /// ahead of the hip, falling through the ground is the touchdown AI; an earlier crossing
    /// is a dip the swing goes on from. Default [`LATE_TOUCHDOWN_PHASE`] (0.5, the
    /// prototype's rule). Gait design sets its clearance window's end, so that a dip inside
    /// the window is what the clearance constraint measures rather than a touchdown that
    /// cuts the swing short: with 0.5 the design's functions jumped where the foot crossed
    /// the ground between s = 0.5 and the window's end, and its line search stalled there
    /// (docs/RESULTS.md, "The touchdown a dip is taken for"). Unused with contact checks on,
    /// where any crossing in mid-swing is a scuff.
    pub late_touchdown_phase: f64,
}

/// The prototype's least phase of the assisted swing for AI without contact checks
/// (research/biped-spike.md), [`RunOptions::late_touchdown_phase`]'s default.
pub const LATE_TOUCHDOWN_PHASE: f64 = 0.5;

impl RunOptions {
    /// The prototype's rules (`contact_checks = false`) at tolerance 1e-12.
    pub fn prototype() -> Self {
        Self {
            tolerance: 1e-12,
            contact_checks: false,
            ..Self::default()
        }
    }
}

impl Default for RunOptions {
    fn default() -> Self {
        Self {
            steps: 2,
            tolerance: 1e-10,
            sample_period_s: 0.0,
            hip_deviation_pct: 0.0,
            knee_deviation_deg: 0.0,
            push_off_bw_s: 0.0,
            samples_per_phase: 0,
            push_off_from_step: 0,
            phase_timeout_s: 3.0,
            contact_checks: true,
            start_below_ground: StartBelowGround::default(),
            late_touchdown_phase: LATE_TOUCHDOWN_PHASE,
        }
    }
}

/// One output row.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    /// Time [s].
    pub t_s: f64,
    /// Phase.
    pub phase: PhaseName,
    /// Step index (0-based).
    pub step: usize,
    /// Hip x [m].
    pub x_hip_m: f64,
    /// Hip y [m].
    pub y_hip_m: f64,
    /// Hip ẋ [m/s].
    pub vx_hip_m_s: f64,
    /// Hip ẏ [m/s].
    pub vy_hip_m_s: f64,
    /// Unassisted leg angle φ_U [rad].
    pub phi_unassisted_rad: f64,
    /// Assisted thigh angle φ_1 [rad] (the SLIP angle in stance).
    pub phi_thigh_rad: f64,
    /// Assisted shank angle φ_2 [rad].
    pub phi_shank_rad: f64,
    /// dφ_U/dt [rad/s].
    pub phid_unassisted_rad_s: f64,
    /// dφ_1/dt [rad/s].
    pub phid_thigh_rad_s: f64,
    /// dφ_2/dt [rad/s].
    pub phid_shank_rad_s: f64,
    /// Unassisted SLIP length (stance) or l0 (swing) [m].
    pub r_unassisted_m: f64,
    /// Assisted SLIP length (stance) or hip–foot distance (swing) [m].
    pub r_assisted_m: f64,
    /// Assisted hip torque u1 [N m].
    pub u_hip_assisted_nm: f64,
    /// Assisted knee torque u2 [N m].
    pub u_knee_assisted_nm: f64,
    /// Unassisted hip torque u3 [N m].
    pub u_hip_unassisted_nm: f64,
    /// Unassisted GRF x [N].
    pub grf_unassisted_x_n: f64,
    /// Unassisted GRF y [N].
    pub grf_unassisted_y_n: f64,
    /// Assisted GRF x [N].
    pub grf_assisted_x_n: f64,
    /// Assisted GRF y [N].
    pub grf_assisted_y_n: f64,
    /// Unassisted GRF x [BW].
    pub grf_unassisted_x_bw: f64,
    /// Unassisted GRF y [BW].
    pub grf_unassisted_y_bw: f64,
    /// Assisted GRF x [BW].
    pub grf_assisted_x_bw: f64,
    /// Assisted GRF y [BW].
    pub grf_assisted_y_bw: f64,
    /// Total mechanical energy [J].
    pub energy_total_j: f64,
    /// Kinetic energy [J].
    pub energy_kinetic_j: f64,
    /// Gravitational energy [J].
    pub energy_gravity_j: f64,
    /// Spring energy [J].
    pub energy_spring_j: f64,
    /// Work of the joint torques since the start, ∫ q̇ᵀBu dt [J].
    pub work_joints_j: f64,
}

/// One step's summary.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StepRecord {
    /// Step index.
    pub step: usize,
    /// Which leg swung.
    pub swing_leg_assisted: bool,
    /// Swing start to the next liftoff [s].
    pub step_time_s: f64,
    /// Double-stance time at the end of the step [s].
    pub double_stance_s: f64,
    /// Toe-to-toe distance at touchdown [m].
    pub step_length_m: f64,
    /// Hip displacement / step time [m/s].
    pub speed_m_s: f64,
    /// 60 / step time [steps/min].
    pub cadence_steps_min: f64,
    /// Peak |u1| [N m].
    pub peak_u_hip_assisted_nm: f64,
    /// Peak |u2| [N m].
    pub peak_u_knee_assisted_nm: f64,
    /// Peak |u3| [N m].
    pub peak_u_hip_unassisted_nm: f64,
    /// Kinetic energy lost at the touchdown impact [J].
    pub impact_loss_j: f64,
    /// Push-off impulse applied at this step's UL [N s].
    pub push_off_ns: f64,
    /// Actuation effort Σ∫u² dt over the step [N² m² s] (the design cost's integrand, eq. 55).
    pub effort_nm2_s: f64,
    /// Touchdown of this step (flat fields so the steps stay one table row; see [`Touchdown`]).
    pub touchdown_foot_vy_m_s: f64,
    /// Knee flexion at touchdown [deg].
    pub touchdown_knee_deg: f64,
    /// Ground impulse on the landing foot, forward [N s].
    pub touchdown_impulse_x_n_s: f64,
    /// Ground impulse on the landing foot, up [N s].
    pub touchdown_impulse_y_n_s: f64,
    /// ṙ of the landing leg right after the impact [m/s].
    pub touchdown_leading_leg_rd_m_s: f64,
    /// r̈ of the landing leg right after the impact [m/s²].
    pub touchdown_leading_leg_rdd_m_s2: f64,
    /// Compression l0 − r of the landing leg right after the impact [m].
    pub touchdown_leading_leg_compression_m: f64,
    /// Vertical GRF of the trailing leg right after the impact [N].
    pub touchdown_trailing_grf_y_n: f64,
    /// Normalised phase s = (θ − θ_s)/(θ_f − θ_s) of the swing's pattern at touchdown (the
    /// thesis's s = 1 at the end of single support, eq. 53); none without a coordination
    /// pattern.
    pub touchdown_phase_s: Option<f64>,
}

impl StepRecord {
    /// The touchdown fields as one value.
    pub fn touchdown(&self) -> Touchdown {
        Touchdown {
            foot_vy_m_s: self.touchdown_foot_vy_m_s,
            knee_deg: self.touchdown_knee_deg,
            impulse_n_s: [self.touchdown_impulse_x_n_s, self.touchdown_impulse_y_n_s],
            leading_leg_rd_m_s: self.touchdown_leading_leg_rd_m_s,
            leading_leg_rdd_m_s2: self.touchdown_leading_leg_rdd_m_s2,
            leading_leg_compression_m: self.touchdown_leading_leg_compression_m,
            trailing_grf_y_n: self.touchdown_trailing_grf_y_n,
        }
    }
}

/// The state around a touchdown impact.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Touchdown {
    /// Vertical foot velocity just before the impact [m/s] (negative: descending).
    pub foot_vy_m_s: f64,
    /// Knee flexion at touchdown [deg] (0 for the kneeless unassisted leg).
    pub knee_deg: f64,
    /// Impulse of the ground on the landing foot (x, y) [N s].
    pub impulse_n_s: [f64; 2],
    /// ṙ of the landing leg right after the impact [m/s] (0 after a rigid touchdown of a
    /// straight leg; < 0, compressing, after a compliant one).
    pub leading_leg_rd_m_s: f64,
    /// r̈ of the landing leg right after the impact [m/s²]; < 0 means it starts to load.
    pub leading_leg_rdd_m_s2: f64,
    /// Compression l0 − r of the landing leg right after the impact [m]: > 0 when a leg
    /// landing with a bent knee starts its spring at the shorter hip–foot distance (the
    /// thesis's map Γ), which then carries k·(l0 − r) at once.
    pub leading_leg_compression_m: f64,
    /// Vertical GRF of the trailing leg right after the impact [N].
    pub trailing_grf_y_n: f64,
}

impl Touchdown {
    /// Whether the landing leg starts to carry load: its spring starts compressed (a
    /// bent-knee landing), it compresses (ṙ < 0), or it is at rest along its axis and
    /// accelerates into compression (r̈ ≤ 0). A compressed leg that then extends back to l0
    /// during the double stance is caught there, as flight.
    pub fn leg_loads(&self) -> bool {
        const RD_EPS: f64 = 1e-9;
        const COMPRESSION_EPS_M: f64 = 1e-9;
        self.leading_leg_compression_m > COMPRESSION_EPS_M
            || self.leading_leg_rd_m_s < -RD_EPS
            || (self.leading_leg_rd_m_s <= RD_EPS && self.leading_leg_rdd_m_s2 <= 0.0)
    }
}

fn touchdown_record(
    dom: &BipedDomain,
    y: &[f64; NX],
    foot_jac: &[[f64; NQ]; 2],
    qd_minus: &[f64; NQ],
    knee_deg: f64,
    impulse: [f64; 2],
) -> Touchdown {
    let vy: f64 = (0..NQ).map(|i| foot_jac[1][i] * qd_minus[i]).sum();
    let ev = dom.eval(y);
    let trailing = dom.grf(&ev, y, dom.trailing_unassisted).unwrap_or([0.0; 2]);
    let leading = if dom.trailing_unassisted {
        ev.terms.stance_a
    } else {
        ev.terms.stance_u
    };
    Touchdown {
        foot_vy_m_s: vy,
        knee_deg,
        impulse_n_s: impulse,
        leading_leg_rd_m_s: leading.map_or(0.0, |l| l.rd),
        leading_leg_rdd_m_s2: dom.leading_leg_acceleration(y),
        leading_leg_compression_m: leading.map_or(0.0, |l| dom.dy.params.rest_length_m - l.r),
        trailing_grf_y_n: trailing[1],
    }
}

/// What went wrong.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum FailureKind {
    /// Hip below the fall height.
    Fall,
    /// Normal GRF of a stance leg (or a normal impact impulse) below zero.
    NegativeNormalGrf {
        /// leg
        unassisted: bool,
    },
    /// Tangential force (or impulse) outside the friction cone.
    FrictionViolated {
        /// leg
        unassisted: bool,
    },
    /// A stance leg reached l0 outside its liftoff event (flight).
    Flight {
        /// leg
        unassisted: bool,
    },
    /// The assisted foot touched the ground behind the hip, or started below it.
    ToeScuff,
    /// A guard was crossed tangentially.
    GrazingEvent,
    /// Two events at once.
    SimultaneousEvents,
    /// A phase exceeded the timeout.
    StepTimeout,
    /// L_gL_f h singular.
    SingularDecoupling,
    /// The controller's pattern is unusable.
    BadController,
    /// The start state is not on S_AL or not well posed.
    BadInitialState,
    /// The integrator failed (step underflow, non-finite state).
    Integration,
    /// The impact system was singular.
    SingularImpact,
}

/// A typed failure with where it happened.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, thiserror::Error)]
#[error("{}", self.describe())]
pub struct Failure {
    /// What.
    pub kind: FailureKind,
    /// Step index.
    pub step: usize,
    /// Time [s].
    pub t_s: f64,
    /// Phase.
    pub phase: PhaseName,
}

impl Failure {
    /// One line: kind (with the leg where it matters), phase, step (0-based) and time, e.g.
    /// "Flight (assisted leg) in US of step 3 at t = 1.6463 s".
    pub fn describe(&self) -> String {
        let leg = |unassisted: bool| if unassisted { "unassisted" } else { "assisted" };
        let kind = match self.kind {
            FailureKind::NegativeNormalGrf { unassisted } => {
                format!("NegativeNormalGrf ({} leg)", leg(unassisted))
            }
            FailureKind::FrictionViolated { unassisted } => {
                format!("FrictionViolated ({} leg)", leg(unassisted))
            }
            FailureKind::Flight { unassisted } => format!("Flight ({} leg)", leg(unassisted)),
            k => format!("{k:?}"),
        };
        format!(
            "{kind} in {:?} of step {} at t = {:.4} s",
            self.phase, self.step, self.t_s
        )
    }
}

/// Everything a run produced.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RunResult {
    /// Per-sample rows.
    pub samples: Vec<Sample>,
    /// Per-step records.
    pub steps: Vec<StepRecord>,
    /// The failure that ended the run, if any.
    pub failure: Option<Failure>,
    /// Section coordinates (x − z_U, y, ẋ, ẏ) at every AL reached.
    pub sections: Vec<[f64; 4]>,
    /// Swing patterns in force, in order.
    pub swings: Vec<ActiveSwing>,
    /// Time of the last event reached [s].
    pub end_time_s: f64,
    /// Guard value at every located terminal event (≈ 0).
    pub event_residuals: Vec<f64>,
}

/// Simulator: borrows the immutable model and controller.
#[derive(Debug, Clone, Copy)]
pub struct Simulator<'a> {
    /// Model.
    pub dy: &'a Dynamics,
    /// Controller.
    pub ctrl: &'a Controller,
    /// Options.
    pub opts: RunOptions,
}

struct Recorder {
    samples: Vec<Sample>,
    next_sample: f64,
    peaks: [f64; 3],
    phase: PhaseName,
    step: usize,
    period: f64,
    bw: f64,
    events: Vec<f64>,
    per_phase: usize,
    dense: Vec<DenseStep<NX>>,
}

impl Recorder {
    /// Per-phase sampling: the phase [t0, te] at `per_phase` equal fractions.
    fn flush_phase(&mut self, dom: &BipedDomain, t0: f64, te: f64) {
        let n = self.per_phase;
        let mut k = 0;
        for i in 0..n {
            let t = if n == 1 {
                te
            } else {
                t0 + (te - t0) * i as f64 / (n - 1) as f64
            };
            while k + 1 < self.dense.len() && self.dense[k].t1() < t {
                k += 1;
            }
            if let Some(d) = self.dense.get(k) {
                let y = d.eval(t.clamp(d.t0, d.t1()));
                let s = sample(dom, &y, t, self.phase, self.step, self.bw);
                self.samples.push(s);
            }
        }
        self.dense.clear();
    }

    fn observe(&mut self, dom: &BipedDomain, d: &DenseStep<NX>, t_stop: f64) {
        // peaks at the end of every accepted step (the evaluation there is cached)
        {
            let y = if t_stop >= d.t1() {
                d.y1()
            } else {
                d.eval(t_stop)
            };
            let ev = dom.eval(&y);
            for i in 0..3 {
                self.peaks[i] = self.peaks[i].max(ev.u[i].abs());
            }
        }
        if self.per_phase > 0 {
            self.dense.push(*d);
            return;
        }
        if self.period <= 0.0 {
            return;
        }
        while self.next_sample <= t_stop {
            let y = d.eval(self.next_sample);
            let s = sample(dom, &y, self.next_sample, self.phase, self.step, self.bw);
            self.samples.push(s);
            self.next_sample += self.period;
        }
    }
}

fn finite_or_zero(v: f64) -> f64 {
    if v.is_finite() { v } else { 0.0 }
}

/// One output row from a domain state.
pub fn sample(
    dom: &BipedDomain,
    y: &[f64; NX],
    t: f64,
    phase: PhaseName,
    step: usize,
    bw: f64,
) -> Sample {
    let (q, qd) = split(y);
    let ev = dom.eval(y);
    let tm = &ev.terms;
    let l0 = dom.dy.params.rest_length_m;
    let (su, sa) = (tm.stance_u, tm.stance_a);
    let (pu, pud, ru) = match dom.mode {
        Mode::UnassistedSwing => (q[2], qd[2], l0),
        _ => su.map_or((0.0, 0.0, l0), |l| (l.phi, l.phid, l.r)),
    };
    let (p1, p2, p1d, p2d, ra) = match dom.mode {
        Mode::AssistedSwing => {
            let f = dom.dy.assisted_foot(&q).0;
            (q[2], q[3], qd[2], qd[3], (q[0] - f[0]).hypot(q[1] - f[1]))
        }
        _ => sa.map_or((0.0, 0.0, 0.0, 0.0, l0), |l| {
            (l.phi, l.phi, l.phid, l.phid, l.r)
        }),
    };
    let gu = dom.grf(&ev, y, true).unwrap_or([0.0; 2]);
    let ga = dom.grf(&ev, y, false).unwrap_or([0.0; 2]);
    let f = finite_or_zero;
    Sample {
        t_s: t,
        phase,
        step,
        x_hip_m: f(q[0]),
        y_hip_m: f(q[1]),
        vx_hip_m_s: f(qd[0]),
        vy_hip_m_s: f(qd[1]),
        phi_unassisted_rad: f(pu),
        phi_thigh_rad: f(p1),
        phi_shank_rad: f(p2),
        phid_unassisted_rad_s: f(pud),
        phid_thigh_rad_s: f(p1d),
        phid_shank_rad_s: f(p2d),
        r_unassisted_m: f(ru),
        r_assisted_m: f(ra),
        u_hip_assisted_nm: f(ev.u[0]),
        u_knee_assisted_nm: f(ev.u[1]),
        u_hip_unassisted_nm: f(ev.u[2]),
        grf_unassisted_x_n: f(gu[0]),
        grf_unassisted_y_n: f(gu[1]),
        grf_assisted_x_n: f(ga[0]),
        grf_assisted_y_n: f(ga[1]),
        grf_unassisted_x_bw: f(gu[0] / bw),
        grf_unassisted_y_bw: f(gu[1] / bw),
        grf_assisted_x_bw: f(ga[0] / bw),
        grf_assisted_y_bw: f(ga[1] / bw),
        energy_total_j: f(tm.energy()),
        energy_kinetic_j: f(tm.kinetic),
        energy_gravity_j: f(tm.gravity_energy),
        energy_spring_j: f(tm.spring_energy),
        work_joints_j: f(y[2 * NQ]),
    }
}

fn kind_of_guard(k: GuardKind) -> FailureKind {
    match k {
        GuardKind::Fall => FailureKind::Fall,
        GuardKind::Flight { unassisted } => FailureKind::Flight { unassisted },
        GuardKind::NegativeGrf { unassisted } => FailureKind::NegativeNormalGrf { unassisted },
        GuardKind::Friction { unassisted } => FailureKind::FrictionViolated { unassisted },
        GuardKind::Decoupling => FailureKind::SingularDecoupling,
        GuardKind::Touchdown | GuardKind::Liftoff => FailureKind::Integration,
    }
}

fn kind_of_hybrid(e: HybridError, held: Option<ControlError>) -> FailureKind {
    match e {
        HybridError::SampleFailed { .. } => {
            held.map_or(FailureKind::BadController, kind_of_control)
        }
        HybridError::Grazing { .. } => FailureKind::GrazingEvent,
        HybridError::Simultaneous { .. } => FailureKind::SimultaneousEvents,
        HybridError::Integration(_) => FailureKind::Integration,
    }
}

fn kind_of_control(e: ControlError) -> FailureKind {
    match e {
        ControlError::SingularDecoupling { .. } => FailureKind::SingularDecoupling,
        _ => FailureKind::BadController,
    }
}

/// The state of a phase end.
struct PhaseOut {
    t: f64,
    y: [f64; NX],
}

impl<'a> Simulator<'a> {
    /// The contact checks on a touchdown's foot impulse (tangential, normal): a pulling
    /// (negative) normal impulse, or one outside the friction cone. `None` when the checks are
    /// off or the impulse is admissible.
    fn impulse_violation(&self, impulse: [f64; 2], unassisted: bool) -> Option<FailureKind> {
        if !self.opts.contact_checks {
            return None;
        }
        if self.dy.params.touchdown == TouchdownModel::Compliant {
            // Only the across-leg part is impulsive, and a cone cannot hold a nearly
            // horizontal impulse: a compliant landing must arrive with (almost) no foot
            // velocity across the leg; up to COMPLIANT_SLIP_BW_S is taken up by the sole.
            let bw = self.dy.params.body_weight();
            return (impulse[0].hypot(impulse[1]) > COMPLIANT_SLIP_BW_S * bw)
                .then_some(FailureKind::FrictionViolated { unassisted });
        }
        if impulse[1] < 0.0 {
            Some(FailureKind::NegativeNormalGrf { unassisted })
        } else if impulse[0].abs() > self.dy.params.friction_mu * impulse[1] {
            Some(FailureKind::FrictionViolated { unassisted })
        } else {
            None
        }
    }

    /// The double-stance domain after a touchdown (`trailing_unassisted`: DS1).
    fn double_stance(&self, toes: Toes, trailing_unassisted: bool) -> BipedDomain<'a> {
        BipedDomain {
            dy: self.dy,
            mode: Mode::DoubleStance,
            toes,
            ctrl: self.ctrl,
            swing: None,
            trailing_unassisted,
            held: [0.0; 3],
            held_error: None,
            set_point: 0,
            cache: Default::default(),
            contact_checks: self.opts.contact_checks,
            late_touchdown_phase: self.opts.late_touchdown_phase,
        }
    }

    /// New simulator.
    pub fn new(dy: &'a Dynamics, ctrl: &'a Controller, opts: RunOptions) -> Self {
        Self { dy, ctrl, opts }
    }

    #[allow(clippy::too_many_arguments)]
    fn phase(
        &self,
        solver: &mut Dopri5,
        dom: &mut BipedDomain<'a>,
        rec: &mut Recorder,
        t0: f64,
        y0: &[f64; NX],
        name: PhaseName,
        step: usize,
        terminal: GuardKind,
    ) -> Result<PhaseOut, Failure> {
        let fail = |kind, t| Failure {
            kind,
            step,
            t_s: t,
            phase: name,
        };
        rec.phase = name;
        rec.step = step;
        rec.dense.clear();
        // a controller that cannot compute a torque at all (a bad pattern, a set point
        // without a nominal path) fails at the phase's start; the decoupling guard, which
        // watches a sign change, would never see it (a held controller fails at its first
        // sample instead)
        if self.ctrl.zoh_period().is_none()
            && let Some(e) = dom.eval(y0).control_error
            && !matches!(e, ControlError::SingularDecoupling { .. })
        {
            return Err(fail(kind_of_control(e), t0));
        }
        let ev = EventSettings::default();
        let end = run_domain(
            dom,
            solver,
            &ev,
            t0,
            y0,
            t0 + self.opts.phase_timeout_s,
            &mut |d, s, t| rec.observe(d, s, t),
        )
        .map_err(|e| {
            let t = match e {
                HybridError::SampleFailed { t }
                | HybridError::Grazing { t, .. }
                | HybridError::Simultaneous { t, .. } => t,
                HybridError::Integration(ref e) => e.time(),
            };
            fail(kind_of_hybrid(e, dom.held_error), t)
        })?;
        match end {
            DomainEnd::TimeLimit { t, .. } => Err(fail(FailureKind::StepTimeout, t)),
            DomainEnd::Event(e) => {
                let k = dom.guard_kind(e.guard);
                rec.events.push(e.value);
                if k == terminal {
                    if rec.per_phase > 0 {
                        rec.flush_phase(dom, t0, e.t);
                    }
                    Ok(PhaseOut { t: e.t, y: e.y })
                } else {
                    Err(fail(kind_of_guard(k), e.t))
                }
            }
        }
    }

    /// Run from section state `s` = (x − z_U, y, ẋ, ẏ) on S_AL (the assisted toe is where
    /// the assisted leg has length l0 behind the hip).
    pub fn run(&self, s: &[f64; 4]) -> RunResult {
        let mut out = RunResult::default();
        let p = &self.dy.params;
        let bw = p.body_weight();
        let mut rec = Recorder {
            samples: Vec::new(),
            next_sample: 0.0,
            peaks: [0.0; 3],
            phase: PhaseName::AS,
            step: 0,
            period: self.opts.sample_period_s,
            bw,
            events: Vec::new(),
            per_phase: self.opts.samples_per_phase,
            dense: Vec::new(),
        };
        let result = self.run_inner(s, &mut rec, &mut out);
        out.samples = rec.samples;
        out.event_residuals = rec.events;
        if let Err(f) = result {
            out.failure = Some(f);
        }
        out
    }

    fn run_inner(
        &self,
        s: &[f64; 4],
        rec: &mut Recorder,
        out: &mut RunResult,
    ) -> Result<(), Failure> {
        let p = &self.dy.params;
        let l0 = p.rest_length_m;
        let mut solver = Dopri5::new(Settings::with_tol(self.opts.tolerance));
        let bad = |t| Failure {
            kind: FailureKind::BadInitialState,
            step: 0,
            t_s: t,
            phase: PhaseName::AS,
        };
        if !(s.iter().all(|v| v.is_finite()) && s[1] > 0.0 && s[1] < l0) {
            return Err(bad(0.0));
        }
        let mut toes = Toes {
            unassisted: 0.0,
            assisted: s[0] - (l0 * l0 - s[1] * s[1]).sqrt(),
        };
        if toes.assisted >= toes.unassisted {
            return Err(bad(0.0));
        }
        let mut q = [s[0], s[1], 0.0, 0.0];
        let mut qd = [s[2], s[3], 0.0, 0.0];
        let mut t = 0.0;
        let mut extra = [0.0; 2];
        let mut effort_at_step_start = 0.0;
        let mut step = 0usize;
        let pack = |q: &[f64; NQ], qd: &[f64; NQ], extra: &[f64; 2]| {
            let mut y = [0.0; NX];
            y[..NQ].copy_from_slice(q);
            y[NQ..2 * NQ].copy_from_slice(qd);
            y[2 * NQ] = extra[0];
            y[2 * NQ + 1] = extra[1];
            y
        };
        while step < self.opts.steps {
            // ---- AL → AS
            let t_step = t;
            let x_step = q[0];
            let (mut qa, qda) = ds_to_as(self.dy, &toes, &q, &qd);
            if step == 0 {
                let phi_u = self
                    .dy
                    .terms(Mode::DoubleStance, &toes, &q, &qd)
                    .stance_u
                    .map_or(0.0, |l| l.phi);
                qa = deviate(
                    &qa,
                    phi_u,
                    self.opts.hip_deviation_pct,
                    self.opts.knee_deviation_deg,
                );
                if self.dy.assisted_foot(&qa).0[1] < -1e-12
                    && self.opts.start_below_ground == StartBelowGround::Scuff
                {
                    return Err(Failure {
                        kind: FailureKind::ToeScuff,
                        step,
                        t_s: t,
                        phase: PhaseName::AS,
                    });
                }
            }
            let fail_at = |kind, t, phase| Failure {
                kind,
                step,
                t_s: t,
                phase,
            };
            let terms = self.dy.terms(Mode::AssistedSwing, &toes, &qa, &qda);
            let swing = self
                .ctrl
                .start_swing(&terms, &qa, &qda)
                .map_err(|e| fail_at(kind_of_control(e), t, PhaseName::AS))?;
            if let Some(sw) = swing {
                out.swings.push(sw);
            }
            let mut dom = BipedDomain {
                dy: self.dy,
                mode: Mode::AssistedSwing,
                toes,
                ctrl: self.ctrl,
                swing,
                trailing_unassisted: true,
                held: [0.0; 3],
                held_error: None,
                set_point: 0,
                cache: Default::default(),
                contact_checks: self.opts.contact_checks,
                late_touchdown_phase: self.opts.late_touchdown_phase,
            };
            rec.peaks = [0.0; 3];
            let ai = self.phase(
                &mut solver,
                &mut dom,
                rec,
                t,
                &pack(&qa, &qda, &extra),
                PhaseName::AS,
                step,
                GuardKind::Touchdown,
            )?;
            let (q1, qd1) = split(&ai.y);
            extra = [ai.y[2 * NQ], ai.y[2 * NQ + 1]];
            // θ = φ_U, the unassisted stance leg's angle atan2(x − z_U, y)
            let phase_a = dom
                .swing
                .as_ref()
                .map(|sw| sw.phase((q1[0] - toes.unassisted).atan2(q1[1])));
            let (foot, foot_jac) = self.dy.assisted_foot(&q1);
            if foot[0] <= q1[0] {
                return Err(fail_at(FailureKind::ToeScuff, ai.t, PhaseName::AS));
            }
            let imp = self.dy.assisted_impact(&toes, &q1, &qd1).ok_or(fail_at(
                FailureKind::SingularImpact,
                ai.t,
                PhaseName::AS,
            ))?;
            if let Some(kind) = self.impulse_violation(imp.foot_impulse, false) {
                return Err(fail_at(kind, ai.t, PhaseName::AS));
            }
            let (toes1, qds, qdds) = as_to_ds(&toes, &q1, &imp.qd_plus, foot[0]);
            toes = toes1;
            let mut dom = self.double_stance(toes, true);
            let td_a = touchdown_record(
                &dom,
                &pack(&qds, &qdds, &extra),
                &foot_jac,
                &qd1,
                (q1[3] - q1[2]).to_degrees(),
                imp.foot_impulse,
            );
            if self.opts.contact_checks && !td_a.leg_loads() {
                return Err(fail_at(
                    FailureKind::Flight { unassisted: false },
                    ai.t,
                    PhaseName::DS1,
                ));
            }
            let ul = self.phase(
                &mut solver,
                &mut dom,
                rec,
                ai.t,
                &pack(&qds, &qdds, &extra),
                PhaseName::DS1,
                step,
                GuardKind::Liftoff,
            )?;
            let (q2, qd2) = split(&ul.y);
            extra = [ul.y[2 * NQ], ul.y[2 * NQ + 1]];
            let (qu, mut qdu) = ds_to_us(self.dy, &toes, &q2, &qd2);
            let mut push = 0.0;
            if self.opts.push_off_bw_s > 0.0 && step >= self.opts.push_off_from_step {
                push = self.opts.push_off_bw_s * p.body_weight();
                qdu = self
                    .dy
                    .push_off(&toes, &qu, &qdu, push)
                    .ok_or(fail_at(FailureKind::SingularImpact, ul.t, PhaseName::DS1))?
                    .0;
            }
            let dt = ul.t - t_step;
            out.steps.push(StepRecord {
                step,
                swing_leg_assisted: true,
                step_time_s: dt,
                double_stance_s: ul.t - ai.t,
                step_length_m: toes.assisted - toes.unassisted,
                speed_m_s: (q2[0] - x_step) / dt,
                cadence_steps_min: 60.0 / dt,
                peak_u_hip_assisted_nm: rec.peaks[0],
                peak_u_knee_assisted_nm: rec.peaks[1],
                peak_u_hip_unassisted_nm: rec.peaks[2],
                impact_loss_j: imp.kinetic_before - imp.kinetic_after,
                push_off_ns: push,
                effort_nm2_s: ul.y[2 * NQ + 1] - effort_at_step_start,
                touchdown_foot_vy_m_s: td_a.foot_vy_m_s,
                touchdown_knee_deg: td_a.knee_deg,
                touchdown_impulse_x_n_s: td_a.impulse_n_s[0],
                touchdown_impulse_y_n_s: td_a.impulse_n_s[1],
                touchdown_leading_leg_rd_m_s: td_a.leading_leg_rd_m_s,
                touchdown_leading_leg_rdd_m_s2: td_a.leading_leg_rdd_m_s2,
                touchdown_leading_leg_compression_m: td_a.leading_leg_compression_m,
                touchdown_trailing_grf_y_n: td_a.trailing_grf_y_n,
                touchdown_phase_s: phase_a,
            });
            effort_at_step_start = ul.y[2 * NQ + 1];
            t = ul.t;
            out.end_time_s = t;
            step += 1;
            if step >= self.opts.steps {
                break;
            }
            // ---- UL → US
            let t_step = t;
            let x_step = qu[0];
            let fail_at = |kind, t, phase| Failure {
                kind,
                step,
                t_s: t,
                phase,
            };
            let terms = self.dy.terms(Mode::UnassistedSwing, &toes, &qu, &qdu);
            let swing = self
                .ctrl
                .start_swing(&terms, &qu, &qdu)
                .map_err(|e| fail_at(kind_of_control(e), t, PhaseName::US))?;
            if let Some(sw) = swing {
                out.swings.push(sw);
            }
            let mut dom = BipedDomain {
                dy: self.dy,
                mode: Mode::UnassistedSwing,
                toes,
                ctrl: self.ctrl,
                swing,
                trailing_unassisted: false,
                held: [0.0; 3],
                held_error: None,
                set_point: 0,
                cache: Default::default(),
                contact_checks: self.opts.contact_checks,
                late_touchdown_phase: self.opts.late_touchdown_phase,
            };
            rec.peaks = [0.0; 3];
            let ui = self.phase(
                &mut solver,
                &mut dom,
                rec,
                t,
                &pack(&qu, &qdu, &extra),
                PhaseName::US,
                step,
                GuardKind::Touchdown,
            )?;
            let (q3, qd3) = split(&ui.y);
            extra = [ui.y[2 * NQ], ui.y[2 * NQ + 1]];
            // θ = φ_A, the assisted stance leg's angle
            let phase_u = dom
                .swing
                .as_ref()
                .map(|sw| sw.phase((q3[0] - toes.assisted).atan2(q3[1])));
            let (foot, foot_jac) = self.dy.unassisted_foot(&q3);
            let imp = self.dy.unassisted_impact(&toes, &q3, &qd3).ok_or(fail_at(
                FailureKind::SingularImpact,
                ui.t,
                PhaseName::US,
            ))?;
            if let Some(kind) = self.impulse_violation(imp.foot_impulse, true) {
                return Err(fail_at(kind, ui.t, PhaseName::US));
            }
            let (toes2, qds, qdds) = us_to_ds(&toes, &q3, &imp.qd_plus, foot[0]);
            toes = toes2;
            let mut dom = self.double_stance(toes, false);
            let td_u = touchdown_record(
                &dom,
                &pack(&qds, &qdds, &extra),
                &foot_jac,
                &qd3,
                0.0,
                imp.foot_impulse,
            );
            if self.opts.contact_checks && !td_u.leg_loads() {
                return Err(fail_at(
                    FailureKind::Flight { unassisted: true },
                    ui.t,
                    PhaseName::DS2,
                ));
            }
            let al = self.phase(
                &mut solver,
                &mut dom,
                rec,
                ui.t,
                &pack(&qds, &qdds, &extra),
                PhaseName::DS2,
                step,
                GuardKind::Liftoff,
            )?;
            let (q4, qd4) = split(&al.y);
            extra = [al.y[2 * NQ], al.y[2 * NQ + 1]];
            let dt = al.t - t_step;
            out.steps.push(StepRecord {
                step,
                swing_leg_assisted: false,
                step_time_s: dt,
                double_stance_s: al.t - ui.t,
                step_length_m: toes.unassisted - toes.assisted,
                speed_m_s: (q4[0] - x_step) / dt,
                cadence_steps_min: 60.0 / dt,
                peak_u_hip_assisted_nm: rec.peaks[0],
                peak_u_knee_assisted_nm: rec.peaks[1],
                peak_u_hip_unassisted_nm: rec.peaks[2],
                impact_loss_j: imp.kinetic_before - imp.kinetic_after,
                push_off_ns: 0.0,
                effort_nm2_s: al.y[2 * NQ + 1] - effort_at_step_start,
                touchdown_foot_vy_m_s: td_u.foot_vy_m_s,
                touchdown_knee_deg: td_u.knee_deg,
                touchdown_impulse_x_n_s: td_u.impulse_n_s[0],
                touchdown_impulse_y_n_s: td_u.impulse_n_s[1],
                touchdown_leading_leg_rd_m_s: td_u.leading_leg_rd_m_s,
                touchdown_leading_leg_rdd_m_s2: td_u.leading_leg_rdd_m_s2,
                touchdown_leading_leg_compression_m: td_u.leading_leg_compression_m,
                touchdown_trailing_grf_y_n: td_u.trailing_grf_y_n,
                touchdown_phase_s: phase_u,
            });
            effort_at_step_start = al.y[2 * NQ + 1];
            out.sections
                .push([q4[0] - toes.unassisted, q4[1], qd4[0], qd4[1]]);
            q = q4;
            qd = qd4;
            t = al.t;
            out.end_time_s = t;
            step += 1;
        }
        Ok(())
    }

    /// Return map P on S_AL: one gait cycle (two steps) from section coordinates
    /// (x − z_U, y, ẋ, ẏ).
    pub fn return_map(&self, s: &[f64]) -> Result<Vec<f64>, Failure> {
        let sim = Simulator {
            opts: RunOptions {
                steps: 2,
                sample_period_s: 0.0,
                hip_deviation_pct: 0.0,
                knee_deviation_deg: 0.0,
                ..self.opts
            },
            ..*self
        };
        let r = sim.run(&[s[0], s[1], s[2], s[3]]);
        if let Some(f) = r.failure {
            return Err(f);
        }
        r.sections.last().map(|v| v.to_vec()).ok_or(Failure {
            kind: FailureKind::Integration,
            step: 0,
            t_s: r.end_time_s,
            phase: PhaseName::DS2,
        })
    }
}

/// The coordination controller with the patterns of a run frozen (no re-matching of α_0, α_1
/// and θ_s), for Poincaré Jacobians.
pub fn freeze(c: &Coordination, swings: &[ActiveSwing]) -> Option<Controller> {
    let a = swings.first()?;
    let u = swings.get(1)?;
    let pat = |s: &ActiveSwing| SwingPattern {
        coefficients: (0..s.n)
            .map(|i| s.rows[i].coefficients().to_vec())
            .collect(),
        theta_start_rad: s.theta_s,
        theta_end_rad: s.theta_f,
        match_start: false,
    };
    Some(Controller::Coordination(Coordination {
        assisted: pat(a),
        unassisted: pat(u),
        ..c.clone()
    }))
}

/// Fixed point of the return map with the spectrum of its Jacobian. With a coordination
/// controller that re-matches its patterns, the Jacobian is taken with the patterns frozen at
/// the fixed point (the controller a device would run).
pub fn biped_fixed_point(
    dy: &Dynamics,
    ctrl: &Controller,
    opts: RunOptions,
    guess: &[f64; 4],
    newton: &NewtonOptions,
) -> Result<FixedPoint, PoincareError<Failure>> {
    let sim = Simulator::new(dy, ctrl, opts);
    let map = |s: &[f64]| sim.return_map(s);
    let rematched = matches!(ctrl, Controller::Coordination(c)
        if c.assisted.match_start || c.unassisted.match_start);
    let solve_opts = NewtonOptions {
        final_jacobian: newton.final_jacobian && !rematched,
        ..*newton
    };
    let mut fp = fixed_point_parallel(&map, guess, &solve_opts)?;
    if let Controller::Coordination(c) = ctrl
        && rematched
        && newton.final_jacobian
    {
        let x = [fp.x[0], fp.x[1], fp.x[2], fp.x[3]];
        let r = Simulator::new(dy, ctrl, RunOptions { steps: 2, ..opts }).run(&x);
        if let Some(frozen) = freeze(c, &r.swings) {
            let fsim = Simulator::new(dy, &frozen, opts);
            let fmap = |s: &[f64]| fsim.return_map(s);
            let jac = jacobian_parallel(&fmap, &fp.x, newton).map_err(PoincareError::Map)?;
            let (ev, rho) = spectrum(&jac);
            fp.jacobian = jac;
            fp.eigenvalues = ev;
            fp.spectral_radius = rho;
        }
    }
    Ok(fp)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::biped::BipedParams;
    use crate::control::{Gains, NominalSwing, SetPoint, SwingCoordinates};

    fn reference() -> (Dynamics, Controller) {
        (
            Dynamics::new(BipedParams::default()),
            Controller::Coordination(Coordination::reference()),
        )
    }

    #[test]
    fn a_landing_leg_loads_when_compressed_compressing_or_accelerating_into_compression() {
        let at_rest = |rdd: f64, compression: f64| Touchdown {
            leading_leg_rd_m_s: 0.0,
            leading_leg_rdd_m_s2: rdd,
            leading_leg_compression_m: compression,
            ..Touchdown::default()
        };
        // straight leg at l0, at rest along its axis: only r̈ ≤ 0 loads it
        assert!(at_rest(-1.0, 0.0).leg_loads());
        assert!(!at_rest(1.0, 0.0).leg_loads());
        // bent-knee landing 2.5 cm short of l0: the spring pushes at once, even while r̈ > 0
        assert!(at_rest(1.0, 0.025).leg_loads());
        // compressing (compliant touchdown)
        let compliant = Touchdown {
            leading_leg_rd_m_s: -0.3,
            leading_leg_rdd_m_s2: 5.0,
            ..Touchdown::default()
        };
        assert!(compliant.leg_loads());
    }

    fn groups(samples: &[Sample]) -> Vec<Vec<Sample>> {
        let mut out: Vec<Vec<Sample>> = Vec::new();
        for s in samples {
            match out.last_mut() {
                Some(g) if g[0].phase == s.phase && g[0].step == s.step => g.push(*s),
                _ => out.push(vec![*s]),
            }
        }
        out
    }

    #[test]
    fn reference_gait_reproduces_the_prototype_fixed_point() {
        // research/biped-spike.md, gait G3 (an independent Python implementation of the same
        // model choices): X* = (−0.1968, 0.9666, 1.1589, −0.1472), eigenvalues
        // −0.108 ± 0.855i, 0.007, 0 (ρ 0.86), speed 0.928 m/s, steps 0.468 / 0.453 m, cycle
        // 0.992 s, AS/DS/US/DS 0.478/0.056/0.361/0.097 s, peak |u| 108/27/620 N m, impact
        // losses 35/120 J. Its Bézier coefficients are printed to 3 decimals, so agreement is
        // expected to the printed digits, not beyond.
        let (dy, ctrl) = reference();
        let opts = RunOptions::prototype();
        let fp = biped_fixed_point(
            &dy,
            &ctrl,
            opts,
            &Coordination::REFERENCE_SECTION,
            &NewtonOptions::default(),
        )
        .unwrap();
        assert!(fp.residual < 1e-10);
        for (a, b) in fp.x.iter().zip(Coordination::REFERENCE_SECTION) {
            assert!((a - b).abs() < 1e-3, "{:?}", fp.x);
        }
        assert!(
            (fp.spectral_radius - 0.86).abs() < 0.01,
            "{}",
            fp.spectral_radius
        );
        let complex = fp.eigenvalues.iter().find(|e| e.1 > 0.0).unwrap();
        assert!(
            (complex.0 + 0.108).abs() < 0.005 && (complex.1 - 0.855).abs() < 0.005,
            "{complex:?}"
        );
        // the translation-free AL section has a structural zero eigenvalue
        assert!(fp.eigenvalues.iter().any(|e| e.0.hypot(e.1) < 1e-6));
        let r = Simulator::new(&dy, &ctrl, opts).run(&[fp.x[0], fp.x[1], fp.x[2], fp.x[3]]);
        assert!(r.failure.is_none());
        let (a, u) = (r.steps[0], r.steps[1]);
        let cycle = a.step_time_s + u.step_time_s;
        assert!((cycle - 0.992).abs() < 0.002, "{cycle}");
        assert!(((a.step_length_m + u.step_length_m) / cycle - 0.928).abs() < 0.002);
        assert!((a.step_length_m - 0.468).abs() < 0.001 && (u.step_length_m - 0.453).abs() < 0.001);
        assert!((a.step_time_s - a.double_stance_s - 0.478).abs() < 0.001);
        assert!(
            (a.double_stance_s - 0.056).abs() < 0.001 && (u.double_stance_s - 0.097).abs() < 0.001
        );
        assert!((a.peak_u_hip_assisted_nm - 108.0).abs() < 2.0);
        assert!((a.peak_u_knee_assisted_nm - 27.0).abs() < 1.0);
        assert!((u.peak_u_hip_unassisted_nm - 620.0).abs() < 5.0);
        assert!((a.impact_loss_j - 35.0).abs() < 0.5 && (u.impact_loss_j - 120.0).abs() < 0.5);
        // every located event sits on its guard
        assert!(
            r.event_residuals.iter().all(|g| g.abs() <= 1e-10),
            "{:?}",
            r.event_residuals
        );
    }

    #[test]
    fn passive_energy_is_constant_within_each_phase() {
        // every domain with zero torque, 0.25 s from the reference AL state (AS, DS) or its
        // mirror (US), at tol 1e-12: |E − E0| ≤ 1e-8 E0 at every step end and mid-step
        use crate::biped::impact::{ds_to_as, ds_to_us};
        use crate::hybrid::Domain;
        let dy = Dynamics::new(BipedParams::default());
        let ctrl = Controller::Passive;
        let s = Coordination::REFERENCE_SECTION;
        let back = (1.0f64 - s[1] * s[1]).sqrt();
        let toes = Toes {
            unassisted: 0.0,
            assisted: s[0] - back,
        };
        let q = [s[0], s[1], 0.0, 0.0];
        let qd = [s[2], s[3], 0.0, 0.0];
        let mirrored = Toes {
            unassisted: s[0] - back,
            assisted: 0.0,
        };
        let (qa, qda) = ds_to_as(&dy, &toes, &q, &qd);
        let (qu, qdu) = ds_to_us(&dy, &mirrored, &q, &qd);
        let cases = [
            (Mode::AssistedSwing, toes, qa, qda, true),
            (Mode::DoubleStance, toes, q, qd, false),
            (Mode::UnassistedSwing, mirrored, qu, qdu, false),
        ];
        for (mode, toes, q, qd, trailing_u) in cases {
            let dom = BipedDomain {
                dy: &dy,
                mode,
                toes,
                ctrl: &ctrl,
                swing: None,
                trailing_unassisted: trailing_u,
                held: [0.0; 3],
                held_error: None,
                set_point: 0,
                cache: Default::default(),
                contact_checks: true,
                late_touchdown_phase: LATE_TOUCHDOWN_PHASE,
            };
            let mut y = [0.0; NX];
            y[..NQ].copy_from_slice(&q);
            y[NQ..2 * NQ].copy_from_slice(&qd);
            let energy = |y: &[f64; NX]| {
                let (q, qd) = split(y);
                dy.terms(mode, &toes, &q, &qd).energy()
            };
            let e0 = energy(&y);
            let mut worst: f64 = 0.0;
            let mut f = |t: f64, y: &[f64; NX], d: &mut [f64; NX]| dom.rhs(t, y, d);
            let mut solver = Dopri5::new(Settings::with_tol(1e-12));
            let end = solver
                .integrate(&mut f, 0.0, &y, 0.25, &mut |d: &DenseStep<NX>| {
                    worst = worst.max((energy(&d.y1()) - e0).abs());
                })
                .unwrap();
            worst = worst.max((energy(&end) - e0).abs());
            assert!(worst <= 1e-8 * e0, "{mode:?}: drift {worst} of {e0}");
            assert_eq!(end[2 * NQ], 0.0, "no work without torque");
        }
    }

    #[test]
    fn power_balance_holds_in_actuated_phases() {
        // E(t) − E(t0) = ∫ q̇ᵀBu dt within every phase (the work is integrated as a state)
        let (dy, ctrl) = reference();
        let opts = RunOptions {
            sample_period_s: 0.002,
            ..RunOptions::prototype()
        };
        let r = Simulator::new(&dy, &ctrl, opts).run(&Coordination::REFERENCE_SECTION);
        assert!(r.failure.is_none());
        let mut largest_work: f64 = 0.0;
        for g in groups(&r.samples) {
            let (e0, w0) = (g[0].energy_total_j, g[0].work_joints_j);
            for s in &g {
                let de = s.energy_total_j - e0;
                let dw = s.work_joints_j - w0;
                largest_work = largest_work.max(dw.abs());
                assert!(
                    (de - dw).abs() <= 1e-8 * e0,
                    "{:?} t {}: ΔE {de} vs W {dw}",
                    s.phase,
                    s.t_s
                );
            }
        }
        assert!(
            largest_work > 1.0,
            "the test must see real work: {largest_work}"
        );
    }

    #[test]
    fn output_follows_the_closed_loop_linear_dynamics() {
        // exact model, no saturation: ÿ + (Kd/ε) ẏ + (Kp/ε²) y = 0; with Kp = 1, Kd = 2 the
        // solution is y(t) = (y0 + (ẏ0 + y0/ε) t) e^{−t/ε}
        let (dy, ctrl) = reference();
        let fp_run = Simulator::new(&dy, &ctrl, RunOptions::prototype())
            .run(&Coordination::REFERENCE_SECTION);
        let Controller::Coordination(c) = &ctrl else {
            unreachable!()
        };
        let frozen = freeze(c, &fp_run.swings).unwrap();
        let opts = RunOptions {
            steps: 1,
            sample_period_s: 0.001,
            knee_deviation_deg: 3.0,
            hip_deviation_pct: -5.0,
            ..RunOptions::prototype()
        };
        let r = Simulator::new(&dy, &frozen, opts).run(&Coordination::REFERENCE_SECTION);
        let sw = fp_run.swings[0];
        let eps = Gains::default().epsilon;
        let out_at = |s: &Sample| {
            let mut sc = SwingCoordinates {
                n: 2,
                theta: s.phi_unassisted_rad,
                thetad: s.phid_unassisted_rad_s,
                ..Default::default()
            };
            sc.qc = [
                s.phi_thigh_rad - s.phi_unassisted_rad,
                s.phi_shank_rad - s.phi_thigh_rad,
            ];
            sc.qcd = [
                s.phid_thigh_rad_s - s.phid_unassisted_rad_s,
                s.phid_shank_rad_s - s.phid_thigh_rad_s,
            ];
            let o = sw.output(&sc);
            (o.y, o.yd)
        };
        let swing: Vec<&Sample> = r
            .samples
            .iter()
            .filter(|s| s.phase == PhaseName::AS)
            .collect();
        assert!(swing.len() > 100);
        let (y0, yd0) = out_at(swing[0]);
        assert!(
            y0[1].abs() > 0.05,
            "knee output starts off the constraint: {y0:?}"
        );
        let mut worst: f64 = 0.0;
        for s in &swing {
            let (y, _) = out_at(s);
            for i in 0..2 {
                let exact = (y0[i] + (yd0[i] + y0[i] / eps) * s.t_s) * (-s.t_s / eps).exp();
                worst = worst.max((y[i] - exact).abs());
            }
        }
        assert!(
            worst < 1e-8,
            "largest deviation from the linear error dynamics {worst:e}"
        );
    }

    #[test]
    fn failures_are_typed_and_outputs_finite() {
        let (dy, ctrl) = reference();
        // not on the section
        let r = Simulator::new(&dy, &ctrl, RunOptions::default()).run(&[0.0, 1.2, 1.0, 0.0]);
        assert_eq!(r.failure.unwrap().kind, FailureKind::BadInitialState);
        // with the physical checks on, the prototype's gait scuffs: its assisted foot dips
        // below the ground early in the swing (research/biped-spike.md reports 1.5 cm)
        let opts = RunOptions {
            steps: 10,
            sample_period_s: 0.005,
            ..RunOptions::default()
        };
        let scuff = RunOptions {
            steps: 10,
            sample_period_s: 0.005,
            contact_checks: true,
            ..RunOptions::default()
        };
        let r = Simulator::new(&dy, &ctrl, scuff).run(&Coordination::REFERENCE_SECTION);
        let f = r.failure.unwrap();
        assert_eq!(f.kind, FailureKind::ToeScuff, "{f}");
        assert_eq!(f.phase, PhaseName::AS);
        // a hip pushed 300 % beyond nominal flexion: a typed failure, never a panic or NaN
        let r = Simulator::new(
            &dy,
            &ctrl,
            RunOptions {
                hip_deviation_pct: 300.0,
                ..opts
            },
        )
        .run(&Coordination::REFERENCE_SECTION);
        assert!(r.failure.is_some());
        for s in &r.samples {
            let v = serde_json::to_value(s).unwrap();
            for (_, x) in v.as_object().unwrap() {
                if let Some(f) = x.as_f64() {
                    assert!(f.is_finite());
                }
            }
        }
    }

    #[test]
    fn push_off_speeds_up_the_following_step() {
        let (dy, ctrl) = reference();
        let base = Simulator::new(&dy, &ctrl, RunOptions::prototype())
            .run(&Coordination::REFERENCE_SECTION);
        let pushed = Simulator::new(
            &dy,
            &ctrl,
            RunOptions {
                push_off_bw_s: 0.002,
                ..RunOptions::prototype()
            },
        )
        .run(&Coordination::REFERENCE_SECTION);
        assert!(
            base.failure.is_none() && pushed.failure.is_none(),
            "{:?} {:?}",
            base.failure,
            pushed.failure
        );
        assert!((pushed.steps[0].push_off_ns - 0.002 * 80.0 * 9.81).abs() < 1e-9);
        assert!(pushed.steps[1].speed_m_s > base.steps[1].speed_m_s);
    }

    #[test]
    fn set_point_controller_tracks_the_nominal_swing() {
        // nominal from the coordination gait sampled at 1 kHz; the set-point controller (held
        // at 1 kHz) must reproduce the first step to within a few millimetres
        let (dy, ctrl) = reference();
        let opts = RunOptions {
            sample_period_s: 0.001,
            ..RunOptions::prototype()
        };
        let nominal_run = Simulator::new(&dy, &ctrl, opts).run(&Coordination::REFERENCE_SECTION);
        let sp = Controller::SetPoint(SetPoint::from_nominal(
            &nominal_run.samples,
            Gains::default(),
            Some(1000.0),
        ));
        let r =
            Simulator::new(&dy, &sp, RunOptions::prototype()).run(&Coordination::REFERENCE_SECTION);
        assert!(r.failure.is_none(), "{:?}", r.failure);
        let (a, b) = (r.steps[0], nominal_run.steps[0]);
        assert!(
            (a.step_length_m - b.step_length_m).abs() < 0.005,
            "{} vs {}",
            a.step_length_m,
            b.step_length_m
        );
        assert!(
            (a.peak_u_hip_assisted_nm - b.peak_u_hip_assisted_nm).abs()
                < 0.2 * b.peak_u_hip_assisted_nm
        );
    }

    #[test]
    fn rk4_order_on_the_thesis_model_swing() {
        // smooth phase: 0.15 s of the controlled assisted swing from the reference AL state;
        // reference DOPRI5 at tol 1e-13; the RK4 error must fall 16 ± 1 per halving
        use crate::biped::impact::ds_to_as;
        use crate::hybrid::{Domain, rk4_integrate};
        let (dy, ctrl) = reference();
        let s = Coordination::REFERENCE_SECTION;
        let toes = Toes {
            unassisted: 0.0,
            assisted: s[0] - (1.0f64 - s[1] * s[1]).sqrt(),
        };
        let (qa, qda) = ds_to_as(&dy, &toes, &[s[0], s[1], 0.0, 0.0], &[s[2], s[3], 0.0, 0.0]);
        let terms = dy.terms(Mode::AssistedSwing, &toes, &qa, &qda);
        let dom = BipedDomain {
            dy: &dy,
            mode: Mode::AssistedSwing,
            toes,
            ctrl: &ctrl,
            swing: ctrl.start_swing(&terms, &qa, &qda).unwrap(),
            trailing_unassisted: true,
            held: [0.0; 3],
            held_error: None,
            set_point: 0,
            cache: Default::default(),
            contact_checks: true,
            late_touchdown_phase: LATE_TOUCHDOWN_PHASE,
        };
        let mut y0 = [0.0; NX];
        y0[..NQ].copy_from_slice(&qa);
        y0[NQ..2 * NQ].copy_from_slice(&qda);
        let mut f = |t: f64, y: &[f64; NX], d: &mut [f64; NX]| dom.rhs(t, y, d);
        let mut solver = Dopri5::new(Settings::with_tol(1e-13));
        let exact = solver
            .integrate(&mut f, 0.0, &y0, 0.15, &mut |_| {})
            .unwrap();
        let mut err = |n: usize| {
            let y = rk4_integrate(&mut f, 0.0, &y0, 0.15, n);
            (0..2 * NQ)
                .map(|i| (y[i] - exact[i]).abs())
                .fold(0.0, f64::max)
        };
        let (e1, e2, e3) = (err(60), err(120), err(240));
        assert!((e1 / e2 - 16.0).abs() <= 1.0, "ratio {}", e1 / e2);
        assert!((e2 / e3 - 16.0).abs() <= 1.0, "ratio {}", e2 / e3);
    }

    #[test]
    fn a_set_point_without_a_nominal_is_a_typed_failure() {
        // an empty nominal trajectory cannot give a set point: held, the first sample fails;
        // continuous, the first evaluation does; either way the run ends with a typed failure
        // at the swing's start instead of swinging with u = 0
        let dy = Dynamics::new(BipedParams::default());
        for rate_hz in [Some(1000.0), None] {
            let sp = Controller::SetPoint(SetPoint {
                assisted: NominalSwing::default(),
                unassisted: NominalSwing::default(),
                gains: Gains::default(),
                rate_hz,
                torque_limit_nm: None,
                metric_tau_s: None,
            });
            let r = Simulator::new(&dy, &sp, RunOptions::prototype())
                .run(&Coordination::REFERENCE_SECTION);
            let f = r.failure.unwrap();
            assert_eq!(f.kind, FailureKind::BadController, "{rate_hz:?}: {f:?}");
            assert_eq!(f.phase, PhaseName::AS);
            assert_eq!(f.t_s, 0.0);
        }
    }

    #[test]
    fn runs_share_the_model_across_threads() {
        // the model and controller are immutable and shared by reference; each run owns its
        // workspace, so two runs in parallel give exactly the serial result
        let (dy, ctrl) = reference();
        let opts = RunOptions::prototype();
        let serial = Simulator::new(&dy, &ctrl, opts).run(&Coordination::REFERENCE_SECTION);
        let (a, b) = std::thread::scope(|sc| {
            let h1 =
                sc.spawn(|| Simulator::new(&dy, &ctrl, opts).run(&Coordination::REFERENCE_SECTION));
            let h2 =
                sc.spawn(|| Simulator::new(&dy, &ctrl, opts).run(&Coordination::REFERENCE_SECTION));
            (h1.join().unwrap(), h2.join().unwrap())
        });
        assert_eq!(a.sections, serial.sections);
        assert_eq!(b.sections, serial.sections);
    }
}
