//! Zero-lag Butterworth filtering, SciPy-compatible.
//!
//! This module owns the filter design ([`butter`]), the forward-backward application in the
//! transfer-function form ([`filtfilt`]) and the second-order-sections form ([`sosfiltfilt`]),
//! and the gap-aware high-level entry point [`zero_lag_lowpass`] that the rest of gaitlab uses
//! for marker trajectories (6 Hz) and force-plate channels (30 Hz).
//!
//! Why hand-written rather than `sci-rs` (research/crates.md §3.4): sci-rs matches SciPy for a
//! low-pass `sosfiltfilt`, but it has no `filtfilt(b, a)` form, its high- and band-pass designs
//! were not verified, it panics (`assert!`) on input shorter than the padding instead of
//! returning an error, and it drags in nalgebra 0.33 next to the workspace's 0.35. No other
//! crate reproduces SciPy's `zpk2sos` pairing and `lfilter_zi` edge handling, which is what the
//! parity criterion (≤ 1e-9 × signal range against SciPy) needs. The code here follows SciPy
//! 1.17's algorithms step by step (`buttap` → `lp2*_zpk` → `bilinear_zpk` → `zpk2sos`/`zpk2tf`,
//! odd extension + `lfilter_zi`), including NumPy's complex division and glibc's complex
//! square root, so the second-order sections come out bit-for-bit equal to SciPy's in 236 of
//! the 255 tested designs; the other 19 (all at Wn = 0.8, i.e. 40 Hz at 100 Hz) differ by a
//! few ulps because NumPy's SIMD `tan` and glibc's `tan` (used here) round the pre-warped
//! frequency differently there.
//!
//! Numerical note: the `(b, a)` form is ill-conditioned at high order and low normalised
//! cut-off (its polynomial coefficients cancel catastrophically); SciPy loses precision there
//! too. In the 255 tested designs, low-/high-pass of order ≤ 2 (the thesis default) are
//! always fine (SciPy's own `filtfilt`-vs-`sosfiltfilt` gap ≤ 8e-13 × range); from order 3,
//! or for a band-pass whose low edge is below ~2 % of Nyquist, digits are lost, up to
//! overflow at order 8. The high-level API always uses SOS. `tests/filter_parity.rs` prints
//! the cases where the `(b, a)` form is ill-conditioned in both implementations.

mod apply;
mod design;
mod gaps;

pub use apply::{
    filtfilt, filtfilt_padlen, lfilter_zi, sosfilt_zi, sosfiltfilt, sosfiltfilt_padlen,
};
pub use design::{Butterworth, Cutoff, FilterKind, Sos, TransferFunction, butter};
pub use gaps::{
    FilteredSignal, ShortRun, Span, corrected_cutoff_hz, natural_cubic_spline, zero_lag_lowpass,
};

use serde::{Deserialize, Serialize};

/// Default low-pass cut-off for marker trajectories (thesis, chapter 3).
pub const KINEMATIC_CUTOFF_HZ: f64 = 6.0;
/// Default low-pass cut-off for force-plate channels (thesis, chapter 3).
pub const KINETIC_CUTOFF_HZ: f64 = 30.0;
/// Butterworth order of each pass; forward + backward gives a 4th-order zero-lag response,
/// like Visual3D's bidirectional filter.
pub const ORDER_PER_PASS: usize = 2;
/// Longest interior gap (in frames) that is bridged with a cubic spline before filtering.
pub const MAX_GAP_FRAMES: usize = 10;
/// Highest design order accepted. SciPy has no limit, but above this the design is
/// meaningless for gait data and a typo (order 1000) should not allocate and churn silently.
pub const MAX_ORDER: usize = 32;

/// Errors of filter design and application. Nothing in this module panics on bad input.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FilterError {
    #[error("filter order must be at least 1")]
    ZeroOrder,
    #[error("filter order {order} is above the supported maximum {MAX_ORDER}")]
    OrderTooHigh { order: usize },
    #[error("sampling rate must be finite and positive, got {rate_hz} Hz")]
    InvalidRate { rate_hz: f64 },
    #[error(
        "cut-off {cutoff_hz} Hz must be finite and strictly between 0 and Nyquist ({nyquist_hz} Hz)"
    )]
    CutoffOutOfRange { cutoff_hz: f64, nyquist_hz: f64 },
    #[error("band edges must increase, got {low_hz} Hz to {high_hz} Hz")]
    BandEdgesNotIncreasing { low_hz: f64, high_hz: f64 },
    #[error("a {kind:?} filter needs {expected} cut-off frequencies, got {got}")]
    CutoffCount {
        kind: FilterKind,
        expected: usize,
        got: usize,
    },
    #[error(
        "dual-pass cut-off correction moves {requested_hz} Hz to {corrected_hz} Hz, which is not below Nyquist ({nyquist_hz} Hz)"
    )]
    CorrectedCutoffAboveNyquist {
        requested_hz: f64,
        corrected_hz: f64,
        nyquist_hz: f64,
    },
    #[error(
        "signal of {len} samples is too short for zero-lag filtering: it must be longer than the padding of {padlen} samples"
    )]
    TooShort { len: usize, padlen: usize },
    #[error(
        "sample {index} is not finite ({value}); gaps must be filled or split before filtering"
    )]
    NonFinite { index: usize, value: f64 },
    #[error("invalid filter coefficients: {reason}")]
    InvalidCoefficients { reason: &'static str },
    #[error("the steady-state system for the initial conditions is singular (a pole at z = 1)")]
    SingularInitialConditions,
}

/// Settings of the gap-aware zero-lag low-pass ([`zero_lag_lowpass`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FilterSettings {
    /// Butterworth order of one pass (the zero-lag response has twice this order).
    pub order_per_pass: usize,
    /// Interior gaps of at most this many frames are bridged by a cubic spline; longer gaps
    /// split the channel into runs that are filtered separately.
    pub max_gap_frames: usize,
    /// Apply the Winter/Robertson dual-pass correction so that the *zero-lag* response is
    /// −3 dB at the requested cut-off. Off by default: the thesis and Visual3D report the
    /// single-pass design cut-off.
    pub cutoff_correction: bool,
}

impl Default for FilterSettings {
    fn default() -> Self {
        Self {
            order_per_pass: ORDER_PER_PASS,
            max_gap_frames: MAX_GAP_FRAMES,
            cutoff_correction: false,
        }
    }
}
