//! End-to-end command benchmarks (docs/PERFORMANCE.md): the release binary run as a user runs
//! it. `cargo bench -p gaitlab --bench commands`.
//!
//! - `filter_csv_1e6_rows`: `gaitlab filter` on a 10⁶-row, 3-column CSV (the Analysis issue's
//!   target: at most half the time of numpy loadtxt + scipy filtfilt + savetxt);
//! - `process_one_session`: `gaitlab process` of one bundled 5-trial session (target < 1 s);
//! - `run_all_sample_data`: `gaitlab run sample_data --force` (process + report of every bundled
//!   session; the Reports issue's target without fitting: ≤ 10 s);
//! - `fit_model_session`: `gaitlab fit` of the round trip's model session (the session of
//!   tests/data/fit/w70_gait.json, written once; the Subject-fitting issue's target: one
//!   subject's fit ≤ 3 min on 2 cores);
//! - `design_compliant_from_default_guess`: `gaitlab gait design` of the compliant-touchdown
//!   model from its default guess with fit/models/compliant_design.toml (the Gait-design
//!   issue's target: from the default guess ≤ 2 min on 2 cores).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

fn main() {
    divan::main();
}

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_gaitlab")
}

/// The 10⁶-row input, written once per benchmark run (the same formula as
/// docs/perf/filter_numpy.py uses, so both tools read the same numbers).
fn big_csv() -> &'static Path {
    static DIR: OnceLock<(tempfile::TempDir, PathBuf)> = OnceLock::new();
    &DIR.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("big.csv");
        let mut s = String::with_capacity(60_000_000);
        s.push_str("time,a,b\n");
        for i in 0..1_000_000u32 {
            let t = f64::from(i) / 1000.0;
            let a = (t * 3.0).sin() * 100.0 + (t * 91.0).sin();
            let b = (t * 0.7).cos() * 50.0 + (t * 211.0).cos() * 2.0;
            s.push_str(&format!("{t},{a},{b}\n"));
        }
        std::fs::write(&path, s).unwrap();
        (dir, path)
    })
    .1
}

#[divan::bench(sample_count = 5)]
fn filter_csv_1e6_rows(b: divan::Bencher) {
    let input = big_csv();
    let out = input.with_file_name("out.csv");
    b.bench(|| {
        let st = Command::new(bin())
            .args([
                "filter",
                input.to_str().unwrap(),
                "--rate",
                "1000",
                "--cutoff",
                "6",
                "--out",
                out.to_str().unwrap(),
            ])
            .status()
            .unwrap();
        assert!(st.success());
    });
}

#[divan::bench(sample_count = 10)]
fn process_one_session(b: divan::Bencher) {
    let session = Path::new(env!("CARGO_MANIFEST_DIR")).join("../sample_data/sessions/S01");
    let out = tempfile::tempdir().unwrap();
    b.bench(|| {
        let st = Command::new(bin())
            .args([
                "process",
                session.to_str().unwrap(),
                "--out",
                out.path().to_str().unwrap(),
            ])
            .stdout(std::process::Stdio::null())
            .status()
            .unwrap();
        assert!(st.success());
    });
}

/// `gaitlab run` on all of sample_data without fitting (issue #4: ≤ 10 s).
#[divan::bench(sample_count = 5)]
fn run_all_sample_data(b: divan::Bencher) {
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("../sample_data");
    run_sessions(b, &[data], "process,report");
}

/// `gaitlab run` through every stage on all of sample_data (issue #4: ≤ 5 min).
#[divan::bench(sample_count = 1, sample_size = 1)]
fn run_all_sample_data_with_fitting(b: divan::Bencher) {
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("../sample_data");
    run_sessions(b, &[data], "process,fit,export,report");
}

fn run_sessions(b: divan::Bencher, folders: &[PathBuf], stages: &str) {
    let out = tempfile::tempdir().unwrap();
    b.bench(|| {
        let st = Command::new(bin())
            .arg("run")
            .args(folders)
            .args(["--stages", stages, "--out"])
            .arg(out.path())
            .args(["--force", "--quiet"])
            .status()
            .unwrap();
        assert!(st.success());
    });
}

/// `gaitlab fit` on one bundled subject (issue #3: ≤ 3 min on 2 cores): the synthetic ones and
/// the real one.
#[divan::bench(
    args = ["S01", "S02", "S03", "opensim_subject01"],
    sample_count = 1,
    sample_size = 1
)]
fn fit_bundled_subject(b: divan::Bencher, id: &str) {
    let session = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../sample_data/sessions")
        .join(id);
    fit_session(b, &session);
}

/// The round trip's model session (tests/data/fit/w70_gait.json walked by `sample-data
/// --from-gait`), written once per benchmark run.
fn model_session() -> &'static Path {
    static DIR: OnceLock<(tempfile::TempDir, PathBuf)> = OnceLock::new();
    &DIR.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let gait = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/data/fit/w70_gait.json");
        let st = Command::new(bin())
            .args([
                "sample-data",
                "--from-gait",
                gait.to_str().unwrap(),
                "--height-m",
                "1.75",
            ])
            .args(["--id", "W70", "--out", dir.path().to_str().unwrap()])
            .stdout(std::process::Stdio::null())
            .status()
            .unwrap();
        assert!(st.success());
        let session = dir.path().join("W70");
        (dir, session)
    })
    .1
}

#[divan::bench(sample_count = 2, sample_size = 1)]
fn fit_model_session(b: divan::Bencher) {
    fit_session(b, model_session());
}

/// `gaitlab fit SESSION` per sample, into a fresh output folder.
fn fit_session(b: divan::Bencher, session: &Path) {
    let out = tempfile::tempdir().unwrap();
    b.bench(|| {
        let st = Command::new(bin())
            .args(["fit", session.to_str().unwrap(), "--quiet", "--out"])
            .arg(out.path().join("fit"))
            .status()
            .unwrap();
        assert!(st.success());
    });
}

#[divan::bench(sample_count = 2)]
fn design_compliant_from_default_guess(b: divan::Bencher) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let model = root.join("fit/models/thesis_table1_compliant.toml");
    let settings = root.join("fit/models/compliant_design.toml");
    let out = tempfile::tempdir().unwrap();
    let gait = out.path().join("gait.json");
    b.bench(|| {
        let st = Command::new(bin())
            .args([
                "gait",
                "design",
                "--quiet",
                "--model",
                model.to_str().unwrap(),
                "--settings",
                settings.to_str().unwrap(),
                "--free-step-length",
                "--out",
                gait.to_str().unwrap(),
            ])
            .stdout(std::process::Stdio::null())
            .status()
            .unwrap();
        assert!(st.success());
    });
}
