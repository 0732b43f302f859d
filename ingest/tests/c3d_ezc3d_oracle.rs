//! gaitlab's C3D writer checked by an independent reader, ezc3d 1.7 (Python).
//!
//! `tests/data/c3d/gaitlab/written.c3d` is what [`gaitlab_ingest::c3d::write`] makes of the
//! trial below; `ezc3d_reading.json` is what ezc3d read from that file (points, analog values,
//! events and its force-platform module's force, CoP and free moment), produced by
//! `tests/data/c3d/gaitlab/ezc3d_read.py`. The test asserts that the writer still produces those
//! exact bytes (so ezc3d's reading still applies) and that gaitlab's reader and force-plate
//! maths agree with ezc3d on them. To regenerate after a deliberate writer change, run the
//! test with `GAITLAB_WRITE_FIXTURE=1`, then rerun the script and commit both files.

use gaitlab_ingest::c3d;
use gaitlab_ingest::forceplate::{channels_from_lab, lab_wrench};
use gaitlab_ingest::frame::AxisMap;
use gaitlab_ingest::trial::*;
use std::path::{Path, PathBuf};

fn dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/c3d/gaitlab")
}

fn z_up() -> AxisMap {
    AxisMap {
        x: "+X".parse().unwrap(),
        y: "+Z".parse().unwrap(),
        z: "-Y".parse().unwrap(),
    }
}

/// A treadmill-like trial: two 0.5 × 1.6 m belt plates (z down, sensor 40 mm below the
/// surface), 10 frames at 100 Hz from t = 1.0 s, 20 analog samples per frame, a marker gap,
/// a belt-speed channel and two events.
fn trial() -> Trial {
    let n = 10;
    let spf = 20;
    let plate = |label: &str, cz: f64| {
        let mut p = ForcePlate {
            label: label.into(),
            time: TimeBase {
                rate_hz: 2000.0,
                first_time_s: 1.0,
            },
            plate_type: PlateType::SixComponent,
            corners_m: [
                [1.6, 0.0, cz + 0.25],
                [0.0, 0.0, cz + 0.25],
                [0.0, 0.0, cz - 0.25],
                [1.6, 0.0, cz - 0.25],
            ],
            origin_m: [0.002, -0.001, 0.04],
            cop_polynomial: None,
            channels: PlateChannels::default(),
        };
        let m = n * spf;
        let grf: Vec<[f64; 3]> = (0..m)
            .map(|i| [20.0 - 0.2 * i as f64, 300.0 + 3.0 * i as f64, 8.0])
            .collect();
        let cop: Vec<[f64; 3]> = (0..m)
            .map(|i| [0.5 + 0.002 * i as f64, 0.0, cz + 0.03])
            .collect();
        let tz: Vec<f64> = (0..m).map(|i| 0.01 * i as f64 - 1.0).collect();
        p.channels = channels_from_lab(&p, &grf, &cop, &tz).unwrap();
        p
    };
    Trial {
        angles: Vec::new(),
        plates: vec![plate("left", -0.26), plate("right", 0.26)],
        wrenches: Vec::new(),
        markers: Some(MarkerSet {
            time: TimeBase {
                rate_hz: 100.0,
                first_time_s: 1.0,
            },
            labels: vec!["LHEE".into(), "RHEE".into()],
            positions_m: vec![
                (0..n)
                    .map(|f| [0.3 + 0.01 * f as f64, 0.05, -0.1])
                    .collect(),
                (0..n)
                    .map(|f| {
                        if f == 4 {
                            [f64::NAN; 3]
                        } else {
                            [0.6 - 0.01 * f as f64, 0.06, 0.1]
                        }
                    })
                    .collect(),
            ],
        }),
        analogs: vec![AnalogChannel {
            label: "belt_speed".into(),
            unit: "m/s".into(),
            time: TimeBase {
                rate_hz: 2000.0,
                first_time_s: 1.0,
            },
            values: (0..n * spf).map(|i| 1.25 + 0.0001 * i as f64).collect(),
        }],
        events: vec![
            FileEvent {
                label: "Foot Strike".into(),
                side: Some(Side::Left),
                time_s: 1.03,
            },
            FileEvent {
                label: "Foot Off".into(),
                side: Some(Side::Right),
                time_s: 1.07,
            },
        ],
    }
}

fn get<'a>(v: &'a serde_json::Value, path: &[&str]) -> &'a serde_json::Value {
    path.iter().fold(v, |v, k| &v[*k])
}

fn nums(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap_or(f64::NAN))
        .collect()
}

#[test]
fn c3d_writer_output_is_read_alike_by_ezc3d() {
    let mut bytes = Vec::new();
    c3d::write(&trial(), &z_up(), &mut bytes).unwrap();
    let path = dir().join("written.c3d");
    if std::env::var_os("GAITLAB_WRITE_FIXTURE").is_some() {
        std::fs::write(&path, &bytes).unwrap();
    }
    let fixture = std::fs::read(&path).unwrap();
    assert!(
        fixture == bytes,
        "the writer's bytes changed; re-validate with ezc3d (see the module docs)"
    );

    let ez: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir().join("ezc3d_reading.json")).unwrap())
            .unwrap();
    let t = c3d::read(&path, &z_up()).unwrap();
    let axes = z_up();

    // Header and parameters as ezc3d sees them.
    assert_eq!(
        get(&ez, &["first_frame"]).as_i64(),
        Some(100),
        "ezc3d's 0-based first frame = 1.0 s × 100 Hz"
    );
    assert_eq!(get(&ez, &["point_rate"]).as_f64(), Some(100.0));
    assert_eq!(get(&ez, &["analog_rate"]).as_f64(), Some(2000.0));
    assert_eq!(get(&ez, &["point_labels"]).as_array().unwrap().len(), 2);
    let labels: Vec<&str> = get(&ez, &["analog_labels"])
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_str().unwrap())
        .collect();
    assert_eq!(labels.len(), 13);
    assert_eq!(labels[12], "belt_speed");
    let ev_labels: Vec<&str> = get(&ez, &["event_contexts"])
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_str().unwrap())
        .collect();
    assert_eq!(ev_labels, ["Left", "Right"]);
    let ev_times = nums(get(&ez, &["event_times"]));
    for (e, want) in t.events.iter().zip(&ev_times) {
        assert!((e.time_s - want).abs() < 1e-6);
    }

    // Points: ezc3d gives mm in the file frame, NaN for the gap.
    let m = t.markers.as_ref().unwrap();
    let ez_pts = get(&ez, &["points"]).as_array().unwrap();
    for (k, traj) in m.positions_m.iter().enumerate() {
        for (f, v) in traj.iter().enumerate() {
            let want = nums(&ez_pts[k][f]);
            let ours = axes.to_file(*v);
            for c in 0..3 {
                if want[c].is_nan() {
                    assert!(ours[c].is_nan(), "marker {k} frame {f}");
                } else {
                    assert!(
                        (1000.0 * ours[c] - want[c]).abs() < 1e-3,
                        "marker {k} frame {f}: {} vs {}",
                        1000.0 * ours[c],
                        want[c]
                    );
                }
            }
        }
    }
    // The extra analog channel.
    let speed = nums(get(&ez, &["belt_speed"]));
    assert_eq!(speed.len(), t.analogs[0].values.len());
    for (a, b) in speed.iter().zip(&t.analogs[0].values) {
        assert!((a - b).abs() < 1e-7);
    }
    // ezc3d's force-platform module (ground reaction on the body, file frame; CoP mm; Tz N·mm)
    // against gaitlab's lab_wrench.
    for (k, plate) in t.plates.iter().enumerate() {
        let w = lab_wrench(plate, 20.0).unwrap();
        let pf = &get(&ez, &["platforms"])[k];
        let force = pf["force"].as_array().unwrap();
        let cop = pf["cop"].as_array().unwrap();
        let tz = pf["tz"].as_array().unwrap();
        assert_eq!(force.len(), w.len());
        for i in 0..w.len() {
            let (f, c, z) = (nums(&force[i]), nums(&cop[i]), nums(&tz[i]));
            let (fo, co) = (axes.to_file(w[i].grf_n), axes.to_file(w[i].cop_m));
            for d in 0..3 {
                assert!(
                    (f[d] - fo[d]).abs() < 1e-3,
                    "plate {k} sample {i} force {d}: {} vs {}",
                    f[d],
                    fo[d]
                );
                assert!(
                    (c[d] / 1000.0 - co[d]).abs() < 1e-6,
                    "plate {k} sample {i} cop {d}: {} vs {}",
                    c[d],
                    co[d]
                );
            }
            assert!(
                (z[2] / 1000.0 - w[i].free_moment_nm).abs() < 1e-4,
                "plate {k} sample {i} tz"
            );
        }
    }
}
