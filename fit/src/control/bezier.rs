//! Bézier polynomials of degree M (eq. 52) with their first two derivatives, on fixed-size
//! coefficient arrays so that evaluating them in the integration loop never allocates.

/// Highest supported degree.
pub const MAX_DEGREE: usize = 10;

/// b(s) = Σ α_k C(M,k) s^k (1 − s)^(M−k).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bezier {
    /// Degree M.
    pub degree: usize,
    /// Coefficients α_0..α_M (the rest unused). After changing them call [`Bezier::refresh`].
    pub alpha: [f64; MAX_DEGREE + 1],
    /// The same polynomial in the monomial basis, b(s) = Σ c_j s^j (for fast evaluation).
    mono: [f64; MAX_DEGREE + 1],
}

/// Σ c_k C(d,k) s^k (1−s)^(d−k), by de Casteljau's algorithm (stable, no powers).
fn bernstein_sum(c: &[f64], s: f64) -> f64 {
    let d = c.len() - 1;
    let mut w = [0.0; MAX_DEGREE + 1];
    w[..=d].copy_from_slice(c);
    for r in 1..=d {
        for k in 0..=d - r {
            w[k] = (1.0 - s) * w[k] + s * w[k + 1];
        }
    }
    w[0]
}

impl Bezier {
    /// From coefficients (degree = len − 1, 1 ≤ degree ≤ MAX_DEGREE).
    pub fn new(coeffs: &[f64]) -> Option<Self> {
        if coeffs.len() < 2
            || coeffs.len() > MAX_DEGREE + 1
            || coeffs.iter().any(|c| !c.is_finite())
        {
            return None;
        }
        let mut alpha = [0.0; MAX_DEGREE + 1];
        alpha[..coeffs.len()].copy_from_slice(coeffs);
        let mut b = Self {
            degree: coeffs.len() - 1,
            alpha,
            mono: [0.0; MAX_DEGREE + 1],
        };
        b.refresh();
        Some(b)
    }

    /// Recompute the monomial form after `alpha` changed:
    /// c_j = C(M, j) Σ_{i ≤ j} (−1)^{j−i} C(j, i) α_i.
    pub fn refresh(&mut self) {
        let m = self.degree;
        let binom = |n: usize, k: usize| -> f64 {
            let mut b = 1.0;
            for i in 0..k {
                b = b * (n - i) as f64 / (i + 1) as f64;
            }
            b
        };
        self.mono = [0.0; MAX_DEGREE + 1];
        for j in 0..=m {
            let mut acc = 0.0;
            for i in 0..=j {
                let sign = if (j - i) % 2 == 0 { 1.0 } else { -1.0 };
                acc += sign * binom(j, i) * self.alpha[i];
            }
            self.mono[j] = binom(m, j) * acc;
        }
    }

    /// Coefficients in use.
    pub fn coefficients(&self) -> &[f64] {
        &self.alpha[..=self.degree]
    }

    /// (b, db/ds, d²b/ds²) at s (the polynomial is evaluated as is outside [0, 1]); Horner
    /// on the monomial form.
    pub fn eval(&self, s: f64) -> (f64, f64, f64) {
        let c = &self.mono;
        let (mut b, mut db, mut ddb) = (0.0, 0.0, 0.0);
        for j in (0..=self.degree).rev() {
            ddb = ddb * s + 2.0 * db;
            db = db * s + b;
            b = b * s + c[j];
        }
        (b, db, ddb)
    }

    /// (b, db/ds, d²b/ds²) by de Casteljau on the Bernstein form (reference for tests).
    pub fn eval_bernstein(&self, s: f64) -> (f64, f64, f64) {
        let m = self.degree;
        let a = self.coefficients();
        let b = bernstein_sum(a, s);
        let mut d1 = [0.0; MAX_DEGREE];
        for k in 0..m {
            d1[k] = m as f64 * (a[k + 1] - a[k]);
        }
        let db = bernstein_sum(&d1[..m], s);
        let ddb = if m >= 2 {
            let mut d2 = [0.0; MAX_DEGREE];
            for k in 0..m - 1 {
                d2[k] = (m - 1) as f64 * (d1[k + 1] - d1[k]);
            }
            bernstein_sum(&d2[..m - 1], s)
        } else {
            0.0
        };
        (b, db, ddb)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endpoint_identities_and_derivatives() {
        let a = [0.3, -0.2, 1.1, 0.7, -0.4, 0.9];
        let b = Bezier::new(&a).unwrap();
        let (b0, d0, _) = b.eval(0.0);
        let (b1, d1, _) = b.eval(1.0);
        // monomial-form rounding: coefficients up to ~50 cancel to O(1)
        assert!((b0 - a[0]).abs() < 1e-15 && (b1 - a[5]).abs() < 1e-13);
        assert!((d0 - 5.0 * (a[1] - a[0])).abs() < 1e-13);
        assert!((d1 - 5.0 * (a[5] - a[4])).abs() < 1e-13);
        // derivatives against central differences
        for s in [0.1, 0.37, 0.8, 1.2] {
            let h = 1e-5;
            let (_, d, dd) = b.eval(s);
            let fd = (b.eval(s + h).0 - b.eval(s - h).0) / (2.0 * h);
            let fdd = (b.eval(s + h).1 - b.eval(s - h).1) / (2.0 * h);
            assert!((d - fd).abs() < 1e-8 && (dd - fdd).abs() < 1e-7);
        }
        // the fast monomial form equals de Casteljau on the Bernstein form
        for s in [-0.1, 0.0, 0.25, 0.5, 0.9, 1.0, 1.3] {
            let (x, y) = (b.eval(s), b.eval_bernstein(s));
            assert!(
                (x.0 - y.0).abs() < 1e-13 && (x.1 - y.1).abs() < 1e-12 && (x.2 - y.2).abs() < 1e-11
            );
        }
        // constant coefficients give a constant (Bernstein weights sum to 1)
        let c = Bezier::new(&[2.5; 6]).unwrap();
        assert!((c.eval(0.42).0 - 2.5).abs() < 1e-14);
    }
}
