//! A sequential quadratic programming (SQP) solver for small, dense, smooth problems whose
//! functions are expensive (each evaluation is a walking simulation).
//!
//! minimise f(x)  subject to  c_E(x) = 0,  c_I(x) ≥ 0,  l ≤ x ≤ u.
//!
//! Each iteration solves the **elastic** (ℓ1-penalty) QP subproblem with clarabel:
//!
//!   min_d  ½ dᵀ B d + ∇fᵀ d + ρ Σ(v + w) + ρ Σ t
//!   s.t.   c_E + J_E d = v − w,   c_I + J_I d + t ≥ 0,   v, w, t ≥ 0,
//!          max(l − x, −Δ) ≤ d ≤ min(u − x, Δ),
//!
//! which is always feasible, so an inconsistent linearisation (far from feasibility, or at a
//! rank-deficient Jacobian) still gives a step that reduces the linearised ℓ1 violation. While
//! the elastic variables are needed and the multipliers sit at their bound ρ, ρ grows tenfold.
//! The step is accepted by a backtracking line search on the ℓ1 merit φ = f + ρ·‖violation‖₁
//! with the QP's predicted reduction (Armijo), B is a Powell-damped BFGS approximation of the
//! Lagrangian's Hessian, and gradients are central finite differences evaluated in parallel
//! (rayon) unless the problem supplies them. Results are deterministic: parallel evaluations are
//! collected in index order and every reduction is sequential.
//!
//! Why our own SQP: no maintained Rust crate offers a general nonlinear SQP with inequality
//! constraints on a conic QP engine (argmin's constrained solvers are penalty methods, and it
//! pins nalgebra 0.33; optimization_engine is an augmented-Lagrangian PANOC). The QP itself is
//! clarabel's, as the design card asks.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Function values at one point.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Evaluation {
    pub f: f64,
    /// Equality constraints, = 0 at a solution.
    pub eq: Vec<f64>,
    /// Inequality constraints, ≥ 0 at a solution.
    pub ineq: Vec<f64>,
}

/// Gradients at one point: ∇f and the constraint Jacobians as rows.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Gradients {
    pub f: Vec<f64>,
    pub eq: Vec<Vec<f64>>,
    pub ineq: Vec<Vec<f64>>,
}

impl Gradients {
    /// ∇f, then the equality rows, then the inequality rows.
    pub fn rows(&self) -> impl Iterator<Item = &Vec<f64>> {
        std::iter::once(&self.f).chain(&self.eq).chain(&self.ineq)
    }
}

/// A point where the problem's functions cannot be evaluated (a simulation that fell, say).
/// The line search backs off from it; a finite-difference step switches side.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("not evaluable: {0}")]
pub struct NotEvaluable(pub String);

/// A smooth constrained problem.
pub trait Problem: Sync {
    fn dim(&self) -> usize;
    /// Values at `x`.
    fn eval(&self, x: &[f64]) -> Result<Evaluation, NotEvaluable>;
    /// Lower and upper bounds (±∞ where none).
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (
            vec![f64::NEG_INFINITY; self.dim()],
            vec![f64::INFINITY; self.dim()],
        )
    }
    /// Gradients computed by the problem itself, with the evaluations they took; `None` (the
    /// default, or where the problem's own way fails) means central finite differences of
    /// [`Problem::eval`] ([`fd_gradients`]).
    fn gradients(
        &self,
        _x: &[f64],
        _at: &Evaluation,
        _settings: &SqpSettings,
    ) -> Option<(Gradients, usize)> {
        None
    }
    /// Told of every accepted iterate, in order, before the gradients there are taken (a
    /// problem that solves an inner system can re-anchor its warm start here; calls are
    /// sequential, so results stay deterministic).
    fn accept(&self, _x: &[f64]) {}
}

/// Times a finite-difference step is divided by [`FD_SHRINK_FACTOR`] when neither side of it
/// is evaluable.
const FD_SHRINKS: usize = 2;
const FD_SHRINK_FACTOR: f64 = 10.0;

/// Line-search step below which an accepted step counts as a stall.
const STALL_ALPHA: f64 = 1e-6;
/// Stalled iterations in a row that end the solve as [`SqpStatus::LineSearchFailed`].
const STALL_ITERATIONS: usize = 5;

/// Settings, with defaults suited to simulation-based problems evaluated to ~1e-12.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SqpSettings {
    pub max_iterations: usize,
    /// Stationarity: ‖∇ₓL‖∞ ≤ tol_kkt · max(1, ‖∇f‖∞).
    pub tol_kkt: f64,
    /// Feasibility: every constraint violated by at most this.
    pub tol_feasibility: f64,
    /// Also converged when the step is this small relative to x (and feasible).
    pub tol_step: f64,
    /// Relative central-difference step: h = fd_step · max(1, |xᵢ|).
    pub fd_step: f64,
    /// Initial ℓ1 penalty weight.
    pub rho_initial: f64,
    /// Largest ℓ1 penalty weight the elastic mode grows to.
    pub rho_max: f64,
    /// Largest step per coordinate (keeps the QP bounded when B is poor).
    pub max_step: f64,
    /// Armijo fraction of the predicted reduction.
    pub armijo: f64,
    /// Smallest line-search step before giving up.
    pub min_alpha: f64,
    /// Stop early once the objective has all but stopped falling ([`SlowProgress`]); `None`:
    /// only the KKT and step tests end a solve.
    pub slow_progress: Option<SlowProgress>,
}

/// An early stop for a solve whose point matters more than its last digits (a fit's
/// continuation stages, a fit whose objective is a least squares the data's noise already
/// blurs): after an accepted step with every constraint violated by at most `max_violation`
/// and f fallen by less than `min_decrease` × |f| over the last `window` accepted steps, the
/// solve ends with [`SqpStatus::SlowProgress`]. Why: a quasi-Newton SQP can creep for dozens of
/// iterations along a curved active set, each costing a full finite-difference gradient
/// (measured on a subject fit: f falling 0.05 % per 2 s iteration for 45 iterations).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SlowProgress {
    /// Accepted steps the decrease is measured over.
    pub window: usize,
    /// Relative decrease of f below which progress counts as stalled.
    pub min_decrease: f64,
    /// Largest constraint violation (∞-norm) at which the stop may happen.
    pub max_violation: f64,
}

impl Default for SqpSettings {
    fn default() -> Self {
        SqpSettings {
            max_iterations: 200,
            tol_kkt: 1e-8,
            tol_feasibility: 1e-9,
            tol_step: 1e-12,
            fd_step: 1e-6,
            rho_initial: 10.0,
            rho_max: 1e8,
            max_step: 1e3,
            armijo: 1e-4,
            min_alpha: 1e-10,
            slow_progress: None,
        }
    }
}

/// One line of the iteration log.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct IterationRecord {
    pub iteration: usize,
    pub f: f64,
    /// Largest constraint violation (∞-norm).
    pub violation: f64,
    /// ‖∇ₓL‖∞ with the QP's multipliers.
    pub kkt: f64,
    /// ‖d‖∞ of the QP step.
    pub step: f64,
    pub alpha: f64,
    pub rho: f64,
    /// The QP needed its elastic variables (inconsistent linearisation).
    pub elastic: bool,
    /// Function evaluations so far.
    pub evaluations: usize,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SqpStatus {
    Converged,
    MaxIterations,
    LineSearchFailed,
    QpFailed,
    /// The gradient at an accepted iterate could not be formed (a coordinate is not
    /// evaluable on either side); the result is that iterate.
    GradientFailed,
    /// Stopped by [`SlowProgress`]: near feasible, f no longer falling.
    SlowProgress,
}

/// Where to start: a point, and optionally the Hessian approximation and penalty of an earlier
/// solve (a warm start from an earlier gait).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Start {
    pub x: Vec<f64>,
    /// Row-major n × n.
    pub hessian: Option<Vec<f64>>,
    pub rho: Option<f64>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct SqpResult {
    pub status: SqpStatus,
    pub x: Vec<f64>,
    pub value: Evaluation,
    /// Multipliers of c_E and c_I (λ_I ≥ 0), L = f − λ_Eᵀc_E − λ_Iᵀc_I.
    pub lambda_eq: Vec<f64>,
    pub lambda_ineq: Vec<f64>,
    pub log: Vec<IterationRecord>,
    /// Final BFGS matrix, row-major (for a warm start).
    pub hessian: Vec<f64>,
    pub rho: f64,
    pub evaluations: usize,
}

/// Why the solve could not start.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum SqpError {
    #[error("the starting point is not evaluable: {0}")]
    Start(NotEvaluable),
    #[error(
        "gradient at iteration {iteration}: coordinate {index} is not evaluable on either side"
    )]
    Gradient { iteration: usize, index: usize },
    #[error("start has {found} coordinates, the problem {expected}")]
    Dimension { expected: usize, found: usize },
}

fn violation_l1(e: &Evaluation) -> f64 {
    e.eq.iter().map(|c| c.abs()).sum::<f64>() + e.ineq.iter().map(|c| (-c).max(0.0)).sum::<f64>()
}

/// Largest constraint violation (∞-norm): |c| of an equality, max(0, −c) of an inequality.
pub fn violation_inf(e: &Evaluation) -> f64 {
    e.eq.iter()
        .map(|c| c.abs())
        .chain(e.ineq.iter().map(|c| (-c).max(0.0)))
        .fold(0.0, f64::max)
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn matvec(m: &[f64], n: usize, v: &[f64]) -> Vec<f64> {
    (0..n).map(|i| dot(&m[i * n..(i + 1) * n], v)).collect()
}

/// Central-difference gradients, coordinates in parallel; one-sided where a side is out of
/// bounds `lo`/`hi` or not evaluable. Returns the gradients and the evaluations they took;
/// `iteration` only labels the error.
pub fn fd_gradients<P: Problem>(
    p: &P,
    x: &[f64],
    at: &Evaluation,
    s: &SqpSettings,
    lo: &[f64],
    hi: &[f64],
    iteration: usize,
) -> Result<(Gradients, usize), SqpError> {
    let n = x.len();
    let cols: Vec<Result<(Vec<f64>, usize), SqpError>> = (0..n)
        .into_par_iter()
        .map(|i| {
            let h = s.fd_step * x[i].abs().max(1.0);
            let shifted = |dx: f64| {
                let mut y = x.to_vec();
                y[i] += dx;
                (y[i] >= lo[i] && y[i] <= hi[i])
                    .then(|| p.eval(&y).ok())
                    .flatten()
            };
            let flat = |e: &Evaluation| -> Vec<f64> {
                std::iter::once(e.f)
                    .chain(e.eq.iter().copied())
                    .chain(e.ineq.iter().copied())
                    .collect()
            };
            let base = flat(at);
            // Where both sides of h are not evaluable (a domain edge within h: a contact
            // event appearing, an orbit's fold), smaller steps are tried before giving up: the
            // point itself is evaluable, so a small enough step usually is too.
            let mut h = h;
            let mut sides = (shifted(h), shifted(-h));
            let mut evals = 2;
            for _ in 0..FD_SHRINKS {
                if sides.0.is_some() || sides.1.is_some() {
                    break;
                }
                h /= FD_SHRINK_FACTOR;
                sides = (shifted(h), shifted(-h));
                evals += 2;
            }
            match sides {
                (Some(a), Some(b)) => Ok((
                    flat(&a)
                        .iter()
                        .zip(flat(&b))
                        .map(|(u, v)| (u - v) / (2.0 * h))
                        .collect(),
                    evals,
                )),
                (Some(a), None) => Ok((
                    flat(&a)
                        .iter()
                        .zip(&base)
                        .map(|(u, v)| (u - v) / h)
                        .collect(),
                    evals,
                )),
                (None, Some(b)) => Ok((
                    base.iter()
                        .zip(flat(&b))
                        .map(|(u, v)| (u - v) / h)
                        .collect(),
                    evals,
                )),
                (None, None) => Err(SqpError::Gradient {
                    iteration,
                    index: i,
                }),
            }
        })
        .collect();
    let (me, mi) = (at.eq.len(), at.ineq.len());
    let mut g = Gradients {
        f: vec![0.0; n],
        eq: vec![vec![0.0; n]; me],
        ineq: vec![vec![0.0; n]; mi],
    };
    let mut evals = 0;
    for (i, c) in cols.into_iter().enumerate() {
        let (col, e) = c?;
        evals += e;
        g.f[i] = col[0];
        for k in 0..me {
            g.eq[k][i] = col[1 + k];
        }
        for k in 0..mi {
            g.ineq[k][i] = col[1 + me + k];
        }
    }
    Ok((g, evals))
}

/// A dense matrix given by its entries, to clarabel's CSC (zeros dropped; `upper_only` keeps
/// the upper triangle, as clarabel wants for the quadratic term).
pub fn csc(
    rows: usize,
    cols: usize,
    get: impl Fn(usize, usize) -> f64,
    upper_only: bool,
) -> CscMatrix<f64> {
    let mut colptr = vec![0usize];
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    for j in 0..cols {
        for i in 0..rows {
            if upper_only && i > j {
                break;
            }
            let v = get(i, j);
            if v != 0.0 {
                rowval.push(i);
                nzval.push(v);
            }
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(rows, cols, colptr, rowval, nzval)
}

struct QpStep {
    d: Vec<f64>,
    lambda_eq: Vec<f64>,
    lambda_ineq: Vec<f64>,
    /// Bound multipliers: upper minus lower, per coordinate.
    bound_mult: Vec<f64>,
    /// Σ(v + w) + Σ t: the linearised ℓ1 violation after the step.
    elastic_residual: f64,
}

#[allow(clippy::too_many_arguments)]
fn solve_qp(
    b: &[f64],
    g: &Gradients,
    e: &Evaluation,
    x: &[f64],
    lo: &[f64],
    hi: &[f64],
    rho: f64,
    max_step: f64,
) -> Option<QpStep> {
    let n = x.len();
    let (me, mi) = (e.eq.len(), e.ineq.len());
    let nv = n + 2 * me + mi;
    let p = csc(
        nv,
        nv,
        |i, j| {
            if i < n && j < n {
                0.5 * (b[i * n + j] + b[j * n + i])
            } else {
                0.0
            }
        },
        true,
    );
    let mut q = g.f.clone();
    q.extend(std::iter::repeat_n(rho, 2 * me + mi));
    // Rows: eq (zero cone) | ineq | v, w, t ≥ 0 | d ≤ ub | −d ≤ −lb  (nonnegative cone).
    let m = me + mi + (2 * me + mi) + 2 * n;
    let mut dense = vec![0.0; m * nv];
    let mut rhs = vec![0.0; m];
    let mut r = 0;
    for k in 0..me {
        for j in 0..n {
            dense[r * nv + j] = g.eq[k][j];
        }
        dense[r * nv + n + k] = -1.0;
        dense[r * nv + n + me + k] = 1.0;
        rhs[r] = -e.eq[k];
        r += 1;
    }
    for k in 0..mi {
        for j in 0..n {
            dense[r * nv + j] = -g.ineq[k][j];
        }
        dense[r * nv + n + 2 * me + k] = -1.0;
        rhs[r] = e.ineq[k];
        r += 1;
    }
    for k in 0..(2 * me + mi) {
        dense[r * nv + n + k] = -1.0;
        r += 1;
    }
    for j in 0..n {
        dense[r * nv + j] = 1.0;
        rhs[r] = (hi[j] - x[j]).min(max_step);
        r += 1;
    }
    for j in 0..n {
        dense[r * nv + j] = -1.0;
        rhs[r] = (x[j] - lo[j]).min(max_step);
        r += 1;
    }
    let a = csc(m, nv, |i, j| dense[i * nv + j], false);
    let cones = [
        SupportedConeT::ZeroConeT(me),
        SupportedConeT::NonnegativeConeT(m - me),
    ];
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(1e-11)
        .tol_gap_rel(1e-11)
        .tol_feas(1e-11)
        .max_iter(200)
        .build()
        .ok()?;
    let mut solver = DefaultSolver::new(&p, &q, &a, &rhs, &cones, settings).ok()?;
    solver.solve();
    let sol = &solver.solution;
    // "Insufficient progress" is clarabel stopping at its accuracy limit with a usable point; the
    // outer line search judges the step on the true functions anyway.
    let usable = matches!(
        sol.status,
        SolverStatus::Solved | SolverStatus::AlmostSolved | SolverStatus::InsufficientProgress
    );
    if !usable || sol.x.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let z = &sol.z;
    let bounds0 = me + mi + 2 * me + mi;
    Some(QpStep {
        d: sol.x[..n].to_vec(),
        lambda_eq: (0..me).map(|k| -z[k]).collect(),
        lambda_ineq: (0..mi).map(|k| z[me + k]).collect(),
        bound_mult: (0..n)
            .map(|j| z[bounds0 + j] - z[bounds0 + n + j])
            .collect(),
        elastic_residual: sol.x[n..].iter().map(|v| v.max(0.0)).sum(),
    })
}

fn lagrangian_gradient(g: &Gradients, lambda_eq: &[f64], lambda_ineq: &[f64]) -> Vec<f64> {
    let mut r = g.f.clone();
    for (row, l) in g.eq.iter().zip(lambda_eq) {
        r.iter_mut().zip(row).for_each(|(ri, a)| *ri -= l * a);
    }
    for (row, l) in g.ineq.iter().zip(lambda_ineq) {
        r.iter_mut().zip(row).for_each(|(ri, a)| *ri -= l * a);
    }
    r
}

/// Solves `p` from `start`; `on_iteration` sees every log record (for a progress bar).
pub fn solve<P: Problem>(
    p: &P,
    start: &Start,
    s: &SqpSettings,
    on_iteration: &(dyn Fn(&IterationRecord) + Sync),
) -> Result<SqpResult, SqpError> {
    let n = p.dim();
    if start.x.len() != n {
        return Err(SqpError::Dimension {
            expected: n,
            found: start.x.len(),
        });
    }
    let (lo, hi) = p.bounds();
    let mut x: Vec<f64> = start
        .x
        .iter()
        .zip(lo.iter().zip(&hi))
        .map(|(v, (l, h))| v.clamp(*l, *h))
        .collect();
    let mut e = p.eval(&x).map_err(SqpError::Start)?;
    let mut evaluations = 1;
    let grads =
        |x: &[f64], e: &Evaluation, it: usize, evals: &mut usize| -> Result<Gradients, SqpError> {
            if let Some((g, k)) = p.gradients(x, e, s) {
                *evals += k;
                return Ok(g);
            }
            let (g, k) = fd_gradients(p, x, e, s, &lo, &hi, it)?;
            *evals += k;
            Ok(g)
        };
    let mut g = grads(&x, &e, 0, &mut evaluations)?;
    let mut b = start
        .hessian
        .clone()
        .filter(|h| h.len() == n * n)
        .unwrap_or_else(|| {
            let mut id = vec![0.0; n * n];
            (0..n).for_each(|i| id[i * n + i] = 1.0);
            id
        });
    let mut scaled = start.hessian.is_some();
    let mut reset_since_accept = false;
    let mut rho = start.rho.unwrap_or(s.rho_initial);
    let mut log = Vec::new();
    let (mut lambda_eq, mut lambda_ineq) = (vec![0.0; e.eq.len()], vec![0.0; e.ineq.len()]);
    let mut status = SqpStatus::MaxIterations;
    let mut stalled = 0usize;
    // f at the start and after each accepted step, for `slow_progress`
    let mut accepted_f = vec![e.f];

    for it in 0..s.max_iterations {
        // QP step; grow ρ while the multipliers sit at it, the elastic variables are used and a
        // larger ρ still buys a smaller linearised violation. When the step bound (not ρ)
        // limits how far the linearisation can be satisfied, a larger ρ changes nothing but
        // the scaling, so the previous ρ is kept (else ρ would explode far from feasibility).
        let mut qp: Option<QpStep> = None;
        for _ in 0..6 {
            let Some(step) = solve_qp(&b, &g, &e, &x, &lo, &hi, rho, s.max_step) else {
                break;
            };
            let lam_max = step
                .lambda_eq
                .iter()
                .chain(&step.lambda_ineq)
                .fold(0.0f64, |m, l| m.max(l.abs()));
            let elastic = step.elastic_residual > 1e-9 * (1.0 + violation_l1(&e));
            let at_bound = lam_max > 0.99 * rho;
            if let Some(prev) = &qp
                && step.elastic_residual > 0.99 * prev.elastic_residual
            {
                rho /= 10.0;
                break;
            }
            qp = Some(step);
            if elastic && at_bound && rho < s.rho_max {
                rho *= 10.0;
            } else {
                break;
            }
        }
        let Some(step) = qp else {
            status = SqpStatus::QpFailed;
            break;
        };
        lambda_eq.clone_from(&step.lambda_eq);
        lambda_ineq.clone_from(&step.lambda_ineq);
        // Keep ρ above the multipliers so the merit function is exact — unless the step is
        // elastic, where multipliers at ρ only reflect the penalty itself.
        let lam_max = lambda_eq
            .iter()
            .chain(&lambda_ineq)
            .fold(0.0f64, |m, l| m.max(l.abs()));
        if step.elastic_residual <= 1e-9 * (1.0 + violation_l1(&e)) {
            rho = rho.max(2.0 * lam_max);
        }

        let mut grad_l = lagrangian_gradient(&g, &lambda_eq, &lambda_ineq);
        grad_l
            .iter_mut()
            .zip(&step.bound_mult)
            .for_each(|(r, mu)| *r += mu);
        let kkt = grad_l.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let viol = violation_inf(&e);
        let d_inf = step.d.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let x_inf = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let g_inf = g.f.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let elastic = step.elastic_residual > 1e-9 * (1.0 + violation_l1(&e));
        let mut rec = IterationRecord {
            iteration: it,
            f: e.f,
            violation: viol,
            kkt,
            step: d_inf,
            alpha: 0.0,
            rho,
            elastic,
            evaluations,
        };
        if viol <= s.tol_feasibility
            && (kkt <= s.tol_kkt * g_inf.max(1.0) || d_inf <= s.tol_step * (1.0 + x_inf))
        {
            on_iteration(&rec);
            log.push(rec);
            status = SqpStatus::Converged;
            break;
        }

        // Line search on the ℓ1 merit with the QP's predicted reduction.
        let bd = matvec(&b, n, &step.d);
        let pred = rho * (violation_l1(&e) - step.elastic_residual)
            - dot(&g.f, &step.d)
            - 0.5 * dot(&step.d, &bd);
        let phi0 = e.f + rho * violation_l1(&e);
        let mut alpha = 1.0;
        let accepted = loop {
            let xt: Vec<f64> = x
                .iter()
                .zip(&step.d)
                .zip(lo.iter().zip(&hi))
                .map(|((xi, di), (l, h))| (xi + alpha * di).clamp(*l, *h))
                .collect();
            evaluations += 1;
            if let Ok(et) = p.eval(&xt) {
                let phi = et.f + rho * violation_l1(&et);
                if phi.is_finite() && phi <= phi0 - s.armijo * alpha * pred.max(0.0) {
                    break Some((xt, et));
                }
            }
            alpha *= 0.5;
            if alpha < s.min_alpha {
                break None;
            }
        };
        let Some((x_new, e_new)) = accepted else {
            on_iteration(&rec);
            log.push(rec);
            // A quasi-Newton matrix gone stale (curvature learnt far from here) can make the
            // QP step useless even with exact gradients: restart it from a scaled identity
            // once before giving up.
            if !reset_since_accept {
                let diag = (0..n)
                    .map(|i| b[i * n + i].abs())
                    .fold(0.0, f64::max)
                    .max(1e-8);
                b.iter_mut().for_each(|v| *v = 0.0);
                (0..n).for_each(|i| b[i * n + i] = diag);
                reset_since_accept = true;
                continue;
            }
            status = SqpStatus::LineSearchFailed;
            break;
        };
        reset_since_accept = false;
        rec.alpha = alpha;
        // Steps accepted at a vanishing α make no progress but cost a gradient each: after
        // STALL_ITERATIONS of them in a row the line search has failed in all but name.
        stalled = if alpha < STALL_ALPHA { stalled + 1 } else { 0 };
        on_iteration(&rec);
        log.push(rec);

        p.accept(&x_new);
        accepted_f.push(e_new.f);
        if let Some(sp) = s.slow_progress
            && accepted_f.len() > sp.window
            && violation_inf(&e_new) <= sp.max_violation
            && accepted_f[accepted_f.len() - 1 - sp.window] - e_new.f
                < sp.min_decrease * e_new.f.abs()
        {
            // stopped before the new point's gradient, which nothing would use
            x = x_new;
            e = e_new;
            status = SqpStatus::SlowProgress;
            break;
        }
        // A coordinate not evaluable on either side of the new iterate (the problem's domain
        // ends within a finite-difference step) ends the solve there, keeping the progress
        // made: the accepted point is returned with its values, status `GradientFailed`.
        let g_new = match grads(&x_new, &e_new, it + 1, &mut evaluations) {
            Ok(g) => g,
            Err(SqpError::Gradient { .. }) => {
                x = x_new;
                e = e_new;
                status = SqpStatus::GradientFailed;
                break;
            }
            Err(other) => return Err(other),
        };
        // Powell-damped BFGS on the Lagrangian with the new multipliers.
        let sv: Vec<f64> = x_new.iter().zip(&x).map(|(a, c)| a - c).collect();
        let gl_new = lagrangian_gradient(&g_new, &lambda_eq, &lambda_ineq);
        let gl_old = lagrangian_gradient(&g, &lambda_eq, &lambda_ineq);
        let yv: Vec<f64> = gl_new.iter().zip(&gl_old).map(|(a, c)| a - c).collect();
        let sy = dot(&sv, &yv);
        if !scaled && sy > 0.0 {
            // Shanno–Phua: scale the identity to the curvature seen on the first step.
            let gamma = dot(&yv, &yv) / sy;
            b.iter_mut().for_each(|v| *v *= gamma);
            scaled = true;
        }
        let bs = matvec(&b, n, &sv);
        let sbs = dot(&sv, &bs);
        if sbs > 1e-300 {
            let theta = if sy >= 0.2 * sbs {
                1.0
            } else {
                0.8 * sbs / (sbs - sy)
            };
            let rv: Vec<f64> = yv
                .iter()
                .zip(&bs)
                .map(|(y, bsi)| theta * y + (1.0 - theta) * bsi)
                .collect();
            let sr = dot(&sv, &rv);
            if sr > 1e-300 {
                for i in 0..n {
                    for j in 0..n {
                        b[i * n + j] += -bs[i] * bs[j] / sbs + rv[i] * rv[j] / sr;
                    }
                }
            }
        }
        x = x_new;
        e = e_new;
        g = g_new;
        if stalled >= STALL_ITERATIONS {
            status = SqpStatus::LineSearchFailed;
            break;
        }
    }
    Ok(SqpResult {
        status,
        x,
        value: e,
        lambda_eq,
        lambda_ineq,
        log,
        hessian: b,
        rho,
        evaluations,
    })
}
