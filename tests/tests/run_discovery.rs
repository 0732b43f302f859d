//! `gaitlab run` on the bundled sessions and on broken ones: discovery, validation, processing.

use gaitlab_e2e::{gaitlab, sample_data};
use std::fs;

#[test]
fn run_finds_and_accepts_every_bundled_session() {
    let out_dir = tempfile::tempdir().unwrap();
    let out = out_dir.path().join("out");
    let o = gaitlab(&[
        "run",
        "--stages",
        "process,report",
        sample_data().to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "stderr: {stderr}");
    let json: serde_json::Value =
        serde_json::from_slice(&fs::read(out.join("summary.json")).unwrap()).unwrap();
    let sessions = json["sessions"].as_array().unwrap();
    // Three synthetic subjects plus the real OpenSim session.
    assert!(sessions.len() >= 4, "{json}");
    for s in sessions {
        assert_eq!(s["status"], "ok", "{s}");
        let id = s["id"].as_str().unwrap();
        for f in [
            "summary.json",
            "tables/strides.csv",
            "tables/trials.parquet",
            "tables/session.csv",
        ] {
            assert!(out.join(id).join(f).is_file(), "{id}/{f} missing");
        }
    }
    let real = sessions
        .iter()
        .find(|s| s["id"] == "opensim_subject01")
        .expect("the OpenSim session is bundled");
    assert_eq!(real["summary"]["trials"][0]["name"], "Baseline");
    for s in sessions.iter().filter(|s| s["id"] != "opensim_subject01") {
        let names: Vec<&str> = s["summary"]["trials"]
            .as_array()
            .unwrap()
            .iter()
            .map(|t| t["name"].as_str().unwrap())
            .collect();
        assert_eq!(
            names,
            ["Baseline", "PA", "20Fast", "40Fast", "60Fast"],
            "{s}"
        );
    }
}

#[test]
fn a_broken_session_is_reported_and_the_others_still_run() {
    let root = tempfile::tempdir().unwrap();
    let good = root.path().join("good");
    let bad = root.path().join("bad");
    let src = sample_data().join("sessions/opensim_subject01");
    for d in [&good, &bad] {
        fs::create_dir_all(d).unwrap();
        for f in [
            "session.toml",
            "subject01_walk1.trc",
            "subject01_walk1_grf.mot",
        ] {
            fs::copy(src.join(f), d.join(f)).unwrap();
        }
    }
    let toml = fs::read_to_string(bad.join("session.toml")).unwrap();
    fs::write(
        bad.join("session.toml"),
        toml.replace("body_mass_kg = 72.6", "body_mass_kg = -72.6"),
    )
    .unwrap();
    fs::remove_file(bad.join("subject01_walk1.trc")).unwrap();

    let out = root.path().join("results");
    let o = gaitlab(&[
        "run",
        "--stages",
        "process,report",
        root.path().to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(o.status.code(), Some(2), "some sessions failed → exit 2");
    let json: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let by_folder = |name: &str| {
        json["sessions"]
            .as_array()
            .unwrap()
            .iter()
            .find(|s| s["folder"].as_str().unwrap().ends_with(name))
            .unwrap()
            .clone()
    };
    assert_eq!(by_folder("good")["status"], "ok");
    let b = by_folder("bad");
    assert_eq!(b["status"], "failed");
    let problems: Vec<&str> = b["errors"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p.as_str().unwrap())
        .collect();
    assert!(
        problems
            .iter()
            .any(|p| p.contains("subject.body_mass_kg") && p.contains("greater than zero")),
        "{problems:?}"
    );
    assert!(
        problems
            .iter()
            .any(|p| p.contains("trials[0].files[0]") && p.contains("does not exist")),
        "{problems:?}"
    );
    assert!(String::from_utf8_lossy(&o.stderr).contains("body_mass_kg"));
}

#[test]
fn run_refuses_to_write_into_an_input_folder() {
    let s = sample_data().join("sessions/opensim_subject01");
    let inside = s.join("out");
    let o = gaitlab(&[
        "run",
        "--stages",
        "process,report",
        s.to_str().unwrap(),
        "--out",
        inside.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("never writes into input folders"));
    assert!(!inside.exists());
}

#[test]
fn run_on_a_path_without_sessions_is_a_usage_error() {
    let d = tempfile::tempdir().unwrap();
    let o = gaitlab(&[
        "run",
        "--stages",
        "process,report",
        d.path().to_str().unwrap(),
        "--out",
        d.path().join("o").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no session folder"));
}
