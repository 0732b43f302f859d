//! Scenario II, speed modulation (thesis §2.4.3, Figures 11–13 and 15a): from the gait's
//! fixed point, a push-off impulse at every UL from the fifth step on, over a range of
//! magnitudes, `steps` steps under each controller. Per step and at steady state (the last
//! `steady_steps` steps): speed, cadence and step length, overall and per side; Δspeed =
//! steady speed − the gait's nominal speed against impulse, with a least-squares line and R².
//!
//! Step counting (docs/scenarios.md): steps are 0-based and every swing is a step (step 0 =
//! the assisted swing from AL, step 1 the unassisted, …). UL ends the assisted steps (even
//! indices). `push_off_from_step` = 4 (default) puts the first impulse at the UL that ends
//! step 4, the fifth step, and one at every UL after it (steps 6, 8, …), so steps 0–4 walk
//! the nominal gait. A failed run is reported with its failure and left out of the fit.

use super::{
    ControllerKind, GaitInfo, LinearFit, SETPOINT_RATE_HZ, SPEED_TOLERANCE, ScenarioError,
    controllers, linear_fit,
};
use crate::biped::{Dynamics, RunOptions, RunResult, Simulator, StepRecord};
use crate::control::Controller;
use crate::gait::Gait;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// What speed.json says about its fits.
pub const FIT_NOTE: &str = "ordinary least squares of delta_speed_m_s on impulse_bw_s over the runs that \
    survived every step; a failed run is reported with its failure and left out of its controller's fit \
    (listed in excluded_impulses_bw_s)";

/// Settings of a speed-modulation run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpeedSettings {
    /// Steps per run (thesis: 50).
    pub steps: usize,
    /// Impulse magnitudes [BW·s = N s / (m_total g)], each ≥ 0.
    pub impulses_bw_s: Vec<f64>,
    /// First step (0-based) whose UL gets the impulse (see the module docs).
    pub push_off_from_step: usize,
    /// Steady state = the last this many steps (even, so both sides count equally).
    pub steady_steps: usize,
    /// Zero-order-hold rate of the set-point controller [Hz]; `None` (null): continuous.
    pub setpoint_rate_hz: Option<f64>,
    /// τ [s] of the set-point controller's nearest-point metric (`SetPoint::metric_tau_s`);
    /// `None` (null): the gait's `setpoint_metric_tau_s`, else ε·Kd/Kp.
    #[serde(default)]
    pub setpoint_metric_tau_s: Option<f64>,
    /// Integration tolerance (rtol = atol).
    pub tolerance: f64,
}

/// Default impulses: 0 … 0.01 BW·s in 11 values.
pub fn default_impulses() -> Vec<f64> {
    (0..=10).map(|k| k as f64 * 0.001).collect()
}

impl Default for SpeedSettings {
    fn default() -> Self {
        Self {
            steps: 50,
            impulses_bw_s: default_impulses(),
            push_off_from_step: 4,
            steady_steps: 10,
            setpoint_rate_hz: SETPOINT_RATE_HZ,
            setpoint_metric_tau_s: None,
            tolerance: SPEED_TOLERANCE,
        }
    }
}

/// One step of a run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StepPoint {
    /// 0-based step index.
    pub step: usize,
    /// The swing leg was the assisted one.
    pub assisted: bool,
    /// Hip displacement / step time [m/s].
    pub speed_m_s: f64,
    /// 60 / step time [steps/min].
    pub cadence_steps_min: f64,
    /// Toe-to-toe distance at touchdown [m].
    pub step_length_m: f64,
    /// Push-off impulse applied at this step's UL [BW·s].
    pub push_off_bw_s: f64,
}

/// Steady-state values of one side (or of both).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Steady {
    /// Hip displacement / time over the window's steps [m/s].
    pub speed_m_s: f64,
    /// 60 · steps / time [steps/min].
    pub cadence_steps_min: f64,
    /// Mean step length [m].
    pub step_length_m: f64,
}

/// Steady state over a set of steps.
pub fn steady(steps: &[&StepRecord]) -> Option<Steady> {
    if steps.is_empty() {
        return None;
    }
    let time: f64 = steps.iter().map(|s| s.step_time_s).sum();
    let dist: f64 = steps.iter().map(|s| s.speed_m_s * s.step_time_s).sum();
    let len: f64 = steps.iter().map(|s| s.step_length_m).sum();
    Some(Steady {
        speed_m_s: dist / time,
        cadence_steps_min: 60.0 * steps.len() as f64 / time,
        step_length_m: len / steps.len() as f64,
    })
}

/// One impulse under one controller.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpeedRun {
    pub controller: ControllerKind,
    pub impulse_bw_s: f64,
    /// No failure in `steps` steps.
    pub survived: bool,
    pub failure: Option<String>,
    pub steps_completed: usize,
    /// Steady-state speed over both sides [m/s]; null for a failed run.
    pub final_speed_m_s: Option<f64>,
    /// final speed − the gait's nominal speed [m/s].
    pub delta_speed_m_s: Option<f64>,
    pub cadence_steps_min: Option<f64>,
    pub step_length_m: Option<f64>,
    /// The steady state of the assisted steps and of the unassisted steps.
    pub assisted: Option<Steady>,
    pub unassisted: Option<Steady>,
    /// Steady speed minus the mean speed of the `steady_steps` steps before the window [m/s]:
    /// how far from settled the window still is.
    pub settling_m_s: Option<f64>,
    /// Every completed step.
    pub steps: Vec<StepPoint>,
}

/// The per-controller fit of Δspeed against impulse.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpeedFit {
    pub controller: ControllerKind,
    /// Least-squares line over the surviving runs; null with fewer than two.
    pub slope: Option<f64>,
    pub intercept: Option<f64>,
    pub r2: Option<f64>,
    /// Runs in the fit.
    pub n: usize,
    /// Impulses left out of the fit because their run failed [BW·s].
    pub excluded_impulses_bw_s: Vec<f64>,
}

/// Everything a speed-modulation run produced (written as speed.json).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpeedResult {
    pub settings: SpeedSettings,
    pub gait: GaitInfo,
    /// The gait's speed, the reference of Δspeed [m/s].
    pub nominal_speed_m_s: f64,
    /// How the fits were made.
    pub fit_note: String,
    pub fits: Vec<SpeedFit>,
    /// Controller-major, impulses in the settings' order.
    pub runs: Vec<SpeedRun>,
}

fn check(s: &SpeedSettings) -> Result<(), ScenarioError> {
    let bad = |setting, message: String| ScenarioError::Setting { setting, message };
    if s.impulses_bw_s.is_empty() {
        return Err(bad("impulses_bw_s", "expected at least one impulse".into()));
    }
    if let Some(v) = s
        .impulses_bw_s
        .iter()
        .find(|v| !(v.is_finite() && **v >= 0.0 && **v < 1.0))
    {
        return Err(bad(
            "impulses_bw_s",
            format!("expected impulses in [0, 1) BW·s, found {v}"),
        ));
    }
    if s.steady_steps == 0 || !s.steady_steps.is_multiple_of(2) {
        return Err(bad(
            "steady_steps",
            format!("expected a positive even number, found {}", s.steady_steps),
        ));
    }
    if s.steps < s.push_off_from_step + 1 + 2 * s.steady_steps {
        return Err(bad(
            "steps",
            format!(
                "expected at least push_off_from_step + 1 + 2·steady_steps = {} steps, found {}",
                s.push_off_from_step + 1 + 2 * s.steady_steps,
                s.steps
            ),
        ));
    }
    if !(s.tolerance.is_finite() && s.tolerance > 0.0 && s.tolerance < 1e-3) {
        return Err(bad(
            "tolerance",
            format!("expected a value in (0, 1e-3), found {}", s.tolerance),
        ));
    }
    Ok(())
}

/// The summary of one run.
pub fn summarize_run(
    kind: ControllerKind,
    impulse_bw_s: f64,
    r: &RunResult,
    s: &SpeedSettings,
    nominal_speed_m_s: f64,
    body_weight_n: f64,
) -> SpeedRun {
    let survived = r.failure.is_none() && r.steps.len() == s.steps;
    let n = r.steps.len();
    let (w, pre) = if survived {
        (
            r.steps[n - s.steady_steps..].iter().collect::<Vec<_>>(),
            r.steps[n - 2 * s.steady_steps..n - s.steady_steps]
                .iter()
                .collect::<Vec<_>>(),
        )
    } else {
        (Vec::new(), Vec::new())
    };
    let all = steady(&w);
    let side = |a: bool| {
        steady(
            &w.iter()
                .copied()
                .filter(|x| x.swing_leg_assisted == a)
                .collect::<Vec<_>>(),
        )
    };
    SpeedRun {
        controller: kind,
        impulse_bw_s,
        survived,
        failure: r.failure.as_ref().map(|f| f.to_string()),
        steps_completed: n,
        final_speed_m_s: all.map(|a| a.speed_m_s),
        delta_speed_m_s: all.map(|a| a.speed_m_s - nominal_speed_m_s),
        cadence_steps_min: all.map(|a| a.cadence_steps_min),
        step_length_m: all.map(|a| a.step_length_m),
        assisted: side(true),
        unassisted: side(false),
        settling_m_s: all
            .zip(steady(&pre))
            .map(|(a, p)| a.speed_m_s - p.speed_m_s),
        steps: r
            .steps
            .iter()
            .map(|x| StepPoint {
                step: x.step,
                assisted: x.swing_leg_assisted,
                speed_m_s: x.speed_m_s,
                cadence_steps_min: x.cadence_steps_min,
                step_length_m: x.step_length_m,
                push_off_bw_s: x.push_off_ns / body_weight_n,
            })
            .collect(),
    }
}

/// Fit Δspeed against impulse over one controller's surviving runs.
pub fn fit(kind: ControllerKind, runs: &[SpeedRun]) -> SpeedFit {
    let mine: Vec<&SpeedRun> = runs.iter().filter(|r| r.controller == kind).collect();
    let (x, y): (Vec<f64>, Vec<f64>) = mine
        .iter()
        .filter_map(|r| Some((r.impulse_bw_s, r.delta_speed_m_s?)))
        .unzip();
    let f: Option<LinearFit> = linear_fit(&x, &y);
    SpeedFit {
        controller: kind,
        slope: f.map(|f| f.slope),
        intercept: f.map(|f| f.intercept),
        r2: f.map(|f| f.r2),
        n: x.len(),
        excluded_impulses_bw_s: mine
            .iter()
            .filter(|r| r.delta_speed_m_s.is_none())
            .map(|r| r.impulse_bw_s)
            .collect(),
    }
}

/// One run of the scenario.
pub fn run_impulse(
    gait: &Gait,
    dy: &Dynamics,
    ctrl: &Controller,
    s: &SpeedSettings,
    impulse_bw_s: f64,
) -> RunResult {
    let opts = RunOptions {
        steps: s.steps,
        tolerance: s.tolerance,
        sample_period_s: 0.0,
        push_off_bw_s: impulse_bw_s,
        push_off_from_step: s.push_off_from_step,
        contact_checks: gait.contact_checks,
        ..RunOptions::default()
    };
    Simulator::new(dy, ctrl, opts).run(&gait.fixed_point)
}

/// Run every impulse under both controllers (in parallel on the current rayon pool).
pub fn run_speed(gait: &Gait, settings: &SpeedSettings) -> Result<SpeedResult, ScenarioError> {
    check(settings)?;
    let ctrls = controllers(
        gait,
        settings.setpoint_rate_hz,
        settings.setpoint_metric_tau_s,
    )?;
    let dy = Dynamics::new(gait.model);
    let nominal = gait.metrics.speed_m_s;
    let bw = gait.model.body_weight();
    let jobs: Vec<(usize, f64)> = (0..ctrls.len())
        .flat_map(|c| settings.impulses_bw_s.iter().map(move |&i| (c, i)))
        .collect();
    let runs: Vec<SpeedRun> = jobs
        .par_iter()
        .map(|&(c, i)| {
            let (kind, ctrl) = &ctrls[c];
            let r = run_impulse(gait, &dy, ctrl, settings, i);
            summarize_run(*kind, i, &r, settings, nominal, bw)
        })
        .collect();
    Ok(SpeedResult {
        settings: settings.clone(),
        gait: GaitInfo::of(gait, &ctrls),
        nominal_speed_m_s: nominal,
        fit_note: FIT_NOTE.to_string(),
        fits: ControllerKind::ALL.iter().map(|&k| fit(k, &runs)).collect(),
        runs,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::tests::g3;

    fn settings(impulses: Vec<f64>) -> SpeedSettings {
        SpeedSettings {
            steps: 30,
            impulses_bw_s: impulses,
            steady_steps: 10,
            ..Default::default()
        }
    }

    #[test]
    fn zero_impulse_keeps_the_nominal_speed() {
        // no impulse from the fixed point: the coordination run is the periodic gait, and a
        // window of whole cycles walks at the gait's speed. The difference is integration
        // error (gait at 1e-12, scenario at 1e-10, over 30 steps), measured 1.1e-10 m/s; 1e-9
        // allows for it and would catch any real change (a 0.001 BW·s push gives ~3e-3 m/s).
        let g = g3();
        let r = run_speed(g, &settings(vec![0.0])).unwrap();
        let c = &r.runs[0];
        assert_eq!(c.controller, ControllerKind::Coordination);
        assert!(c.survived, "{:?}", c.failure);
        let d = c.delta_speed_m_s.unwrap();
        assert!(d.abs() < 1e-9, "Δspeed {d:e}");
        assert!(c.settling_m_s.unwrap().abs() < 1e-9);
        // per side: the two steps of the cycle; overall cadence is the gait's
        let a = c.assisted.unwrap();
        assert!((a.step_length_m - g.metrics.step_length_assisted_m).abs() < 1e-8);
        assert!((c.cadence_steps_min.unwrap() - g.metrics.cadence_steps_min).abs() < 1e-6);
        assert!(c.steps.iter().all(|s| s.push_off_bw_s == 0.0));
    }

    #[test]
    fn a_push_off_adds_speed_from_the_fifth_step_on() {
        // the impulse acts along the leg from the toe to the hip, which points forward and
        // up at UL: it adds forward momentum, so the walk speeds up
        let g = g3();
        let r = run_speed(g, &settings(vec![0.0, 0.002])).unwrap();
        let (base, pushed) = (&r.runs[0], &r.runs[1]);
        assert!(pushed.survived, "{:?}", pushed.failure);
        assert!(
            pushed.delta_speed_m_s.unwrap() > base.delta_speed_m_s.unwrap() + 1e-3,
            "{:?} vs {:?}",
            pushed.delta_speed_m_s,
            base.delta_speed_m_s
        );
        // step counting: the first impulse at the UL ending step 4, then every UL
        let pushed_steps: Vec<usize> = pushed
            .steps
            .iter()
            .filter(|s| s.push_off_bw_s > 0.0)
            .map(|s| s.step)
            .collect();
        assert_eq!(pushed_steps[..3], [4, 6, 8]);
        assert!(pushed.steps[4].assisted);
        assert!((pushed.steps[4].push_off_bw_s - 0.002).abs() < 1e-12);
        // steps 0–3 are the nominal gait's
        for k in 0..4 {
            assert!((pushed.steps[k].speed_m_s - base.steps[k].speed_m_s).abs() < 1e-12);
        }
        let f = &r.fits[0];
        assert_eq!(f.n, 2);
        assert!(f.slope.unwrap() > 0.0);
    }

    #[test]
    fn settings_are_checked() {
        let e = run_speed(g3(), &settings(vec![-0.001])).unwrap_err();
        assert!(e.to_string().starts_with("impulses_bw_s:"), "{e}");
        let s = SpeedSettings {
            steady_steps: 3,
            ..settings(vec![0.0])
        };
        assert!(
            run_speed(g3(), &s)
                .unwrap_err()
                .to_string()
                .starts_with("steady_steps")
        );
        let s = SpeedSettings {
            steps: 12,
            ..settings(vec![0.0])
        };
        assert!(
            run_speed(g3(), &s)
                .unwrap_err()
                .to_string()
                .starts_with("steps")
        );
    }

    #[test]
    fn failed_runs_are_left_out_of_the_fit() {
        let mk = |impulse: f64, delta: Option<f64>| SpeedRun {
            controller: ControllerKind::Setpoint,
            impulse_bw_s: impulse,
            survived: delta.is_some(),
            failure: delta.is_none().then(|| "Fall".to_string()),
            steps_completed: 0,
            final_speed_m_s: delta,
            delta_speed_m_s: delta,
            cadence_steps_min: None,
            step_length_m: None,
            assisted: None,
            unassisted: None,
            settling_m_s: None,
            steps: vec![],
        };
        let runs = vec![
            mk(0.0, Some(0.0)),
            mk(0.01, Some(0.1)),
            mk(0.02, None),
            mk(0.03, Some(0.3)),
        ];
        let f = fit(ControllerKind::Setpoint, &runs);
        assert_eq!(f.n, 3);
        assert_eq!(f.excluded_impulses_bw_s, vec![0.02]);
        assert!((f.slope.unwrap() - 10.0).abs() < 1e-9 && (f.r2.unwrap() - 1.0).abs() < 1e-12);
        let none = fit(ControllerKind::Coordination, &runs);
        assert_eq!((none.n, none.slope), (0, None));
    }
}
