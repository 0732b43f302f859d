//! The subject-fit issue's round trip, first half: a session synthesised from the walking model
//! (fit/src/subject/synth.rs, docs/sample-data.md "Model sessions") goes through
//! `gaitlab process`, and the analysis must find the gait the simulator walked.

use gaitlab_e2e::{gaitlab, repo_root};
use gaitlab_fit::biped::{Dynamics, RunOptions, Simulator};
use gaitlab_fit::gait::Gait;
use gaitlab_fit::subject::synth::ModelTruth;
use gaitlab_ingest::trial::Side;

/// Percentage of the cycle each leg carries at least `threshold_n` in the simulator's own
/// (unfiltered) ground reaction: stance as the lab's force threshold defines it.
fn threshold_stance_pct(g: &Gait, threshold_n: f64) -> (f64, f64) {
    let dy = Dynamics::new(g.model);
    let dt = 1e-5;
    let opts = RunOptions {
        steps: 2,
        sample_period_s: dt,
        ..g.run_options()
    };
    let r = Simulator::new(&dy, &g.coordination_controller(), opts).run(&g.fixed_point);
    let (mut a, mut u, mut n) = (0usize, 0usize, 0usize);
    for s in &r.samples {
        let k = (s.t_s / dt).round();
        if (s.t_s - k * dt).abs() > 1e-9 || s.t_s >= g.metrics.cycle_time_s {
            continue;
        }
        n += 1;
        a += usize::from(s.grf_assisted_y_n >= threshold_n);
        u += usize::from(s.grf_unassisted_y_n >= threshold_n);
    }
    (100.0 * a as f64 / n as f64, 100.0 * u as f64 / n as f64)
}

/// The recorded stable gait (docs/RESULTS.md) and its path.
fn stable_gait() -> (std::path::PathBuf, Gait) {
    let p = repo_root().join("docs/results/stable_0633_gait.json");
    let g = Gait::load(&p).unwrap();
    (p, g)
}

/// `gaitlab sample-data --from-gait GAIT --out OUT EXTRA…`; returns the output.
fn synthesise(
    gait: &std::path::Path,
    out: &std::path::Path,
    extra: &[&str],
) -> std::process::Output {
    let mut args = vec![
        "sample-data",
        "--from-gait",
        gait.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    gaitlab(&args)
}

/// The unassisted leg's shortest length over a cycle [m].
fn shortest_unassisted_leg_m(g: &Gait) -> f64 {
    let dy = Dynamics::new(g.model);
    let opts = RunOptions {
        steps: 2,
        sample_period_s: 1e-4,
        ..g.run_options()
    };
    let r = Simulator::new(&dy, &g.coordination_controller(), opts).run(&g.fixed_point);
    r.samples
        .iter()
        .map(|s| s.r_unassisted_m)
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn process_finds_the_gait_the_model_walked() {
    let (gait_path, gait) = stable_gait();
    let d = tempfile::tempdir().unwrap();
    let o = synthesise(&gait_path, d.path(), &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let dir = d.path().join("M01");
    // the session carries the gait it was made from, unchanged
    assert_eq!(Gait::load(&dir.join("gait.json")).unwrap(), gait);
    let truth: ModelTruth =
        serde_json::from_str(&std::fs::read_to_string(dir.join("model_truth.json")).unwrap())
            .unwrap();
    assert_eq!(truth.assisted_side, Side::Left);
    assert!(truth.section_drift < 1e-9, "{}", truth.section_drift);
    let out = d.path().join("out");
    let o = gaitlab(&[
        "process",
        dir.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("M01").join("summary.json")).unwrap(),
    )
    .unwrap();
    let t = &s["trials"][0];
    let side = |k: &str, sd: &str| t[k][sd].as_f64().unwrap();
    let rel = |a: f64, b: f64| (a - b).abs() / b.abs();

    // every stride of both sides is used (10 left, 9 right in 14 s)
    assert_eq!(t["strides_rejected"]["left"], 0);
    assert_eq!(t["strides_rejected"]["right"], 0);
    assert!(t["strides_used"]["right"].as_u64().unwrap() >= 9);

    // The round-trip tolerances are 2 % on speed, cadence and step length; measured:
    // −0.36 % (the hip's apparent drift over a trial of 10.8 cycles), 7e-6 and +0.5 % (heel
    // markers at 100 Hz, interpolated at a heel strike where the landing foot stops).
    let speed = t["speed_m_s"].as_f64().unwrap();
    assert!(
        rel(speed, truth.speed_m_s) < 0.01,
        "speed {speed} vs {}",
        truth.speed_m_s
    );
    for sd in ["left", "right"] {
        let c = side("cadence_steps_min", sd);
        assert!(rel(c, truth.cadence_steps_min) < 1e-4, "{sd} cadence {c}");
    }
    let (sl_a, sl_u) = (
        side("step_length_m", "left"),
        side("step_length_m", "right"),
    );
    assert!(
        rel(sl_a, truth.step_length_assisted_m) < 0.01,
        "assisted step {sl_a}"
    );
    assert!(
        rel(sl_u, truth.step_length_unassisted_m) < 0.01,
        "unassisted step {sl_u}"
    );

    // Stance by the 20 N threshold. The rigid unassisted landing stops the leg's motion along
    // its axis, so its spring starts from rest and the force takes 26.5 ms to reach 20 N: the
    // lab's stance is 2.3 points shorter than the model's contact (68.0 %). The threshold
    // stance of the simulator's own, unfiltered force is the reference; the analysis's 30 Hz
    // filter makes the assisted landing's 553 N jump cross 20 N ≈ 10 ms early (0.8 points).
    let (st_a, st_u) = threshold_stance_pct(&gait, 20.0);
    let (sa, su) = (side("stance_pct", "left"), side("stance_pct", "right"));
    assert!((sa - st_a).abs() < 1.0, "assisted stance {sa} vs {st_a}");
    assert!((su - st_u).abs() < 1.0, "unassisted stance {su} vs {st_u}");
    assert!(truth.stance_pct_unassisted - su > 1.5);

    // Peak angles of the assisted leg (the markers are filtered at 6 Hz; in stance the thigh
    // marker line follows the bent two-link reading of the SLIP leg): measured −0.31° and
    // +0.02°.
    let (hip, knee) = (
        side("peak_hip_flexion_deg", "left"),
        side("peak_knee_flexion_deg", "left"),
    );
    assert!(
        (hip - truth.peak_hip_deg).abs() < 0.5,
        "hip {hip} vs {}",
        truth.peak_hip_deg
    );
    assert!(
        (knee - truth.peak_knee_deg).abs() < 0.5,
        "knee {knee} vs {}",
        truth.peak_knee_deg
    );
    // The unassisted leg has no knee: its markers read the SLIP's compression through the
    // two-link leg of the same hip–foot distance, so its peak knee flexion is that of its
    // shortest stance length (the 6 Hz filter takes a little off the peak).
    let r_min = shortest_unassisted_leg_m(&gait);
    let (lt, ls) = (gait.model.thigh_length_m, gait.model.shank_length_m);
    let knee_u = ((r_min * r_min - lt * lt - ls * ls) / (2.0 * lt * ls))
        .acos()
        .to_degrees();
    let knee_right = side("peak_knee_flexion_deg", "right");
    assert!(
        (knee_right - knee_u).abs() < 1.0,
        "{knee_right} vs {knee_u}"
    );

    // θ at the start of each side's single support is the other swing's θ_s, which the
    // frozen patterns hold (the model's φ = −θ): measured 0.13° and 0.10° apart (the 20 N
    // toe-off comes 3 ms before the model's lift-off).
    let th_a = side("theta_ss_start_deg", "left");
    let th_u = side("theta_ss_start_deg", "right");
    let us_start = -gait.coordination.unassisted.theta_start_rad.to_degrees();
    let as_start = -gait.coordination.assisted.theta_start_rad.to_degrees();
    assert!((th_a - us_start).abs() < 0.3, "{th_a} vs {us_start}");
    assert!((th_u - as_start).abs() < 0.3, "{th_u} vs {as_start}");
}

#[test]
fn a_gait_that_does_not_walk_gives_a_clear_error_and_no_session() {
    let d = tempfile::tempdir().unwrap();
    let mut g: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(stable_gait().0).unwrap()).unwrap();
    // a start state 10 cm too low: the stance spring is crushed and the walk fails at once
    g["fixed_point"][1] = (g["fixed_point"][1].as_f64().unwrap() - 0.1).into();
    let bad = d.path().join("bad_gait.json");
    std::fs::write(&bad, g.to_string()).unwrap();
    let out = d.path().join("out");
    let o = synthesise(&bad, &out, &[]);
    assert_eq!(o.status.code(), Some(1));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("bad_gait.json"), "{e}");
    assert!(!out.join("M01").exists());

    // a start 0.1 mm off the fixed point walks, but is not the periodic gait its file claims
    let mut g: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(stable_gait().0).unwrap()).unwrap();
    g["fixed_point"][1] = (g["fixed_point"][1].as_f64().unwrap() + 1e-4).into();
    let off = d.path().join("off_gait.json");
    std::fs::write(&off, g.to_string()).unwrap();
    let o = synthesise(&off, &out, &[]);
    assert_eq!(o.status.code(), Some(1));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("off_gait.json") && e.contains("not periodic"),
        "{e}"
    );
    assert!(!out.join("M01").exists());
}

#[test]
fn the_c3d_carries_the_simulators_forces_at_its_point_feet() {
    // Read back through the C3D reader and the plates' own calibration (not the analysis):
    // each plate's lab-frame reaction must be the simulator's ground reaction of the leg on
    // that belt, to the C3D's f32 storage, and its CoP the point foot on the moving belt.
    use gaitlab_fit::biped::{Dynamics, RunOptions, Simulator};
    use gaitlab_ingest::forceplate::lab_wrench;
    use gaitlab_ingest::frame::AxisMap;
    let (gait_path, g) = stable_gait();
    let d = tempfile::tempdir().unwrap();
    let o = synthesise(&gait_path, d.path(), &["--duration-s", "2"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let trial =
        gaitlab_ingest::c3d::read(&d.path().join("M01/Baseline.c3d"), &AxisMap::IDENTITY).unwrap();
    assert_eq!(trial.plates.len(), 2);
    let dt = 1.0 / 2000.0;
    let dy = Dynamics::new(g.model);
    let opts = RunOptions {
        steps: 4,
        sample_period_s: dt,
        ..g.run_options()
    };
    let r = Simulator::new(&dy, &g.coordination_controller(), opts).run(&g.fixed_point);
    let left = lab_wrench(&trial.plates[0], 20.0).unwrap(); // assisted (push-off right)
    let right = lab_wrench(&trial.plates[1], 20.0).unwrap();
    let v = g.metrics.speed_m_s;
    let x0 = r.samples[0].x_hip_m;
    let mut checked = 0;
    for s in r.samples.iter().filter(|s| s.t_s < 1.99) {
        let k = (s.t_s / dt).round();
        if (s.t_s - k * dt).abs() > 1e-9 {
            continue;
        }
        let k = k as usize;
        for (w, f, phi, len) in [
            (
                &left[k],
                [s.grf_assisted_x_n, s.grf_assisted_y_n],
                s.phi_thigh_rad,
                s.r_assisted_m,
            ),
            (
                &right[k],
                [s.grf_unassisted_x_n, s.grf_unassisted_y_n],
                s.phi_unassisted_rad,
                s.r_unassisted_m,
            ),
        ] {
            // f32 channels: 1e-6 relative of the largest force (≈ 1e-3 N)
            assert!(
                (w.grf_n[0] - f[0]).abs() < 2e-3,
                "t {} fx {:?} vs {f:?}",
                s.t_s,
                w.grf_n
            );
            assert!(
                (w.grf_n[1] - f[1]).abs() < 2e-3,
                "t {} fy {:?} vs {f:?}",
                s.t_s,
                w.grf_n
            );
            if f[1] > 100.0 {
                // point foot = hip − r (sin φ, cos φ), carried back by the belt
                let foot_x = s.x_hip_m - len * phi.sin() - v * s.t_s - x0;
                assert!(
                    (w.cop_m[0] - foot_x).abs() < 1e-4,
                    "t {} cop {:?}",
                    s.t_s,
                    w.cop_m
                );
                assert!(w.cop_m[1].abs() < 1e-6);
                checked += 1;
            }
        }
    }
    assert!(checked > 2000, "{checked}");
}

/// Row `j` of a swing pattern at stance-leg angle θ (model sign) [rad].
fn pattern_at(p: &gaitlab_fit::control::SwingPattern, j: usize, theta: f64) -> f64 {
    let b = gaitlab_fit::control::bezier::Bezier::new(&p.coefficients[j]).unwrap();
    b.eval((theta - p.theta_start_rad) / (p.theta_end_rad - p.theta_start_rad))
        .0
}

/// RMS [deg] of `curve(j, i, θ) − pattern(θ)` over the swing points of `m`, θ in the model's
/// sign, per row of the pattern.
fn rms_against_pattern(
    m: &gaitlab_fit::subject::coordination::MeasuredSwing,
    curve: impl Fn(usize, usize, f64) -> f64,
    p: &gaitlab_fit::control::SwingPattern,
) -> Vec<f64> {
    (0..p.coefficients.len())
        .map(|j| {
            let ss: f64 =
                m.s.iter()
                    .enumerate()
                    .map(|(i, &s)| {
                        let theta = m.theta_start_rad + s * (m.theta_end_rad - m.theta_start_rad);
                        (curve(j, i, theta) - pattern_at(p, j, theta)).powi(2)
                    })
                    .sum();
            (ss / m.s.len() as f64).sqrt().to_degrees()
        })
        .collect()
}

/// The model session of the stable gait, synthesised through the binary, read and analysed
/// as `gaitlab process` does: (gait, session, trial, analysis). The temporary folder lives
/// as long as the returned guard.
fn analysed_model_session() -> (
    Gait,
    gaitlab_ingest::session::Session,
    gaitlab_ingest::trial::Trial,
    gaitlab_analysis::pipeline::TrialAnalysis,
    tempfile::TempDir,
) {
    use gaitlab_analysis::pipeline::{AnalysisSettings, analyse_trial};
    let (gait_path, g) = stable_gait();
    let d = tempfile::tempdir().unwrap();
    let o = synthesise(&gait_path, d.path(), &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let session = gaitlab_ingest::session::load_session(&d.path().join("M01")).unwrap();
    let cfg = &session.config.trials[0];
    let trial = gaitlab_ingest::read::read_trial(&session, cfg).unwrap();
    let a = analyse_trial(
        &trial,
        cfg,
        &session.config.subject,
        &session.config.lab,
        &AnalysisSettings::default(),
    )
    .unwrap();
    (g, session, trial, a, d)
}

#[test]
fn the_coordination_fit_gives_back_the_patterns_the_model_walked() {
    // The model session's analysis, through the coordination fit of the subject-fit issue:
    // the measured coordination curves (assisted hip and knee against the unassisted stance
    // θ, unassisted hip against the assisted θ) and the Bézier rows fitted to them must be the
    // model's own patterns over the θ each swing walks. The round-trip bound is 1° RMS.
    use gaitlab_fit::control::Gains;
    use gaitlab_fit::subject::coordination::{
        FitOptions, assisted_side, fit_coordination, measured_coordination,
    };
    let (g, session, _, a, _dir) = analysed_model_session();
    let subject = &session.config.subject;
    let side = assisted_side(subject.pushoff_side, None);
    let m =
        measured_coordination(&a, side, g.model.thigh_length_m, g.model.shank_length_m).unwrap();
    let fit = fit_coordination(&m, &FitOptions::default(), Gains::default()).unwrap();
    let c = &g.coordination;
    let measured_a = rms_against_pattern(&m.assisted, |j, i, _| m.assisted.rows[j][i], &c.assisted);
    let measured_u = rms_against_pattern(
        &m.unassisted,
        |j, i, _| m.unassisted.rows[j][i],
        &c.unassisted,
    );
    let fitted_a = rms_against_pattern(
        &m.assisted,
        |j, _, th| pattern_at(&fit.coordination.assisted, j, th),
        &c.assisted,
    );
    let fitted_u = rms_against_pattern(
        &m.unassisted,
        |j, _, th| pattern_at(&fit.coordination.unassisted, j, th),
        &c.unassisted,
    );
    // measured 0.49° / 0.92° (assisted hip / knee: the 6 Hz marker filter across the landing,
    // where the knee stops at once) and 0.24° (unassisted hip); the fitted rows 0.46° / 0.87°
    // and 0.23°
    for (what, v) in [
        ("measured assisted", &measured_a),
        ("measured unassisted", &measured_u),
        ("fitted assisted", &fitted_a),
        ("fitted unassisted", &fitted_u),
    ] {
        assert!(v.iter().all(|&x| x < 1.0), "{what}: {v:?} deg RMS");
    }
}

#[test]
fn the_mean_joint_curves_are_the_models_over_its_gait_cycle() {
    // The analysis's mean assisted hip and knee over the gait cycle (0 % = heel strike) against
    // the same angles computed from the session's own, unfiltered markers over the same
    // strides: what is left is the 6 Hz marker filter and the stride averaging (measured
    // 0.47° hip, 0.88° knee RMS; against the model's exact touchdown as 0 % it would be 1.14°
    // and 1.46°, the 10 ms by which the 20 N heel strike leads it). The round trip's bound is
    // 1° RMS.
    use gaitlab_fit::biped::{Dynamics, RunOptions, Simulator};
    let (g, _, trial, a, _dir) = analysed_model_session();
    let cycles = &a.cycles[&Side::Left]; // the assisted side
    // the model's AI times: step 0 (the assisted swing from t = 0) lands at its step time
    // minus its double stance; then once per cycle
    let dy = Dynamics::new(g.model);
    let r = Simulator::new(
        &dy,
        &g.coordination_controller(),
        RunOptions {
            steps: 2,
            ..g.run_options()
        },
    )
    .run(&g.fixed_point);
    let t_ai = r.steps[0].step_time_s - r.steps[0].double_stance_s;
    let period = g.metrics.cycle_time_s;
    // angles from raw markers (lab frame, 100 Hz): hip flexion = thigh (hip → knee) from the
    // downward vertical, knee flexion = thigh − shank (docs/conventions.md)
    let m = trial.markers.as_ref().unwrap();
    let at = |label: &str, t: f64| -> [f64; 3] {
        let i = m.index_of(label).unwrap();
        let x = t * m.time.rate_hz;
        let (k, f) = (x.floor() as usize, x - x.floor());
        let (p, q) = (m.positions_m[i][k], m.positions_m[i][k + 1]);
        [0, 1, 2].map(|c| p[c] + f * (q[c] - p[c]))
    };
    let seg = |a: [f64; 3], b: [f64; 3]| (b[0] - a[0]).atan2(a[1] - b[1]);
    let mut err = [0.0f64; 2];
    let mut n = 0;
    // cycles normalised as the analysis does, from its own heel strikes and stride times
    let starts: Vec<(f64, f64)> = a
        .strides
        .iter()
        .filter(|s| s.side == Side::Left)
        .map(|s| (s.heel_strike_s, s.stride_time_s))
        .collect();
    assert!(starts.len() >= 9);
    // those heel strikes come a few ms before the model's touchdown: the 30 Hz filter spreads
    // the landing's 553 N jump (measured: 9.6–10.0 ms at every stride)
    for &(hs, _) in &starts {
        let k = ((hs - t_ai) / period).round();
        let early = t_ai + k * period - hs;
        assert!(
            (0.008..0.011).contains(&early),
            "heel strike {early} s before AI"
        );
    }
    for &(t0, dur) in &starts {
        for (p, (hm, km)) in cycles
            .hip_flexion_deg
            .mean
            .iter()
            .zip(&cycles.knee_flexion_deg.mean)
            .enumerate()
        {
            let t = t0 + dur * p as f64 / 100.0;
            let (hip, knee, ankle) = (at("LHJC", t), at("LKNE", t), at("LANK", t));
            let thigh = seg(hip, knee);
            let shank = seg(knee, ankle);
            err[0] += (hm - thigh.to_degrees()).powi(2);
            err[1] += (km - (thigh - shank).to_degrees()).powi(2);
            n += 1;
        }
    }
    let rms = err.map(|e| (e / n as f64).sqrt());
    assert!(rms[0] < 1.0 && rms[1] < 1.0, "{rms:?}");
}
