use super::*;
use crate::control::bezier::Bezier;

fn grid(n: usize) -> Vec<f64> {
    (0..n).map(|i| i as f64 / (n - 1) as f64).collect()
}

fn sample(alpha: &[f64], s: &[f64]) -> Vec<f64> {
    let b = Bezier::new(alpha).unwrap();
    s.iter().map(|&x| b.eval_bernstein(x).0).collect()
}

#[test]
fn noise_free_samples_give_back_the_coefficients() {
    // G3's assisted hip and knee rows (Coordination::reference) and an unassisted-like row
    let s = grid(51);
    for alpha in [
        vec![0.460, 0.465, -1.119, -1.199, -0.527, -0.723],
        vec![0.0, 0.0, 2.115, 0.816, 0.0, 0.0],
        vec![0.480, 0.457, -0.440, -0.791, -0.966, -0.516],
    ] {
        let y = sample(&alpha, &s);
        // unconstrained, and with constraints the true curve satisfies (start value, the knee's
        // end, bounds that are not active)
        for c in [
            RowConstraints::default(),
            RowConstraints {
                start_value: Some(alpha[0]),
                start_slope: Some(5.0 * (alpha[1] - alpha[0])),
                end_value: Some(alpha[5]),
                bounds: Some((-2.5, 2.5)),
                ..Default::default()
            },
        ] {
            let f = fit_bezier_row(&s, &y, 5, &c).unwrap();
            for (a, b) in f.coefficients.iter().zip(&alpha) {
                assert!((a - b).abs() < 1e-9, "{a} vs {b} ({c:?})");
            }
            assert!(f.rms < 1e-10 && f.active_bounds.is_empty());
        }
    }
}

#[derive(serde::Deserialize)]
struct Golden {
    cases: Vec<Case>,
}
#[derive(serde::Deserialize)]
struct Case {
    name: String,
    degree: usize,
    s: Vec<f64>,
    y: Vec<f64>,
    coefficients: Vec<f64>,
    rms: f64,
}

#[test]
fn unconstrained_fit_matches_numpy_lstsq() {
    // fit/tests/data/bezier_lstsq.py: Bernstein matrix from math.comb, numpy.linalg.lstsq
    // (SVD). Both solve a well-conditioned least squares (cond(B) < 1e3 for these degrees), so
    // the coefficients agree to ~1e-12; 1e-9 leaves room for clarabel's path (the polished
    // KKT solve gives the exact minimiser).
    let g: Golden =
        serde_json::from_str(include_str!("../../../tests/data/bezier_lstsq.json")).unwrap();
    assert_eq!(g.cases.len(), 3);
    for c in &g.cases {
        let f = fit_bezier_row(&c.s, &c.y, c.degree, &RowConstraints::default()).unwrap();
        for (a, b) in f.coefficients.iter().zip(&c.coefficients) {
            assert!((a - b).abs() < 1e-9, "{}: {a} vs {b}", c.name);
        }
        assert!((f.rms - c.rms).abs() < 1e-12, "{}", c.name);
    }
}

#[test]
fn an_active_bound_holds_exactly_and_moves_the_solution_the_expected_way() {
    // A knee-like bump whose free fit has a coefficient above 1.2 rad: bound the coefficients
    // at [−0.05, 1.2]. The bounded coefficient sits on 1.2 exactly, every coefficient is
    // within the bounds (so the curve stays ≤ 1.2 rad on [0, 1], convex hull), and the
    // residual grows.
    let g: Golden =
        serde_json::from_str(include_str!("../../../tests/data/bezier_lstsq.json")).unwrap();
    let c = g.cases.iter().find(|c| c.name == "knee_like_deg6").unwrap();
    let free = fit_bezier_row(&c.s, &c.y, 6, &RowConstraints::default()).unwrap();
    let top = free.coefficients.iter().cloned().fold(f64::MIN, f64::max);
    assert!(top > 1.2, "{top}");
    let bounded = fit_bezier_row(
        &c.s,
        &c.y,
        6,
        &RowConstraints {
            bounds: Some((-0.05, 1.2)),
            ..Default::default()
        },
    )
    .unwrap();
    assert!(!bounded.active_bounds.is_empty());
    for &(k, b) in &bounded.active_bounds {
        assert_eq!(
            bounded.coefficients[k], b,
            "exactly on the bound (polished)"
        );
    }
    assert!(
        bounded
            .coefficients
            .iter()
            .all(|v| *v <= 1.2 && *v >= -0.05)
    );
    let k = free.coefficients.iter().position(|v| *v == top).unwrap();
    assert!(bounded.coefficients[k] < free.coefficients[k]);
    assert!(bounded.rms > free.rms);
    let curve = sample(&bounded.coefficients, &grid(201));
    assert!(curve.iter().all(|v| *v <= 1.2 + 1e-12));

    // An end-value equality (knee straight at s = 1) is met exactly and pulls the end down
    let end = fit_bezier_row(
        &c.s,
        &c.y,
        6,
        &RowConstraints {
            end_value: Some(0.0),
            end_slope: Some(0.0),
            ..Default::default()
        },
    )
    .unwrap();
    assert!(end.coefficients[6].abs() < 1e-14 && end.coefficients[5].abs() < 1e-14);
    assert!(free.coefficients[6].abs() > 1e-3 && end.rms > free.rms);
}

#[test]
fn bad_inputs_are_errors() {
    let s = grid(5);
    let y = vec![0.0; 5];
    assert!(fit_bezier_row(&s, &y, 0, &RowConstraints::default()).is_err());
    assert!(fit_bezier_row(&s, &y[..4], 2, &RowConstraints::default()).is_err());
    assert!(fit_bezier_row(&s[..2], &y[..2], 5, &RowConstraints::default()).is_err());
    let mut yn = y.clone();
    yn[2] = f64::NAN;
    assert!(fit_bezier_row(&s, &yn, 2, &RowConstraints::default()).is_err());
    let c = RowConstraints {
        bounds: Some((1.0, 0.0)),
        ..Default::default()
    };
    assert!(fit_bezier_row(&s, &y, 2, &c).is_err());
}

#[test]
fn leg_line_offset_is_half_the_knee_angle_for_equal_segments() {
    for k in [0.0, 0.3, 1.1] {
        assert!((leg_line_offset(k, 0.5, 0.5) - k / 2.0).abs() < 1e-15);
    }
    assert_eq!(assisted_side(Side::Right, None), Side::Left);
    assert_eq!(assisted_side(Side::Right, Some(Side::Right)), Side::Right);
}

/// S01's Baseline, analysed as `gaitlab process` does.
fn s01_baseline() -> (TrialAnalysis, Side) {
    use gaitlab_analysis::pipeline::{AnalysisSettings, analyse_trial};
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../sample_data/sessions/S01");
    let session = gaitlab_ingest::session::load_session(&dir).unwrap();
    let cfg = &session.config.trials[0];
    assert_eq!(cfg.name, "Baseline");
    let trial = gaitlab_ingest::read::read_trial(&session, cfg).unwrap();
    let a = analyse_trial(
        &trial,
        cfg,
        &session.config.subject,
        &session.config.lab,
        &AnalysisSettings::default(),
    )
    .unwrap();
    (a, session.config.subject.pushoff_side)
}

#[test]
fn sample_session_s01_fits_with_small_residuals() {
    let (a, pushoff) = s01_baseline();
    let side = assisted_side(pushoff, None);
    assert_eq!(side, Side::Left);
    let m = measured_coordination(&a, side, 0.404, 0.406).unwrap();
    assert!(
        m.assisted.s.len() >= 45 && m.unassisted.s.len() >= 20,
        "{} {}",
        m.assisted.s.len(),
        m.unassisted.s.len()
    );
    let f = fit_coordination(&m, &FitOptions::default(), Gains::default()).unwrap();
    for r in &f.residuals {
        eprintln!(
            "{}: rms {:.3}° max {:.3}° ({} points, {} at bounds)",
            r.joint, r.rms_deg, r.max_deg, r.points, r.active_bounds
        );
    }
    // Threshold: the mean curves are smooth (averages of ≥ 10 strides of 6 Hz-filtered
    // markers); a degree-5 Bézier follows such a curve to well under a degree, and 2° RMS is
    // the noise floor of marker-based sagittal angles (skin motion, ~2–5° in the literature),
    // so a fit above it would be a wrong model, not noise.
    for r in &f.residuals {
        assert!(r.rms_deg < 2.0, "{}: {}", r.joint, r.rms_deg);
    }
    // S01's grid ends (s = 0, 1) are empty and its knee at s = 0.98 is 15.9° flexed, so no
    // start value and no straight-knee end are imposed; the ROM bounds (measured range ± 20°)
    // are the constraints, and one coefficient per row sits on one
    let knee = &f.residuals[1];
    assert_eq!(knee.constraints.start_value, None);
    assert_eq!(knee.constraints.end_value, None);
    assert!(f.residuals.iter().all(|r| r.active_bounds >= 1));
    // phase ranges in the model's sign: θ increases through the swing (the stance leg rotates
    // forward), as in Coordination::reference()
    assert!(f.coordination.assisted.theta_end_rad > f.coordination.assisted.theta_start_rad);
    assert!(f.coordination.unassisted.theta_end_rad > f.coordination.unassisted.theta_start_rad);
}

#[test]
fn every_bundled_synthetic_subject_baseline_fits() {
    // S01 (C3D), S02 (TRC + force CSV), S03 (MCAP), each with its own push-off side and
    // measured segment lengths. Measured RMS (deg, assisted hip / knee / unassisted hip):
    // S01 1.46 / 1.50 / 0.94, S02 1.55 / 1.50 / 0.85, S03 1.39 / 1.46 / 0.96; the faster trials
    // fit within 2.2°. The 2° threshold as above.
    use gaitlab_analysis::pipeline::{AnalysisSettings, analyse_trial};
    for id in ["S01", "S02", "S03"] {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../sample_data/sessions")
            .join(id);
        let session = gaitlab_ingest::session::load_session(&dir).unwrap();
        let subject = &session.config.subject;
        let cfg = session
            .config
            .trials
            .iter()
            .find(|t| t.name == "Baseline")
            .unwrap();
        let trial = gaitlab_ingest::read::read_trial(&session, cfg).unwrap();
        let a = analyse_trial(
            &trial,
            cfg,
            subject,
            &session.config.lab,
            &AnalysisSettings::default(),
        )
        .unwrap();
        let seg = subject.segment_lengths_m.as_ref().unwrap();
        let side = assisted_side(subject.pushoff_side, None);
        let m = measured_coordination(&a, side, seg.thigh.unwrap(), seg.shank.unwrap()).unwrap();
        let f = fit_coordination(&m, &FitOptions::default(), Gains::default()).unwrap();
        for r in &f.residuals {
            assert!(r.rms_deg < 2.0, "{id} {}: {}", r.joint, r.rms_deg);
        }
    }
}
