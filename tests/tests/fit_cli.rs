//! `gaitlab fit`: the round trip (a session synthesised from a gait of a Winter-scaled model,
//! processed and fitted, gives that model and gait back), and bad input refused with a message
//! naming what is wrong, exit 1, nothing written.

use gaitlab_e2e::{gaitlab, repo_root};
use gaitlab_fit::gait::Gait;
use gaitlab_fit::subject::model_fit::{curve_rms, simulated_cycle};

fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn an_unknown_trial_is_refused_naming_the_trials_there_are() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("fit");
    let s01 = repo_root().join("sample_data/sessions/S01");
    let o = gaitlab(&[
        "fit",
        s01.to_str().unwrap(),
        "--trial",
        "Nope",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("session.toml") && e.contains("no trial named `Nope`"),
        "{e}"
    );
    assert!(e.contains("Baseline") && e.contains("--trial"), "{e}");
    assert!(!out.exists(), "nothing is written");
}

#[test]
fn an_output_inside_the_session_is_refused() {
    let d = tempfile::tempdir().unwrap();
    let session = d.path().join("S01");
    // a copy, so a failure could never write into the bundled data
    std::fs::create_dir(&session).unwrap();
    for e in std::fs::read_dir(repo_root().join("sample_data/sessions/S01")).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), session.join(e.file_name())).unwrap();
    }
    let out = session.join("fit");
    let o = gaitlab(&[
        "fit",
        session.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("inside the session folder"),
        "{}",
        stderr(&o)
    );
    assert!(!out.exists());
}

#[test]
fn a_missing_session_is_refused() {
    let d = tempfile::tempdir().unwrap();
    let o = gaitlab(&[
        "fit",
        d.path().join("nowhere").to_str().unwrap(),
        "--out",
        d.path().join("fit").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("nowhere"), "{}", stderr(&o));
}

/// Issue #3's round trip: `sample-data --from-gait` walks tests/data/fit/w70_gait.json (a stable
/// gait of Winter's model of a 70 kg, 1.75 m subject, `--example winter_gait`) on the treadmill
/// and records plates and markers; `gaitlab fit` on that session must give back the model
/// (scaling from session.toml, stiffness from the plates) and a gait whose joint curves lie
/// within 1° RMS of the generator's and whose speed, cadence and step length are within 2 %
/// (the bounds). Measured: speed −0.06 %, cadence +0.13 %, step −0.19 %, stiffness
/// +0.06 %; 41 s in release on 2 cores.
#[test]
fn the_round_trip_gives_the_model_and_its_gait_back() {
    let d = tempfile::tempdir().unwrap();
    let fixture = repo_root().join("tests/data/fit/w70_gait.json");
    let sessions = d.path().join("sessions");
    let o = gaitlab(&[
        "sample-data",
        "--from-gait",
        fixture.to_str().unwrap(),
        "--height-m",
        "1.75",
        "--id",
        "W70",
        "--out",
        sessions.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = d.path().join("fit");
    let o = gaitlab(&[
        "fit",
        sessions.join("W70").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let truth = Gait::load(&fixture).unwrap();
    let fitted = Gait::load(&out.join("gait.json")).unwrap();

    // the model: every parameter scaled back exactly but the stiffness, estimated from the
    // plates (a spring leg's force over its compression from l0: exact but for sampling)
    let (t, f) = (
        serde_json::to_value(truth.model).unwrap(),
        serde_json::to_value(fitted.model).unwrap(),
    );
    for (k, v) in t.as_object().unwrap() {
        let w = &f[k];
        match (v.as_f64(), w.as_f64()) {
            (Some(a), Some(b)) if k == "stiffness_n_m" => {
                assert!((b / a - 1.0).abs() < 5e-3, "{k}: {b} vs {a}")
            }
            (Some(a), Some(b)) => {
                assert!((b - a).abs() <= 1e-9 * a.abs().max(1.0), "{k}: {b} vs {a}")
            }
            _ => assert_eq!(v, w, "{k}"),
        }
    }
    // a stable periodic gait
    assert!(
        fitted.fixed_point_residual <= 1e-9,
        "{}",
        fitted.fixed_point_residual
    );
    assert!(fitted.spectral_radius < 1.0, "{}", fitted.spectral_radius);
    // speed, cadence, step length within 2 % of the generator's
    let (a, b) = (&truth.metrics, &fitted.metrics);
    for (name, x, y) in [
        ("speed", a.speed_m_s, b.speed_m_s),
        ("cadence", a.cadence_steps_min, b.cadence_steps_min),
        ("step length", a.step_length_m, b.step_length_m),
    ] {
        assert!((y / x - 1.0).abs() < 0.02, "{name}: {y} vs {x}");
    }
    // joint curves over the cycle within 1° RMS of the generator's
    let (ct, cf) = (
        simulated_cycle(&truth).unwrap(),
        simulated_cycle(&fitted).unwrap(),
    );
    let hip = curve_rms(&cf.hip_flexion_deg, &ct.hip_flexion_deg).unwrap();
    let knee = curve_rms(&cf.knee_flexion_deg, &ct.knee_flexion_deg).unwrap();
    assert!(hip < 1.0 && knee < 1.0, "hip {hip}°, knee {knee}°");

    // the outputs: subject_fit.json with the documented fields, the figure, the table
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("subject_fit.json")).unwrap())
            .unwrap();
    assert_eq!(doc["schema"], "gaitlab.subject_fit");
    for side in ["measured", "simulated"] {
        for key in [
            "speed_m_s",
            "cadence_steps_min",
            "step_length_m",
            "stance_pct",
            "peak_hip_deg",
            "peak_knee_deg",
        ] {
            assert!(doc["metrics"][side][key].is_f64(), "metrics.{side}.{key}");
        }
    }
    assert_eq!(doc["model_sources"]["stiffness"], "estimated");
    // the curves over the gait cycle were fitted: the cycle stage ran last and its gait is
    // the one written
    let stages = doc["optimisation"]["stages"].as_array().unwrap();
    assert_eq!(stages.last().unwrap()["kind"], "cycle", "{stages:?}");
    assert_eq!(doc["gait"]["cycle_fitted"], true);
    let png = std::fs::File::open(out.join("figures/fit_cycle.png")).unwrap();
    let info = png::Decoder::new(std::io::BufReader::new(png))
        .read_info()
        .unwrap();
    assert_eq!((info.info().width, info.info().height), (2800, 880));
    let png = std::fs::File::open(out.join("figures/poincare_eigenvalues.png")).unwrap();
    let info = png::Decoder::new(std::io::BufReader::new(png))
        .read_info()
        .unwrap();
    assert_eq!((info.info().width, info.info().height), (1280, 1400));
    let table = std::fs::read_to_string(out.join("tables/table2.csv")).unwrap();
    assert_eq!(table.lines().count(), 7, "{table}");
    assert!(table.starts_with("quantity,unit,measured,simulated,difference_pct\n"));
}
