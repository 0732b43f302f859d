//! Poincaré-map analysis, independent of the model: damped Newton for fixed points of a
//! return map on section coordinates, central-difference Jacobians, eigenvalues and the
//! spectral radius. A map is any `FnMut(&[f64]) -> Result<Vec<f64>, E>`; a failed evaluation
//! (the walker fell) makes Newton shorten its step instead of giving up.

use nalgebra::{DMatrix, DVector};

/// Options of the fixed-point solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NewtonOptions {
    /// Relative central-difference step (absolute where a coordinate is below `fd_floor`).
    pub fd_rel: f64,
    /// Smallest absolute FD step scale.
    pub fd_floor: f64,
    /// Stop when max |P(x) − x| is below this.
    pub tol: f64,
    /// Iteration limit.
    pub max_iter: usize,
    /// Compute the Jacobian and spectrum at the converged point (2n map evaluations).
    pub final_jacobian: bool,
    /// Carry the Jacobian from step to step by Broyden's update, recomputing it only when no
    /// step along it is accepted; off, it is kept only while a step cuts the residual tenfold
    /// (chord steps near the solution) and recomputed otherwise.
    pub broyden: bool,
}

impl Default for NewtonOptions {
    fn default() -> Self {
        Self {
            fd_rel: 1e-6,
            fd_floor: 1.0,
            tol: 1e-11,
            max_iter: 30,
            final_jacobian: true,
            broyden: false,
        }
    }
}

/// Why no fixed point was found.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PoincareError<E: std::fmt::Debug + std::fmt::Display> {
    /// The map failed at the initial guess or while differencing.
    #[error("return map failed: {0}")]
    Map(E),
    /// Newton did not converge.
    #[error("no convergence after {iterations} iterations (residual {residual:e})")]
    NoConvergence {
        /// iterations done
        iterations: usize,
        /// last residual
        residual: f64,
    },
    /// The Newton matrix J − I was singular.
    #[error("singular Newton matrix")]
    Singular,
}

/// A converged fixed point with its linearisation.
#[derive(Debug, Clone, PartialEq)]
pub struct FixedPoint {
    /// x* with P(x*) ≈ x*.
    pub x: Vec<f64>,
    /// max |P(x*) − x*|.
    pub residual: f64,
    /// Newton iterations used.
    pub iterations: usize,
    /// Central-difference Jacobian of P at x* (row-major, n × n).
    pub jacobian: DMatrix<f64>,
    /// Eigenvalues (re, im) of the Jacobian.
    pub eigenvalues: Vec<(f64, f64)>,
    /// Largest |λ|.
    pub spectral_radius: f64,
}

/// Central-difference Jacobian of `map` at `x`.
pub fn jacobian<E, F>(map: &mut F, x: &[f64], opt: &NewtonOptions) -> Result<DMatrix<f64>, E>
where
    F: FnMut(&[f64]) -> Result<Vec<f64>, E>,
{
    let n = x.len();
    let mut jac = DMatrix::zeros(n, n);
    let mut xp = x.to_vec();
    for j in 0..n {
        let h = opt.fd_rel * x[j].abs().max(opt.fd_floor);
        xp[j] = x[j] + h;
        let fp = map(&xp)?;
        xp[j] = x[j] - h;
        let fm = map(&xp)?;
        xp[j] = x[j];
        for i in 0..n {
            jac[(i, j)] = (fp[i] - fm[i]) / (2.0 * h);
        }
    }
    Ok(jac)
}

/// Eigenvalues of a square matrix as (re, im) pairs and the spectral radius.
pub fn spectrum(jac: &DMatrix<f64>) -> (Vec<(f64, f64)>, f64) {
    let ev = jac.complex_eigenvalues();
    let list: Vec<(f64, f64)> = ev.iter().map(|c| (c.re, c.im)).collect();
    let rho = ev.iter().map(|c| c.norm()).fold(0.0, f64::max);
    (list, rho)
}

/// The power p of [`smooth_radius`]: large enough that the bound is within 9 % of ρ for four
/// eigenvalues (4^{1/16} = 1.090), small enough that its corner at a tie stays round (as p
/// grows it tends to max |λᵢ|, and its curvature where two moduli are equal grows like p,
/// which the SQP's quadratic model then has to follow).
pub const SMOOTH_RADIUS_POWER: i32 = 16;

/// (Σ|λᵢ|^p)^{1/p}, p = [`SMOOTH_RADIUS_POWER`]: ρ ≤ this ≤ n^{1/p} ρ, differentiable wherever
/// the eigenvalues are simple, including where two of them share the largest modulus.
pub fn smooth_radius(jac: &DMatrix<f64>) -> f64 {
    let p = SMOOTH_RADIUS_POWER;
    let (ev, rho) = spectrum(jac);
    if rho == 0.0 || !rho.is_finite() {
        return rho;
    }
    // scaled by ρ so that |λ/ρ|^p ∈ [0, 1] whatever ρ is
    rho * ev
        .iter()
        .map(|(re, im)| (re.hypot(*im) / rho).powi(p))
        .sum::<f64>()
        .powf(1.0 / p as f64)
}

/// A return map with its Jacobian (serial or parallel differencing).
trait MapWithJacobian<E> {
    fn eval(&mut self, x: &[f64]) -> Result<Vec<f64>, E>;
    fn jac(&mut self, x: &[f64], opt: &NewtonOptions) -> Result<DMatrix<f64>, E>;
}

struct Serial<'a, F>(&'a mut F);

impl<E, F: FnMut(&[f64]) -> Result<Vec<f64>, E>> MapWithJacobian<E> for Serial<'_, F> {
    fn eval(&mut self, x: &[f64]) -> Result<Vec<f64>, E> {
        (self.0)(x)
    }
    fn jac(&mut self, x: &[f64], opt: &NewtonOptions) -> Result<DMatrix<f64>, E> {
        jacobian(self.0, x, opt)
    }
}

struct Parallel<'a, F>(&'a F);

impl<E: Send, F: Fn(&[f64]) -> Result<Vec<f64>, E> + Sync> MapWithJacobian<E> for Parallel<'_, F> {
    fn eval(&mut self, x: &[f64]) -> Result<Vec<f64>, E> {
        (self.0)(x)
    }
    fn jac(&mut self, x: &[f64], opt: &NewtonOptions) -> Result<DMatrix<f64>, E> {
        jacobian_parallel(self.0, x, opt)
    }
}

/// Central-difference Jacobian with the columns shared between two threads (the map must be
/// a pure function of its argument).
pub fn jacobian_parallel<E, F>(map: &F, x: &[f64], opt: &NewtonOptions) -> Result<DMatrix<f64>, E>
where
    E: Send,
    F: Fn(&[f64]) -> Result<Vec<f64>, E> + Sync,
{
    let n = x.len();
    let column = |j: usize| -> Result<Vec<f64>, E> {
        let h = opt.fd_rel * x[j].abs().max(opt.fd_floor);
        let mut xp = x.to_vec();
        xp[j] = x[j] + h;
        let fp = map(&xp)?;
        xp[j] = x[j] - h;
        let fm = map(&xp)?;
        Ok((0..n).map(|i| (fp[i] - fm[i]) / (2.0 * h)).collect())
    };
    let (even, odd) = std::thread::scope(|sc| {
        let other = sc.spawn(|| (1..n).step_by(2).map(&column).collect::<Vec<_>>());
        let mine: Vec<_> = (0..n).step_by(2).map(&column).collect();
        (mine, other.join())
    });
    let odd = odd.unwrap_or_else(|p| std::panic::resume_unwind(p));
    let mut jac = DMatrix::zeros(n, n);
    for (k, col) in even.into_iter().enumerate() {
        let col = col?;
        for i in 0..n {
            jac[(i, 2 * k)] = col[i];
        }
    }
    for (k, col) in odd.into_iter().enumerate() {
        let col = col?;
        for i in 0..n {
            jac[(i, 2 * k + 1)] = col[i];
        }
    }
    Ok(jac)
}

/// Damped Newton on P(x) − x = 0 with a central-difference Jacobian; the step is halved
/// (up to 10 times) until the residual decreases and the map evaluates. The Jacobian is kept
/// for the next iteration while a step cuts the residual at least tenfold (chord steps near
/// the solution), and recomputed otherwise — or, with [`NewtonOptions::broyden`], carried by
/// Broyden's update after every accepted step.
pub fn fixed_point<E, F>(
    map: &mut F,
    x0: &[f64],
    opt: &NewtonOptions,
) -> Result<FixedPoint, PoincareError<E>>
where
    E: std::fmt::Debug + std::fmt::Display,
    F: FnMut(&[f64]) -> Result<Vec<f64>, E>,
{
    newton(&mut Serial(map), x0, None, opt)
}

/// [`fixed_point`] with the Jacobians' columns evaluated on two threads.
pub fn fixed_point_parallel<E, F>(
    map: &F,
    x0: &[f64],
    opt: &NewtonOptions,
) -> Result<FixedPoint, PoincareError<E>>
where
    E: std::fmt::Debug + std::fmt::Display + Send,
    F: Fn(&[f64]) -> Result<Vec<f64>, E> + Sync,
{
    newton(&mut Parallel(map), x0, None, opt)
}

/// [`fixed_point_parallel`] starting with chord steps on a known Jacobian `jac0` of P near
/// `x0` (replaced by a fresh one as [`fixed_point`] says): a sequence of nearby solves pays for
/// one Jacobian instead of one each.
pub fn fixed_point_seeded<E, F>(
    map: &F,
    x0: &[f64],
    jac0: DMatrix<f64>,
    opt: &NewtonOptions,
) -> Result<FixedPoint, PoincareError<E>>
where
    E: std::fmt::Debug + std::fmt::Display + Send,
    F: Fn(&[f64]) -> Result<Vec<f64>, E> + Sync,
{
    newton(&mut Parallel(map), x0, Some(jac0), opt)
}

fn newton<E, M>(
    m: &mut M,
    x0: &[f64],
    jac0: Option<DMatrix<f64>>,
    opt: &NewtonOptions,
) -> Result<FixedPoint, PoincareError<E>>
where
    E: std::fmt::Debug + std::fmt::Display,
    M: MapWithJacobian<E>,
{
    let n = x0.len();
    let mut x = x0.to_vec();
    let resid = |x: &[f64], p: &[f64]| -> f64 {
        x.iter()
            .zip(p)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
    };
    let mut px = m.eval(&x).map_err(PoincareError::Map)?;
    let mut r = resid(&x, &px);
    let mut it = 0;
    let mut jac: Option<DMatrix<f64>> = jac0.filter(|j| j.shape() == (n, n));
    while r > opt.tol {
        if it >= opt.max_iter {
            return Err(PoincareError::NoConvergence {
                iterations: it,
                residual: r,
            });
        }
        it += 1;
        let fresh = jac.is_none();
        let j = match jac.take() {
            Some(j) => j,
            None => m.jac(&x, opt).map_err(PoincareError::Map)?,
        };
        let a = &j - DMatrix::identity(n, n);
        let rhs = DVector::from_iterator(n, x.iter().zip(&px).map(|(xi, pi)| xi - pi));
        let dx = a.lu().solve(&rhs).ok_or(PoincareError::Singular)?;
        let mut lambda = 1.0;
        let mut accepted = None;
        for _ in 0..10 {
            let xn: Vec<f64> = x
                .iter()
                .zip(dx.iter())
                .map(|(a, d)| a + lambda * d)
                .collect();
            if let Ok(pn) = m.eval(&xn) {
                let rn = resid(&xn, &pn);
                if rn < r || rn <= opt.tol {
                    accepted = Some((xn, pn, rn));
                    break;
                }
            }
            lambda *= 0.5;
        }
        match accepted {
            Some((xn, pn, rn)) => {
                if opt.broyden {
                    // Broyden's rank-one update (J s = Δp along the step taken): no map
                    // evaluations, and the steps stay superlinear where the step moved J
                    // itself (a fixed point shifted along a weakly damped mode)
                    let s = DVector::from_iterator(n, xn.iter().zip(&x).map(|(a, b)| a - b));
                    let dp = DVector::from_iterator(n, pn.iter().zip(&px).map(|(a, b)| a - b));
                    let ss = s.dot(&s);
                    let mut j = j;
                    if ss > 0.0 {
                        j += (dp - &j * &s) * s.transpose() / ss;
                    }
                    jac = Some(j);
                } else if rn <= 0.1 * r {
                    jac = Some(j);
                }
                x = xn;
                px = pn;
                r = rn;
            }
            // a stale Jacobian may be the reason: retry once with a fresh one
            None if !fresh => {}
            None => {
                return Err(PoincareError::NoConvergence {
                    iterations: it,
                    residual: r,
                });
            }
        }
    }
    let jac = if opt.final_jacobian {
        m.jac(&x, opt).map_err(PoincareError::Map)?
    } else {
        DMatrix::zeros(n, n)
    };
    let (eigenvalues, spectral_radius) = if opt.final_jacobian {
        spectrum(&jac)
    } else {
        (Vec::new(), f64::NAN)
    };
    Ok(FixedPoint {
        x,
        residual: r,
        iterations: it,
        jacobian: jac,
        eigenvalues,
        spectral_radius,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_smooth_radius_is_the_sixteen_norm_of_the_moduli() {
        // eigenvalues 0.9, −0.9, 0.3 ± 0.4i (modulus 0.5): by hand
        // 0.9 · (2 + 2 (0.5/0.9)^16)^(1/16) = 0.939851…
        let a = DMatrix::from_row_slice(
            4,
            4,
            &[
                0.9, 0.0, 0.0, 0.0, //
                0.0, -0.9, 0.0, 0.0, //
                0.0, 0.0, 0.3, -0.4, //
                0.0, 0.0, 0.4, 0.3,
            ],
        );
        let want = 0.9 * (2.0 + 2.0 * (0.5f64 / 0.9).powi(16)).powf(1.0 / 16.0);
        assert!(
            (smooth_radius(&a) - want).abs() < 1e-12,
            "{}",
            smooth_radius(&a)
        );
        assert!((want - 0.939851).abs() < 1e-6);
        // one dominant eigenvalue: the bound is ρ to within the others' share
        let b = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![0.8, 0.1, 0.0, 0.0]));
        assert!((smooth_radius(&b) - 0.8).abs() < 1e-12);
        assert_eq!(smooth_radius(&DMatrix::zeros(4, 4)), 0.0);
    }

    #[test]
    fn newton_finds_fixed_point_of_a_linear_contraction() {
        // P(x) = A x + b, fixed point (I − A)^{-1} b, eigenvalues of A are 0.5 and 0.2
        let mut map = |x: &[f64]| -> Result<Vec<f64>, String> {
            Ok(vec![0.5 * x[0] + 0.1 * x[1] + 1.0, 0.2 * x[1] - 2.0])
        };
        let fp = fixed_point(&mut map, &[0.0, 0.0], &NewtonOptions::default()).unwrap();
        let x1 = -2.0 / 0.8;
        let x0 = (1.0 + 0.1 * x1) / 0.5;
        assert!((fp.x[0] - x0).abs() < 1e-10 && (fp.x[1] - x1).abs() < 1e-10);
        assert!((fp.spectral_radius - 0.5).abs() < 1e-8);
    }

    #[test]
    fn parallel_jacobian_equals_serial_and_chord_newton_converges() {
        // a nonlinear map with fixed point (1, 2): P(x) = x + 0.3 A (g(x) − g(x*)), g smooth
        let map = |x: &[f64]| -> Result<Vec<f64>, String> {
            let g = [x[0] * x[0] - 1.0, x[0] * x[1] - 2.0, (x[2] - 3.0).sin()];
            Ok(vec![
                x[0] - 0.3 * g[0],
                x[1] - 0.2 * g[1] + 0.1 * g[0],
                x[2] - 0.5 * g[2],
            ])
        };
        let x = [1.1, 1.9, 3.2];
        let opt = NewtonOptions::default();
        let mut m = map;
        let serial = jacobian(&mut m, &x, &opt).unwrap();
        let par = jacobian_parallel(&map, &x, &opt).unwrap();
        assert_eq!(serial, par);
        let fp = fixed_point_parallel(&map, &[1.3, 1.5, 2.9], &opt).unwrap();
        // seeded with the Jacobian at the solution, Newton takes chord steps to the same point
        // (a wrong-sized seed is ignored)
        let seeded =
            fixed_point_seeded(&map, &[1.05, 1.95, 3.05], fp.jacobian.clone(), &opt).unwrap();
        let bad =
            fixed_point_seeded(&map, &[1.05, 1.95, 3.05], DMatrix::zeros(2, 2), &opt).unwrap();
        for k in 0..3 {
            assert!((seeded.x[k] - fp.x[k]).abs() < 1e-10 && (bad.x[k] - fp.x[k]).abs() < 1e-10);
        }
        assert!(
            (fp.x[0] - 1.0).abs() < 1e-10
                && (fp.x[1] - 2.0).abs() < 1e-10
                && (fp.x[2] - 3.0).abs() < 1e-10
        );
        // at x*: ∂P/∂x = I − diag(0.6, 0.2, 0.5) + coupling; eigenvalues 0.4, 0.8, 0.5
        let mut ev: Vec<f64> = fp.eigenvalues.iter().map(|e| e.0).collect();
        ev.sort_by(f64::total_cmp);
        for (a, b) in ev.iter().zip([0.4, 0.5, 0.8]) {
            assert!((a - b).abs() < 1e-8, "{ev:?}");
        }
    }

    #[test]
    fn broyden_steps_reach_a_shifted_fixed_point_without_a_fresh_jacobian() {
        // P(x) = x − (x³ − 1) (a simple root at 1, g' = 3 there), seeded with P' at 1.3,
        // where g' = 5.07: chord steps on the seed contract only by 1 − 3/5.07 ≈ 0.41 per
        // step (~30 steps to 1e-12); Broyden's update (here the secant method) is superlinear,
        // each step one map, never the 2n of a fresh Jacobian
        let count = std::sync::atomic::AtomicUsize::new(0);
        let map = |x: &[f64]| -> Result<Vec<f64>, String> {
            count.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            Ok(vec![x[0] - (x[0].powi(3) - 1.0)])
        };
        let seed = DMatrix::from_element(1, 1, 1.0 - 3.0 * 1.3f64.powi(2));
        let opt = NewtonOptions {
            tol: 1e-12,
            final_jacobian: false,
            broyden: true,
            ..NewtonOptions::default()
        };
        let fp = fixed_point_seeded(&map, &[1.2], seed.clone(), &opt).unwrap();
        assert!((fp.x[0] - 1.0).abs() < 1e-12, "{fp:?}");
        assert_eq!(
            count.load(std::sync::atomic::Ordering::Relaxed),
            fp.iterations + 1
        );
        assert!(fp.iterations <= 9, "{fp:?}");
        // without it, the chord steps' linear rate recomputes the Jacobian (2 maps in 1-D)
        count.store(0, std::sync::atomic::Ordering::Relaxed);
        let plain = NewtonOptions {
            broyden: false,
            ..opt
        };
        let fp = fixed_point_seeded(&map, &[1.2], seed, &plain).unwrap();
        assert!((fp.x[0] - 1.0).abs() < 1e-12, "{fp:?}");
        assert!(count.load(std::sync::atomic::Ordering::Relaxed) > fp.iterations + 1);
    }
}
