//! Gait design in the reduced space of the patterns alone: each evaluation solves the fixed
//! point x*(z_p) of the return map by Newton, so periodicity holds at every iterate and the
//! optimiser sees only the patterns (13 numbers: [`Layout`] without the section state).
//!
//! Why: with the section state among the variables (the simultaneous form of [`GaitDesign`]),
//! an unstable orbit's return map amplifies every change of z, and the linearised periodicity
//! rows mislead the line search (measured: ‖∇ℓ1‖ ≈ 2e3 at a ρ ≈ 12 orbit, the ℓ1 violation
//! falling only for steps below 1e-6; docs/RESULTS.md). In the reduced space the fixed point's
//! sensitivity is (I − J)⁻¹ ∂P/∂z_p, which an unstable J *damps*; it is ill-conditioned only
//! where an eigenvalue of J nears 1 — the fold where the periodic orbit ceases to exist, which
//! is exactly where the optimiser should be told "not evaluable".
//!
//! Each Newton solve starts from the fixed point of the last accepted iterate, with that
//! point's Jacobian for chord steps (a fresh one only when a chord step stalls). The anchor
//! moves only in [`Problem::accept`], which the SQP calls sequentially, so the parallel
//! finite differences stay deterministic.
//!
//! With [`DesignSettings::implicit_gradients`](super::design::DesignSettings) the solves
//! start from the anchor moved by its first-order sensitivity, x0 + dx*/dz_p · Δz_p, with the
//! Jacobian Broyden-updated, and the gradients at an accepted iterate come from the implicit
//! function theorem rather than from finite differences through the inner solve: central differences of the simultaneous
//! form's point over (x, z_p) at the fixed point, then dx*/dz_p = −(∂R/∂x)⁻¹ ∂R/∂z_p with R the
//! periodicity rows, and each row's reduced gradient ∂g/∂z_p + ∂g/∂x · dx*/dz_p. Why: the
//! re-matched patterns' return map has an eigenvalue near 1 (1.008 on the 1.10 m/s library
//! gait), so a step of z_p moves x* by ~30× the step, each shifted fixed point took 4–67 maps,
//! and x*(z_p) curves enough on that scale that the differences through it were off by up to
//! 10 % in the cost and in sign in the NEC2 row (the test below). The point itself needs no
//! Newton solve (34 points, no shifted fixed point) and carries no inner-tolerance noise.
//! Off by default: on the bundled subjects it stalled S02's stability bound and the round
//! trip's final stage (docs/PERFORMANCE.md "Implicit gradients").

use super::design::{GaitDesign, Layout, decode};
use crate::biped::{RunOptions, Simulator};
use crate::control::Controller;
use crate::optim::sqp::{Evaluation, Gradients, NotEvaluable, Problem, SqpSettings, fd_gradients};
use crate::poincare::{NewtonOptions, fixed_point_parallel, fixed_point_seeded};
use nalgebra::DMatrix;
use std::sync::RwLock;

/// Equality rows of the simultaneous form that the reduced form satisfies by construction.
pub const PERIODICITY_ROWS: usize = 4;

/// Newton settings of the inner fixed-point solve. The tolerance sits two decades above the
/// integration tolerance's effect on the map (≈ 1e-13 at the design's 1e-11), so FD gradients
/// over z_p with relative step 1e-5 carry errors near 1e-7. At the subject fit's 1e-10 the
/// gradients stay within 1.7e-3 (relative) of those at 1e-12 (`--example tol_probe`).
fn inner_newton(broyden: bool) -> NewtonOptions {
    NewtonOptions {
        tol: 1e-11,
        max_iter: 20,
        final_jacobian: false,
        broyden,
        ..NewtonOptions::default()
    }
}

struct Anchor {
    zp: Vec<f64>,
    x: [f64; 4],
    jacobian: DMatrix<f64>,
    /// dx*/dz_p at the anchor, once [`NestedDesign::gradients`] has computed it: the
    /// first-order predictor of the next solves' starts.
    sensitivity: Option<DMatrix<f64>>,
}

/// The design problem over the patterns only (see the module doc).
pub struct NestedDesign<'a> {
    pub inner: &'a GaitDesign,
    /// Drop the cost (f = 0): a restoration solve that only seeks feasibility, from an
    /// iterate that cost steps left slightly off the constraints.
    pub feasibility_only: bool,
    anchor: RwLock<Anchor>,
}

/// The pattern part z_p of a full design vector.
pub fn patterns_of(z: &[f64]) -> Vec<f64> {
    z[Layout::SECTION.end..].to_vec()
}

/// The full design vector of a section state and patterns.
pub fn full(x: &[f64; 4], zp: &[f64]) -> Vec<f64> {
    let mut z = x.to_vec();
    z.extend_from_slice(zp);
    z
}

impl<'a> NestedDesign<'a> {
    /// Anchor at the fixed point of `z`'s patterns nearest (in Newton's sense) to `z`'s
    /// section state.
    pub fn new(inner: &'a GaitDesign, z: &[f64]) -> Result<Self, NotEvaluable> {
        let zp = patterns_of(z);
        let guess = [z[0], z[1], z[2], z[3]];
        let x = Self::solve(inner, &zp, &guess, None)?;
        let jacobian = Self::matched_jacobian(inner, &zp, &x)?;
        Ok(Self {
            inner,
            feasibility_only: false,
            anchor: RwLock::new(Anchor {
                zp,
                x,
                jacobian,
                sensitivity: None,
            }),
        })
    }

    fn map_opts(inner: &GaitDesign) -> RunOptions {
        RunOptions {
            steps: 2,
            samples_per_phase: 0,
            sample_period_s: 0.0,
            ..inner.opts()
        }
    }

    fn solve(
        inner: &GaitDesign,
        zp: &[f64],
        guess: &[f64; 4],
        jac: Option<DMatrix<f64>>,
    ) -> Result<[f64; 4], NotEvaluable> {
        let (c, _) = decode(&full(guess, zp), inner.gains);
        let ctrl = Controller::Coordination(c);
        let sim = Simulator::new(&inner.dy, &ctrl, Self::map_opts(inner));
        let map = |s: &[f64]| sim.return_map(s);
        let newton = inner_newton(inner.settings.implicit_gradients);
        let fp = match jac {
            Some(j) => fixed_point_seeded(&map, guess, j, &newton),
            None => fixed_point_parallel(&map, guess, &newton),
        }
        .map_err(|e| NotEvaluable(format!("no fixed point: {e}")))?;
        Ok([fp.x[0], fp.x[1], fp.x[2], fp.x[3]])
    }

    fn matched_jacobian(
        inner: &GaitDesign,
        zp: &[f64],
        x: &[f64; 4],
    ) -> Result<DMatrix<f64>, NotEvaluable> {
        let (c, _) = decode(&full(x, zp), inner.gains);
        let ctrl = Controller::Coordination(c);
        let sim = Simulator::new(&inner.dy, &ctrl, Self::map_opts(inner));
        let map = |s: &[f64]| sim.return_map(s);
        crate::poincare::jacobian_parallel(&map, x, &inner_newton(false))
            .map_err(|e| NotEvaluable(format!("Jacobian at the fixed point: {e}")))
    }

    /// The fixed point of z_p (from the anchor).
    pub fn fixed_point(&self, zp: &[f64]) -> Result<[f64; 4], NotEvaluable> {
        let (x0, j0) = {
            let a = self.anchor.read().unwrap_or_else(|e| e.into_inner());
            if a.zp == zp {
                return Ok(a.x);
            }
            let mut x0 = a.x;
            if let Some(sens) = &a.sensitivity {
                let dz = nalgebra::DVector::from_iterator(
                    zp.len(),
                    zp.iter().zip(&a.zp).map(|(z, z0)| z - z0),
                );
                let dx = sens * dz;
                x0.iter_mut().zip(dx.iter()).for_each(|(x, d)| *x += d);
            }
            (x0, a.jacobian.clone())
        };
        Self::solve(self.inner, zp, &x0, Some(j0))
    }

    /// The full design vector (fixed point and patterns) of z_p.
    pub fn full_vector(&self, zp: &[f64]) -> Result<Vec<f64>, NotEvaluable> {
        Ok(full(&self.fixed_point(zp)?, zp))
    }
}

/// Relative step of [`NestedDesign::gradients`]' differences over (x, z_p), below the SQP's
/// 1e-5: off the orbit, the NEC2 row varies on that scale of x (measured on the 1.10 m/s
/// library gait: its reduced gradient −495 at 1e-5 against 16.2 at 1e-6 and 1e-7, where the
/// differences through the fixed point agree). No Newton solve stands between the two sides,
/// so the smaller step costs nothing; the map's noise (≈ 1e-13) stays 1e-7 of it.
const IMPLICIT_FD_STEP: f64 = 1e-6;

/// The simultaneous form (section state and patterns, periodicity among the equalities) as a
/// problem, for the finite differences of [`NestedDesign::gradients`].
struct Simultaneous<'a>(&'a GaitDesign);

impl Problem for Simultaneous<'_> {
    fn dim(&self) -> usize {
        Layout::N
    }

    fn eval(&self, z: &[f64]) -> Result<Evaluation, NotEvaluable> {
        Ok(self.0.point(z)?.value)
    }

    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        self.0.bounds()
    }
}

impl Problem for NestedDesign<'_> {
    fn dim(&self) -> usize {
        Layout::N - Layout::SECTION.end
    }

    fn eval(&self, zp: &[f64]) -> Result<Evaluation, NotEvaluable> {
        let z = self.full_vector(zp)?;
        let mut v = self.inner.point(&z)?.value;
        v.eq.drain(..PERIODICITY_ROWS);
        if self.feasibility_only {
            v.f = 0.0;
        }
        Ok(v)
    }

    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let (lo, hi) = self.inner.bounds();
        (patterns_of(&lo), patterns_of(&hi))
    }

    fn gradients(
        &self,
        zp: &[f64],
        _at: &Evaluation,
        settings: &SqpSettings,
    ) -> Option<(Gradients, usize)> {
        if !self.inner.settings.implicit_gradients {
            return None;
        }
        let x = {
            let a = self.anchor.read().unwrap_or_else(|e| e.into_inner());
            (a.zp == zp).then_some(a.x)?
        };
        let z = full(&x, zp);
        let full_problem = Simultaneous(self.inner);
        let base = full_problem.eval(&z).ok()?;
        let (lo, hi) = full_problem.bounds();
        let settings = SqpSettings {
            fd_step: IMPLICIT_FD_STEP,
            ..*settings
        };
        let (g, evals) = fd_gradients(&full_problem, &z, &base, &settings, &lo, &hi, 0).ok()?;
        let (nx, np) = (PERIODICITY_ROWS, zp.len());
        let r_x = DMatrix::from_fn(nx, nx, |i, j| g.eq[i][j]);
        let r_p = DMatrix::from_fn(nx, np, |i, j| g.eq[i][nx + j]);
        // dx*/dz_p; singular only at the fold, where the SQP's own differences take over
        let dx = -r_x.lu().solve(&r_p)?;
        {
            let mut a = self.anchor.write().unwrap_or_else(|e| e.into_inner());
            if a.zp == zp {
                a.sensitivity = Some(dx.clone());
            }
        }
        let reduce = |row: &[f64]| -> Vec<f64> {
            (0..np)
                .map(|j| row[nx + j] + (0..nx).map(|i| row[i] * dx[(i, j)]).sum::<f64>())
                .collect()
        };
        let f = if self.feasibility_only {
            vec![0.0; np]
        } else {
            reduce(&g.f)
        };
        let reduced = Gradients {
            f,
            eq: g.eq[nx..].iter().map(|r| reduce(r)).collect(),
            ineq: g.ineq.iter().map(|r| reduce(r)).collect(),
        };
        Some((reduced, evals + 1))
    }

    fn accept(&self, zp: &[f64]) {
        // An accepted iterate was evaluable, so its fixed point exists; should the Jacobian
        // fail there, the old anchor stays (a later solve recomputes a fresh Jacobian anyway).
        if let Ok(x) = self.fixed_point(zp)
            && let Ok(jacobian) = Self::matched_jacobian(self.inner, zp, &x)
        {
            let mut a = self.anchor.write().unwrap_or_else(|e| e.into_inner());
            *a = Anchor {
                zp: zp.to_vec(),
                x,
                jacobian,
                sensitivity: None,
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gait::design::sqp_settings;
    use crate::subject::model_fit::library_design;

    #[test]
    fn implicit_gradients_match_differences_through_the_fixed_point() {
        // The 1.10 m/s library gait under the fit's design settings, NEC2 on: the reduced
        // gradients of the implicit function theorem against central differences of the
        // reduced problem itself (each side a Newton solve of the shifted fixed point).
        let (mut design, z) = library_design(2);
        design.stability = true;
        design.settings.implicit_gradients = true;
        // the design's tolerance: at a step of 1e-6 both sides carry the map's noise, and at
        // the subject fit's 1e-10 that alone puts them 8e-3 apart
        design.settings.tolerance = 1e-11;
        let nested = NestedDesign::new(&design, &z).expect("the library gait has a fixed point");
        let zp = patterns_of(&z);
        let at = nested.eval(&zp).expect("evaluable");
        let settings = sqp_settings(&design.settings);
        let (implicit, evals) = nested
            .gradients(&zp, &at, &settings)
            .expect("the implicit gradients evaluate at the anchor");
        // one point and two per coordinate of the section state and the patterns
        assert_eq!(evals, 1 + 2 * Layout::N);
        let (lo, hi) = nested.bounds();
        // the reference at the same step: at the SQP's 1e-5 the differences through the
        // shifted fixed points are themselves off by up to 10 % (f) and in sign (NEC2)
        let settings = SqpSettings {
            fd_step: IMPLICIT_FD_STEP,
            ..settings
        };
        let (through, _) = fd_gradients(&nested, &zp, &at, &settings, &lo, &hi, 0)
            .expect("the differences evaluate");
        let mut worst: f64 = 0.0;
        for (a, b) in implicit.rows().zip(through.rows()) {
            for (x, y) in a.iter().zip(b) {
                worst = worst.max((x - y).abs() / y.abs().max(1.0));
            }
        }
        // measured 1.7e-3, in the NEC2 row (its own differenced Jacobian's noise); at a step
        // of 1e-5 the implicit NEC2 row is off by 180×
        assert!(worst < 5e-3, "worst relative difference {worst:e}");
    }
}
