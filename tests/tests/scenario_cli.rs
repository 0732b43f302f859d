//! `gaitlab scenario stabilization|speed` through the binary, on the reference gait G3
//! (tests/data/scenario/g3_gait.json) with small grids and few steps: the JSON's fields and
//! their consistency, valid PNGs, and clear errors for bad input.

use gaitlab_e2e::{gaitlab, repo_root};
use serde_json::Value;
use std::path::Path;

fn g3() -> String {
    repo_root()
        .join("tests/data/scenario/g3_gait.json")
        .display()
        .to_string()
}

fn read_json(p: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// Decodes a PNG and returns its size.
fn png_size(p: &Path) -> (u32, u32) {
    let f = std::fs::File::open(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    let mut r = png::Decoder::new(std::io::BufReader::new(f))
        .read_info()
        .unwrap();
    let mut buf = vec![0; r.output_buffer_size()];
    let info = r.next_frame(&mut buf).unwrap();
    (info.width, info.height)
}

#[test]
fn stabilization_writes_a_consistent_grid_and_maps() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("stab");
    let g = g3();
    let o = gaitlab(&[
        "scenario",
        "stabilization",
        "--gait",
        &g,
        "--out",
        out.to_str().unwrap(),
        "--steps",
        "6",
        "--hip-range",
        "-5:5:5",
        "--knee-range",
        "-3:3:3",
        "--jobs",
        "2",
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j = read_json(&out.join("stabilization.json"));
    assert_eq!(j["scenario"], "stabilization");
    assert_eq!(j["gait_path"], g.as_str());
    assert_eq!(j["gait_sha256"].as_str().unwrap().len(), 64);
    assert_eq!(j["settings"]["steps"], 6);
    assert_eq!(j["settings"]["torque_limit_nm"], 100.0);
    assert_eq!(j["hip_dev_pct"], serde_json::json!([-5.0, 0.0, 5.0]));
    assert_eq!(j["knee_dev_deg"], serde_json::json!([-3.0, 0.0, 3.0]));
    assert!(j["gait"]["provenance"]["source"].is_string());
    let points = j["points"].as_array().unwrap();
    assert_eq!(points.len(), 2 * 3 * 3);
    for (i, p) in points.iter().enumerate() {
        for f in [
            "controller",
            "hip_dev_pct",
            "knee_dev_deg",
            "survived",
            "peak_torque_nm",
            "steps_completed",
            "failure",
        ] {
            assert!(p.get(f).is_some(), "point {i} lacks {f}");
        }
        let survived = p["survived"].as_bool().unwrap();
        let steps = p["steps_completed"].as_u64().unwrap();
        if survived {
            assert_eq!(steps, 6);
            assert!(p["failure"].is_null());
            let peak = p["peak_torque_nm"].as_f64().unwrap();
            assert_eq!(p["tolerable"].as_bool().unwrap(), peak < 100.0);
        } else {
            assert!(steps < 6 && p["failure"].is_string(), "{p}");
            assert_eq!(p["tolerable"], false);
        }
        // grid order: controller, then hip, then knee
        let want = if i < 9 { "coordination" } else { "setpoint" };
        assert_eq!(p["controller"], want);
        assert_eq!(p["hip_dev_pct"], [-5.0, 0.0, 5.0][(i % 9) / 3]);
        assert_eq!(p["knee_dev_deg"], [-3.0, 0.0, 3.0][i % 3]);
    }
    // G3 walks its own nominal point under coordination, at its own peak torque (≈ 621 N m,
    // above the thesis's 100 N m limit, so not tolerable)
    let nominal = &points[4];
    assert_eq!(nominal["survived"], true);
    let own = j["gait"]["peak_torque_nm"].as_f64().unwrap();
    let peak = nominal["peak_torque_nm"].as_f64().unwrap();
    assert!((peak - own).abs() < 5e-3 * own, "{peak} vs {own}");
    let c = &j["controllers"][0];
    assert_eq!(c["controller"], "coordination");
    assert!(c["tolerable_hip_range_pct"].is_null());
    assert_eq!(c["survived_hip_range_pct"]["lo"], 0.0);
    assert_eq!(c["grid_points"], 9);
    let survived = points[..9].iter().filter(|p| p["survived"] == true).count();
    assert_eq!(c["survived_points"], survived);
    for name in ["coordination", "setpoint"] {
        let (w, h) = png_size(&out.join(format!("stabilization_{name}.png")));
        assert_eq!((w, h), (1640, 1280));
    }
    // one thread gives the same results as two
    let out1 = d.path().join("stab1");
    let o = gaitlab(&[
        "scenario",
        "stabilization",
        "--gait",
        &g,
        "--out",
        out1.to_str().unwrap(),
        "--steps",
        "6",
        "--hip-range",
        "-5:5:5",
        "--knee-range",
        "-3:3:3",
        "--jobs",
        "1",
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j1 = read_json(&out1.join("stabilization.json"));
    assert_eq!(j1["points"], j["points"]);
    assert_eq!(j1["controllers"], j["controllers"]);
}

#[test]
fn speed_reports_runs_fits_and_failures() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("speed");
    let o = gaitlab(&[
        "scenario",
        "speed",
        "--gait",
        &g3(),
        "--out",
        out.to_str().unwrap(),
        "--steps",
        "26",
        "--impulses",
        "0,0.002",
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j = read_json(&out.join("speed.json"));
    assert_eq!(j["scenario"], "speed");
    assert_eq!(j["settings"]["push_off_from_step"], 4);
    assert_eq!(j["settings"]["steady_steps"], 10);
    // the set point's metric: no flag, no τ in G3's gait.json, so ε·Kd/Kp = 0.1 × 2 / 1 s
    assert!(j["settings"]["setpoint_metric_tau_s"].is_null());
    assert_eq!(j["gait"]["setpoint_metric_tau_s"], 0.2);
    assert!(j["fit_note"].as_str().unwrap().contains("left out"));
    let runs = j["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 4);
    for r in runs {
        for f in [
            "impulse_bw_s",
            "final_speed_m_s",
            "delta_speed_m_s",
            "cadence_steps_min",
            "step_length_m",
            "assisted",
            "unassisted",
            "survived",
            "failure",
        ] {
            assert!(r.get(f).is_some(), "run lacks {f}: {r}");
        }
        if r["survived"] == true {
            let v = r["final_speed_m_s"].as_f64().unwrap();
            let dv = r["delta_speed_m_s"].as_f64().unwrap();
            let nominal = j["nominal_speed_m_s"].as_f64().unwrap();
            assert!((v - nominal - dv).abs() < 1e-12);
            assert_eq!(r["steps"].as_array().unwrap().len(), 26);
        } else {
            assert!(r["failure"].is_string() && r["final_speed_m_s"].is_null());
        }
    }
    // coordination: no push, no speed change; a push of 0.002 BW·s speeds the walk up
    assert_eq!(runs[0]["controller"], "coordination");
    assert!(runs[0]["delta_speed_m_s"].as_f64().unwrap().abs() < 1e-9);
    assert!(runs[1]["delta_speed_m_s"].as_f64().unwrap() > 1e-3);
    let f = &j["fits"][0];
    assert_eq!(f["n"], 2);
    assert!(f["slope"].as_f64().unwrap() > 0.0 && f["r2"].as_f64().is_some());
    // G3's set-point walk fails within a few steps: reported, and left out of its fit
    let sp = &j["fits"][1];
    assert_eq!(sp["controller"], "setpoint");
    let failed: Vec<f64> = runs[2..]
        .iter()
        .filter(|r| r["survived"] == false)
        .map(|r| r["impulse_bw_s"].as_f64().unwrap())
        .collect();
    assert_eq!(
        sp["excluded_impulses_bw_s"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect::<Vec<_>>(),
        failed
    );
    assert_eq!(sp["n"].as_u64().unwrap() as usize, 2 - failed.len());
    for (name, size) in [
        ("speed_steps.png", (2200, 1520)),
        ("speed_cadence_step_length.png", (2200, 920)),
        ("speed_delta.png", (1640, 1080)),
    ] {
        assert_eq!(png_size(&out.join(name)), size, "{name}");
    }
}

#[test]
fn a_bad_gait_is_a_clear_input_error() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("o");
    let missing = d.path().join("no_such_gait.json");
    let bad = d.path().join("bad_gait.json");
    std::fs::write(&bad, "{\"format_version\": 1,\n \"model\": 3}").unwrap();
    for (which, gait, expect) in [
        ("stabilization", &missing, "cannot read"),
        ("speed", &missing, "cannot read"),
        ("stabilization", &bad, "line 2"),
        ("speed", &bad, "line 2"),
    ] {
        let o = gaitlab(&[
            "scenario",
            which,
            "--gait",
            gait.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{which}: {err}");
        assert!(
            err.contains(gait.file_name().unwrap().to_str().unwrap()) && err.contains(expect),
            "{which}: {err}"
        );
        assert!(!err.contains("panicked"), "{err}");
        assert!(!out.exists(), "nothing is written for a bad gait");
    }
    // a bad range names the flag
    let o = gaitlab(&[
        "scenario",
        "stabilization",
        "--gait",
        &g3(),
        "--out",
        out.to_str().unwrap(),
        "--hip-range",
        "5:15:5",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("hip_dev_pct") && err.contains("contain 0"),
        "{err}"
    );
    // so does a negative set-point metric
    let o = gaitlab(&[
        "scenario",
        "speed",
        "--gait",
        &g3(),
        "--out",
        out.to_str().unwrap(),
        "--setpoint-metric-tau-s=-0.5",
        "--quiet",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("setpoint_metric_tau_s") && err.contains("τ ≥ 0"),
        "{err}"
    );
    assert!(!out.exists(), "nothing is written for a bad setting");
}

#[test]
fn output_inside_a_session_folder_is_refused() {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(d.path().join("session.toml"), "").unwrap();
    let out = d.path().join("scenario");
    let o = gaitlab(&[
        "scenario",
        "speed",
        "--gait",
        &g3(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("never writes into input folders"), "{err}");
    assert!(!out.exists());
}
