//! Gait design (thesis §2.3.3): the coordination patterns and the fixed point that minimise
//! the actuation cost per distance (eq. 55) subject to periodicity, stability, a target speed
//! and the physical constraints of walking, solved with the SQP of [`crate::optim::sqp`].
//!
//! Decision vector z (17 numbers, [`Layout`]): the section state x = (x − z_U, y, ẋ, ẏ) on
//! S_AL (4); AS hip α_2..α_5 (4) and knee α_2..α_4 (3; α_5 = 0 so the pattern ends with a
//! straight knee), θ_f of AS (1); US hip α_2..α_5 (4), θ_f of US (1). [`GaitDesign::point`]
//! evaluates the whole vector, periodicity P(x) − x (NEC1) among its equalities; [`design`]
//! solves in the reduced space of the patterns ([`super::nested`]), where x is the fixed point
//! Newton finds for them, so NEC1 holds by construction. α_0, α_1 and θ_s are matched to the state at the start of each swing
//! (`match_start`), so the output error is zero on the orbit and the knee follows its Bézier
//! curve exactly: the convex-hull bound α_knee ≥ 0 is then exactly "no hyperextension".
//!
//! Extremes over a cycle (peak torque, least GRF, least clearance) are taken as
//! Kreisselmeier–Steinhauser aggregates — a smooth, conservative max — of samples at fixed
//! fractions of each phase: on a fixed time grid, samples cross phase boundaries as z changes
//! and a plain max switches its arg-max, which gave finite differences kinks to trip on
//! (measured: the plain peak's derivative changed sign between steps 1e-4 and 1e-5).
//!
//! The design runs with the prototype's contact rules (`contact_checks = false`) and states
//! every physical condition as a constraint instead, because a rule that ends the run (a scuff,
//! a pulled spring) makes the functions non-evaluable and gives the optimiser no gradient to
//! follow out of it. The final gait is re-evaluated with the checks on.

use super::file::Gait;
use super::nested::{NestedDesign, PERIODICITY_ROWS, patterns_of};
use super::solve::{SolveError, cycle, cycle_cost, solve_gait};
use crate::biped::sim::COMPLIANT_SLIP_BW_S;
use crate::biped::{
    BipedParams, Dynamics, PhaseName, RunOptions, RunResult, Simulator, TouchdownModel,
};
use crate::control::{Controller, Coordination, Gains, SetPoint, SwingPattern};
use crate::gait::freeze_run;
use crate::optim::sqp::{
    Evaluation, IterationRecord, NotEvaluable, SlowProgress, SqpResult, SqpSettings, SqpStatus,
    Start, solve, violation_inf,
};
use crate::poincare::{NewtonOptions, jacobian};
use crate::subject::model_fit::CycleTracking;
use serde::{Deserialize, Serialize};

/// Kreisselmeier–Steinhauser aggregate: a smooth upper bound of max(v) within ln(n)/k of it.
pub fn ks_max(v: impl Iterator<Item = f64> + Clone, k: f64) -> f64 {
    let m = v.clone().fold(f64::NEG_INFINITY, f64::max);
    if !m.is_finite() {
        return m;
    }
    m + v.map(|x| (k * (x - m)).exp()).sum::<f64>().ln() / k
}

/// Power of the Gelfand bound used for NEC2.
pub const GELFAND_POWER_LOG2: u32 = 6;

/// A smooth upper bound of the spectral radius: ‖J^k‖_F^{1/k} with k = 2^6 = 64 (Gelfand's
/// formula; ρ ≤ ‖J^k‖^{1/k} for every k, → ρ as k → ∞). The spectral radius itself is the max of
/// |λ_i| and has a kink wherever two eigenvalues trade places as the largest, which stalled
/// the line search; the bound is smooth in J and also limits the transient growth over k
/// cycles that a non-normal J allows (research/biped-spike.md: entries up to 51 at ρ = 0.86).
pub fn spectral_bound(jac: &nalgebra::DMatrix<f64>) -> f64 {
    let mut m = jac.clone();
    let mut log_norm = 0.0;
    for _ in 0..GELFAND_POWER_LOG2 {
        m = &m * &m;
        let n = m.norm();
        if n == 0.0 || !n.is_finite() {
            return if n == 0.0 { 0.0 } else { f64::INFINITY };
        }
        log_norm = 2.0 * log_norm + n.ln();
        m /= n;
    }
    (log_norm / f64::from(1u32 << GELFAND_POWER_LOG2)).exp()
}

/// Smooth lower bound of min(v) (−KS of −v).
pub fn ks_min(v: impl Iterator<Item = f64> + Clone, k: f64) -> f64 {
    -ks_max(v.map(|x| -x), k)
}

/// Table 2 of the thesis (the nominal gait of the Table 1 model).
pub mod table2 {
    /// Speed [m/s] as printed (0.5 m × 101.5 / 60 s gives 0.846; see docs/RESULTS.md).
    pub const SPEED_M_S: f64 = 0.865;
    /// The speed Table 2's own step length and cadence give [m/s]: the design's default
    /// target, since a gait cannot have all three of the printed values (0.846 is 2.2 % below
    /// the printed 0.865, inside the issue's 5 %).
    pub const SPEED_FROM_STEP_AND_CADENCE_M_S: f64 = STEP_LENGTH_M * CADENCE_STEPS_MIN / 60.0;
    /// Step length [m].
    pub const STEP_LENGTH_M: f64 = 0.5;
    /// Cadence [steps/min].
    pub const CADENCE_STEPS_MIN: f64 = 101.5;
    /// Stance [% of the cycle].
    pub const STANCE_PCT: f64 = 63.0;
    /// Peak hip flexion [deg].
    pub const PEAK_HIP_DEG: f64 = 32.7;
    /// Peak knee flexion [deg].
    pub const PEAK_KNEE_DEG: f64 = 62.2;
}

/// Design targets and limits.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DesignSettings {
    /// Average speed (NEC3) [m/s].
    pub speed_m_s: f64,
    /// Mean step length [m]; `None` leaves it free.
    pub step_length_m: Option<f64>,
    /// Spectral radius ≤ 1 − margin (NEC2).
    pub stability_margin: f64,
    /// Smallest vertical GRF of a loaded stance leg, body weights (NIC1).
    pub min_grf_bw: f64,
    /// Smallest vertical GRF of the trailing leg right after a touchdown, body weights (NIC2).
    pub min_trailing_grf_bw: f64,
    /// Margin inside the friction cone through each stance, body weights: μ F_y − |F_x| ≥ this
    /// (0: the cone itself). Why: on the cone's edge a stance foot is about to slide, and the
    /// simulator fails a run the moment it does, so a nominal gait there fails on the
    /// smallest change of it.
    pub min_friction_margin_bw: f64,
    /// Swing-foot clearance through mid-swing [m].
    pub min_clearance_m: f64,
    /// Mid-swing window for the clearance, fractions of the swing time.
    pub clearance_window: [f64; 2],
    /// Smallest downward foot speed at touchdown [m/s] (transversal touchdown).
    pub min_touchdown_speed_m_s: f64,
    /// How fast a landing leg must start to compress, −r̈ right after the impact [m/s²]
    /// (a margin from r̈ = 0, where the leg would not load and the model changes behaviour).
    pub min_landing_rdd_m_s2: f64,
    /// After a compliant touchdown: how fast the landing leg must be compressing, −ṙ [m/s].
    pub min_landing_rd_m_s: f64,
    /// Also accept a leg landing pre-compressed (bent knee, the thesis's map Γ) when its spring
    /// starts with at least this force, BW. `None`: only the two criteria above (the first
    /// design phase from the default guess converges with them; with this on it stalls 3 cm
    /// short of the step length, docs/RESULTS.md). The stable gaits found so far land this way.
    pub min_landing_force_bw: Option<f64>,
    /// Relative margin inside the compliant touchdown's impulse allowance
    /// (`COMPLIANT_SLIP_BW_S`): the design asks for |impulse| ≤ (1 − margin) × allowance, so
    /// that a constraint active at the optimum still passes the simulator's check after the
    /// polish moves the fixed point (the design accepts violations up to 1e-6). 0: the
    /// allowance itself. Used only with `touchdown = "compliant"`.
    pub compliant_impulse_margin: f64,
    /// Largest |u| of any joint [N m].
    pub max_torque_nm: f64,
    /// Largest assisted knee flexion [deg] and hip flexion (thigh ahead of vertical) [deg]:
    /// a range of motion a walking person uses (Table 2: 62.2° and 32.7°). Without them the
    /// optimiser folds the knee past 100° to clear the ground with a short, quick swing.
    pub max_knee_deg: f64,
    pub max_hip_deg: f64,
    /// Least peak assisted knee flexion over the cycle [deg]; `None`: no lower bound. The
    /// actuation cost flexes the knee only as far as the swing foot's clearance needs (33.5°
    /// on the compliant gait of docs/RESULTS.md against Table 2's 62.2°); a nominal gait for
    /// gait training asks for a human swing, and stiff-knee gait is what such training treats.
    pub min_knee_deg: Option<f64>,
    /// Least peak assisted hip flexion over the cycle [deg]; `None`: no lower bound. Why: on
    /// the compliant model the knee rose towards Table 2's only with the hip (gait (3) to (4)
    /// of docs/RESULTS.md: hip 26° → 34°, knee 33.5° → 53.6°); asked for the knee alone from
    /// the designed gait (7), the design held the hip at 24–25° and ran into |u3|.
    pub min_hip_deg: Option<f64>,
    /// Least prominence [BW] of the second hump of each leg's vertical GRF over its stance
    /// (`metrics::second_prominence`: the lower hump above the valley between the two);
    /// `None`: no requirement. The reports count a hump from 0.1 BW (`vertical_grf_peaks`).
    /// Why: asked for more knee flexion, the designs found gave up the unassisted second hump
    /// (docs/RESULTS.md). It has no gradient where there is no second hump, so it can keep a
    /// double hump a start has, not create one.
    pub min_second_hump_bw: Option<f64>,
    /// Largest difference between the assisted and the unassisted step [m] (Table 2 has
    /// one step length; without this the optimiser trades one long step for one short).
    pub max_step_asymmetry_m: f64,
    /// Integration tolerance during the design.
    pub tolerance: f64,
    /// SQP iteration limit (per phase).
    pub max_iterations: usize,
    /// End each phase early once its cost has all but stopped falling (`None`: the KKT test
    /// alone; the subject fit sets it, docs/subject-fit.md).
    pub slow_progress: Option<SlowProgress>,
    /// A looser cap on the stability bound during phase 1 (`None`: phase 1 ignores
    /// stability). An unstable orbit's return map amplifies every change of z, which makes
    /// periodicity ill-conditioned (measured: ‖∇ℓ1‖ ≈ 2e3 at a ρ ≈ 12 gait) and the line search
    /// stall; a cap keeps phase 1 among near-stable orbits.
    pub phase1_stability_cap: Option<f64>,
    /// Run phase 2 (NEC2) when phase 1's gait is not stable enough; off, the design stops at
    /// the first feasible gait (continuation runs use this).
    pub impose_stability: bool,
    /// One phase with NEC2 (and the set-point row) from the first iteration, instead of a
    /// cost phase without them and then a stability phase. For a start that already meets
    /// them — a stable gait, or a resumed report whose stop was another row — where the cost
    /// phase would first walk away from stability (docs/RESULTS.md, "The set point's
    /// metric": 4e-4 → 6e-2 violation). Ignored with `impose_stability = false`.
    pub stability_from_start: bool,
    /// What NEC2 bounds: the Gelfand bound (smooth, conservative for a non-normal Jacobian) or
    /// the spectral radius itself (exact; kinks where two eigenvalues trade places).
    pub stability_measure: StabilityMeasure,
    /// Reduced gradients by the implicit function theorem, solves started from the predicted
    /// fixed point and Newton's Jacobian carried by Broyden's update (`gait::nested`), instead
    /// of differences through the shifted fixed points. Off by default: exact where the
    /// default's are 10 % off, and 3× faster on S03, it stalled S02's stability bound and the
    /// round trip's final stage (docs/PERFORMANCE.md, 2026-12-13).
    pub implicit_gradients: bool,
    /// Also bound the set-point controller's return map (thesis §2.4.1, the continuous set
    /// point tracking this gait's own cycle with the same gains): its stability measure
    /// ≤ 1 − this margin, imposed with NEC2. `None`: only the coordination map is bounded.
    /// Why: the scenarios compare the two controllers from one nominal gait, and on the
    /// gaits designed for coordination alone the set-point map is unstable (ρ 1.09–5.3,
    /// docs/RESULTS.md), so the set-point controller walks no scenario run.
    pub setpoint_stability_margin: Option<f64>,
    /// τ [s] of the set-point controller's nearest-point metric
    /// ([`SetPoint::metric_tau_s`]) for the set-point row, written into gait.json so that
    /// the scenarios and the export use the controller the gait was designed for. `None`:
    /// ε·Kd/Kp. Why a setting: Scenario II's ranking of the two controllers turns on it
    /// (docs/RESULTS.md), and the thesis's eq. 59 is nearest in position alone (τ → 0).
    pub setpoint_metric_tau_s: Option<f64>,
}

/// The quantity NEC2 keeps below 1 − margin.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StabilityMeasure {
    /// ‖J⁶⁴‖_F^{1/64} ([`spectral_bound`]).
    Gelfand,
    /// max |λᵢ(J)|.
    SpectralRadius,
    /// (Σ|λᵢ(J)|^p)^{1/p} with p = [`crate::poincare::SMOOTH_RADIUS_POWER`]
    /// ([`crate::poincare::smooth_radius`]): an upper bound on ρ, at most n^{1/p} ρ (1.09 ρ
    /// for the four eigenvalues of S_AL). Why: where two eigenvalues of different argument
    /// share the largest modulus (−0.900 and +0.900 on the ρ ≤ 0.9 compliant gait),
    /// max |λᵢ| has a kink and the line search stalls at it; the sum is smooth there.
    SmoothRadius,
}

impl Default for DesignSettings {
    fn default() -> Self {
        Self {
            speed_m_s: table2::SPEED_FROM_STEP_AND_CADENCE_M_S,
            step_length_m: Some(table2::STEP_LENGTH_M),
            stability_margin: 0.1,
            min_grf_bw: 0.0,
            min_trailing_grf_bw: 0.05,
            min_friction_margin_bw: 0.0,
            min_clearance_m: 0.01,
            clearance_window: [0.25, 0.75],
            min_touchdown_speed_m_s: 0.05,
            min_landing_rdd_m_s2: 1.0,
            min_landing_rd_m_s: 0.02,
            min_landing_force_bw: None,
            compliant_impulse_margin: 0.0,
            max_torque_nm: 100.0,
            max_knee_deg: 75.0,
            min_knee_deg: None,
            min_hip_deg: None,
            min_second_hump_bw: None,
            max_hip_deg: 40.0,
            max_step_asymmetry_m: 0.05,
            tolerance: 1e-11,
            max_iterations: 150,
            slow_progress: None,
            phase1_stability_cap: None,
            impose_stability: true,
            stability_from_start: false,
            stability_measure: StabilityMeasure::Gelfand,
            implicit_gradients: false,
            setpoint_stability_margin: None,
            setpoint_metric_tau_s: None,
        }
    }
}

impl DesignSettings {
    /// Check the settings a design can run with: `Err((field, what was expected))`.
    pub fn validate(&self) -> Result<(), (&'static str, &'static str)> {
        let s = self;
        if !(s.speed_m_s.is_finite() && s.speed_m_s > 0.0) {
            return Err(("speed_m_s", "a speed > 0 m/s"));
        }
        if s.step_length_m.is_some_and(|l| !(l.is_finite() && l > 0.0)) {
            return Err(("step_length_m", "a step length > 0 m"));
        }
        if s.phase1_stability_cap
            .is_some_and(|c| !(c.is_finite() && c > 0.0))
        {
            return Err(("phase1_stability_cap", "a bound > 0 on the spectral radius"));
        }
        if s.max_iterations == 0 {
            return Err(("max_iterations", "at least 1 iteration"));
        }
        if s.setpoint_metric_tau_s
            .is_some_and(|t| !crate::control::valid_metric_tau_s(t))
        {
            return Err(("setpoint_metric_tau_s", crate::control::METRIC_TAU_EXPECTED));
        }
        if let Some(sp) = s.slow_progress
            && !(sp.window >= 1
                && sp.min_decrease.is_finite()
                && sp.min_decrease >= 0.0
                && sp.max_violation.is_finite()
                && sp.max_violation >= 0.0)
        {
            return Err((
                "slow_progress",
                "window ≥ 1, min_decrease ≥ 0 and max_violation ≥ 0 (finite)",
            ));
        }
        if !(s.tolerance.is_finite() && s.tolerance > 0.0) {
            return Err(("tolerance", "a tolerance > 0"));
        }
        if !(s.clearance_window[0] >= 0.0
            && s.clearance_window[0] < s.clearance_window[1]
            && s.clearance_window[1] <= 1.0)
        {
            return Err(("clearance_window", "0 ≤ start < end ≤ 1"));
        }
        for (field, v) in [
            ("stability_margin", s.stability_margin),
            ("min_grf_bw", s.min_grf_bw),
            ("min_trailing_grf_bw", s.min_trailing_grf_bw),
            ("min_friction_margin_bw", s.min_friction_margin_bw),
            ("min_clearance_m", s.min_clearance_m),
            ("min_touchdown_speed_m_s", s.min_touchdown_speed_m_s),
            ("min_landing_rdd_m_s2", s.min_landing_rdd_m_s2),
            ("min_landing_rd_m_s", s.min_landing_rd_m_s),
            ("max_torque_nm", s.max_torque_nm),
            ("max_step_asymmetry_m", s.max_step_asymmetry_m),
        ] {
            if !v.is_finite() {
                return Err((field, "a finite number"));
            }
        }
        Ok(())
    }
}

/// The run a designed gait is polished and reported with (gait.json): tight tolerance,
/// contact checks on.
pub fn polish_run_options() -> RunOptions {
    RunOptions {
        tolerance: 1e-12,
        contact_checks: true,
        ..RunOptions::default()
    }
}

/// Where each design variable sits in z.
pub struct Layout;

impl Layout {
    pub const SECTION: std::ops::Range<usize> = 0..4;
    pub const AS_HIP: std::ops::Range<usize> = 4..8;
    pub const AS_KNEE: std::ops::Range<usize> = 8..11;
    pub const AS_THETA_F: usize = 11;
    pub const US_HIP: std::ops::Range<usize> = 12..16;
    pub const US_THETA_F: usize = 16;
    pub const N: usize = 17;
}

/// z of a coordination (its α_2.. and θ_f) and a section state.
pub fn encode(c: &Coordination, x: &[f64; 4]) -> Vec<f64> {
    let mut z = vec![0.0; Layout::N];
    z[Layout::SECTION].copy_from_slice(x);
    z[Layout::AS_HIP].copy_from_slice(&c.assisted.coefficients[0][2..6]);
    z[Layout::AS_KNEE].copy_from_slice(&c.assisted.coefficients[1][2..5]);
    z[Layout::AS_THETA_F] = c.assisted.theta_end_rad;
    z[Layout::US_HIP].copy_from_slice(&c.unassisted.coefficients[0][2..6]);
    z[Layout::US_THETA_F] = c.unassisted.theta_end_rad;
    z
}

/// Coordination (patterns re-matched at each swing start) and section state of z.
pub fn decode(z: &[f64], gains: Gains) -> (Coordination, [f64; 4]) {
    let row = |r: &[f64]| {
        let mut v = vec![0.0, 0.0];
        v.extend_from_slice(r);
        v
    };
    let mut knee = row(&z[Layout::AS_KNEE]);
    knee.push(0.0);
    let c = Coordination {
        assisted: SwingPattern {
            coefficients: vec![row(&z[Layout::AS_HIP]), knee],
            theta_start_rad: 0.0,
            theta_end_rad: z[Layout::AS_THETA_F],
            match_start: true,
        },
        unassisted: SwingPattern {
            coefficients: vec![row(&z[Layout::US_HIP])],
            theta_start_rad: 0.0,
            theta_end_rad: z[Layout::US_THETA_F],
            match_start: true,
        },
        gains,
        torque_limit_nm: None,
    };
    (c, [z[0], z[1], z[2], z[3]])
}

/// Names of the constraints, in the order of [`Evaluation::eq`] and [`Evaluation::ineq`].
pub fn constraint_names(s: &DesignSettings) -> (Vec<&'static str>, Vec<&'static str>) {
    let mut eq = vec![
        "periodicity x",
        "periodicity y",
        "periodicity vx",
        "periodicity vy",
        "speed",
    ];
    if s.step_length_m.is_some() {
        eq.push("step length");
    }
    let mut ineq = vec![
        "spectral radius",
        "min GRF assisted",
        "min GRF unassisted",
        "friction assisted",
        "friction unassisted",
        "clearance assisted foot",
        "touchdown speed AI",
        "touchdown speed UI",
        "impulse friction AI",
        "impulse friction UI",
        "landing leg loads AI",
        "landing leg loads UI",
        "trailing GRF after AI",
        "trailing GRF after UI",
        "peak |u1|",
        "peak |u2|",
        "peak |u3|",
        "step symmetry",
        "peak knee flexion",
        "peak hip flexion",
    ];
    if s.min_knee_deg.is_some() {
        ineq.push("least peak knee flexion");
    }
    if s.min_hip_deg.is_some() {
        ineq.push("least peak hip flexion");
    }
    if s.min_second_hump_bw.is_some() {
        ineq.extend(["second GRF hump assisted", "second GRF hump unassisted"]);
    }
    if s.setpoint_stability_margin.is_some() {
        ineq.push("set-point spectral radius");
    }
    (eq, ineq)
}

/// Samples per phase for the design's cycle functions (equal fractions of each phase, so they
/// move smoothly with z; see `RunOptions::samples_per_phase`).
pub const SAMPLES_PER_PHASE: usize = 60;

/// Sharpness [1/deg] of the KS aggregates of joint angles over a cycle.
const ANGLE_KS_PER_DEG: f64 = 5.0;

/// Scale of the cost (N² m s): keeps f of order 1 for the SQP's tolerances.
const COST_SCALE: f64 = 1e-4;

/// Everything one evaluation computes (kept for reporting which constraints bind).
#[derive(Debug, Clone)]
pub struct DesignPoint {
    pub value: Evaluation,
    /// The fixed point x*(z).
    pub section: [f64; 4],
    pub run: RunResult,
    pub spectral_radius: f64,
}

/// The design problem for one model.
pub struct GaitDesign {
    pub model: BipedParams,
    pub dy: Dynamics,
    pub gains: Gains,
    pub settings: DesignSettings,
    /// Whether NEC2 is imposed (phase 2 of [`design`]); off, its row is a constant.
    pub stability: bool,
    /// `None`: the thesis's cost (eq. 55). `Some`: the subject fit's weighted least squares
    /// ([`Tracking`]) plus a weighted eq. 55.
    pub tracking: Option<Tracking>,
}

/// The subject fit's cost (issue #3, docs/subject-fit.md "Model fit"): how far the gait's
/// coordination patterns lie from a subject's measured curves, and its stance from theirs.
///
/// ```text
/// f = Σ_rows w_joint · mean_i (b(s(θ_i)) − y_i)² / (1°)²  +  w_stance · (stance − target)² / (1 %)²
///   + w_step · (100 (L − L_target) / L_target)²  +  w_effort · eq. 55 (the design's scaled cost)
/// ```
///
/// with b the row as the controller runs it on the cycle (α_0, α_1 and θ_s matched at the
/// swing start, `freeze_run`) and s(θ) its own normalised phase: the patterns *are* the joint
/// angles against θ on the orbit (the output error is zero there), so this is the residual of
/// the curves against θ itself, whatever range of θ each swing walks.
#[derive(Debug, Clone, PartialEq)]
pub struct Tracking {
    /// Per controlled row — assisted hip, assisted knee, unassisted hip (the model's
    /// coordinates: q3, q4, φ_U − φ_A) — the measured (θ [rad, the model's sign], y [rad])
    /// points.
    pub rows: [(Vec<f64>, Vec<f64>); 3],
    /// Weight of a row's mean squared residual, per (1°)².
    pub joint_weight: f64,
    /// Measured mean stance [% of the cycle] and the weight per (1 %)².
    pub stance_pct: Option<(f64, f64)>,
    /// Target mean step length [m] and the weight per (1 % of it)² (a least-squares term, for
    /// a fit that leaves `DesignSettings::step_length_m` free).
    pub step_length_m: Option<(f64, f64)>,
    /// Weight of the design's scaled eq. 55 cost (keeps the torques low where the data leave
    /// the patterns free).
    pub effort_weight: f64,
    /// The curves over the gait cycle (Fig. 9's); `None`: not fitted.
    pub cycle: Option<CycleTracking>,
}

impl Tracking {
    /// Per row, the RMS [deg] of the patterns `c` runs (matched rows) against the measured
    /// points; `None` for a row whose Bézier is not valid.
    pub fn rms_deg(&self, c: &Coordination) -> [Option<f64>; 3] {
        let rows = [(&c.assisted, 0), (&c.assisted, 1), (&c.unassisted, 0)];
        std::array::from_fn(|k| {
            let (theta, y) = &self.rows[k];
            let (pattern, j) = rows[k];
            let b = crate::control::bezier::Bezier::new(&pattern.coefficients[j])?;
            let span = pattern.theta_end_rad - pattern.theta_start_rad;
            if theta.is_empty() || span == 0.0 {
                return None;
            }
            let ms = theta
                .iter()
                .zip(y)
                .map(|(t, y)| (b.eval((t - pattern.theta_start_rad) / span).0 - y).powi(2))
                .sum::<f64>()
                / theta.len() as f64;
            Some(ms.sqrt().to_degrees())
        })
    }
}

impl GaitDesign {
    pub fn new(model: BipedParams, gains: Gains, settings: DesignSettings) -> Self {
        Self {
            model,
            dy: Dynamics::new(model),
            gains,
            settings,
            stability: false,
            tracking: None,
        }
    }

    /// Run options of the final gait: tolerance 1e-12, physical contact checks on.
    pub fn polish_options(&self) -> RunOptions {
        polish_run_options()
    }

    pub(crate) fn opts(&self) -> RunOptions {
        RunOptions {
            tolerance: self.settings.tolerance,
            contact_checks: false,
            samples_per_phase: SAMPLES_PER_PHASE,
            // a dip of the foot inside the clearance window is the clearance row's to measure
            late_touchdown_phase: self.settings.clearance_window[1],
            ..RunOptions::default()
        }
    }

    /// Evaluate z: cost, equalities, inequalities (each scaled to order 1).
    pub fn point(&self, z: &[f64]) -> Result<DesignPoint, NotEvaluable> {
        let s = &self.settings;
        let (c, x) = decode(z, self.gains);
        let ctrl = Controller::Coordination(c.clone());
        let r = cycle(&self.dy, &ctrl, self.opts(), &x);
        if let Some(f) = r.failure {
            return Err(NotEvaluable(f.to_string()));
        }
        if r.steps.len() < 2 || r.sections.is_empty() {
            return Err(NotEvaluable("the cycle did not complete".into()));
        }
        let end = r.sections[r.sections.len() - 1];
        let (a, u) = (r.steps[0], r.steps[1]);
        let t = a.step_time_s + u.step_time_s;
        let speed = (a.speed_m_s * a.step_time_s + u.speed_m_s * u.step_time_s) / t;
        let mut eq = vec![
            end[0] - x[0],
            end[1] - x[1],
            end[2] - x[2],
            end[3] - x[3],
            speed - s.speed_m_s,
        ];
        if let Some(l) = s.step_length_m {
            eq.push(0.5 * (a.step_length_m + u.step_length_m) - l);
        }
        // NEC2 with the patterns frozen along this cycle (the controller a device runs).
        let rho = match freeze_run(&c, &r) {
            _ if !self.stability && s.phase1_stability_cap.is_none() => 0.0,
            Some(frozen) => {
                let opts = RunOptions {
                    steps: 2,
                    ..self.opts()
                };
                self.map_measure(&frozen, opts, &x, "spectral radius")?
            }
            None => return Err(NotEvaluable("no swing patterns recorded".into())),
        };
        let bw = self.model.body_weight();
        let mu = self.model.friction_mu;
        let cyc: Vec<_> = r.samples.iter().filter(|p| p.step < 2).collect();
        // KS sharpness per degree: ≤ ln(n)/k ≈ 1.3° conservative. Angles as metrics.rs
        // defines them.
        let peak_knee_deg = ks_max(
            cyc.iter()
                .map(|p| (p.phi_shank_rad - p.phi_thigh_rad).to_degrees()),
            ANGLE_KS_PER_DEG,
        );
        let peak_hip_deg = ks_max(
            cyc.iter().map(|p| (-p.phi_thigh_rad).to_degrees()),
            ANGLE_KS_PER_DEG,
        );
        // KS sharpness: 1/N m for torques (≤ ln(n) ≈ 7 N m conservative), 100/BW for forces,
        // 2000/m for clearance (≤ 3.5 mm).
        let peak_u = [
            ks_max(cyc.iter().map(|p| p.u_hip_assisted_nm.abs()), 1.0),
            ks_max(cyc.iter().map(|p| p.u_knee_assisted_nm.abs()), 1.0),
            ks_max(cyc.iter().map(|p| p.u_hip_unassisted_nm.abs()), 1.0),
        ];
        // A leg's stance samples; `all = false` drops the first 15 % of the double stance
        // after its touchdown and the last 15 % of the one before its liftoff, where its
        // spring starts from / returns to zero force by construction (the landing itself is
        // held by the landing-leg constraints).
        let n_ds = SAMPLES_PER_PHASE;
        let stance = |assisted: bool, all: bool| {
            let (lands, lifts) = if assisted {
                (PhaseName::DS1, PhaseName::DS2)
            } else {
                (PhaseName::DS2, PhaseName::DS1)
            };
            cyc.iter()
                .enumerate()
                .filter(move |(i, p)| {
                    let swing = if assisted {
                        PhaseName::AS
                    } else {
                        PhaseName::US
                    };
                    if p.phase == swing {
                        return false;
                    }
                    // index within the phase (samples come in blocks of SAMPLES_PER_PHASE)
                    let within = i % n_ds;
                    all || !((p.phase == lifts && within >= n_ds * 85 / 100)
                        || (p.phase == lands && within < n_ds * 15 / 100))
                })
                .map(move |(_, p)| {
                    if assisted {
                        (p.grf_assisted_x_n, p.grf_assisted_y_n)
                    } else {
                        (p.grf_unassisted_x_n, p.grf_unassisted_y_n)
                    }
                })
        };
        let mut min_grf = [0.0; 2];
        let mut friction = [0.0; 2];
        for (k, assisted) in [(0, true), (1, false)] {
            // NIC1 over the stance but the last 15 % of the unloading double stance
            min_grf[k] = ks_min(stance(assisted, false).map(|(_, fy)| fy / bw), 100.0);
            // The cone on the same samples (an unloading leg's |F_x|/F_y is meaningless);
            // |F_x| smoothed by 1 N so the constraint stays differentiable where F_x = 0.
            friction[k] = ks_min(
                stance(assisted, false).map(|(fx, fy)| (mu * fy - fx.hypot(1.0)) / bw),
                100.0,
            );
        }
        let (l1, l2) = (self.model.thigh_length_m, self.model.shank_length_m);
        let as_samples: Vec<_> = cyc
            .iter()
            .filter(|p| p.step == 0 && p.phase == PhaseName::AS)
            .collect();
        let (t0, t1) = (
            as_samples.first().map_or(0.0, |p| p.t_s),
            as_samples.last().map_or(0.0, |p| p.t_s),
        );
        let clearance = ks_min(
            as_samples
                .iter()
                .filter(|p| {
                    let w = (p.t_s - t0) / (t1 - t0).max(1e-9);
                    w >= s.clearance_window[0] && w <= s.clearance_window[1]
                })
                .map(|p| p.y_hip_m - l1 * p.phi_thigh_rad.cos() - l2 * p.phi_shank_rad.cos()),
            2000.0,
        );
        let fin = |v: f64| if v.is_finite() { v } else { 0.0 };
        let tda = a.touchdown();
        let tdu = u.touchdown();
        let compliant = self.model.touchdown == TouchdownModel::Compliant;
        // Touchdown impulse: inside the friction cone after a rigid impact; after a compliant
        // one (impulse across the leg only, which no cone holds) below the sole's allowance.
        let imp_fric = |i: [f64; 2]| {
            if compliant {
                let lim = COMPLIANT_SLIP_BW_S * bw * (1.0 - s.compliant_impulse_margin);
                (lim * lim - (i[0] * i[0] + i[1] * i[1])) / (lim * lim)
            } else {
                (mu * i[1] - i[0].abs()) / (bw * 0.01)
            }
        };
        // The landing leg must load: after a rigid impact it starts at rest along its axis
        // (r̈ is the measure), after a compliant one it must be compressing (ṙ).
        // A leg landing with a bent knee starts compressed (thesis map Γ) and carries
        // k·(l0 − r) at once: with `min_landing_force_bw` set it loads when that force is at
        // least that, whatever r̈; the two ways are joined by a smooth max (KS, ≤ ln 2 / 50).
        let k_leg = self.model.stiffness_n_m;
        let loads = |t: &crate::biped::Touchdown| {
            let moving = if compliant {
                (-t.leading_leg_rd_m_s - s.min_landing_rd_m_s) / 0.1
            } else {
                (-t.leading_leg_rdd_m_s2 - s.min_landing_rdd_m_s2) / 10.0
            };
            match s.min_landing_force_bw {
                None => moving,
                Some(f) => {
                    let compressed = (k_leg * t.leading_leg_compression_m / bw - f) * 10.0;
                    ks_max([moving, compressed].into_iter(), 50.0)
                }
            }
        };
        let mut ineq = vec![
            if self.stability {
                1.0 - s.stability_margin
            } else {
                s.phase1_stability_cap.unwrap_or(1.0)
            } - rho,
            fin(min_grf[0]) - s.min_grf_bw,
            fin(min_grf[1]) - s.min_grf_bw,
            fin(friction[0]) - s.min_friction_margin_bw,
            fin(friction[1]) - s.min_friction_margin_bw,
            (fin(clearance) - s.min_clearance_m) * 10.0,
            -tda.foot_vy_m_s - s.min_touchdown_speed_m_s,
            -tdu.foot_vy_m_s - s.min_touchdown_speed_m_s,
            imp_fric(tda.impulse_n_s),
            imp_fric(tdu.impulse_n_s),
            loads(&tda),
            loads(&tdu),
            tda.trailing_grf_y_n / bw - s.min_trailing_grf_bw,
            tdu.trailing_grf_y_n / bw - s.min_trailing_grf_bw,
            (s.max_torque_nm - peak_u[0]) / 100.0,
            (s.max_torque_nm - peak_u[1]) / 100.0,
            (s.max_torque_nm - peak_u[2]) / 100.0,
            (s.max_step_asymmetry_m - (a.step_length_m - u.step_length_m).abs()) * 10.0,
            (s.max_knee_deg - peak_knee_deg) / 10.0,
            (s.max_hip_deg - peak_hip_deg) / 10.0,
        ];
        // The KS aggregate is within ln(n)/k above the true peak: the least-peak rows subtract
        // that, so they bound the true peak from below.
        let ks_slack_deg = (cyc.len() as f64).ln() / ANGLE_KS_PER_DEG;
        for (least, peak) in [
            (s.min_knee_deg, peak_knee_deg),
            (s.min_hip_deg, peak_hip_deg),
        ] {
            if let Some(least) = least {
                ineq.push((peak - ks_slack_deg - least) / 10.0);
            }
        }
        if let Some(h) = s.min_second_hump_bw {
            for assisted in [true, false] {
                let fy: Vec<f64> = stance(assisted, true).map(|(_, fy)| fy / bw).collect();
                ineq.push(super::metrics::second_prominence(&fy) - h);
            }
        }
        if let Some(m) = s.setpoint_stability_margin {
            // the set-point map's measure counts only once NEC2 does (phase 1 leaves it at 0)
            let bound = if self.stability {
                let rho_sp = self.setpoint_measure(&r, &x)?;
                1.0 - m - rho_sp
            } else {
                0.0
            };
            ineq.push(bound);
        }
        let f = match &self.tracking {
            None => COST_SCALE * cycle_cost(&r),
            Some(tr) => {
                let Some(Controller::Coordination(ran)) = freeze_run(&c, &r) else {
                    return Err(NotEvaluable("no swing patterns recorded".into()));
                };
                let mut f = tr.effort_weight * COST_SCALE * cycle_cost(&r);
                for rms in tr.rms_deg(&ran) {
                    let rms = rms.ok_or_else(|| NotEvaluable("a pattern row is invalid".into()))?;
                    f += tr.joint_weight * rms * rms;
                }
                if let Some((target, w)) = tr.step_length_m {
                    let l = 0.5 * (a.step_length_m + u.step_length_m);
                    f += w * (100.0 * (l - target) / target).powi(2);
                }
                if let Some((target, w)) = tr.stance_pct {
                    let [sa, su] = super::metrics::stance_pcts(&a, &u);
                    f += w * (0.5 * (sa + su) - target).powi(2);
                }
                if let Some(ct) = &tr.cycle {
                    let sim = crate::subject::model_fit::cycle_of_run(&r, &self.model)
                        .ok_or_else(|| NotEvaluable("the cycle's stride is incomplete".into()))?;
                    f += ct.cost(&sim);
                }
                f
            }
        };
        let value = Evaluation { f, eq, ineq };
        Ok(DesignPoint {
            value,
            section: x,
            run: r,
            spectral_radius: rho,
        })
    }
}

impl GaitDesign {
    /// The stability measure of the set-point controller's return map at `x`, the controller
    /// built from this cycle's own samples (continuous set point, the design's gains; its
    /// path is a smooth fit to the samples, so the design's equal-fraction samples serve).
    fn setpoint_measure(&self, r: &RunResult, x: &[f64; 4]) -> Result<f64, NotEvaluable> {
        let cycle: Vec<_> = r.samples.iter().filter(|p| p.step < 2).cloned().collect();
        let mut sp = SetPoint::from_nominal(&cycle, self.gains, None);
        sp.metric_tau_s = self.settings.setpoint_metric_tau_s;
        let ctrl = Controller::SetPoint(sp);
        let opts = RunOptions {
            steps: 2,
            samples_per_phase: 0,
            ..self.opts()
        };
        self.map_measure(&ctrl, opts, x, "set-point spectral radius")
    }

    /// The settings' stability measure of `ctrl`'s return map at `x`, from its forward-difference
    /// Jacobian (relative step 1e-5); `what` names the row in the error.
    fn map_measure(
        &self,
        ctrl: &Controller,
        opts: RunOptions,
        x: &[f64; 4],
        what: &str,
    ) -> Result<f64, NotEvaluable> {
        let sim = Simulator::new(&self.dy, ctrl, opts);
        let mut map = |v: &[f64]| sim.return_map(v);
        let nopt = NewtonOptions {
            fd_rel: 1e-5,
            ..NewtonOptions::default()
        };
        let jac = jacobian(&mut map, x, &nopt).map_err(|f| NotEvaluable(format!("{what}: {f}")))?;
        Ok(match self.settings.stability_measure {
            StabilityMeasure::Gelfand => spectral_bound(&jac),
            StabilityMeasure::SpectralRadius => crate::poincare::spectrum(&jac).1,
            StabilityMeasure::SmoothRadius => crate::poincare::smooth_radius(&jac),
        })
    }

    /// Bounds of the full design vector z ([`Layout`]); the reduced problem takes the
    /// patterns' part.
    pub fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let mut lo = vec![f64::NEG_INFINITY; Layout::N];
        let mut hi = vec![f64::INFINITY; Layout::N];
        let l0 = self.model.rest_length_m;
        // section: hip within the leg's reach and moving forward
        lo[0] = -l0;
        hi[0] = l0;
        lo[1] = 0.5 * l0;
        hi[1] = l0 - 1e-6;
        lo[2] = 0.05;
        hi[2] = 5.0;
        lo[3] = -3.0;
        hi[3] = 3.0;
        for i in Layout::AS_KNEE {
            lo[i] = 0.0; // convex hull ≥ 0: no hyperextension
            hi[i] = 2.8;
        }
        for i in Layout::AS_HIP.chain(Layout::US_HIP) {
            lo[i] = -2.0;
            hi[i] = 2.0;
        }
        lo[Layout::AS_THETA_F] = 0.05;
        hi[Layout::AS_THETA_F] = 1.2;
        lo[Layout::US_THETA_F] = 0.02;
        hi[Layout::US_THETA_F] = 1.2;
        (lo, hi)
    }
}

/// A constraint's name, final value (scaled as in the problem; ≥ 0 feasible for
/// inequalities, 0 for equalities) and multiplier.
pub type ConstraintRow = (String, f64, f64);

/// Result of a design run.
#[derive(Debug, Clone)]
pub struct DesignOutcome {
    pub gait: Gait,
    pub sqp: SqpResult,
    /// Constraint names with their final values (scaled as in the problem) and multipliers.
    pub constraints: Vec<ConstraintRow>,
}

/// Why a design failed.
#[derive(Debug, thiserror::Error)]
pub enum DesignError {
    #[error("gait design: {0}")]
    Sqp(#[from] crate::optim::sqp::SqpError),
    #[error(
        "gait design: the optimiser stopped ({status:?}) at an infeasible point (largest violation {violation:e}: {worst})"
    )]
    Infeasible {
        status: SqpStatus,
        violation: f64,
        worst: String,
        /// Constraint names, final values and multipliers.
        constraints: Vec<ConstraintRow>,
        /// The last design vector.
        z: Vec<f64>,
    },
    #[error("gait design: the final gait could not be completed: {0}")]
    Final(#[from] SolveError),
}

/// The documented default guess: a periodic (unstable) gait at 0.75 m/s with very unequal
/// steps, found from the reference gait G3 by speed continuation (fit/models/design_start_075.json
/// says how; docs/RESULTS.md). G3 itself violates the torque limit sixfold and scuffs, and the
/// reduced-space design does not reach feasibility from it within 150 iterations.
pub fn default_guess() -> Vec<f64> {
    let doc: serde_json::Value = serde_json::from_str(DEFAULT_START_JSON)
        .expect("fit/models/design_start_075.json is valid JSON (checked by a test)");
    serde_json::from_value(doc["z"].clone())
        .expect("fit/models/design_start_075.json holds z (checked by a test)")
}

/// The bytes of fit/models/design_start_075.json.
pub const DEFAULT_START_JSON: &str = include_str!("../../models/design_start_075.json");

/// The compliant-touchdown model's documented default guess and its PD gains
/// (fit/models/compliant_start_096.json): the D-SLIP walker's 0.96 m/s fixed point (k 20 kN/m,
/// α0 71°, 800 J) as a biped with light legs, continued to Table 1's leg masses
/// (`--example slip_homotopy`, docs/RESULTS.md). Periodic but unstable (ρ 0.986 with its gains
/// ε 0.07, Kd 1, its contact checks off), |u| up to 243 N m, its assisted foot 2.3 cm under
/// the ground in mid-swing. The rigid model's default guess does not walk with this model.
pub fn compliant_default_guess() -> (Vec<f64>, Gains) {
    let g = Gait::from_json(COMPLIANT_START_JSON, "fit/models/compliant_start_096.json")
        .expect("fit/models/compliant_start_096.json is a gait (checked by a test)");
    (
        encode(&g.coordination, &g.fixed_point),
        g.coordination.gains,
    )
}

/// The bytes of fit/models/compliant_start_096.json.
pub const COMPLIANT_START_JSON: &str = include_str!("../../models/compliant_start_096.json");

/// G3's design vector: the reference patterns and their fixed point.
pub fn reference_guess() -> Vec<f64> {
    encode(&Coordination::reference(), &Coordination::REFERENCE_SECTION)
}

/// Largest constraint violation the design accepts before Newton polishes the fixed point
/// (periodicity is then re-solved to 1e-12 with the patterns held; the other constraints move
/// by the same order).
pub const ACCEPT_VIOLATION: f64 = 1e-6;

/// The SQP settings of a design solve under `s`.
pub fn sqp_settings(s: &DesignSettings) -> SqpSettings {
    SqpSettings {
        max_iterations: s.max_iterations,
        slow_progress: s.slow_progress,
        tol_kkt: 1e-6,
        tol_feasibility: 1e-9,
        fd_step: 1e-5,
        max_step: 0.1,
        // A feasibility step is the same for every ρ above the multipliers that reach the
        // step bound; a larger ρ only inflates the BFGS update through λ.
        rho_max: 1e3,
        ..SqpSettings::default()
    }
}

/// Names of the constraints [`design`] reports, in its order: [`constraint_names`] without
/// the periodicity rows, which the reduced-space solve ([`super::nested`]) meets by
/// construction.
pub fn design_constraint_names(s: &DesignSettings) -> (Vec<&'static str>, Vec<&'static str>) {
    let (eq, ineq) = constraint_names(s);
    (eq[PERIODICITY_ROWS..].to_vec(), ineq)
}

fn table(problem: &GaitDesign, res: &SqpResult) -> (Vec<ConstraintRow>, (f64, String)) {
    let (eq_names, ineq_names) = design_constraint_names(&problem.settings);
    let mut constraints = Vec::new();
    let mut worst = (0.0, String::new());
    for (k, n) in eq_names.iter().enumerate() {
        let v = res.value.eq[k];
        constraints.push((n.to_string(), v, res.lambda_eq[k]));
        if v.abs() > worst.0 {
            worst = (v.abs(), n.to_string());
        }
    }
    for (k, n) in ineq_names.iter().enumerate() {
        let v = res.value.ineq[k];
        constraints.push((n.to_string(), v, res.lambda_ineq[k]));
        if -v > worst.0 {
            worst = (-v, n.to_string());
        }
    }
    (constraints, worst)
}

/// One SQP solve in the reduced space from the full design vector `z` (its section state is
/// the guess of the first fixed point); the result's `x` is the full vector again.
fn solve_nested(
    problem: &GaitDesign,
    z: &[f64],
    warm: Option<(&[f64], f64)>,
    on_iteration: &(dyn Fn(&IterationRecord) + Sync),
) -> Result<SqpResult, DesignError> {
    let not_evaluable = |e| DesignError::Sqp(crate::optim::sqp::SqpError::Start(e));
    let mut nested = NestedDesign::new(problem, z).map_err(not_evaluable)?;
    let start = Start {
        x: patterns_of(z),
        hessian: warm.map(|w| w.0.to_vec()),
        rho: warm.map(|w| w.1),
    };
    let mut res = solve(
        &nested,
        &start,
        &sqp_settings(&problem.settings),
        on_iteration,
    )?;
    // Cost steps limited by the step bound can end a solve a little off the constraints
    // (measured: 7.5e-4 m/s off the speed after 3 iterations from a feasible start);
    // a short feasibility-only solve from there restores them at nearly the same cost.
    let worst = violation_inf(&res.value);
    if worst > ACCEPT_VIOLATION && worst < RESTORE_BELOW {
        nested.feasibility_only = true;
        let f = res.value.f;
        let log = std::mem::take(&mut res.log);
        let restart = Start {
            x: res.x.clone(),
            ..Start::default()
        };
        let mut r = solve(
            &nested,
            &restart,
            &SqpSettings {
                // f ≡ 0, so every feasible point is optimal: feasible to what the design
                // accepts is done (the KKT test, whose multipliers need not vanish there, kept
                // a restoration at 1.1e-8 for 28 iterations, measured on S03; a tenth of it
                // kept one at 7e-7 for 6 iterations of 6 s, on opensim_subject01)
                tol_feasibility: ACCEPT_VIOLATION,
                tol_kkt: f64::INFINITY,
                max_iterations: RESTORE_ITERATIONS,
                slow_progress: None,
                ..sqp_settings(&problem.settings)
            },
            on_iteration,
        )?;
        if violation_inf(&r.value) < worst {
            // report the true cost at the restored point
            r.value.f = nested
                .inner
                .point(&nested.full_vector(&r.x).map_err(not_evaluable)?)
                .map(|p| p.value.f)
                .unwrap_or(f);
            r.log = log.into_iter().chain(r.log).collect();
            // the stop reported is the optimisation's (the restoration only tidies its point)
            r.status = res.status;
            res = r;
        } else {
            res.log = log;
        }
    }
    res.x = nested.full_vector(&res.x).map_err(not_evaluable)?;
    Ok(res)
}

/// Largest violation a restoration solve starts from (beyond it the design stopped for a
/// reason a feasibility step will not fix).
const RESTORE_BELOW: f64 = 0.05;
/// Iteration limit of a restoration solve.
const RESTORE_ITERATIONS: usize = 30;

/// Run the design from `start` (a full design vector, [`Layout`]) in the reduced space of the
/// patterns ([`super::nested`]), in two phases: (1) everything but NEC2; (2) if the gait found
/// has a spectral radius above 1 − margin, or a set-point margin is set, again from there with
/// NEC2 (and the set-point row) imposed. Phase 1 exists because the stability bound is far more
/// curved than the other functions away from feasibility (measured: it moved by 0.25 over a
/// step of 1e-3 where the linearisation predicted 3e-6) and stalled the line search when
/// imposed from the start.
/// The returned `sqp.x` (and an infeasible stop's `z`) is the full vector: fixed point and
/// patterns.
pub fn design(
    problem: &mut GaitDesign,
    start: &Start,
    on_iteration: &(dyn Fn(&IterationRecord) + Sync),
) -> Result<DesignOutcome, DesignError> {
    problem.stability = problem.settings.impose_stability && problem.settings.stability_from_start;
    let mut res = solve_nested(problem, &start.x, None, on_iteration)?;
    let (mut constraints, mut worst) = table(problem, &res);
    let mut log = res.log.clone();
    if worst.0 <= ACCEPT_VIOLATION {
        let (c, x) = decode(&res.x, problem.gains);
        let rho = solve_gait(
            problem.model,
            &c,
            &x,
            problem.polish_options(),
            &NewtonOptions::default(),
        )
        .ok()
        .map(|g| g.spectral_radius);
        // the set-point row is measured only in phase 2, so a set-point margin always runs it
        if problem.settings.impose_stability
            && !problem.stability
            && (rho.is_none_or(|r| r > 1.0 - problem.settings.stability_margin)
                || problem.settings.setpoint_stability_margin.is_some())
        {
            problem.stability = true;
            let (z, hessian, pen) = (res.x.clone(), res.hessian.clone(), res.rho);
            match solve_nested(problem, &z, Some((&hessian, pen)), on_iteration) {
                Ok(r) => {
                    res = r;
                    (constraints, worst) = table(problem, &res);
                    log.extend(res.log.iter().cloned());
                }
                // Phase 1's gait walks, so a phase 2 that cannot start (its first gradient not
                // evaluable, measured from a phase-1 end near the edge of the walking region)
                // is a design that found no stable gait, not a bad start: report phase 1's gait
                // with the stability bound it misses.
                Err(DesignError::Sqp(e)) => {
                    let rho = rho.unwrap_or(f64::INFINITY);
                    let over = rho - (1.0 - problem.settings.stability_margin);
                    return Err(DesignError::Infeasible {
                        status: SqpStatus::GradientFailed,
                        // with ρ within its bound (a set-point margin started phase 2) the
                        // set-point row was never measured: its violation is unknown
                        violation: if over > 0.0 { over } else { f64::INFINITY },
                        worst: format!(
                            "spectral radius {rho:.4} (the stability phase could not start: {e})"
                        ),
                        constraints,
                        z: res.x,
                    });
                }
                Err(e) => return Err(e),
            }
        }
    }
    res.log = log;
    if worst.0 > ACCEPT_VIOLATION {
        return Err(DesignError::Infeasible {
            status: res.status,
            violation: worst.0,
            worst: worst.1,
            constraints,
            z: res.x,
        });
    }
    // Polish the fixed point with Newton, freeze, and evaluate with the contact checks on.
    let (c, x) = decode(&res.x, problem.gains);
    let newton = NewtonOptions {
        tol: 1e-12,
        ..NewtonOptions::default()
    };
    let mut gait = solve_gait(problem.model, &c, &x, problem.polish_options(), &newton)?;
    gait.setpoint_metric_tau_s = problem.settings.setpoint_metric_tau_s;
    Ok(DesignOutcome {
        gait,
        sqp: res,
        constraints,
    })
}
