//! Coordination fit (issue #3, part 2): Bézier coefficients of the assisted hip and knee and
//! the unassisted hip as functions of the normalised contralateral θ, fitted to a subject's
//! mean curves by constrained least squares (clarabel), with residuals.
//!
//! The measured angles in the model's controlled coordinates (docs/subject-fit.md derives
//! them; the lab conventions are docs/conventions.md, the model's docs/MODEL.md):
//!
//! - φ_thigh = −(lab hip flexion): the lab's thigh angle is hip → knee from the downward
//!   vertical, knee ahead positive; the model's is knee → hip from the upward vertical, hip
//!   ahead positive — the same angle with the opposite sign, whatever the trunk does;
//! - q4 = φ_shank − φ_thigh = lab knee flexion (thigh minus shank angle, flexion positive);
//! - φ_stance = −θ_lab: θ_lab = atan2(−(x_hip − x_CoP), y_hip − y_CoP) is the CoP → hip line
//!   from the upward vertical, positive with the hip *behind*; the model's leg angle is the
//!   point foot → hip line, positive with the hip ahead;
//! - a swinging leg's line (the unassisted SLIP leg is a rigid rod in swing): φ_leg =
//!   φ_thigh + β, β = atan2(l_s sin κ, l_t + l_s cos κ) the angle between the thigh and the
//!   hip → ankle line for knee flexion κ (β = κ/2 for equal segments).
//!
//! Hence AS: q3 = φ_thigh,A − φ_U = −hip_A + θ_lab,U, q4 = knee_A, θ = φ_U = −θ_lab,U; US:
//! q = φ_U − φ_A = −hip_U + β(knee_U) + θ_lab,A, θ = φ_A = −θ_lab,A. The normalised phase
//! s = (θ − θ_s)/(θ_f − θ_s) is the same number for θ_lab and −θ_lab, so the analysis's s
//! grid is the model's.

use crate::control::bezier::MAX_DEGREE;
use crate::control::{Coordination, Gains, SwingPattern};
use crate::optim::sqp::csc;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use gaitlab_analysis::pipeline::TrialAnalysis;
use gaitlab_ingest::trial::Side;
use nalgebra::{DMatrix, DVector};
use serde::Serialize;

/// Linear constraints on one Bézier row b(s) = Σ α_k C(M,k) s^k (1 − s)^(M−k).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct RowConstraints {
    /// b(0) = value (α_0 = value).
    pub start_value: Option<f64>,
    /// b'(0) = slope (M (α_1 − α_0) = slope).
    pub start_slope: Option<f64>,
    /// b(1) = value (α_M = value).
    pub end_value: Option<f64>,
    /// b'(1) = slope (M (α_M − α_{M−1}) = slope).
    pub end_slope: Option<f64>,
    /// lo ≤ α_k ≤ hi for every k: by the convex-hull property the curve then stays in
    /// [lo, hi] on s ∈ [0, 1].
    pub bounds: Option<(f64, f64)>,
}

/// One fitted row.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RowFit {
    /// α_0..α_M.
    pub coefficients: Vec<f64>,
    /// RMS of b(s_i) − y_i, in y's unit.
    pub rms: f64,
    /// Largest |b(s_i) − y_i|.
    pub max_abs: f64,
    /// Number of points fitted.
    pub points: usize,
    /// Coefficients held at a bound (index, bound value).
    pub active_bounds: Vec<(usize, f64)>,
}

/// Why a fit could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CoordinationFitError {
    /// Too few points, bad degree, non-finite data or inconsistent constraints.
    #[error("coordination fit: {0}")]
    Input(String),
    /// The QP solver did not reach a solution.
    #[error("coordination fit: the QP solver stopped with status {0}")]
    Solver(String),
    /// The analysis lacks what the fit needs.
    #[error("coordination fit: the analysis has no {0}")]
    Missing(String),
}

/// Bernstein basis value C(M,k) s^k (1 − s)^(M−k).
pub fn bernstein(m: usize, k: usize, s: f64) -> f64 {
    let mut c = 1.0;
    for i in 0..k {
        c = c * (m - i) as f64 / (i + 1) as f64;
    }
    c * s.powi(k as i32) * (1.0 - s).powi((m - k) as i32)
}

/// Least-squares Bézier row of degree `degree` through points (s_i, y_i) under `c`:
/// min Σ (b(s_i) − y_i)² subject to the equalities and bounds, as a QP solved by clarabel,
/// then polished: the equality-constrained least squares with clarabel's active bounds held
/// as equalities, solved exactly (KKT system, LU), kept when it is feasible and its bound
/// multipliers have the right sign (otherwise clarabel's point, accurate to ~1e-8).
pub fn fit_bezier_row(
    s: &[f64],
    y: &[f64],
    degree: usize,
    c: &RowConstraints,
) -> Result<RowFit, CoordinationFitError> {
    let m = degree;
    let n = m + 1;
    let bad = |x: String| Err(CoordinationFitError::Input(x));
    if !(1..=MAX_DEGREE).contains(&m) {
        return bad(format!("degree {m}: expected 1..={MAX_DEGREE}"));
    }
    if s.len() != y.len() || s.iter().chain(y).any(|v| !v.is_finite()) {
        return bad("expected equally many finite s and y values".into());
    }
    // equality rows (a, b): a·α = b
    let mut eq: Vec<(Vec<f64>, f64)> = Vec::new();
    let unit = |k: usize, w: f64, l: usize, v: f64| {
        let mut a = vec![0.0; n];
        a[k] += w;
        a[l] += v;
        a
    };
    if let Some(v) = c.start_value {
        eq.push((unit(0, 1.0, 0, 0.0), v));
    }
    if let Some(v) = c.start_slope {
        eq.push((unit(1, m as f64, 0, -(m as f64)), v));
    }
    if let Some(v) = c.end_value {
        eq.push((unit(m, 1.0, m, 0.0), v));
    }
    if let Some(v) = c.end_slope {
        eq.push((unit(m, m as f64, m - 1, -(m as f64)), v));
    }
    if s.len() + eq.len() < n {
        return bad(format!(
            "{} points and {} equalities cannot determine {n} coefficients",
            s.len(),
            eq.len()
        ));
    }
    if let Some((lo, hi)) = c.bounds
        && !(lo.is_finite() && hi.is_finite() && lo <= hi)
    {
        return bad(format!("bounds [{lo}, {hi}]: expected finite lo ≤ hi"));
    }
    let basis = DMatrix::from_fn(s.len(), n, |i, k| bernstein(m, k, s[i]));
    let yv = DVector::from_column_slice(y);
    let h = basis.transpose() * &basis; // ½ αᵀ(2BᵀB)α − (2Bᵀy)ᵀα ≡ ‖Bα − y‖² − ‖y‖²
    let g = basis.transpose() * &yv;
    let p = csc(n, n, |i, j| 2.0 * h[(i, j)], true);
    let q: Vec<f64> = g.iter().map(|v| -2.0 * v).collect();
    let nb = if c.bounds.is_some() { 2 * n } else { 0 };
    let rows = eq.len() + nb;
    let mut dense = vec![0.0; rows * n];
    let mut rhs = vec![0.0; rows];
    for (r, (a, b)) in eq.iter().enumerate() {
        dense[r * n..(r + 1) * n].copy_from_slice(a);
        rhs[r] = *b;
    }
    if let Some((lo, hi)) = c.bounds {
        for k in 0..n {
            let r = eq.len() + k;
            dense[r * n + k] = 1.0; // α_k ≤ hi
            rhs[r] = hi;
            let r = eq.len() + n + k;
            dense[r * n + k] = -1.0; // −α_k ≤ −lo
            rhs[r] = -lo;
        }
    }
    let a = csc(rows, n, |i, j| dense[i * n + j], false);
    let cones = [
        SupportedConeT::ZeroConeT(eq.len()),
        SupportedConeT::NonnegativeConeT(nb),
    ];
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(1e-12)
        .tol_gap_rel(1e-12)
        .tol_feas(1e-12)
        .max_iter(200)
        .build()
        .map_err(|e| CoordinationFitError::Solver(format!("{e:?}")))?;
    let mut solver = DefaultSolver::new(&p, &q, &a, &rhs, &cones, settings)
        .map_err(|e| CoordinationFitError::Solver(format!("{e:?}")))?;
    solver.solve();
    let sol = &solver.solution;
    if !matches!(
        sol.status,
        SolverStatus::Solved | SolverStatus::AlmostSolved | SolverStatus::InsufficientProgress
    ) || sol.x.iter().any(|v| !v.is_finite())
    {
        return Err(CoordinationFitError::Solver(format!("{:?}", sol.status)));
    }
    let mut alpha = sol.x.clone();
    // Active set from clarabel: a bound whose slack is below 1e-7 of the data scale.
    let scale = y.iter().fold(1.0f64, |a, v| a.max(v.abs()));
    let mut active: Vec<(usize, f64)> = Vec::new();
    if let Some((lo, hi)) = c.bounds {
        for (k, &v) in alpha.iter().enumerate() {
            if hi - v <= 1e-7 * scale {
                active.push((k, hi));
            } else if v - lo <= 1e-7 * scale {
                active.push((k, lo));
            }
        }
    }
    if let Some(x) = polish(&h, &g, &eq, &active, n) {
        let feasible = c
            .bounds
            .is_none_or(|(lo, hi)| x.0.iter().all(|v| *v >= lo - 1e-12 && *v <= hi + 1e-12));
        // KKT sign of an active bound: ∇f + ν e_k = 0 with ν ≥ 0 at an upper bound (the
        // objective wants α_k larger), ν ≤ 0 at a lower bound
        let signs = active.iter().zip(&x.1).all(|(&(_, b), &l)| {
            if Some(b) == c.bounds.map(|v| v.1) {
                l >= -1e-9
            } else {
                l <= 1e-9
            }
        });
        if feasible && signs {
            alpha = x.0;
            // the KKT solve meets the bound equalities to rounding; hold them exactly
            for &(k, b) in &active {
                alpha[k] = b;
            }
        }
    }
    let fit = &basis * DVector::from_column_slice(&alpha);
    let res: Vec<f64> = fit.iter().zip(y).map(|(f, y)| f - y).collect();
    let rms = if res.is_empty() {
        0.0
    } else {
        (res.iter().map(|r| r * r).sum::<f64>() / res.len() as f64).sqrt()
    };
    Ok(RowFit {
        coefficients: alpha,
        rms,
        max_abs: res.iter().fold(0.0, |a, r| a.max(r.abs())),
        points: s.len(),
        active_bounds: active,
    })
}

/// min ‖Bα − y‖² with `eq` and the `active` bounds as equalities: the KKT system
/// [2BᵀB Aᵀ; A 0] [α; λ] = [2Bᵀy; b]. Returns α and the multipliers of the active bounds
/// (sign: ∇f + Aᵀλ = 0, with the bound row +e_k).
fn polish(
    h: &DMatrix<f64>,
    g: &DVector<f64>,
    eq: &[(Vec<f64>, f64)],
    active: &[(usize, f64)],
    n: usize,
) -> Option<(Vec<f64>, Vec<f64>)> {
    let me = eq.len() + active.len();
    let mut k = DMatrix::zeros(n + me, n + me);
    let mut r = DVector::zeros(n + me);
    for i in 0..n {
        for j in 0..n {
            k[(i, j)] = 2.0 * h[(i, j)];
        }
        r[i] = 2.0 * g[i];
    }
    let mut row = n;
    for (a, b) in eq {
        for j in 0..n {
            k[(row, j)] = a[j];
            k[(j, row)] = a[j];
        }
        r[row] = *b;
        row += 1;
    }
    for &(idx, b) in active {
        k[(row, idx)] = 1.0;
        k[(idx, row)] = 1.0;
        r[row] = b;
        row += 1;
    }
    let x = k.lu().solve(&r)?;
    if x.iter().any(|v| !v.is_finite()) {
        return None;
    }
    // first block row: 2Hα + Aᵀν = 2g, i.e. ∇‖Bα − y‖² + Aᵀν = 0: ν is the multiplier
    let lam: Vec<f64> = (0..active.len()).map(|i| x[n + eq.len() + i]).collect();
    Some((x.rows(0, n).iter().copied().collect(), lam))
}

/// The subject's curves in the model's controlled coordinates, per swing.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MeasuredSwing {
    /// Normalised phase of each point.
    pub s: Vec<f64>,
    /// Per controlled joint, the coordinate at each point [rad] (AS: q3, q4; US: φ_U − φ_A).
    pub rows: Vec<Vec<f64>>,
    /// θ_s in the model's sign [rad].
    pub theta_start_rad: f64,
    /// θ_f in the model's sign [rad].
    pub theta_end_rad: f64,
}

impl MeasuredSwing {
    /// θ of each point [rad, the model's sign]: θ_s + s (θ_f − θ_s).
    pub fn theta_rad(&self) -> Vec<f64> {
        self.s
            .iter()
            .map(|s| self.theta_start_rad + s * (self.theta_end_rad - self.theta_start_rad))
            .collect()
    }
}

/// Both swings of a subject's trial.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MeasuredCoordination {
    /// The assisted side (the model's assisted leg).
    pub assisted_side: Side,
    /// Assisted swing: q3 (assisted hip), q4 (assisted knee) against φ_U.
    pub assisted: MeasuredSwing,
    /// Unassisted swing: φ_U − φ_A against φ_A.
    pub unassisted: MeasuredSwing,
    /// Strides behind the assisted curves.
    pub strides: usize,
}

/// The assisted side: the side that is not the push-off side, unless overridden.
pub fn assisted_side(pushoff_side: Side, assisted_override: Option<Side>) -> Side {
    assisted_override.unwrap_or(pushoff_side.other())
}

fn interp(x: &[f64], y: &[f64], at: f64) -> f64 {
    // x increasing; NaN outside
    if x.is_empty() || at < x[0] || at > x[x.len() - 1] {
        return f64::NAN;
    }
    let k = x.partition_point(|v| *v < at).min(x.len() - 1);
    if k == 0 || x[k] == at {
        return y[k];
    }
    let w = (at - x[k - 1]) / (x[k] - x[k - 1]);
    y[k - 1] + w * (y[k] - y[k - 1])
}

/// The mean offset of the assisted heel strike within an unassisted stride, as a fraction of
/// that stride (from the strides' heel-strike times); `None` if no unassisted stride holds one.
pub fn heel_strike_offset(a: &TrialAnalysis, assisted: Side) -> Option<f64> {
    let hs_a: Vec<f64> = a
        .strides
        .iter()
        .filter(|x| x.side == assisted)
        .map(|x| x.heel_strike_s)
        .collect();
    let offsets: Vec<f64> = a
        .strides
        .iter()
        .filter(|x| x.side == assisted.other())
        .filter_map(|st| {
            hs_a.iter()
                .find(|&&t| t > st.heel_strike_s && t < st.heel_strike_s + st.stride_time_s)
                .map(|t| (t - st.heel_strike_s) / st.stride_time_s)
        })
        .collect();
    (!offsets.is_empty()).then(|| offsets.iter().sum::<f64>() / offsets.len() as f64)
}

/// Angle between the thigh and the hip → ankle line for knee flexion κ [rad].
pub fn leg_line_offset(knee_rad: f64, thigh_m: f64, shank_m: f64) -> f64 {
    (shank_m * knee_rad.sin()).atan2(thigh_m + shank_m * knee_rad.cos())
}

/// The measured coordination of one analysed trial (module docs give the mapping).
///
/// Assisted swing: the analysis's coordination curve (the assisted hip and knee against the
/// unassisted θ over the unassisted single support, averaged over strides) with θ_lab(s) =
/// θ_s + s (θ_f − θ_s) from the unassisted side's mean θ at the start and end of its single
/// support. Unassisted swing: the analysis has no such curve, so it is built from the mean
/// cycles — the unassisted hip and knee over the unassisted stride (0 % = its heel strike),
/// its swing from its mean toe-off (stance %) to 100 %, and the assisted stance θ (0–100 % of
/// the assisted stance) placed by the mean offset of the assisted heel strike in the
/// unassisted stride (from the strides' heel-strike times); s from that θ.
pub fn measured_coordination(
    a: &TrialAnalysis,
    assisted: Side,
    thigh_m: f64,
    shank_m: f64,
) -> Result<MeasuredCoordination, CoordinationFitError> {
    let u = assisted.other();
    let miss = |x: &str| CoordinationFitError::Missing(x.to_string());
    let cc = a
        .coordination
        .as_ref()
        .ok_or(miss("coordination curve (needs markers)"))?;
    let th_s = a
        .metrics
        .theta_ss_start_deg
        .get(u)
        .ok_or(miss("θ at the start of the unassisted single support"))?;
    let th_f = a
        .metrics
        .theta_ss_end_deg
        .get(u)
        .ok_or(miss("θ at the end of the unassisted single support"))?;
    let (mut s_a, mut q3, mut q4) = (Vec::new(), Vec::new(), Vec::new());
    for j in 0..cc.s.len() {
        let (s, h, k) = (cc.s[j], cc.hip_flexion_deg[j], cc.knee_flexion_deg[j]);
        if s.is_finite() && h.is_finite() && k.is_finite() {
            let th_lab = (th_s + s * (th_f - th_s)).to_radians();
            s_a.push(s);
            q3.push(-h.to_radians() + th_lab);
            q4.push(k.to_radians());
        }
    }
    // Unassisted swing from the mean cycles.
    let cu = a
        .cycles
        .get(&u)
        .ok_or(miss("mean cycles of the unassisted side"))?;
    let ca = a
        .cycles
        .get(&assisted)
        .ok_or(miss("mean cycles of the assisted side"))?;
    let stance_u = a
        .metrics
        .stance_pct
        .get(u)
        .ok_or(miss("stance % of the unassisted side"))?
        / 100.0;
    let stance_a = a
        .metrics
        .stance_pct
        .get(assisted)
        .ok_or(miss("stance % of the assisted side"))?
        / 100.0;
    let o = heel_strike_offset(a, assisted)
        .ok_or(miss("assisted heel strike within an unassisted stride"))?;
    let pts = cu.hip_flexion_deg.mean.len();
    let grid: Vec<f64> = (0..pts).map(|i| i as f64 / (pts - 1) as f64).collect();
    let th_grid: Vec<f64> = (0..ca.theta_stance_deg.mean.len())
        .map(|i| i as f64 / (ca.theta_stance_deg.mean.len() - 1) as f64)
        .collect();
    let theta_a = |p: f64| interp(&th_grid, &ca.theta_stance_deg.mean, (p - o) / stance_a);
    let (t0, t1) = (theta_a(stance_u), theta_a(1.0));
    if !(t0.is_finite() && t1.is_finite()) || t0 == t1 {
        return Err(miss("assisted stance θ over the unassisted swing"));
    }
    let (mut s_u, mut qu) = (Vec::new(), Vec::new());
    for &p in grid.iter().filter(|&&p| p >= stance_u) {
        let (h, k, th) = (
            interp(&grid, &cu.hip_flexion_deg.mean, p),
            interp(&grid, &cu.knee_flexion_deg.mean, p),
            theta_a(p),
        );
        if h.is_finite() && k.is_finite() && th.is_finite() {
            let beta = leg_line_offset(k.to_radians(), thigh_m, shank_m);
            s_u.push((th - t0) / (t1 - t0));
            qu.push(-h.to_radians() + beta + th.to_radians());
        }
    }
    Ok(MeasuredCoordination {
        assisted_side: assisted,
        assisted: MeasuredSwing {
            s: s_a,
            rows: vec![q3, q4],
            theta_start_rad: -th_s.to_radians(),
            theta_end_rad: -th_f.to_radians(),
        },
        unassisted: MeasuredSwing {
            s: s_u,
            rows: vec![qu],
            theta_start_rad: -t0.to_radians(),
            theta_end_rad: -t1.to_radians(),
        },
        strides: cc.strides,
    })
}

/// Options of the coordination fit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FitOptions {
    /// Bézier degree (the thesis's patterns are degree 5).
    pub degree: usize,
    /// Coefficient bounds = the measured range of each joint ± this margin [rad].
    pub rom_margin_rad: f64,
    /// The knee row ends straight (b(1) = b'(1) = 0) when the measured knee at s = 1 is within
    /// this of 0 [rad].
    pub knee_straight_within_rad: f64,
    /// Each row starts at the measured value at s = 0 (b(0) = y(0)), where the data has s = 0.
    pub match_start_value: bool,
    /// The controller re-matches α_0, α_1 and θ_s to the state at each swing start.
    pub rematch_at_swing_start: bool,
}

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            degree: 5,
            rom_margin_rad: 20f64.to_radians(),
            knee_straight_within_rad: 10f64.to_radians(),
            match_start_value: true,
            rematch_at_swing_start: true,
        }
    }
}

/// Residual of one joint [deg].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JointResidual {
    /// Joint name (`assisted_hip`, `assisted_knee`, `unassisted_hip`).
    pub joint: String,
    /// RMS [deg].
    pub rms_deg: f64,
    /// Largest |error| [deg].
    pub max_deg: f64,
    /// Points fitted.
    pub points: usize,
    /// Constraints imposed on the row.
    pub constraints: RowConstraints,
    /// Coefficients at a ROM bound.
    pub active_bounds: usize,
}

/// A fitted coordination controller with its residuals.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CoordinationFit {
    /// The controller (patterns and the given gains).
    pub coordination: Coordination,
    /// Per joint: assisted hip, assisted knee, unassisted hip.
    pub residuals: Vec<JointResidual>,
}

fn row_constraints(s: &[f64], y: &[f64], knee: bool, o: &FitOptions) -> RowConstraints {
    let (lo, hi) = y
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(*v), b.max(*v))
        });
    // a start value only where the data has s = 0 (the analysis's grid ends are often empty:
    // a stride's θ range need not reach them); the controller re-matches α_0 and α_1 to the
    // state at the swing start anyway
    let first = s.iter().zip(y).find(|p| p.0.abs() < 1e-9).map(|p| *p.1);
    let last = s.iter().zip(y).max_by(|a, b| a.0.total_cmp(b.0));
    let straight = knee
        && last
            .is_some_and(|(s, v)| (*s - 1.0).abs() < 1e-9 && v.abs() <= o.knee_straight_within_rad);
    RowConstraints {
        start_value: if o.match_start_value { first } else { None },
        start_slope: None,
        end_value: straight.then_some(0.0),
        end_slope: straight.then_some(0.0),
        bounds: Some((
            if straight { lo.min(0.0) } else { lo } - o.rom_margin_rad,
            hi + o.rom_margin_rad,
        )),
    }
}

/// Fit both swings' patterns to measured curves.
pub fn fit_coordination(
    m: &MeasuredCoordination,
    o: &FitOptions,
    gains: Gains,
) -> Result<CoordinationFit, CoordinationFitError> {
    let mut residuals = Vec::new();
    let mut pattern =
        |sw: &MeasuredSwing, names: &[&str]| -> Result<SwingPattern, CoordinationFitError> {
            let mut coefficients = Vec::new();
            for (i, y) in sw.rows.iter().enumerate() {
                let c = row_constraints(&sw.s, y, names[i] == "assisted_knee", o);
                let f = fit_bezier_row(&sw.s, y, o.degree, &c)?;
                residuals.push(JointResidual {
                    joint: names[i].to_string(),
                    rms_deg: f.rms.to_degrees(),
                    max_deg: f.max_abs.to_degrees(),
                    points: f.points,
                    constraints: c,
                    active_bounds: f.active_bounds.len(),
                });
                coefficients.push(f.coefficients);
            }
            Ok(SwingPattern {
                coefficients,
                theta_start_rad: sw.theta_start_rad,
                theta_end_rad: sw.theta_end_rad,
                match_start: o.rematch_at_swing_start,
            })
        };
    let assisted = pattern(&m.assisted, &["assisted_hip", "assisted_knee"])?;
    let unassisted = pattern(&m.unassisted, &["unassisted_hip"])?;
    Ok(CoordinationFit {
        coordination: Coordination {
            assisted,
            unassisted,
            gains,
            torque_limit_nm: None,
        },
        residuals,
    })
}

#[cfg(test)]
mod tests;
