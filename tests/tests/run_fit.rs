//! `gaitlab run` through every stage — process, fit, export, report — on all of sample_data
//! (the README's main job) plus a copy of one session whose Baseline cannot be read (issues #3
//! and #4):
//!
//! - every bundled synthetic subject fits: a stable periodic gait whose speed and cadence are
//!   within 5 % and step length within 10 % of the measured Baseline's (issue #3's bounds),
//!   with its residuals in subject_fit.json and summary.json; the real subject
//!   (opensim_subject01) fits a stable gait too, its residuals reported whatever they are
//!   (docs/subject-fit.md: its cadence is 11 % above the measured);
//! - each gets `fit/` (subject_fit.json, gait.json, Fig. 9, Table 2), `export/` (controller.json
//!   of the fitted gait, valid against docs/controller.schema.json, its CSVs and MCAP) and a
//!   report.html with the fit, Fig. 9 and the controller's parameters, every link resolving;
//! - the broken session fails its fit alone (the export skipped, no fit files), the others
//!   complete, exit 2;
//! - a second run keeps every stage of the good sessions (no refit).

mod report_common;

use gaitlab_e2e::{gaitlab, repo_root, sample_data};
use report_common::{check_html, copy_dir, edit};
use std::fs;
use std::path::Path;

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())))
        .unwrap()
}

const SYNTHETIC: [&str; 3] = ["S01", "S02", "S03"];
const SUBJECTS: [&str; 4] = ["S01", "S02", "S03", "opensim_subject01"];
const BROKEN: &str = "S03_unreadable";

#[test]
fn every_bundled_subject_is_fitted_exported_and_reported_and_a_broken_one_fails_alone() {
    let root = tempfile::tempdir().unwrap();
    let sessions = sample_data().join("sessions");
    // a copy of S03 whose Baseline is not a readable MCAP: its fit has nothing to fit
    let broken = root.path().join("in").join(BROKEN);
    copy_dir(&sessions.join("S03"), &broken);
    fs::write(broken.join("Baseline.mcap"), b"not an MCAP file").unwrap();
    edit(
        &broken.join("session.toml"),
        "id = \"S03\"",
        &format!("id = \"{BROKEN}\""),
    );
    let out = root.path().join("out");
    let mut args: Vec<String> = vec!["run".into()];
    args.extend(SUBJECTS.map(|s| sessions.join(s).display().to_string()));
    args.extend([
        broken.display().to_string(),
        "--stages".into(),
        "process,fit,export,report".into(),
        "--out".into(),
        out.display().to_string(),
        "--json".into(),
    ]);
    let run = || {
        let argv: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = gaitlab(&argv);
        let stderr = String::from_utf8_lossy(&o.stderr).into_owned();
        assert_eq!(o.status.code(), Some(2), "one broken session: {stderr}");
        let batch: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        batch
    };
    let batch = run();
    let entry = |id: &str| {
        batch["sessions"]
            .as_array()
            .unwrap()
            .iter()
            .find(|s| s["id"] == id)
            .unwrap_or_else(|| panic!("{id} not in summary.json"))
            .clone()
    };
    let schema = json(&repo_root().join("docs/controller.schema.json"));
    let validator = jsonschema::validator_for(&schema).unwrap();

    for id in SUBJECTS {
        let e = entry(id);
        assert_eq!(e["status"], "ok", "{id}: {}", e["errors"]);
        assert_eq!(
            e["stages"],
            serde_json::json!({"process": "written", "fit": "written", "export": "written", "report": "written"}),
            "{id}"
        );
        // the fit: stable, periodic, within the bounds of the measured Baseline
        let fit = &e["fit"];
        assert_eq!(fit["trial"], "Baseline", "{id}");
        let pct = |k: &str| fit["residuals_pct"][k].as_f64().unwrap();
        if SYNTHETIC.contains(&id) {
            assert!(
                pct("speed_m_s").abs() < 5.0,
                "{id}: speed {} %",
                pct("speed_m_s")
            );
            assert!(
                pct("cadence_steps_min").abs() < 5.0,
                "{id}: cadence {} %",
                pct("cadence_steps_min")
            );
            assert!(
                pct("step_length_m").abs() < 10.0,
                "{id}: step {} %",
                pct("step_length_m")
            );
        } else {
            // the speed is an equality of the fit whatever the subject
            assert!(
                pct("speed_m_s").abs() < 0.1,
                "{id}: speed {} %",
                pct("speed_m_s")
            );
            assert!(pct("cadence_steps_min").is_finite(), "{id}");
        }
        assert!(fit["spectral_radius"].as_f64().unwrap() < 1.0, "{id}");
        assert!(
            fit["fixed_point_residual"].as_f64().unwrap() <= 1e-9,
            "{id}"
        );
        // the residuals are the subject_fit.json's, which compares against the analysis
        let dir = out.join(id);
        let doc = json(&dir.join("fit/subject_fit.json"));
        assert_eq!(
            doc["residuals"]["metrics_pct"], fit["residuals_pct"],
            "{id}"
        );
        let measured = &doc["metrics"]["measured"];
        let trial = e["summary"]["trials"]
            .as_array()
            .unwrap()
            .iter()
            .find(|t| t["name"] == "Baseline")
            .unwrap()
            .clone();
        assert_eq!(measured["speed_m_s"], trial["speed_m_s"], "{id}");
        // the curves over the gait cycle in the least squares: the cycle stage's gait
        let stages = doc["optimisation"]["stages"].as_array().unwrap();
        assert_eq!(stages.last().unwrap()["kind"], "cycle", "{id}");
        assert_eq!(doc["gait"]["cycle_fitted"], true, "{id}");
        for f in [
            "fit/gait.json",
            "fit/figures/fit_cycle.png",
            "fit/figures/poincare_eigenvalues.png",
            "fit/tables/table2.csv",
        ] {
            assert!(dir.join(f).is_file(), "{id}: {f}");
        }
        // the export is the fitted gait's, and valid
        let controller = json(&dir.join("export/controller.json"));
        assert!(
            validator.is_valid(&controller),
            "{id}: controller.json does not validate"
        );
        assert_eq!(
            controller["gait"]["spectral_radius"], doc["gait"]["spectral_radius"],
            "{id}"
        );
        for f in [
            "nominal_assisted.csv",
            "nominal_unassisted.csv",
            "nominal.mcap",
        ] {
            assert!(dir.join("export").join(f).is_file(), "{id}: export/{f}");
        }
        // the report shows the fit, Fig. 9 and the controller; every link and image resolves
        let page = check_html(&dir.join("report.html"));
        assert!(
            page.text.contains("Model fit (Baseline)")
                && page.text.contains("thesis Fig. 9")
                && page.text.contains("Controller parameters"),
            "{id}: the report lacks the fit or the controller"
        );
        assert!(
            page.text
                .contains("Poincaré eigenvalues in the unit circle"),
            "{id}: the report lacks the eigenvalue figure"
        );
        for l in [
            "fit/subject_fit.json",
            "fit/figures/fit_cycle.png",
            "fit/figures/poincare_eigenvalues.png",
            "export/controller.json",
        ] {
            assert!(page.links.iter().any(|x| x == l), "{id}: no link to {l}");
        }
    }

    // the broken session: its fit fails with the reader's cause, nothing of it is left
    let b = entry(BROKEN);
    assert_eq!(b["status"], "failed");
    assert_eq!(b["stages"]["fit"], "failed");
    assert_eq!(b["stages"]["export"], "skipped");
    let errors = b["errors"].to_string();
    assert!(
        errors.contains("fit:") && errors.contains("Baseline.mcap"),
        "{errors}"
    );
    assert!(!out.join(BROKEN).join("fit/subject_fit.json").exists());
    assert!(!out.join(BROKEN).join("export/controller.json").exists());

    // the index links each fit and controller
    let index = check_html(&out.join("index.html"));
    for id in SUBJECTS {
        for f in ["fit/subject_fit.json", "export/controller.json"] {
            let l = format!("{id}/{f}");
            assert!(index.links.contains(&l), "index.html: no link to {l}");
        }
    }

    // a second run refits nothing
    let again = run();
    for s in again["sessions"].as_array().unwrap() {
        if s["id"] != BROKEN {
            assert_eq!(
                s["stages"],
                serde_json::json!({"process": "unchanged", "fit": "unchanged", "export": "unchanged", "report": "unchanged"}),
                "{}",
                s["id"]
            );
            assert!(s["fit"]["spectral_radius"].is_f64(), "{}", s["id"]);
        }
    }
}
