//! From coordination patterns to a [`Gait`]: solve the fixed point on S_AL (patterns
//! re-matched at each swing start), freeze the patterns at it, and evaluate the frozen gait —
//! residual, spectrum, cost and metrics — exactly as gait.json reports it.

use super::file::{GAIT_FORMAT_VERSION, Gait};
use super::metrics::cycle_metrics;
use crate::biped::sim::{biped_fixed_point, freeze};
use crate::biped::{BipedParams, Dynamics, Failure, RunOptions, RunResult, Simulator};
use crate::control::{Controller, Coordination};
use crate::poincare::{NewtonOptions, PoincareError, jacobian_parallel, spectrum};

/// Why a gait could not be completed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SolveError {
    #[error("no fixed point: {0}")]
    FixedPoint(#[from] PoincareError<Failure>),
    #[error("the gait fails within its cycle: {0}")]
    Walk(Failure),
}

/// Sampling period of the cycle the metrics are computed from [s].
pub const METRICS_SAMPLE_PERIOD_S: f64 = 0.001;

/// One recorded cycle of a controller from a section state.
pub fn cycle(dy: &Dynamics, ctrl: &Controller, opts: RunOptions, x: &[f64; 4]) -> RunResult {
    let o = RunOptions {
        steps: 2,
        sample_period_s: METRICS_SAMPLE_PERIOD_S,
        hip_deviation_pct: 0.0,
        knee_deviation_deg: 0.0,
        push_off_bw_s: 0.0,
        ..opts
    };
    Simulator::new(dy, ctrl, o).run(x)
}

/// Design cost of eq. 55 over one cycle: Σ∫u² dt divided by the distance walked (the two
/// steps) [N² m² s / m].
pub fn cycle_cost(r: &RunResult) -> f64 {
    let effort: f64 = r.steps.iter().take(2).map(|s| s.effort_nm2_s).sum();
    let dist: f64 = r.steps.iter().take(2).map(|s| s.step_length_m).sum();
    effort / dist
}

/// Evaluate a controller whose patterns are already frozen at section state `x` (taken as the
/// fixed point: the residual says how well it is one).
pub fn evaluate_frozen(
    model: BipedParams,
    coordination: Coordination,
    x: [f64; 4],
    opts: RunOptions,
    newton: &NewtonOptions,
) -> Result<Gait, SolveError> {
    let dy = Dynamics::new(model);
    let ctrl = Controller::Coordination(coordination.clone());
    let r = cycle(&dy, &ctrl, opts, &x);
    if let Some(f) = r.failure {
        return Err(SolveError::Walk(f));
    }
    let end = r.sections.last().copied().unwrap_or([f64::NAN; 4]);
    let residual = (0..4).map(|i| (end[i] - x[i]).abs()).fold(0.0, f64::max);
    let sim = Simulator::new(&dy, &ctrl, RunOptions { steps: 2, ..opts });
    let map = |s: &[f64]| sim.return_map(s);
    let jac = jacobian_parallel(&map, &x, newton)
        .map_err(|f| SolveError::FixedPoint(PoincareError::Map(f)))?;
    let (ev, rho) = spectrum(&jac);
    let metrics = cycle_metrics(&r.samples, &r.steps).ok_or(SolveError::Walk(Failure {
        kind: crate::biped::FailureKind::Integration,
        step: 0,
        t_s: r.end_time_s,
        phase: crate::biped::PhaseName::AS,
    }))?;
    Ok(Gait {
        format_version: GAIT_FORMAT_VERSION,
        model,
        coordination,
        fixed_point: x,
        fixed_point_residual: residual,
        eigenvalues: ev.iter().map(|&(re, im)| [re, im]).collect(),
        spectral_radius: rho,
        cost: cycle_cost(&r),
        tolerance: opts.tolerance,
        contact_checks: opts.contact_checks,
        metrics,
        provenance: serde_json::Value::Null,
        setpoint_metric_tau_s: None,
    })
}

/// Solve the fixed point of `coordination` (re-matched patterns allowed) from `guess`, freeze
/// the patterns there and evaluate the frozen gait.
pub fn solve_gait(
    model: BipedParams,
    coordination: &Coordination,
    guess: &[f64; 4],
    opts: RunOptions,
    newton: &NewtonOptions,
) -> Result<Gait, SolveError> {
    let dy = Dynamics::new(model);
    let ctrl = Controller::Coordination(coordination.clone());
    let fp = biped_fixed_point(
        &dy,
        &ctrl,
        opts,
        guess,
        &NewtonOptions {
            final_jacobian: false,
            ..*newton
        },
    )?;
    let x = [fp.x[0], fp.x[1], fp.x[2], fp.x[3]];
    let r = Simulator::new(&dy, &ctrl, RunOptions { steps: 2, ..opts }).run(&x);
    if let Some(f) = r.failure {
        return Err(SolveError::Walk(f));
    }
    let frozen = match freeze(coordination, &r.swings) {
        Some(Controller::Coordination(c)) => c,
        _ => coordination.clone(),
    };
    evaluate_frozen(model, frozen, x, opts, newton)
}

/// The coordination controller with the patterns of a run frozen (α_0, α_1, θ_s as matched).
pub fn freeze_run(c: &Coordination, r: &RunResult) -> Option<Controller> {
    freeze(c, &r.swings)
}

/// The reference gait G3 of research/biped-spike.md (the prototype's patterns, its fixed point
/// re-solved, patterns frozen) under the prototype's contact rules — the one gait every
/// scenario, export and figure test can start from.
pub fn reference_gait() -> Result<Gait, SolveError> {
    solve_gait(
        BipedParams::default(),
        &Coordination::reference(),
        &Coordination::REFERENCE_SECTION,
        RunOptions::prototype(),
        &NewtonOptions::default(),
    )
}

/// Both hip rows' landing end (their last two Bézier coefficients: the landing value and the
/// slope into it) moved by `delta` [rad]: each swing leg lands `delta` further forward.
pub fn shift_landing(c: &mut Coordination, delta: f64) {
    for row in [
        &mut c.assisted.coefficients[0],
        &mut c.unassisted.coefficients[0],
    ] {
        let n = row.len();
        row[n - 1] += delta;
        row[n - 2] += delta;
    }
}

/// [`solve_gait`] at a given mean speed: the fixed point and the offset δ of both landing
/// angles ([`shift_landing`]) that make the cycle's mean speed `speed_m_s`, by Newton on
/// (x, δ) from (`guess`, `delta0`); returns the gait (patterns shifted by δ and frozen) and δ.
///
/// Why: a stable gait's speed is its least damped mode (a real eigenvalue near 1: 0.987 on
/// docs/results/stable_compliant_110_w70_gait.json), so with the patterns held the fixed point
/// moves ×1/(1 − λ) for a change of the model and the plain Newton loses it within 0.1 % of the
/// leg stiffness (measured); holding the speed takes that mode out of the solve.
pub fn solve_gait_at_speed(
    model: BipedParams,
    coordination: &Coordination,
    guess: &[f64; 4],
    delta0: f64,
    speed_m_s: f64,
    opts: RunOptions,
    newton: &NewtonOptions,
) -> Result<(Gait, f64), SolveError> {
    let dy = Dynamics::new(model);
    let shifted = |delta: f64| {
        let mut c = coordination.clone();
        shift_landing(&mut c, delta);
        c
    };
    // z = (x, δ) ↦ (P(x), δ + speed − v): its fixed points are the periodic gaits at speed v
    let map = |z: &[f64]| -> Result<Vec<f64>, Failure> {
        let ctrl = Controller::Coordination(shifted(z[4]));
        // the return map's run (Simulator::return_map), with its speed
        let o = RunOptions {
            steps: 2,
            sample_period_s: 0.0,
            hip_deviation_pct: 0.0,
            knee_deviation_deg: 0.0,
            ..opts
        };
        let r = Simulator::new(&dy, &ctrl, o).run(&[z[0], z[1], z[2], z[3]]);
        if let Some(f) = r.failure {
            return Err(f);
        }
        let end = r.sections.last().copied().unwrap_or([f64::NAN; 4]);
        let t: f64 = r.steps.iter().map(|s| s.step_time_s).sum();
        let d: f64 = r.steps.iter().map(|s| s.step_length_m).sum();
        Ok(vec![
            end[0],
            end[1],
            end[2],
            end[3],
            z[4] + d / t - speed_m_s,
        ])
    };
    let z0 = [guess[0], guess[1], guess[2], guess[3], delta0];
    let fp = crate::poincare::fixed_point_parallel(
        &map,
        &z0,
        &NewtonOptions {
            final_jacobian: false,
            ..*newton
        },
    )?;
    let delta = fp.x[4];
    let gait = solve_gait(
        model,
        &shifted(delta),
        &[fp.x[0], fp.x[1], fp.x[2], fp.x[3]],
        opts,
        newton,
    )?;
    Ok((gait, delta))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_patterns_give_the_prototype_gait_and_round_trip_through_json() {
        // G3 of research/biped-spike.md (see biped::sim's test of the same fixed point):
        // X* to the printed 3–4 digits, ρ 0.86, speed 0.928 m/s, cycle 0.992 s.
        let g = reference_gait().unwrap();
        assert!(g.fixed_point_residual < 1e-10, "{}", g.fixed_point_residual);
        assert!(!g.coordination.assisted.match_start && !g.coordination.unassisted.match_start);
        assert!(
            (g.spectral_radius - 0.86).abs() < 0.01,
            "{}",
            g.spectral_radius
        );
        assert!((g.metrics.cycle_time_s - 0.992).abs() < 0.002);
        assert!((g.metrics.cadence_steps_min - 121.0).abs() < 0.3);
        assert!((g.metrics.speed_m_s - 0.928).abs() < 0.002);
        // U-leg stance 64 %, A-leg 52 % (spike table); peak knee 53.7°
        assert!((g.metrics.stance_pct_unassisted - 64.0).abs() < 1.0);
        assert!((g.metrics.stance_pct_assisted - 52.0).abs() < 1.0);
        assert!(
            (g.metrics.peak_knee_deg - 53.7).abs() < 1.0,
            "{}",
            g.metrics.peak_knee_deg
        );
        assert!(g.cost > 0.0);
        let back = Gait::from_json(&g.to_json(), "mem").unwrap();
        assert_eq!(back, g);
    }

    #[test]
    fn a_bad_gait_file_names_the_field() {
        let g = reference_gait().unwrap();
        let mut v: serde_json::Value = serde_json::from_str(&g.to_json()).unwrap();
        v["format_version"] = 7.into();
        let e = Gait::from_json(&v.to_string(), "g.json")
            .unwrap_err()
            .to_string();
        assert!(e.contains("g.json") && e.contains("format_version"), "{e}");
        v["format_version"] = 1.into();
        v["coordination"]["assisted"]["coefficients"] = serde_json::json!([[0.1, 0.2]]);
        let e = Gait::from_json(&v.to_string(), "g.json")
            .unwrap_err()
            .to_string();
        assert!(e.contains("coordination.assisted"), "{e}");
        let mut v: serde_json::Value = serde_json::from_str(&g.to_json()).unwrap();
        for bad in [-0.01, -1.0] {
            v["setpoint_metric_tau_s"] = bad.into();
            let e = Gait::from_json(&v.to_string(), "g.json")
                .unwrap_err()
                .to_string();
            assert!(
                e.contains("g.json") && e.contains("setpoint_metric_tau_s"),
                "{e}"
            );
        }
        let e = Gait::from_json("{\"format_version\": 1,\n \"model\": 3}", "g.json")
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 2"), "{e}");
    }

    /// (x, δ) at the gait's own speed is the gait itself (δ = 0); 0.5 % slower it is another
    /// periodic gait walking exactly that speed, its landing angles moved.
    #[test]
    fn a_gait_solved_at_a_speed_walks_that_speed() {
        let g = Gait::from_json(
            include_str!("../../../docs/results/stable_compliant_110_w70_gait.json"),
            "library",
        )
        .unwrap();
        let newton = NewtonOptions::default();
        let v = g.metrics.speed_m_s;
        let (same, d) = solve_gait_at_speed(
            g.model,
            &g.coordination,
            &g.fixed_point,
            0.0,
            v,
            g.run_options(),
            &newton,
        )
        .unwrap();
        assert!(d.abs() < 1e-9, "{d}");
        for i in 0..4 {
            assert!((same.fixed_point[i] - g.fixed_point[i]).abs() < 1e-9);
        }
        let slower = 0.995 * v;
        let (h, d) = solve_gait_at_speed(
            g.model,
            &g.coordination,
            &g.fixed_point,
            0.0,
            slower,
            g.run_options(),
            &newton,
        )
        .unwrap();
        assert!(h.fixed_point_residual < 1e-9, "{}", h.fixed_point_residual);
        assert!(
            (h.metrics.speed_m_s - slower).abs() < 1e-8,
            "{}",
            h.metrics.speed_m_s
        );
        assert!(d.abs() > 1e-4, "the landing angles moved: δ = {d}");
    }
}
