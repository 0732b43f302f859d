//! Correlation statistics for the thesis's speed–push-off analysis.
//!
//! This module owns [`pearson`]: Pearson's r with its two-sided p-value (Student t with
//! n − 2 degrees of freedom, computed as SciPy does through the equivalent beta
//! distribution), the Fisher-z 95 % confidence interval, R², and the ordinary-least-squares
//! slope and intercept of y on x. The arithmetic follows `scipy.stats.pearsonr` and
//! `scipy.stats.linregress` (SciPy 1.17) so the golden tests can compare at 1e-12 relative.
//!
//! A correlation that cannot be computed (n < 3, a constant variable, non-finite input,
//! mismatched lengths) is an [`Undefined`] with the reason, never NaN: reports and JSON must
//! not carry NaN (brief, "Conventions").
//!
//! Note for callers: r across a subject's trials equals r of the changes from that subject's
//! Baseline *when the Baseline trial is included* (its change is 0), because subtracting a
//! constant does not change r. Pooling changes across subjects is not the same as pooling raw
//! values (each subject is shifted by a different baseline).

use serde::{Deserialize, Serialize};

/// z value with Φ(z) = 0.975, `scipy.special.ndtri(0.975)`. A constant because statrs'
/// normal quantile is accurate only to ~1e-12 here, and the interval should use exactly
/// SciPy's value; `tests/stats_golden.rs` checks it against statrs.
pub const Z_975: f64 = 1.959_963_984_540_054;

/// Pearson correlation of paired samples with its inference and the OLS line y = slope·x +
/// intercept.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Correlation {
    pub n: usize,
    pub r: f64,
    /// Two-sided p-value of H0: ρ = 0 (Student t, n − 2 degrees of freedom).
    pub p: f64,
    pub r2: f64,
    pub slope: f64,
    pub intercept: f64,
    /// 95 % confidence interval of r by Fisher's z. With n = 3 the standard error is infinite
    /// and the interval is [−1, 1] (as SciPy returns); with |r| = 1 it is [r, r].
    pub ci95: [f64; 2],
}

/// Why a correlation could not be computed.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, thiserror::Error)]
#[error("correlation undefined: {reason}")]
pub struct Undefined {
    pub reason: String,
}

impl Undefined {
    fn new(reason: impl Into<String>) -> Self {
        Self {
            reason: reason.into(),
        }
    }
}

/// NumPy's pairwise summation (`pairwise_sum` in `loops_utils.h`), so that means agree with
/// `np.mean` to the last bit: sequential below 8 values, 8 interleaved accumulators up to 128,
/// recursive halving above.
fn pairwise_sum(a: &[f64]) -> f64 {
    let n = a.len();
    if n < 8 {
        let mut res = 0.0;
        for &v in a {
            res += v;
        }
        res
    } else if n <= 128 {
        let mut r = [0.0; 8];
        r.copy_from_slice(&a[..8]);
        let mut i = 8;
        while i < n - n % 8 {
            for (j, rj) in r.iter_mut().enumerate() {
                *rj += a[i + j];
            }
            i += 8;
        }
        let mut res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        for &v in &a[i..] {
            res += v;
        }
        res
    } else {
        let mut n2 = n / 2;
        n2 -= n2 % 8;
        pairwise_sum(&a[..n2]) + pairwise_sum(&a[n2..])
    }
}

fn mean(a: &[f64]) -> f64 {
    pairwise_sum(a) / a.len() as f64
}

/// Pearson's r between `x` and `y` with p, R², 95 % CI and the OLS slope and intercept.
pub fn pearson(x: &[f64], y: &[f64]) -> Result<Correlation, Undefined> {
    if x.len() != y.len() {
        return Err(Undefined::new(format!(
            "x has {} values but y has {}",
            x.len(),
            y.len()
        )));
    }
    let n = x.len();
    if n < 3 {
        return Err(Undefined::new(format!(
            "n = {n}: at least 3 pairs are needed (n − 2 degrees of freedom)"
        )));
    }
    for (name, v) in [("x", x), ("y", y)] {
        if let Some(i) = v.iter().position(|v| !v.is_finite()) {
            return Err(Undefined::new(format!("{name}[{i}] is not finite")));
        }
    }
    // Exactly constant input (SciPy's test: all equal to the first value).
    for (name, v) in [("x", x), ("y", y)] {
        if v.iter().all(|&e| e == v[0]) {
            return Err(Undefined::new(format!(
                "{name} has zero variance (all {n} values equal)"
            )));
        }
    }

    let xmean = mean(x);
    let ymean = mean(y);
    let xm: Vec<f64> = x.iter().map(|v| v - xmean).collect();
    let ym: Vec<f64> = y.iter().map(|v| v - ymean).collect();
    // Scale by the largest deviation before squaring (SciPy: avoids overflow).
    let norm = |d: &[f64]| {
        let max = d.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let sq: Vec<f64> = d.iter().map(|v| (v / max) * (v / max)).collect();
        max * pairwise_sum(&sq).sqrt()
    };
    let (normx, normy) = (norm(&xm), norm(&ym));
    if normx == 0.0 || normy == 0.0 {
        // Values differ only below the rounding of the mean.
        return Err(Undefined::new(
            "zero variance after centring (values equal to within rounding)",
        ));
    }
    let r = xm
        .iter()
        .zip(&ym)
        .map(|(a, b)| (a / normx) * (b / normy))
        .sum::<f64>()
        .clamp(-1.0, 1.0);

    // Under H0, (r + 1)/2 ~ Beta(n/2 − 1, n/2 − 1); the two-sided p is twice the tail beyond
    // r, which equals the Student-t test with n − 2 degrees of freedom. SciPy evaluates the
    // upper tail (r > 0) as betaincc(ab, ab, (r + 1)/2), i.e. I_{1 − (r+1)/2}(ab, ab), and the
    // lower tail as betainc(ab, ab, (r + 1)/2). The rounding of r + 1 is kept on purpose: near
    // |r| = 1 the p-value is so sensitive to the last bit of r (a factor n/2 − 1 on the
    // relative error of 1 − |r|) that skipping it would move p away from SciPy's.
    let ab = n as f64 / 2.0 - 1.0;
    let tail_x = if r >= 0.0 {
        1.0 - (r + 1.0) / 2.0
    } else {
        (r + 1.0) / 2.0
    };
    let p = if tail_x == 0.0 {
        0.0
    } else {
        let tail = statrs::function::beta::checked_beta_reg(ab, ab, tail_x)
            .map_err(|e| Undefined::new(format!("p-value not computable: {e}")))?;
        (2.0 * tail).min(1.0)
    };

    let ci95 = if n <= 3 {
        [-1.0, 1.0]
    } else {
        let zr = r.atanh();
        let se = (1.0 / (n as f64 - 3.0)).sqrt();
        [(zr - Z_975 * se).tanh(), (zr + Z_975 * se).tanh()]
    };

    // linregress: population (co)variances from np.cov(x, y, bias=1); the 1/n cancels in
    // the slope but is kept so the rounding follows SciPy's.
    let nf = n as f64;
    let ssxm = xm.iter().map(|v| v * v).sum::<f64>() / nf;
    let ssxym = xm.iter().zip(&ym).map(|(a, b)| a * b).sum::<f64>() / nf;
    let slope = ssxym / ssxm;
    let intercept = ymean - slope * xmean;

    Ok(Correlation {
        n,
        r,
        p,
        r2: r * r,
        slope,
        intercept,
        ci95,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pairwise_sum_is_exact_on_integers() {
        for n in [0usize, 1, 7, 8, 9, 127, 128, 129, 1000] {
            let v: Vec<f64> = (0..n).map(|i| i as f64).collect();
            assert_eq!(pairwise_sum(&v), (n * n.saturating_sub(1) / 2) as f64);
        }
    }
}
