//! The session loader: every problem reported at once, each naming its file and field.

use gaitlab_ingest::session::{BeltSpeed, TrialMode, discover_sessions, load_session};
use gaitlab_ingest::trial::Side;
use std::fs;
use std::path::Path;

const GOOD: &str = r#"
format_version = 1

[subject]
id = "P01"
body_mass_kg = 64.5
height_m = 1.72
age_years = 28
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
hip = "LHJC"
knee = "LKNE"
ankle = "LANK"
heel = "LHEE"
toe = "LTOE"

[lab.markers.right]
pelvis = "RASI"
hip = "RHJC"
knee = "RKNE"
ankle = "RANK"
heel = "RHEE"
toe = "RTOE"

[[trials]]
name = "Baseline"
mode = "normal"
belt_speed_m_s = 1.0
files = ["Baseline.c3d"]

[[trials]]
name = "PA"
mode = "pushoff-adaptive"
belt_speed_channel = "belt_speed"
files = ["PA.trc", "PA_forces.csv.gz"]
"#;

/// A session folder holding `toml` and empty trial files with the given names.
fn session(toml: &str, files: &[&str]) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    fs::write(dir.path().join("session.toml"), toml).unwrap();
    for f in files {
        fs::write(dir.path().join(f), b"").unwrap();
    }
    dir
}

fn problems(dir: &Path) -> Vec<(String, String)> {
    let err = load_session(dir).expect_err("the session should be rejected");
    err.problems
        .iter()
        .map(|p| {
            assert_eq!(
                p.file,
                dir.join("session.toml"),
                "every problem names the file"
            );
            (p.field.clone(), p.message.clone())
        })
        .collect()
}

fn has(problems: &[(String, String)], field: &str, words: &str) -> bool {
    problems
        .iter()
        .any(|(f, m)| f == field && m.contains(words))
}

// The PA trial uses a force CSV, which carries no plate geometry: the good session gives it.
fn good_with_geometry() -> String {
    GOOD.replace(
        "number = 1\nside = \"left\"",
        "number = 1\nside = \"left\"\ncorners_m = [[1.8, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, -0.5, 0.0], [1.8, -0.5, 0.0]]\norigin_m = [0.0, 0.0, 0.04]",
    )
    .replace(
        "number = 2\nside = \"right\"",
        "number = 2\nside = \"right\"\ncorners_m = [[1.8, 0.5, 0.0], [0.0, 0.5, 0.0], [0.0, 0.0, 0.0], [1.8, 0.0, 0.0]]\norigin_m = [0.0, 0.0, 0.04]",
    )
}

#[test]
fn accepts_a_good_session() {
    let d = session(
        &good_with_geometry(),
        &["Baseline.c3d", "PA.trc", "PA_forces.csv.gz"],
    );
    let s = load_session(d.path()).unwrap();
    assert_eq!(s.id(), "P01");
    assert_eq!(s.config.subject.body_mass_kg, 64.5);
    assert_eq!(s.config.subject.pushoff_side, Side::Right);
    assert_eq!(s.config.lab.axes.to_lab([1.0, 2.0, 3.0]), [1.0, 3.0, -2.0]);
    assert_eq!(s.config.lab.markers[&Side::Left].hip, "LHJC");
    assert_eq!(s.config.trials[1].mode, TrialMode::PushoffAdaptive);
    assert_eq!(
        s.config.trials[0].belt_speed,
        BeltSpeed::Constant {
            belt_speed_m_s: 1.0
        }
    );
    assert_eq!(
        s.config.trials[1].belt_speed,
        BeltSpeed::Channel {
            belt_speed_channel: "belt_speed".into()
        }
    );
    assert_eq!(s.config.lab.plates[0].origin_m, Some([0.0, 0.0, 0.04]));
}

#[test]
fn config_round_trips_through_toml() {
    let d = session(
        &good_with_geometry(),
        &["Baseline.c3d", "PA.trc", "PA_forces.csv.gz"],
    );
    let s = load_session(d.path()).unwrap();
    let text = toml::to_string(&s.config).unwrap();
    let d2 = session(&text, &["Baseline.c3d", "PA.trc", "PA_forces.csv.gz"]);
    assert_eq!(load_session(d2.path()).unwrap().config, s.config);
}

#[test]
fn angle_channel_mapping_is_optional_and_checked() {
    let with = good_with_geometry().replace(
        "[lab.markers.right]",
        "[lab.angles.left]\nhip = \"LHipAngles\"\nknee = \"LKneeAngles\"\n\n[lab.markers.right]",
    );
    let d = session(&with, &["Baseline.c3d", "PA.trc", "PA_forces.csv.gz"]);
    let s = load_session(d.path()).unwrap();
    let a = s.config.lab.angles.unwrap();
    assert_eq!(a[&Side::Left].knee.as_deref(), Some("LKneeAngles"));
    assert_eq!(a[&Side::Left].ankle, None);
    let bad = with.replace("knee = \"LKneeAngles\"", "kneee = \"LKneeAngles\"");
    let d = session(&bad, &["Baseline.c3d", "PA.trc", "PA_forces.csv.gz"]);
    assert!(has(
        &problems(d.path()),
        "lab.angles.left.kneee",
        "unknown field"
    ));
}

#[test]
fn missing_session_toml() {
    let d = tempfile::tempdir().unwrap();
    let e = load_session(d.path()).unwrap_err();
    assert_eq!(e.problems.len(), 1);
    assert!(e.problems[0].message.contains("missing"), "{e}");
    assert!(e.to_string().contains("session.toml"));
}

#[test]
fn trial_file_that_does_not_exist() {
    let d = session(&good_with_geometry(), &["Baseline.c3d", "PA.trc"]);
    let p = problems(d.path());
    assert!(has(&p, "trials[1].files[1]", "does not exist"), "{p:?}");
    assert_eq!(p.len(), 1, "{p:?}");
}

#[test]
fn zero_or_negative_mass() {
    for bad in ["0", "-70.0"] {
        let d = session(
            &good_with_geometry().replace("64.5", bad),
            &["Baseline.c3d", "PA.trc", "PA_forces.csv.gz"],
        );
        let p = problems(d.path());
        assert!(
            has(&p, "subject.body_mass_kg", "greater than zero"),
            "{p:?}"
        );
    }
}

#[test]
fn unknown_side() {
    let d = session(
        &good_with_geometry().replace("side = \"left\"", "side = \"middle\""),
        &["Baseline.c3d", "PA.trc", "PA_forces.csv.gz"],
    );
    let p = problems(d.path());
    assert!(has(&p, "lab.plates[0].side", "unknown side"), "{p:?}");
    let d = session(
        &good_with_geometry().replace("pushoff_side = \"right\"", "pushoff_side = \"both\""),
        &["Baseline.c3d", "PA.trc", "PA_forces.csv.gz"],
    );
    assert!(has(
        &problems(d.path()),
        "subject.pushoff_side",
        "unknown side"
    ));
}

#[test]
fn missing_marker_mapping() {
    let d = session(
        &good_with_geometry().replace("knee = \"RKNE\"\n", ""),
        &["Baseline.c3d", "PA.trc", "PA_forces.csv.gz"],
    );
    let p = problems(d.path());
    assert!(has(&p, "lab.markers.right.knee", "missing"), "{p:?}");
    let no_left = good_with_geometry().replace("[lab.markers.left]", "[lab.markers.unused]");
    let d = session(&no_left, &["Baseline.c3d", "PA.trc", "PA_forces.csv.gz"]);
    let p = problems(d.path());
    assert!(has(&p, "lab.markers.left", "missing"), "{p:?}");
    assert!(has(&p, "lab.markers.unused", "unknown field"), "{p:?}");
}

#[test]
fn duplicate_trial_names() {
    let d = session(
        &good_with_geometry().replace("name = \"PA\"", "name = \"baseline\""),
        &["Baseline.c3d", "PA.trc", "PA_forces.csv.gz"],
    );
    assert!(has(
        &problems(d.path()),
        "trials[1].name",
        "duplicate trial name"
    ));
}

#[test]
fn unknown_trial_mode() {
    let d = session(
        &good_with_geometry().replace("mode = \"normal\"", "mode = \"fast\""),
        &["Baseline.c3d", "PA.trc", "PA_forces.csv.gz"],
    );
    assert!(has(
        &problems(d.path()),
        "trials[0].mode",
        "unknown trial mode \"fast\""
    ));
}

#[test]
fn every_problem_is_reported_at_once() {
    let bad = good_with_geometry()
        .replace("64.5", "-1")
        .replace("mode = \"normal\"", "mode = \"sprint\"")
        .replace("height_m = 1.72", "height_m = 172")
        .replace("belt_speed_m_s = 1.0", "belt_speed_m_s = 1.0\nspeeed = 2")
        .replace("y = \"+Z\"", "y = \"+Q\"");
    let d = session(&bad, &["PA.trc", "PA_forces.csv.gz"]);
    let p = problems(d.path());
    for (field, words) in [
        ("subject.body_mass_kg", "greater than zero"),
        ("subject.height_m", "cm"),
        ("trials[0].mode", "unknown trial mode"),
        ("trials[0].speeed", "unknown field"),
        ("trials[0].files[0]", "does not exist"),
        ("lab.axes.y", "signed file axis"),
    ] {
        assert!(has(&p, field, words), "expected {field}: {words} in {p:?}");
    }
}

#[test]
fn force_csv_needs_plate_geometry_and_combinations_are_checked() {
    let d = session(GOOD, &["Baseline.c3d", "PA.trc", "PA_forces.csv.gz"]);
    let p = problems(d.path());
    assert!(
        has(&p, "lab.plates[0].corners_m", "carries no plate geometry"),
        "{p:?}"
    );
    let two_c3d =
        good_with_geometry().replace("[\"Baseline.c3d\"]", "[\"Baseline.c3d\", \"PA.trc\"]");
    let d = session(&two_c3d, &["Baseline.c3d", "PA.trc", "PA_forces.csv.gz"]);
    assert!(has(
        &problems(d.path()),
        "trials[0].files",
        "unsupported combination"
    ));
}

#[test]
fn belt_speed_is_required_once() {
    let d = session(
        &good_with_geometry().replace("belt_speed_m_s = 1.0\n", ""),
        &["Baseline.c3d", "PA.trc", "PA_forces.csv.gz"],
    );
    assert!(has(&problems(d.path()), "trials[0]", "missing belt speed"));
    let both = good_with_geometry().replace(
        "belt_speed_m_s = 1.0",
        "belt_speed_m_s = 1.0\nbelt_speed_channel = \"v\"",
    );
    let d = session(&both, &["Baseline.c3d", "PA.trc", "PA_forces.csv.gz"]);
    assert!(has(&problems(d.path()), "trials[0]", "not both"));
}

#[test]
fn invalid_toml_names_the_line() {
    let d = session("format_version = 1\n[subject\n", &[]);
    let e = load_session(d.path()).unwrap_err();
    assert!(
        e.problems[0].message.contains("not valid TOML")
            && e.problems[0].message.contains("line 2"),
        "{e}"
    );
}

#[test]
fn discovery_finds_nested_sessions_sorted() {
    let root = tempfile::tempdir().unwrap();
    for id in ["b", "a/inner"] {
        let d = root.path().join(id);
        fs::create_dir_all(&d).unwrap();
        fs::write(d.join("session.toml"), GOOD).unwrap();
    }
    fs::create_dir_all(root.path().join("empty")).unwrap();
    let found = discover_sessions(&[root.path().to_path_buf()]).unwrap();
    assert_eq!(
        found,
        vec![root.path().join("a/inner"), root.path().join("b")]
    );
    let err = discover_sessions(&[root.path().join("empty")]).unwrap_err();
    assert!(err.contains("no session folder"), "{err}");
    assert!(
        discover_sessions(&[root.path().join("nope")])
            .unwrap_err()
            .contains("does not exist")
    );
}
