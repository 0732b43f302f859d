//! `gaitlab gait design|show` through the binary. `show` runs on the reference gait G3 solved
//! in-test (`solve_gait` at the prototype's rules), so the figures and the summary are checked
//! against a gait computed independently of the command; `design` is run for one SQP
//! iteration from the default guess, which cannot reach feasibility (violations of order 1),
//! to check the infeasible path: exit code 2, the violated constraints on stderr, no gait.json.

use gaitlab_e2e::{gaitlab, repo_root};
use gaitlab_fit::gait::{Gait, reference_gait};
use serde_json::Value;
use std::path::Path;

fn g3() -> Gait {
    reference_gait().expect("G3 has a fixed point")
}

fn read_json(p: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// Decodes a PNG: its size and whether any pixel has the given RGB colour.
fn png_info(p: &Path, rgb: [u8; 3]) -> (u32, u32, bool) {
    let f = std::fs::File::open(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    let mut r = png::Decoder::new(std::io::BufReader::new(f))
        .read_info()
        .unwrap();
    let mut buf = vec![0; r.output_buffer_size()];
    let info = r.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    let has = buf[..info.buffer_size()].chunks(3).any(|px| px == rgb);
    (info.width, info.height, has)
}

/// serde_json's default float parser is within an ulp or so of the printed shortest
/// round-trip form; 1e-12 relative is far below any figure-relevant difference.
fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * b.abs().max(1.0)
}

/// docs/outputs.md from the `gait design` section through the end of the `gait show` one.
fn gait_docs() -> String {
    let doc = std::fs::read_to_string(repo_root().join("docs/outputs.md")).unwrap();
    let start = doc
        .find("## `gaitlab gait design")
        .expect("a gait design section");
    let show = doc[start..]
        .find("## `gaitlab gait show")
        .map(|i| start + i)
        .expect("a gait show section");
    let end = doc[show + 3..]
        .find("\n## ")
        .map_or(doc.len(), |e| show + 3 + e);
    doc[start..end].to_string()
}

/// Every object key of `v`, recursively.
fn keys(v: &Value, out: &mut Vec<String>) {
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                out.push(k.clone());
                keys(x, out);
            }
        }
        Value::Array(a) => a.iter().for_each(|x| keys(x, out)),
        _ => {}
    }
}

fn assert_documented(what: &str, v: &Value) {
    let doc = gait_docs();
    let mut ks = Vec::new();
    keys(v, &mut ks);
    for k in ks {
        assert!(
            doc.contains(&format!("`{k}`")) || doc.contains(&format!("`{k}[]`")),
            "{what}: field `{k}` is not documented in docs/outputs.md's gait sections"
        );
    }
}

const BLUE: [u8; 3] = [0, 114, 178];

#[test]
fn show_draws_figure_8_the_grf_and_a_summary_of_the_gait() {
    let d = tempfile::tempdir().unwrap();
    let g = g3();
    let gp = d.path().join("g3.json");
    std::fs::write(&gp, g.to_json()).unwrap();
    let out = d.path().join("show");
    let o = gaitlab(&[
        "gait",
        "show",
        gp.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // 1100 × 800 and 1100 × 720 logical pixels at the 2× scale of every figure
    assert_eq!(
        png_info(&out.join("gait_cycle.png"), BLUE),
        (2200, 1600, true)
    );
    assert_eq!(
        png_info(&out.join("gait_grf.png"), BLUE),
        (2200, 1440, true)
    );

    let s = read_json(&out.join("gait_summary.json"));
    assert_documented("gait_summary.json", &s);
    let mut gait_json: Value = serde_json::from_str(&g.to_json()).unwrap();
    gait_json["provenance"] = Value::Null;
    assert_documented("gait.json", &gait_json);
    let m = serde_json::to_value(g.metrics).unwrap();
    for (k, v) in m.as_object().unwrap() {
        match v {
            Value::Object(inner) => {
                for (k2, v2) in inner {
                    let got = s["metrics"][k][k2].as_f64().unwrap();
                    assert!(close(got, v2.as_f64().unwrap()), "{k}.{k2}: {got} vs {v2}");
                }
            }
            Value::Number(n) if n.is_u64() => assert_eq!(&s["metrics"][k], v, "{k}"),
            _ => {
                let got = s["metrics"][k].as_f64().unwrap();
                assert!(close(got, v.as_f64().unwrap()), "{k}: {got} vs {v}");
            }
        }
    }
    assert!(close(
        s["spectral_radius"].as_f64().unwrap(),
        g.spectral_radius
    ));
    assert!(close(
        s["fixed_point_residual"].as_f64().unwrap(),
        g.fixed_point_residual
    ));
    assert!(close(s["cost"].as_f64().unwrap(), g.cost));
    assert_eq!(s["gait_sha256"].as_str().unwrap().len(), 64);

    // the event lines: AS lasts the assisted leg's swing, US the unassisted leg's, and the
    // cycle is the gait's (stance = cycle − swing, metrics.rs)
    let ev: Vec<(String, f64)> = s["events"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| {
            (
                e["event"].as_str().unwrap().to_string(),
                e["t_s"].as_f64().unwrap(),
            )
        })
        .collect();
    let names: Vec<&str> = ev.iter().map(|e| e.0.as_str()).collect();
    assert_eq!(names, ["AL", "AI", "UL", "UI", "AL"]);
    let m = &g.metrics;
    let cycle = m.cycle_time_s;
    assert_eq!(ev[0].1, 0.0);
    assert!(close(ev[4].1, cycle));
    let swing_a = cycle * (1.0 - m.stance_pct_assisted / 100.0);
    let swing_u = cycle * (1.0 - m.stance_pct_unassisted / 100.0);
    assert!(
        (ev[1].1 - swing_a).abs() < 1e-12,
        "AI {} vs {swing_a}",
        ev[1].1
    );
    assert!((ev[3].1 - ev[2].1 - swing_u).abs() < 1e-12);
    assert!(ev.windows(2).all(|w| w[0].1 < w[1].1), "{ev:?}");

    // Table 2 of the thesis, with (gait − Table 2) / Table 2
    let t2 = s["table2"].as_array().unwrap();
    let expected = [
        ("speed_m_s", g.metrics.speed_m_s, 0.865),
        ("step_length_m", g.metrics.step_length_m, 0.5),
        ("cadence_steps_min", g.metrics.cadence_steps_min, 101.5),
        ("stance_pct", g.metrics.stance_pct, 63.0),
        ("peak_hip_deg", g.metrics.peak_hip_deg, 32.7),
        ("peak_knee_deg", g.metrics.peak_knee_deg, 62.2),
    ];
    assert_eq!(t2.len(), expected.len());
    for (row, (name, value, table)) in t2.iter().zip(expected) {
        assert_eq!(row["metric"], name);
        assert!(close(row["gait"].as_f64().unwrap(), value), "{name}");
        assert_eq!(row["table2"].as_f64().unwrap(), table, "{name}");
        let rel = row["relative_difference"].as_f64().unwrap();
        assert!(close(rel, (value - table) / table), "{name}: {rel}");
    }
    let figs = s["figures"].as_array().unwrap();
    assert_eq!(figs[0]["file"], "gait_cycle.png");
    assert!(figs[0]["caption"].as_str().unwrap().contains("N·m"));
    assert_eq!(figs[1]["file"], "gait_grf.png");
    assert!(
        figs[1]["caption"]
            .as_str()
            .unwrap()
            .contains("body weights")
    );
    // no temporary files left behind
    let mut names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(
        names,
        ["gait_cycle.png", "gait_grf.png", "gait_summary.json"]
    );
}

#[test]
fn design_that_stops_infeasible_exits_2_lists_the_violations_and_writes_no_gait() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("gait.json");
    let report = d.path().join("infeasible.json");
    // one SQP iteration from `from` (the default guess without), reported to `report`
    let one_iteration = |from: &[&str], report: &Path| {
        let mut args = vec!["gait", "design"];
        args.extend_from_slice(from);
        args.extend([
            "--max-iterations",
            "1",
            "--jobs",
            "2",
            "--quiet",
            "--report",
            report.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        gaitlab(&args)
    };
    let o = one_iteration(&[], &report);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(!out.exists(), "an infeasible design must not write --out");
    assert!(err.contains("no feasible gait"), "{err}");
    assert!(err.contains("violated constraints"), "{err}");
    // the listed violations, largest first
    let listed: Vec<f64> = err
        .lines()
        .filter_map(|l| l.split("violation ").nth(1))
        .filter_map(|r| r.split_whitespace().next()?.parse().ok())
        .collect();
    assert!(!listed.is_empty(), "{err}");
    assert!(listed.windows(2).all(|w| w[0] >= w[1]), "{listed:?}");

    let r = read_json(&report);
    assert_documented("the infeasibility report", &r);
    assert_eq!(r["outcome"], "infeasible");
    assert_eq!(r["status"], "max_iterations");
    assert_eq!(r["z"].as_array().unwrap().len(), 17);
    // the log the progress bar saw: one iteration (the stability phase only starts from a
    // feasible point)
    let log = r["iteration_log"].as_array().unwrap();
    assert_eq!(r["sqp"]["iterations"], log.len());
    assert_eq!(r["sqp"]["solves"], 1);
    assert_eq!(log.len(), 1);
    assert_eq!(log[0]["iteration"], 0);
    assert!(log[0]["violation"].as_f64().unwrap() > 1e-6);
    let cons = r["constraints"].as_array().unwrap();
    // speed + step length (fixed by default) equalities (periodicity holds by construction in
    // the reduced-space design) + 20 inequalities
    assert_eq!(cons.len(), 22);
    assert!(
        cons.iter()
            .all(|c| !c["name"].as_str().unwrap().starts_with("periodicity"))
    );
    let worst = cons
        .iter()
        .map(|c| c["violation"].as_f64().unwrap())
        .fold(0.0, f64::max);
    assert!(close(worst, r["largest_violation"].as_f64().unwrap()));
    assert!(close(worst, listed[0]) || (worst - listed[0]).abs() < 1e-3 * worst);

    // the report resumes: `--from` it starts at its last point, with its model and gains, so
    // the new run's first iterate has the report's violation
    assert_eq!(r["gains"]["epsilon"], 0.1);
    let report2 = d.path().join("infeasible2.json");
    let o = one_iteration(&["--from", report.to_str().unwrap()], &report2);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    let r2 = read_json(&report2);
    assert_eq!(r2["start"]["kind"], "from_report");
    assert_eq!(r2["model"], r["model"]);
    let first = r2["iteration_log"][0]["violation"].as_f64().unwrap();
    assert!(
        (first - worst).abs() <= 1e-9 * worst,
        "resumed at violation {first}, the report stopped at {worst}"
    );
    // a report without its point is refused by name
    let mut bare = r.clone();
    bare.as_object_mut().unwrap().remove("gains");
    std::fs::write(&report2, bare.to_string()).unwrap();
    let o = gaitlab(&[
        "gait",
        "design",
        "--from",
        report2.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("infeasible2.json") && err.contains("gains"),
        "{err}"
    );
}

#[test]
fn bad_inputs_exit_1_naming_the_file_and_field() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("gait.json");
    let outs = out.to_str().unwrap();
    let missing = d.path().join("no_such_model.toml");
    let o = gaitlab(&[
        "gait",
        "design",
        "--model",
        missing.to_str().unwrap(),
        "--out",
        outs,
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("no_such_model.toml"), "{err}");

    // a settings file refused: exit 1, the message naming the file
    let settings = d.path().join("design.toml");
    let refused = |text: &str| -> String {
        std::fs::write(&settings, text).unwrap();
        let o = gaitlab(&[
            "gait",
            "design",
            "--settings",
            settings.to_str().unwrap(),
            "--out",
            outs,
        ]);
        let err = String::from_utf8_lossy(&o.stderr).into_owned();
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert!(err.contains("design.toml"), "{err}");
        err
    };
    let err = refused("speed_m_s = 0.8\nstep_lenght_m = 0.5\n");
    assert!(err.contains("step_lenght_m"), "{err}");
    let err = refused("[slow_progress]\nwindow = 0\nmin_decrease = 0.01\nmax_violation = 1e-6\n");
    assert!(
        err.contains("slow_progress") && err.contains("window ≥ 1"),
        "{err}"
    );

    let bad_gait = d.path().join("bad.json");
    std::fs::write(&bad_gait, "{\"format_version\": 1}\n").unwrap();
    let o = gaitlab(&[
        "gait",
        "show",
        bad_gait.to_str().unwrap(),
        "--out",
        d.path().join("fig").to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("bad.json") && err.contains("line 1"), "{err}");
    assert!(!out.exists() && !d.path().join("fig").exists());
}

#[test]
fn outputs_never_go_into_a_session_folder_or_over_the_start_gait() {
    let d = tempfile::tempdir().unwrap();
    let session = d.path().join("S01");
    std::fs::create_dir_all(&session).unwrap();
    std::fs::write(session.join("session.toml"), "").unwrap();
    let inside = session.join("gait.json");
    let o = gaitlab(&["gait", "design", "--out", inside.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("session folder"), "{err}");
    assert!(!inside.exists());

    let gp = d.path().join("g3.json");
    std::fs::write(&gp, g3().to_json()).unwrap();
    let before = std::fs::read(&gp).unwrap();
    let o = gaitlab(&[
        "gait",
        "design",
        "--from",
        gp.to_str().unwrap(),
        "--out",
        gp.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("overwrite the --from gait"), "{err}");
    assert_eq!(std::fs::read(&gp).unwrap(), before);

    let o = gaitlab(&[
        "gait",
        "show",
        gp.to_str().unwrap(),
        "--out",
        session.join("figs").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(!session.join("figs").exists());
}

/// The Gait-design issue's first acceptance line on its modelling alternative: with the
/// compliant touchdown (fit/models/thesis_table1_compliant.toml, Table 1 otherwise), `gait
/// design` converges from the model's documented default guess
/// (fit/models/compliant_start_096.json: unstable, |u| up to 243 N m, the assisted foot under
/// the ground in mid-swing) with the documented settings (fit/models/compliant_design.toml) to a
/// gait near Table 2. Checked from the written file by gaitlab_fit alone — a fresh Newton
/// solve of the fixed point and a fresh Jacobian, with the contact checks on: periodic to 1e-9,
/// spectral radius within the design's bound 0.98 (< 1), every torque within 100 N m, two
/// vertical-GRF humps on each side, and speed, step, cadence, stance, hip and knee within the
/// issue's tolerances of Table 2 (5 %, 15 %, 15 %, 15 %, 25 %, 25 %): gait (8) of
/// docs/RESULTS.md, whose cadence (+14.6 %) is the closest to its tolerance. About 25 s on two
/// cores (docs/PERFORMANCE.md).
#[test]
fn the_compliant_model_designs_a_stable_table_2_gait_from_its_default_guess() {
    use gaitlab_fit::biped::TouchdownModel;
    use gaitlab_fit::gait::design::table2;
    use gaitlab_fit::gait::evaluate_frozen;
    use gaitlab_fit::poincare::NewtonOptions;
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("gait.json");
    let root = repo_root();
    let model = root.join("fit/models/thesis_table1_compliant.toml");
    let settings = root.join("fit/models/compliant_design.toml");
    let o = gaitlab(&[
        "gait",
        "design",
        "--model",
        model.to_str().unwrap(),
        "--settings",
        settings.to_str().unwrap(),
        "--free-step-length",
        "--jobs",
        "2",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{err}");
    let g = Gait::load(&out).unwrap();
    assert_eq!(g.model.touchdown, TouchdownModel::Compliant);
    assert!(g.contact_checks);
    assert_eq!(g.provenance["start"]["kind"], "default_guess");
    assert!(
        g.provenance["start"]["description"]
            .as_str()
            .unwrap()
            .contains("compliant_start_096.json")
    );
    let again = evaluate_frozen(
        g.model,
        g.coordination.clone(),
        g.fixed_point,
        g.run_options(),
        &NewtonOptions::default(),
    )
    .unwrap();
    assert!(
        again.fixed_point_residual <= 1e-9,
        "{}",
        again.fixed_point_residual
    );
    // the bound is ρ ≤ 0.98 (compliant_design.toml); the FD Jacobian is good to ~1e-6 and the
    // design accepts violations up to 1e-6 before the polish
    assert!(
        again.spectral_radius <= 0.98 + 1e-4,
        "{}",
        again.spectral_radius
    );
    let m = &again.metrics;
    let within = |v: f64, target: f64, tol: f64| ((v - target) / target).abs() <= tol;
    // the speed is an equality (accepted to 1e-6 of its scale, then moved by the polish)
    assert!((m.speed_m_s - 0.865).abs() < 5e-4, "{}", m.speed_m_s);
    assert!(
        within(m.step_length_m, table2::STEP_LENGTH_M, 0.15),
        "{m:?}"
    );
    assert!(
        within(m.cadence_steps_min, table2::CADENCE_STEPS_MIN, 0.15),
        "{m:?}"
    );
    assert!(within(m.stance_pct, table2::STANCE_PCT, 0.15), "{m:?}");
    assert!(within(m.peak_hip_deg, table2::PEAK_HIP_DEG, 0.25), "{m:?}");
    assert!(
        within(m.peak_knee_deg, table2::PEAK_KNEE_DEG, 0.25),
        "{m:?}"
    );
    assert!(m.peak_torque.max() <= 100.0, "{:?}", m.peak_torque);
    assert_eq!(
        (
            m.vertical_grf_peaks_assisted,
            m.vertical_grf_peaks_unassisted
        ),
        (2, 2)
    );
}
