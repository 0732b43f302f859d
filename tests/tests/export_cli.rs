//! `gaitlab export`: a gait.json (the reference gait G3, solved here through the library) to
//! controller.json + CSV + MCAP through the binary; controller.json against its JSON Schema
//! (docs/controller.schema.json), loaded back and simulated to the gait's fixed point.

use gaitlab_e2e::{gaitlab, repo_root};
use gaitlab_fit::biped::{Dynamics, Simulator};
use gaitlab_fit::gait::Gait;

fn reference_gait() -> Gait {
    gaitlab_fit::gait::reference_gait().expect("the reference gait solves")
}

fn schema() -> jsonschema::Validator {
    let text = std::fs::read_to_string(repo_root().join("docs/controller.schema.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    jsonschema::validator_for(&v).expect("the schema is a valid 2020-12 schema")
}

#[test]
fn export_writes_a_schema_valid_controller_that_reproduces_the_gait() {
    let d = tempfile::tempdir().unwrap();
    let fit = d.path().join("fit");
    std::fs::create_dir(&fit).unwrap();
    let g = reference_gait();
    std::fs::write(fit.join("gait.json"), g.to_json()).unwrap();
    let out = d.path().join("export");
    let o = gaitlab(&[
        "export",
        fit.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    // every output whole, no temporary file left
    assert_eq!(
        names,
        [
            "controller.json",
            "nominal.mcap",
            "nominal_assisted.csv",
            "nominal_unassisted.csv"
        ]
    );

    let text = std::fs::read_to_string(out.join("controller.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let validator = schema();
    let errors: Vec<String> = validator.iter_errors(&v).map(|e| e.to_string()).collect();
    assert!(errors.is_empty(), "{errors:#?}");
    // the schema is not vacuous: a wrong version, a missing strategy, a wrong joint order and
    // an extra field are each rejected
    for bad in [
        serde_json::json!({"format_version": 1}),
        serde_json::json!({"setpoint": null}),
        serde_json::json!({"joints": [v["joints"][1], v["joints"][0], v["joints"][2]]}),
        serde_json::json!({"colour": "red"}),
    ] {
        let mut w = v.clone();
        for (k, x) in bad.as_object().unwrap() {
            w[k] = x.clone();
        }
        assert!(!validator.is_valid(&w), "accepted {bad}");
    }

    // loaded back, the coordination controller is the gait's and walks its fixed point
    let l = gaitlab_fit::export::load(&out.join("controller.json")).unwrap();
    assert_eq!(l.coordination, g.coordination);
    let dy = Dynamics::new(l.model);
    let ctrl = l.coordination_controller();
    let p = Simulator::new(&dy, &ctrl, l.run_options)
        .return_map(&l.start_section)
        .unwrap();
    for (i, (a, b)) in p.iter().zip(g.fixed_point).enumerate() {
        assert!((a - b).abs() < 1e-9, "{i}: {a} vs {b}");
    }

    // the CSV tables hold the file's nominal trajectory, exactly
    let csv = std::fs::read_to_string(out.join("nominal_unassisted.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().collect();
    assert_eq!(
        rows[0],
        "index,t_s,q_unassisted_hip_rad,v_unassisted_hip_rad_s,a_unassisted_hip_rad_s2"
    );
    assert_eq!(
        rows.len() - 1,
        v["setpoint"]["unassisted"]["samples"].as_u64().unwrap() as usize
    );
    let q0: f64 = rows[1].split(',').nth(2).unwrap().parse().unwrap();
    assert_eq!(
        q0,
        v["setpoint"]["unassisted"]["position_rad"][0][0]
            .as_f64()
            .unwrap()
    );

    // the MCAP replays one cycle of joint messages at 1 kHz
    let channels = gaitlab_ingest::mcap_io::list_channels(&out.join("nominal.mcap")).unwrap();
    assert_eq!(channels.len(), 1);
    assert_eq!(channels[0].topic, "/nominal/joints");
    assert_eq!(
        channels[0].schema_name.as_deref(),
        Some("gaitlab.NominalJoints")
    );
    assert_eq!(channels[0].schema_encoding.as_deref(), Some("jsonschema"));
    let n = channels[0].message_count as f64;
    assert!((n / 1000.0 - g.metrics.cycle_time_s).abs() < 0.002, "{n}");

    // a gait.json path works as well; the same gait gives the same controller.json
    let out2 = d.path().join("export2");
    let gait = fit.join("gait.json");
    let o = gaitlab(&[
        "export",
        gait.to_str().unwrap(),
        "--out",
        out2.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v2: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out2.join("controller.json")).unwrap())
            .unwrap();
    assert_eq!(v2["coordination"], v["coordination"]);
    assert_eq!(v2["setpoint"], v["setpoint"]);
}

#[test]
fn export_errors_name_the_path_and_what_to_run_first() {
    let d = tempfile::tempdir().unwrap();
    let empty = d.path().join("fit");
    std::fs::create_dir(&empty).unwrap();
    let out = d.path().join("out");
    let o = gaitlab(&[
        "export",
        empty.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains(&empty.join("gait.json").display().to_string()) && e.contains("gaitlab fit"),
        "{e}"
    );
    assert!(!out.exists(), "nothing written on error");

    std::fs::write(
        empty.join("gait.json"),
        "{\"format_version\": 1,\n \"model\": 3}",
    )
    .unwrap();
    let o = gaitlab(&[
        "export",
        empty.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("gait.json") && e.contains("line 2"), "{e}");
    assert!(!out.exists());

    // the input folder is never an output folder
    std::fs::write(empty.join("gait.json"), reference_gait().to_json()).unwrap();
    let o = gaitlab(&[
        "export",
        empty.to_str().unwrap(),
        "--out",
        empty.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("input folder"));
    assert!(!empty.join("controller.json").exists());
}
