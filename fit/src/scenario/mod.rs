//! The thesis's two simulation scenarios on a [`Gait`] (§2.4.2–2.4.3, results §4.3):
//!
//! - [`stabilization`]: Scenario I, gait stabilisation — joint deviations at the first AL over
//!   a hip × knee grid, 50 steps under each controller, tolerable = no failure and peak
//!   |u| < 100 N m (thesis Figure 10);
//! - [`speed`]: Scenario II, speed modulation — repeated push-off impulses at UL, steady-state
//!   speed, cadence and step length per side, Δspeed against impulse with a least-squares line
//!   (thesis Figures 11–13 and 15a).
//!
//! Shared here: the two controllers of a gait, grid axes, the tolerable-range extraction and
//! the least-squares line with R². Every function is plain (no I/O) and returns serde
//! structs; the CLI only reads the gait and writes what these return. Conventions:
//! docs/scenarios.md.

pub mod speed;
pub mod stabilization;

use crate::biped::{BipedParams, RunResult};
use crate::control::Controller;
use crate::gait::Gait;
use serde::{Deserialize, Serialize};

/// Default zero-order-hold rate of the scenarios' set-point controller [Hz]: none, the set
/// point is continuous (re-projected onto the nominal path at every evaluation of the vector
/// field, `NominalSwing::project`), as the coordination controller is and as the thesis's
/// "at each iteration in the simulation" reads. A rate (e.g. 1000, a gait-training robot's
/// servo loop and the exported controller's default) holds set point and torque between
/// samples; held, the set-point map's residual at the gait's fixed point is 1e-3–1e-2 rather
/// than 1e-5 (docs/RESULTS.md).
pub const SETPOINT_RATE_HZ: Option<f64> = None;

/// Default integration tolerance of Scenario I (rtol = atol). Chosen by measurement
/// (docs/scenarios.md, `cargo run --release -p gaitlab-fit --example scenario_tolerance`): on
/// 176 sampled grid points of G3, 1e-8 gives the same survival, steps completed and failure
/// kind as 1e-10 at 175 (the other is a borderline run that fails at step 7 vs step 1) and
/// peak torques within 4e-7 relative, at about half the cost of a coordination run.
pub const STABILIZATION_TOLERANCE: f64 = 1e-8;

/// Default integration tolerance of Scenario II: 1e-10, because Δspeed is a small difference
/// of speeds (at zero impulse it is 1e-10 m/s at 1e-10 and 2e-8 m/s at 1e-8) and the scenario
/// has only 2 × 11 runs.
pub const SPEED_TOLERANCE: f64 = 1e-10;

/// Which controller a scenario run used.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ControllerKind {
    /// The gait's interlimb-coordination controller (its frozen patterns).
    Coordination,
    /// The set-point controller tracking the gait's own cycle (thesis §2.4.1).
    Setpoint,
}

impl ControllerKind {
    /// Both, in output order.
    pub const ALL: [ControllerKind; 2] = [ControllerKind::Coordination, ControllerKind::Setpoint];

    /// The name used in JSON and file names.
    pub fn name(self) -> &'static str {
        match self {
            ControllerKind::Coordination => "coordination",
            ControllerKind::Setpoint => "setpoint",
        }
    }
}

/// Why a scenario could not be run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScenarioError {
    /// A setting is out of range; names the setting.
    #[error("{setting}: {message}")]
    Setting {
        setting: &'static str,
        message: String,
    },
    /// The set-point controller cannot be built because the gait does not walk a cycle.
    #[error("the gait does not complete its own cycle, so it gives no set-point nominal")]
    NoNominal,
}

fn bad(setting: &'static str, message: impl Into<String>) -> ScenarioError {
    ScenarioError::Setting {
        setting,
        message: message.into(),
    }
}

/// The two controllers of a gait: coordination (its frozen patterns) and set-point (its own
/// cycle recorded at 1 kHz as the nominal, held at `setpoint_rate_hz` or continuous, same
/// gains, nearest point with `setpoint_metric_tau_s`, or the gait's own τ without one).
pub fn controllers(
    gait: &Gait,
    setpoint_rate_hz: Option<f64>,
    setpoint_metric_tau_s: Option<f64>,
) -> Result<[(ControllerKind, Controller); 2], ScenarioError> {
    if let Some(r) = setpoint_rate_hz
        && !(r.is_finite() && r > 0.0)
    {
        return Err(bad(
            "setpoint_rate_hz",
            format!("expected a positive rate, found {r}"),
        ));
    }
    crate::control::check_metric_tau_s(setpoint_metric_tau_s)
        .map_err(|m| bad("setpoint_metric_tau_s", m))?;
    let mut sp = gait
        .setpoint_controller(setpoint_rate_hz)
        .ok_or(ScenarioError::NoNominal)?;
    sp.metric_tau_s = setpoint_metric_tau_s.or(sp.metric_tau_s);
    Ok([
        (ControllerKind::Coordination, gait.coordination_controller()),
        (ControllerKind::Setpoint, Controller::SetPoint(sp)),
    ])
}

/// One axis of a grid: `lo`, `lo + step`, … up to `hi` (inclusive).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridAxis {
    pub lo: f64,
    pub hi: f64,
    pub step: f64,
}

impl GridAxis {
    /// The axis values. Each is `lo + k·step` rounded to 1e-9 (so 0 is exactly 0 and the
    /// JSON carries no 4.999999999 artefacts); the count is round((hi − lo)/step) + 1.
    pub fn values(&self, setting: &'static str) -> Result<Vec<f64>, ScenarioError> {
        let GridAxis { lo, hi, step } = *self;
        if !(lo.is_finite() && hi.is_finite() && step.is_finite()) || step <= 0.0 || hi < lo {
            return Err(bad(
                setting,
                format!("expected LO ≤ HI and STEP > 0, found {lo}:{hi}:{step}"),
            ));
        }
        let n = ((hi - lo) / step).round();
        if (lo + n * step - hi).abs() > 1e-6 * step.max(1.0) {
            return Err(bad(
                setting,
                format!(
                    "HI − LO ({}) is not a whole number of steps of {step}",
                    hi - lo
                ),
            ));
        }
        if n > 10_000.0 {
            return Err(bad(setting, format!("{} points is too many", n + 1.0)));
        }
        Ok((0..=n as usize)
            .map(|k| {
                let v = ((lo + k as f64 * step) * 1e9).round() / 1e9;
                if v == 0.0 { 0.0 } else { v }
            })
            .collect())
    }
}

/// A contiguous range of values, with its width.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ValueRange {
    pub lo: f64,
    pub hi: f64,
    /// hi − lo.
    pub width: f64,
}

/// The contiguous run of `ok` points containing the value 0, over points sorted by value:
/// [lo, hi] of the run's first and last values. `None` when 0 is not one of the values or
/// the point at 0 is not ok. Points need not be sorted; duplicates are not expected.
pub fn range_containing_zero(points: &[(f64, bool)]) -> Option<ValueRange> {
    let mut p = points.to_vec();
    p.sort_by(|a, b| a.0.total_cmp(&b.0));
    let z = p.iter().position(|(v, _)| *v == 0.0)?;
    if !p[z].1 {
        return None;
    }
    let mut i = z;
    while i > 0 && p[i - 1].1 {
        i -= 1;
    }
    let mut j = z;
    while j + 1 < p.len() && p[j + 1].1 {
        j += 1;
    }
    Some(ValueRange {
        lo: p[i].0,
        hi: p[j].0,
        width: p[j].0 - p[i].0,
    })
}

/// A least-squares line y = slope·x + intercept with its coefficient of determination.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinearFit {
    pub slope: f64,
    pub intercept: f64,
    /// 1 − SS_res/SS_tot (= Pearson r² for a line with intercept); 1 when every y lies on the
    /// line, including when y is constant.
    pub r2: f64,
    /// Number of points.
    pub n: usize,
}

/// Ordinary least squares of y on x. `None` for fewer than two points, x all equal, or a
/// non-finite value.
pub fn linear_fit(x: &[f64], y: &[f64]) -> Option<LinearFit> {
    let n = x.len();
    if n < 2 || y.len() != n || !x.iter().chain(y).all(|v| v.is_finite()) {
        return None;
    }
    let nf = n as f64;
    let mx = x.iter().sum::<f64>() / nf;
    let my = y.iter().sum::<f64>() / nf;
    let sxx: f64 = x.iter().map(|v| (v - mx) * (v - mx)).sum();
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    if sxx <= 0.0 {
        return None;
    }
    let slope = sxy / sxx;
    let intercept = my - slope * mx;
    let ss_res: f64 = x
        .iter()
        .zip(y)
        .map(|(a, b)| (b - (slope * a + intercept)).powi(2))
        .sum();
    let ss_tot: f64 = y.iter().map(|b| (b - my) * (b - my)).sum();
    let r2 = if ss_tot > 0.0 {
        1.0 - ss_res / ss_tot
    } else {
        1.0
    };
    Some(LinearFit {
        slope,
        intercept,
        r2,
        n,
    })
}

/// Peak |u| over the completed steps of a run, per joint and overall [N m].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunPeaks {
    /// Largest of the three joints.
    pub max_nm: f64,
    pub hip_assisted_nm: f64,
    pub knee_assisted_nm: f64,
    pub hip_unassisted_nm: f64,
}

/// Peaks over a run's completed steps; `None` when no step completed.
pub fn run_peaks(r: &RunResult) -> Option<RunPeaks> {
    if r.steps.is_empty() {
        return None;
    }
    let mut p = RunPeaks::default();
    for s in &r.steps {
        p.hip_assisted_nm = p.hip_assisted_nm.max(s.peak_u_hip_assisted_nm);
        p.knee_assisted_nm = p.knee_assisted_nm.max(s.peak_u_knee_assisted_nm);
        p.hip_unassisted_nm = p.hip_unassisted_nm.max(s.peak_u_hip_unassisted_nm);
    }
    p.max_nm = p
        .hip_assisted_nm
        .max(p.knee_assisted_nm)
        .max(p.hip_unassisted_nm);
    Some(p)
}

/// What a scenario output records about the gait it ran on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GaitInfo {
    /// The gait's own `provenance` (how it was obtained).
    pub provenance: serde_json::Value,
    pub model: BipedParams,
    pub fixed_point: [f64; 4],
    pub spectral_radius: f64,
    /// Spectral radius of the set-point controller's return map at the same fixed point (the
    /// controller the scenario ran: continuous or held), from its forward-difference Jacobian
    /// (relative step 1e-5); `None` where a map of the differences fails. Above 1 the
    /// set-point controller drifts off the nominal gait even from its fixed point.
    pub setpoint_spectral_radius: Option<f64>,
    /// τ [s] the scenario's set-point controller took its nearest point with
    /// (`SetPoint::metric_tau_s`: the setting's, the gait's, or ε·Kd/Kp).
    pub setpoint_metric_tau_s: Option<f64>,
    pub speed_m_s: f64,
    pub cadence_steps_min: f64,
    pub step_length_m: f64,
    /// The gait's own peak |u| over its cycle, largest joint [N m].
    pub peak_torque_nm: f64,
    /// Tolerance the gait was computed at.
    pub tolerance: f64,
    /// Contact rules the gait was computed with (the scenarios use the same).
    pub contact_checks: bool,
}

impl GaitInfo {
    /// The gait's record, with the spectral radius of the return map of the set-point
    /// controller among `controllers` (those [`controllers`] gives) at its fixed point.
    pub fn of(g: &Gait, controllers: &[(ControllerKind, Controller)]) -> Self {
        let dy = crate::biped::Dynamics::new(g.model);
        let opts = crate::poincare::NewtonOptions {
            fd_rel: 1e-5,
            ..Default::default()
        };
        let setpoint = controllers
            .iter()
            .find(|(kind, _)| *kind == ControllerKind::Setpoint);
        let setpoint_metric_tau_s = setpoint.and_then(|(_, ctrl)| match ctrl {
            Controller::SetPoint(sp) => Some(sp.metric_tau_s()),
            _ => None,
        });
        let setpoint_spectral_radius = setpoint
            .and_then(|(_, ctrl)| {
                let sim = crate::biped::Simulator::new(&dy, ctrl, g.run_options());
                let map = &mut |x: &[f64]| sim.return_map(x);
                crate::poincare::jacobian(map, &g.fixed_point, &opts).ok()
            })
            .map(|j| crate::poincare::spectrum(&j).1);
        Self {
            provenance: g.provenance.clone(),
            model: g.model,
            fixed_point: g.fixed_point,
            spectral_radius: g.spectral_radius,
            setpoint_spectral_radius,
            setpoint_metric_tau_s,
            speed_m_s: g.metrics.speed_m_s,
            cadence_steps_min: g.metrics.cadence_steps_min,
            step_length_m: g.metrics.step_length_m,
            peak_torque_nm: g.metrics.peak_torque.max(),
            tolerance: g.tolerance,
            contact_checks: g.contact_checks,
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::gait::reference_gait;
    use std::sync::OnceLock;

    /// G3 of research/biped-spike.md as a Gait (prototype contact rules), solved once.
    pub(crate) fn g3() -> &'static Gait {
        static G: OnceLock<Gait> = OnceLock::new();
        G.get_or_init(|| reference_gait().expect("G3 solves"))
    }

    #[test]
    fn grid_axes_hit_their_ends_and_zero_exactly() {
        let h = GridAxis {
            lo: -100.0,
            hi: 50.0,
            step: 5.0,
        }
        .values("hip")
        .unwrap();
        assert_eq!(h.len(), 31);
        assert_eq!((h[0], h[20], h[30]), (-100.0, 0.0, 50.0));
        let k = GridAxis {
            lo: -0.3,
            hi: 0.3,
            step: 0.1,
        }
        .values("knee")
        .unwrap();
        assert_eq!(k, vec![-0.3, -0.2, -0.1, 0.0, 0.1, 0.2, 0.3]);
        let e = GridAxis {
            lo: 0.0,
            hi: 1.0,
            step: 0.3,
        }
        .values("knee")
        .unwrap_err();
        assert!(e.to_string().starts_with("knee:"), "{e}");
        assert!(
            GridAxis {
                lo: 1.0,
                hi: 0.0,
                step: 1.0
            }
            .values("hip")
            .is_err()
        );
    }

    /// The set point's metric: the setting's τ over the gait's, the gait's over ε·Kd/Kp
    /// (G3's gains: 0.1 × 2 / 1 = 0.2 s); a negative τ is refused by name.
    #[test]
    fn the_set_point_metric_is_the_setting_s_then_the_gait_s() {
        let tau = |g: &Gait, setting: Option<f64>| match controllers(g, Some(1000.0), setting) {
            Ok([_, (_, Controller::SetPoint(sp))]) => sp.metric_tau_s(),
            other => panic!("{other:?}"),
        };
        let mut g = g3().clone();
        assert_eq!(tau(&g, None), 0.2);
        assert_eq!(tau(&g, Some(0.0)), 0.0);
        g.setpoint_metric_tau_s = Some(0.03);
        assert_eq!(tau(&g, None), 0.03);
        assert_eq!(tau(&g, Some(0.05)), 0.05);
        let e = controllers(&g, None, Some(-0.1)).unwrap_err();
        assert!(e.to_string().starts_with("setpoint_metric_tau_s:"), "{e}");
    }

    #[test]
    fn tolerable_range_is_the_run_around_zero() {
        // hand-made: ok at −10, −5, 0, 5; a hole at 10; ok again at 15 (not connected)
        let pts = [
            (15.0, true),
            (-15.0, false),
            (-10.0, true),
            (-5.0, true),
            (0.0, true),
            (5.0, true),
            (10.0, false),
        ];
        let r = range_containing_zero(&pts).unwrap();
        assert_eq!((r.lo, r.hi, r.width), (-10.0, 5.0, 15.0));
        // every point ok: the whole axis
        let all: Vec<(f64, bool)> = (-3..=3).map(|k| (k as f64, true)).collect();
        let r = range_containing_zero(&all).unwrap();
        assert_eq!((r.lo, r.hi, r.width), (-3.0, 3.0, 6.0));
        // only the nominal point: a zero-width range
        let r = range_containing_zero(&[(-1.0, false), (0.0, true), (1.0, false)]).unwrap();
        assert_eq!((r.lo, r.hi, r.width), (0.0, 0.0, 0.0));
        // the nominal point itself intolerable, or absent: no range
        assert!(range_containing_zero(&[(-1.0, true), (0.0, false), (1.0, true)]).is_none());
        assert!(range_containing_zero(&[(-1.0, true), (1.0, true)]).is_none());
    }

    #[test]
    fn linear_fit_matches_hand_computed_values() {
        // x = 0, 1, 2, 3; y = 1, 3, 4, 8. x̄ = 1.5, ȳ = 4, Sxx = 5, Sxy = 11 → slope 2.2,
        // intercept 0.7; fitted 0.7, 2.9, 5.1, 7.3 → SS_res = 0.09 + 0.01 + 1.21 + 0.49 =
        // 1.8, SS_tot = 9 + 1 + 0 + 16 = 26 → R² = 1 − 1.8/26 = 0.930769…
        let f = linear_fit(&[0.0, 1.0, 2.0, 3.0], &[1.0, 3.0, 4.0, 8.0]).unwrap();
        assert!((f.slope - 2.2).abs() < 1e-12);
        assert!((f.intercept - 0.7).abs() < 1e-12);
        assert!((f.r2 - (1.0 - 1.8 / 26.0)).abs() < 1e-12, "{}", f.r2);
        assert_eq!(f.n, 4);
        // exact line: R² = 1; constant y: slope 0, R² 1 (no variance left unexplained)
        let f = linear_fit(&[0.0, 0.02, 0.04], &[0.1, 0.3, 0.5]).unwrap();
        assert!((f.slope - 10.0).abs() < 1e-9 && (f.r2 - 1.0).abs() < 1e-12);
        let f = linear_fit(&[0.0, 1.0], &[2.0, 2.0]).unwrap();
        assert_eq!((f.slope, f.r2), (0.0, 1.0));
        assert!(linear_fit(&[1.0, 1.0], &[0.0, 1.0]).is_none());
        assert!(linear_fit(&[1.0], &[0.0]).is_none());
        assert!(linear_fit(&[0.0, f64::NAN], &[0.0, 1.0]).is_none());
    }
}
