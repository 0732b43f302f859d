//! `gaitlab filter` against SciPy (tests/data/filter_cli, made by make_reference.py).

use gaitlab_e2e::{gaitlab, repo_root};
use std::path::Path;

fn read(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    (header, rows)
}

fn max_rel_diff(a: &[Vec<f64>], b: &[Vec<f64>], col: usize) -> f64 {
    let range = b.iter().map(|r| r[col]).fold(f64::NEG_INFINITY, f64::max)
        - b.iter().map(|r| r[col]).fold(f64::INFINITY, f64::min);
    a.iter()
        .zip(b)
        .map(|(x, y)| (x[col] - y[col]).abs())
        .fold(0.0, f64::max)
        / range
}

#[test]
fn lowpass_matches_scipy_filtfilt_and_keeps_time() {
    let data = repo_root().join("tests/data/filter_cli");
    let out = tempfile::tempdir().unwrap();
    let o = out.path().join("f.csv");
    let r = gaitlab(&[
        "filter",
        data.join("input.csv").to_str().unwrap(),
        "--rate",
        "100",
        "--cutoff",
        "6",
        "--out",
        o.to_str().unwrap(),
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let (h, got) = read(&o);
    let (h2, want) = read(&data.join("expected_low6.csv"));
    assert_eq!(h, h2);
    for c in [1, 2] {
        // The acceptance bound of the Analysis issue: 1e-9 × the signal's range.
        assert!(
            max_rel_diff(&got, &want, c) < 1e-9,
            "column {c}: {}",
            max_rel_diff(&got, &want, c)
        );
    }
    let (_, input) = read(&data.join("input.csv"));
    assert!(
        got.iter().zip(&input).all(|(g, i)| g[0] == i[0]),
        "time column untouched"
    );
}

#[test]
fn bandpass_sos_on_one_column_matches_scipy_sosfiltfilt() {
    let data = repo_root().join("tests/data/filter_cli");
    let out = tempfile::tempdir().unwrap();
    let o = out.path().join("f.csv");
    let r = gaitlab(&[
        "filter",
        data.join("input.csv").to_str().unwrap(),
        "--rate",
        "100",
        "--cutoff",
        "2,20",
        "--type",
        "band",
        "--order",
        "3",
        "--sos",
        "--columns",
        "fz",
        "--out",
        o.to_str().unwrap(),
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let (_, got) = read(&o);
    let (_, want) = read(&data.join("expected_band_sos.csv"));
    assert!(max_rel_diff(&got, &want, 2) < 1e-9);
    assert!(
        got.iter().zip(&want).all(|(g, w)| g[1] == w[1]),
        "unselected column copied"
    );
}

#[test]
fn bad_input_names_file_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("in.csv");
    std::fs::write(&f, "time,a\n0,1\n0.01,x\n").unwrap();
    let o = dir.path().join("o.csv");
    let r = gaitlab(&[
        "filter",
        f.to_str().unwrap(),
        "--rate",
        "100",
        "--cutoff",
        "6",
        "--out",
        o.to_str().unwrap(),
    ]);
    assert_eq!(r.status.code(), Some(1));
    let e = String::from_utf8_lossy(&r.stderr);
    assert!(
        e.contains("line 3") && e.contains("\"a\"") && e.contains("\"x\""),
        "{e}"
    );
    assert!(!o.exists(), "no half-written output");
    let r = gaitlab(&[
        "filter",
        f.to_str().unwrap(),
        "--rate",
        "100",
        "--cutoff",
        "60",
        "--out",
        o.to_str().unwrap(),
    ]);
    assert_eq!(r.status.code(), Some(1), "cut-off above Nyquist");
    let r = gaitlab(&[
        "filter",
        f.to_str().unwrap(),
        "--rate",
        "100",
        "--cutoff",
        "6",
        "--out",
        f.to_str().unwrap(),
    ]);
    assert!(String::from_utf8_lossy(&r.stderr).contains("never changes an input file"));
}
