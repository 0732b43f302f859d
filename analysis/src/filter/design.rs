//! Digital Butterworth design: analog prototype → frequency transform → bilinear transform
//! with pre-warping → second-order sections (SciPy's `zpk2sos` pairing) and `(b, a)`.
//!
//! Each step mirrors SciPy 1.17 (`scipy.signal.butter(..., output='sos'|'ba', fs=...)`)
//! operation for operation, because the parity tests compare against SciPy at 1e-9 of the
//! signal range and the SOS pairing must be identical for the sections to be comparable at
//! all. Complex division and square root are spelled out as NumPy/glibc compute them
//! ([`cdiv`], [`csqrt`]); `num-complex`'s own `Div`/`sqrt` use different (equally valid)
//! formulas whose last-bit differences would make coefficient-level comparison noisier.

use num_complex::Complex64 as C64;
use serde::{Deserialize, Serialize};

use super::{FilterError, MAX_ORDER};

/// One second-order section `[b0, b1, b2, 1, a1, a2]`, SciPy's row layout.
pub type Sos = [f64; 6];

/// Which band a Butterworth filter passes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FilterKind {
    Lowpass,
    Highpass,
    Bandpass,
}

/// Cut-off frequency (low-/high-pass) or band edges (band-pass), in Hz.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Cutoff {
    Single(f64),
    Band(f64, f64),
}

impl From<f64> for Cutoff {
    fn from(hz: f64) -> Self {
        Cutoff::Single(hz)
    }
}

impl From<[f64; 2]> for Cutoff {
    fn from(hz: [f64; 2]) -> Self {
        Cutoff::Band(hz[0], hz[1])
    }
}

impl From<(f64, f64)> for Cutoff {
    fn from(hz: (f64, f64)) -> Self {
        Cutoff::Band(hz.0, hz.1)
    }
}

/// Transfer-function coefficients, `a[0] == 1`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TransferFunction {
    pub b: Vec<f64>,
    pub a: Vec<f64>,
}

/// A designed digital Butterworth filter in both representations. Only [`butter`] makes one
/// (no `Deserialize`), so the two representations always describe the same filter.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Butterworth {
    order: usize,
    kind: FilterKind,
    cutoff: Cutoff,
    rate_hz: f64,
    sos: Vec<Sos>,
    ba: TransferFunction,
}

impl Butterworth {
    /// Second-order sections, as `scipy.signal.butter(..., output='sos')`.
    pub fn sos(&self) -> &[Sos] {
        &self.sos
    }
    /// Transfer function, as `scipy.signal.butter(..., output='ba')`. Ill-conditioned at high
    /// order and low cut-off; prefer [`Butterworth::sos`].
    pub fn ba(&self) -> &TransferFunction {
        &self.ba
    }
    pub fn order(&self) -> usize {
        self.order
    }
    pub fn kind(&self) -> FilterKind {
        self.kind
    }
    pub fn cutoff(&self) -> Cutoff {
        self.cutoff
    }
    pub fn rate_hz(&self) -> f64 {
        self.rate_hz
    }
}

/// Designs a digital Butterworth filter of `order` (per pass) for sampling rate `rate_hz`.
///
/// `cutoff` is one frequency for low-/high-pass and `[low, high]` for band-pass (a band-pass
/// of order N has 2N poles, as in SciPy). Frequencies must lie strictly inside (0, Nyquist).
pub fn butter(
    order: usize,
    cutoff: impl Into<Cutoff>,
    kind: FilterKind,
    rate_hz: f64,
) -> Result<Butterworth, FilterError> {
    let cutoff = cutoff.into();
    if order == 0 {
        return Err(FilterError::ZeroOrder);
    }
    if order > MAX_ORDER {
        return Err(FilterError::OrderTooHigh { order });
    }
    if !(rate_hz.is_finite() && rate_hz > 0.0) {
        return Err(FilterError::InvalidRate { rate_hz });
    }
    let nyquist_hz = rate_hz / 2.0;
    let check = |cutoff_hz: f64| {
        if cutoff_hz.is_finite() && cutoff_hz > 0.0 && cutoff_hz < nyquist_hz {
            Ok(())
        } else {
            Err(FilterError::CutoffOutOfRange {
                cutoff_hz,
                nyquist_hz,
            })
        }
    };
    let (z, p, k) = match (kind, cutoff) {
        (FilterKind::Lowpass | FilterKind::Highpass, Cutoff::Single(fc)) => {
            check(fc)?;
            let warped = prewarp(fc / nyquist_hz);
            let (z, p, k) = buttap(order);
            if kind == FilterKind::Lowpass {
                lp2lp_zpk(z, p, k, warped)
            } else {
                lp2hp_zpk(z, p, k, warped)
            }
        }
        (FilterKind::Bandpass, Cutoff::Band(lo, hi)) => {
            check(lo)?;
            check(hi)?;
            if lo >= hi {
                return Err(FilterError::BandEdgesNotIncreasing {
                    low_hz: lo,
                    high_hz: hi,
                });
            }
            let w0 = prewarp(lo / nyquist_hz);
            let w1 = prewarp(hi / nyquist_hz);
            let (z, p, k) = buttap(order);
            lp2bp_zpk(z, p, k, (w0 * w1).sqrt(), w1 - w0)
        }
        (FilterKind::Bandpass, Cutoff::Single(_)) => {
            return Err(FilterError::CutoffCount {
                kind,
                expected: 2,
                got: 1,
            });
        }
        (_, Cutoff::Band(..)) => {
            return Err(FilterError::CutoffCount {
                kind,
                expected: 1,
                got: 2,
            });
        }
    };
    let (z, p, k) = bilinear_zpk(z, p, k, 2.0);
    let ba = TransferFunction {
        b: poly(&z).into_iter().map(|c| k * c.re).collect(),
        a: poly(&p).into_iter().map(|c| c.re).collect(),
    };
    let sos = zpk2sos(z, p, k);
    Ok(Butterworth {
        order,
        kind,
        cutoff,
        rate_hz,
        sos,
        ba,
    })
}

/// SciPy designs on the normalised scale fs = 2: `warped = 2·fs·tan(π·Wn/fs)`.
fn prewarp(wn: f64) -> f64 {
    let fs = 2.0;
    2.0 * fs * (std::f64::consts::PI * wn / fs).tan()
}

type Zpk = (Vec<C64>, Vec<C64>, f64);

/// Analog Butterworth prototype: no zeros, poles `-exp(iπm/(2N))`, m = -N+1, -N+3, …, N-1.
fn buttap(order: usize) -> Zpk {
    let n = order as f64;
    // NumPy evaluates `1j*pi*m/(2N)` as a complex division by (2N + 0j), i.e. Smith's
    // algorithm, which multiplies by the reciprocal 1/(2N) rather than dividing.
    let scl = 1.0 / (2.0 * n);
    let p = (0..order)
        .map(|i| {
            let m = -n + 1.0 + 2.0 * i as f64;
            let y = (std::f64::consts::PI * m) * scl;
            // cexp(0 + iy) = (cos y, sin y); the middle pole is exactly -1.
            let e = if y == 0.0 {
                C64::new(1.0, y)
            } else {
                C64::new(y.cos(), y.sin())
            };
            -e
        })
        .collect();
    (Vec::new(), p, 1.0)
}

fn lp2lp_zpk(z: Vec<C64>, p: Vec<C64>, k: f64, wo: f64) -> Zpk {
    let degree = p.len() - z.len();
    let w = C64::new(wo, 0.0);
    let z = z.into_iter().map(|z| w * z).collect();
    let p = p.into_iter().map(|p| w * p).collect();
    (z, p, k * wo.powf(degree as f64))
}

fn lp2hp_zpk(z: Vec<C64>, p: Vec<C64>, k: f64, wo: f64) -> Zpk {
    let degree = p.len() - z.len();
    let w = C64::new(wo, 0.0);
    let gain = cdiv(prod(z.iter().map(|z| -z)), prod(p.iter().map(|p| -p))).re;
    let mut z_hp: Vec<C64> = z.iter().map(|&z| cdiv(w, z)).collect();
    z_hp.extend(std::iter::repeat_n(C64::new(0.0, 0.0), degree));
    let p_hp = p.iter().map(|&p| cdiv(w, p)).collect();
    (z_hp, p_hp, k * gain)
}

fn lp2bp_zpk(z: Vec<C64>, p: Vec<C64>, k: f64, wo: f64, bw: f64) -> Zpk {
    let degree = p.len() - z.len();
    let half = C64::new(2.0, 0.0);
    let scale = |v: &C64| cdiv(C64::new(bw, 0.0) * v, half);
    let wo2 = wo * wo;
    let shift = |v: &[C64]| -> Vec<C64> {
        let lp: Vec<C64> = v.iter().map(scale).collect();
        let roots: Vec<C64> = lp
            .iter()
            .map(|&x| csqrt(x * x - C64::new(wo2, 0.0)))
            .collect();
        let mut out: Vec<C64> = lp.iter().zip(&roots).map(|(&x, &r)| x + r).collect();
        out.extend(lp.iter().zip(&roots).map(|(&x, &r)| x - r));
        out
    };
    let mut z_bp = shift(&z);
    z_bp.extend(std::iter::repeat_n(C64::new(0.0, 0.0), degree));
    let p_bp = shift(&p);
    (z_bp, p_bp, k * bw.powf(degree as f64))
}

fn bilinear_zpk(z: Vec<C64>, p: Vec<C64>, k: f64, fs: f64) -> Zpk {
    let degree = p.len() - z.len();
    let fs2 = C64::new(2.0 * fs, 0.0);
    let gain = cdiv(
        prod(z.iter().map(|&z| fs2 - z)),
        prod(p.iter().map(|&p| fs2 - p)),
    )
    .re;
    let mut z_z: Vec<C64> = z.iter().map(|&z| cdiv(fs2 + z, fs2 - z)).collect();
    z_z.extend(std::iter::repeat_n(C64::new(-1.0, 0.0), degree));
    let p_z = p.iter().map(|&p| cdiv(fs2 + p, fs2 - p)).collect();
    (z_z, p_z, k * gain)
}

/// `np.prod`: left-to-right product, 1 for an empty sequence.
fn prod(mut it: impl Iterator<Item = C64>) -> C64 {
    match it.next() {
        None => C64::new(1.0, 0.0),
        Some(first) => it.fold(first, |acc, v| acc * v),
    }
}

/// NumPy's complex division (Smith's algorithm, `loops_arithm_fp` / scalarmath).
pub(crate) fn cdiv(a: C64, b: C64) -> C64 {
    let (br_abs, bi_abs) = (b.re.abs(), b.im.abs());
    if br_abs >= bi_abs {
        if br_abs == 0.0 && bi_abs == 0.0 {
            return C64::new(a.re / br_abs, a.im / bi_abs);
        }
        let rat = b.im / b.re;
        let scl = 1.0 / (b.re + b.im * rat);
        C64::new((a.re + a.im * rat) * scl, (a.im - a.re * rat) * scl)
    } else {
        let rat = b.re / b.im;
        let scl = 1.0 / (b.im + b.re * rat);
        C64::new((a.re * rat + a.im) * scl, (a.im * rat - a.re) * scl)
    }
}

/// glibc's `csqrt` (principal branch) for finite arguments, which NumPy calls.
pub(crate) fn csqrt(x: C64) -> C64 {
    let (re, im) = (x.re, x.im);
    if im == 0.0 {
        return if re < 0.0 {
            C64::new(0.0, (-re).sqrt().copysign(im))
        } else {
            C64::new(re.sqrt().abs(), 0.0f64.copysign(im))
        };
    }
    if re == 0.0 {
        let r = (0.5 * im.abs()).sqrt();
        return C64::new(r, r.copysign(im));
    }
    let d = re.hypot(im);
    let (r, s) = if re > 0.0 {
        let r = (0.5 * (d + re)).sqrt();
        (r, 0.5 * (im / r))
    } else {
        let s = (0.5 * (d - re)).sqrt();
        ((0.5 * (im / s)).abs(), s)
    };
    C64::new(r, s.copysign(im))
}

/// `np.poly`: coefficients of ∏(x − rᵢ), highest power first, by repeated convolution with
/// `[1, −rᵢ]` in the given root order.
fn poly(roots: &[C64]) -> Vec<C64> {
    let mut a = vec![C64::new(1.0, 0.0)];
    for &r in roots {
        let mut next = Vec::with_capacity(a.len() + 1);
        next.push(a[0]);
        for i in 1..a.len() {
            next.push(a[i - 1] * -r + a[i]);
        }
        next.push(a[a.len() - 1] * -r);
        a = next;
    }
    a
}

fn is_real(c: &C64) -> bool {
    c.im == 0.0
}

/// SciPy's `_cplxreal`: one member (positive imaginary part) of each conjugate pair, averaged
/// with its partner, sorted by real part; then the real values, sorted.
fn cplxreal(z: &[C64]) -> (Vec<C64>, Vec<f64>) {
    let tol = 100.0 * f64::EPSILON;
    let mut z = z.to_vec();
    // lexsort((|imag|, real)): primary key real part, secondary |imag|; stable.
    z.sort_by(|a, b| {
        a.re.total_cmp(&b.re)
            .then_with(|| a.im.abs().total_cmp(&b.im.abs()))
    });
    let is_real_tol = |c: &C64| c.im.abs() <= tol * c.norm();
    let zr: Vec<f64> = z.iter().filter(|c| is_real_tol(c)).map(|c| c.re).collect();
    let zc: Vec<C64> = z.iter().filter(|c| !is_real_tol(c)).copied().collect();
    let mut zp: Vec<C64> = zc.iter().filter(|c| c.im > 0.0).copied().collect();
    let mut zn: Vec<C64> = zc.iter().filter(|c| c.im < 0.0).copied().collect();
    // Butterworth poles and zeros come in exact conjugate pairs, so zp and zn match in length.
    let n = zp.len().min(zn.len());
    zp.truncate(n);
    zn.truncate(n);
    // Runs of (nearly) equal real part are sorted by |imag|.
    let mut start = 0;
    while start < n {
        let mut stop = start;
        while stop + 1 < n && zp[stop + 1].re - zp[stop].re <= tol * zp[stop].norm() {
            stop += 1;
        }
        if stop > start {
            for chunk in [&mut zp[start..=stop], &mut zn[start..=stop]] {
                chunk.sort_by(|a, b| a.im.abs().total_cmp(&b.im.abs()));
            }
        }
        start = stop + 1;
    }
    let two = C64::new(2.0, 0.0);
    let zc = zp
        .iter()
        .zip(&zn)
        .map(|(&p, &n)| cdiv(p + n.conj(), two))
        .collect();
    (zc, zr)
}

/// SciPy's `_nearest_real_complex_idx`: index of the element of `fro` nearest to `to`
/// (stable order, as NumPy's argsort is for these short arrays), restricted to real or
/// complex elements on request.
fn nearest_idx(fro: &[C64], to: C64, which: Which) -> Option<usize> {
    let mut order: Vec<usize> = (0..fro.len()).collect();
    order.sort_by(|&i, &j| (fro[i] - to).norm().total_cmp(&(fro[j] - to).norm()));
    order.into_iter().find(|&i| match which {
        Which::Any => true,
        Which::Real => is_real(&fro[i]),
        Which::Complex => !is_real(&fro[i]),
    })
}

#[derive(Clone, Copy)]
enum Which {
    Any,
    Real,
    Complex,
}

/// Index of the pole closest to the unit circle (first one on ties, as `np.argmin`).
fn idx_worst(p: &[C64]) -> usize {
    let mut best = 0;
    for i in 1..p.len() {
        if (1.0 - p[i].norm()).abs() < (1.0 - p[best].norm()).abs() {
            best = i;
        }
    }
    best
}

/// Removes and returns `v[idx]`; a zero at the origin if there is none (cannot happen for
/// Butterworth filters, whose digital forms have as many zeros as poles).
fn take(v: &mut Vec<C64>, idx: Option<usize>) -> C64 {
    match idx {
        Some(i) if i < v.len() => v.remove(i),
        _ => C64::new(0.0, 0.0),
    }
}

/// `_single_zpksos`: one section from up to two zeros and two poles, right-aligned.
fn single_sos(z: &[C64], p: &[C64]) -> Sos {
    let b = poly(z);
    let a = poly(p);
    let mut sos = [0.0; 6];
    for (i, c) in b.iter().enumerate() {
        sos[3 - b.len() + i] = c.re;
    }
    for (i, c) in a.iter().enumerate() {
        sos[6 - a.len() + i] = c.re;
    }
    sos
}

/// SciPy's `zpk2sos(z, p, k, pairing='nearest')` for a digital filter: pair each pole
/// (worst, i.e. nearest the unit circle, last) with its nearest zero; gain into section 0.
fn zpk2sos(z: Vec<C64>, p: Vec<C64>, k: f64) -> Vec<Sos> {
    let mut z = z;
    let mut p = p;
    let zero = C64::new(0.0, 0.0);
    // Same number of poles and zeros (Butterworth digital filters already have that).
    while p.len() < z.len() {
        p.push(zero);
    }
    while z.len() < p.len() {
        z.push(zero);
    }
    let n_sections = p.len().div_ceil(2);
    if p.len() % 2 == 1 {
        p.push(zero);
        z.push(zero);
    }
    let join = |(c, r): (Vec<C64>, Vec<f64>)| -> Vec<C64> {
        c.into_iter()
            .chain(r.into_iter().map(|r| C64::new(r, 0.0)))
            .collect()
    };
    let mut z = join(cplxreal(&z));
    let mut p = join(cplxreal(&p));

    let mut sos = vec![[0.0; 6]; n_sections];
    for si in (0..n_sections).rev() {
        let p1 = p.remove(idx_worst(&p));
        let n_real_p = p.iter().filter(|c| is_real(c)).count();
        let n_real_z = z.iter().filter(|c| is_real(c)).count();
        if is_real(&p1) && n_real_p == 0 {
            // Last remaining real pole: pair it with the nearest real zero.
            let z1 = {
                let i = nearest_idx(&z, p1, Which::Real);
                take(&mut z, i)
            };
            sos[si] = single_sos(&[z1, zero], &[p1, zero]);
        } else if p.len() + 1 == z.len() && !is_real(&p1) && n_real_p == 1 && n_real_z == 1 {
            // One real pole and one real zero left: they must share a section, so this
            // complex pole takes a complex zero.
            let z1 = {
                let i = nearest_idx(&z, p1, Which::Complex);
                take(&mut z, i)
            };
            sos[si] = single_sos(&[z1, z1.conj()], &[p1, p1.conj()]);
        } else {
            let p2 = if is_real(&p1) {
                let real_idx: Vec<usize> = (0..p.len()).filter(|&i| is_real(&p[i])).collect();
                let reals: Vec<C64> = real_idx.iter().map(|&i| p[i]).collect();
                p.remove(real_idx[idx_worst(&reals)])
            } else {
                p1.conj()
            };
            if z.is_empty() {
                sos[si] = single_sos(&[], &[p1, p2]);
            } else {
                let z1 = {
                    let i = nearest_idx(&z, p1, Which::Any);
                    take(&mut z, i)
                };
                if !is_real(&z1) {
                    sos[si] = single_sos(&[z1, z1.conj()], &[p1, p2]);
                } else if let Some(zj) = nearest_idx(&z, p1, Which::Real) {
                    let z2 = z.remove(zj);
                    sos[si] = single_sos(&[z1, z2], &[p1, p2]);
                } else {
                    sos[si] = single_sos(&[z1], &[p1, p2]);
                }
            }
        }
    }
    for c in &mut sos[0][..3] {
        *c *= k;
    }
    sos
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csqrt_matches_principal_branch() {
        for &(re, im) in &[
            (3.0, 4.0),
            (-3.0, 4.0),
            (-3.0, -4.0),
            (-4.0, 0.0),
            (0.0, -2.0),
        ] {
            let s = csqrt(C64::new(re, im));
            let back = s * s;
            assert!((back.re - re).abs() < 1e-14 && (back.im - im).abs() < 1e-14);
            assert!(s.re >= 0.0);
        }
    }

    #[test]
    fn smith_division_inverts_multiplication() {
        let a = C64::new(1.5, -2.25);
        let b = C64::new(-0.3, 7.0);
        let q = cdiv(a * b, b);
        assert!((q - a).norm() < 1e-15);
    }
}
