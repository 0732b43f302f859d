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
        let e = Gait::from_json("{\"format_version\": 1,\n \"model\": 3}", "g.json")
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 2"), "{e}");
    }
}
