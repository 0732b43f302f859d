//! `gaitlab process` on every bundled synthetic session against its truth.json: the
//! Analysis issue's acceptance tolerances, field by field.

use gaitlab_e2e::{gaitlab, sample_data};
use serde_json::Value;
use std::fs;

/// (field, kind, tolerance): `Rel` is a fraction of the true value, `Abs` is in the field's unit.
enum Tol {
    Rel(f64),
    Abs(f64),
}

const CHECKS: [(&str, Tol); 7] = [
    ("cadence_steps_min", Tol::Rel(0.01)),
    ("stance_pct", Tol::Abs(1.5)),
    ("step_length_m", Tol::Rel(0.03)),
    ("propulsive_impulse_n_s", Tol::Rel(0.05)),
    ("theta_f_deg", Tol::Abs(1.5)),
    ("i_epo_n_s", Tol::Rel(0.06)),
    ("i_epo_bw_s", Tol::Rel(0.06)),
];

fn ok(got: f64, want: f64, tol: &Tol) -> bool {
    match tol {
        Tol::Rel(r) => (got - want).abs() <= r * want.abs(),
        Tol::Abs(a) => (got - want).abs() <= *a,
    }
}

#[test]
fn every_synthetic_session_matches_its_truth() {
    let sessions = sample_data().join("sessions");
    let out = tempfile::tempdir().unwrap();
    let mut checked = 0;
    let mut failures = Vec::new();
    let mut ids: Vec<_> = fs::read_dir(&sessions)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.join("truth.json").is_file())
        .collect();
    ids.sort();
    assert!(
        ids.len() >= 3,
        "expected ≥ 3 synthetic sessions with truth.json"
    );
    for dir in ids {
        let o = gaitlab(&[
            "process",
            dir.to_str().unwrap(),
            "--out",
            out.path().to_str().unwrap(),
        ]);
        assert!(
            o.status.success(),
            "{}: {}",
            dir.display(),
            String::from_utf8_lossy(&o.stderr)
        );
        let truth: Value =
            serde_json::from_slice(&fs::read(dir.join("truth.json")).unwrap()).unwrap();
        let id = truth["id"].as_str().unwrap();
        let got: Value =
            serde_json::from_slice(&fs::read(out.path().join(id).join("summary.json")).unwrap())
                .unwrap();
        for tt in truth["trials"].as_array().unwrap() {
            let name = tt["name"].as_str().unwrap();
            let gt = got["trials"]
                .as_array()
                .unwrap()
                .iter()
                .find(|t| t["name"] == name)
                .unwrap_or_else(|| panic!("{id}/{name} not analysed"));
            let (sg, sw) = (
                gt["speed_m_s"].as_f64().unwrap(),
                tt["speed_m_s"].as_f64().unwrap(),
            );
            if !ok(sg, sw, &Tol::Rel(0.02)) {
                failures.push(format!("{id}/{name} speed_m_s: {sg} vs truth {sw}"));
            }
            for (field, tol) in &CHECKS {
                for side in ["left", "right"] {
                    let want = tt[field][side]
                        .as_f64()
                        .unwrap_or_else(|| panic!("truth {id}/{name} {field}.{side}"));
                    match gt[field][side].as_f64() {
                        Some(g) if ok(g, want, tol) => checked += 1,
                        Some(g) => failures
                            .push(format!("{id}/{name} {field}.{side}: {g} vs truth {want}")),
                        None => failures.push(format!(
                            "{id}/{name} {field}.{side}: missing (truth {want})"
                        )),
                    }
                }
            }
            // The planted cross-overs are found and their strides excluded.
            for side in ["left", "right"] {
                let (gr, wr) = (&gt["strides_rejected"][side], &tt["strides_rejected"][side]);
                let (gu, wu) = (&gt["strides_used"][side], &tt["strides_used"][side]);
                if gr != wr || gu != wu {
                    failures.push(format!("{id}/{name} strides {side}: used {gu} rejected {gr} vs truth used {wu} rejected {wr}"));
                }
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} checks failed:\n{}",
        failures.len(),
        checked + failures.len(),
        failures.join("\n")
    );
}
