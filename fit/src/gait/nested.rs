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

use super::design::{GaitDesign, Layout, decode};
use crate::biped::{RunOptions, Simulator};
use crate::control::Controller;
use crate::optim::sqp::{Evaluation, NotEvaluable, Problem};
use crate::poincare::{NewtonOptions, fixed_point_parallel, fixed_point_seeded};
use nalgebra::DMatrix;
use std::sync::RwLock;

/// Equality rows of the simultaneous form that the reduced form satisfies by construction.
pub const PERIODICITY_ROWS: usize = 4;

/// Newton settings of the inner fixed-point solve. The tolerance sits two decades above the
/// integration tolerance's effect on the map (≈ 1e-13 at 1e-11), so FD gradients over z_p
/// with relative step 1e-5 carry errors near 1e-7.
fn inner_newton() -> NewtonOptions {
    NewtonOptions {
        tol: 1e-11,
        max_iter: 20,
        final_jacobian: false,
        ..NewtonOptions::default()
    }
}

struct Anchor {
    zp: Vec<f64>,
    x: [f64; 4],
    jacobian: DMatrix<f64>,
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
            anchor: RwLock::new(Anchor { zp, x, jacobian }),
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
        let fp = match jac {
            Some(j) => fixed_point_seeded(&map, guess, j, &inner_newton()),
            None => fixed_point_parallel(&map, guess, &inner_newton()),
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
        crate::poincare::jacobian_parallel(&map, x, &inner_newton())
            .map_err(|e| NotEvaluable(format!("Jacobian at the fixed point: {e}")))
    }

    /// The fixed point of z_p (from the anchor).
    pub fn fixed_point(&self, zp: &[f64]) -> Result<[f64; 4], NotEvaluable> {
        let (x0, j0) = {
            let a = self.anchor.read().unwrap_or_else(|e| e.into_inner());
            if a.zp == zp {
                return Ok(a.x);
            }
            (a.x, a.jacobian.clone())
        };
        Self::solve(self.inner, zp, &x0, Some(j0))
    }

    /// The full design vector (fixed point and patterns) of z_p.
    pub fn full_vector(&self, zp: &[f64]) -> Result<Vec<f64>, NotEvaluable> {
        Ok(full(&self.fixed_point(zp)?, zp))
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
            };
        }
    }
}
