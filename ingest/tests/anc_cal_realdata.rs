//! Motion Analysis ANC + CAL (BTK's Gait.anc + Forcepla.cal, tests/data/c3d/BTKCore, see
//! tests/data/c3d/PROVENANCE.md) against the same trial's C3D (Gait.c3d, TYPE 4), which the C3D
//! reader reads as ezc3d 1.7.2 does (tests/c3d_realdata.rs).
//!
//! Expected agreement, derived: both files store the same integer A/D counts (Gait.c3d's
//! analog words are the ANC's counts, sample for sample from t = 0). The C3D scales a plate
//! count by ANALOG:SCALE = f32(−25 · 20 / 4095) and its CAL_MATRIX holds the CAL's numbers as
//! f32 (moment rows × 1000, in N·mm); the ANC reading scales by 25 · 20 / 4096 (BTK's
//! 2^BitDepth, see text/anc.rs) through the CAL's f64 numbers, with gaitlab's sign. So
//!
//!   ANC = (4095 / 4096) · C3D, up to the f32 rounding of SCALE and of each matrix element,
//!
//! i.e. per output `k` and sample, with uⱼ the ANC's calibrated inputs,
//! |ANC · 4096/4095 − C3D| ≤ 2 · 2⁻²⁴ · Σⱼ |Mₖⱼ uⱼ| (two f32 roundings, each ≤ 2⁻²⁴ relative,
//! plus f64 noise) and, uncorrected, |ANC − C3D| ≤ |ANC|/4095 + that ≤ (1/4095 + 1.2e-7) ·
//! Σⱼ |Mₖⱼ uⱼ| — under 0.25 N at body weight. CoP is a ratio of the same
//! channels, so the common 4095/4096 cancels and it agrees to f32 rounding (the C3D's corners,
//! origin and matrix are f32): 1e-6 m wherever both readings are loaded (≥ 20 N).

use gaitlab_ingest::c3d;
use gaitlab_ingest::forceplate::lab_wrench;
use gaitlab_ingest::frame::AxisMap;
use gaitlab_ingest::text::{TextError, anc, cal};
use gaitlab_ingest::trial::{ForcePlate, PlateType};
use std::path::{Path, PathBuf};

fn data(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/c3d/BTKCore")
        .join(rel)
}

fn z_up() -> AxisMap {
    AxisMap {
        x: "+X".parse().unwrap(),
        y: "+Z".parse().unwrap(),
        z: "-Y".parse().unwrap(),
    }
}

fn comps(p: &ForcePlate) -> [&Vec<f64>; 6] {
    let c = &p.channels;
    [&c.fx_n, &c.fy_n, &c.fz_n, &c.mx_nm, &c.my_nm, &c.mz_nm]
}

const C3D_OVER_ANC: f64 = 4096.0 / 4095.0;

#[test]
fn anc_header_and_volts() {
    let f = anc::read(&data("Gait.anc")).unwrap();
    assert_eq!((f.generation, f.bit_depth), (2, 12));
    assert_eq!(f.board_type, "National PCI-6071E");
    assert_eq!(f.time.rate_hz, 1000.0);
    assert_eq!(f.time.first_time_s, 0.0);
    assert_eq!(f.channels.len(), 28);
    // Duration 5.345 s at 1000 Hz: 5346 rows (PROVENANCE.md).
    assert_eq!(f.samples(), 5346);
    assert_eq!(f.channels[12].label, "L Rectus");
    assert_eq!(f.channels[12].range_mv, 1000.0);
    // Line 12 of the file: f1x = 30 counts, ±10 V over 12 bits → 30 · 20 / 4096 V.
    assert_eq!(f.channels[0].volts[0], 30.0 * 20.0 / 4096.0);
    assert_eq!(f.plate_channels(1), Some([0, 1, 2, 3, 4, 5]));
    assert_eq!(f.plate_channels(2), Some([6, 7, 8, 9, 10, 11]));
    assert_eq!(f.plate_channels(3), None);
}

#[test]
fn anc_cal_equals_gait_c3d() {
    let anc_path = data("Gait.anc");
    let cal_path = anc::default_cal_path(&anc_path).expect("Forcepla.cal beside Gait.anc");
    assert_eq!(cal_path.file_name().unwrap(), "Forcepla.cal");
    let a = anc::read_trial(&anc_path, Some(&cal_path), &z_up()).unwrap();
    let c = c3d::read(&data("Gait.c3d"), &z_up()).unwrap();
    assert_eq!(a.plates.len(), 2);
    assert_eq!(a.analogs.len(), 16);
    let n = 4870; // the C3D's analog samples; the ANC runs on to 5.345 s
    for (pa, pc) in a.plates.iter().zip(&c.plates) {
        assert_eq!(pa.plate_type, PlateType::Calibrated6);
        assert_eq!(pa.label, pc.label);
        assert_eq!(pa.time, pc.time);
        assert_eq!(pa.channels.len(), 5346);
        // Geometry: the C3D stores BTK's construction from this CAL as f32 mm.
        for k in 0..4 {
            for d in 0..3 {
                assert!(
                    (pa.corners_m[k][d] - pc.corners_m[k][d]).abs() < 1e-7,
                    "{} corner {k}: {:?} vs {:?}",
                    pa.label,
                    pa.corners_m,
                    pc.corners_m
                );
            }
        }
        for d in 0..3 {
            // f32 mm: the spacing near 60 mm is 3.8e-6 mm.
            assert!((pa.origin_m[d] - pc.origin_m[d]).abs() < 1e-8);
        }
        // Channels: the derived bound, per output and sample.
        let cal = cal::read(&data("Forcepla.cal")).unwrap();
        let m = cal[pa.label[2..].parse::<usize>().unwrap() - 1].matrix;
        let f = anc::read(&anc_path).unwrap();
        let ch = f.plate_channels(pa.label[2..].parse().unwrap()).unwrap();
        let (ca, cc) = (comps(pa), comps(pc));
        let mut worst_raw = [0.0f64; 6];
        for s in 0..n {
            let u: [f64; 6] = std::array::from_fn(|j| 25.0 * f.channels[ch[j]].volts[s]);
            for k in 0..6 {
                let mag: f64 = (0..6).map(|j| (m[k][j] * u[j]).abs()).sum();
                let (x, y) = (ca[k][s], cc[k][s]);
                assert!(
                    (x * C3D_OVER_ANC - y).abs() <= 2.0 * 2f64.powi(-24) * mag + 1e-12,
                    "{} output {k} sample {s}: ANC {x} × 4096/4095 vs C3D {y}",
                    pa.label
                );
                assert!((x - y).abs() <= (1.0 / 4095.0 + 1.2e-7) * mag + 1e-12);
                worst_raw[k] = worst_raw[k].max((x - y).abs());
            }
        }
        // At body weight the uncorrected difference stays below a quarter newton.
        assert!(worst_raw[2] < 0.25, "{} Fz {worst_raw:?}", pa.label);

        // Lab-frame GRF, CoP and free moment through the same force-plate maths.
        let (wa, wc) = (lab_wrench(pa, 20.0).unwrap(), lab_wrench(pc, 20.0).unwrap());
        let mut loaded = 0;
        for s in 0..n {
            for k in 0..3 {
                let (x, y) = (wa[s].grf_n[k], wc[s].grf_n[k]);
                assert!(
                    (x - y).abs() <= 2.5e-4 * y.abs() + 1e-3,
                    "grf {k} at {s}: {x} vs {y}"
                );
            }
            if wa[s].cop_m[0].is_finite() && wc[s].cop_m[0].is_finite() {
                loaded += 1;
                for k in 0..3 {
                    let (x, y) = (wa[s].cop_m[k], wc[s].cop_m[k]);
                    assert!(
                        (x - y).abs() < 1e-6,
                        "{} CoP {k} at {s}: {x} vs {y}",
                        pa.label
                    );
                }
                // Free moment scales with the channels: 4095/4096 again.
                let (x, y) = (wa[s].free_moment_nm, wc[s].free_moment_nm);
                assert!((x * C3D_OVER_ANC - y).abs() < 1e-4, "tz at {s}: {x} vs {y}");
            }
        }
        assert!(loaded > 500, "{} loaded samples {loaded}", pa.label);
    }
    // The 16 EMG channels: volts, the same counts, 4095/4096 of the C3D's values (f32 SCALE).
    assert_eq!(a.analogs.len(), c.analogs.len());
    for (x, y) in a.analogs.iter().zip(&c.analogs) {
        assert_eq!(x.unit, "V");
        for s in 0..n {
            let (u, v) = (x.values[s] * C3D_OVER_ANC, y.values[s]);
            assert!(
                (u - v).abs() <= 2f64.powi(-23) * v.abs() + 1e-15,
                "{} at {s}: {u} vs {v}",
                x.label
            );
            // BTK's own test of this pair: analog values within 1e-3.
            assert!((x.values[s] - v).abs() < 1e-3);
        }
    }
}

#[test]
fn cut_or_corrupted_anc_and_cal_give_errors_with_lines() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(data("Gait.anc")).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    // Truncated: the first 1000 lines.
    let p = dir.path().join("cut.anc");
    std::fs::write(&p, lines[..1000].join("\n")).unwrap();
    let e = anc::read(&p).unwrap_err();
    assert!(matches!(e, TextError::Truncated { .. }), "{e}");
    assert!(e.to_string().contains("cut.anc") && e.to_string().contains("5346 data rows"));
    // A row missing its last channel (line 500).
    let mut v: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
    v[499] = v[499].trim_end().rsplit_once('\t').unwrap().0.to_string();
    let p = dir.path().join("short.anc");
    std::fs::write(&p, v.join("\n")).unwrap();
    let e = anc::read(&p).unwrap_err();
    assert!(matches!(e, TextError::Syntax { line: 500, .. }), "{e}");
    assert!(e.to_string().contains("29 fields"), "{e}");
    // A non-numeric count (line 600, channel f1z).
    let mut v: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
    let mut f: Vec<&str> = v[599].split('\t').collect();
    f[3] = "12a";
    v[599] = f.join("\t");
    let p = dir.path().join("bad.anc");
    std::fs::write(&p, v.join("\n")).unwrap();
    let e = anc::read(&p).unwrap_err();
    assert!(
        matches!(e, TextError::NonNumeric { line: 600, ref column, .. } if column == "f1z"),
        "{e}"
    );
    // A CAL cut inside plate 2's matrix, and an ANC paired with a CAL naming a third plate.
    let cal_text = std::fs::read_to_string(data("Forcepla.cal")).unwrap();
    let cl: Vec<&str> = cal_text.lines().collect();
    let p = dir.path().join("cut.cal");
    std::fs::write(&p, cl[..18].join("\n")).unwrap();
    let e = cal::read(&p).unwrap_err();
    assert!(matches!(e, TextError::Truncated { .. }), "{e}");
    assert!(
        e.to_string().contains("plate 2's calibration matrix row 4"),
        "{e}"
    );
    let mut block: Vec<&str> = cl[..13].to_vec();
    block[0] = "3";
    let three = format!("{}\n{}\n", cl.join("\n"), block.join("\n"));
    let p = dir.path().join("three.cal");
    std::fs::write(&p, three).unwrap();
    let e = anc::read_trial(&data("Gait.anc"), Some(&p), &z_up()).unwrap_err();
    assert!(matches!(e, TextError::MissingColumn { line: 9, .. }), "{e}");
    assert!(e.to_string().contains("F3X"), "{e}");
}

const SESSION: &str = r#"
format_version = 1

[subject]
id = "GAIT"
body_mass_kg = 70.0
height_m = 1.75
pushoff_side = "right"

[lab]
axes = { x = "+X", y = "+Z", z = "-Y" }

[[lab.plates]]
number = 1
side = "left"

[[lab.plates]]
number = 2
side = "right"

[lab.markers.left]
pelvis = "LASI"
hip = "LTHI"
knee = "LKNE"
ankle = "LANK"
heel = "LHEE"
toe = "LTOE"

[lab.markers.right]
pelvis = "RASI"
hip = "RTHI"
knee = "RKNE"
ankle = "RANK"
heel = "RHEE"
toe = "RTOE"

[[trials]]
name = "Walk"
mode = "normal"
belt_speed_m_s = 1.0
FILES
"#;

/// A session of Gait.trc + Gait.anc (+ a CAL) reads through `read_trial`: the CAL named in
/// the files, or by default forcepla.cal beside the ANC; with neither the loader says so.
#[test]
fn session_trial_of_trc_anc_and_cal() {
    use gaitlab_ingest::read::read_trial;
    use gaitlab_ingest::session::load_session;
    let trc = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/text/BTKCore/Gait.trc");
    for (files, cal_name) in [
        (
            r#"files = ["Gait.trc", "Gait.anc", "plates.cal"]"#,
            Some("plates.cal"),
        ),
        (r#"files = ["Gait.trc", "Gait.anc"]"#, Some("FORCEPLA.CAL")),
        (r#"files = ["Gait.trc", "Gait.anc"]"#, None),
    ] {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        std::fs::write(d.join("session.toml"), SESSION.replace("FILES", files)).unwrap();
        std::fs::copy(&trc, d.join("Gait.trc")).unwrap();
        std::fs::copy(data("Gait.anc"), d.join("Gait.anc")).unwrap();
        let Some(cal_name) = cal_name else {
            let e = load_session(d).unwrap_err();
            assert!(
                e.problems.iter().any(|p| p.field == "trials[0].files"
                    && p.message.contains("forcepla.cal beside it")),
                "{e}"
            );
            continue;
        };
        std::fs::copy(data("Forcepla.cal"), d.join(cal_name)).unwrap();
        let s = load_session(d).unwrap();
        let t = read_trial(&s, &s.config.trials[0]).unwrap();
        assert_eq!(t.markers.as_ref().unwrap().frames(), 487);
        assert_eq!(t.plates.len(), 2);
        assert_eq!(t.analogs.len(), 16);
        let c = c3d::read(&data("Gait.c3d"), &z_up()).unwrap();
        for (pa, pc) in t.plates.iter().zip(&c.plates) {
            // Peak vertical force over the C3D's span: 4095/4096 of the C3D's, to f32 rounding.
            let peak = |p: &ForcePlate| {
                p.channels.fz_n[..4870]
                    .iter()
                    .fold(0.0f64, |m, &x| m.max(x))
            };
            let (a, b) = (peak(pa), peak(pc));
            assert!((a * C3D_OVER_ANC - b).abs() < 1e-4, "{a} vs {b}");
        }
    }
}

/// Gait.anc and Forcepla.cal cut anywhere, or with bytes overwritten, give errors — never a
/// panic (a cut that falls on a line end of the CAL's last plate may still be a complete file).
#[test]
fn anc_and_cal_cut_or_corrupted_never_panic() {
    let anc_text = std::fs::read_to_string(data("Gait.anc")).unwrap();
    let cal_text = std::fs::read_to_string(data("Forcepla.cal")).unwrap();
    let p = Path::new("x.anc");
    for cut in (0..anc_text.len())
        .step_by(anc_text.len() / 40)
        .chain(0..600)
    {
        if !anc_text.is_char_boundary(cut) {
            continue;
        }
        assert!(anc::parse(p, &anc_text[..cut]).is_err(), "cut at {cut}");
    }
    for cut in 0..cal_text.len() {
        let _ = cal::parse(Path::new("x.cal"), &cal_text[..cut]);
    }
    let mut bytes = anc_text.clone().into_bytes();
    for (k, i) in (0..bytes.len()).step_by(9973).enumerate() {
        bytes[i] = b"x\t-.9\n"[k % 6];
        let s = String::from_utf8_lossy(&bytes);
        let _ = anc::parse(p, &s);
    }
}
