//! Controller export: what a gait-training robot's controller needs to run a gait with either
//! strategy of the thesis — the interlimb-coordination controller (§2.3: Bézier virtual
//! constraints in a normalised phase, PD law of eq. 51) and the set-point controller (§2.4.1:
//! set point along a discretised nominal trajectory) — as one versioned JSON value
//! (controller.json, schema docs/controller.schema.json, documented in
//! docs/controller-export.md), and back.
//!
//! [`export`] turns a [`Gait`] into a [`ControllerFile`] plus the recorded nominal cycle;
//! [`load`] / [`from_json`] read a controller.json back into a [`LoadedController`], whose
//! controllers are bit-for-bit the ones the gait ran (floats are written in their shortest
//! round-trip form and parsed correctly rounded), so simulating it reproduces the gait's fixed
//! point. [`nominal_csv`] and [`nominal_rows`] give the CSV tables and the rows of the replay
//! MCAP that `gaitlab export` writes.

use crate::biped::{BipedParams, Dynamics, PhaseName, RunOptions, Sample, Simulator};
use crate::control::bezier::MAX_DEGREE;
use crate::control::{Controller, Coordination, Gains, NominalSwing, SetPoint, SwingPattern};
use crate::gait::Gait;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::Path;

/// Version of the controller.json layout; bumped on any incompatible change.
pub const CONTROLLER_FORMAT_VERSION: u32 = 2;

/// Value of the `schema` field: names the layout.
pub const CONTROLLER_SCHEMA: &str = "gaitlab.controller";

/// Default zero-order-hold rate of the set-point controller [Hz] (the rate `gaitlab simulate
/// --controller setpoint` runs it at).
pub const DEFAULT_SETPOINT_RATE_HZ: f64 = 1000.0;

/// Sampling period of the recorded nominal cycle [s] (as [`Gait::setpoint_controller`]).
pub const NOMINAL_SAMPLE_PERIOD_S: f64 = 0.001;

/// File names of the nominal-trajectory CSV tables written beside controller.json.
pub const ASSISTED_CSV: &str = "nominal_assisted.csv";
/// See [`ASSISTED_CSV`].
pub const UNASSISTED_CSV: &str = "nominal_unassisted.csv";

/// Joint names in the file's joint order (the order of the torque vector (u1, u2, u3)).
pub const JOINT_NAMES: [&str; 3] = ["assisted_hip", "assisted_knee", "unassisted_hip"];

/// Units of the file's quantities.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Units {
    /// "rad".
    pub angle: String,
    /// "rad/s".
    pub angular_velocity: String,
    /// "rad/s^2".
    pub angular_acceleration: String,
    /// "N m".
    pub torque: String,
    /// "s".
    pub time: String,
}

impl Default for Units {
    fn default() -> Self {
        Self {
            angle: "rad".into(),
            angular_velocity: "rad/s".into(),
            angular_acceleration: "rad/s^2".into(),
            torque: "N m".into(),
            time: "s".into(),
        }
    }
}

/// One actuated joint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Joint {
    /// `assisted_hip`, `assisted_knee` or `unassisted_hip`.
    pub name: String,
    /// Torque input of the model driving it (`u1`, `u2`, `u3`).
    pub torque_input: String,
    /// The swing in which it is controlled (`assisted` or `unassisted`).
    pub controlled_in_swing: String,
    /// Its controlled coordinate in the model's absolute angles.
    pub coordinate: String,
    /// When the coordinate is positive.
    pub positive_when: String,
    /// Peak |u| of the nominal gait [N m] (what the actuator must deliver).
    pub peak_nominal_torque_nm: f64,
}

/// The phase variable of one swing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhaseVariable {
    /// The angle used as θ (`phi_unassisted`: the unassisted (stance) leg's angle in the
    /// assisted swing; `phi_assisted` in the unassisted swing).
    pub angle: String,
    /// θ_s [rad].
    pub theta_start_rad: f64,
    /// θ_f [rad].
    pub theta_end_rad: f64,
    /// "s = (theta - theta_start_rad) / (theta_end_rad - theta_start_rad)".
    pub normalisation: String,
    /// `none`: s is not clamped; the polynomial is evaluated as is outside [0, 1] (the swing
    /// ends at touchdown, not at s = 1).
    pub clamping: String,
    /// Whether θ_s, α_0 and α_1 are re-set from the state at the start of each swing
    /// (`match_start`); false for a gait.json (patterns frozen at the fixed point).
    pub rematch_at_swing_start: bool,
}

/// The Bézier virtual constraints of one swing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SwingExport {
    /// `assisted` or `unassisted`.
    pub swing: String,
    /// Controlled joints, in row order.
    pub joints: Vec<String>,
    /// Phase variable.
    pub phase_variable: PhaseVariable,
    /// Degree M of every row.
    pub bezier_degree: usize,
    /// α_0..α_M per joint [rad]: h_d(s) = Σ α_k C(M,k) s^k (1 − s)^(M−k).
    pub coefficients_rad: Vec<Vec<f64>>,
}

/// The coordination strategy.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CoordinationExport {
    /// The control law in words.
    pub law: String,
    /// Kp, Kd, ε of v = −(Kd/ε) ẏ − (Kp/ε²) y.
    pub gains: Gains,
    /// Assisted swing, then unassisted swing.
    pub swings: Vec<SwingExport>,
}

/// A discretised nominal swing, one row per point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NominalExport {
    /// Controlled joints, in column order.
    pub joints: Vec<String>,
    /// Number of points.
    pub samples: usize,
    /// Time of each point from the start of the nominal cycle (the assisted leg's lift-off at
    /// the fixed point) [s]; information only, the controller selects points by position.
    pub t_s: Vec<f64>,
    /// q_c per point [rad].
    pub position_rad: Vec<Vec<f64>>,
    /// q̇_c per point [rad/s].
    pub velocity_rad_s: Vec<Vec<f64>>,
    /// q̈_c per point [rad/s²] (central differences of the recorded velocities).
    pub acceleration_rad_s2: Vec<Vec<f64>>,
    /// The same table as CSV, beside controller.json.
    pub csv: String,
}

/// The set-point strategy.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SetPointExport {
    /// The control law in words.
    pub law: String,
    /// Zero-order-hold rate of the torque [Hz].
    pub rate_hz: f64,
    /// Kp, Kd, ε (the coordination controller's).
    pub gains: Gains,
    /// τ [s] of the nearest-point metric: the gait's `setpoint_metric_tau_s`; absent (the
    /// gait has none): ε·Kd/Kp.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub metric_tau_s: Option<f64>,
    /// Sampling period of the nominal cycle the points come from [s].
    pub nominal_sample_period_s: f64,
    /// Assisted swing (assisted hip, assisted knee).
    pub assisted: NominalExport,
    /// Unassisted swing (unassisted hip).
    pub unassisted: NominalExport,
}

/// Where the nominal gait starts and how it was simulated (to reproduce it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Start {
    /// The fixed point on S_AL (assisted lift-off): x − z_U [m], y [m], ẋ [m/s], ẏ [m/s].
    pub section_state: [f64; 4],
    /// Names of `section_state`'s entries.
    pub section_names: Vec<String>,
    /// Integration tolerance (rtol = atol).
    pub tolerance: f64,
    /// Physical contact checks on (docs/MODEL.md).
    pub contact_checks: bool,
}

/// What the nominal gait is (information for the operator).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GaitSummary {
    /// [m/s].
    pub speed_m_s: f64,
    /// [steps/min].
    pub cadence_steps_min: f64,
    /// [m].
    pub step_length_m: f64,
    /// [s].
    pub cycle_time_s: f64,
    /// Largest |λ| of the Poincaré map (< 1: stable).
    pub spectral_radius: f64,
    /// ‖P(x*) − x*‖∞.
    pub fixed_point_residual: f64,
}

/// controller.json.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerFile {
    /// [`CONTROLLER_SCHEMA`].
    pub schema: String,
    /// [`CONTROLLER_FORMAT_VERSION`].
    pub format_version: u32,
    /// Units.
    pub units: Units,
    /// How the model's angles are defined.
    pub angle_convention: String,
    /// Joints in torque-vector order.
    pub joints: Vec<Joint>,
    /// Saturation |u| ≤ limit on every joint [N m]; `null`: none (exact linearisation).
    pub torque_limit_nm: Option<f64>,
    /// The coordination strategy.
    pub coordination: CoordinationExport,
    /// The set-point strategy.
    pub setpoint: SetPointExport,
    /// The model the gait was found for (the plant the gains assume).
    pub model: BipedParams,
    /// The nominal gait's start.
    pub start: Start,
    /// The nominal gait.
    pub gait: GaitSummary,
    /// Where it came from (the gait's provenance and the exporter's).
    #[serde(default)]
    pub provenance: serde_json::Value,
}

/// Why a gait could not be exported or a controller.json not used.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// The nominal cycle could not be recorded.
    #[error("the gait does not complete a cycle from its fixed point: {0}")]
    Walk(String),
    /// Bad argument.
    #[error("{0}")]
    Argument(String),
    /// File not readable.
    #[error("{path}: cannot read: {source}")]
    Read {
        /// file
        path: String,
        /// cause
        source: std::io::Error,
    },
    /// Not JSON of this layout.
    #[error("{path}: line {line}, column {column}: not a controller.json: {message}")]
    Parse {
        /// file
        path: String,
        /// line
        line: usize,
        /// column
        column: usize,
        /// serde's message
        message: String,
    },
    /// A field with an unusable value.
    #[error("{path}: field `{field}`: {message}")]
    Invalid {
        /// file
        path: String,
        /// JSON path of the field
        field: String,
        /// what was expected
        message: String,
    },
}

/// An exported gait: the file and the nominal cycle it was made from.
#[derive(Debug, Clone)]
pub struct Export {
    /// controller.json.
    pub file: ControllerFile,
    /// The recorded nominal cycle (two steps from the fixed point, every
    /// [`NOMINAL_SAMPLE_PERIOD_S`]).
    pub nominal: Vec<Sample>,
}

const SECTION_NAMES: [&str; 4] = ["x_minus_z_u_m", "y_m", "xd_m_s", "yd_m_s"];
const NORMALISATION: &str = "s = (theta - theta_start_rad) / (theta_end_rad - theta_start_rad)";
const ANGLE_CONVENTION: &str = "Sagittal plane, walking towards +x, y up. A link's absolute angle phi is measured \
from the upward vertical at its distal end, positive when its proximal end is ahead of its distal end \
(phi_unassisted, phi_assisted: leg angles, foot to hip; phi_thigh: knee to hip; phi_shank: ankle to knee). \
In the assisted swing phi_assisted is the two-link leg (thigh, shank); in stance it is the leg line.";
const COORDINATION_LAW: &str = "Virtual constraints y = q_c - h_d(s(theta)), enforced by input-output \
linearisation with v = -(Kd/epsilon) dy/dt - (Kp/epsilon^2) y (thesis eqs. 46-51); in double stance no torque.";
const SETPOINT_LAW: &str = "Set point k along the current swing's table: from the last one of this swing \
(0 at its start) step forward while the distance |q_c - Q_d[k]|^2 + tau^2 |dq_c/dt - V_d[k]|^2 falls, \
tau = metric_tau_s [s] (epsilon*Kd/Kp where the file has none), the step taken only at the hold instants; v = A_d[k] - (Kd/epsilon)(dq_c/dt - V_d[k]) \
- (Kp/epsilon^2)(q_c - Q_d[k]) through the same input-output linearisation, the torque held constant for \
1/rate_hz (thesis eqs. 56-62, set point along the path in position and velocity); in double stance no torque.";

/// The nominal cycle: the coordination gait run from its fixed point for two steps, sampled
/// every [`NOMINAL_SAMPLE_PERIOD_S`] (exactly the run [`Gait::setpoint_controller`] records).
pub fn nominal_cycle(gait: &Gait) -> Result<Vec<Sample>, ExportError> {
    let dy = Dynamics::new(gait.model);
    let ctrl = gait.coordination_controller();
    let opts = RunOptions {
        sample_period_s: NOMINAL_SAMPLE_PERIOD_S,
        ..gait.run_options()
    };
    let r = Simulator::new(&dy, &ctrl, opts).run(&gait.fixed_point);
    match r.failure {
        Some(f) => Err(ExportError::Walk(f.to_string())),
        None => Ok(r.samples),
    }
}

/// Times of the points [`SetPoint::from_nominal`] keeps for one swing (it drops the first and
/// last sample of the phase, which have no central difference).
fn nominal_times(samples: &[Sample], phase: PhaseName) -> Vec<f64> {
    let t: Vec<f64> = samples
        .iter()
        .filter(|s| s.phase == phase)
        .map(|s| s.t_s)
        .collect();
    if t.len() < 3 {
        return Vec::new();
    }
    t[1..t.len() - 1].to_vec()
}

fn nominal_export(
    n: &NominalSwing,
    rows: usize,
    joints: &[&str],
    t_s: Vec<f64>,
    csv: &str,
) -> NominalExport {
    let cut = |v: &[[f64; 2]]| v.iter().map(|p| p[..rows].to_vec()).collect::<Vec<_>>();
    NominalExport {
        joints: joints.iter().map(|s| s.to_string()).collect(),
        samples: n.q.len(),
        t_s,
        position_rad: cut(&n.q),
        velocity_rad_s: cut(&n.v),
        acceleration_rad_s2: cut(&n.a),
        csv: csv.to_string(),
    }
}

fn swing_export(p: &SwingPattern, swing: &str, angle: &str, joints: &[&str]) -> SwingExport {
    SwingExport {
        swing: swing.to_string(),
        joints: joints.iter().map(|s| s.to_string()).collect(),
        phase_variable: PhaseVariable {
            angle: angle.to_string(),
            theta_start_rad: p.theta_start_rad,
            theta_end_rad: p.theta_end_rad,
            normalisation: NORMALISATION.to_string(),
            clamping: "none".to_string(),
            rematch_at_swing_start: p.match_start,
        },
        bezier_degree: p
            .coefficients
            .first()
            .map_or(0, |r| r.len().saturating_sub(1)),
        coefficients_rad: p.coefficients.clone(),
    }
}

/// Export a gait: its coordination controller, and the set-point controller whose nominal
/// trajectory is the gait's own cycle, held at `setpoint_rate_hz`.
pub fn export(gait: &Gait, setpoint_rate_hz: f64) -> Result<Export, ExportError> {
    if !(setpoint_rate_hz.is_finite() && setpoint_rate_hz > 0.0) {
        return Err(ExportError::Argument(format!(
            "set-point rate {setpoint_rate_hz} Hz: expected a finite rate > 0"
        )));
    }
    let c = &gait.coordination;
    for (name, p) in [("assisted", &c.assisted), ("unassisted", &c.unassisted)] {
        let m = p.coefficients.first().map_or(0, Vec::len);
        if !(2..=MAX_DEGREE + 1).contains(&m) || p.coefficients.iter().any(|r| r.len() != m) {
            return Err(ExportError::Argument(format!(
                "coordination.{name}: expected rows of equal length 2..={} (Bézier degree 1..={MAX_DEGREE})",
                MAX_DEGREE + 1
            )));
        }
    }
    let nominal = nominal_cycle(gait)?;
    let sp = gait.setpoint_on(&nominal, Some(setpoint_rate_hz));
    if sp.assisted.q.is_empty() || sp.unassisted.q.is_empty() {
        return Err(ExportError::Walk(
            "the nominal cycle has a swing with fewer than 3 samples".into(),
        ));
    }
    let pk = gait.metrics.peak_torque;
    let joint = |i: usize, swing: &str, coordinate: &str, positive: &str, peak: f64| Joint {
        name: JOINT_NAMES[i].to_string(),
        torque_input: format!("u{}", i + 1),
        controlled_in_swing: swing.to_string(),
        coordinate: coordinate.to_string(),
        positive_when: positive.to_string(),
        peak_nominal_torque_nm: peak,
    };
    let file = ControllerFile {
        schema: CONTROLLER_SCHEMA.to_string(),
        format_version: CONTROLLER_FORMAT_VERSION,
        units: Units::default(),
        angle_convention: ANGLE_CONVENTION.to_string(),
        joints: vec![
            joint(
                0,
                "assisted",
                "q3 = phi_thigh - phi_unassisted",
                "the assisted thigh's knee end is ahead of the unassisted leg line (hip flexion relative to the stance leg)",
                pk.hip_assisted_nm,
            ),
            joint(
                1,
                "assisted",
                "q4 = phi_shank - phi_thigh",
                "the knee is flexed (the ankle behind the thigh's line); 0 = straight",
                pk.knee_assisted_nm,
            ),
            joint(
                2,
                "unassisted",
                "phi_unassisted - phi_assisted",
                "the unassisted foot is ahead of the assisted leg line (hip flexion relative to the stance leg)",
                pk.hip_unassisted_nm,
            ),
        ],
        torque_limit_nm: c.torque_limit_nm,
        coordination: CoordinationExport {
            law: COORDINATION_LAW.to_string(),
            gains: c.gains,
            swings: vec![
                swing_export(&c.assisted, "assisted", "phi_unassisted", &JOINT_NAMES[..2]),
                swing_export(
                    &c.unassisted,
                    "unassisted",
                    "phi_assisted",
                    &JOINT_NAMES[2..],
                ),
            ],
        },
        setpoint: SetPointExport {
            law: SETPOINT_LAW.to_string(),
            rate_hz: setpoint_rate_hz,
            gains: c.gains,
            metric_tau_s: sp.metric_tau_s,
            nominal_sample_period_s: NOMINAL_SAMPLE_PERIOD_S,
            assisted: nominal_export(
                &sp.assisted,
                2,
                &JOINT_NAMES[..2],
                nominal_times(&nominal, PhaseName::AS),
                ASSISTED_CSV,
            ),
            unassisted: nominal_export(
                &sp.unassisted,
                1,
                &JOINT_NAMES[2..],
                nominal_times(&nominal, PhaseName::US),
                UNASSISTED_CSV,
            ),
        },
        model: gait.model,
        start: Start {
            section_state: gait.fixed_point,
            section_names: SECTION_NAMES.iter().map(|s| s.to_string()).collect(),
            tolerance: gait.tolerance,
            contact_checks: gait.contact_checks,
        },
        gait: GaitSummary {
            speed_m_s: gait.metrics.speed_m_s,
            cadence_steps_min: gait.metrics.cadence_steps_min,
            step_length_m: gait.metrics.step_length_m,
            cycle_time_s: gait.metrics.cycle_time_s,
            spectral_radius: gait.spectral_radius,
            fixed_point_residual: gait.fixed_point_residual,
        },
        provenance: serde_json::json!({
            "exporter": format!("gaitlab-fit {}", env!("CARGO_PKG_VERSION")),
            "gait_format_version": gait.format_version,
            "gait_provenance": gait.provenance,
        }),
    };
    Ok(Export { file, nominal })
}

impl ControllerFile {
    /// JSON text (pretty, trailing newline).
    pub fn to_json(&self) -> String {
        let mut s = serde_json::to_string_pretty(self).expect("a controller file serialises");
        s.push('\n');
        s
    }
}

/// The controllers of a controller.json, ready to simulate.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadedController {
    /// The model.
    pub model: BipedParams,
    /// The coordination controller's patterns and gains.
    pub coordination: Coordination,
    /// The set-point controller.
    pub setpoint: SetPoint,
    /// The nominal gait's section state on S_AL.
    pub start_section: [f64; 4],
    /// Run options the nominal gait was computed with (two steps, no samples).
    pub run_options: RunOptions,
}

impl LoadedController {
    /// The coordination strategy as a simulator controller.
    pub fn coordination_controller(&self) -> Controller {
        Controller::Coordination(self.coordination.clone())
    }

    /// The set-point strategy as a simulator controller.
    pub fn setpoint_controller(&self) -> Controller {
        Controller::SetPoint(self.setpoint.clone())
    }
}

/// Read and check a controller.json.
pub fn load(path: &Path) -> Result<LoadedController, ExportError> {
    let p = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| ExportError::Read {
        path: p.clone(),
        source,
    })?;
    from_json(&text, &p)
}

/// Parse and check controller.json text (`path` names it in errors) into simulator
/// controllers.
pub fn from_json(text: &str, path: &str) -> Result<LoadedController, ExportError> {
    let f: ControllerFile = serde_json::from_str(text).map_err(|e| ExportError::Parse {
        path: path.to_string(),
        line: e.line(),
        column: e.column(),
        message: e.to_string(),
    })?;
    to_controllers(&f, path)
}

fn finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// Check a parsed file and build its controllers.
pub fn to_controllers(f: &ControllerFile, path: &str) -> Result<LoadedController, ExportError> {
    let bad = |field: &str, message: String| ExportError::Invalid {
        path: path.to_string(),
        field: field.to_string(),
        message,
    };
    if f.schema != CONTROLLER_SCHEMA {
        return Err(bad(
            "schema",
            format!("expected \"{CONTROLLER_SCHEMA}\", found \"{}\"", f.schema),
        ));
    }
    if f.format_version != CONTROLLER_FORMAT_VERSION {
        return Err(bad(
            "format_version",
            format!(
                "expected {CONTROLLER_FORMAT_VERSION}, found {} (written by another gaitlab version)",
                f.format_version
            ),
        ));
    }
    if f.units != Units::default() {
        return Err(bad("units", "expected rad, rad/s, rad/s^2, N m, s".into()));
    }
    let names: Vec<&str> = f.joints.iter().map(|j| j.name.as_str()).collect();
    if names != JOINT_NAMES {
        return Err(bad(
            "joints",
            format!("expected the joints {JOINT_NAMES:?} in this order, found {names:?}"),
        ));
    }
    f.model
        .validate()
        .map_err(|e| bad("model", e.to_string()))?;
    if !finite(&f.start.section_state) {
        return Err(bad(
            "start.section_state",
            "expected four finite numbers".into(),
        ));
    }
    if !(f.start.tolerance.is_finite() && f.start.tolerance > 0.0) {
        return Err(bad(
            "start.tolerance",
            "expected a finite number > 0".into(),
        ));
    }
    if let Some(l) = f.torque_limit_nm
        && !(l.is_finite() && l > 0.0)
    {
        return Err(bad(
            "torque_limit_nm",
            "expected null or a finite number > 0".into(),
        ));
    }
    let g = f.coordination.gains;
    if !(finite(&[g.kp, g.kd, g.epsilon]) && g.epsilon > 0.0) {
        return Err(bad(
            "coordination.gains",
            "expected finite kp, kd and epsilon > 0".into(),
        ));
    }
    let swings = &f.coordination.swings;
    if swings.len() != 2 {
        return Err(bad(
            "coordination.swings",
            format!(
                "expected 2 swings (assisted, unassisted), found {}",
                swings.len()
            ),
        ));
    }
    let mut patterns = Vec::with_capacity(2);
    for (k, (swing, angle, joints)) in [
        ("assisted", "phi_unassisted", &JOINT_NAMES[..2]),
        ("unassisted", "phi_assisted", &JOINT_NAMES[2..]),
    ]
    .into_iter()
    .enumerate()
    {
        let s = &swings[k];
        let field = |x: &str| format!("coordination.swings[{k}].{x}");
        if s.swing != swing || s.phase_variable.angle != angle {
            return Err(bad(
                &field("swing"),
                format!("expected swing \"{swing}\" with phase angle \"{angle}\""),
            ));
        }
        if s.joints.iter().map(String::as_str).collect::<Vec<_>>() != joints {
            return Err(bad(&field("joints"), format!("expected {joints:?}")));
        }
        if s.phase_variable.clamping != "none" || s.phase_variable.normalisation != NORMALISATION {
            return Err(bad(
                &field("phase_variable"),
                format!("expected clamping \"none\" and normalisation \"{NORMALISATION}\""),
            ));
        }
        let pv = &s.phase_variable;
        if !finite(&[pv.theta_start_rad, pv.theta_end_rad])
            || (pv.theta_end_rad - pv.theta_start_rad).abs() <= 1e-9
        {
            return Err(bad(
                &field("phase_variable"),
                "θ_s and θ_f must be finite and differ".into(),
            ));
        }
        let m = s.bezier_degree;
        if !(1..=MAX_DEGREE).contains(&m)
            || s.coefficients_rad.len() != joints.len()
            || s.coefficients_rad
                .iter()
                .any(|r| r.len() != m + 1 || !finite(r))
        {
            return Err(bad(
                &field("coefficients_rad"),
                format!(
                    "expected {} rows of bezier_degree + 1 = {} finite numbers (degree 1..={MAX_DEGREE})",
                    joints.len(),
                    m + 1
                ),
            ));
        }
        patterns.push(SwingPattern {
            coefficients: s.coefficients_rad.clone(),
            theta_start_rad: pv.theta_start_rad,
            theta_end_rad: pv.theta_end_rad,
            match_start: pv.rematch_at_swing_start,
        });
    }
    let sp = &f.setpoint;
    if !(sp.rate_hz.is_finite() && sp.rate_hz > 0.0) {
        return Err(bad("setpoint.rate_hz", "expected a finite rate > 0".into()));
    }
    if sp
        .metric_tau_s
        .is_some_and(|t| !crate::control::valid_metric_tau_s(t))
    {
        return Err(bad(
            "setpoint.metric_tau_s",
            format!("expected {}", crate::control::METRIC_TAU_EXPECTED),
        ));
    }
    let nominal = |n: &NominalExport,
                   field: &str,
                   joints: &[&str]|
     -> Result<NominalSwing, ExportError> {
        let cols = joints.len();
        let ok = n.joints.iter().map(String::as_str).collect::<Vec<_>>() == joints
            && n.samples > 0
            && n.t_s.len() == n.samples
            && finite(&n.t_s)
            && n.t_s.windows(2).all(|w| w[1] > w[0])
            && [&n.position_rad, &n.velocity_rad_s, &n.acceleration_rad_s2]
                .iter()
                .all(|t| t.len() == n.samples && t.iter().all(|r| r.len() == cols && finite(r)));
        if !ok {
            return Err(bad(
                field,
                format!(
                    "expected joints {joints:?}, `samples` increasing finite times in t_s and `samples` rows of {cols} finite numbers in position_rad, velocity_rad_s and acceleration_rad_s2"
                ),
            ));
        }
        let pad = |t: &[Vec<f64>]| {
            t.iter()
                .map(|r| [r[0], if cols > 1 { r[1] } else { 0.0 }])
                .collect::<Vec<[f64; 2]>>()
        };
        Ok(NominalSwing::new(
            &n.t_s,
            pad(&n.position_rad),
            pad(&n.velocity_rad_s),
            pad(&n.acceleration_rad_s2),
            cols,
        ))
    };
    let setpoint = SetPoint {
        assisted: nominal(&sp.assisted, "setpoint.assisted", &JOINT_NAMES[..2])?,
        unassisted: nominal(&sp.unassisted, "setpoint.unassisted", &JOINT_NAMES[2..])?,
        gains: sp.gains,
        rate_hz: Some(sp.rate_hz),
        torque_limit_nm: f.torque_limit_nm,
        metric_tau_s: sp.metric_tau_s,
    };
    let unassisted = patterns.pop().expect("two patterns");
    let assisted = patterns.pop().expect("two patterns");
    Ok(LoadedController {
        model: f.model,
        coordination: Coordination {
            assisted,
            unassisted,
            gains: g,
            torque_limit_nm: f.torque_limit_nm,
        },
        setpoint,
        start_section: f.start.section_state,
        run_options: RunOptions {
            tolerance: f.start.tolerance,
            contact_checks: f.start.contact_checks,
            ..RunOptions::default()
        },
    })
}

/// The CSV form of a nominal swing: `index,t_s`, then per joint `q_<joint>_rad`, then
/// `v_<joint>_rad_s`, then `a_<joint>_rad_s2`; numbers in shortest round-trip form.
pub fn nominal_csv(n: &NominalExport) -> String {
    let mut s = String::from("index,t_s");
    for (prefix, unit) in [("q", "rad"), ("v", "rad_s"), ("a", "rad_s2")] {
        for j in &n.joints {
            let _ = write!(s, ",{prefix}_{j}_{unit}");
        }
    }
    s.push('\n');
    for k in 0..n.samples {
        let _ = write!(s, "{k},{}", n.t_s.get(k).copied().unwrap_or(f64::NAN));
        for t in [&n.position_rad, &n.velocity_rad_s, &n.acceleration_rad_s2] {
            for v in &t[k] {
                let _ = write!(s, ",{v}");
            }
        }
        s.push('\n');
    }
    s
}

/// One message of the replay MCAP's `/nominal/joints` channel: the nominal gait's joint
/// coordinates at one sample (schema in docs/controller-export.md).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct NominalRow {
    /// Time from the start of the cycle [s].
    pub t_s: f64,
    /// AS, DS1, US or DS2.
    pub phase: PhaseName,
    /// θ of the swing in progress [rad] (`None` in double stance).
    pub theta_rad: Option<f64>,
    /// Normalised phase s of the swing in progress (`None` in double stance).
    pub s: Option<f64>,
    /// φ_thigh − φ_U [rad].
    pub assisted_hip_rad: f64,
    /// φ_shank − φ_thigh [rad] (0 in the assisted leg's stance: straight knee).
    pub assisted_knee_rad: f64,
    /// φ_U − φ_A [rad].
    pub unassisted_hip_rad: f64,
    /// Rates of the three [rad/s].
    pub assisted_hip_rad_s: f64,
    /// See above.
    pub assisted_knee_rad_s: f64,
    /// See above.
    pub unassisted_hip_rad_s: f64,
    /// Torques u1, u2, u3 [N m].
    pub assisted_hip_nm: f64,
    /// See above.
    pub assisted_knee_nm: f64,
    /// See above.
    pub unassisted_hip_nm: f64,
    /// Whether the joint's coordinate is the one the controller enforces now.
    pub controlled: [bool; 3],
}

/// The replay rows of a nominal cycle under the coordination patterns `c`.
pub fn nominal_rows(samples: &[Sample], c: &Coordination) -> Vec<NominalRow> {
    let phase = |p: &SwingPattern, th: f64| {
        (th - p.theta_start_rad) / (p.theta_end_rad - p.theta_start_rad)
    };
    samples
        .iter()
        .map(|s| {
            let (theta, sv) = match s.phase {
                PhaseName::AS => (
                    Some(s.phi_unassisted_rad),
                    Some(phase(&c.assisted, s.phi_unassisted_rad)),
                ),
                PhaseName::US => (
                    Some(s.phi_thigh_rad),
                    Some(phase(&c.unassisted, s.phi_thigh_rad)),
                ),
                _ => (None, None),
            };
            NominalRow {
                t_s: s.t_s,
                phase: s.phase,
                theta_rad: theta,
                s: sv,
                assisted_hip_rad: s.phi_thigh_rad - s.phi_unassisted_rad,
                assisted_knee_rad: s.phi_shank_rad - s.phi_thigh_rad,
                unassisted_hip_rad: s.phi_unassisted_rad - s.phi_thigh_rad,
                assisted_hip_rad_s: s.phid_thigh_rad_s - s.phid_unassisted_rad_s,
                assisted_knee_rad_s: s.phid_shank_rad_s - s.phid_thigh_rad_s,
                unassisted_hip_rad_s: s.phid_unassisted_rad_s - s.phid_thigh_rad_s,
                assisted_hip_nm: s.u_hip_assisted_nm,
                assisted_knee_nm: s.u_knee_assisted_nm,
                unassisted_hip_nm: s.u_hip_unassisted_nm,
                controlled: [
                    s.phase == PhaseName::AS,
                    s.phase == PhaseName::AS,
                    s.phase == PhaseName::US,
                ],
            }
        })
        .collect()
}

#[cfg(test)]
mod tests;
