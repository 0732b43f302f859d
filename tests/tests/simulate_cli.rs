//! `gaitlab simulate`: the reference gait (research/biped-spike.md, the prototype's G3) through
//! the binary, in each output format.

use gaitlab_e2e::gaitlab;

fn csv_rows(path: &std::path::Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    (
        header,
        lines
            .map(|l| l.split(',').map(str::to_string).collect())
            .collect(),
    )
}

#[test]
fn reference_gait_to_csv_reproduces_the_prototype_cycle() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("run.csv");
    let o = gaitlab(&["simulate", "--steps", "4", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (h, rows) = csv_rows(&out);
    // The per-sample columns the simulator issue lists, in its order.
    assert_eq!(
        &h[..7],
        [
            "t_s",
            "phase",
            "step",
            "x_hip_m",
            "y_hip_m",
            "vx_hip_m_s",
            "vy_hip_m_s"
        ]
    );
    for c in [
        "u_hip_assisted_nm",
        "u_knee_assisted_nm",
        "u_hip_unassisted_nm",
        "grf_unassisted_y_bw",
        "energy_total_j",
    ] {
        assert!(h.iter().any(|x| x == c), "column {c}");
    }
    let t: Vec<f64> = rows.iter().map(|r| r[0].parse().unwrap()).collect();
    assert!(t.windows(2).all(|w| w[1] > w[0]));
    assert!(
        rows.iter()
            .all(|r| ["AS", "DS1", "US", "DS2"].contains(&r[1].as_str()))
    );
    let (sh, steps) = csv_rows(&d.path().join("run_steps.csv"));
    assert_eq!(steps.len(), 4);
    let col = |n: &str| sh.iter().position(|x| x == n).unwrap();
    let step_time = |k: usize| steps[k][col("step_time_s")].parse::<f64>().unwrap();
    // The prototype's G3: a 0.992 s cycle, steps 0.468 / 0.453 m (research/biped-spike.md).
    assert!((step_time(0) + step_time(1) - 0.992).abs() < 0.002);
    let len = |k: usize| steps[k][col("step_length_m")].parse::<f64>().unwrap();
    assert!(
        (len(0) - 0.468).abs() < 0.002 && (len(1) - 0.453).abs() < 0.002,
        "{} {}",
        len(0),
        len(1)
    );
}

#[test]
fn mcap_output_has_a_foxglove_scene_per_sample() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("run.mcap");
    let o = gaitlab(&[
        "simulate",
        "--steps",
        "2",
        "--sample-period-s",
        "0.01",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let i = gaitlab(&["inspect", out.to_str().unwrap(), "--json"]);
    let j: serde_json::Value = serde_json::from_slice(&i.stdout).unwrap();
    let ch = j["mcap_channels"].as_array().unwrap();
    let count = |t: &str| {
        ch.iter()
            .find(|c| c["topic"] == t)
            .map(|c| c["message_count"].as_u64().unwrap())
            .unwrap()
    };
    assert_eq!(
        ch.iter().find(|c| c["topic"] == "/biped/scene").unwrap()["schema_name"],
        "foxglove.SceneUpdate"
    );
    assert_eq!(count("/biped/scene"), count("/biped/state"));
    assert!(count("/biped/scene") >= 99, "0.992 s at 10 ms");
    assert_eq!(count("/biped/steps"), 2);
}

#[test]
fn parquet_and_bad_arguments() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("run.parquet");
    assert!(
        gaitlab(&["simulate", "--steps", "2", "--out", out.to_str().unwrap()])
            .status
            .success()
    );
    let bytes = std::fs::read(&out).unwrap();
    assert_eq!(&bytes[..4], b"PAR1");
    assert!(d.path().join("run_steps.parquet").is_file());
    let o = gaitlab(&[
        "simulate",
        "--out",
        d.path().join("x.txt").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let o = gaitlab(&[
        "simulate",
        "--gait",
        "/nonexistent/gait.json",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("/nonexistent/gait.json"));
}

#[test]
fn every_sample_and_step_column_is_documented() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let doc = std::fs::read_to_string(root.join("docs/outputs.md")).unwrap();
    let start = doc
        .find("## `gaitlab simulate")
        .expect("a simulate section");
    let end = doc[start + 3..]
        .find("\n## ")
        .map_or(doc.len(), |e| start + 3 + e);
    let section = &doc[start..end];
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("run.csv");
    let o = gaitlab(&["simulate", "--steps", "2", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (samples, _) = csv_rows(&out);
    let (steps, _) = csv_rows(&d.path().join("run_steps.csv"));
    for c in samples.iter().chain(&steps) {
        assert!(
            section.contains(&format!("`{c}`")),
            "column {c} is not in docs/outputs.md's simulate section"
        );
    }
}

/// A gait.json carries the model its patterns and fixed point belong to; `simulate --gait`
/// must run that model (it ran Table 1's, silently, until 2026-12-13). The fixture's model is
/// Table 1's masses with a compliant touchdown (tests/data/simulate/README.md).
#[test]
fn a_gait_runs_under_its_own_model() {
    let gait = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/data/simulate/compliant_gait.json"
    );
    let g: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(gait).unwrap()).unwrap();
    assert_eq!(g["model"]["touchdown"], "compliant");
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("run.csv");
    let args = |extra: &[&str]| {
        let mut a = vec![
            "simulate",
            "--gait",
            gait,
            "--steps",
            "4",
            "--contact-checks",
            "off",
            "--tolerance",
            "1e-12",
            "--out",
            out.to_str().unwrap(),
        ];
        a.extend_from_slice(extra);
        gaitlab(&a)
    };
    let o = args(&[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // From the fixed point the run repeats the gait: two cycles at its speed (the fixed point's
    // residual is 7e-15; the gait is unstable, ρ 1.23, so 4 steps grow it by at most 1.23²).
    let (sh, steps) = csv_rows(&d.path().join("run_steps.csv"));
    let col = |n: &str| sh.iter().position(|x| x == n).unwrap();
    let sum = |r: &[Vec<String>], n: &str| {
        r.iter()
            .map(|s| s[col(n)].parse::<f64>().unwrap())
            .sum::<f64>()
    };
    let v = g["speed_m_s"].as_f64().unwrap();
    assert_eq!(steps.len(), 4);
    for cycle in steps.chunks(2) {
        let speed = sum(cycle, "step_length_m") / sum(cycle, "step_time_s");
        assert!((speed - v).abs() < 1e-6, "cycle speed {speed} vs {v}");
    }
    // Under Table 1's rigid impact the same start cannot walk: the landed leg starts at rest
    // and the trailing spring lifts it (docs/RESULTS.md).
    let table1 = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../fit/models/thesis_table1.toml"
    );
    let o = args(&["--model", table1]);
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}
