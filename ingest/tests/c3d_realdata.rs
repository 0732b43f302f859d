//! The C3D reader on real files from other labs (copied into tests/data/c3d with their licences,
//! see tests/data/c3d/PROVENANCE.md), checked against independent outputs: OpenSim's expected
//! force-plate results for walking2/walking5, the header facts and force-platform output of
//! ezc3d 1.7.2 (PROVENANCE.md and values printed by its Python module), and Motion Analysis's
//! own calibration file for BTK's Gait.c3d.

use gaitlab_ingest::c3d;
use gaitlab_ingest::forceplate::{PlateFrame, lab_wrench};
use gaitlab_ingest::frame::AxisMap;
use gaitlab_ingest::trial::{PlateType, Side, Trial};
use std::path::{Path, PathBuf};

fn data(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/c3d")
        .join(rel)
}

/// The usual C3D lab (Z up): gaitlab x = file +X, y (up) = file +Z, z = file −Y.
fn z_up() -> AxisMap {
    AxisMap {
        x: "+X".parse().unwrap(),
        y: "+Z".parse().unwrap(),
        z: "-Y".parse().unwrap(),
    }
}

/// An OpenSim .sto table: column names and rows.
fn sto(rel: &str) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(data(rel)).unwrap();
    let mut lines = text.lines().skip_while(|l| l.trim() != "endheader").skip(1);
    let names = lines
        .next()
        .unwrap()
        .split_whitespace()
        .map(String::from)
        .collect();
    let rows = lines
        .filter(|l| !l.trim().is_empty())
        .map(|l| l.split_whitespace().map(|v| v.parse().unwrap()).collect())
        .collect();
    (names, rows)
}

fn col(names: &[String], name: &str) -> usize {
    names
        .iter()
        .position(|n| n == name)
        .unwrap_or_else(|| panic!("no column {name}"))
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// Compares one trial's plates with OpenSim's two reference tables, row by row (row time t is
/// analog sample round(t × 2000), per PROVENANCE.md).
fn check_against_opensim(trial: &Trial, plain: &str, cop: &str) -> usize {
    let axes = z_up();
    let (pn, prow) = sto(plain);
    let (cn, crow) = sto(cop);
    assert_eq!(prow.len(), crow.len());
    let mut loaded_rows = 0;
    for (k, plate) in trial.plates.iter().enumerate() {
        let n = k + 1;
        let w = lab_wrench(plate, 20.0).unwrap();
        let frame = PlateFrame::of(plate).unwrap();
        for (pr, cr) in prow.iter().zip(&crow) {
            let i = (pr[0] * 2000.0).round() as usize;
            let get = |names: &[String], row: &[f64], base: &str| {
                [1, 2, 3].map(|c| row[col(names, &format!("{base}{n}_{c}"))])
            };
            // Force: OpenSim reports the ground reaction on the body in the file frame.
            let f_sto = get(&pn, pr, "f");
            let f_ours = axes.to_file(w[i].grf_n);
            for c in 0..3 {
                assert!(
                    (f_sto[c] - f_ours[c]).abs() < 1e-3,
                    "plate {n} t {} f{c}: {} vs {}",
                    pr[0],
                    f_sto[c],
                    f_ours[c]
                );
            }
            // Plain file: p is the surface centre (mm) and m the moment about it (N·mm) of the
            // reaction, file frame. Ours: the action's moment about the centre is
            // m + origin × f in plate axes; the reaction's is minus that.
            let p_sto = get(&pn, pr, "p");
            let centre = axes.to_file(frame.centre_m);
            let ch = &plate.channels;
            let f = [ch.fx_n[i], ch.fy_n[i], ch.fz_n[i]];
            let m = [ch.mx_nm[i], ch.my_nm[i], ch.mz_nm[i]];
            let oxf = cross(plate.origin_m, f);
            let m_centre =
                axes.to_file(frame.to_lab([m[0] + oxf[0], m[1] + oxf[1], m[2] + oxf[2]]));
            let m_sto = get(&pn, pr, "m");
            for c in 0..3 {
                assert!(
                    (p_sto[c] - 1000.0 * centre[c]).abs() < 1e-3,
                    "plate {n} centre {c}"
                );
                assert!(
                    (m_sto[c] + 1000.0 * m_centre[c]).abs() < 1e-2,
                    "plate {n} t {} m{c}: {} vs {}",
                    pr[0],
                    m_sto[c],
                    -1000.0 * m_centre[c]
                );
            }
            // CoP file: where loaded, p is the CoP (mm) and m_3 the free moment (N·mm).
            if f_sto[2] > 20.0 {
                loaded_rows += 1;
                let cop_sto = get(&cn, cr, "p");
                let cop_ours = axes.to_file(w[i].cop_m);
                for c in 0..3 {
                    assert!(
                        (cop_sto[c] / 1000.0 - cop_ours[c]).abs() < 1e-4,
                        "plate {n} t {} cop{c}",
                        pr[0]
                    );
                }
                let tz_sto = get(&cn, cr, "m")[2];
                assert!(
                    (tz_sto / 1000.0 - w[i].free_moment_nm).abs() < 1e-5,
                    "plate {n} t {} free moment {} vs {}",
                    pr[0],
                    tz_sto / 1000.0,
                    w[i].free_moment_nm
                );
            } else {
                assert!(w[i].cop_m[0].is_nan());
            }
        }
    }
    loaded_rows
}

#[test]
fn c3d_walking2_matches_opensim_forces_cop_and_moments() {
    let t = c3d::read(&data("opensim-core/walking2.c3d"), &z_up()).unwrap();
    let loaded = check_against_opensim(
        &t,
        "opensim-core/std_walking2_grfs.sto",
        "opensim-core/std_cop_walking2_grfs.sto",
    );
    // Each foot contacts one plate once (PROVENANCE.md): several loaded rows on each.
    assert!(loaded >= 10, "{loaded}");
}

#[test]
fn c3d_walking5_matches_opensim_forces_cop_and_moments() {
    let t = c3d::read(&data("opensim-core/walking5.c3d"), &z_up()).unwrap();
    let loaded = check_against_opensim(
        &t,
        "opensim-core/std_walking5_grfs.sto",
        "opensim-core/std_cop_walking5_grfs.sto",
    );
    assert!(loaded >= 10, "{loaded}");
}

#[test]
fn c3d_walking2_header_facts() {
    // Facts from PROVENANCE.md (ezc3d 1.7.2).
    let path = data("opensim-core/walking2.c3d");
    let info = c3d::info(&path).unwrap();
    assert_eq!(info.processor, "Intel");
    assert!(info.float_data);
    assert_eq!(
        (
            info.point_rate_hz,
            info.analog_rate_hz,
            info.analog_samples_per_frame
        ),
        (250.0, 2000.0, 8)
    );
    assert_eq!(
        (info.first_frame, info.frames, info.first_time_s),
        (1, 1249, 0.0)
    );
    assert_eq!(info.point_labels.len(), 44);
    assert_eq!(
        (
            info.point_labels[0].as_str(),
            info.point_labels[43].as_str()
        ),
        ("RTH1", "RKJC")
    );
    assert_eq!(info.analog_labels[..3], ["Fx1", "Fy1", "Fz1"]);
    assert_eq!(info.plate_types, vec![2, 2]);
    assert_eq!(info.manufacturer, "Vicon Vicon Nexus 1.8.2.49787h");
    assert_eq!(info.events, 0);
    let text = info.to_string();
    assert!(
        text.contains("44 at 250 Hz, 1249 frames from frame 1"),
        "{text}"
    );

    let t = c3d::read(&path, &z_up()).unwrap();
    let m = t.markers.as_ref().unwrap();
    assert_eq!(m.frames(), 1249);
    assert_eq!(m.time.rate_hz, 250.0);
    assert_eq!(t.plates.len(), 2);
    assert!(t.analogs.is_empty(), "all 12 channels belong to the plates");
    let p1 = &t.plates[0];
    assert_eq!(p1.plate_type, PlateType::SixComponent);
    assert_eq!(p1.channels.len(), 9992);
    assert_eq!(p1.time.rate_hz, 2000.0);
    // ORIGIN (0, 0, 37.84) mm has z > 0, so it is negated (ezc3d); origin_m is its opposite.
    assert!((p1.origin_m[2] - 0.03784).abs() < 1e-8 && p1.origin_m[0] == 0.0);
    assert!(
        (t.plates[1].origin_m[2] - 0.05715).abs() < 1e-8,
        "f32 57.15 mm"
    );
    // Corner 1 (664.6, 379.32, 0) mm in the file is (0.6646, 0, −0.37932) m in the lab.
    let c = p1.corners_m[0];
    assert!((c[0] - 0.6646).abs() < 1e-7 && c[1] == 0.0 && (c[2] + 0.37932).abs() < 1e-7);
}

#[test]
fn c3d_gait_dec_integer_type4_calibration() {
    // BTK's Gait.c3d: Motion Analysis, DEC processor, integer data, two TYPE-4 plates.
    let path = data("BTKCore/Gait.c3d");
    let info = c3d::info(&path).unwrap();
    assert_eq!((info.processor, info.float_data), ("DEC", false));
    assert_eq!(
        (info.point_rate_hz, info.analog_rate_hz, info.frames),
        (100.0, 1000.0, 487)
    );
    assert_eq!(info.analog_labels.len(), 28);
    // 33 four-character labels, some repeated: RKNE at 12 and 23 (1-based); kept as written.
    assert_eq!(info.point_labels.len(), 33);
    assert_eq!(info.point_labels[11], "RKNE");
    assert_eq!(info.point_labels[22], "RKNE");
    assert_eq!(info.point_labels.iter().filter(|l| *l == "RFOO").count(), 2);

    let t = c3d::read(&path, &z_up()).unwrap();
    assert_eq!(t.markers.as_ref().unwrap().labels.len(), 33);
    assert_eq!(t.plates.len(), 2);
    assert!(
        t.plates
            .iter()
            .all(|p| p.plate_type == PlateType::Calibrated6)
    );
    assert_eq!(t.analogs.len(), 16);
    assert_eq!(
        (t.analogs[0].label.as_str(), t.analogs[0].unit.as_str()),
        ("LREC", "V")
    );
    assert_eq!(t.analogs[0].values.len(), 4870);

    // Forcepla.cal (Motion Analysis's own calibration file for the same plates) gives the true
    // origin relative to the plate centre in cm: (0.094, 0.0917, 5.9428) and
    // (0.1944, 0.1885, 5.2979). That is gaitlab's origin_m (sensor relative to centre).
    for (p, want) in t
        .plates
        .iter()
        .zip([[0.094, 0.0917, 5.9428], [0.1944, 0.1885, 5.2979]])
    {
        for k in 0..3 {
            assert!(
                (p.origin_m[k] - want[k] / 100.0).abs() < 1e-8,
                "{:?} vs {want:?}",
                p.origin_m
            );
        }
    }
    // Its 6 × 6 matrices, printed row by row (output i from channel j), are the file's
    // CAL_MATRIX read column-major as ezc3d does, with the moment rows in N·mm (× 1000).
    let cal = std::fs::read_to_string(data("BTKCore/Forcepla.cal")).unwrap();
    let nums: Vec<Vec<f64>> = cal
        .lines()
        .map(|l| l.split_whitespace().map(|v| v.parse().unwrap()).collect())
        .collect();
    let bytes = std::fs::read(&path).unwrap();
    let layout = c3d::reader::layout(&bytes, "Gait.c3d").unwrap();
    let cm = layout.params.get("FORCE_PLATFORM", "CAL_MATRIX").unwrap();
    assert_eq!(cm.dims, vec![6, 6, 2]);
    let vals = cm.floats(layout.params.processor);
    for plate in 0..2 {
        let rows = &nums[13 * plate + 2..13 * plate + 8];
        for i in 0..6 {
            for j in 0..6 {
                let want = rows[i][j] * if i >= 3 { 1000.0 } else { 1.0 };
                let got = vals[36 * plate + 6 * j + i];
                assert!(
                    (got - want).abs() < 1e-4 * want.abs().max(1.0),
                    "plate {plate} ({i},{j}): {got} vs {want}"
                );
            }
        }
    }
    // The subject walks over both plates: each carries at least one body weight at some point
    // (vertical reaction up), and plate 1 is unloaded during ZERO = frames 1..10.
    for p in &t.plates {
        let w = lab_wrench(p, 20.0).unwrap();
        let peak = w.iter().map(|x| x.grf_n[1]).fold(f64::MIN, f64::max);
        assert!(peak > 500.0 && peak < 1500.0, "{} peak {peak}", p.label);
    }
    let w = lab_wrench(&t.plates[0], 20.0).unwrap();
    assert!(w[..100].iter().all(|x| x.grf_n[1].abs() < 20.0));
    // ezc3d 1.7.2's force-platform module on this file at each plate's peak vertical force
    // (sample, force N, CoP mm, Tz N·mm; file frame): TYPE 4 through CAL_MATRIX, DEC integers.
    let ezc3d = [
        (
            3007,
            [-101.74658952, 57.51107661, 798.65669822],
            [-48.28984205, -91.90216652, 0.0],
            -2141.72374488,
        ),
        (
            2529,
            [-128.18936194, -57.71284594, 855.40181368],
            [675.4430385, 68.57477741, 0.0],
            3256.38242729,
        ),
    ];
    for (p, (i, f, c, tz)) in t.plates.iter().zip(ezc3d) {
        let w = lab_wrench(p, 20.0).unwrap()[i];
        let (fo, co) = (z_up().to_file(w.grf_n), z_up().to_file(w.cop_m));
        for k in 0..3 {
            assert!(
                (fo[k] - f[k]).abs() < 1e-6,
                "{} force {k}: {} vs {}",
                p.label,
                fo[k],
                f[k]
            );
            assert!((1000.0 * co[k] - c[k]).abs() < 1e-6, "{} cop {k}", p.label);
        }
        assert!(
            (1000.0 * w.free_moment_nm - tz).abs() < 1e-5,
            "{} tz",
            p.label
        );
    }
}

#[test]
fn c3d_running_qualisys_type3_kistler() {
    // pyorerun's Running_0002.c3d (QTM 2.12): facts from PROVENANCE.md.
    let path = data("pyorerun/Running_0002.c3d");
    let info = c3d::info(&path).unwrap();
    assert_eq!(
        (
            info.first_frame,
            info.frames,
            info.point_rate_hz,
            info.analog_rate_hz
        ),
        (443, 80, 200.0, 2000.0)
    );
    assert!((info.first_time_s - 2.21).abs() < 1e-12);
    assert_eq!(info.point_labels.len(), 64);
    assert_eq!(info.analog_labels.len(), 60);
    assert_eq!(info.plate_types, vec![3, 3]);

    let t = c3d::read(&path, &z_up()).unwrap();
    let m = t.markers.as_ref().unwrap();
    assert!((m.time.first_time_s - 2.21).abs() < 1e-12);
    assert_eq!(t.plates.len(), 2);
    assert_eq!(t.analogs.len(), 60 - 16);
    let p1 = &t.plates[0];
    assert_eq!(p1.plate_type, PlateType::Kistler8);
    assert!((p1.time.first_time_s - 2.21).abs() < 1e-12);
    assert_eq!(p1.channels.len(), 800);
    // ORIGIN (210, 350, −52) mm: the sensor plane lies 52 mm below the surface.
    assert!((p1.origin_m[2] - 0.052).abs() < 1e-12 && p1.origin_m[0] == 0.0);
    // One foot contact on plate 1 (running: well above body weight), none on plate 2.
    let w1 = lab_wrench(p1, 20.0).unwrap();
    let peak = w1.iter().map(|x| x.grf_n[1]).fold(f64::MIN, f64::max);
    assert!(peak > 1000.0, "peak {peak}");
    // ezc3d 1.7.2 at the peak (sample 303): force (40.25052273, −39.46580745, 1393.02347802) N
    // in the file frame. Its magnitude is independent of the plate axes, which differ slightly
    // here: the surveyed corners are not a perfect rectangle and ezc3d takes ŷ from c1 − c4,
    // gaitlab's forceplate from c2 − c3 (about 1 mrad apart). ezc3d also shifts the TYPE-3 CoP by
    // the FPCOPPOLY polynomial, as gaitlab does (c3d_running_kistler_cop_polynomial_as_ezc3d).
    let g = z_up().to_file(w1[303].grf_n);
    let ez: [f64; 3] = [40.25052273, -39.46580745, 1393.02347802];
    let norm = |v: [f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    assert!((norm(g) - norm(ez)).abs() < 1e-6, "{g:?}");
    assert!(
        (g[2] - ez[2]).abs() < 0.01 && (g[0] - ez[0]).abs() < 0.2 && (g[1] - ez[1]).abs() < 0.2,
        "{g:?}"
    );
    let w2 = lab_wrench(&t.plates[1], 20.0).unwrap();
    assert!(w2.iter().all(|x| x.grf_n[1] < 50.0));
    // Loaded CoP lies on plate 1's surface (corners span x 0.004..0.888 m, z −1.196..−0.607 m).
    for x in w1.iter().filter(|x| x.grf_n[1] > 200.0) {
        assert!(
            x.cop_m[0] > 0.0 && x.cop_m[0] < 0.89 && x.cop_m[2] < -0.6 && x.cop_m[2] > -1.2,
            "{:?}",
            x.cop_m
        );
    }
}

/// FPCOPPOLY on a real Kistler file: gaitlab's corrected CoP and free moment equal ezc3d
/// 1.7.2's (ingest/tests/data/c3d/gaitlab/ezc3d_running_cop.py → .json), compared in plate axes
/// relative to the surface centre, where neither depends on how the corners give the axes.
#[test]
fn c3d_running_kistler_cop_polynomial_as_ezc3d() {
    let t = c3d::read(&data("pyorerun/Running_0002.c3d"), &z_up()).unwrap();
    let p1 = &t.plates[0];
    let poly = p1.cop_polynomial.expect("FPCOPPOLY is read for TYPE 3");
    let json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(data("gaitlab/ezc3d_running_cop.json")).unwrap(),
    )
    .unwrap();
    // The file's coefficients are for mm; gaitlab keeps them for m (degree-d term × 1000^(d−1)).
    let file_poly: Vec<f64> = json["fpcoppoly_plate1"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    for (k, deg) in [7, 5, 3, 5, 3, 1, 7, 5, 3, 5, 3, 1].into_iter().enumerate() {
        let want = file_poly[k] * 1000f64.powi(deg - 1);
        assert!((poly[k] - want).abs() <= 1e-12 * want.abs(), "P{}", k + 1);
    }
    let frame = PlateFrame::of(p1).unwrap();
    let up_z = frame.to_plate([0.0, 1.0, 0.0])[2];
    let w = lab_wrench(p1, 20.0).unwrap();
    let mut plain = p1.clone();
    plain.cop_polynomial = None;
    let w0 = lab_wrench(&plain, 20.0).unwrap();
    let rows = json["rows"].as_array().unwrap();
    assert!(rows.len() >= 40);
    let mut biggest_shift_mm = 0.0f64;
    for r in rows {
        let i = r["sample"].as_u64().unwrap() as usize;
        let ez = |k: usize| r["plate_cop_mm"][k].as_f64().unwrap();
        let rel = |c: [f64; 3]| frame.to_plate(std::array::from_fn(|k| c[k] - frame.centre_m[k]));
        let (ours, unc) = (rel(w[i].cop_m), rel(w0[i].cop_m));
        for k in 0..2 {
            // Same channels, same formulas: agreement to f64 rounding of mm-sized numbers.
            assert!(
                (1000.0 * ours[k] - ez(k)).abs() < 1e-9,
                "sample {i} axis {k}: {} vs ezc3d {}",
                1000.0 * ours[k],
                ez(k)
            );
            biggest_shift_mm = biggest_shift_mm.max(1000.0 * (ours[k] - unc[k]).abs());
        }
        // ezc3d's Tz is the plate's reaction about ẑ; gaitlab's free moment is on the body about
        // lab up: equal up to ẑ·up (≈ −1) and the sign of the reaction.
        let tz = r["tz_plate_nmm"].as_f64().unwrap();
        assert!(
            (1000.0 * w[i].free_moment_nm - tz * up_z).abs() < 1e-6 * tz.abs().max(1.0),
            "sample {i}: {} vs {}",
            1000.0 * w[i].free_moment_nm,
            tz * up_z
        );
    }
    // The correction is not negligible here: several millimetres at the plate's edges.
    assert!(biggest_shift_mm > 1.0, "{biggest_shift_mm}");
}

#[test]
fn c3d_vicon_events_and_late_first_frame() {
    // OMCS exampleOverground.c3d (Vicon Nexus 2.7): facts from PROVENANCE.md (ezc3d 1.7.2).
    let path = data("OMCS_GaitAnalysis/exampleOverground.c3d");
    let info = c3d::info(&path).unwrap();
    assert_eq!(
        (info.first_frame, info.frames, info.point_rate_hz),
        (2, 459, 100.0)
    );
    assert_eq!(
        (
            info.analog_rate_hz,
            info.analog_samples_per_frame,
            info.analog_labels.len()
        ),
        (2400.0, 24, 36)
    );
    assert_eq!(info.point_labels.len(), 85);
    assert_eq!(info.analog_labels[12], "Raw.Pin 17");

    let t = c3d::read(&path, &z_up()).unwrap();
    let m = t.markers.as_ref().unwrap();
    assert!((m.time.first_time_s - 0.01).abs() < 1e-15);
    assert_eq!(t.plates[0].time.first_time_s, m.time.first_time_s);
    assert_eq!(t.plates[0].channels.len(), 459 * 24);
    assert!((t.plates[0].origin_m[2] - 0.022).abs() < 1e-9);
    assert_eq!(t.analogs.len(), 36 - 12);
    // EVENT (5, absolute s): Right Foot Strike 1.1946; Left Foot Off 1.3; Left Foot Strike
    // 1.71; Right Foot Off 1.8; Right Foot Strike 2.17.
    let want = [
        ("Foot Strike", Side::Right, 1.1946),
        ("Foot Off", Side::Left, 1.3),
        ("Foot Strike", Side::Left, 1.71),
        ("Foot Off", Side::Right, 1.8),
        ("Foot Strike", Side::Right, 2.17),
    ];
    assert_eq!(t.events.len(), 5);
    for (e, (label, side, time)) in t.events.iter().zip(want) {
        assert_eq!((e.label.as_str(), e.side), (label, Some(side)));
        // PROVENANCE.md prints the times to 4 decimals (the file holds 1.194583 s).
        assert!((e.time_s - time).abs() < 5e-5, "{} vs {time}", e.time_s);
    }
    // Plate 1 is loaded by the left foot and, from 2.16 s, also by the right foot: at the
    // left foot strike (1.71 s) it carries load.
    let w = lab_wrench(&t.plates[0], 20.0).unwrap();
    let i = ((1.75 - 0.01) * 2400.0) as usize;
    assert!(w[i].grf_n[1] > 100.0, "{:?}", w[i].grf_n);
}

#[test]
fn c3d_real_files_cut_or_corrupted_never_panic() {
    // The DEC/integer/TYPE-4 and the Qualisys/TYPE-3 layouts exercise other reader paths than
    // the writer's own files do.
    for rel in ["BTKCore/Gait.c3d", "pyorerun/Running_0002.c3d"] {
        let b = std::fs::read(data(rel)).unwrap();
        let data_start = 512 * (u16::from_le_bytes([b[16], b[17]]) as usize - 1);
        for k in 0..100 {
            let cut = k * b.len() / 100;
            let r = c3d::read_bytes(&b[..cut], rel, &z_up());
            // Both files end with their data (plus block padding); a cut inside it is an error.
            if cut < data_start + (b.len() - data_start) / 2 {
                assert!(r.is_err(), "{rel} cut at {cut}");
            }
        }
        // Every header and parameter byte through the (cheap) header/parameter reader, every
        // 31st through the full reader, which decodes the whole data section each time.
        let mut m = b.clone();
        for i in 0..data_start {
            for v in [0xff, 0x04] {
                let old = m[i];
                m[i] = v;
                let _ = c3d::info_bytes(&m, rel);
                if i % 31 == 0 {
                    let _ = c3d::read_bytes(&m, rel, &z_up());
                }
                m[i] = old;
            }
        }
    }
}

/// Plug-in Gait's angle outputs (POINT:ANGLES) come out as angle channels in degrees, not as
/// markers. Golden values read once with ezc3d 1.7.2: 12 angle points; LKneeAngles' first
/// component max 58.050018 (427 valid frames), RHipAngles' max 52.972317.
#[test]
fn c3d_angle_points_are_angle_channels() {
    let t = gaitlab_ingest::c3d::read(
        &data("OMCS_GaitAnalysis/exampleOverground.c3d"),
        &AxisMap::IDENTITY,
    )
    .unwrap();
    assert_eq!(t.angles.len(), 12);
    let m = t.markers.as_ref().unwrap();
    assert!(
        m.index_of("LKneeAngles").is_none(),
        "angles are not markers"
    );
    let max = |label: &str| {
        let a = t.angle(label).unwrap();
        let x: Vec<f64> = a
            .values_deg
            .iter()
            .map(|v| v[0])
            .filter(|v| v.is_finite())
            .collect();
        (x.iter().copied().fold(f64::NEG_INFINITY, f64::max), x.len())
    };
    let (knee, n) = max("LKneeAngles");
    assert!(
        (knee - 58.050018310546875).abs() < 1e-9 && n == 427,
        "{knee} {n}"
    );
    assert!((max("RHipAngles").0 - 52.97231674194336).abs() < 1e-9);
    assert_eq!(
        t.angle("LKneeAngles").unwrap().time,
        m.time,
        "angles share the point clock"
    );
}

/// The one member of a zip archive, inflated with flate2 (the test needs no zip crate): the
/// local header gives the name and where the deflate stream starts; the central directory
/// gives the CRC-32 and size, which the inflated bytes must match.
fn unzip_single(zip: &[u8]) -> (String, Vec<u8>) {
    use std::io::Read;
    let u16_at = |o: usize| u16::from_le_bytes([zip[o], zip[o + 1]]) as usize;
    let u32_at = |o: usize| u32::from_le_bytes([zip[o], zip[o + 1], zip[o + 2], zip[o + 3]]);
    assert_eq!(u32_at(0), 0x0403_4b50, "a zip local file header");
    assert_eq!(u16_at(8), 8, "deflate");
    let (name_len, extra_len) = (u16_at(26), u16_at(28));
    let name = String::from_utf8(zip[30..30 + name_len].to_vec()).unwrap();
    let mut out = Vec::new();
    flate2::read::DeflateDecoder::new(&zip[30 + name_len + extra_len..])
        .read_to_end(&mut out)
        .unwrap();
    let cd = (0..zip.len() - 4)
        .rev()
        .find(|&o| u32_at(o) == 0x0201_4b50)
        .expect("a central directory entry");
    let mut crc = flate2::Crc::new();
    crc.update(&out);
    assert_eq!(crc.sum(), u32_at(cd + 16), "CRC-32 of {name}");
    assert_eq!(out.len() as u32, u32_at(cd + 24), "size of {name}");
    (name, out)
}

/// kineticstoolkit's walk.c3d (inside its zip, tests/data/c3d/kineticstoolkit): the facts of
/// PROVENANCE.md and what ezc3d 1.7.2 reads (kineticstoolkit/ezc3d_walk.py → .json): rates,
/// frames from frame 153, labels, four TYPE-2 plates (corners, force, CoP and Tz at each
/// loaded plate's peak), events, markers.
#[test]
fn c3d_kineticstoolkit_walk_from_its_zip() {
    let zip = std::fs::read(data("kineticstoolkit/walk.c3d.zip")).unwrap();
    let (name, bytes) = unzip_single(&zip);
    assert_eq!((name.as_str(), bytes.len()), ("walk.c3d", 4_780_416));
    let ez: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(data("kineticstoolkit/ezc3d_walk.json")).unwrap(),
    )
    .unwrap();
    let f = |v: &serde_json::Value| v.as_f64().unwrap();
    let info = c3d::info_bytes(&bytes, "walk.c3d").unwrap();
    assert_eq!(info.manufacturer, "Vicon Vicon Nexus 2.12.1.133760h");
    assert_eq!((info.point_rate_hz, info.analog_rate_hz), (100.0, 2000.0));
    assert_eq!((info.first_frame, info.frames), (153, 221));
    assert_eq!(info.point_labels.len(), 96);
    let ez_labels: Vec<&str> = ez["point_labels"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    assert_eq!(info.point_labels, ez_labels);
    assert_eq!(info.analog_labels.len(), 248);
    assert_eq!(info.plate_types, vec![2, 2, 2, 2]);

    let t = c3d::read_bytes(&bytes, "walk.c3d", &z_up()).unwrap();
    let m = t.markers.as_ref().unwrap();
    assert!((m.time.first_time_s - 1.52).abs() < 1e-12);
    assert_eq!(m.frames(), 221);
    // Points listed in POINT:ANGLES are angle channels, not markers.
    assert_eq!(m.labels.len() + t.angles.len(), 96);
    assert!(t.angle("LKneeAngles").is_some() && m.index_of("LKneeAngles").is_none());
    for (label, frames) in ez["markers_mm"].as_object().unwrap() {
        let k = m.index_of(label).unwrap();
        for (frame, want) in frames.as_object().unwrap() {
            let got = z_up().to_file(m.positions_m[k][frame.parse::<usize>().unwrap()]);
            for d in 0..3 {
                assert!(
                    (1000.0 * got[d] - f(&want[d])).abs() < 1e-9,
                    "{label} {frame}"
                );
            }
        }
    }
    // Walking speed 0.896 m/s along +Y (PROVENANCE.md): the mean LASI/RASI forward speed.
    let pelvis_y = |i: usize| {
        let (l, r) = (m.index_of("LASI").unwrap(), m.index_of("RASI").unwrap());
        -(m.positions_m[l][i][2] + m.positions_m[r][i][2]) / 2.0 // lab z = −file Y
    };
    let speed = (pelvis_y(220) - pelvis_y(0)) / 2.2;
    assert!((speed - 0.896).abs() < 0.005, "speed {speed}");

    assert_eq!(t.plates.len(), 4);
    for (k, (p, e)) in t
        .plates
        .iter()
        .zip(ez["plates"].as_array().unwrap())
        .enumerate()
    {
        assert_eq!(p.plate_type, PlateType::SixComponent);
        assert_eq!(p.channels.len(), 4420);
        assert!((p.time.first_time_s - 1.52).abs() < 1e-12);
        assert_eq!(p.origin_m, [0.0; 3]);
        for (c, want) in p.corners_m.iter().zip(e["corners_mm"].as_array().unwrap()) {
            let c = z_up().to_file(*c);
            for d in 0..3 {
                assert!(
                    (1000.0 * c[d] - f(&want[d])).abs() < 1e-9,
                    "plate {k} corners"
                );
            }
        }
        let w = lab_wrench(p, 20.0).unwrap();
        if k == 2 {
            // Plate 3 carries no load.
            assert!(
                w.iter()
                    .all(|x| x.grf_n[1].abs() < 20.0 && x.cop_m[0].is_nan())
            );
            continue;
        }
        let i = e["peak_sample"].as_u64().unwrap() as usize;
        let peak = w.iter().map(|x| x.grf_n[1]).fold(f64::MIN, f64::max);
        assert_eq!(
            w[i].grf_n[1], peak,
            "plate {k}: ezc3d's peak sample is ours"
        );
        let (g, c) = (z_up().to_file(w[i].grf_n), z_up().to_file(w[i].cop_m));
        for d in 0..3 {
            // ezc3d's force is f32 channel data through f64 maths, as ours.
            assert!(
                (g[d] - f(&e["force_n"][d])).abs() < 1e-9,
                "plate {k} force {d}"
            );
            assert!(
                (1000.0 * c[d] - f(&e["cop_mm"][d])).abs() < 1e-9,
                "plate {k} CoP {d}"
            );
        }
        assert!((1000.0 * w[i].free_moment_nm - f(&e["tz_nmm"][2])).abs() < 1e-7);
    }
    // Eight events with sides, on the file's absolute clock.
    assert_eq!(t.events.len(), 8);
    for e in ez["events"].as_array().unwrap() {
        let side: Side = e["context"].as_str().unwrap().parse().unwrap();
        let (label, time) = (e["label"].as_str().unwrap(), f(&e["time_s"]));
        assert!(
            t.events.iter().any(|x| x.label == label
                && x.side == Some(side)
                && (x.time_s - time).abs() < 1e-6),
            "{side} {label} {time}"
        );
    }
}
