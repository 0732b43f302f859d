//! Explicit Runge–Kutta integrators on fixed-size states `[f64; N]`: an adaptive
//! Dormand–Prince 5(4) with Hairer's 4th-order continuous (dense) output, and a fixed-step
//! classical RK4 kept as the reference for convergence-order tests.
//!
//! Why our own and not a crate: the `differential-equations` crate's event locator loses its
//! bracket (research/crates.md §3.6), `ode_solvers` pins another nalgebra, and the hybrid
//! simulator needs exact control of the step, the dense output and the re-integration to an
//! event time. Every buffer is a stack array, so a step never allocates.

/// Dormand–Prince 5(4) tableau (Hairer, Nørsett & Wanner, "Solving ODEs I", table 5.2).
mod tableau {
    pub const C2: f64 = 1.0 / 5.0;
    pub const C3: f64 = 3.0 / 10.0;
    pub const C4: f64 = 4.0 / 5.0;
    pub const C5: f64 = 8.0 / 9.0;
    pub const A21: f64 = 1.0 / 5.0;
    pub const A31: f64 = 3.0 / 40.0;
    pub const A32: f64 = 9.0 / 40.0;
    pub const A41: f64 = 44.0 / 45.0;
    pub const A42: f64 = -56.0 / 15.0;
    pub const A43: f64 = 32.0 / 9.0;
    pub const A51: f64 = 19372.0 / 6561.0;
    pub const A52: f64 = -25360.0 / 2187.0;
    pub const A53: f64 = 64448.0 / 6561.0;
    pub const A54: f64 = -212.0 / 729.0;
    pub const A61: f64 = 9017.0 / 3168.0;
    pub const A62: f64 = -355.0 / 33.0;
    pub const A63: f64 = 46732.0 / 5247.0;
    pub const A64: f64 = 49.0 / 176.0;
    pub const A65: f64 = -5103.0 / 18656.0;
    pub const A71: f64 = 35.0 / 384.0;
    pub const A73: f64 = 500.0 / 1113.0;
    pub const A74: f64 = 125.0 / 192.0;
    pub const A75: f64 = -2187.0 / 6784.0;
    pub const A76: f64 = 11.0 / 84.0;
    // error estimate y5 - y4
    pub const E1: f64 = 71.0 / 57600.0;
    pub const E3: f64 = -71.0 / 16695.0;
    pub const E4: f64 = 71.0 / 1920.0;
    pub const E5: f64 = -17253.0 / 339200.0;
    pub const E6: f64 = 22.0 / 525.0;
    pub const E7: f64 = -1.0 / 40.0;
    // dense output (Hairer's dopri5.f, CONTD5)
    pub const D1: f64 = -12715105075.0 / 11282082432.0;
    pub const D3: f64 = 87487479700.0 / 32700410799.0;
    pub const D4: f64 = -10690763975.0 / 1880347072.0;
    pub const D5: f64 = 701980252875.0 / 199316789632.0;
    pub const D6: f64 = -1453857185.0 / 822651844.0;
    pub const D7: f64 = 69997945.0 / 29380423.0;
}

/// Tolerances and limits of the adaptive integrator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// Relative tolerance per component.
    pub rtol: f64,
    /// Absolute tolerance per component.
    pub atol: f64,
    /// Largest step [s]; also bounds how far apart two crossings of a guard may hide in one step.
    pub h_max: f64,
    /// First trial step [s].
    pub h_init: f64,
    /// Smallest step [s] before the integrator gives up.
    pub h_min: f64,
    /// Most accepted + rejected steps in one call.
    pub max_steps: usize,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            rtol: 1e-10,
            atol: 1e-10,
            h_max: 0.02,
            h_init: 1e-3,
            h_min: 1e-14,
            max_steps: 200_000,
        }
    }
}

impl Settings {
    /// Settings with `rtol = atol = tol`, the rest default.
    pub fn with_tol(tol: f64) -> Self {
        Self {
            rtol: tol,
            atol: tol,
            ..Self::default()
        }
    }
}

/// One accepted step with its continuous extension: `y(t0 + θh)` for θ ∈ [0, 1].
#[derive(Debug, Clone, Copy)]
pub struct DenseStep<const N: usize> {
    /// Start of the step.
    pub t0: f64,
    /// Step size.
    pub h: f64,
    /// State at the start of the step.
    pub y0: [f64; N],
    /// Derivative at the start of the step (k1).
    pub f0: [f64; N],
    rcont: [[f64; N]; 5],
}

impl<const N: usize> DenseStep<N> {
    /// End time of the step.
    pub fn t1(&self) -> f64 {
        self.t0 + self.h
    }

    /// State at the end of the step.
    pub fn y1(&self) -> [f64; N] {
        let mut y = [0.0; N];
        for (i, yi) in y.iter_mut().enumerate() {
            *yi = self.rcont[0][i] + self.rcont[1][i];
        }
        y
    }

    /// Dense output at time `t` (4th order, continuous across steps).
    pub fn eval(&self, t: f64) -> [f64; N] {
        let th = (t - self.t0) / self.h;
        let th1 = 1.0 - th;
        let mut y = [0.0; N];
        for (i, yi) in y.iter_mut().enumerate() {
            let r = &self.rcont;
            *yi = r[0][i] + th * (r[1][i] + th1 * (r[2][i] + th * (r[3][i] + th1 * r[4][i])));
        }
        y
    }
}

/// Why an integration could not go on.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum IntegrationError {
    /// The step size fell below `h_min`.
    #[error("step size underflow at t = {t} s")]
    StepSizeUnderflow {
        /// time reached
        t: f64,
    },
    /// The right-hand side returned a NaN or infinity.
    #[error("non-finite derivative or state at t = {t} s")]
    NonFinite {
        /// time reached
        t: f64,
    },
    /// More than `max_steps` steps were needed.
    #[error("step limit reached at t = {t} s")]
    TooManySteps {
        /// time reached
        t: f64,
    },
}

impl IntegrationError {
    /// The time the integration reached.
    pub fn time(&self) -> f64 {
        match *self {
            IntegrationError::StepSizeUnderflow { t }
            | IntegrationError::NonFinite { t }
            | IntegrationError::TooManySteps { t } => t,
        }
    }
}

/// Adaptive Dormand–Prince 5(4). Holds only the step-size memory between calls.
#[derive(Debug, Clone, Copy)]
pub struct Dopri5 {
    /// Tolerances and limits.
    pub settings: Settings,
    h_next: f64,
    /// Accepted steps since construction (statistics).
    pub accepted: usize,
    /// Rejected steps since construction (statistics).
    pub rejected: usize,
    /// Right-hand-side evaluations since construction (statistics).
    pub evaluations: usize,
}

/// Result of one attempted step (by value: the dense step lives on the stack, no allocation).
#[allow(clippy::large_enum_variant)]
pub enum StepOutcome<const N: usize> {
    /// The step was accepted; its dense output and the derivative at its end (FSAL).
    Accepted(DenseStep<N>, [f64; N]),
    /// Rejected; retry with the suggested step.
    Rejected,
}

impl Dopri5 {
    /// A new integrator.
    pub fn new(settings: Settings) -> Self {
        Self {
            settings,
            h_next: settings.h_init,
            accepted: 0,
            rejected: 0,
            evaluations: 0,
        }
    }

    /// Step size the next step will try.
    pub fn next_step(&self) -> f64 {
        self.h_next
    }

    /// Override the next trial step (e.g. after a reset map).
    pub fn set_next_step(&mut self, h: f64) {
        self.h_next = h.clamp(self.settings.h_min, self.settings.h_max);
    }

    /// One Dormand–Prince step of size `h` from `(t, y)` with `k1 = f(t, y)` given.
    /// Returns the 5th-order solution, the error estimate and the stages (for dense output).
    #[allow(clippy::type_complexity)]
    pub fn raw_step<const N: usize, F>(
        &mut self,
        f: &mut F,
        t: f64,
        y: &[f64; N],
        k1: &[f64; N],
        h: f64,
    ) -> ([f64; N], [f64; N], [[f64; N]; 7])
    where
        F: FnMut(f64, &[f64; N], &mut [f64; N]),
    {
        use tableau::*;
        let mut k = [[0.0; N]; 7];
        k[0] = *k1;
        let mut ys = [0.0; N];
        for i in 0..N {
            ys[i] = y[i] + h * A21 * k[0][i];
        }
        f(t + C2 * h, &ys, &mut k[1]);
        for i in 0..N {
            ys[i] = y[i] + h * (A31 * k[0][i] + A32 * k[1][i]);
        }
        f(t + C3 * h, &ys, &mut k[2]);
        for i in 0..N {
            ys[i] = y[i] + h * (A41 * k[0][i] + A42 * k[1][i] + A43 * k[2][i]);
        }
        f(t + C4 * h, &ys, &mut k[3]);
        for i in 0..N {
            ys[i] = y[i] + h * (A51 * k[0][i] + A52 * k[1][i] + A53 * k[2][i] + A54 * k[3][i]);
        }
        f(t + C5 * h, &ys, &mut k[4]);
        for i in 0..N {
            ys[i] = y[i]
                + h * (A61 * k[0][i]
                    + A62 * k[1][i]
                    + A63 * k[2][i]
                    + A64 * k[3][i]
                    + A65 * k[4][i]);
        }
        f(t + h, &ys, &mut k[5]);
        let mut y1 = [0.0; N];
        for i in 0..N {
            y1[i] = y[i]
                + h * (A71 * k[0][i]
                    + A73 * k[2][i]
                    + A74 * k[3][i]
                    + A75 * k[4][i]
                    + A76 * k[5][i]);
        }
        f(t + h, &y1, &mut k[6]);
        self.evaluations += 6;
        let mut err = [0.0; N];
        for i in 0..N {
            err[i] = h
                * (E1 * k[0][i]
                    + E3 * k[2][i]
                    + E4 * k[3][i]
                    + E5 * k[4][i]
                    + E6 * k[5][i]
                    + E7 * k[6][i]);
        }
        (y1, err, k)
    }

    /// Try one adaptive step from `(t, y)` with derivative `k1`, never past `t_end`.
    pub fn try_step<const N: usize, F>(
        &mut self,
        f: &mut F,
        t: f64,
        y: &[f64; N],
        k1: &[f64; N],
        t_end: f64,
    ) -> Result<StepOutcome<N>, IntegrationError>
    where
        F: FnMut(f64, &[f64; N], &mut [f64; N]),
    {
        let s = self.settings;
        let mut h = self.h_next.min(s.h_max);
        let remaining = t_end - t;
        let last = h >= remaining;
        if last {
            h = remaining;
        }
        if h < s.h_min && !last {
            return Err(IntegrationError::StepSizeUnderflow { t });
        }
        let (y1, err, k) = self.raw_step(f, t, y, k1, h);
        let mut e = 0.0f64;
        let mut finite = true;
        for i in 0..N {
            let sc = s.atol + s.rtol * y[i].abs().max(y1[i].abs());
            let r = (err[i] / sc).abs();
            if !r.is_finite() || !y1[i].is_finite() || !k[6][i].is_finite() {
                finite = false;
            }
            e = e.max(r);
        }
        if !finite {
            // shrink hard; a NaN may come from leaving the model's domain mid-step
            self.rejected += 1;
            self.h_next = h * 0.1;
            if self.h_next < s.h_min {
                return Err(IntegrationError::NonFinite { t });
            }
            return Ok(StepOutcome::Rejected);
        }
        let fac = if e == 0.0 {
            5.0
        } else {
            (0.9 * e.powf(-0.2)).clamp(0.2, 5.0)
        };
        if e <= 1.0 {
            self.accepted += 1;
            // keep the suggested step for the next call even if this one was cut at t_end
            let proposed = if last && h < self.h_next {
                self.h_next
            } else {
                h * fac
            };
            self.h_next = proposed.clamp(s.h_min, s.h_max);
            let dense = Self::dense(t, h, y, &y1, &k);
            Ok(StepOutcome::Accepted(dense, k[6]))
        } else {
            self.rejected += 1;
            self.h_next = h * fac.min(1.0);
            if self.h_next < s.h_min {
                return Err(IntegrationError::StepSizeUnderflow { t });
            }
            Ok(StepOutcome::Rejected)
        }
    }

    fn dense<const N: usize>(
        t0: f64,
        h: f64,
        y0: &[f64; N],
        y1: &[f64; N],
        k: &[[f64; N]; 7],
    ) -> DenseStep<N> {
        use tableau::*;
        let mut r = [[0.0; N]; 5];
        for i in 0..N {
            let dy = y1[i] - y0[i];
            let bspl = h * k[0][i] - dy;
            r[0][i] = y0[i];
            r[1][i] = dy;
            r[2][i] = bspl;
            r[3][i] = dy - h * k[6][i] - bspl;
            r[4][i] = h
                * (D1 * k[0][i]
                    + D3 * k[2][i]
                    + D4 * k[3][i]
                    + D5 * k[4][i]
                    + D6 * k[5][i]
                    + D7 * k[6][i]);
        }
        DenseStep {
            t0,
            h,
            y0: *y0,
            f0: k[0],
            rcont: r,
        }
    }

    /// Integrate from `t0` to `t1` without events; `observer` sees every accepted step.
    pub fn integrate<const N: usize, F, O>(
        &mut self,
        f: &mut F,
        t0: f64,
        y0: &[f64; N],
        t1: f64,
        observer: &mut O,
    ) -> Result<[f64; N], IntegrationError>
    where
        F: FnMut(f64, &[f64; N], &mut [f64; N]),
        O: FnMut(&DenseStep<N>),
    {
        let mut t = t0;
        let mut y = *y0;
        let mut k1 = [0.0; N];
        f(t, &y, &mut k1);
        self.evaluations += 1;
        let mut n = 0usize;
        while t < t1 {
            n += 1;
            if n > self.settings.max_steps {
                return Err(IntegrationError::TooManySteps { t });
            }
            match self.try_step(f, t, &y, &k1, t1)? {
                StepOutcome::Accepted(d, k_end) => {
                    observer(&d);
                    t = if t1 - d.t1() <= 0.0 { t1 } else { d.t1() };
                    y = d.y1();
                    k1 = k_end;
                }
                StepOutcome::Rejected => {}
            }
        }
        Ok(y)
    }
}

/// One classical 4th-order Runge–Kutta step.
pub fn rk4_step<const N: usize, F>(f: &mut F, t: f64, y: &[f64; N], h: f64) -> [f64; N]
where
    F: FnMut(f64, &[f64; N], &mut [f64; N]),
{
    let mut k1 = [0.0; N];
    let mut k2 = [0.0; N];
    let mut k3 = [0.0; N];
    let mut k4 = [0.0; N];
    let mut ys = [0.0; N];
    f(t, y, &mut k1);
    for i in 0..N {
        ys[i] = y[i] + 0.5 * h * k1[i];
    }
    f(t + 0.5 * h, &ys, &mut k2);
    for i in 0..N {
        ys[i] = y[i] + 0.5 * h * k2[i];
    }
    f(t + 0.5 * h, &ys, &mut k3);
    for i in 0..N {
        ys[i] = y[i] + h * k3[i];
    }
    f(t + h, &ys, &mut k4);
    let mut out = [0.0; N];
    for i in 0..N {
        out[i] = y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
    out
}

/// `n` fixed RK4 steps of size `(t1 - t0)/n`.
pub fn rk4_integrate<const N: usize, F>(
    f: &mut F,
    t0: f64,
    y0: &[f64; N],
    t1: f64,
    n: usize,
) -> [f64; N]
where
    F: FnMut(f64, &[f64; N], &mut [f64; N]),
{
    let h = (t1 - t0) / n as f64;
    let mut y = *y0;
    for j in 0..n {
        y = rk4_step(f, t0 + j as f64 * h, &y, h);
    }
    y
}

#[cfg(test)]
mod tests {
    use super::*;

    fn oscillator(_t: f64, y: &[f64; 2], dy: &mut [f64; 2]) {
        dy[0] = y[1];
        dy[1] = -y[0];
    }

    #[test]
    fn dopri5_matches_exact_harmonic_oscillator() {
        // exact solution cos t, -sin t; error must scale with the tolerance
        for tol in [1e-8, 1e-10, 1e-12] {
            let mut s = Dopri5::new(Settings::with_tol(tol));
            let y = s
                .integrate(&mut oscillator, 0.0, &[1.0, 0.0], 10.0, &mut |_| {})
                .unwrap();
            let err = (y[0] - 10f64.cos()).abs().max((y[1] + 10f64.sin()).abs());
            assert!(err < 100.0 * tol, "tol {tol}: err {err}");
        }
    }

    #[test]
    fn dense_output_is_4th_order_accurate_inside_steps() {
        let mut s = Dopri5::new(Settings::with_tol(1e-10));
        let mut worst = 0.0f64;
        s.integrate(
            &mut oscillator,
            0.0,
            &[1.0, 0.0],
            6.0,
            &mut |d: &DenseStep<2>| {
                for j in 1..10 {
                    let t = d.t0 + d.h * j as f64 / 10.0;
                    let y = d.eval(t);
                    worst = worst
                        .max((y[0] - t.cos()).abs())
                        .max((y[1] + t.sin()).abs());
                }
                // end points reproduce the step exactly
                let y1 = d.eval(d.t1());
                assert!((y1[0] - d.y1()[0]).abs() < 1e-15);
            },
        )
        .unwrap();
        assert!(worst < 1e-8, "dense error {worst}");
    }

    #[test]
    fn rk4_error_falls_sixteenfold_per_halving() {
        // y' = -y, y(0)=1 on [0, 2]: exact e^{-2}
        let mut f = |_t: f64, y: &[f64; 1], dy: &mut [f64; 1]| dy[0] = -y[0];
        let mut e = |n| (rk4_integrate(&mut f, 0.0, &[1.0], 2.0, n)[0] - (-2f64).exp()).abs();
        let (e1, e2, e3) = (e(20), e(40), e(80));
        assert!((e1 / e2 - 16.0).abs() < 1.0, "{}", e1 / e2);
        assert!((e2 / e3 - 16.0).abs() < 1.0, "{}", e2 / e3);
    }
}
