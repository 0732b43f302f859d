//! The continuous set-point path (thesis eq. 59 in the limit of fine discretisation): a
//! swing's recorded nominal q_c(t) as one Chebyshev series per joint, and the point of that
//! path nearest to the current (q_c, q̇_c).
//!
//! Why a global series and not the samples themselves: the set point enters the vector field,
//! and the integrator's error control resolves every kink of it. Holding the nearest sample
//! makes the field jump; interpolating between samples (linearly, or by quintics that match
//! position, velocity and acceleration at both ends) leaves a jump in some derivative at
//! every sample, and a return map then took 107–349 ms against 25.5 ms with the series and
//! 4.1 ms for the coordination controller (gait (3), 1 ms samples; `cargo bench -p
//! gaitlab-fit --bench scenario -- return_map`). One series of degree [`DEGREE`] over the swing is C^∞,
//! and it fits the recorded positions to 1e-13 rad and velocities to 1e-11 rad/s on gait (3)
//! (its accelerations are then better than the samples' central differences).

use nalgebra::{DMatrix, DVector};

/// Degree of each joint's Chebyshev series (fewer if the swing has fewer samples). Measured
/// on gait (3)'s swings (425 and 341 samples at 1 ms): degree 20 fits positions to 2e-9 rad,
/// 30 to 6e-13, 40 to 9e-14, with no gain beyond.
pub const DEGREE: usize = 36;

/// A swing's nominal path q_c(t) over its samples' span [t0, t1], extended by one sample
/// interval at each end (the swing's own first and last instants, which a table of central
/// differences drops). The samples themselves stay with their owner ([`super::NominalSwing`]),
/// which passes them to [`SmoothPath::nearest`] for the coarse search.
#[derive(Debug, Clone, PartialEq)]
pub struct SmoothPath {
    t0: f64,
    t1: f64,
    /// The span the path is evaluated on: [t0, t1] and one sample interval either side.
    lo: f64,
    hi: f64,
    /// Chebyshev coefficients per joint.
    coef: [Vec<f64>; 2],
    n: usize,
    /// The sample times the path was fitted at.
    t: Vec<f64>,
}

/// T_k(x) and its first three derivatives in x, k = 0..=deg.
fn chebyshev(x: f64, deg: usize, out: &mut [[f64; 4]]) {
    out[0] = [1.0, 0.0, 0.0, 0.0];
    if deg == 0 {
        return;
    }
    out[1] = [x, 1.0, 0.0, 0.0];
    for k in 1..deg {
        let (a, b) = (out[k], out[k - 1]);
        out[k + 1] = [
            2.0 * x * a[0] - b[0],
            2.0 * a[0] + 2.0 * x * a[1] - b[1],
            4.0 * a[1] + 2.0 * x * a[2] - b[2],
            6.0 * a[2] + 2.0 * x * a[3] - b[3],
        ];
    }
}

impl SmoothPath {
    /// Least-squares fit to samples (t, q_c, q̇_c) of `n` joints, the velocity rows weighted by
    /// a quarter of the swing's duration (so both kinds of row weigh alike). `None` with fewer
    /// than two samples or times that do not increase.
    pub fn fit(t: &[f64], q: &[[f64; 2]], v: &[[f64; 2]], n: usize) -> Option<Self> {
        let len = t.len();
        if len < 2 || q.len() != len || v.len() != len || !t.windows(2).all(|w| w[1] > w[0]) {
            return None;
        }
        let (t0, t1) = (t[0], t[len - 1]);
        let deg = DEGREE.min(len - 1);
        let scale = 2.0 / (t1 - t0);
        let w = (t1 - t0) / 4.0;
        let mut a = DMatrix::zeros(2 * len, deg + 1);
        let mut basis = vec![[0.0; 4]; deg + 1];
        for (r, &tr) in t.iter().enumerate() {
            chebyshev(scale * (tr - t0) - 1.0, deg, &mut basis);
            for (k, b) in basis.iter().enumerate() {
                a[(r, k)] = b[0];
                a[(len + r, k)] = w * scale * b[1];
            }
        }
        let svd = a.svd(true, true);
        let mut coef = [Vec::new(), Vec::new()];
        for (i, c) in coef.iter_mut().enumerate().take(n) {
            let b = DVector::from_iterator(
                2 * len,
                q.iter().map(|p| p[i]).chain(v.iter().map(|p| w * p[i])),
            );
            let x = svd.solve(&b, 1e-14).ok()?;
            *c = x.iter().copied().collect();
        }
        Some(Self {
            t0,
            t1,
            lo: t0 - (t[1] - t[0]),
            hi: t1 + (t[len - 1] - t[len - 2]),
            coef,
            n,
            t: t.to_vec(),
        })
    }

    /// (Q, V, A, jerk) per joint at time `t`, clamped to the path's span.
    pub fn eval(&self, t: f64) -> [[f64; 2]; 4] {
        let t = t.clamp(self.lo, self.hi);
        let scale = 2.0 / (self.t1 - self.t0);
        let deg = self.coef[0].len() - 1;
        let mut basis = [[0.0; 4]; DEGREE + 1];
        chebyshev(scale * (t - self.t0) - 1.0, deg, &mut basis);
        let mut out = [[0.0; 2]; 4];
        for i in 0..self.n {
            for (k, c) in self.coef[i].iter().enumerate() {
                let mut f = 1.0;
                for (d, o) in out.iter_mut().enumerate() {
                    o[i] += c * basis[k][d] * f;
                    f *= scale;
                }
            }
        }
        out
    }

    /// The set point (Q_d, V_d, A_d) nearest to (q_c, q̇_c) in |q_c − Q|² + τ²|q̇_c − V|²:
    /// the nearest of the samples `q`, `v` (those the path was fitted to) by a scan of the
    /// whole swing, then Newton on the distance's derivative in t between that sample's
    /// neighbours.
    pub fn nearest(
        &self,
        q: &[[f64; 2]],
        v: &[[f64; 2]],
        qc: &[f64; 2],
        qcd: &[f64; 2],
        tau_s: f64,
    ) -> [[f64; 2]; 3] {
        debug_assert!(q.len() == self.t.len() && v.len() == self.t.len());
        let n = self.n;
        let tau2 = tau_s * tau_s;
        let dist = |q: &[f64; 2], v: &[f64; 2]| -> f64 {
            (0..n)
                .map(|i| (qc[i] - q[i]).powi(2) + tau2 * (qcd[i] - v[i]).powi(2))
                .sum()
        };
        let (mut k_best, mut d_best) = (0, f64::INFINITY);
        for (k, (qk, vk)) in q.iter().zip(v).enumerate() {
            let d = dist(qk, vk);
            if d < d_best {
                (k_best, d_best) = (k, d);
            }
        }
        let last = self.t.len() - 1;
        let lo = if k_best == 0 {
            self.lo
        } else {
            self.t[k_best - 1]
        };
        let hi = if k_best == last {
            self.hi
        } else {
            self.t[k_best + 1]
        };
        let mut t = self.t[k_best];
        for _ in 0..20 {
            let [q, v, a, j] = self.eval(t);
            let (mut g, mut hess) = (0.0, 0.0);
            for i in 0..n {
                let (eq, ev) = (q[i] - qc[i], v[i] - qcd[i]);
                g += eq * v[i] + tau2 * ev * a[i];
                hess += v[i] * v[i] + eq * a[i] + tau2 * (a[i] * a[i] + ev * j[i]);
            }
            if hess <= 0.0 {
                break;
            }
            let next = (t - g / hess).clamp(lo, hi);
            let done = (next - t).abs() <= 1e-15 * (self.t1 - self.t0);
            t = next;
            if done {
                break;
            }
        }
        let [q, v, a, _] = self.eval(t);
        [q, v, a]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fit_reproduces_a_smooth_trajectory_and_its_derivatives() {
        // q(t) = (sin 5t, e^{−t}), t ∈ [0, 0.6] at 1 ms: a series of degree 36 holds both to
        // round-off, and its derivatives are the analytic ones
        let t: Vec<f64> = (0..=600).map(|k| k as f64 * 1e-3).collect();
        let q: Vec<[f64; 2]> = t.iter().map(|&t| [(5.0 * t).sin(), (-t).exp()]).collect();
        let v: Vec<[f64; 2]> = t
            .iter()
            .map(|&t| [5.0 * (5.0 * t).cos(), -(-t).exp()])
            .collect();
        let p = SmoothPath::fit(&t, &q, &v, 2).unwrap();
        for &tt in &[0.0, 0.1234, 0.3, 0.5999] {
            let [q, v, a, j] = p.eval(tt);
            let s = (5.0 * tt).sin();
            let c = (5.0 * tt).cos();
            let e = (-tt).exp();
            assert!(
                (q[0] - s).abs() < 1e-12 && (q[1] - e).abs() < 1e-12,
                "q at {tt}"
            );
            assert!(
                (v[0] - 5.0 * c).abs() < 1e-9 && (v[1] + e).abs() < 1e-9,
                "v at {tt}"
            );
            assert!(
                (a[0] + 25.0 * s).abs() < 1e-6 && (a[1] - e).abs() < 1e-6,
                "a at {tt}"
            );
            assert!((j[0] + 125.0 * c).abs() < 1e-3, "jerk at {tt}");
        }
    }

    #[test]
    fn the_nearest_point_is_the_state_on_the_path_and_moves_smoothly_off_it() {
        let t: Vec<f64> = (0..=500).map(|k| k as f64 * 1e-3).collect();
        let w = 2.0 * std::f64::consts::PI;
        let q: Vec<[f64; 2]> = t.iter().map(|&t| [(w * t).sin(), 0.0]).collect();
        let v: Vec<[f64; 2]> = t.iter().map(|&t| [w * (w * t).cos(), 0.0]).collect();
        let p = SmoothPath::fit(&t, &q, &v, 1).unwrap();
        let nearest = |x: &[f64; 2], xd: &[f64; 2]| p.nearest(&q, &v, x, xd, 0.2);
        // on the path between samples: the set point is the state itself
        let tt = 0.31234;
        let [q0, v0, ..] = p.eval(tt);
        let [sq, sv, sa] = nearest(&q0, &v0);
        assert!((sq[0] - q0[0]).abs() < 1e-12 && (sv[0] - v0[0]).abs() < 1e-10);
        assert!((sa[0] + w * w * (w * tt).sin()).abs() < 1e-6);
        // the turning point's two branches (t = 0.2 and 0.3 pass the same position) stay apart
        let up = nearest(&[(w * 0.2).sin(), 0.0], &[w * (w * 0.2).cos(), 0.0]);
        let down = nearest(&[(w * 0.3).sin(), 0.0], &[w * (w * 0.3).cos(), 0.0]);
        assert!(up[1][0] > 0.0 && down[1][0] < 0.0);
        // off the path, a small change of the state moves the set point by a small amount
        // (no jump to a sample): the centred difference quotient is finite and consistent
        let x = [(w * tt).sin() + 0.01, 0.0];
        let xd = [w * (w * tt).cos(), 0.0];
        let d = |h: f64| nearest(&[x[0] + h, 0.0], &xd)[0][0];
        let (g1, g2) = ((d(1e-5) - d(-1e-5)) / 2e-5, (d(1e-6) - d(-1e-6)) / 2e-6);
        assert!((g1 - g2).abs() < 1e-4 * g1.abs().max(1.0), "{g1} vs {g2}");
    }
}
