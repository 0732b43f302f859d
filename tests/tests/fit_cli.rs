//! `gaitlab fit`: bad input is refused with a message naming what is wrong, exit 1, nothing
//! written. (The fit itself: fit/src/subject/model_fit.rs; an end-to-end round trip waits for
//! the fit to converge reliably, issue #3.)

use gaitlab_e2e::{gaitlab, repo_root};

fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn an_unknown_trial_is_refused_naming_the_trials_there_are() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("fit");
    let s01 = repo_root().join("sample_data/sessions/S01");
    let o = gaitlab(&[
        "fit",
        s01.to_str().unwrap(),
        "--trial",
        "Nope",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("session.toml") && e.contains("no trial named `Nope`"),
        "{e}"
    );
    assert!(e.contains("Baseline") && e.contains("--trial"), "{e}");
    assert!(!out.exists(), "nothing is written");
}

#[test]
fn an_output_inside_the_session_is_refused() {
    let d = tempfile::tempdir().unwrap();
    let session = d.path().join("S01");
    // a copy, so a failure could never write into the bundled data
    std::fs::create_dir(&session).unwrap();
    for e in std::fs::read_dir(repo_root().join("sample_data/sessions/S01")).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), session.join(e.file_name())).unwrap();
    }
    let out = session.join("fit");
    let o = gaitlab(&[
        "fit",
        session.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("inside the session folder"),
        "{}",
        stderr(&o)
    );
    assert!(!out.exists());
}

#[test]
fn a_missing_session_is_refused() {
    let d = tempfile::tempdir().unwrap();
    let o = gaitlab(&[
        "fit",
        d.path().join("nowhere").to_str().unwrap(),
        "--out",
        d.path().join("fit").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("nowhere"), "{}", stderr(&o));
}
