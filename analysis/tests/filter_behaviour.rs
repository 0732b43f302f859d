//! Behaviour of the filter API beyond SciPy parity: typed errors instead of panics, the gap
//! pipeline of `zero_lag_lowpass` against a SciPy re-enactment (`tests/data/gap_refs.json`),
//! the thesis defaults, and the dual-pass cut-off correction.

mod common;

use common::*;
use gaitlab_analysis::filter::{
    Cutoff, FilterError, FilterKind, FilterSettings, KINEMATIC_CUTOFF_HZ, KINETIC_CUTOFF_HZ,
    MAX_GAP_FRAMES, ORDER_PER_PASS, Sos, Span, butter, corrected_cutoff_hz, filtfilt,
    natural_cubic_spline, sosfiltfilt, sosfiltfilt_padlen, zero_lag_lowpass,
};

#[test]
fn thesis_defaults() {
    assert_eq!(KINEMATIC_CUTOFF_HZ, 6.0);
    assert_eq!(KINETIC_CUTOFF_HZ, 30.0);
    assert_eq!(ORDER_PER_PASS, 2);
    assert_eq!(MAX_GAP_FRAMES, 10);
    let s = FilterSettings::default();
    assert_eq!(s.order_per_pass, 2);
    assert_eq!(s.max_gap_frames, 10);
    assert!(!s.cutoff_correction, "the correction is opt-in");
}

#[test]
fn design_errors_are_typed() {
    use FilterKind::*;
    assert_eq!(butter(0, 6.0, Lowpass, 100.0), Err(FilterError::ZeroOrder));
    assert!(matches!(
        butter(33, 6.0, Lowpass, 100.0),
        Err(FilterError::OrderTooHigh { .. })
    ));
    for bad in [0.0, -1.0, 50.0, 60.0, f64::NAN, f64::INFINITY] {
        assert!(
            matches!(
                butter(2, bad, Lowpass, 100.0),
                Err(FilterError::CutoffOutOfRange { .. })
            ),
            "cut-off {bad}"
        );
    }
    for rate in [0.0, -100.0, f64::NAN, f64::INFINITY] {
        assert!(matches!(
            butter(2, 6.0, Lowpass, rate),
            Err(FilterError::InvalidRate { .. })
        ));
    }
    assert!(matches!(
        butter(2, [30.0, 6.0], Bandpass, 1000.0),
        Err(FilterError::BandEdgesNotIncreasing { .. })
    ));
    assert!(matches!(
        butter(2, 6.0, Bandpass, 1000.0),
        Err(FilterError::CutoffCount {
            expected: 2,
            got: 1,
            ..
        })
    ));
    assert!(matches!(
        butter(2, Cutoff::Band(6.0, 30.0), Highpass, 1000.0),
        Err(FilterError::CutoffCount {
            expected: 1,
            got: 2,
            ..
        })
    ));
}

#[test]
fn short_and_non_finite_input_are_errors_not_panics() {
    let f = butter(4, 6.0, FilterKind::Lowpass, 100.0).unwrap();
    // Order 4: 2 sections → ntaps 5 → padlen 15: 15 samples are too few, 16 are enough (as
    // SciPy).
    assert_eq!(sosfiltfilt_padlen(f.sos()), 15);
    let x: Vec<f64> = (0..16).map(|i| i as f64).collect();
    assert_eq!(
        sosfiltfilt(f.sos(), &x[..15]),
        Err(FilterError::TooShort {
            len: 15,
            padlen: 15
        })
    );
    assert!(sosfiltfilt(f.sos(), &x).is_ok());
    // filtfilt: 3·max(len a, len b) = 15 for order 4 as well.
    assert_eq!(
        filtfilt(f.ba(), &x[..15]),
        Err(FilterError::TooShort {
            len: 15,
            padlen: 15
        })
    );
    assert!(filtfilt(f.ba(), &x).is_ok());
    // Order 1: one first-order section; SciPy's ntaps drops its trailing zeros → padlen 6.
    let f1 = butter(1, 6.0, FilterKind::Lowpass, 100.0).unwrap();
    assert_eq!(sosfiltfilt_padlen(f1.sos()), 6);
    assert!(sosfiltfilt(f1.sos(), &x[..6]).is_err() && sosfiltfilt(f1.sos(), &x[..7]).is_ok());
    assert!(matches!(
        sosfiltfilt(f.sos(), &[]),
        Err(FilterError::TooShort { len: 0, .. })
    ));
    let mut y = x.clone();
    y[3] = f64::NAN;
    assert!(matches!(
        sosfiltfilt(f.sos(), &y),
        Err(FilterError::NonFinite { index: 3, .. })
    ));
    assert!(matches!(
        filtfilt(f.ba(), &y),
        Err(FilterError::NonFinite { index: 3, .. })
    ));
    // Broken coefficients.
    let bad: [Sos; 1] = [[1.0, 0.0, 0.0, 2.0, 0.0, 0.0]];
    assert!(matches!(
        sosfiltfilt(&bad, &x),
        Err(FilterError::InvalidCoefficients { .. })
    ));
    assert!(matches!(
        sosfiltfilt(&[], &x),
        Err(FilterError::InvalidCoefficients { .. })
    ));
    // A pole at z = 1 makes the steady state undefined.
    let integrator: [Sos; 1] = [[1.0, 0.0, 0.0, 1.0, -1.0, 0.0]];
    assert_eq!(
        sosfiltfilt(&integrator, &x),
        Err(FilterError::SingularInitialConditions)
    );
}

#[test]
fn zero_lag_lowpass_rejects_infinities_and_bad_designs() {
    let mut x = vec![1.0; 100];
    x[50] = f64::INFINITY;
    let r = zero_lag_lowpass(&x, 100.0, 6.0, FilterSettings::default());
    assert!(matches!(r, Err(FilterError::NonFinite { index: 50, .. })));
    let r = zero_lag_lowpass(&[1.0; 100], 100.0, 50.0, FilterSettings::default());
    assert!(matches!(r, Err(FilterError::CutoffOutOfRange { .. })));
    let s = FilterSettings {
        order_per_pass: 0,
        ..FilterSettings::default()
    };
    assert_eq!(
        zero_lag_lowpass(&[1.0; 100], 100.0, 6.0, s),
        Err(FilterError::ZeroOrder)
    );
}

#[test]
fn zero_lag_lowpass_without_gaps_is_sosfiltfilt() {
    let osc = oscillators(&read_json("filter_refs.json.gz"));
    let x = recipe_signal(3000, 5, &osc);
    let r = zero_lag_lowpass(&x, 2000.0, KINETIC_CUTOFF_HZ, FilterSettings::default()).unwrap();
    let f = butter(2, 30.0, FilterKind::Lowpass, 2000.0).unwrap();
    assert_eq!(r.values, sosfiltfilt(f.sos(), &x).unwrap());
    assert_eq!(
        r.runs,
        vec![Span {
            start: 0,
            len: 3000
        }]
    );
    assert!(r.bridged_gaps.is_empty() && r.split_gaps.is_empty() && r.short_runs.is_empty());
    assert_eq!(r.design_cutoff_hz, 30.0);
}

#[test]
fn degenerate_signals_are_reported_not_errors() {
    let s = FilterSettings::default();
    let empty = zero_lag_lowpass(&[], 100.0, 6.0, s).unwrap();
    assert!(empty.values.is_empty() && empty.runs.is_empty());
    let all_nan = zero_lag_lowpass(&[f64::NAN; 50], 100.0, 6.0, s).unwrap();
    assert!(all_nan.values.iter().all(|v| v.is_nan()));
    assert_eq!(all_nan.split_gaps, vec![Span { start: 0, len: 50 }]);
    // Default order 2 per pass: one section, padlen 9.
    let short = zero_lag_lowpass(&[1.0; 9], 100.0, 6.0, s).unwrap();
    assert_eq!(short.short_runs.len(), 1);
    assert_eq!(short.short_runs[0].min_len, 10);
    let ok = zero_lag_lowpass(&[1.0; 10], 100.0, 6.0, s).unwrap();
    assert!(ok.short_runs.is_empty() && ok.values.iter().all(|v| (v - 1.0).abs() < 1e-12));
    assert!(
        short.values.iter().all(|v| v.is_nan()),
        "a short run is not passed through"
    );
}

#[test]
fn natural_spline_rejects_bad_knots() {
    assert!(natural_cubic_spline(&[0.0], &[1.0], &[0.5]).is_none());
    assert!(natural_cubic_spline(&[0.0, 0.0], &[1.0, 2.0], &[0.5]).is_none());
    assert!(natural_cubic_spline(&[0.0, 1.0], &[1.0, f64::NAN], &[0.5]).is_none());
    // Two knots: the natural spline is the straight line.
    assert_eq!(
        natural_cubic_spline(&[0.0, 2.0], &[1.0, 3.0], &[1.0]),
        Some(vec![2.0])
    );
}

/// The pipeline against SciPy (CubicSpline(bc_type='natural') over each run's valid samples,
/// then sosfiltfilt, NaN put back), on a 600-sample channel with bridged, splitting, leading
/// and trailing gaps and one run too short to pad.
#[test]
fn gap_pipeline_matches_scipy() {
    let g = read_json("gap_refs.json");
    let osc = oscillators(&read_json("filter_refs.json.gz"));
    let n = g["n"].as_u64().unwrap() as usize;
    let mut x = recipe_signal(n, g["seed"].as_u64().unwrap(), &osc);
    for gap in g["gaps"].as_array().unwrap() {
        let (s, e) = (
            gap[0].as_u64().unwrap() as usize,
            gap[1].as_u64().unwrap() as usize,
        );
        x[s..e].fill(f64::NAN);
    }
    let r = zero_lag_lowpass(&x, 100.0, 6.0, FilterSettings::default()).unwrap();
    let spans = |key: &str| -> Vec<Span> {
        g[key]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| Span {
                start: s[0].as_u64().unwrap() as usize,
                len: s[1].as_u64().unwrap() as usize,
            })
            .collect()
    };
    assert_eq!(r.runs, spans("runs"));
    assert_eq!(
        r.short_runs.iter().map(|s| s.span).collect::<Vec<_>>(),
        spans("short_runs")
    );
    assert_eq!(
        r.bridged_gaps,
        vec![
            Span { start: 100, len: 5 },
            Span {
                start: 300,
                len: 10
            },
            Span { start: 500, len: 2 }
        ]
    );
    assert_eq!(
        r.split_gaps,
        vec![
            Span { start: 0, len: 3 },
            Span {
                start: 400,
                len: 11
            },
            Span {
                start: 420,
                len: 20
            },
            Span {
                start: 590,
                len: 10
            }
        ]
    );
    let reference = opt_f64s(&g["y"]);
    let valid: Vec<f64> = x.iter().copied().filter(|v| !v.is_nan()).collect();
    let rng = range(&valid);
    let mut worst: f64 = 0.0;
    for (i, (mine, theirs)) in r.values.iter().zip(&reference).enumerate() {
        match theirs {
            None => assert!(mine.is_nan(), "sample {i} should be NaN"),
            Some(t) => worst = worst.max((mine - t).abs() / rng),
        }
    }
    eprintln!("gap pipeline: max |Δ|/range = {worst:.3e}");
    // Spline values differ from SciPy's (other formulation, same spline) at ~1e-14 relative;
    // the filter spreads that, so the same 1e-9 × range criterion as the plain filter applies.
    assert!(worst <= 1e-9, "{worst:e}");
}

/// The spline that bridges the gaps equals SciPy's natural CubicSpline on the same knots.
#[test]
fn bridging_spline_matches_scipy() {
    let g = read_json("gap_refs.json");
    let osc = oscillators(&read_json("filter_refs.json.gz"));
    let n = g["n"].as_u64().unwrap() as usize;
    let mut x = recipe_signal(n, g["seed"].as_u64().unwrap(), &osc);
    for gap in g["gaps"].as_array().unwrap() {
        let (s, e) = (
            gap[0].as_u64().unwrap() as usize,
            gap[1].as_u64().unwrap() as usize,
        );
        x[s..e].fill(f64::NAN);
    }
    let filled = g["filled"].as_array().unwrap();
    let mut worst: f64 = 0.0;
    for run in g["runs"].as_array().unwrap() {
        let (s, len) = (
            run[0].as_u64().unwrap() as usize,
            run[1].as_u64().unwrap() as usize,
        );
        let seg = &x[s..s + len];
        let (t, y): (Vec<f64>, Vec<f64>) = seg
            .iter()
            .enumerate()
            .filter(|(_, v)| !v.is_nan())
            .map(|(i, &v)| (i as f64, v))
            .unzip();
        for f in filled {
            let i = f[0].as_u64().unwrap() as usize;
            if i >= s && i < s + len {
                let mine = natural_cubic_spline(&t, &y, &[(i - s) as f64]).unwrap()[0];
                let theirs = f[1].as_f64().unwrap();
                worst = worst.max((mine - theirs).abs() / theirs.abs());
            }
        }
    }
    eprintln!("spline: max relative difference = {worst:.3e}");
    assert!(worst <= 1e-12, "{worst:e}");
}

/// |H(e^{iω})|² of a cascade of sections.
fn power_gain(sos: &[Sos], f_hz: f64, fs_hz: f64) -> f64 {
    let w = 2.0 * std::f64::consts::PI * f_hz / fs_hz;
    let (c1, s1, c2, s2) = (w.cos(), -w.sin(), (2.0 * w).cos(), -(2.0 * w).sin());
    sos.iter()
        .map(|s| {
            let (nr, ni) = (s[0] + s[1] * c1 + s[2] * c2, s[1] * s1 + s[2] * s2);
            let (dr, di) = (s[3] + s[4] * c1 + s[5] * c2, s[4] * s1 + s[5] * s2);
            (nr * nr + ni * ni) / (dr * dr + di * di)
        })
        .product()
}

#[test]
fn cutoff_correction_puts_the_zero_lag_minus_3db_point_at_the_cutoff() {
    for (fc, fs) in [(6.0, 100.0), (30.0, 2000.0), (40.0, 100.0), (15.0, 1000.0)] {
        for order in [1usize, 2, 4] {
            // Uncorrected: one pass is −3 dB at fc, so two passes are −6 dB (|H|² = 1/2 per
            // pass, 1/4 for the forward-backward response).
            let plain = butter(order, fc, FilterKind::Lowpass, fs).unwrap();
            let two_pass = power_gain(plain.sos(), fc, fs).powi(2);
            assert!((two_pass - 0.25).abs() < 1e-12, "{two_pass}");
            let fc2 = corrected_cutoff_hz(fc, fs, order).unwrap();
            assert!(fc2 > fc && fc2 < fs / 2.0);
            let corrected = butter(order, fc2, FilterKind::Lowpass, fs).unwrap();
            let two_pass = power_gain(corrected.sos(), fc, fs).powi(2);
            assert!(
                (two_pass - 0.5).abs() < 1e-12,
                "fc {fc} fs {fs} order {order}: {two_pass}"
            );
        }
    }
    // Winter's classic factor for order 2, two passes, far below Nyquist: 1/0.802.
    let ratio = corrected_cutoff_hz(1.0, 100_000.0, 2).unwrap() / 1.0;
    assert!((ratio - 1.0 / 0.80225).abs() < 1e-4, "{ratio}");
    // Opt-in through the settings.
    let s = FilterSettings {
        cutoff_correction: true,
        ..FilterSettings::default()
    };
    let r = zero_lag_lowpass(&[1.0; 100], 100.0, 6.0, s).unwrap();
    assert_eq!(
        r.design_cutoff_hz,
        corrected_cutoff_hz(6.0, 100.0, 2).unwrap()
    );
    assert!(matches!(
        corrected_cutoff_hz(60.0, 100.0, 2),
        Err(FilterError::CutoffOutOfRange { .. })
    ));
}

/// Every accepted order designs without panicking and gives stable sections (poles inside the
/// unit circle: the stability triangle |a1| < 1 + a2, a2 < 1), also beyond SciPy-checked 8.
#[test]
fn all_supported_orders_design_stable_sections() {
    use gaitlab_analysis::filter::MAX_ORDER;
    for order in 1..=MAX_ORDER {
        for fs in [100.0, 2000.0] {
            for (kind, cutoff) in [
                (FilterKind::Lowpass, Cutoff::Single(0.5)),
                (FilterKind::Lowpass, Cutoff::Single(40.0)),
                (FilterKind::Highpass, Cutoff::Single(6.0)),
                (FilterKind::Bandpass, Cutoff::Band(0.5, 6.0)),
                (FilterKind::Bandpass, Cutoff::Band(20.0, 40.0)),
            ] {
                let f = butter(order, cutoff, kind, fs).unwrap();
                let sections = if kind == FilterKind::Bandpass {
                    order
                } else {
                    order.div_ceil(2)
                };
                assert_eq!(f.sos().len(), sections, "{kind:?} {order} {fs}");
                for s in f.sos() {
                    assert!(s.iter().all(|c| c.is_finite()));
                    assert!(
                        s[5] < 1.0 && s[4].abs() < 1.0 + s[5],
                        "{kind:?} {order} {fs}: {s:?}"
                    );
                }
            }
        }
    }
}
