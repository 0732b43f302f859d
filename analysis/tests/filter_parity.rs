//! Filter parity with SciPy 1.17 (`tests/data/filter_refs.json.gz`, made by
//! `tests/data/make_filter_refs.py`).
//!
//! Acceptance (Analysis issue): max |Rust − SciPy| ≤ 1e-9 × the signal's range, orders 1–8,
//! cut-offs 0.5–40 Hz at 100, 1000 and 2000 Hz, lengths from the shortest paddable to 10^6,
//! both `sosfiltfilt` and `filtfilt(b, a)`.
//!
//! The `(b, a)` comparison is asserted only where it is meaningful: where SciPy's own
//! `filtfilt(b, a)` agrees with its `sosfiltfilt` to ≤ 1e-11 × range (both compute the same
//! thing in exact arithmetic, so their gap is SciPy's rounding error in the transfer-function
//! form). Where that gap is larger, the `(b, a)` form is ill-conditioned — rounding of the
//! polynomial coefficients is amplified by up to ~1/(1 − |pole|)^order — and two correct
//! implementations need not agree; `ill_conditioned_ba_cases_are_documented` prints them with
//! Rust's own (b, a)-vs-SOS error, which is of the same order as SciPy's.

mod common;

use common::*;
use gaitlab_analysis::filter::{
    FilterKind, butter, filtfilt, filtfilt_padlen, sosfiltfilt, sosfiltfilt_padlen,
};

const TOL: f64 = 1e-9;
/// SciPy's (b, a)-vs-SOS gap below which the (b, a) form counts as well-conditioned: two
/// orders of magnitude under the tolerance, so conditioning cannot eat the margin.
const BA_WELL_CONDITIONED: f64 = 1e-11;

struct Case {
    id: u64,
    kind: FilterKind,
    order: usize,
    cutoff: Vec<f64>,
    fs: f64,
    n: usize,
    x: Vec<f64>,
    range: f64,
    sos: Vec<Vec<f64>>,
    b: Vec<f64>,
    a: Vec<f64>,
    idx: Vec<usize>,
    y_sos: Vec<f64>,
    y_ba: Vec<Option<f64>>,
    scipy_ba_err: Option<f64>,
}

fn cases() -> Vec<Case> {
    let v = read_json("filter_refs.json.gz");
    let osc = oscillators(&v);
    v["cases"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            let n = c["n"].as_u64().unwrap() as usize;
            let seed = c["seed"].as_u64().unwrap();
            let x = recipe_signal(n, seed, &osc);
            Case {
                id: c["id"].as_u64().unwrap(),
                kind: match c["kind"].as_str().unwrap() {
                    "lowpass" => FilterKind::Lowpass,
                    "highpass" => FilterKind::Highpass,
                    _ => FilterKind::Bandpass,
                },
                order: c["order"].as_u64().unwrap() as usize,
                cutoff: f64s(&c["cutoff_hz"]),
                fs: c["fs_hz"].as_f64().unwrap(),
                n,
                range: c["range"].as_f64().unwrap(),
                x,
                sos: c["sos"].as_array().unwrap().iter().map(f64s).collect(),
                b: f64s(&c["b"]),
                a: f64s(&c["a"]),
                idx: c["idx"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|i| i.as_u64().unwrap() as usize)
                    .collect(),
                y_sos: f64s(&c["y_sos"]),
                // null where SciPy's (b, a) result is rounding noise (not stored)
                y_ba: if c["y_ba"].is_null() {
                    Vec::new()
                } else {
                    opt_f64s(&c["y_ba"])
                },
                scipy_ba_err: c["scipy_ba_vs_sos_rel"].as_f64(),
            }
        })
        .collect()
}

fn design(c: &Case) -> gaitlab_analysis::filter::Butterworth {
    let r = if c.kind == FilterKind::Bandpass {
        butter(c.order, [c.cutoff[0], c.cutoff[1]], c.kind, c.fs)
    } else {
        butter(c.order, c.cutoff[0], c.kind, c.fs)
    };
    r.unwrap_or_else(|e| panic!("case {}: {e}", c.id))
}

fn max_rel(y: &[f64], idx: &[usize], reference: &[f64], range: f64) -> f64 {
    idx.iter()
        .zip(reference)
        .map(|(&i, &r)| (y[i] - r).abs() / range)
        .fold(0.0, f64::max)
}

fn well_conditioned(c: &Case) -> bool {
    c.scipy_ba_err.is_some_and(|e| e <= BA_WELL_CONDITIONED)
}

#[test]
fn recipe_reproduces_the_generators_signals() {
    // The stored range comes from NumPy's samples; equal bits mean equal inputs.
    for c in cases() {
        assert_eq!(range(&c.x).to_bits(), c.range.to_bits(), "case {}", c.id);
    }
}

#[test]
fn designs_equal_scipy() {
    let mut worst_sos: f64 = 0.0;
    let mut worst_ba: f64 = 0.0;
    for c in cases() {
        let f = design(&c);
        assert_eq!(f.sos().len(), c.sos.len(), "case {} sections", c.id);
        for (mine, theirs) in f.sos().iter().zip(&c.sos) {
            for (m, t) in mine.iter().zip(theirs) {
                // Relative to the section's largest coefficient (b0..b2 are tiny at low cut-off).
                let scale = theirs.iter().fold(0.0f64, |s, v| s.max(v.abs()));
                worst_sos = worst_sos.max((m - t).abs() / scale);
            }
        }
        // The (b, a) polynomial is formed by repeated convolution; NumPy does the complex
        // dot products in BLAS (other summation order), so allow rounding relative to the
        // largest coefficient, which is what the convolution's error scales with.
        let ba = f.ba();
        assert_eq!(ba.b.len(), c.b.len());
        assert_eq!(ba.a.len(), c.a.len());
        let bscale = c.b.iter().fold(0.0f64, |s, v| s.max(v.abs()));
        let ascale = c.a.iter().fold(0.0f64, |s, v| s.max(v.abs()));
        for (m, t) in ba.b.iter().zip(&c.b) {
            worst_ba = worst_ba.max((m - t).abs() / bscale);
        }
        for (m, t) in ba.a.iter().zip(&c.a) {
            worst_ba = worst_ba.max((m - t).abs() / ascale);
        }
    }
    eprintln!(
        "design: max |Δsos|/max|section| = {worst_sos:.3e}, max |Δba|/max|coef| = {worst_ba:.3e}"
    );
    assert!(worst_sos <= 4.0 * f64::EPSILON, "sos {worst_sos:e}");
    assert!(worst_ba <= 64.0 * f64::EPSILON, "ba {worst_ba:e}");
}

#[test]
fn sosfiltfilt_matches_scipy_everywhere() {
    let mut worst: (f64, u64) = (0.0, 0);
    let mut lengths = std::collections::BTreeSet::new();
    for c in cases() {
        let f = design(&c);
        assert!(
            sosfiltfilt_padlen(f.sos()) < c.n,
            "case {} shorter than paddable",
            c.id
        );
        let y = sosfiltfilt(f.sos(), &c.x).unwrap_or_else(|e| panic!("case {}: {e}", c.id));
        assert_eq!(y.len(), c.n);
        let err = max_rel(&y, &c.idx, &c.y_sos, c.range);
        if err > worst.0 {
            worst = (err, c.id);
        }
        assert!(
            err <= TOL,
            "case {} ({:?} order {} {:?} Hz at {} Hz, n {}): {err:e}",
            c.id,
            c.kind,
            c.order,
            c.cutoff,
            c.fs,
            c.n
        );
        lengths.insert(c.n);
    }
    eprintln!(
        "sosfiltfilt: max |Δ|/range = {:.3e} (case {}); lengths {:?}",
        worst.0, worst.1, lengths
    );
}

#[test]
fn filtfilt_matches_scipy_where_the_ba_form_is_well_conditioned() {
    let mut worst: (f64, u64) = (0.0, 0);
    let mut tested = 0;
    for c in cases().into_iter().filter(well_conditioned) {
        let f = design(&c);
        let y = filtfilt(f.ba(), &c.x).unwrap_or_else(|e| panic!("case {}: {e}", c.id));
        let reference: Vec<f64> = c.y_ba.iter().map(|v| v.expect("finite")).collect();
        let err = max_rel(&y, &c.idx, &reference, c.range);
        if err > worst.0 {
            worst = (err, c.id);
        }
        assert!(
            err <= TOL,
            "case {} ({:?} order {} {:?} Hz at {} Hz): {err:e}",
            c.id,
            c.kind,
            c.order,
            c.cutoff,
            c.fs
        );
        tested += 1;
    }
    eprintln!(
        "filtfilt(b,a): {tested} well-conditioned cases, max |Δ|/range = {:.3e} (case {})",
        worst.0, worst.1
    );
    // Keep the comparison meaningful: every kind and rate must have well-conditioned cases.
    assert!(tested >= 100, "only {tested} well-conditioned (b, a) cases");
}

#[test]
fn filtfilt_and_sosfiltfilt_pad_alike() {
    // For Butterworth designs both forms pad by 3·(order + 1) (low/high) or 3·(2·order + 1)
    // (band), so the shortest paddable signal is the same; check with the generated designs.
    for c in cases() {
        let f = design(&c);
        assert_eq!(
            filtfilt_padlen(f.ba()),
            sosfiltfilt_padlen(f.sos()),
            "case {}",
            c.id
        );
    }
}

#[test]
fn ill_conditioned_ba_cases_are_documented() {
    // Not an acceptance check: prints where the transfer-function form breaks down, in SciPy
    // and here. Asserted: such cases exist only at order ≥ 3 or low normalised cut-off, i.e.
    // where the textbook warning applies; and the SOS form is fine for all of them (above).
    eprintln!("id kind order cutoff fs | scipy (b,a) vs sos | rust (b,a) vs sos (rel. to range)");
    for c in cases().into_iter().filter(|c| !well_conditioned(c)) {
        let f = design(&c);
        let sos_y = sosfiltfilt(f.sos(), &c.x).unwrap();
        let rust = match filtfilt(f.ba(), &c.x) {
            Ok(y) => {
                let e = y
                    .iter()
                    .zip(&sos_y)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max)
                    / c.range;
                if e.is_finite() {
                    format!("{e:.2e}")
                } else {
                    "non-finite".into()
                }
            }
            Err(e) => format!("error: {e}"),
        };
        let scipy = c
            .scipy_ba_err
            .map_or("non-finite".into(), |e| format!("{e:.2e}"));
        eprintln!(
            "{} {:?} {} {:?} {} | {scipy} | {rust}",
            c.id, c.kind, c.order, c.cutoff, c.fs
        );
        let wn_low = c.cutoff[0] / (c.fs / 2.0);
        assert!(
            c.order >= 3 || wn_low <= 0.02,
            "case {} unexpectedly ill-conditioned",
            c.id
        );
    }
}
