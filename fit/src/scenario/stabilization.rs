//! Scenario I, gait stabilisation (thesis §2.4.2, Figure 10): from the gait's fixed point,
//! deviate the assisted hip (% of its nominal q3) and knee (degrees) at the first AL, walk
//! `steps` steps under each controller, and call a deviation tolerable when the run does not
//! fail and its peak |u| (largest of the three joints, over every completed step) stays below
//! the torque limit (100 N m). Grid points run in parallel (rayon, on the caller's pool);
//! results are deterministic and in grid order (controller, then hip, then knee).

use super::{
    ControllerKind, GaitInfo, GridAxis, RunPeaks, SETPOINT_RATE_HZ, STABILIZATION_TOLERANCE,
    ScenarioError, ValueRange, controllers, range_containing_zero, run_peaks,
};
use crate::biped::{Dynamics, RunOptions, Simulator, StartBelowGround};
use crate::control::Controller;
use crate::gait::Gait;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Settings of a stabilisation run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StabilizationSettings {
    /// Steps per run (thesis: 50).
    pub steps: usize,
    /// Hip deviation axis [% of the nominal assisted hip angle q3 at AL].
    pub hip_dev_pct: GridAxis,
    /// Knee deviation axis [deg].
    pub knee_dev_deg: GridAxis,
    /// A run is tolerable when its peak |u| is below this [N m] (thesis: 100).
    pub torque_limit_nm: f64,
    /// Zero-order-hold rate of the set-point controller [Hz]; `None` (null): continuous.
    pub setpoint_rate_hz: Option<f64>,
    /// τ [s] of the set-point controller's nearest-point metric (`SetPoint::metric_tau_s`);
    /// `None` (null): the gait's `setpoint_metric_tau_s`, else ε·Kd/Kp.
    #[serde(default)]
    pub setpoint_metric_tau_s: Option<f64>,
    /// Integration tolerance (rtol = atol).
    pub tolerance: f64,
    /// A deviation that puts the assisted foot below the ground at AL: a toe scuff at t = 0
    /// (`scuff`, the default) or a foot that passes up through the ground (`pass_through`,
    /// which the thesis's negative hip range needs).
    pub start_below_ground: StartBelowGround,
}

impl Default for StabilizationSettings {
    /// 31 × 31: hip −100 … +50 % in 5 % steps (the thesis's coordination range is
    /// [−100 %, +50 %]), knee −45 … +45° in 3° steps (wide enough for its 34° and 42°).
    fn default() -> Self {
        Self {
            steps: 50,
            hip_dev_pct: GridAxis {
                lo: -100.0,
                hi: 50.0,
                step: 5.0,
            },
            knee_dev_deg: GridAxis {
                lo: -45.0,
                hi: 45.0,
                step: 3.0,
            },
            torque_limit_nm: 100.0,
            setpoint_rate_hz: SETPOINT_RATE_HZ,
            setpoint_metric_tau_s: None,
            tolerance: STABILIZATION_TOLERANCE,
            start_below_ground: StartBelowGround::default(),
        }
    }
}

/// One grid point under one controller.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GridPoint {
    pub controller: ControllerKind,
    pub hip_dev_pct: f64,
    pub knee_dev_deg: f64,
    /// No failure in `steps` steps.
    pub survived: bool,
    /// Survived and peak |u| < the torque limit.
    pub tolerable: bool,
    /// Peak |u| over the completed steps, largest joint [N m]; null when no step completed.
    pub peak_torque_nm: Option<f64>,
    /// The same per joint; null when no step completed.
    pub peak_torque_by_joint_nm: Option<RunPeaks>,
    /// Steps completed before the end or the failure.
    pub steps_completed: usize,
    /// What ended the run early ("Fall in AS of step 3 at t = 1.2345 s"); null if none.
    pub failure: Option<String>,
}

/// The per-controller summary of a grid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ControllerSummary {
    pub controller: ControllerKind,
    /// Contiguous range of tolerable hip deviations containing 0, at knee deviation 0 [%];
    /// null when the nominal point itself is not tolerable.
    pub tolerable_hip_range_pct: Option<ValueRange>,
    /// Contiguous range of tolerable knee deviations containing 0, at hip deviation 0 [deg].
    pub tolerable_knee_range_deg: Option<ValueRange>,
    /// The same ranges by survival alone (no torque limit).
    pub survived_hip_range_pct: Option<ValueRange>,
    pub survived_knee_range_deg: Option<ValueRange>,
    /// Points tolerable / survived / in the grid.
    pub tolerable_points: usize,
    pub survived_points: usize,
    pub grid_points: usize,
    /// Peak |u| at the nominal point (no deviation) [N m].
    pub nominal_peak_torque_nm: Option<f64>,
    /// Largest peak |u| over the tolerable points [N m].
    pub max_tolerable_peak_torque_nm: Option<f64>,
}

/// Everything a stabilisation run produced (written as stabilization.json).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StabilizationResult {
    pub settings: StabilizationSettings,
    /// The axes' values.
    pub hip_dev_pct: Vec<f64>,
    pub knee_dev_deg: Vec<f64>,
    pub gait: GaitInfo,
    /// One summary per controller (coordination, setpoint).
    pub controllers: Vec<ControllerSummary>,
    /// Every point, controller-major, then hip, then knee.
    pub points: Vec<GridPoint>,
}

impl StabilizationResult {
    /// The points of one controller, hip-major.
    pub fn points_of(&self, c: ControllerKind) -> impl Iterator<Item = &GridPoint> {
        self.points.iter().filter(move |p| p.controller == c)
    }
}

/// One deviation run.
pub fn run_point(
    gait: &Gait,
    dy: &Dynamics,
    kind: ControllerKind,
    ctrl: &Controller,
    s: &StabilizationSettings,
    hip_dev_pct: f64,
    knee_dev_deg: f64,
) -> GridPoint {
    let opts = RunOptions {
        steps: s.steps,
        tolerance: s.tolerance,
        sample_period_s: 0.0,
        hip_deviation_pct: hip_dev_pct,
        knee_deviation_deg: knee_dev_deg,
        push_off_bw_s: 0.0,
        contact_checks: gait.contact_checks,
        start_below_ground: s.start_below_ground,
        ..RunOptions::default()
    };
    let r = Simulator::new(dy, ctrl, opts).run(&gait.fixed_point);
    let peaks = run_peaks(&r);
    let survived = r.failure.is_none() && r.steps.len() == s.steps;
    let peak = peaks.map(|p| p.max_nm);
    GridPoint {
        controller: kind,
        hip_dev_pct,
        knee_dev_deg,
        survived,
        tolerable: survived && peak.is_some_and(|p| p < s.torque_limit_nm),
        peak_torque_nm: peak,
        peak_torque_by_joint_nm: peaks,
        steps_completed: r.steps.len(),
        failure: r.failure.as_ref().map(|f| f.to_string()),
    }
}

fn check(s: &StabilizationSettings) -> Result<(Vec<f64>, Vec<f64>), ScenarioError> {
    let bad = |setting, message: String| ScenarioError::Setting { setting, message };
    if s.steps == 0 {
        return Err(bad("steps", "expected at least 1 step".into()));
    }
    if !(s.tolerance.is_finite() && s.tolerance > 0.0 && s.tolerance < 1e-3) {
        return Err(bad(
            "tolerance",
            format!("expected a value in (0, 1e-3), found {}", s.tolerance),
        ));
    }
    if !(s.torque_limit_nm.is_finite() && s.torque_limit_nm > 0.0) {
        return Err(bad(
            "torque_limit_nm",
            format!("expected a positive limit, found {}", s.torque_limit_nm),
        ));
    }
    let hip = s.hip_dev_pct.values("hip_dev_pct")?;
    let knee = s.knee_dev_deg.values("knee_dev_deg")?;
    for (name, v) in [("hip_dev_pct", &hip), ("knee_dev_deg", &knee)] {
        if !v.contains(&0.0) {
            return Err(bad(
                name,
                "the axis must contain 0 (the nominal point), e.g. LO and HI multiples of STEP"
                    .into(),
            ));
        }
    }
    Ok((hip, knee))
}

/// Summary of one controller's points.
pub fn summarize(kind: ControllerKind, points: &[GridPoint]) -> ControllerSummary {
    let mine: Vec<&GridPoint> = points.iter().filter(|p| p.controller == kind).collect();
    let hip_line = |f: fn(&GridPoint) -> bool| -> Vec<(f64, bool)> {
        mine.iter()
            .filter(|p| p.knee_dev_deg == 0.0)
            .map(|p| (p.hip_dev_pct, f(p)))
            .collect()
    };
    let knee_line = |f: fn(&GridPoint) -> bool| -> Vec<(f64, bool)> {
        mine.iter()
            .filter(|p| p.hip_dev_pct == 0.0)
            .map(|p| (p.knee_dev_deg, f(p)))
            .collect()
    };
    let nominal = mine
        .iter()
        .find(|p| p.hip_dev_pct == 0.0 && p.knee_dev_deg == 0.0);
    ControllerSummary {
        controller: kind,
        tolerable_hip_range_pct: range_containing_zero(&hip_line(|p| p.tolerable)),
        tolerable_knee_range_deg: range_containing_zero(&knee_line(|p| p.tolerable)),
        survived_hip_range_pct: range_containing_zero(&hip_line(|p| p.survived)),
        survived_knee_range_deg: range_containing_zero(&knee_line(|p| p.survived)),
        tolerable_points: mine.iter().filter(|p| p.tolerable).count(),
        survived_points: mine.iter().filter(|p| p.survived).count(),
        grid_points: mine.len(),
        nominal_peak_torque_nm: nominal.and_then(|p| p.peak_torque_nm),
        max_tolerable_peak_torque_nm: mine
            .iter()
            .filter(|p| p.tolerable)
            .filter_map(|p| p.peak_torque_nm)
            .reduce(f64::max),
    }
}

/// Run the whole grid under both controllers. `progress` is called once per finished point
/// (from worker threads). Runs on the current rayon pool.
pub fn run_stabilization(
    gait: &Gait,
    settings: &StabilizationSettings,
    progress: &(dyn Fn() + Sync),
) -> Result<StabilizationResult, ScenarioError> {
    let (hip, knee) = check(settings)?;
    let ctrls = controllers(
        gait,
        settings.setpoint_rate_hz,
        settings.setpoint_metric_tau_s,
    )?;
    let dy = Dynamics::new(gait.model);
    let mut jobs: Vec<(usize, f64, f64)> = Vec::with_capacity(ctrls.len() * hip.len() * knee.len());
    for c in 0..ctrls.len() {
        for &h in &hip {
            for &k in &knee {
                jobs.push((c, h, k));
            }
        }
    }
    let points: Vec<GridPoint> = jobs
        .par_iter()
        .map(|&(c, h, k)| {
            let (kind, ctrl) = &ctrls[c];
            let p = run_point(gait, &dy, *kind, ctrl, settings, h, k);
            progress();
            p
        })
        .collect();
    let controllers = ControllerKind::ALL
        .iter()
        .map(|&k| summarize(k, &points))
        .collect();
    Ok(StabilizationResult {
        settings: *settings,
        hip_dev_pct: hip,
        knee_dev_deg: knee,
        gait: GaitInfo::of(gait, &ctrls),
        controllers,
        points,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::tests::g3;

    fn small() -> StabilizationSettings {
        StabilizationSettings {
            steps: 50,
            hip_dev_pct: GridAxis {
                lo: 0.0,
                hi: 0.0,
                step: 5.0,
            },
            knee_dev_deg: GridAxis {
                lo: 0.0,
                hi: 0.0,
                step: 3.0,
            },
            ..Default::default()
        }
    }

    #[test]
    fn the_nominal_point_walks_50_steps_at_the_gaits_own_peak_torque() {
        // From the fixed point with no deviation the coordination run is the periodic gait
        // itself, so its peak |u| over 50 steps is the peak over one cycle, which gait.json
        // records (computed at the gait's tolerance, 1e-12). The simulator takes peaks at the
        // ends of accepted integrator steps, whose grid depends on the tolerance. The largest
        // joint (G3's unassisted hip, 620.88 N m, the value the tolerable test uses) peaks
        // mid-swing where steps are short: measured 2.4e-8 relative at 1e-8, bound 1e-6. The
        // assisted joints peak right at the start of their swing, which is first sampled at
        // the end of the first step — longer at 1e-8 than at 1e-12: measured 0.9 % (hip) and
        // 0.8 % (knee) low, bound 2 % (a drifting orbit would change them by far more).
        let g = g3();
        let r = run_stabilization(g, &small(), &|| {}).unwrap();
        let c = &r.points[0];
        assert_eq!(c.controller, ControllerKind::Coordination);
        assert!(c.survived && c.failure.is_none(), "{c:?}");
        assert_eq!(c.steps_completed, 50);
        let own = g.metrics.peak_torque.max();
        let peak = c.peak_torque_nm.unwrap();
        assert!(
            (peak - own).abs() <= 1e-6 * own,
            "peak {peak} vs the gait's {own}"
        );
        let j = c.peak_torque_by_joint_nm.unwrap();
        let pt = g.metrics.peak_torque;
        for (a, b) in [
            (j.hip_assisted_nm, pt.hip_assisted_nm),
            (j.knee_assisted_nm, pt.knee_assisted_nm),
            (j.hip_unassisted_nm, pt.hip_unassisted_nm),
        ] {
            assert!(a <= b * (1.0 + 1e-6) && a >= 0.98 * b, "{j:?} vs {pt:?}");
        }
        // G3's own unassisted hip torque (≈ 620 N m) is far above the thesis's 100 N m, so
        // even its nominal point is not tolerable under the thesis's limit
        assert!(!c.tolerable);
        assert!(r.controllers[0].tolerable_hip_range_pct.is_none());
        assert_eq!(r.controllers[0].survived_hip_range_pct.unwrap().width, 0.0);
    }

    #[test]
    fn a_higher_torque_limit_makes_the_nominal_point_tolerable_and_ranges_follow_the_grid() {
        let g = g3();
        let s = StabilizationSettings {
            steps: 6,
            hip_dev_pct: GridAxis {
                lo: -10.0,
                hi: 10.0,
                step: 10.0,
            },
            knee_dev_deg: GridAxis {
                lo: -6.0,
                hi: 6.0,
                step: 6.0,
            },
            torque_limit_nm: 5000.0,
            ..Default::default()
        };
        let r = run_stabilization(g, &s, &|| {}).unwrap();
        assert_eq!(r.points.len(), 2 * 3 * 3);
        // grid order: controller, hip, knee
        let order: Vec<(ControllerKind, f64, f64)> = r
            .points
            .iter()
            .map(|p| (p.controller, p.hip_dev_pct, p.knee_dev_deg))
            .collect();
        assert_eq!(order[0], (ControllerKind::Coordination, -10.0, -6.0));
        assert_eq!(order[1], (ControllerKind::Coordination, -10.0, 0.0));
        assert_eq!(order[3], (ControllerKind::Coordination, 0.0, -6.0));
        assert_eq!(order[9], (ControllerKind::Setpoint, -10.0, -6.0));
        let c = &r.controllers[0];
        let hip = c.tolerable_hip_range_pct.unwrap();
        assert!(hip.lo <= 0.0 && hip.hi >= 0.0 && hip.width == hip.hi - hip.lo);
        // the summary agrees with the points it summarises
        let line: Vec<&GridPoint> = r
            .points_of(ControllerKind::Coordination)
            .filter(|p| p.knee_dev_deg == 0.0 && p.hip_dev_pct >= hip.lo && p.hip_dev_pct <= hip.hi)
            .collect();
        assert!(line.iter().all(|p| p.tolerable));
        // same inputs, same outputs (parallel runs are deterministic)
        let again = run_stabilization(g, &s, &|| {}).unwrap();
        assert_eq!(again, r);
    }

    #[test]
    fn a_grid_without_the_nominal_point_is_refused() {
        let s = StabilizationSettings {
            hip_dev_pct: GridAxis {
                lo: 5.0,
                hi: 15.0,
                step: 5.0,
            },
            ..small()
        };
        let e = run_stabilization(g3(), &s, &|| {}).unwrap_err();
        assert!(e.to_string().starts_with("hip_dev_pct:"), "{e}");
    }
}
