//! The continuous set-point path (thesis eq. 59 in the limit of fine discretisation): a
//! swing's recorded nominal q_c(t) as one Chebyshev series per joint, and the point of that
//! path nearest to the current (q_c, q̇_c).
//!
//! Why a global series and not the samples themselves: the set point enters the vector field,
//! and the integrator's error control resolves every kink of it. Holding the nearest sample
//! makes the field jump; interpolating between samples (linearly, or by quintics that match
//! position, velocity and acceleration at both ends) leaves a jump in some derivative at
//! every sample, and a return map then took 107–349 ms against 25.5 ms with the series (10.8
//! ms since the projection was sped up: Clenshaw, a Newton tolerance, a block-pruned scan)
//! and 4.1 ms for the coordination controller (gait (3), 1 ms samples; `cargo bench -p
//! gaitlab-fit --bench scenario -- return_map`). One series of degree [`DEGREE`] over the
//! swing is C^∞, and it fits the recorded positions to 1e-13 rad and velocities to 1e-11
//! rad/s on gait (3) (its accelerations are then better than the samples' central
//! differences).

use nalgebra::{DMatrix, DVector};

/// Degree of each joint's Chebyshev series (fewer if the swing has fewer samples). Measured
/// on gait (3)'s swings (425 and 341 samples at 1 ms): degree 20 fits positions to 2e-9 rad,
/// 30 to 6e-13, 40 to 9e-14, with no gain beyond.
pub const DEGREE: usize = 36;

/// Most blocks a path's samples are grouped into for the coarse search (their bounds sit on
/// the stack of [`SmoothPath::nearest`]).
const MAX_BLOCKS: usize = 64;

/// Fewest samples per block: small enough that the block nearest a state holds few samples
/// to scan, large enough that bounding each block costs less than scanning it.
const MIN_BLOCK: usize = 16;

/// Newton on the distance along the path stops once its step is below this fraction of the
/// swing's duration (4e-10 s on a 0.4 s swing, under 1e-6 of the 1 ms sample interval). It
/// converges quadratically from the nearest sample, so the point is then exact to round-off,
/// and the last step is applied by Taylor expansion rather than by another evaluation.
const NEWTON_STEP_TOL: f64 = 1e-9;

/// The bounding box of a run of samples in q and in q̇, per joint: a lower bound on the
/// distance from a state to any of them, so the coarse search scans only the blocks that can
/// hold the nearest sample.
#[derive(Debug, Clone, PartialEq)]
struct Block {
    start: usize,
    end: usize,
    q: [[f64; 2]; 2],
    v: [[f64; 2]; 2],
}

impl Block {
    fn of(start: usize, end: usize, q: &[[f64; 2]], v: &[[f64; 2]]) -> Self {
        let mut b = Self {
            start,
            end,
            q: [[f64::INFINITY, f64::NEG_INFINITY]; 2],
            v: [[f64::INFINITY, f64::NEG_INFINITY]; 2],
        };
        for k in start..end {
            for i in 0..2 {
                b.q[i] = [b.q[i][0].min(q[k][i]), b.q[i][1].max(q[k][i])];
                b.v[i] = [b.v[i][0].min(v[k][i]), b.v[i][1].max(v[k][i])];
            }
        }
        b
    }

    fn lower_bound(&self, qc: &[f64; 2], qcd: &[f64; 2], n: usize, tau2: f64) -> f64 {
        let gap = |x: f64, [lo, hi]: [f64; 2]| (lo - x).max(x - hi).max(0.0);
        (0..n)
            .map(|i| gap(qc[i], self.q[i]).powi(2) + tau2 * gap(qcd[i], self.v[i]).powi(2))
            .sum()
    }
}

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
    /// Chebyshev coefficients in x ∈ [−1, 1] of q, q̇, q̈ and the jerk of each joint, in
    /// time units, interleaved (lane 4·joint + derivative) so that one Clenshaw recurrence
    /// evaluates all eight series at once.
    series: Vec<[f64; 8]>,
    n: usize,
    /// The sample times the path was fitted at.
    t: Vec<f64>,
    /// The samples grouped for the coarse search of [`SmoothPath::nearest`].
    blocks: Vec<Block>,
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

/// The Chebyshev coefficients of the derivative of Σ c_k T_k(x), one degree lower (the
/// standard recurrence d_{k−1} = d_{k+1} + 2k·c_k, with d_0 halved).
fn derivative(c: &[f64]) -> Vec<f64> {
    let n = c.len() - 1;
    if n == 0 {
        return vec![0.0];
    }
    let mut d = vec![0.0; n + 2];
    for k in (1..=n).rev() {
        d[k - 1] = d[k + 1] + 2.0 * k as f64 * c[k];
    }
    d[0] /= 2.0;
    d.truncate(n);
    d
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
        let mut series = vec![[0.0; 8]; deg + 1];
        for i in 0..n {
            let b = DVector::from_iterator(
                2 * len,
                q.iter().map(|p| p[i]).chain(v.iter().map(|p| w * p[i])),
            );
            let mut c: Vec<f64> = svd.solve(&b, 1e-14).ok()?.iter().copied().collect();
            let mut f = 1.0;
            for d in 0..4 {
                for (k, ck) in c.iter().enumerate() {
                    series[k][4 * i + d] = ck * f;
                }
                c = derivative(&c);
                f *= scale;
            }
        }
        let size = MIN_BLOCK.max(len.div_ceil(MAX_BLOCKS));
        let blocks = (0..len)
            .step_by(size)
            .map(|s| Block::of(s, (s + size).min(len), q, v))
            .collect();
        Some(Self {
            t0,
            t1,
            lo: t0 - (t[1] - t[0]),
            hi: t1 + (t[len - 1] - t[len - 2]),
            series,
            n,
            t: t.to_vec(),
            blocks,
        })
    }

    /// (Q, V, A, jerk) per joint at time `t`, clamped to the path's span.
    pub fn eval(&self, t: f64) -> [[f64; 2]; 4] {
        let t = t.clamp(self.lo, self.hi);
        let x = 2.0 * (t - self.t0) / (self.t1 - self.t0) - 1.0;
        // Clenshaw: b_k = c_k + 2x·b_{k+1} − b_{k+2}, Σ c_k T_k(x) = c_0 + x·b_1 − b_2
        let (mut b1, mut b2) = ([0.0; 8], [0.0; 8]);
        for c in self.series[1..].iter().rev() {
            for l in 0..8 {
                let b = c[l] + 2.0 * x * b1[l] - b2[l];
                b2[l] = b1[l];
                b1[l] = b;
            }
        }
        let c0 = &self.series[0];
        let mut out = [[0.0; 2]; 4];
        for i in 0..self.n {
            for (d, o) in out.iter_mut().enumerate() {
                let l = 4 * i + d;
                o[i] = c0[l] + x * b1[l] - b2[l];
            }
        }
        out
    }

    /// The set point (Q_d, V_d, A_d) nearest to (q_c, q̇_c) in |q_c − Q|² + τ²|q̇_c − V|²:
    /// the nearest of the samples `q`, `v` (those the path was fitted to) — the same sample a
    /// scan of the whole swing finds, but scanning only the blocks whose bounding box is
    /// nearer than the best sample so far — then Newton on the distance's derivative in t
    /// between that sample's neighbours.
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
        let mut bound = [0.0; MAX_BLOCKS];
        let mut first = 0;
        for (b, blk) in self.blocks.iter().enumerate() {
            bound[b] = blk.lower_bound(qc, qcd, n, tau2);
            if bound[b] < bound[first] {
                first = b;
            }
        }
        let (mut k_best, mut d_best) = (0, f64::INFINITY);
        let scan = |blk: &Block, k_best: &mut usize, d_best: &mut f64| {
            for k in blk.start..blk.end {
                let d = dist(&q[k], &v[k]);
                if d < *d_best || (d == *d_best && k < *k_best) {
                    (*k_best, *d_best) = (k, d);
                }
            }
        };
        scan(&self.blocks[first], &mut k_best, &mut d_best);
        for (b, blk) in self.blocks.iter().enumerate() {
            if b != first && bound[b] <= d_best {
                scan(blk, &mut k_best, &mut d_best);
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
            // where the distance is concave (a state far off the path, near the span's end)
            // Newton would climb: go downhill to the end of the bracket instead
            let next = if hess > 0.0 {
                (t - g / hess).clamp(lo, hi)
            } else if g > 0.0 {
                lo
            } else {
                hi
            };
            let h = next - t;
            if h.abs() <= NEWTON_STEP_TOL * (self.t1 - self.t0) {
                let mut out = [q, v, a];
                for i in 0..n {
                    out[0][i] += h * (v[i] + 0.5 * h * a[i]);
                    out[1][i] += h * (a[i] + 0.5 * h * j[i]);
                    out[2][i] += h * j[i];
                }
                return out;
            }
            t = next;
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
    fn the_derivative_of_t3_is_3_t0_plus_6_t2() {
        // d/dx (4x³ − 3x) = 12x² − 3 = 3·T_0 + 6·T_2 (T_2 = 2x² − 1); by hand
        assert_eq!(derivative(&[0.0, 0.0, 0.0, 1.0]), vec![3.0, 0.0, 6.0]);
        // d/dx T_2 = 4x = 4·T_1, and a constant's derivative is zero
        assert_eq!(derivative(&[0.0, 0.0, 1.0]), vec![0.0, 4.0]);
        assert_eq!(derivative(&[2.5]), vec![0.0]);
    }

    #[test]
    fn the_nearest_point_is_the_minimum_over_the_whole_path() {
        // two joints, each turning back at least once, so the distance along the path has
        // several local minima; the block-pruned search must find the global one, which a
        // dense sweep of the series (every 10 µs, then a parabola through the best three)
        // locates independently
        let t: Vec<f64> = (0..=500).map(|k| k as f64 * 1e-3).collect();
        let w = 2.0 * std::f64::consts::PI;
        let f = |t: f64| [(w * t).sin(), 0.5 * (3.0 * w * t).cos()];
        let fd = |t: f64| [w * (w * t).cos(), -1.5 * w * (3.0 * w * t).sin()];
        let q: Vec<[f64; 2]> = t.iter().map(|&t| f(t)).collect();
        let v: Vec<[f64; 2]> = t.iter().map(|&t| fd(t)).collect();
        let p = SmoothPath::fit(&t, &q, &v, 2).unwrap();
        let tau = 0.05;
        let dist = |x: &[f64; 2], xd: &[f64; 2], s: &[[f64; 2]]| -> f64 {
            (0..2)
                .map(|i| (x[i] - s[0][i]).powi(2) + tau * tau * (xd[i] - s[1][i]).powi(2))
                .sum()
        };
        let mut seed = 12345_u64;
        let mut uniform = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1_u64 << 53) as f64
        };
        for _ in 0..200 {
            let x = [2.4 * uniform() - 1.2, 1.2 * uniform() - 0.6];
            let xd = [16.0 * uniform() - 8.0, 20.0 * uniform() - 10.0];
            let got = dist(&x, &xd, &p.nearest(&q, &v, &x, &xd, tau));
            let sweep: Vec<f64> = (-100..=50_100)
                .map(|k| dist(&x, &xd, &p.eval(k as f64 * 1e-5)))
                .collect();
            let best = sweep.iter().copied().fold(f64::INFINITY, f64::min);
            assert!(got <= best + 1e-12, "{x:?} {xd:?}: {got} > sweep {best}");
            assert!(
                best - got < 1e-7,
                "{x:?} {xd:?}: {got} far below sweep {best}"
            );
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
