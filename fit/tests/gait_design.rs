//! Gait design (fit/src/gait/design.rs) on the Table 1 model: the smooth aggregates bound
//! what they replace, the design reports an infeasible stop by constraint, and from a feasible
//! start it returns a physical periodic gait (re-solved with the contact checks on).

use gaitlab_fit::biped::{BipedParams, PhaseName};
use gaitlab_fit::control::{Coordination, Gains};
use gaitlab_fit::gait::design::{
    DesignError, DesignSettings, GaitDesign, constraint_names, decode, default_guess, design,
    encode, ks_max, ks_min, reference_guess, spectral_bound,
};
use gaitlab_fit::gait::solve::cycle;
use gaitlab_fit::optim::sqp::Start;
use gaitlab_fit::poincare::spectrum;
use nalgebra::DMatrix;

#[test]
fn ks_aggregates_bound_the_extremes_within_ln_n_over_k() {
    let v = [0.3, -1.2, 2.5, 2.49, 0.0];
    let k = 50.0;
    let hi = ks_max(v.iter().copied(), k);
    assert!(hi >= 2.5 && hi <= 2.5 + (v.len() as f64).ln() / k, "{hi}");
    let lo = ks_min(v.iter().copied(), k);
    assert!(lo <= -1.2 && lo >= -1.2 - (v.len() as f64).ln() / k, "{lo}");
}

#[test]
fn gelfand_bound_is_above_the_spectral_radius_and_exact_for_a_normal_matrix() {
    // diag(0.5, −0.9): ‖J⁶⁴‖_F^{1/64} = (0.5¹²⁸ + 0.9¹²⁸)^{1/128} = 0.9 (1 + (5/9)¹²⁸)^{1/128}
    let d = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![0.5, -0.9]));
    let want = 0.9 * (1.0 + (0.5f64 / 0.9).powi(128)).powf(1.0 / 128.0);
    assert!((spectral_bound(&d) - want).abs() < 1e-14);
    // a non-normal matrix: the bound is above ρ (Gelfand), and the transient shows
    let j = DMatrix::from_row_slice(2, 2, &[0.8, 50.0, 0.0, 0.7]);
    let (_, rho) = spectrum(&j);
    let b = spectral_bound(&j);
    assert!((rho - 0.8).abs() < 1e-12 && b > rho && b < 1.0, "{rho} {b}");
}

#[test]
fn encode_and_decode_are_inverse_on_the_free_coefficients() {
    let z = reference_guess();
    let (c, x) = decode(&z, Gains::default());
    assert_eq!(encode(&c, &x), z);
    assert_eq!(x, Coordination::REFERENCE_SECTION);
}

/// One design evaluation at the rigid default guess with these settings (Table 1, the default
/// gains): the inequality rows, their names, and the evaluated cycle's metrics.
fn rows_at_default_guess(
    s: DesignSettings,
) -> (Vec<f64>, Vec<&'static str>, gaitlab_fit::gait::GaitMetrics) {
    let p = GaitDesign::new(BipedParams::default(), Gains::default(), s);
    let pt = p.point(&default_guess()).unwrap();
    let (_, names) = constraint_names(&p.settings);
    assert_eq!(pt.value.ineq.len(), names.len());
    let m = gaitlab_fit::gait::cycle_metrics(&pt.run.samples, &pt.run.steps).unwrap();
    (pt.value.ineq, names, m)
}

/// `min_knee_deg` adds one row, "least peak knee flexion" = (lower bound of the peak knee
/// flexion − min) / 10, last among the inequalities: at one point two bounds 80° apart give
/// rows exactly 8 apart, and the lower bound sits below the gait's measured peak knee by at
/// most the KS aggregate's ln(n)/5 (n samples of the cycle), here ≤ 1.6°.
#[test]
fn a_knee_flexion_bound_adds_one_row_with_its_value() {
    let knee = |k: f64| {
        rows_at_default_guess(DesignSettings {
            min_knee_deg: Some(k),
            ..DesignSettings::default()
        })
    };
    let ((lo, names, m), (hi, _, _)) = (knee(10.0), knee(90.0));
    assert_eq!(names.last(), Some(&"least peak knee flexion"));
    let (lo, hi) = (*lo.last().unwrap(), *hi.last().unwrap());
    assert!(((lo - hi) - 8.0).abs() < 1e-12, "{lo} {hi}");
    let (lower, peak) = (10.0 * lo + 10.0, m.peak_knee_deg);
    assert!(
        lower <= peak && peak - lower < 1.6,
        "lower {lower} peak {peak}"
    );
    let (_, without) = constraint_names(&DesignSettings::default());
    assert_eq!(names.len(), without.len() + 1);
}

/// `min_hip_deg` adds the row "least peak hip flexion" the same way, after the knee's: two
/// bounds 40° apart give rows exactly 4 apart, the lower bound sits below the measured peak
/// hip flexion by at most the KS slack (≤ 1.6°), and with both bounds set the knee's row
/// comes first and keeps its value.
#[test]
fn a_hip_flexion_bound_adds_one_row_after_the_knee_s() {
    let with = |knee: Option<f64>, hip: Option<f64>| {
        rows_at_default_guess(DesignSettings {
            min_knee_deg: knee,
            min_hip_deg: hip,
            ..DesignSettings::default()
        })
    };
    let ((lo, names, m), (hi, _, _)) = (with(None, Some(10.0)), with(None, Some(50.0)));
    assert_eq!(names.last(), Some(&"least peak hip flexion"));
    let (lo, hi) = (*lo.last().unwrap(), *hi.last().unwrap());
    assert!(((lo - hi) - 4.0).abs() < 1e-12, "{lo} {hi}");
    let (lower, peak) = (10.0 * lo + 10.0, m.peak_hip_deg);
    assert!(
        lower <= peak && peak - lower < 1.6,
        "lower {lower} peak {peak}"
    );
    let ((both, names, _), (knee_only, _, _)) =
        (with(Some(20.0), Some(10.0)), with(Some(20.0), None));
    let n = both.len();
    assert_eq!(
        &names[n - 2..],
        &["least peak knee flexion", "least peak hip flexion"]
    );
    assert_eq!(knee_only.len(), n - 1);
    assert!((both[n - 1] - lo).abs() < 1e-12);
    assert!((both[n - 2] - knee_only[n - 2]).abs() < 1e-12);
}

/// `min_friction_margin_bw` moves both friction rows by exactly its value and nothing else.
#[test]
fn a_friction_margin_shifts_both_friction_rows_by_itself() {
    let margin = |m: f64| {
        rows_at_default_guess(DesignSettings {
            min_friction_margin_bw: m,
            ..DesignSettings::default()
        })
    };
    let ((a, names, _), (b, _, _)) = (margin(0.0), margin(0.05));
    let friction = |name: &str| name.starts_with("friction ");
    for (k, name) in names.iter().enumerate() {
        let shift = if friction(name) { 0.05 } else { 0.0 };
        assert!(
            ((a[k] - b[k]) - shift).abs() < 1e-12,
            "{name}: {} {}",
            a[k],
            b[k]
        );
    }
    assert_eq!(names.iter().filter(|n| friction(n)).count(), 2);
}

/// The set-point row (`setpoint_stability_margin`): last of the inequalities, named, linear in
/// its margin, zero while the stability bounds are off (phase 1), and active at gait (6),
/// which the design stopped on with it binding (7e-7 at the design's tolerance 1e-11).
#[test]
fn a_set_point_stability_margin_adds_one_row_active_at_the_gait_designed_with_it() {
    use gaitlab_fit::gait::design::StabilityMeasure;
    let g = load("../docs/results/stable_both_087_gait.json");
    let z = encode(&g.coordination, &g.fixed_point);
    let row = |m: f64, stability: bool| {
        let mut p = GaitDesign::new(
            g.model,
            g.coordination.gains,
            DesignSettings {
                speed_m_s: 0.87,
                step_length_m: None,
                compliant_impulse_margin: 0.001,
                stability_measure: StabilityMeasure::SmoothRadius,
                stability_margin: 0.005,
                setpoint_stability_margin: Some(m),
                min_knee_deg: Some(30.0),
                min_second_hump_bw: Some(0.1),
                ..DesignSettings::default()
            },
        );
        p.stability = stability;
        let (_, names) = constraint_names(&p.settings);
        assert_eq!(names.last(), Some(&"set-point spectral radius"));
        let pt = p.point(&z).unwrap();
        assert_eq!(pt.value.ineq.len(), names.len());
        *pt.value.ineq.last().unwrap()
    };
    let (at, wide) = (row(0.005, true), row(0.1, true));
    assert!(at.abs() < 1e-4, "the row at gait (6): {at}");
    assert!(((at - wide) - 0.095).abs() < 1e-12, "{at} {wide}");
    assert_eq!(row(0.005, false), 0.0);
}

/// `stability_from_start` imposes NEC2 from the first iterate: at the rigid default guess
/// (ρ ≈ 12, the Gelfand bound far above 1 − 0.1) the first iterate's violation is then the
/// stability row's, far above the cost phase's own first violation, and there is one solve
/// whose iterations count from 0 once.
#[test]
fn stability_from_the_start_is_one_phase_with_the_stability_row_measured_at_once() {
    use std::sync::Mutex;
    let first = |from_start: bool| {
        let settings = DesignSettings {
            speed_m_s: 0.75,
            step_length_m: None,
            max_step_asymmetry_m: 1.0,
            max_iterations: 1,
            stability_from_start: from_start,
            ..DesignSettings::default()
        };
        let mut p = GaitDesign::new(BipedParams::default(), Gains::default(), settings);
        let seen = Mutex::new(Vec::new());
        let _ = design(
            &mut p,
            &Start {
                x: default_guess(),
                ..Start::default()
            },
            &|r| seen.lock().unwrap().push((r.iteration, r.violation)),
        );
        seen.into_inner().unwrap()
    };
    let (two_phases, one_phase) = (first(false), first(true));
    let starts = |log: &[(usize, f64)]| log.iter().filter(|(k, _)| *k == 0).count();
    assert_eq!(starts(&one_phase), 1, "{one_phase:?}");
    let (cost_phase, stable) = (two_phases[0].1, one_phase[0].1);
    assert!(
        stable > 1.0 && stable > 100.0 * cost_phase,
        "{stable} vs {cost_phase}"
    );
}

#[test]
fn an_infeasible_stop_names_the_violated_constraints() {
    let mut p = GaitDesign::new(
        BipedParams::default(),
        Gains::default(),
        DesignSettings {
            max_iterations: 1,
            // G3 lands its assisted foot at s = 0.65 of its pattern, so it is a gait only with the
            // prototype's touchdown rule (AI past s = 0.5), which a window ending at 0.5 gives
            // the design (RunOptions::late_touchdown_phase)
            clearance_window: [0.25, 0.5],
            ..DesignSettings::default()
        },
    );
    let e = design(
        &mut p,
        &Start {
            x: reference_guess(),
            ..Start::default()
        },
        &|_| {},
    )
    .unwrap_err();
    match e {
        DesignError::Infeasible {
            violation,
            constraints,
            ..
        } => {
            assert!(violation > 1e-6);
            // G3 scuffs and its unassisted hip torque is 6× the limit (research/biped-spike.md)
            let v = |n: &str| constraints.iter().find(|c| c.0 == n).unwrap().1;
            assert!(v("peak |u3|") < 0.0);
            assert_eq!(constraints.len(), 2 + 20);
        }
        other => panic!("{other}"),
    }
}

#[test]
fn from_a_feasible_start_the_design_returns_a_physical_periodic_gait() {
    let z = default_guess();
    assert_eq!(z.len(), gaitlab_fit::gait::design::Layout::N);
    let settings = DesignSettings {
        speed_m_s: 0.75,
        step_length_m: None,
        max_step_asymmetry_m: 1.0,
        impose_stability: false,
        max_iterations: 3,
        // without the set-point row it only travels to gait.json
        setpoint_metric_tau_s: Some(0.03),
        ..DesignSettings::default()
    };
    let mut p = GaitDesign::new(BipedParams::default(), Gains::default(), settings);
    let out = design(
        &mut p,
        &Start {
            x: z,
            ..Start::default()
        },
        &|_| {},
    )
    .unwrap();
    let g = &out.gait;
    assert_eq!(g.setpoint_metric_tau_s, Some(0.03));
    // periodic to the 1e-9, evaluated with the physical contact checks on
    assert!(g.contact_checks);
    assert!(g.fixed_point_residual <= 1e-9, "{}", g.fixed_point_residual);
    assert!(
        (g.metrics.speed_m_s - 0.75).abs() < 1e-5,
        "{}",
        g.metrics.speed_m_s
    );
    // the KS torque bound is conservative: every true peak is below the limit
    assert!(
        g.metrics.peak_torque.max() <= 100.0,
        "{:?}",
        g.metrics.peak_torque
    );
    // the swing foot clears the ground by ≥ 1 cm in mid-swing (KS bound, 1 ms samples here)
    let r = cycle(
        &gaitlab_fit::biped::Dynamics::new(g.model),
        &g.coordination_controller(),
        g.run_options(),
        &g.fixed_point,
    );
    assert!(r.failure.is_none());
    let swing: Vec<_> = r
        .samples
        .iter()
        .filter(|s| s.step == 0 && s.phase == PhaseName::AS)
        .collect();
    let n = swing.len();
    let lowest = swing[n / 4..3 * n / 4]
        .iter()
        .map(|s| s.y_hip_m - 0.5 * s.phi_thigh_rad.cos() - 0.5 * s.phi_shank_rad.cos())
        .fold(f64::INFINITY, f64::min);
    assert!(lowest >= 0.0099, "{lowest}");
}

#[test]
fn the_reduced_problem_evaluates_at_a_true_fixed_point_whatever_its_anchor() {
    use gaitlab_fit::gait::nested::{NestedDesign, patterns_of};
    use gaitlab_fit::optim::sqp::Problem;
    let z = default_guess();
    assert_eq!(z.len(), gaitlab_fit::gait::design::Layout::N);
    let p = GaitDesign::new(
        BipedParams::default(),
        Gains::default(),
        DesignSettings {
            speed_m_s: 0.75,
            step_length_m: None,
            ..DesignSettings::default()
        },
    );
    let n = NestedDesign::new(&p, &z).unwrap();
    let zp = patterns_of(&z);
    // a nearby pattern: its fixed point, solved from the anchor, is periodic to Newton's 1e-11
    let mut zq = zp.clone();
    zq[0] += 2e-3;
    zq[8] -= 1e-3;
    let zf = n.full_vector(&zq).unwrap();
    let full = p.point(&zf).unwrap();
    for k in 0..4 {
        assert!(full.value.eq[k].abs() < 1e-10, "{:?}", full.value.eq);
    }
    // the values do not depend on where Newton started: re-anchor at zq and evaluate zp
    let a = n.eval(&zp).unwrap();
    n.accept(&zq);
    let b = n.eval(&zp).unwrap();
    assert_eq!(a.eq.len(), 1);
    for (x, y) in a.eq.iter().chain(&a.ineq).zip(b.eq.iter().chain(&b.ineq)) {
        assert!((x - y).abs() < 1e-8, "{x} vs {y}");
    }
    assert!((a.f - b.f).abs() < 1e-9 * a.f.abs());
}

/// A gait file, its path relative to this crate.
fn load(file: &str) -> gaitlab_fit::gait::Gait {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(file);
    gaitlab_fit::gait::Gait::load(&path).unwrap()
}

/// A recorded gait (`file` relative to the fit crate) and the same gait evaluated again from
/// its file (fixed point, spectrum and metrics recomputed with its own run options).
fn reevaluated(file: &str) -> (gaitlab_fit::gait::Gait, gaitlab_fit::gait::Gait) {
    use gaitlab_fit::gait::evaluate_frozen;
    use gaitlab_fit::poincare::NewtonOptions;
    let g = load(file);
    let again = evaluate_frozen(
        g.model,
        g.coordination.clone(),
        g.fixed_point,
        g.run_options(),
        &NewtonOptions::default(),
    )
    .unwrap();
    (g, again)
}

/// The stable gait of docs/RESULTS.md (docs/results/stable_0633_gait.json), checked from the
/// file alone: its fixed point re-evaluated with the physical contact checks on is periodic
/// and its frozen controller's Poincaré map contracts. Every number asserted here is the one
/// RESULTS.md reports.
#[test]
fn the_recorded_stable_gait_is_periodic_physical_and_stable() {
    let (g, again) = reevaluated("../docs/results/stable_0633_gait.json");
    assert!(g.contact_checks && g.tolerance <= 1e-12);
    assert!(
        again.fixed_point_residual <= 1e-9,
        "{}",
        again.fixed_point_residual
    );
    // ρ = 0.90005 (a real eigenvalue); the FD Jacobian is good to ~1e-6
    assert!(
        (again.spectral_radius - 0.90005).abs() < 1e-4,
        "{}",
        again.spectral_radius
    );
    let m = &again.metrics;
    assert!((m.speed_m_s - 0.6330).abs() < 5e-4, "{}", m.speed_m_s);
    assert!(
        (m.step_length_m - 0.4111).abs() < 5e-4,
        "{}",
        m.step_length_m
    );
    assert!(
        (m.cadence_steps_min - 92.38).abs() < 0.05,
        "{}",
        m.cadence_steps_min
    );
    assert!(m.peak_torque.max() < 100.0, "{:?}", m.peak_torque);
}

/// The stable compliant-touchdown gaits of docs/RESULTS.md ("A stable gait with a compliant
/// touchdown"), re-evaluated from their files with the contact checks on: each is a fixed
/// point, its spectral radius is the one recorded (the design's bound where that binds), every
/// torque stays within the thesis's 100 N m, both legs' vertical GRF has two humps, and the
/// metrics are the recorded ones (to the FD Jacobian's ~1e-6 for ρ, to rounding otherwise).
#[test]
fn the_recorded_compliant_gaits_are_periodic_physical_and_stable() {
    use gaitlab_fit::biped::TouchdownModel;
    // file, speed m/s, step m, cadence steps/min, stance %, peak knee flexion deg, the
    // stability bound it was designed to and ended on (ρ itself, or (Σ|λ|¹⁶)^{1/16} for gaits
    // (5) and (6)), or for the last two, which ended below their bound 0.98, their ρ
    for (file, speed, step, cadence, stance, knee, rho) in [
        (
            "stable_compliant_096_gait.json",
            0.9595,
            0.5168,
            111.40,
            61.87,
            39.75,
            0.98,
        ),
        (
            "stable_compliant_0865_gait.json",
            0.8650,
            0.4598,
            112.88,
            63.79,
            33.52,
            0.98,
        ),
        // with Table 2's knee within 25 % (≥ 46.7°) and the double hump kept
        (
            "stable_compliant_0865_knee_gait.json",
            0.8650,
            0.4716,
            110.05,
            63.05,
            53.62,
            0.98,
        ),
        // gait (4) with a wider stability margin and a firmer unassisted touchdown
        (
            "stable_compliant_0865_margin_gait.json",
            0.8650,
            0.4696,
            110.52,
            62.60,
            54.40,
            0.80,
        ),
        // gait (6): gait (3) redesigned so that the set-point controller's map contracts too
        (
            "stable_both_087_gait.json",
            0.8700,
            0.4624,
            112.90,
            63.69,
            32.53,
            0.995,
        ),
        // gait (7): `gaitlab gait design` from the compliant model's default guess with
        // fit/models/compliant_design.toml (the e2e test runs the command itself)
        (
            "designed_compliant_0865_gait.json",
            0.8650,
            0.4575,
            113.45,
            63.89,
            37.75,
            0.98,
        ),
        // gait (8): the same command with Table 2's range of motion asked for (the file's hip,
        // knee, hump and friction rows); its ρ is under the 0.98 bound from phase 1 on, so the
        // stability phase does not run and ρ is the value phase 1 ended on
        (
            "designed_compliant_0865_knee_gait.json",
            0.8650,
            0.4463,
            116.28,
            64.74,
            54.60,
            0.9634,
        ),
        // gait (8) redesigned 5 % inside the compliant sole's impulse allowance
        // (docs/results/knee_both.toml); its set-point map contracts too
        // (`on_the_knee_gait_inside_the_impulse_allowance_both_maps_contract`)
        (
            "designed_compliant_0865_knee_both_gait.json",
            0.8650,
            0.4457,
            116.45,
            64.77,
            54.65,
            0.9733,
        ),
        // gait (10): the knee gait inside the allowance redesigned for basins (ρ ≤ 0.8, the
        // impulses 20 % inside the allowance, |u| ≤ 90 N m, the set-point map bounded at τ =
        // 0.02 s; docs/results/knee_basin.toml, knee_basin_torque.toml); ended below its bound
        (
            "designed_compliant_0865_knee_basin_gait.json",
            0.8650,
            0.4450,
            116.64,
            64.67,
            50.12,
            0.5021,
        ),
        // gait (9): gait (6) redesigned for the set point's metric τ = 0.007 s, at 0.90 m/s
        // (docs/results/compliant_design.sh stage 9); below its smooth bound 0.995
        (
            "stable_both_tau_090_gait.json",
            0.9000,
            0.4867,
            110.95,
            62.78,
            32.96,
            0.9528,
        ),
    ] {
        let (g, again) = reevaluated(&format!("../docs/results/{file}"));
        assert_eq!(g.model.touchdown, TouchdownModel::Compliant, "{file}");
        assert!(g.contact_checks && g.tolerance <= 1e-12, "{file}");
        assert!(
            again.fixed_point_residual <= 1e-9,
            "{file}: {}",
            again.fixed_point_residual
        );
        assert!(
            again.spectral_radius < rho + 1e-4 && again.spectral_radius > rho - 2e-3,
            "{file}: {}",
            again.spectral_radius
        );
        let m = &again.metrics;
        let near = |what: &str, got: f64, want: f64, tol: f64| {
            assert!((got - want).abs() < tol, "{file}: {what} {got} vs {want}")
        };
        near("speed", m.speed_m_s, speed, 5e-4);
        near("step", m.step_length_m, step, 5e-4);
        near("cadence", m.cadence_steps_min, cadence, 0.05);
        near("stance", m.stance_pct, stance, 0.05);
        near("knee", m.peak_knee_deg, knee, 0.05);
        assert!(m.peak_torque.max() <= 100.0, "{file}: {:?}", m.peak_torque);
        assert_eq!(
            (
                m.vertical_grf_peaks_assisted,
                m.vertical_grf_peaks_unassisted
            ),
            (2, 2),
            "{file}"
        );
    }
}

/// `touchdown_phase_s` is the swing pattern's phase at touchdown: on a frozen gait's own cycle
/// the outputs are identically zero (y = ẏ = 0 at each swing start, exact input–output
/// linearisation), so the assisted knee row at that phase must give the knee angle the step
/// records at touchdown, which is measured from the state alone. The recorded stable gait
/// lands well before the thesis's s = 1 (RESULTS.md).
#[test]
fn the_touchdown_phase_places_the_landing_on_the_pattern() {
    use gaitlab_fit::biped::{Dynamics, RunOptions, Simulator};
    use gaitlab_fit::control::bezier::Bezier;
    let g = load("../docs/results/stable_0633_gait.json");
    let dy = Dynamics::new(g.model);
    let opts = RunOptions {
        steps: 2,
        ..g.run_options()
    };
    let r = Simulator::new(&dy, &g.coordination_controller(), opts).run(&g.fixed_point);
    assert!(r.failure.is_none());
    let s_a = r.steps[0].touchdown_phase_s.unwrap();
    let s_u = r.steps[1].touchdown_phase_s.unwrap();
    let knee = Bezier::new(&g.coordination.assisted.coefficients[1]).unwrap();
    let knee_at_td_deg = knee.eval(s_a).0.to_degrees();
    assert!(
        (knee_at_td_deg - r.steps[0].touchdown_knee_deg).abs() < 1e-6,
        "pattern {knee_at_td_deg} vs state {}",
        r.steps[0].touchdown_knee_deg
    );
    assert!(
        (0.85..0.87).contains(&s_a) && (0.65..0.67).contains(&s_u),
        "{s_a} {s_u}"
    );
}

/// The model fit's round-trip generator (tests/data/fit/w70_gait.json, made by `--example
/// winter_gait`): a stable, physical gait of Winter's model of a 70 kg, 1.75 m subject — the
/// parameters `gaitlab fit` scales from that subject's session.toml, exactly.
#[test]
fn the_round_trip_generator_is_a_stable_gait_of_a_winter_scaled_subject() {
    use gaitlab_fit::subject::scaling::{MeasuredLengths, scale};
    let (g, again) = reevaluated("../tests/data/fit/w70_gait.json");
    let mut winter = scale(70.0, 1.75, &MeasuredLengths::default(), None)
        .unwrap()
        .params;
    winter.touchdown = gaitlab_fit::biped::TouchdownModel::Compliant;
    assert_eq!(g.model, winter);
    assert!(g.contact_checks);
    assert!(
        again.fixed_point_residual <= 1e-9,
        "{}",
        again.fixed_point_residual
    );
    assert!(again.spectral_radius < 0.99, "{}", again.spectral_radius);
    assert!(again.metrics.peak_torque.max() <= 100.0);
    assert_eq!(
        (
            again.metrics.vertical_grf_peaks_assisted,
            again.metrics.vertical_grf_peaks_unassisted
        ),
        (2, 2)
    );
}

/// The design's second-hump rows (`min_second_hump_bw`) say what the reported hump count says:
/// on the compliant gait (3) of docs/RESULTS.md (two humps a side) both rows are positive at
/// 0.1 BW, on the rigid stable gait (one hump a side) neither is (no second hump of the
/// reports' 0.1 BW prominence).
#[test]
fn the_second_hump_rows_agree_with_the_reported_hump_count() {
    for (file, humps) in [
        ("stable_compliant_0865_gait.json", 2),
        ("stable_0633_gait.json", 1),
    ] {
        let g = load(&format!("../docs/results/{file}"));
        assert_eq!(
            (
                g.metrics.vertical_grf_peaks_assisted,
                g.metrics.vertical_grf_peaks_unassisted
            ),
            (humps, humps),
            "{file}"
        );
        let settings = DesignSettings {
            speed_m_s: g.metrics.speed_m_s,
            step_length_m: None,
            min_second_hump_bw: Some(0.1),
            ..DesignSettings::default()
        };
        let (_, ineq_names) = constraint_names(&settings);
        let p = GaitDesign::new(g.model, g.coordination.gains, settings);
        let v = p
            .point(&encode(&g.coordination, &g.fixed_point))
            .unwrap()
            .value;
        let n = ineq_names.len();
        assert_eq!(
            &ineq_names[n - 2..],
            ["second GRF hump assisted", "second GRF hump unassisted"]
        );
        for row in &v.ineq[n - 2..] {
            if humps == 2 {
                assert!(*row > 0.0, "{file}: {:?}", &v.ineq[n - 2..]);
            } else {
                assert!(*row <= 0.0, "{file}: {:?}", &v.ineq[n - 2..]);
            }
        }
    }
}

/// Scenario I on `g` over one grid (the default settings otherwise).
fn stabilization_over(
    g: &gaitlab_fit::gait::Gait,
    hip: gaitlab_fit::scenario::GridAxis,
    knee: gaitlab_fit::scenario::GridAxis,
) -> gaitlab_fit::scenario::stabilization::StabilizationResult {
    use gaitlab_fit::scenario::stabilization::{StabilizationSettings, run_stabilization};
    let settings = StabilizationSettings {
        hip_dev_pct: hip,
        knee_dev_deg: knee,
        ..StabilizationSettings::default()
    };
    run_stabilization(g, &settings, &|| {}).unwrap()
}

/// Scenario I along the two axes through the nominal (hip 0 … +50 % at the nominal knee, knee
/// 0 … +30° at the nominal hip, the default grid's steps): gait (5), gait (4) redesigned with
/// ρ ≤ 0.8 and a firmer unassisted touchdown, tolerates far larger deviations under the
/// coordination controller than gait (4) with its ρ 0.98 (docs/RESULTS.md, "A wider stability
/// margin"). The ranges are those of `gaitlab scenario stabilization` on the default grid.
#[test]
fn a_wider_stability_margin_widens_the_coordination_basin() {
    use gaitlab_fit::scenario::{ControllerKind, GridAxis};
    let axis = |lo: f64, hi: f64, step: f64| GridAxis { lo, hi, step };
    let ranges = |file: &str| {
        let g = load(&format!("../docs/results/{file}"));
        let along = |hip: GridAxis, knee: GridAxis| {
            stabilization_over(&g, hip, knee)
                .controllers
                .into_iter()
                .find(|c| c.controller == ControllerKind::Coordination)
                .unwrap()
        };
        let hip = along(axis(0.0, 50.0, 5.0), axis(0.0, 0.0, 3.0));
        let knee = along(axis(0.0, 0.0, 5.0), axis(0.0, 30.0, 3.0));
        let hi = |r: Option<gaitlab_fit::scenario::ValueRange>| r.map_or(f64::NAN, |r| r.hi);
        (
            hi(hip.tolerable_hip_range_pct),
            hi(knee.tolerable_knee_range_deg),
        )
    };
    assert_eq!(ranges("stable_compliant_0865_knee_gait.json"), (5.0, 6.0));
    assert_eq!(
        ranges("stable_compliant_0865_margin_gait.json"),
        (40.0, 27.0)
    );
}

/// The design settings' stability measures parse by the names docs/outputs.md gives them.
#[test]
fn a_set_point_metric_must_be_a_finite_non_negative_time() {
    for (tau, ok) in [
        (Some(0.007), true),
        (Some(0.0), true),
        (None, true),
        (Some(-0.01), false),
    ] {
        let s = DesignSettings {
            setpoint_metric_tau_s: tau,
            ..DesignSettings::default()
        };
        match s.validate() {
            Ok(()) => assert!(ok, "{tau:?} accepted"),
            Err((field, _)) => assert!(!ok && field == "setpoint_metric_tau_s", "{tau:?}: {field}"),
        }
    }
}

#[test]
fn the_stability_measures_are_read_by_their_documented_names() {
    use gaitlab_fit::gait::design::StabilityMeasure;
    for (name, measure) in [
        ("gelfand", StabilityMeasure::Gelfand),
        ("spectral_radius", StabilityMeasure::SpectralRadius),
        ("smooth_radius", StabilityMeasure::SmoothRadius),
    ] {
        let s: DesignSettings =
            toml::from_str(&format!("stability_measure = \"{name}\"\n")).unwrap();
        assert_eq!(s.stability_measure, measure, "{name}");
    }
}

/// The largest miss |P(x*) − x*| of a gait's own set-point controller (`rate`: its hold,
/// `None` continuous) started on the gait's fixed point.
fn setpoint_miss(g: &gaitlab_fit::gait::Gait, rate: Option<f64>) -> f64 {
    use gaitlab_fit::biped::{Dynamics, Simulator};
    use gaitlab_fit::control::Controller;
    let dy = Dynamics::new(g.model);
    let ctrl = Controller::SetPoint(g.setpoint_controller(rate).unwrap());
    let sim = Simulator::new(&dy, &ctrl, g.run_options());
    let x = g.fixed_point;
    let p = sim.return_map(&x).unwrap();
    p.iter()
        .zip(&x)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max)
}

/// The spectral radius of a gait's continuous set-point map at its fixed point (forward
/// differences of relative step 1e-5).
fn setpoint_rho(g: &gaitlab_fit::gait::Gait) -> f64 {
    use gaitlab_fit::biped::{Dynamics, Simulator};
    use gaitlab_fit::control::Controller;
    use gaitlab_fit::poincare::{NewtonOptions, jacobian};
    let dy = Dynamics::new(g.model);
    let ctrl = Controller::SetPoint(g.setpoint_controller(None).unwrap());
    let sim = Simulator::new(&dy, &ctrl, g.run_options());
    let opts = NewtonOptions {
        fd_rel: 1e-5,
        ..NewtonOptions::default()
    };
    let j = jacobian(&mut |v: &[f64]| sim.return_map(v), &g.fixed_point, &opts).unwrap();
    spectrum(&j).1
}

/// Gait (6), designed with the set-point controller's return map bounded as well
/// (`setpoint_stability_margin`, docs/RESULTS.md "Both controllers on one gait"): from its
/// fixed point the continuous set-point controller walks the gait's own cycle (held at 1 kHz
/// it does not, by 8e-3 m/s in ẏ), and its map contracts with ρ 0.980 (forward differences
/// of relative step 1e-5; the probe `setpoint_spectrum` gives 0.980 at 1e-4 and 1e-5 too).
#[test]
fn the_set_point_map_of_the_gait_designed_for_both_contracts() {
    let g = load("../docs/results/stable_both_087_gait.json");
    // measured 9.4e-6 (the path fit carried through a cycle) and 8.1e-3
    let (continuous, held) = (setpoint_miss(&g, None), setpoint_miss(&g, Some(1000.0)));
    assert!(continuous < 3e-5, "continuous: P(x*) − x* = {continuous:e}");
    assert!(held > 3e-3, "held at 1 kHz: P(x*) − x* = {held:e}");
    let rho = setpoint_rho(&g);
    assert!((rho - 0.980).abs() < 1e-3, "set-point ρ {rho}");
}

/// The knee gait 5 % inside the impulse allowance (docs/RESULTS.md, "Near gait (8), knee gaits
/// on which the set-point map contracts too"): the continuous set-point controller walks its
/// cycle from the fixed point (P(x*) − x* measured 1e-5) and its map contracts, ρ 0.911 —
/// where the knee gaits of the chain had ρ_sp 5.3. Under impulses of 1e-5 … 6e-5 BW·s (all the
/// coordination controller survives) both gain speed in proportion, coordination with its
/// cadence rising and its step length nearly kept (+0.043 % and +0.047 % at 6e-5 BW·s), set
/// point mostly by step length (+0.016 % and +0.11 %), and set point gains more (1.13 against
/// 0.79 mm/s): the thesis's cadence pattern, not its ranking.
#[test]
fn on_the_knee_gait_inside_the_impulse_allowance_both_maps_contract() {
    use gaitlab_fit::gait::design::table2;
    use gaitlab_fit::scenario::ControllerKind;
    use gaitlab_fit::scenario::speed::{SpeedSettings, run_speed};
    let g = load("../docs/results/designed_compliant_0865_knee_both_gait.json");
    assert!(g.metrics.peak_knee_deg > 0.75 * table2::PEAK_KNEE_DEG && g.spectral_radius < 0.98);
    let miss = setpoint_miss(&g, None);
    assert!(miss < 3e-5, "P(x*) − x* = {miss:e}");
    let rho = setpoint_rho(&g);
    assert!((rho - 0.911).abs() < 2e-3, "set-point ρ {rho}");
    let settings = SpeedSettings {
        impulses_bw_s: vec![0.0, 6e-5],
        ..SpeedSettings::default()
    };
    let r = run_speed(&g, &settings).unwrap();
    let run = |c: ControllerKind, k: usize| {
        let v: Vec<_> = r.runs.iter().filter(|x| x.controller == c).collect();
        assert!(v[k].survived, "{c:?} at {}", v[k].impulse_bw_s);
        (
            v[k].delta_speed_m_s.unwrap(),
            v[k].cadence_steps_min.unwrap(),
            v[k].step_length_m.unwrap(),
        )
    };
    let change = |c: ControllerKind| {
        let ((_, c0, l0), (dv, c1, l1)) = (run(c, 0), run(c, 1));
        (dv, c1 / c0 - 1.0, l1 / l0 - 1.0)
    };
    let (co_dv, co_cad, co_step) = change(ControllerKind::Coordination);
    let (sp_dv, sp_cad, sp_step) = change(ControllerKind::Setpoint);
    near("coordination Δspeed", co_dv, 0.79e-3, 0.02e-3);
    near("set-point Δspeed", sp_dv, 1.13e-3, 0.02e-3);
    near("coordination Δcadence", co_cad, 4.3e-4, 0.2e-4);
    near("coordination Δstep", co_step, 4.7e-4, 0.2e-4);
    near("set-point Δcadence", sp_cad, 1.6e-4, 0.2e-4);
    near("set-point Δstep", sp_step, 1.1e-3, 0.05e-3);
}

/// A Scenario II result's change under controller `c` from its first (zero-impulse) run to
/// run `k`: Δspeed [m/s] and the relative changes of cadence and step length. Every run of `c`
/// up to `k` must survive, and Δspeed must rise with each.
fn change_from_zero(
    r: &gaitlab_fit::scenario::speed::SpeedResult,
    c: gaitlab_fit::scenario::ControllerKind,
    k: usize,
) -> (f64, f64, f64) {
    let v: Vec<_> = r.runs.iter().filter(|x| x.controller == c).collect();
    assert!(v[..=k].iter().all(|x| x.survived), "{c:?}");
    let dv: Vec<f64> = v[..=k]
        .iter()
        .map(|x| x.delta_speed_m_s.unwrap() - v[0].delta_speed_m_s.unwrap())
        .collect();
    assert!(dv.windows(2).all(|w| w[1] > w[0]), "{c:?}: {dv:?}");
    let rel = |f: fn(&gaitlab_fit::scenario::speed::SpeedRun) -> Option<f64>| {
        f(v[k]).unwrap() / f(v[0]).unwrap() - 1.0
    };
    (
        dv[k],
        rel(|x| x.cadence_steps_min),
        rel(|x| x.step_length_m),
    )
}

/// |got − want| < tol, named.
fn near(what: &str, got: f64, want: f64, tol: f64) {
    assert!((got - want).abs() < tol, "{what}: {got:e} vs {want:e}")
}

/// Scenario II's ranking turns on the set point's nearest-point metric (docs/RESULTS.md,
/// "The set point's metric"): on the knee gait inside the impulse allowance, under impulses of
/// 6e-5 BW·s (coordination's largest that survives), with τ = 0 (the thesis's eq. 59,
/// position alone) the set-point controller gains 0.063 mm/s and its cadence carries it (step
/// −0.006 %); with τ = 0.007 s (a tenth of ε·Kd/Kp) 0.259 mm/s, a third of coordination's
/// 0.790 mm/s, as the thesis's Figure 12; with τ = 0.02 s 0.637 mm/s, the step length
/// carrying it (+0.058 % against cadence +0.016 %). Both maps contract throughout (set point
/// ρ 0.865, 0.892, 0.910). Each Δspeed is the change from the controller's own zero-impulse
/// run (the set point's fixed point is 1e-5 off the coordination's).
#[test]
fn on_the_knee_gait_the_set_point_s_metric_decides_scenario_ii_s_ranking() {
    use gaitlab_fit::scenario::ControllerKind;
    use gaitlab_fit::scenario::speed::{SpeedSettings, run_speed};
    let g = load("../docs/results/designed_compliant_0865_knee_both_gait.json");
    // measured (`gaitlab scenario speed --impulses 0:0.0001:0.00001 --setpoint-metric-tau-s T`)
    for (tau, rho_sp, want_dv, want_cadence, want_step) in [
        (0.0, 0.865, 0.0633e-3, 1.40e-4, -0.64e-4),
        (0.007, 0.892, 0.2585e-3, 1.54e-4, 1.47e-4),
        (0.02, 0.910, 0.6367e-3, 1.62e-4, 5.76e-4),
    ] {
        let settings = SpeedSettings {
            impulses_bw_s: vec![0.0, 6e-5],
            setpoint_metric_tau_s: Some(tau),
            ..SpeedSettings::default()
        };
        let r = run_speed(&g, &settings).unwrap();
        assert_eq!(r.gait.setpoint_metric_tau_s, Some(tau));
        let rho = r.gait.setpoint_spectral_radius.unwrap();
        assert!((rho - rho_sp).abs() < 2e-3, "τ {tau}: set-point ρ {rho}");
        let (co_dv, ..) = change_from_zero(&r, ControllerKind::Coordination, 1);
        near("coordination Δspeed", co_dv, 0.790e-3, 2e-6);
        let (dv, cadence, step) = change_from_zero(&r, ControllerKind::Setpoint, 1);
        near(&format!("τ {tau}: Δspeed"), dv, want_dv, 2e-6);
        near(&format!("τ {tau}: Δcadence"), cadence, want_cadence, 0.1e-4);
        near(&format!("τ {tau}: Δstep"), step, want_step, 0.1e-4);
    }
}

/// Gait (9), designed with the set point's metric τ = 0.007 s (docs/RESULTS.md, "The set
/// point's metric"): gait.json carries the τ, and at it the set-point map contracts (ρ 0.932;
/// 0.995 at τ = 0, 0.980 at ε·Kd/Kp = 0.07 s). On it the ranking of the knee gait is reversed:
/// under 2e-5 BW·s the set point gains 0.651 mm/s, coordination 0.165 mm/s, both with their
/// cadence falling.
#[test]
fn on_the_gait_designed_for_a_tenth_of_the_metric_the_set_point_gains_more() {
    use gaitlab_fit::scenario::ControllerKind;
    use gaitlab_fit::scenario::speed::{SpeedSettings, run_speed};
    let g = load("../docs/results/stable_both_tau_090_gait.json");
    assert_eq!(g.setpoint_metric_tau_s, Some(0.007));
    let rho = setpoint_rho(&g);
    assert!((rho - 0.932).abs() < 2e-3, "set-point ρ {rho}");
    let settings = SpeedSettings {
        impulses_bw_s: vec![0.0, 2e-5],
        ..SpeedSettings::default()
    };
    let r = run_speed(&g, &settings).unwrap();
    assert_eq!(r.gait.setpoint_metric_tau_s, Some(0.007));
    let (co_dv, co_cadence, _) = change_from_zero(&r, ControllerKind::Coordination, 1);
    let (sp_dv, sp_cadence, _) = change_from_zero(&r, ControllerKind::Setpoint, 1);
    // measured 0.1645 and 0.6513 mm/s; cadence −0.0154 and −0.0766 steps/min of 110.95
    near("coordination Δspeed", co_dv, 0.1645e-3, 2e-6);
    near("set-point Δspeed", sp_dv, 0.6513e-3, 2e-6);
    near("coordination Δcadence", co_cadence, -1.38e-4, 0.05e-4);
    near("set-point Δcadence", sp_cadence, -6.90e-4, 0.05e-4);
}

/// Both scenarios on gait (10), within every Table 2 tolerance (docs/RESULTS.md, "Both
/// scenarios on one knee gait"; `gaitlab scenario stabilization|speed` on it, the set point's
/// metric the gait's τ = 0.02 s).
/// - Scenario I at 1 % / 1° over hip 0 … +8 %, knee 0 … +4°: coordination tolerates all 45
///   points, the set point 7 (the nominal and a diagonal where the hip deviation is about twice
///   the knee's), and at each of those the coordination controller needs less peak torque
///   (the same at the nominal, 0.7–7.2 N m less elsewhere).
/// - Scenario II, impulses 0, 0.0005 and 0.001 BW·s: both gain speed monotonically,
///   coordination 1.9× as much; with coordination the cadence rises 0.98 % and the step
///   lengthens 0.77 %; with set point the step carries the change (+0.74 %, cadence +0.19 %).
#[test]
fn both_scenarios_hold_on_the_knee_gait_designed_for_basins() {
    use gaitlab_fit::scenario::speed::{SpeedSettings, run_speed};
    use gaitlab_fit::scenario::{ControllerKind, GridAxis};
    let g = load("../docs/results/designed_compliant_0865_knee_basin_gait.json");
    assert_eq!(g.setpoint_metric_tau_s, Some(0.02));
    let (co, sp) = (ControllerKind::Coordination, ControllerKind::Setpoint);
    let axis = |hi: f64| GridAxis {
        lo: 0.0,
        hi,
        step: 1.0,
    };
    let r = stabilization_over(&g, axis(8.0), axis(4.0));
    let at = |c: ControllerKind, h: f64, k: f64| {
        r.points
            .iter()
            .find(|p| p.controller == c && p.hip_dev_pct == h && p.knee_dev_deg == k)
            .unwrap()
    };
    let tolerable = |c: ControllerKind| {
        r.points
            .iter()
            .filter(|p| p.controller == c && p.tolerable)
            .map(|p| (p.hip_dev_pct, p.knee_dev_deg))
            .collect::<Vec<_>>()
    };
    assert_eq!(tolerable(co).len(), 45);
    let both = tolerable(sp);
    assert_eq!(
        both,
        [
            (0.0, 0.0),
            (2.0, 1.0),
            (3.0, 2.0),
            (4.0, 2.0),
            (6.0, 3.0),
            (7.0, 3.0),
            (8.0, 4.0)
        ]
    );
    for &(h, k) in &both {
        let (a, b) = (
            at(co, h, k).peak_torque_nm.unwrap(),
            at(sp, h, k).peak_torque_nm.unwrap(),
        );
        if (h, k) == (0.0, 0.0) {
            assert!((a - b).abs() < 0.02, "nominal: {a} vs {b}");
        } else {
            assert!(a < b - 0.5, "{h} %, {k}°: {a} vs {b}");
        }
    }
    let settings = SpeedSettings {
        impulses_bw_s: vec![0.0, 0.0005, 0.001],
        ..SpeedSettings::default()
    };
    let r = run_speed(&g, &settings).unwrap();
    let (co_dv, co_cadence, co_step) = change_from_zero(&r, co, 2);
    let (sp_dv, sp_cadence, sp_step) = change_from_zero(&r, sp, 2);
    // measured 15.20 and 8.10 mm/s; cadence +0.98 % and +0.19 %; step +0.77 % and +0.74 %
    near("coordination Δspeed", co_dv, 15.20e-3, 0.02e-3);
    near("set-point Δspeed", sp_dv, 8.10e-3, 0.02e-3);
    near("coordination Δcadence", co_cadence, 0.98e-2, 0.02e-2);
    near("coordination Δstep", co_step, 0.77e-2, 0.02e-2);
    near("set-point Δcadence", sp_cadence, 0.19e-2, 0.02e-2);
    near("set-point Δstep", sp_step, 0.74e-2, 0.02e-2);
}

/// Scenarios I and II on gait (6), the one nominal gait both controllers walk (docs/RESULTS.md
/// "Both controllers on one gait", from `gaitlab scenario stabilization|speed`). Scenario I along
/// the two axes through the nominal: coordination tolerates hip [0, +30] % and knee [0, +15]°,
/// set-point hip [0, +20] % and knee [0, +6]°, and wherever both tolerate a deviation the
/// coordination controller needs less peak torque (by 0.15–0.84 N m; the same at the nominal).
/// Scenario II: both gain speed monotonically; the set-point controller survives impulses up
/// to 0.0002 BW·s and gains more there than coordination (3.7 against 2.2 mm/s), and with
/// coordination the cadence falls slightly while the assisted step lengthens — the opposite
/// of the thesis's coordination response (RESULTS.md explains).
#[test]
fn both_controllers_walk_the_gait_designed_for_both() {
    use gaitlab_fit::scenario::speed::{SpeedSettings, run_speed};
    use gaitlab_fit::scenario::{ControllerKind, GridAxis};
    let g = load("../docs/results/stable_both_087_gait.json");
    let axis = |lo: f64, hi: f64, step: f64| GridAxis { lo, hi, step };
    let hip = stabilization_over(&g, axis(0.0, 50.0, 5.0), axis(0.0, 0.0, 3.0));
    let knee = stabilization_over(&g, axis(0.0, 0.0, 5.0), axis(0.0, 30.0, 3.0));
    let hi = |r: &gaitlab_fit::scenario::stabilization::StabilizationResult,
              c: ControllerKind,
              of_hip: bool| {
        let s = r.controllers.iter().find(|s| s.controller == c).unwrap();
        let range = if of_hip {
            s.tolerable_hip_range_pct
        } else {
            s.tolerable_knee_range_deg
        };
        range.map_or(f64::NAN, |r| r.hi)
    };
    let (co, sp) = (ControllerKind::Coordination, ControllerKind::Setpoint);
    assert_eq!((hi(&hip, co, true), hi(&knee, co, false)), (30.0, 15.0));
    assert_eq!((hi(&hip, sp, true), hi(&knee, sp, false)), (20.0, 6.0));
    let mut common = 0;
    for r in [&hip, &knee] {
        for p in r
            .points
            .iter()
            .filter(|p| p.controller == sp && p.tolerable)
        {
            let q = r
                .points
                .iter()
                .find(|q| {
                    q.controller == co
                        && q.hip_dev_pct == p.hip_dev_pct
                        && q.knee_dev_deg == p.knee_dev_deg
                })
                .unwrap();
            assert!(q.tolerable, "set-point alone tolerates {p:?}");
            let (a, b) = (q.peak_torque_nm.unwrap(), p.peak_torque_nm.unwrap());
            if p.hip_dev_pct == 0.0 && p.knee_dev_deg == 0.0 {
                assert!((a - b).abs() < 0.01, "nominal: {a} vs {b}");
            } else {
                assert!(
                    a < b - 0.1,
                    "{} %, {}°: {a} vs {b}",
                    p.hip_dev_pct,
                    p.knee_dev_deg
                );
                common += 1;
            }
        }
    }
    assert_eq!(common, 6);
    let settings = SpeedSettings {
        impulses_bw_s: (0..=10).map(|k| k as f64 * 1e-4).collect(),
        ..SpeedSettings::default()
    };
    let r = run_speed(&g, &settings).unwrap();
    let runs =
        |c: ControllerKind| -> Vec<_> { r.runs.iter().filter(|x| x.controller == c).collect() };
    let (co_runs, sp_runs) = (runs(co), runs(sp));
    assert!(co_runs.iter().all(|x| x.survived));
    let sp_survived: Vec<bool> = sp_runs.iter().map(|x| x.survived).collect();
    assert_eq!(&sp_survived[..4], &[true, true, true, false]);
    for w in co_runs.windows(2) {
        assert!(w[1].delta_speed_m_s.unwrap() > w[0].delta_speed_m_s.unwrap());
    }
    let dv = |x: &gaitlab_fit::scenario::speed::SpeedRun| x.delta_speed_m_s.unwrap();
    // measured 2.23 and 3.68 mm/s at 0.0002 BW·s
    assert!(
        (dv(co_runs[2]) - 2.23e-3).abs() < 5e-5,
        "{}",
        dv(co_runs[2])
    );
    assert!(
        (dv(sp_runs[2]) - 3.68e-3).abs() < 5e-5,
        "{}",
        dv(sp_runs[2])
    );
    // coordination at 0.001 BW·s: cadence 112.90 → 112.51 steps/min, step 0.4624 → 0.4682 m
    let (c0, c10) = (co_runs[0], co_runs[10]);
    let cadence = c10.cadence_steps_min.unwrap() - c0.cadence_steps_min.unwrap();
    let step = c10.step_length_m.unwrap() / c0.step_length_m.unwrap() - 1.0;
    assert!((cadence + 0.39).abs() < 0.02, "Δcadence {cadence}");
    assert!((step - 0.0126).abs() < 5e-4, "Δstep {step}");
}

/// Scenario I's deviation at AL, by hand: at a hip deviation of −100 % the straight assisted
/// leg lies along the unassisted leg (q3 = φ_thigh − φ_U = 0), so with the hip point fixed its
/// foot is l0 from the hip along that leg, whose own toe is r_U from it on the ground: the
/// assisted foot is (l0 − r_U)·cos φ_U below the ground. Gait (6)'s AL state has the
/// unassisted spring compressed (r_U < l0), so that deviation scuffs at t = 0 by default and,
/// with `start_below_ground = pass_through`, is simulated instead; along the hip axis the runs
/// that survive then reach below the nominal — coordination [−55, +50] %, set point
/// [−10, +20] % (the thesis: [−100, +50] % and [−10, +35] %) — while the tolerable ranges
/// stay [0, +30] % and [0, +20] %: every negative deviation needs more than 100 N m at the
/// assisted hip (106 N m at −5 %, docs/RESULTS.md).
#[test]
fn a_deviated_foot_below_the_ground_scuffs_or_passes_through() {
    use gaitlab_fit::biped::{
        Dynamics, FailureKind, RunOptions, Simulator, StartBelowGround, deviate,
    };
    use gaitlab_fit::scenario::stabilization::{StabilizationSettings, run_stabilization};
    use gaitlab_fit::scenario::{ControllerKind, GridAxis};
    let g = load("../docs/results/stable_both_087_gait.json");
    let dy = Dynamics::new(g.model);
    // the AL state from the section: hip at (x, y) above the unassisted toe at 0
    let [x, y, ..] = g.fixed_point;
    let l0 = g.model.rest_length_m;
    let (r_u, phi_u) = (x.hypot(y), x.atan2(y));
    assert!(
        r_u < l0 - 1e-3,
        "the unassisted spring is compressed at AL: {r_u}"
    );
    // the straight assisted leg behind the hip with its foot on the ground
    let phi_a = -(l0 * l0 - y * y).sqrt().atan2(y);
    let qa = [x, y, phi_a, phi_a];
    assert!(dy.assisted_foot(&qa).0[1].abs() < 1e-12);
    let q = deviate(&qa, phi_u, -100.0, 0.0);
    assert!((q[2] - phi_u).abs() < 1e-15 && (q[3] - phi_u).abs() < 1e-15);
    let depth = (l0 - r_u) * phi_u.cos();
    assert!(
        (dy.assisted_foot(&q).0[1] + depth).abs() < 1e-12,
        "{} vs {}",
        dy.assisted_foot(&q).0[1],
        -depth
    );
    // the run: a toe scuff at t = 0, or 50 steps walked
    let ctrl = g.coordination_controller();
    let opts = |b| RunOptions {
        steps: 50,
        tolerance: 1e-8,
        hip_deviation_pct: -10.0,
        contact_checks: g.contact_checks,
        start_below_ground: b,
        ..RunOptions::default()
    };
    let r = Simulator::new(&dy, &ctrl, opts(StartBelowGround::Scuff)).run(&g.fixed_point);
    let f = r.failure.unwrap();
    assert_eq!(
        (f.kind, f.step, f.t_s),
        (FailureKind::ToeScuff, 0, 0.0),
        "{f}"
    );
    let r = Simulator::new(&dy, &ctrl, opts(StartBelowGround::PassThrough)).run(&g.fixed_point);
    assert!(
        r.failure.is_none() && r.steps.len() == 50,
        "{:?}",
        r.failure
    );
    // the hip axis of Scenario I with the foot passing through
    let settings = StabilizationSettings {
        hip_dev_pct: GridAxis {
            lo: -100.0,
            hi: 50.0,
            step: 5.0,
        },
        knee_dev_deg: GridAxis {
            lo: 0.0,
            hi: 0.0,
            step: 3.0,
        },
        start_below_ground: StartBelowGround::PassThrough,
        ..StabilizationSettings::default()
    };
    let res = run_stabilization(&g, &settings, &|| {}).unwrap();
    let ranges = |c: ControllerKind| {
        let s = res.controllers.iter().find(|s| s.controller == c).unwrap();
        let (a, b) = (
            s.survived_hip_range_pct.unwrap(),
            s.tolerable_hip_range_pct.unwrap(),
        );
        ([a.lo, a.hi], [b.lo, b.hi])
    };
    assert_eq!(
        ranges(ControllerKind::Coordination),
        ([-55.0, 50.0], [0.0, 30.0])
    );
    assert_eq!(
        ranges(ControllerKind::Setpoint),
        ([-10.0, 20.0], [0.0, 20.0])
    );
}

/// The compliant model's default guess is the documented start of `gait design` for that model:
/// its model is exactly fit/models/thesis_table1_compliant.toml's (Table 1 with the compliant
/// touchdown), its gains are the ε 0.07, Kd 1 the chain chose (docs/RESULTS.md), and its
/// patterns walk a periodic orbit under the design's own rules (the nested design anchors at
/// it: a Newton fixed point within 1e-11 of the file's section state's orbit).
#[test]
fn the_compliant_default_guess_is_a_periodic_start_of_the_compliant_model_file() {
    use gaitlab_fit::biped::TouchdownModel;
    use gaitlab_fit::gait::design::{COMPLIANT_START_JSON, compliant_default_guess};
    use gaitlab_fit::gait::nested::NestedDesign;
    let file = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("models/thesis_table1_compliant.toml");
    let model = BipedParams::from_toml(&std::fs::read_to_string(file).unwrap()).unwrap();
    assert_eq!(model.touchdown, TouchdownModel::Compliant);
    let g = gaitlab_fit::gait::Gait::from_json(COMPLIANT_START_JSON, "start").unwrap();
    assert_eq!(g.model, model);
    let (z, gains) = compliant_default_guess();
    assert_eq!(z.len(), gaitlab_fit::gait::design::Layout::N);
    assert_eq!((gains.epsilon, gains.kd), (0.07, 1.0));
    let p = GaitDesign::new(model, gains, DesignSettings::default());
    let nd = NestedDesign::new(&p, &z).unwrap();
    let x = nd
        .fixed_point(&gaitlab_fit::gait::nested::patterns_of(&z))
        .unwrap();
    let moved = x
        .iter()
        .zip(&z[..4])
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    // the file's fixed point was solved with the contact checks on at 1e-12; the design's
    // rules (checks off, 1e-11) give the same orbit to its integration error
    assert!(moved < 1e-6, "{moved}");
}
