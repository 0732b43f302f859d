//! Continuous domains with guards: direction and arming rules, bracketed event location on
//! the integrator's dense output (Illinois regula falsi, then Newton polishing on an exact
//! re-integration of the last step), simultaneous-event and transversality checks, and
//! zero-order-hold sampling of discontinuous controllers.
//!
//! A domain is anything implementing [`Domain`]; the driver [`run_domain`] integrates it until
//! the first accepted crossing of an armed guard, or a time limit. Reset maps are applied by the
//! caller (they are model knowledge, not machinery).

use super::integrator::{DenseStep, Dopri5, IntegrationError, StepOutcome};

/// Most guards one domain may have (fixed so the driver needs no allocation).
pub const MAX_GUARDS: usize = 8;

/// Which crossing of zero counts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    /// From negative to non-negative.
    Rising,
    /// From positive to non-positive.
    Falling,
    /// Either way.
    Either,
}

/// When a guard starts to be watched.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Arming {
    /// From the start of the domain. A guard that starts exactly at zero still needs a
    /// value strictly on the pre-crossing side at the start of a step to trigger.
    Immediate,
    /// Only after its value has been more than this margin on the pre-crossing side
    /// (for a falling guard: `g > margin`). Guards that are zero at the start of a domain —
    /// a swing toe at liftoff — use this.
    AfterLeaving(f64),
}

/// Direction and arming of one guard.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GuardSpec {
    /// Which crossing counts.
    pub direction: Direction,
    /// When it is watched.
    pub arming: Arming,
}

/// One continuous domain of a hybrid system.
pub trait Domain<const N: usize> {
    /// Vector field `dy = f(t, y)` (with any zero-order-held input fixed).
    fn rhs(&self, t: f64, y: &[f64; N], dy: &mut [f64; N]);
    /// Number of guards (≤ [`MAX_GUARDS`]).
    fn guard_count(&self) -> usize;
    /// Direction and arming of guard `j`.
    fn guard_spec(&self, j: usize) -> GuardSpec;
    /// Value of guard `j`.
    fn guard(&self, j: usize, t: f64, y: &[f64; N]) -> f64;
    /// All guard values at once (override to share work between guards).
    fn guards_all(&self, t: f64, y: &[f64; N], out: &mut [f64; MAX_GUARDS]) {
        for (j, o) in out
            .iter_mut()
            .enumerate()
            .take(self.guard_count().min(MAX_GUARDS))
        {
            *o = self.guard(j, t, y);
        }
    }
    /// Whether a located crossing of guard `j` at `(t, y)` counts; crossings where this is
    /// false are passed over (e.g. a rigid swing leg's toe passing under the ground behind
    /// the hip).
    fn accept(&self, _j: usize, _t: f64, _y: &[f64; N]) -> bool {
        true
    }
    /// Sampling period of a zero-order-hold controller, if any.
    fn zoh_period(&self) -> Option<f64> {
        None
    }
    /// Called at every ZOH sampling instant (and at the start) to latch the held input;
    /// `false` if no input could be computed (the driver then stops with `SampleFailed`).
    fn sample(&mut self, _t: f64, _y: &[f64; N]) -> bool {
        true
    }
}

/// Accuracy of event location.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EventSettings {
    /// Bracket width at which root finding stops [s].
    pub time_tol: f64,
    /// Two accepted crossings closer than this are reported as simultaneous [s].
    pub simultaneous_tol: f64,
    /// |dg/dt| below this at a located event is a grazing (non-transversal) event.
    pub grazing_tol: f64,
}

impl Default for EventSettings {
    fn default() -> Self {
        Self {
            time_tol: 1e-13,
            simultaneous_tol: 1e-10,
            grazing_tol: 1e-6,
        }
    }
}

/// A located event.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Located<const N: usize> {
    /// Event time.
    pub t: f64,
    /// State at the event (from an exact re-integration of the last step).
    pub y: [f64; N],
    /// Which guard.
    pub guard: usize,
    /// Guard value at the event (≈ 0).
    pub value: f64,
    /// dg/dt at the event (transversality: |rate| ≥ grazing_tol).
    pub rate: f64,
}

/// How a domain ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DomainEnd<const N: usize> {
    /// A guard fired.
    Event(Located<N>),
    /// The time limit was reached first.
    TimeLimit {
        /// time
        t: f64,
        /// state
        y: [f64; N],
    },
}

/// Why a domain could not be integrated to an event.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum HybridError {
    /// The integrator failed.
    #[error(transparent)]
    Integration(#[from] IntegrationError),
    /// Two guards fired within `simultaneous_tol`.
    #[error("simultaneous events: guards {first} and {second} at t = {t} s")]
    Simultaneous {
        /// earlier guard
        first: usize,
        /// later guard
        second: usize,
        /// time of the earlier
        t: f64,
    },
    /// The zero-order-hold controller could not compute an input.
    #[error("zero-order-hold sample failed at t = {t} s")]
    SampleFailed {
        /// time
        t: f64,
    },
    /// A guard was crossed tangentially.
    #[error("grazing event: guard {guard} at t = {t} s with dg/dt = {rate}")]
    Grazing {
        /// guard
        guard: usize,
        /// time
        t: f64,
        /// dg/dt
        rate: f64,
    },
}

fn crosses(dir: Direction, pre: f64, post: f64) -> bool {
    match dir {
        Direction::Rising => pre < 0.0 && post >= 0.0,
        Direction::Falling => pre > 0.0 && post <= 0.0,
        Direction::Either => (pre < 0.0 && post >= 0.0) || (pre > 0.0 && post <= 0.0),
    }
}

fn beyond(dir: Direction, g: f64, margin: f64) -> bool {
    match dir {
        Direction::Rising => g < -margin,
        Direction::Falling => g > margin,
        Direction::Either => g.abs() > margin,
    }
}

/// Illinois regula falsi on `[a, b]` with `ga`, `gb` of opposite sign (or `gb == 0`).
/// Returns the iterate with the smallest |g| once the bracket is below `tol`.
pub fn illinois<G: FnMut(f64) -> f64>(
    g: &mut G,
    mut a: f64,
    mut ga: f64,
    mut b: f64,
    mut gb: f64,
    tol: f64,
) -> f64 {
    if gb == 0.0 {
        return b;
    }
    let mut best = if ga.abs() < gb.abs() { a } else { b };
    let mut best_g = ga.abs().min(gb.abs());
    let mut side = 0i32;
    for _ in 0..200 {
        if (b - a).abs() <= tol {
            break;
        }
        let mut c = (a * gb - b * ga) / (gb - ga);
        if !(c > a.min(b) && c < a.max(b)) {
            c = 0.5 * (a + b);
        }
        let gc = g(c);
        if gc.abs() < best_g {
            best = c;
            best_g = gc.abs();
        }
        if gc == 0.0 {
            return c;
        }
        if (gc > 0.0) == (gb > 0.0) {
            b = c;
            gb = gc;
            if side == -1 {
                ga *= 0.5;
            }
            side = -1;
        } else {
            a = c;
            ga = gc;
            if side == 1 {
                gb *= 0.5;
            }
            side = 1;
        }
    }
    best
}

/// Integrate `domain` from `(t0, y0)` until the first accepted crossing of an armed guard or
/// `t_max`. `observer(domain, step, t_stop)` sees every accepted step (the last one up to the
/// event time) with the zero-order-held input that was in force during it.
pub fn run_domain<const N: usize, D, O>(
    domain: &mut D,
    solver: &mut Dopri5,
    ev: &EventSettings,
    t0: f64,
    y0: &[f64; N],
    t_max: f64,
    observer: &mut O,
) -> Result<DomainEnd<N>, HybridError>
where
    D: Domain<N>,
    O: FnMut(&D, &DenseStep<N>, f64),
{
    let m = domain.guard_count().min(MAX_GUARDS);
    let mut specs = [GuardSpec {
        direction: Direction::Either,
        arming: Arming::Immediate,
    }; MAX_GUARDS];
    let mut armed = [false; MAX_GUARDS];
    let mut g_prev = [0.0; MAX_GUARDS];
    domain.guards_all(t0, y0, &mut g_prev);
    for j in 0..m {
        specs[j] = domain.guard_spec(j);
        armed[j] = match specs[j].arming {
            Arming::Immediate => true,
            Arming::AfterLeaving(margin) => beyond(specs[j].direction, g_prev[j], margin),
        };
    }
    let zoh = domain.zoh_period();
    let mut t = t0;
    let mut y = *y0;
    let mut steps = 0usize;
    if !domain.sample(t, &y) {
        return Err(HybridError::SampleFailed { t });
    }
    loop {
        let seg_end = match zoh {
            Some(p) => {
                // sampling instants on the grid t0 + k p
                let k = ((t - t0) / p + 1e-9).floor() + 1.0;
                (t0 + k * p).min(t_max)
            }
            None => t_max,
        };
        let mut k1 = [0.0; N];
        domain.rhs(t, &y, &mut k1);
        solver.evaluations += 1;
        while t < seg_end {
            steps += 1;
            if steps > solver.settings.max_steps {
                return Err(IntegrationError::TooManySteps { t }.into());
            }
            let mut f = |tt: f64, yy: &[f64; N], dy: &mut [f64; N]| domain.rhs(tt, yy, dy);
            let (d, k_end) = match solver.try_step(&mut f, t, &y, &k1, seg_end)? {
                StepOutcome::Accepted(d, k_end) => (d, k_end),
                StepOutcome::Rejected => continue,
            };
            let y1 = d.y1();
            let t1 = if seg_end - d.t1() <= 0.0 {
                seg_end
            } else {
                d.t1()
            };
            let mut g_new = [0.0; MAX_GUARDS];
            let mut first: Option<(f64, usize)> = None;
            let mut second: Option<(f64, usize)> = None;
            domain.guards_all(t1, &y1, &mut g_new);
            for j in 0..m {
                if !armed[j] || !crosses(specs[j].direction, g_prev[j], g_new[j]) {
                    continue;
                }
                let mut gf = |tt: f64| domain.guard(j, tt, &d.eval(tt));
                let tj = illinois(&mut gf, d.t0, g_prev[j], t1, g_new[j], ev.time_tol);
                if !domain.accept(j, tj, &d.eval(tj)) {
                    continue;
                }
                match first {
                    None => first = Some((tj, j)),
                    Some((tf, jf)) if tj < tf => {
                        second = Some((tf, jf));
                        first = Some((tj, j));
                    }
                    Some(_) => {
                        if second.is_none_or(|(ts, _)| tj < ts) {
                            second = Some((tj, j));
                        }
                    }
                }
            }
            if let Some((te, j)) = first {
                if let Some((ts, js)) = second
                    && ts - te <= ev.simultaneous_tol
                {
                    return Err(HybridError::Simultaneous {
                        first: j,
                        second: js,
                        t: te,
                    });
                }
                let located = polish(domain, solver, &d, j, te);
                if located.rate.abs() < ev.grazing_tol {
                    return Err(HybridError::Grazing {
                        guard: j,
                        t: located.t,
                        rate: located.rate,
                    });
                }
                observer(domain, &d, located.t);
                return Ok(DomainEnd::Event(located));
            }
            observer(domain, &d, t1);
            for j in 0..m {
                if !armed[j]
                    && let Arming::AfterLeaving(margin) = specs[j].arming
                {
                    armed[j] = beyond(specs[j].direction, g_new[j], margin);
                }
            }
            g_prev = g_new;
            t = t1;
            y = y1;
            k1 = k_end;
        }
        if t >= t_max {
            return Ok(DomainEnd::TimeLimit { t, y });
        }
        if !domain.sample(t, &y) {
            return Err(HybridError::SampleFailed { t });
        }
    }
}

/// Re-integrate the last step exactly to the event time (one Dormand–Prince step from its
/// start, as accurate as an accepted step end) and polish the time by Newton on that exact
/// solution; dg/dt comes from the vector field via a central difference along the flow.
fn polish<const N: usize, D: Domain<N>>(
    domain: &D,
    solver: &mut Dopri5,
    d: &DenseStep<N>,
    j: usize,
    te: f64,
) -> Located<N> {
    let mut f = |tt: f64, yy: &[f64; N], dy: &mut [f64; N]| domain.rhs(tt, yy, dy);
    let mut exact = |solver: &mut Dopri5, tt: f64| -> [f64; N] {
        if tt <= d.t0 {
            return d.y0;
        }
        solver.raw_step(&mut f, d.t0, &d.y0, &d.f0, tt - d.t0).0
    };
    let rate_at = |tt: f64, yy: &[f64; N]| -> f64 {
        let mut dy = [0.0; N];
        domain.rhs(tt, yy, &mut dy);
        let g0 = domain.guard(j, tt, yy);
        let scale = yy.iter().fold(0.0f64, |a, v| a.max(v.abs())).max(1.0);
        let nrm = dy.iter().fold(0.0f64, |a, v| a.max(v.abs())).max(1e-300);
        let dt = 1e-7 * scale / nrm;
        let mut yp = *yy;
        let mut ym = *yy;
        for i in 0..N {
            yp[i] += dt * dy[i];
            ym[i] -= dt * dy[i];
        }
        let gp = domain.guard(j, tt + dt, &yp);
        let gm = domain.guard(j, tt - dt, &ym);
        let r = (gp - gm) / (2.0 * dt);
        if r.is_finite() { r } else { (gp - g0) / dt }
    };
    let mut t = te;
    let mut y = exact(solver, t);
    let mut g = domain.guard(j, t, &y);
    let mut rate = rate_at(t, &y);
    for _ in 0..4 {
        if g == 0.0 || rate == 0.0 || !rate.is_finite() {
            break;
        }
        let tn = (t - g / rate).clamp(d.t0, d.t0 + d.h);
        let yn = exact(solver, tn);
        let gn = domain.guard(j, tn, &yn);
        if gn.is_nan() || gn.abs() >= g.abs() {
            break;
        }
        t = tn;
        y = yn;
        g = gn;
        rate = rate_at(t, &y);
    }
    Located {
        t,
        y,
        guard: j,
        value: g,
        rate,
    }
}

#[cfg(test)]
mod tests {
    use super::super::integrator::Settings;
    use super::*;

    /// Falling ball from height h0 with a floor guard (falling) and an apex guard (vy = 0).
    struct Ball {
        arming: Arming,
    }
    impl Domain<2> for Ball {
        fn rhs(&self, _t: f64, y: &[f64; 2], dy: &mut [f64; 2]) {
            dy[0] = y[1];
            dy[1] = -9.81;
        }
        fn guard_count(&self) -> usize {
            1
        }
        fn guard_spec(&self, _j: usize) -> GuardSpec {
            GuardSpec {
                direction: Direction::Falling,
                arming: self.arming,
            }
        }
        fn guard(&self, _j: usize, _t: f64, y: &[f64; 2]) -> f64 {
            y[0]
        }
    }

    #[test]
    fn falling_ball_impact_time_is_exact() {
        // exact t* = sqrt(2 h / g); the built-in locator of differential-equations got 0.1115
        // instead of 0.1428 for h = 0.1 (crates.md §3.6)
        for h0 in [0.1, 1.0, 5.0] {
            let mut ball = Ball {
                arming: Arming::Immediate,
            };
            let mut s = Dopri5::new(Settings::with_tol(1e-12));
            let end = run_domain(
                &mut ball,
                &mut s,
                &EventSettings::default(),
                0.0,
                &[h0, 0.0],
                10.0,
                &mut |_, _, _| {},
            )
            .unwrap();
            let DomainEnd::Event(e) = end else {
                panic!("no event")
            };
            let exact = (2.0 * h0 / 9.81f64).sqrt();
            assert!((e.t - exact).abs() < 1e-12, "h0 {h0}: {} vs {exact}", e.t);
            assert!(e.value.abs() < 1e-10);
            assert!((e.rate + 9.81 * exact).abs() < 1e-6, "rate {}", e.rate);
        }
    }

    #[test]
    fn guard_at_zero_at_start_does_not_trigger() {
        // thrown up from the floor: g(0) = 0, the ball rises and falls back at 2 v/g
        for arming in [Arming::Immediate, Arming::AfterLeaving(1e-6)] {
            let mut ball = Ball { arming };
            let mut s = Dopri5::new(Settings::with_tol(1e-12));
            let end = run_domain(
                &mut ball,
                &mut s,
                &EventSettings::default(),
                0.0,
                &[0.0, 2.0],
                10.0,
                &mut |_, _, _| {},
            )
            .unwrap();
            let DomainEnd::Event(e) = end else {
                panic!("no event")
            };
            assert!((e.t - 4.0 / 9.81).abs() < 1e-12, "{arming:?}: {}", e.t);
        }
        // starting slightly below and moving down: Immediate would not trigger (pre side is
        // negative), AfterLeaving never arms: both run to the time limit
        let mut ball = Ball {
            arming: Arming::AfterLeaving(1e-6),
        };
        let mut s = Dopri5::new(Settings::with_tol(1e-10));
        let end = run_domain(
            &mut ball,
            &mut s,
            &EventSettings::default(),
            0.0,
            &[-1e-12, -1.0],
            0.5,
            &mut |_, _, _| {},
        )
        .unwrap();
        assert!(matches!(end, DomainEnd::TimeLimit { .. }));
    }

    /// Two guards on a harmonic oscillator x = cos t: x = 0 falling (t = π/2) and
    /// x − c falling with c chosen to coincide or not.
    struct Two {
        c: f64,
    }
    impl Domain<2> for Two {
        fn rhs(&self, _t: f64, y: &[f64; 2], dy: &mut [f64; 2]) {
            dy[0] = y[1];
            dy[1] = -y[0];
        }
        fn guard_count(&self) -> usize {
            2
        }
        fn guard_spec(&self, _j: usize) -> GuardSpec {
            GuardSpec {
                direction: Direction::Falling,
                arming: Arming::Immediate,
            }
        }
        fn guard(&self, j: usize, _t: f64, y: &[f64; 2]) -> f64 {
            if j == 0 { y[0] } else { y[0] - self.c }
        }
    }

    #[test]
    fn simultaneous_events_are_reported() {
        let mut s = Dopri5::new(Settings::with_tol(1e-12));
        let r = run_domain(
            &mut Two { c: 0.0 },
            &mut s,
            &EventSettings::default(),
            0.0,
            &[1.0, 0.0],
            3.0,
            &mut |_, _, _| {},
        );
        assert!(matches!(r, Err(HybridError::Simultaneous { .. })), "{r:?}");
        // distinct: x = 0.5 at t = π/3 comes first
        let mut s = Dopri5::new(Settings::with_tol(1e-12));
        let r = run_domain(
            &mut Two { c: 0.5 },
            &mut s,
            &EventSettings::default(),
            0.0,
            &[1.0, 0.0],
            3.0,
            &mut |_, _, _| {},
        )
        .unwrap();
        let DomainEnd::Event(e) = r else { panic!() };
        assert_eq!(e.guard, 1);
        assert!((e.t - std::f64::consts::FRAC_PI_3).abs() < 1e-12);
    }

    /// Grazing: x(t) = −(t − 1)³ changes sign at t = 1 with dx/dt = 0 there.
    struct Graze;
    impl Domain<1> for Graze {
        fn rhs(&self, t: f64, _y: &[f64; 1], dy: &mut [f64; 1]) {
            dy[0] = -3.0 * (t - 1.0) * (t - 1.0);
        }
        fn guard_count(&self) -> usize {
            1
        }
        fn guard_spec(&self, _j: usize) -> GuardSpec {
            GuardSpec {
                direction: Direction::Falling,
                arming: Arming::Immediate,
            }
        }
        fn guard(&self, _j: usize, _t: f64, y: &[f64; 1]) -> f64 {
            y[0]
        }
    }

    #[test]
    fn tangential_crossing_is_a_grazing_failure() {
        let mut s = Dopri5::new(Settings::with_tol(1e-12));
        let r = run_domain(
            &mut Graze,
            &mut s,
            &EventSettings::default(),
            0.0,
            &[1.0],
            3.0,
            &mut |_, _, _| {},
        );
        match r {
            Err(HybridError::Grazing { t, rate, .. }) => {
                assert!(rate.abs() < 1e-6, "{rate}");
                assert!((t - 1.0).abs() < 1e-3, "{t}");
            }
            other => panic!("{other:?}"),
        }
    }

    /// ZOH: ẋ = u with u latched as −x at each sample: exact discrete solution
    /// x_{k+1} = x_k (1 − p).
    struct Held {
        u: f64,
        p: f64,
    }
    impl Domain<1> for Held {
        fn rhs(&self, _t: f64, _y: &[f64; 1], dy: &mut [f64; 1]) {
            dy[0] = self.u;
        }
        fn guard_count(&self) -> usize {
            0
        }
        fn guard_spec(&self, _j: usize) -> GuardSpec {
            unreachable!()
        }
        fn guard(&self, _j: usize, _t: f64, _y: &[f64; 1]) -> f64 {
            0.0
        }
        fn zoh_period(&self) -> Option<f64> {
            Some(self.p)
        }
        fn sample(&mut self, _t: f64, y: &[f64; 1]) -> bool {
            self.u = -y[0];
            true
        }
    }

    #[test]
    fn zero_order_hold_gives_the_exact_sampled_solution() {
        let p = 1e-3;
        let mut d = Held { u: 0.0, p };
        let mut s = Dopri5::new(Settings::with_tol(1e-12));
        let end = run_domain(
            &mut d,
            &mut s,
            &EventSettings::default(),
            0.0,
            &[1.0],
            0.1,
            &mut |_, _, _| {},
        )
        .unwrap();
        let DomainEnd::TimeLimit { y, .. } = end else {
            panic!()
        };
        let exact = (1.0 - p).powi(100);
        assert!((y[0] - exact).abs() < 1e-12, "{} vs {exact}", y[0]);
    }
}
