//! The real OpenSim treadmill session (sample_data/sessions/opensim_subject01) through the
//! whole analysis. Its values must be physiologically plausible: the bands are the healthy
//! walking references of research/biomech-anchors.md §5 (docs/validation.md lists them).

use gaitlab_analysis::pipeline::{AnalysisSettings, TrialAnalysis, analyse_trial};
use gaitlab_ingest::read::read_trial;
use gaitlab_ingest::session::{Session, load_session};
use gaitlab_ingest::trial::{Side, Trial};
use std::path::Path;

fn session() -> (Session, Trial) {
    let dir =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../sample_data/sessions/opensim_subject01");
    let s = load_session(&dir).unwrap();
    let trial = read_trial(&s, &s.config.trials[0]).unwrap();
    (s, trial)
}

fn analyse(s: &Session, trial: &Trial) -> TrialAnalysis {
    analyse_trial(
        trial,
        &s.config.trials[0],
        &s.config.subject,
        &s.config.lab,
        &AnalysisSettings::default(),
    )
    .unwrap()
}

fn within(name: &str, v: Option<f64>, lo: f64, hi: f64) {
    let v = v.unwrap_or_else(|| panic!("{name} missing"));
    assert!(v >= lo && v <= hi, "{name} = {v}, expected {lo}–{hi}");
}

#[test]
fn opensim_subject01_gives_plausible_metrics() {
    let (s, trial) = session();
    let a = analyse(&s, &trial);
    let m = &a.metrics;
    // 15 s of reactions with 13 contacts per foot: 11–12 complete strides per side, none
    // rejected (no cross-over in this trial).
    for side in Side::BOTH {
        within(
            "strides_used",
            m.strides_used.get(side).map(|n| n as f64),
            10.0,
            12.0,
        );
        assert_eq!(m.strides_rejected.get(side), Some(0));
        within("cadence", m.cadence_steps_min.get(side), 90.0, 130.0);
        within("stance", m.stance_pct.get(side), 55.0, 68.0);
        within("vertical peak 1", m.vertical_peak1_bw.get(side), 0.95, 1.35);
        within("vertical peak 2", m.vertical_peak2_bw.get(side), 0.95, 1.35);
        within("vertical valley", m.vertical_valley_bw.get(side), 0.7, 0.9);
        within(
            "propulsive peak",
            m.ap_propulsive_peak_bw.get(side),
            0.10,
            0.30,
        );
        within("braking peak", m.ap_braking_peak_bw.get(side), -0.30, -0.10);
        within(
            "propulsive impulse (N·s)",
            m.propulsive_impulse_n_s.get(side),
            10.0,
            40.0,
        );
        // θ at toe-off: the hip (here the ASIS stand-in) ahead of the toe.
        within("theta_f", m.theta_f_deg.get(side), -30.0, -5.0);
        // Step length ≈ speed × step time on a treadmill.
        within("step length", m.step_length_m.get(side), 0.55, 0.80);
    }
    // θ over stance runs from positive (hip behind the heel) to negative (hip ahead of the toe),
    // decreasing through the stance (thesis §3.4: a monotonic progression variable).
    for side in Side::BOTH {
        let th = &a.cycles[&side].theta_stance_deg.mean;
        assert!(
            th[0] > 5.0 && th[100] < -5.0,
            "{side}: θ {} → {}",
            th[0],
            th[100]
        );
        let rising = th.windows(2).filter(|w| w[1] > w[0] + 0.05).count();
        assert!(
            rising <= 5,
            "{side}: θ not decreasing through stance ({rising} rises)"
        );
    }
    // Belt 1.125 m/s plus the pelvis's slow backward drift (about −8 mm/s per PROVENANCE.md).
    within("speed", m.speed_m_s, 1.10, 1.125);
    // The only warning: the markers cover the first 2.5 s of the 15 s of reactions.
    assert_eq!(a.warnings.len(), 1, "{:?}", a.warnings);
    assert!(
        a.warnings[0].contains("markers cover 0.00–2.50 s"),
        "{:?}",
        a.warnings
    );
}

#[test]
fn marker_events_agree_with_the_force_events() {
    use gaitlab_analysis::events::{EventSettings, detect_contacts, kinematic_contacts};
    use gaitlab_analysis::kinematics::Landmarks;
    let (s, trial) = session();
    let markers = trial.markers.as_ref().unwrap();
    let es = EventSettings::default();
    let mut compared = 0;
    for (i, ws) in trial.wrenches.iter().enumerate() {
        let side = s
            .config
            .lab
            .plates
            .iter()
            .find(|p| p.number as usize == i + 1)
            .unwrap()
            .side;
        let fy: Vec<f64> = ws.grf_n.iter().map(|g| g[1]).collect();
        let force = detect_contacts(&fy, &ws.time, i, side, &es);
        let l = Landmarks::from_markers(markers, &s.config.lab.markers[&side]).unwrap();
        let kin = kinematic_contacts(&l.heel, &l.toe, &l.pelvis, &l.time, side, &es);
        assert!(
            !kin.is_empty(),
            "{side}: no kinematic contact in the 2.5 s of markers"
        );
        for k in &kin {
            let f = force
                .iter()
                .min_by(|a, b| {
                    (a.start_s - k.start_s)
                        .abs()
                        .total_cmp(&(b.start_s - k.start_s).abs())
                })
                .unwrap();
            // Zeni et al. report heel strikes within ~1–2 frames of the force events at 60–120 Hz;
            // allow 3 frames at 60 Hz (50 ms) for strike and toe-off.
            assert!(
                (f.start_s - k.start_s).abs() < 0.05,
                "{side}: strike {} vs force {}",
                k.start_s,
                f.start_s
            );
            assert!(
                (f.end_s - k.end_s).abs() < 0.05,
                "{side}: toe-off {} vs force {}",
                k.end_s,
                f.end_s
            );
            compared += 1;
        }
    }
    assert!(compared >= 2);
}

#[test]
fn without_plates_the_pipeline_falls_back_to_marker_events() {
    let (s, trial) = session();
    let mut no_plates = trial.clone();
    no_plates.wrenches.clear();
    let kin = analyse(&s, &no_plates);
    assert!(
        kin.warnings.iter().any(|w| w.contains("Zeni")),
        "{:?}",
        kin.warnings
    );
    assert!(
        kin.metrics.propulsive_impulse_n_s.left.is_none()
            && kin.metrics.vertical_peak1_bw.right.is_none()
    );
}

#[test]
fn mapped_angle_channels_replace_the_marker_angles() {
    use gaitlab_ingest::session::AngleMapping;
    use gaitlab_ingest::trial::AngleChannel;
    let (mut s, mut trial) = session();
    // A hip channel the "file" carries: 10° + 30° sin(2π t), on the marker clock (60 Hz).
    let m = trial.markers.as_ref().unwrap();
    let values_deg = (0..m.frames())
        .map(|i| {
            [
                10.0 + 30.0 * (2.0 * std::f64::consts::PI * m.time.time_s(i)).sin(),
                0.0,
                0.0,
            ]
        })
        .collect();
    trial.angles.push(AngleChannel {
        label: "RHipAngles".into(),
        time: m.time,
        values_deg,
    });
    let map = AngleMapping {
        hip: Some("RHipAngles".into()),
        knee: Some("RKneeMissing".into()),
        ankle: None,
    };
    s.config.lab.angles = Some([(Side::Right, map)].into_iter().collect());
    let a = analyse(&s, &trial);
    // Each stride (1.23 s) spans a whole 1 s period: its peak is the sine's 40°, less the
    // 60 Hz sampling (≤ 30·(1 − cos(π/60)) = 0.04°) and the 6 Hz filter's gain at 1 Hz (≈ 1 − 1e-6).
    let hip = a.metrics.peak_hip_flexion_deg.right.unwrap();
    assert!((hip - 40.0).abs() < 0.1, "{hip}");
    assert!(
        a.warnings
            .iter()
            .any(|w| w.contains("RKneeMissing") && w.contains("marker-derived")),
        "{:?}",
        a.warnings
    );
    // The left side keeps its marker angles.
    let without = analyse(&session().0, &session().1);
    assert_eq!(
        a.metrics.peak_hip_flexion_deg.left,
        without.metrics.peak_hip_flexion_deg.left
    );
}
