//! Smooth building blocks: cubic Hermite segments, normalised bumps, smoothsteps, and the
//! per-stance force-curve shapes (vertical double hump, AP braking then propulsion) on the
//! normalised stance time s ∈ [0, 1].
//!
//! Shapes are dimensionless; the gait model scales them so the impulses balance (see
//! [`crate::gait`]). Every shape is C¹ so the derived CoM and marker trajectories are smooth.

/// The cubic Hermite interpolant on t ∈ [0, 1] from `y0` (slope `m0`) to `y1` (slope `m1`),
/// slopes per unit t.
pub fn hermite(y0: f64, m0: f64, y1: f64, m1: f64, t: f64) -> f64 {
    let t2 = t * t;
    let t3 = t2 * t;
    (2.0 * t3 - 3.0 * t2 + 1.0) * y0
        + (t3 - 2.0 * t2 + t) * m0
        + (-2.0 * t3 + 3.0 * t2) * y1
        + (t3 - t2) * m1
}

/// The cubic smoothstep 3t² − 2t³, clamped to [0, 1] outside.
pub fn smoothstep(t: f64) -> f64 {
    let t = t.clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// ∫₀ᵗ smoothstep, for t ∈ [0, 1] (used for the analytic belt position).
pub fn smoothstep_integral(t: f64) -> f64 {
    let t = t.clamp(0.0, 1.0);
    t * t * t - 0.5 * t * t * t * t
}

/// `u^a (1 − u)^b` on [0, 1], scaled to peak 1 (at u = a / (a + b)); zero outside.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bump {
    pub a: f64,
    pub b: f64,
}

impl Bump {
    pub fn eval(&self, u: f64) -> f64 {
        if !(0.0..=1.0).contains(&u) {
            return 0.0;
        }
        let peak_u = self.a / (self.a + self.b);
        let norm = peak_u.powf(self.a) * (1.0 - peak_u).powf(self.b);
        u.powf(self.a) * (1.0 - u).powf(self.b) / norm
    }
}

/// The vertical GRF shape of one stance: a piecewise cubic Hermite through five knots
/// (contact, first peak, valley, second peak, toe-off) with zero slope at the peaks and the
/// valley, so those are the curve's extremes. Values are relative to the first peak.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VerticalShape {
    /// Knot positions in stance time: first peak, valley, second peak.
    pub s_peak1: f64,
    pub s_valley: f64,
    pub s_peak2: f64,
    /// Valley and second-peak values relative to the first peak.
    pub valley: f64,
    pub peak2: f64,
    /// Slopes at contact and toe-off in units of (peak value / segment length); below 3 the
    /// rise has no overshoot, lower values give the S-shaped loading of real plates.
    pub rise_slope: f64,
    pub fall_slope: f64,
}

impl VerticalShape {
    pub fn eval(&self, s: f64) -> f64 {
        if !(0.0..=1.0).contains(&s) {
            return 0.0;
        }
        let knots = [
            (0.0, 0.0, self.rise_slope),
            (self.s_peak1, 1.0, 0.0),
            (self.s_valley, self.valley, 0.0),
            (self.s_peak2, self.peak2, 0.0),
            (1.0, 0.0, -self.fall_slope * self.peak2),
        ];
        for w in knots.windows(2) {
            let (s0, y0, m0) = w[0];
            let (s1, y1, m1) = w[1];
            if s <= s1 {
                let h = s1 - s0;
                // Slopes in the knots are per segment (value / segment), so the end segments'
                // steepness does not depend on where the peaks sit.
                return hermite(y0, m0, y1, m1, (s - s0) / h);
            }
        }
        0.0
    }
}

/// The anterior-posterior GRF shape of one stance: a braking bump on [0, s0] and a propulsive
/// bump on [s0, 1]; `s0` is the braking → propulsion zero crossing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ApShape {
    pub s0: f64,
    pub brake: Bump,
    pub prop: Bump,
}

impl ApShape {
    /// The braking part (positive number; the force is minus its amplitude times this).
    pub fn brake(&self, s: f64) -> f64 {
        if s < 0.0 || s > self.s0 {
            0.0
        } else {
            self.brake.eval(s / self.s0)
        }
    }
    /// The propulsive part.
    pub fn prop(&self, s: f64) -> f64 {
        if s < self.s0 || s > 1.0 {
            0.0
        } else {
            self.prop.eval((s - self.s0) / (1.0 - self.s0))
        }
    }
}

/// Composite Simpson integral of `f` over [a, b] with `n` (even) intervals; 0 when b ≤ a.
pub fn simpson(f: impl Fn(f64) -> f64, a: f64, b: f64, n: usize) -> f64 {
    if b <= a {
        return 0.0;
    }
    let n = n + n % 2;
    let h = (b - a) / n as f64;
    let mut sum = f(a) + f(b);
    for k in 1..n {
        let w = if k % 2 == 1 { 4.0 } else { 2.0 };
        sum += w * f(a + k as f64 * h);
    }
    sum * h / 3.0
}

/// The root of a monotone function on [a, b] by bisection (f(a), f(b) of opposite sign).
pub fn bisect(f: impl Fn(f64) -> f64, mut a: f64, mut b: f64) -> f64 {
    let fa = f(a);
    for _ in 0..80 {
        let m = 0.5 * (a + b);
        if (f(m) > 0.0) == (fa > 0.0) {
            a = m;
        } else {
            b = m;
        }
    }
    0.5 * (a + b)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hermite_hits_its_ends_and_bumps_peak_at_one() {
        assert!((hermite(1.0, 3.0, -2.0, 5.0, 0.0) - 1.0).abs() < 1e-15);
        assert!((hermite(1.0, 3.0, -2.0, 5.0, 1.0) + 2.0).abs() < 1e-15);
        let b = Bump { a: 2.0, b: 1.0 };
        assert!((b.eval(2.0 / 3.0) - 1.0).abs() < 1e-12);
        assert_eq!(b.eval(1.5), 0.0);
        assert!((simpson(|x| x * x, 0.0, 3.0, 10) - 9.0).abs() < 1e-12);
        assert!((smoothstep_integral(1.0) - 0.5).abs() < 1e-15);
    }

    #[test]
    fn vertical_shape_has_two_humps_and_a_valley() {
        let v = VerticalShape {
            s_peak1: 0.22,
            s_valley: 0.5,
            s_peak2: 0.78,
            valley: 0.75,
            peak2: 0.97,
            rise_slope: 1.5,
            fall_slope: 1.5,
        };
        let max_first = (0..500)
            .map(|k| v.eval(k as f64 / 1000.0))
            .fold(0.0, f64::max);
        assert!((max_first - 1.0).abs() < 1e-9);
        assert!((v.eval(0.5) - 0.75).abs() < 1e-12);
        assert_eq!(v.eval(0.0), 0.0);
        assert!(v.eval(1.0).abs() < 1e-12);
    }
}
