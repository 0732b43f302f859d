//! Forward-backward (zero-phase) application with SciPy's default edge handling.
//!
//! `filtfilt(b, a, x)` and `sosfiltfilt(sos, x)` of SciPy 1.17 with their defaults
//! (`padtype='odd'`, `padlen=None`, `method='pad'`): extend the signal at both ends by an odd
//! reflection of `3·ntaps` samples, start each pass from the steady state of the step
//! response scaled by the first sample (`lfilter_zi` / `sosfilt_zi`), filter forward, then
//! backward, and cut the extension off. The inner loops use the same operation order as
//! SciPy's C (`_linear_filter`, direct form II transposed) and Cython (`_sosfilt`) kernels so
//! that well-conditioned cases agree to a few ulps.

use nalgebra::{DMatrix, DVector};

use super::FilterError;
use super::design::{Sos, TransferFunction};

/// Padding used by [`filtfilt`]: `3·max(len a, len b)`. The signal must be longer than this.
pub fn filtfilt_padlen(ba: &TransferFunction) -> usize {
    3 * ba.a.len().max(ba.b.len())
}

/// Padding used by [`sosfiltfilt`]: `3·ntaps`, where `ntaps = 2·sections + 1` minus the
/// number of trailing zero coefficients of first-order sections (as SciPy counts them).
pub fn sosfiltfilt_padlen(sos: &[Sos]) -> usize {
    let zero_b2 = sos.iter().filter(|s| s[2] == 0.0).count();
    let zero_a2 = sos.iter().filter(|s| s[5] == 0.0).count();
    3 * (2 * sos.len() + 1 - zero_b2.min(zero_a2))
}

/// Normalises `(b, a)` so that `a[0] == 1` and pads the shorter one with zeros, as SciPy's
/// `lfilter_zi` and `lfilter` do.
fn normalised(ba: &TransferFunction) -> Result<(Vec<f64>, Vec<f64>), FilterError> {
    let mut a: &[f64] = &ba.a;
    // SciPy strips leading zeros of `a`.
    while a.len() > 1 && a[0] == 0.0 {
        a = &a[1..];
    }
    if ba.b.is_empty() || a.is_empty() || a[0] == 0.0 {
        return Err(FilterError::InvalidCoefficients {
            reason: "b and a must be non-empty with a non-zero leading a",
        });
    }
    if ba.b.iter().chain(a).any(|c| !c.is_finite()) {
        return Err(FilterError::InvalidCoefficients {
            reason: "coefficients must be finite",
        });
    }
    let a0 = a[0];
    let n = a.len().max(ba.b.len());
    let mut bn: Vec<f64> = ba.b.iter().map(|&c| c / a0).collect();
    let mut an: Vec<f64> = a.iter().map(|&c| c / a0).collect();
    bn.resize(n, 0.0);
    an.resize(n, 0.0);
    Ok((bn, an))
}

/// Steady-state initial conditions of the direct-form-II-transposed filter for a unit step,
/// SciPy's `lfilter_zi`: solves `(I − Aᵀ)·zi = b[1:] − a[1:]·b[0]` with the companion matrix
/// `A` of `a`, by LU with partial pivoting (what `numpy.linalg.solve` does).
pub fn lfilter_zi(ba: &TransferFunction) -> Result<Vec<f64>, FilterError> {
    let (b, a) = normalised(ba)?;
    let n = b.len();
    if n < 2 {
        return Ok(Vec::new());
    }
    let m = n - 1;
    let mut i_minus_a = DMatrix::<f64>::identity(m, m);
    for i in 0..m {
        // Companion matrix transposed: first column −a[1:], ones on the superdiagonal.
        i_minus_a[(i, 0)] -= -a[i + 1];
        if i + 1 < m {
            i_minus_a[(i, i + 1)] -= 1.0;
        }
    }
    let rhs = DVector::from_iterator(m, (1..n).map(|i| b[i] - a[i] * b[0]));
    let zi = i_minus_a
        .lu()
        .solve(&rhs)
        .ok_or(FilterError::SingularInitialConditions)?;
    if zi.iter().any(|v| !v.is_finite()) {
        return Err(FilterError::SingularInitialConditions);
    }
    Ok(zi.iter().copied().collect())
}

/// SciPy's `sosfilt_zi`: each section's `lfilter_zi`, scaled by the DC gain of the sections
/// before it (the steady state that section sees for a unit step at the input).
pub fn sosfilt_zi(sos: &[Sos]) -> Result<Vec<[f64; 2]>, FilterError> {
    let mut scale = 1.0;
    let mut out = Vec::with_capacity(sos.len());
    for s in sos {
        let ba = TransferFunction {
            b: s[..3].to_vec(),
            a: s[3..].to_vec(),
        };
        let zi = lfilter_zi(&ba)?;
        out.push([scale * zi[0], scale * zi[1]]);
        scale *= (s[0] + s[1] + s[2]) / (s[3] + s[4] + s[5]);
    }
    Ok(out)
}

fn check_signal(x: &[f64], padlen: usize) -> Result<(), FilterError> {
    if let Some((index, &value)) = x.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(FilterError::NonFinite { index, value });
    }
    if x.len() <= padlen {
        return Err(FilterError::TooShort {
            len: x.len(),
            padlen,
        });
    }
    Ok(())
}

/// Odd extension by `n` samples at each end (`scipy.signal._arraytools.odd_ext`); needs
/// `n < x.len()`.
fn odd_ext(x: &[f64], n: usize) -> Vec<f64> {
    let len = x.len();
    let mut ext = Vec::with_capacity(len + 2 * n);
    let (first, last) = (x[0], x[len - 1]);
    ext.extend((1..=n).rev().map(|i| 2.0 * first - x[i]));
    ext.extend_from_slice(x);
    ext.extend((0..n).map(|i| 2.0 * last - x[len - 2 - i]));
    ext
}

/// One pass of `lfilter` (direct form II transposed) in place over `samples` (forward, or
/// `.rev()` for the backward pass, which saves SciPy's two array reversals), from state `z`.
fn lfilter_in_place<'a>(
    b: &[f64],
    a: &[f64],
    z: &mut [f64],
    samples: impl Iterator<Item = &'a mut f64>,
) {
    let n = b.len();
    for v in samples {
        let xn = *v;
        let yn = z[0] + b[0] * xn;
        for k in 0..n - 2 {
            z[k] = z[k + 1] + xn * b[k + 1] - yn * a[k + 1];
        }
        z[n - 2] = xn * b[n - 1] - yn * a[n - 1];
        *v = yn;
    }
}

/// Zero-phase filtering with transfer-function coefficients, `scipy.signal.filtfilt(b, a, x)`
/// with default arguments. Fails on non-finite samples or a signal not longer than
/// [`filtfilt_padlen`].
pub fn filtfilt(ba: &TransferFunction, x: &[f64]) -> Result<Vec<f64>, FilterError> {
    let padlen = filtfilt_padlen(ba);
    check_signal(x, padlen)?;
    let (b, a) = normalised(ba)?;
    if b.len() == 1 {
        // A pure gain: no state, no edge effect.
        return Ok(x.iter().map(|v| v * b[0]).collect());
    }
    let zi = lfilter_zi(ba)?;
    let mut ext = odd_ext(x, padlen);
    let x0 = ext[0];
    let mut z: Vec<f64> = zi.iter().map(|v| v * x0).collect();
    lfilter_in_place(&b, &a, &mut z, ext.iter_mut());
    let y0 = ext[ext.len() - 1];
    let mut z: Vec<f64> = zi.iter().map(|v| v * y0).collect();
    lfilter_in_place(&b, &a, &mut z, ext.iter_mut().rev());
    ext.truncate(ext.len() - padlen);
    ext.drain(..padlen);
    Ok(ext)
}

/// One pass of `sosfilt` in place over `samples` (forward or `.rev()`), from per-section
/// states `zi`.
fn sosfilt_in_place<'a>(
    sos: &[Sos],
    zi: &mut [[f64; 2]],
    samples: impl Iterator<Item = &'a mut f64>,
) {
    for v in samples {
        let mut x_cur = *v;
        for (s, z) in sos.iter().zip(zi.iter_mut()) {
            let x_new = s[0] * x_cur + z[0];
            z[0] = s[1] * x_cur - s[4] * x_new + z[1];
            z[1] = s[2] * x_cur - s[5] * x_new;
            x_cur = x_new;
        }
        *v = x_cur;
    }
}

/// Zero-phase filtering with second-order sections, `scipy.signal.sosfiltfilt(sos, x)` with
/// default arguments. Fails on non-finite samples, sections with `a0 != 1`, or a signal not
/// longer than [`sosfiltfilt_padlen`].
pub fn sosfiltfilt(sos: &[Sos], x: &[f64]) -> Result<Vec<f64>, FilterError> {
    if sos.is_empty() {
        return Err(FilterError::InvalidCoefficients {
            reason: "at least one second-order section is needed",
        });
    }
    if sos
        .iter()
        .any(|s| s[3] != 1.0 || s.iter().any(|c| !c.is_finite()))
    {
        return Err(FilterError::InvalidCoefficients {
            reason: "sections must be finite with a0 == 1",
        });
    }
    let padlen = sosfiltfilt_padlen(sos);
    check_signal(x, padlen)?;
    let zi = sosfilt_zi(sos)?;
    let mut ext = odd_ext(x, padlen);
    let x0 = ext[0];
    let mut z: Vec<[f64; 2]> = zi.iter().map(|s| [s[0] * x0, s[1] * x0]).collect();
    sosfilt_in_place(sos, &mut z, ext.iter_mut());
    let y0 = ext[ext.len() - 1];
    let mut z: Vec<[f64; 2]> = zi.iter().map(|s| [s[0] * y0, s[1] * y0]).collect();
    sosfilt_in_place(sos, &mut z, ext.iter_mut().rev());
    ext.truncate(ext.len() - padlen);
    ext.drain(..padlen);
    Ok(ext)
}
