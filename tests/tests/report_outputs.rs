//! `gaitlab run`'s reports on the bundled sessions plus deliberately broken ones: every good
//! session gets report.html and figures/*.png beside summary.json and tables/, every PNG
//! decodes at twice its stated size, the HTML parses and every image and link in it
//! resolves, the broken sessions are reported with their cause in index.html and
//! summary.json, and the exit code is 2. Also `--stages`, `--jobs`, `--quiet`, skipping of
//! unchanged inputs, and `gaitlab process` writing no report.

mod report_common;

use gaitlab_e2e::{gaitlab, sample_data};
use report_common::{Broken, check_html, copy_dir, make_broken_sessions, png_size};
use std::fs;
use std::path::Path;

/// The 2× rule: each PNG has twice the pixels of the size the HTML shows it at.
fn assert_sharp(page: &report_common::Page, what: &str) {
    for ((w, h), (sw, sh)) in &page.images {
        assert_eq!(
            (*w, *h),
            (2 * sw, 2 * sh),
            "{what}: a PNG of {w}×{h} shown at {sw}×{sh} is not 2×"
        );
    }
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())))
        .unwrap()
}

#[test]
fn run_reports_every_good_session_and_the_cause_of_every_broken_one() {
    let root = tempfile::tempdir().unwrap();
    let broken_root = root.path().join("broken");
    let broken: Vec<Broken> = make_broken_sessions(&broken_root);
    let out = root.path().join("out");
    let o = gaitlab(&[
        "run",
        "--stages",
        "process,report",
        sample_data().to_str().unwrap(),
        broken_root.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(
        o.status.code(),
        Some(2),
        "broken sessions → exit 2; stderr: {stderr}"
    );

    let batch = json(&out.join("summary.json"));
    assert_eq!(batch["stages"], serde_json::json!(["process", "report"]));
    let sessions = batch["sessions"].as_array().unwrap();
    assert_eq!(sessions.len(), 4 + broken.len(), "{batch}");
    let index = check_html(&out.join("index.html"));

    // The good sessions: every output exists and is sound.
    let good: Vec<&serde_json::Value> = sessions.iter().filter(|s| s["status"] == "ok").collect();
    assert_eq!(good.len(), 4, "the four bundled sessions are ok: {batch}");
    for s in &good {
        let id = s["id"].as_str().unwrap();
        let dir = out.join(id);
        for f in [
            "summary.json",
            "tables/strides.csv",
            "tables/trials.parquet",
            "tables/session.csv",
            "report.html",
        ] {
            assert!(dir.join(f).is_file(), "{id}/{f} missing");
        }
        assert_eq!(
            s["stages"],
            serde_json::json!({"process": "written", "report": "written"}),
            "{s}"
        );
        assert!(
            index
                .links
                .iter()
                .any(|l| l == &format!("{id}/report.html")),
            "index.html links {id}'s report"
        );

        let trials = s["summary"]["trials"].as_array().unwrap().len();
        let pngs: Vec<_> = fs::read_dir(dir.join("figures"))
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        // Per trial GRF + angles + θ over stance; per session metrics, I_EPO–speed and
        // coordination.
        assert_eq!(pngs.len(), 3 * trials + 3, "{id}: {pngs:?}");
        for p in &pngs {
            let (w, h) = png_size(&fs::read(p).unwrap());
            assert!(
                w >= 1600 && h >= 800,
                "{}: {w}×{h} is not a 2× figure",
                p.display()
            );
        }
        for name in [
            "metrics.png",
            "iepo_speed.png",
            "coordination.png",
            "01_Baseline_grf.png",
            "01_Baseline_angles.png",
        ] {
            assert!(
                dir.join("figures").join(name).is_file(),
                "{id}/figures/{name} missing"
            );
        }

        let page = check_html(&dir.join("report.html"));
        assert_eq!(
            page.images.len(),
            pngs.len(),
            "{id}: the report shows every figure, inlined"
        );
        assert_sharp(&page, id);
        for heading in [
            "Subject and protocol",
            "Methods and conventions",
            "Metrics per trial",
            "Warnings",
            "Zero-lag Butterworth",
            "20 N",
            "θ",
            "g = 9.81",
        ] {
            assert!(
                page.text.contains(heading),
                "{id}: the report lacks {heading:?}"
            );
        }
        // Stages that do not exist yet have no section at all.
        for absent in ["Fit residuals", "Controller parameters", "TODO"] {
            assert!(
                !page.text.contains(absent),
                "{id}: the report mentions {absent:?}"
            );
        }
    }
    let s01 = check_html(&out.join("S01/report.html"));
    for t in ["Baseline", "PA", "20Fast", "40Fast", "60Fast"] {
        assert!(s01.text.contains(t), "S01's report names trial {t}");
    }
    assert!(
        s01.text.contains("Pearson r"),
        "S01 has five trials: its correlation is defined"
    );

    // The broken sessions: failed, with their cause, in summary.json, index.html and stderr.
    for b in &broken {
        let s = sessions
            .iter()
            .find(|s| s["folder"].as_str().unwrap() == b.folder.to_str().unwrap())
            .unwrap_or_else(|| panic!("{batch}"));
        assert_eq!(s["status"], "failed", "{s}");
        let errors: Vec<&str> = s["errors"]
            .as_array()
            .unwrap()
            .iter()
            .map(|e| e.as_str().unwrap())
            .collect();
        for word in b.cause {
            assert!(
                errors.iter().any(|e| e.contains(word)),
                "{}: no error mentions {word:?}: {errors:?}",
                b.folder.display()
            );
            assert!(
                index.text.contains(word),
                "index.html does not show {word:?} for {}",
                b.folder.display()
            );
            assert!(stderr.contains(word), "stderr does not show {word:?}");
        }
        assert!(
            index.text.contains(b.folder.to_str().unwrap()),
            "index.html lists {}",
            b.folder.display()
        );
        if let Some(id) = b.id {
            // A session with one bad trial still gets its report, which names the failure.
            let page = check_html(&out.join(id).join("report.html"));
            assert!(
                page.text.contains(b.cause[1]),
                "{id}'s report shows its failed trial"
            );
            assert_sharp(&page, id);
            assert!(
                !out.join(id).join(".inputs-hash").exists(),
                "a failed session is not recorded as up to date"
            );
        }
    }
    // Nothing was written into any input folder.
    for b in &broken {
        assert!(!b.folder.join("report.html").exists() && !b.folder.join("figures").exists());
    }
}

#[test]
fn markup_in_ids_and_trial_names_is_escaped_and_links_still_resolve() {
    let root = tempfile::tempdir().unwrap();
    let session = root.path().join("in/hostile");
    copy_dir(&sample_data().join("sessions/opensim_subject01"), &session);
    let toml = session.join("session.toml");
    report_common::edit(
        &toml,
        "id = \"opensim_subject01\"",
        r#"id = "x<b>&\"'#?% 1""#,
    );
    report_common::edit(&toml, "name = \"Baseline\"", r#"name = "Base<i>line & co""#);
    let out = root.path().join("out");
    let o = gaitlab(&[
        "run",
        "--stages",
        "process,report",
        session.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let id = "x<b>&\"'#?% 1";
    for page in [out.join("index.html"), out.join(id).join("report.html")] {
        let html = fs::read_to_string(&page).unwrap();
        for raw in ["<b>", "<i>", "&\"'"] {
            assert!(
                !html.contains(raw),
                "{}: {raw} is not escaped",
                page.display()
            );
        }
        let parsed = check_html(&page);
        assert!(
            parsed.text.contains(id),
            "{}: the id reads back unescaped",
            page.display()
        );
    }
    let report = check_html(&out.join(id).join("report.html"));
    assert!(report.text.contains("Base<i>line & co"));
    assert!(
        out.join(id)
            .join("figures/01_Base_i_line___co_grf.png")
            .is_file(),
        "figure names are file-name safe"
    );
}

#[test]
fn unchanged_sessions_are_skipped_until_an_input_or_force_changes() {
    let root = tempfile::tempdir().unwrap();
    let session = root.path().join("in/opensim_subject01");
    copy_dir(&sample_data().join("sessions/opensim_subject01"), &session);
    let out = root.path().join("out");
    let run = |extra: &[&str]| {
        let mut args = vec!["run", session.to_str().unwrap()];
        if !extra.contains(&"--stages") {
            args.extend(["--stages", "process,report"]);
        }
        args.extend(["--out", out.to_str().unwrap(), "--json", "--jobs", "1"]);
        args.extend_from_slice(extra);
        let o = gaitlab(&args);
        assert_eq!(
            o.status.code(),
            Some(0),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        v["sessions"][0].clone()
    };
    let first = run(&[]);
    assert_eq!(
        first["stages"],
        serde_json::json!({"process": "written", "report": "written"})
    );
    let report = out.join("opensim_subject01/report.html");
    let written = fs::metadata(&report).unwrap().modified().unwrap();

    let second = run(&[]);
    assert_eq!(
        second["stages"],
        serde_json::json!({"process": "unchanged", "report": "unchanged"}),
        "{second}"
    );
    assert_eq!(
        second["summary"], first["summary"],
        "a skipped session reports the summary on disk"
    );
    assert_eq!(
        fs::metadata(&report).unwrap().modified().unwrap(),
        written,
        "report.html was not rewritten"
    );
    assert!(
        check_html(&out.join("index.html"))
            .text
            .contains("unchanged")
    );

    assert_eq!(run(&["--force"])["stages"]["report"], "written");
    // A removed output makes its stage run again; the other stage is still current.
    fs::remove_file(out.join("opensim_subject01/figures/metrics.png")).unwrap();
    let after_removal = run(&["--stages", "report"]);
    assert_eq!(
        after_removal["stages"],
        serde_json::json!({"report": "written"}),
        "{after_removal}"
    );
    assert!(out.join("opensim_subject01/figures/metrics.png").is_file());
    assert_eq!(
        run(&[])["stages"],
        serde_json::json!({"process": "unchanged", "report": "unchanged"})
    );

    // Any change to an input file redoes everything.
    let toml = session.join("session.toml");
    fs::write(
        &toml,
        format!("{}\n# edited\n", fs::read_to_string(&toml).unwrap()),
    )
    .unwrap();
    assert_eq!(
        run(&[])["stages"],
        serde_json::json!({"process": "written", "report": "written"})
    );
}

#[test]
fn stages_jobs_and_quiet_are_checked_and_honoured() {
    let root = tempfile::tempdir().unwrap();
    let s = sample_data().join("sessions/opensim_subject01");
    let out = root.path().join("out");
    let o = gaitlab(&[
        "run",
        s.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--stages",
        "process,fitt",
    ]);
    assert_eq!(
        o.status.code(),
        Some(1),
        "an unknown stage is a usage error"
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("\"fitt\"") && err.contains("process, fit, export, report"),
        "{err}"
    );
    assert!(!out.exists(), "nothing is written after a usage error");

    let o = gaitlab(&[
        "run",
        "--stages",
        "process,report",
        s.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--jobs",
        "0",
    ]);
    assert_eq!(o.status.code(), Some(1));

    let o = gaitlab(&[
        "run",
        s.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--stages",
        "process",
        "--quiet",
        "--jobs",
        "2",
    ]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(
        o.stdout.is_empty() && o.stderr.is_empty(),
        "--quiet prints nothing when nothing fails"
    );
    let dir = out.join("opensim_subject01");
    assert!(
        dir.join("summary.json").is_file()
            && !dir.join("report.html").exists()
            && !dir.join("figures").exists()
    );
    // The index still lists the session, without a report link.
    let index = check_html(&out.join("index.html"));
    assert!(
        index.text.contains("opensim_subject01")
            && !index.links.iter().any(|l| l.ends_with("report.html"))
    );

    // Without --quiet and off a terminal: progress as plain log lines, then the table.
    let o = gaitlab(&[
        "run",
        "--stages",
        "process,report",
        s.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0));
    let (stdout, stderr) = (
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr),
    );
    assert!(
        stderr.contains("opensim_subject01") && stderr.contains("ok in"),
        "{stderr}"
    );
    assert!(
        stdout.contains("session") && stdout.contains("1 session(s): 1 ok, 0 failed"),
        "{stdout}"
    );
}

#[test]
fn process_writes_summary_and_tables_but_no_report() {
    let root = tempfile::tempdir().unwrap();
    let out = root.path().join("out");
    let o = gaitlab(&[
        "process",
        sample_data()
            .join("sessions/opensim_subject01")
            .to_str()
            .unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let dir = out.join("opensim_subject01");
    assert!(dir.join("summary.json").is_file() && dir.join("tables/trials.csv").is_file());
    for absent in ["report.html", "figures", ".inputs-hash"] {
        assert!(!dir.join(absent).exists(), "process wrote {absent}");
    }
    assert!(!out.join("index.html").exists());
}

/// Sessions run `--jobs` at a time, each in a thread pool of its own: every session is
/// processed once, the summary lists them in folder order, and what it says of each does not
/// depend on how many ran at once (only the wall-clock seconds differ).
#[test]
fn sessions_are_reported_in_folder_order_whatever_the_number_of_jobs() {
    let out = tempfile::tempdir().unwrap();
    let run = |jobs: &str| {
        let o = gaitlab(&[
            "run",
            sample_data().to_str().unwrap(),
            "--stages",
            "process",
            "--out",
            out.path().to_str().unwrap(),
            "--json",
            "--force",
            "--jobs",
            jobs,
        ]);
        assert_eq!(
            o.status.code(),
            Some(0),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
        let mut v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        for s in v["sessions"].as_array_mut().unwrap() {
            s.as_object_mut().unwrap().remove("seconds");
        }
        v["sessions"].clone()
    };
    let one = run("1");
    let ids: Vec<&str> = one
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["id"].as_str().unwrap())
        .collect();
    assert_eq!(ids, ["S01", "S02", "S03", "opensim_subject01"]);
    assert_eq!(run("3"), one);
}
