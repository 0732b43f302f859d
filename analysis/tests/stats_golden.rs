//! `stats::pearson` against `scipy.stats.pearsonr` / `linregress` (SciPy 1.17), golden values
//! in `tests/data/stats_refs.json` made by `tests/data/make_filter_refs.py`.
//!
//! Acceptance (Analysis issue): r, p, slope and intercept equal SciPy to 1e-12 relative.
//! The CI and R² follow from r with well-conditioned functions (atanh/tanh, squaring) and
//! are held to the same tolerance.
//!
//! One justified exception: p is ill-conditioned in r when |r| → 1. With x = (1 − |r|)/2,
//! p = 2·I_x(n/2 − 1, n/2 − 1) ∝ x^(n/2 − 1) for small x, so a relative error δ in (1 − |r|)
//! becomes (n/2 − 1)·δ in p. SciPy's r comes from a BLAS dot product (OpenBLAS kernel,
//! summation order and FMA depend on the CPU), so its last bit is not reproducible, and for
//! the near-perfect case (1 − r ≈ 7e-9, n = 30) one ulp of r is a 1e-7 relative change of p
//! (p ≈ 1e-111 either way). SciPy also rounds r + 1 before taking the tail (which `pearson`
//! reproduces), so a one-ulp difference in r can move the tail point by up to ε = 2.2e-16.
//! The p tolerance is therefore 1e-12 + 2·max(n/2 − 1, 1)·(|Δr| + ε)/(1 − |r|), which is
//! ~1e-12 wherever |r| is not close to 1.

mod common;

use common::*;
use gaitlab_analysis::stats::{Correlation, Z_975, pearson};

const REL: f64 = 1e-12;

fn rel(a: f64, b: f64) -> f64 {
    if a == b { 0.0 } else { (a - b).abs() / b.abs() }
}

fn values(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|e| e.as_f64().unwrap_or(f64::NAN)) // "NaN" strings mark missing values
        .collect()
}

#[test]
fn pearson_matches_scipy() {
    let g = read_json("stats_refs.json");
    let mut worst = [0.0f64; 6];
    for case in g["defined"].as_array().unwrap() {
        let name = case["name"].as_str().unwrap();
        let c: Correlation = pearson(&values(&case["x"]), &values(&case["y"]))
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        let ci = f64s(&case["ci95"]);
        let checks = [
            ("r", c.r, case["r"].as_f64().unwrap()),
            ("p", c.p, case["p"].as_f64().unwrap()),
            ("slope", c.slope, case["slope"].as_f64().unwrap()),
            (
                "intercept",
                c.intercept,
                case["intercept"].as_f64().unwrap(),
            ),
            ("ci_lo", c.ci95[0], ci[0]),
            ("ci_hi", c.ci95[1], ci[1]),
        ];
        let r_scipy = case["r"].as_f64().unwrap();
        let ab = (c.n as f64 / 2.0 - 1.0).max(1.0);
        let p_tol = if c.r.abs() < 1.0 {
            REL + 2.0 * ab * ((c.r - r_scipy).abs() + f64::EPSILON) / (1.0 - c.r.abs())
        } else {
            REL
        };
        for (k, (what, mine, theirs)) in checks.iter().enumerate() {
            let e = rel(*mine, *theirs);
            worst[k] = worst[k].max(e);
            let tol = if *what == "p" { p_tol } else { REL };
            assert!(
                e <= tol,
                "{name} {what}: {mine:e} vs scipy {theirs:e} (rel {e:e}, tol {tol:e})"
            );
        }
        eprintln!(
            "{name}: n {} r Δ {:.1e} ({} ulp), p rel Δ {:.1e} (tol {p_tol:.1e})",
            c.n,
            rel(c.r, r_scipy),
            (c.r.to_bits() as i64 - r_scipy.to_bits() as i64).abs(),
            rel(c.p, case["p"].as_f64().unwrap())
        );
        // linregress' r is computed differently from pearsonr's; both agree with ours.
        assert!(
            rel(c.r, case["linregress_r"].as_f64().unwrap()) <= REL,
            "{name}"
        );
        assert_eq!(c.r2, c.r * c.r);
        assert_eq!(c.n, values(&case["x"]).len());
    }
    eprintln!(
        "max relative differences: r {:.2e}, p {:.2e}, slope {:.2e}, intercept {:.2e}, ci {:.2e}/{:.2e}",
        worst[0], worst[1], worst[2], worst[3], worst[4], worst[5]
    );
}

#[test]
fn r_across_trials_equals_r_of_changes_from_baseline() {
    let g = read_json("stats_refs.json");
    let find = |name: &str| {
        g["defined"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["name"] == name)
            .unwrap()
            .clone()
    };
    let raw = find("five_trials");
    let (x, y) = (values(&raw["x"]), values(&raw["y"]));
    let dx: Vec<f64> = x.iter().map(|v| v - x[0]).collect();
    let dy: Vec<f64> = y.iter().map(|v| v - y[0]).collect();
    let a = pearson(&x, &y).unwrap();
    let b = pearson(&dx, &dy).unwrap();
    assert!(rel(a.r, b.r) <= REL && rel(a.p, b.p) <= 1e-11 && rel(a.slope, b.slope) <= REL);
    // SciPy's value for the changes (computed from its own differences) agrees too.
    let changes = find("five_trials_changes_from_baseline");
    assert!(rel(b.r, changes["r"].as_f64().unwrap()) <= REL);
}

#[test]
fn undefined_cases_give_reasons_not_nan() {
    let g = read_json("stats_refs.json");
    for case in g["undefined"].as_array().unwrap() {
        let name = case["name"].as_str().unwrap();
        let e = pearson(&values(&case["x"]), &values(&case["y"]))
            .expect_err(&format!("{name} must be undefined"));
        let expect = match name {
            "n2" | "empty" => "at least 3",
            "constant_x" => "x has zero variance",
            "constant_y" => "y has zero variance",
            "nan_in_x" => "x[1] is not finite",
            "length_mismatch" => "x has 3 values but y has 2",
            other => panic!("unknown case {other}"),
        };
        assert!(e.reason.contains(expect), "{name}: {}", e.reason);
        let json = serde_json::to_string(&e).unwrap();
        assert!(json.contains("reason"), "{json}");
    }
}

#[test]
fn correlation_serialises_without_nan() {
    let c = pearson(&[1.0, 2.0, 3.0, 4.0, 5.0], &[2.0, 4.0, 6.0, 8.0, 10.0]).unwrap();
    assert_eq!((c.r, c.p, c.ci95), (1.0, 0.0, [1.0, 1.0]));
    let json = serde_json::to_string(&c).unwrap();
    assert!(!json.contains("NaN") && !json.contains("null"), "{json}");
    let back: Correlation = serde_json::from_str(&json).unwrap();
    assert_eq!(back, c);
    // n = 3: Fisher's standard error is infinite, the interval is [-1, 1] (as SciPy).
    let c3 = pearson(&[1.0, 2.0, 4.0], &[1.0, 3.0, 2.0]).unwrap();
    assert_eq!(c3.ci95, [-1.0, 1.0]);
}

#[test]
fn z_975_is_the_normal_quantile() {
    use statrs::distribution::{ContinuousCDF, Normal};
    let z = Normal::standard().inverse_cdf(0.975);
    // statrs' normal quantile and CDF are good to ~1e-12 only (its Φ(Z_975) is
    // 0.975000000001123), which is why the constant is spelled out rather than computed.
    assert!((z - Z_975).abs() < 1e-11, "{z}");
    let back = Normal::standard().cdf(Z_975);
    assert!((back - 0.975).abs() < 1e-11, "{back}");
}
