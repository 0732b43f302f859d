//! `gaitlab convert` and `gaitlab inspect` on OpenSim's C3D test files: the MOT that convert
//! writes equals OpenSim's own reading of the same C3D (std_walking*_grfs.sto, the Ingest
//! issue's acceptance: force within 1e-3 N, CoP within 1e-4 m wherever loaded).

use gaitlab_e2e::{gaitlab, repo_root};
use std::path::{Path, PathBuf};

fn data(rel: &str) -> PathBuf {
    repo_root()
        .join("ingest/tests/data/c3d/opensim-core")
        .join(rel)
}

/// Column names and rows of an OpenSim table (MOT or STO): whitespace separated after `endheader`.
fn table(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines().skip_while(|l| l.trim() != "endheader").skip(1);
    let names: Vec<String> = lines
        .next()
        .unwrap()
        .split_whitespace()
        .map(str::to_string)
        .collect();
    let rows = lines
        .filter(|l| !l.trim().is_empty())
        .map(|l| l.split_whitespace().map(|x| x.parse().unwrap()).collect())
        .collect();
    (names, rows)
}

fn col(names: &[String], n: &str) -> usize {
    names
        .iter()
        .position(|x| x == n)
        .unwrap_or_else(|| panic!("no column {n} in {names:?}"))
}

fn check(stem: &str) {
    let out = tempfile::tempdir().unwrap();
    let c3d = data(&format!("{stem}.c3d"));
    let o = gaitlab(&[
        "convert",
        c3d.to_str().unwrap(),
        "--axes",
        "+X,+Z,-Y",
        "--out",
        out.path().to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.path().join(format!("{stem}.trc")).is_file());
    let (mn, mot) = table(&out.path().join(format!("{stem}.mot")));
    let (pn, plain) = table(&data(&format!("std_{stem}_grfs.sto")));
    let (cn, cop) = table(&data(&format!("std_cop_{stem}_grfs.sto")));
    let mut loaded = 0;
    for (r, row) in plain.iter().enumerate() {
        let i = (row[0] * 2000.0).round() as usize;
        for plate in 1..=2 {
            let v = |names: &[String], rows: &[f64], q: &str, k: usize| {
                rows[col(names, &format!("{q}{plate}_{k}"))]
            };
            // OpenSim's table is in the C3D's Z-up frame; gaitlab's lab = (X, Z, −Y).
            let f = [
                v(&pn, row, "f", 1),
                v(&pn, row, "f", 3),
                -v(&pn, row, "f", 2),
            ];
            let m = |q: &str| {
                [0, 1, 2].map(|k| {
                    mot[i][col(
                        &mn,
                        &format!("ground_{q}_{plate}_{}", ["vx", "vy", "vz"][k]),
                    )]
                })
            };
            let got = m("force");
            for k in 0..3 {
                assert!(
                    (got[k] - f[k]).abs() < 1e-3,
                    "{stem} t={} plate {plate} F[{k}]: {} vs OpenSim {}",
                    row[0],
                    got[k],
                    f[k]
                );
            }
            if v(&pn, row, "f", 3) > 20.0 {
                loaded += 1;
                let c = &cop[r];
                let p =
                    [v(&cn, c, "p", 1), v(&cn, c, "p", 3), -v(&cn, c, "p", 2)].map(|x| x / 1000.0);
                let gp = [0, 1, 2].map(|k| {
                    mot[i][col(
                        &mn,
                        &format!("ground_force_{plate}_p{}", ["x", "y", "z"][k]),
                    )]
                });
                for k in 0..3 {
                    assert!(
                        (gp[k] - p[k]).abs() < 1e-4,
                        "{stem} t={} plate {plate} CoP[{k}]: {} vs {}",
                        row[0],
                        gp[k],
                        p[k]
                    );
                }
                // Free moment about the vertical (C3D +Z = lab +y), N·mm → N·m.
                let tz = v(&cn, c, "m", 3) / 1000.0;
                let gt = mot[i][col(&mn, &format!("ground_torque_{plate}_y"))];
                assert!(
                    (gt - tz).abs() < 1e-4,
                    "{stem} t={} plate {plate} Tz: {gt} vs {tz}",
                    row[0]
                );
            }
        }
    }
    assert!(loaded > 10, "{stem}: only {loaded} loaded rows compared");
}

#[test]
fn convert_walking2_matches_opensim() {
    check("walking2");
}

#[test]
fn convert_walking5_matches_opensim() {
    check("walking5");
}

#[test]
fn convert_refuses_a_z_up_file_without_axes() {
    let out = tempfile::tempdir().unwrap();
    let o = gaitlab(&[
        "convert",
        data("walking2.c3d").to_str().unwrap(),
        "--out",
        out.path().to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--axes"));
    assert!(
        std::fs::read_dir(out.path()).unwrap().next().is_none(),
        "nothing written"
    );
}

#[test]
fn inspect_reports_the_provenance_facts() {
    let o = gaitlab(&["inspect", data("walking2.c3d").to_str().unwrap(), "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["format"], "c3d");
    // PROVENANCE.md: 250 Hz markers, 2000 Hz analog, two TYPE-2 plates, plate 1 508 × 463.5 mm.
    assert_eq!(j["markers"]["rate_hz"], 250.0);
    assert_eq!(j["plates"].as_array().unwrap().len(), 2);
    assert_eq!(j["plates"][0]["rate_hz"], 2000.0);
    assert_eq!(j["plates"][0]["type"], "6-component (C3D type 2)");
    let c = &j["plates"][0]["corners_m"];
    let d = |a: usize, b: usize, k: usize| {
        (c[a][k].as_f64().unwrap() - c[b][k].as_f64().unwrap()).abs()
    };
    let (w, l) = (d(0, 1, 0).max(d(0, 1, 1)), d(1, 2, 0).max(d(1, 2, 1)));
    let (short, long) = (w.min(l), w.max(l));
    assert!(
        (short - 0.4635).abs() < 1e-4 && (long - 0.508).abs() < 1e-4,
        "{w} × {l}"
    );
    assert!(j["plates"][0]["peak_vertical_n"].as_f64().unwrap() > 700.0);
    // A foreign MCAP lists its channels.
    let m = gaitlab(&[
        "inspect",
        repo_root()
            .join("ingest/tests/data/mcap/compressed.mcap")
            .to_str()
            .unwrap(),
        "--json",
    ]);
    let j: serde_json::Value = serde_json::from_slice(&m.stdout).unwrap();
    let tf = j["mcap_channels"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["topic"] == "/tf")
        .unwrap();
    assert_eq!(tf["message_count"], 774);
}

#[test]
fn inspect_of_garbage_is_a_clear_error() {
    let d = tempfile::tempdir().unwrap();
    let f = d.path().join("x.c3d");
    std::fs::write(&f, b"not a c3d at all").unwrap();
    let o = gaitlab(&["inspect", f.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("x.c3d"));
}

/// BTK's Gait.anc with Forcepla.cal beside it: `inspect` reads its plates through the CAL, and
/// `convert`'s MOT equals the MOT of the same trial's C3D (Gait.c3d) — forces 4095/4096 of the
/// C3D's (BTK's ANC scale uses 2^12 counts where the C3D export used 2^12 − 1,
/// ingest/tests/anc_cal_realdata.rs derives it) and the CoP, a ratio, equal to f32 rounding.
#[test]
fn anc_with_cal_inspects_and_converts_like_its_c3d() {
    let btk = repo_root().join("ingest/tests/data/c3d/BTKCore");
    let anc = btk.join("Gait.anc");
    let o = gaitlab(&["inspect", anc.to_str().unwrap(), "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["format"], "anc");
    assert_eq!(j["plates"].as_array().unwrap().len(), 2);
    assert_eq!(j["plates"][0]["samples"], 5346);
    assert_eq!(
        j["plates"][0]["type"],
        "6-channel with calibration matrix (C3D type 4)"
    );
    let out = tempfile::tempdir().unwrap();
    let mut mots = Vec::new();
    for f in [anc, btk.join("Gait.c3d")] {
        let o = gaitlab(&[
            "convert",
            f.to_str().unwrap(),
            "--axes",
            "+X,+Z,-Y",
            "--out",
            out.path().to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        mots.push(table(&out.path().join("Gait.mot")));
    }
    let ((an, a), (cn, c)) = (&mots[0], &mots[1]);
    assert_eq!(a.len(), 5346);
    assert_eq!(c.len(), 4870);
    let mut loaded = 0;
    for (ra, rc) in a.iter().zip(c) {
        assert_eq!(ra[0], rc[0], "time");
        for name in cn.iter().skip(1) {
            let (x, y) = (ra[col(an, name)], rc[col(cn, name)]);
            if name.contains("_force_") && name.contains("_v") {
                assert!(
                    (x * 4096.0 / 4095.0 - y).abs() < 1e-3 + 1e-6 * y.abs(),
                    "{name}: {x} vs {y}"
                );
            } else if name.contains("_force_") && name.contains("_p") && x != 0.0 && y != 0.0 {
                loaded += 1;
                assert!((x - y).abs() < 1e-5, "{name}: {x} vs {y}");
            }
        }
    }
    assert!(loaded > 1000);
}

/// Every field `inspect --json` prints is documented in docs/outputs.md's inspect section
/// (a C3D with markers, plates and events; a gaitlab MCAP; a foreign MCAP).
#[test]
fn inspect_json_fields_are_documented() {
    let doc = std::fs::read_to_string(repo_root().join("docs/outputs.md")).unwrap();
    let start = doc.find("## `gaitlab inspect").expect("an inspect section");
    let end = doc[start + 3..]
        .find("\n## ")
        .map_or(doc.len(), |e| start + 3 + e);
    let section = &doc[start..end];
    fn keys(v: &serde_json::Value, out: &mut Vec<String>) {
        match v {
            serde_json::Value::Object(m) => {
                for (k, x) in m {
                    out.push(k.clone());
                    keys(x, out);
                }
            }
            serde_json::Value::Array(a) => a.iter().for_each(|x| keys(x, out)),
            _ => {}
        }
    }
    let files = [
        data("walking2.c3d"),
        repo_root().join("sample_data/sessions/S03").join(
            std::fs::read_dir(repo_root().join("sample_data/sessions/S03"))
                .unwrap()
                .filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().to_string())
                .find(|n| n.ends_with(".mcap"))
                .expect("S03 has MCAP trials"),
        ),
        repo_root().join("ingest/tests/data/mcap/compressed.mcap"),
    ];
    for f in files.iter().filter(|f| f.exists()) {
        let o = gaitlab(&["inspect", f.to_str().unwrap(), "--json"]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        let mut ks = Vec::new();
        keys(&j, &mut ks);
        for k in ks {
            assert!(
                section.contains(&format!("`{k}`")),
                "{}: field `{k}` is not documented in docs/outputs.md",
                f.display()
            );
        }
    }
}
