//! Gap-aware zero-lag low-pass: the entry point the rest of gaitlab filters channels with.
//!
//! Gaps are NaN (brief: "gaps are NaN, never zero"). Interior gaps of at most
//! `max_gap_frames` are bridged with a natural cubic spline through the run's valid samples,
//! the run is filtered with [`sosfiltfilt`], and the bridged samples are set back to NaN: the
//! spline only keeps the filter from ringing across the hole, it is not data. Longer gaps, and
//! gaps touching either end (which could only be extrapolated), split the channel into runs
//! filtered separately. A run not longer than the filter's padding cannot be filtered the
//! SciPy way; it is reported in [`FilteredSignal::short_runs`] and left NaN rather than passed
//! through unfiltered.
//!
//! It also owns the optional dual-pass cut-off correction ([`corrected_cutoff_hz`]).

use serde::Serialize;

use super::apply::{sosfiltfilt, sosfiltfilt_padlen};
use super::design::{FilterKind, butter};
use super::{FilterError, FilterSettings};

/// A half-open range of sample indices `[start, start + len)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Span {
    pub start: usize,
    pub len: usize,
}

impl Span {
    pub fn end(&self) -> usize {
        self.start + self.len
    }
}

/// A run of samples between long gaps that is too short to filter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct ShortRun {
    pub span: Span,
    /// The run must have at least this many samples (padding + 1).
    pub min_len: usize,
}

/// Result of [`zero_lag_lowpass`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FilteredSignal {
    /// Filtered samples; NaN wherever the input was NaN and in short runs.
    pub values: Vec<f64>,
    /// Cut-off the Butterworth was designed with (differs from the requested one only when
    /// the dual-pass correction is on).
    pub design_cutoff_hz: f64,
    /// Runs that were filtered.
    pub runs: Vec<Span>,
    /// Interior gaps bridged by the spline before filtering (NaN again in `values`).
    pub bridged_gaps: Vec<Span>,
    /// Gaps that split the channel: longer than `max_gap_frames`, or at either end.
    pub split_gaps: Vec<Span>,
    /// Runs too short to pad; their samples are NaN in `values`.
    pub short_runs: Vec<ShortRun>,
}

/// Cut-off to design each pass with so that the forward-backward (zero-lag) response is −3 dB
/// at `cutoff_hz` (Winter 2009 §3.4.4.3; Robertson & Dowling 2003). Two passes of an order-N
/// Butterworth have |H|² = 1/(1 + (Ω/Ωc)^(2N)), which is 1/√2 at Ω = Ωc·C with
/// C = (2^(1/2) − 1)^(1/(2N)) (0.802 for N = 2). The correction is applied to the pre-warped
/// analog frequency Ω = tan(π·f/fs), not to f itself, so it stays exact close to Nyquist.
pub fn corrected_cutoff_hz(
    cutoff_hz: f64,
    rate_hz: f64,
    order_per_pass: usize,
) -> Result<f64, FilterError> {
    if order_per_pass == 0 {
        return Err(FilterError::ZeroOrder);
    }
    if !(rate_hz.is_finite() && rate_hz > 0.0) {
        return Err(FilterError::InvalidRate { rate_hz });
    }
    let nyquist_hz = rate_hz / 2.0;
    if !(cutoff_hz.is_finite() && cutoff_hz > 0.0 && cutoff_hz < nyquist_hz) {
        return Err(FilterError::CutoffOutOfRange {
            cutoff_hz,
            nyquist_hz,
        });
    }
    let passes = 2.0;
    let c = (2f64.powf(1.0 / passes) - 1.0).powf(1.0 / (2.0 * order_per_pass as f64));
    let omega = (std::f64::consts::PI * cutoff_hz / rate_hz).tan() / c;
    let corrected_hz = rate_hz / std::f64::consts::PI * omega.atan();
    if corrected_hz.is_nan() || corrected_hz >= nyquist_hz {
        return Err(FilterError::CorrectedCutoffAboveNyquist {
            requested_hz: cutoff_hz,
            corrected_hz,
            nyquist_hz,
        });
    }
    Ok(corrected_hz)
}

/// Natural cubic spline through `(t[i], y[i])` evaluated at `at` (cubic extrapolation of the
/// end pieces outside the knots, as `scipy.interpolate.CubicSpline(bc_type='natural')`).
///
/// Returns `None` with fewer than two knots, mismatched lengths, non-finite values or knots
/// that do not strictly increase. Natural end conditions make the system strictly diagonally
/// dominant, so the Thomas algorithm needs no pivoting; the end condition hardly matters here
/// because the gaps it bridges are interior.
pub fn natural_cubic_spline(t: &[f64], y: &[f64], at: &[f64]) -> Option<Vec<f64>> {
    let n = t.len();
    if n < 2 || y.len() != n || t.iter().chain(y).any(|v| !v.is_finite()) {
        return None;
    }
    if t.windows(2).any(|w| w[1] <= w[0]) {
        return None;
    }
    let h: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    let d: Vec<f64> = (0..n - 1).map(|i| (y[i + 1] - y[i]) / h[i]).collect();
    // Second derivatives m[0] = m[n-1] = 0; tridiagonal system for the interior ones.
    let mut m = vec![0.0; n];
    if n > 2 {
        let k = n - 2;
        let mut diag = vec![0.0; k];
        let mut rhs = vec![0.0; k];
        for j in 0..k {
            let i = j + 1;
            diag[j] = 2.0 * (h[i - 1] + h[i]);
            rhs[j] = 6.0 * (d[i] - d[i - 1]);
        }
        // Forward sweep: sub-diagonal of row j is h[j], super-diagonal h[j+1].
        for j in 1..k {
            let w = h[j] / diag[j - 1];
            diag[j] -= w * h[j];
            rhs[j] -= w * rhs[j - 1];
        }
        m[k] = rhs[k - 1] / diag[k - 1];
        for j in (0..k - 1).rev() {
            m[j + 1] = (rhs[j] - h[j + 1] * m[j + 2]) / diag[j];
        }
    }
    let eval = |x: f64| {
        // Piece i covers [t[i], t[i+1]]; outside the knots the end pieces extend.
        let i = t.partition_point(|&ti| ti <= x).clamp(1, n - 1) - 1;
        let hi = h[i];
        let a = (t[i + 1] - x) / hi;
        let b = (x - t[i]) / hi;
        a * y[i]
            + b * y[i + 1]
            + ((a * a * a - a) * m[i] + (b * b * b - b) * m[i + 1]) * hi * hi / 6.0
    };
    Some(at.iter().map(|&x| eval(x)).collect())
}

/// Maximal runs of NaN samples; an infinity is an error (a broken value, not a gap).
fn nan_spans(x: &[f64]) -> Result<Vec<Span>, FilterError> {
    let mut spans = Vec::new();
    let mut i = 0;
    while i < x.len() {
        if x[i].is_infinite() {
            return Err(FilterError::NonFinite {
                index: i,
                value: x[i],
            });
        }
        if x[i].is_nan() {
            let start = i;
            while i < x.len() && x[i].is_nan() {
                i += 1;
            }
            spans.push(Span {
                start,
                len: i - start,
            });
        } else {
            i += 1;
        }
    }
    Ok(spans)
}

/// Zero-lag Butterworth low-pass of one channel sampled at `rate_hz`, with gap handling.
///
/// Errors: invalid design (order 0, cut-off not inside (0, Nyquist), bad rate) and infinite
/// samples (an infinity is a broken value, not a gap). NaN gaps and short runs are handled
/// and reported in the result, never an error.
pub fn zero_lag_lowpass(
    signal: &[f64],
    rate_hz: f64,
    cutoff_hz: f64,
    settings: FilterSettings,
) -> Result<FilteredSignal, FilterError> {
    let design_cutoff_hz = if settings.cutoff_correction {
        corrected_cutoff_hz(cutoff_hz, rate_hz, settings.order_per_pass)?
    } else {
        cutoff_hz
    };
    let filter = butter(
        settings.order_per_pass,
        design_cutoff_hz,
        FilterKind::Lowpass,
        rate_hz,
    )?;
    let sos = filter.sos();
    let padlen = sosfiltfilt_padlen(sos);
    let len = signal.len();
    // `values` is allocated only when the channel is split; for a single gap-free run the
    // filter's own buffer is handed over (saves a pass and fresh page faults on 10^6 samples).
    let mut result = FilteredSignal {
        values: Vec::new(),
        design_cutoff_hz,
        runs: Vec::new(),
        bridged_gaps: Vec::new(),
        split_gaps: Vec::new(),
        short_runs: Vec::new(),
    };

    // Split into runs at long or edge gaps; remember the bridgeable gaps of each run.
    let mut runs: Vec<(Span, Vec<Span>)> = Vec::new();
    let mut run_start: Option<usize> = None;
    let mut inner: Vec<Span> = Vec::new();
    let mut cursor = 0;
    for gap in nan_spans(signal)?
        .into_iter()
        .chain(std::iter::once(Span { start: len, len: 0 }))
    {
        if gap.start > cursor && run_start.is_none() {
            run_start = Some(cursor);
        }
        let bridgeable = gap.start > 0 && gap.end() < len && gap.len <= settings.max_gap_frames;
        if bridgeable && run_start.is_some() {
            inner.push(gap);
        } else {
            if let Some(start) = run_start.take() {
                runs.push((
                    Span {
                        start,
                        len: gap.start - start,
                    },
                    std::mem::take(&mut inner),
                ));
            }
            if gap.len > 0 {
                result.split_gaps.push(gap);
            }
        }
        cursor = gap.end();
    }

    for (run, gaps) in runs {
        if run.len <= padlen {
            result.short_runs.push(ShortRun {
                span: run,
                min_len: padlen + 1,
            });
            continue;
        }
        let run_samples = &signal[run.start..run.end()];
        let y = if gaps.is_empty() {
            sosfiltfilt(sos, run_samples)?
        } else {
            let mut x = run_samples.to_vec();
            let (t, y): (Vec<f64>, Vec<f64>) = x
                .iter()
                .enumerate()
                .filter(|(_, v)| !v.is_nan())
                .map(|(i, &v)| (i as f64, v))
                .unzip();
            let at: Vec<f64> = gaps
                .iter()
                .flat_map(|g| (g.start - run.start)..(g.end() - run.start))
                .map(|i| i as f64)
                .collect();
            // A bridgeable gap has valid samples on both sides, so there are ≥ 2 knots.
            let filled = natural_cubic_spline(&t, &y, &at).ok_or(FilterError::NonFinite {
                index: run.start,
                value: f64::NAN,
            })?;
            for (&ti, v) in at.iter().zip(filled) {
                x[ti as usize] = v;
            }
            sosfiltfilt(sos, &x)?
        };
        if run.len == len {
            result.values = y;
        } else {
            if result.values.len() != len {
                result.values = vec![f64::NAN; len];
            }
            result.values[run.start..run.end()].copy_from_slice(&y);
        }
        for g in &gaps {
            result.values[g.start..g.end()].fill(f64::NAN);
        }
        result.runs.push(run);
        result.bridged_gaps.extend(gaps);
    }
    if result.values.len() != len {
        // Nothing was filtered (empty, all NaN, or only short runs).
        result.values = vec![f64::NAN; len];
    }
    Ok(result)
}
