//! The point-mass D-SLIP walker (Geyer, Seyfarth & Blickhan 2006): a point mass on two massless
//! springs with a fixed touchdown angle, built on the generic hybrid machinery. It is the test
//! model that checks the machinery against the golden values of research/sim-anchors.md §2:
//! single stance → touchdown → double stance → liftoff → single stance, the vertical-leg
//! (VLO) Poincaré section, fixed points and their eigenvalues.

use crate::hybrid::{
    Arming, Direction, Domain, DomainEnd, Dopri5, EventSettings, GuardSpec, HybridError, Settings,
    run_domain,
};

/// Parameters (SI units; the angle is measured from the ground).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DslipParams {
    /// Point mass [kg].
    pub mass: f64,
    /// Leg stiffness [N/m].
    pub stiffness: f64,
    /// Natural leg length [m].
    pub rest_length: f64,
    /// Gravity [m/s²].
    pub gravity: f64,
    /// Touchdown angle from the ground [rad].
    pub touchdown_angle: f64,
}

impl DslipParams {
    /// m = 80 kg, l0 = 1 m, g = 9.81 m/s² (sim-anchors.md §2) with the given k [N/m] and α0 [deg].
    pub fn anchors(stiffness: f64, touchdown_angle_deg: f64) -> Self {
        Self {
            mass: 80.0,
            stiffness,
            rest_length: 1.0,
            gravity: 9.81,
            touchdown_angle: touchdown_angle_deg.to_radians(),
        }
    }

    /// Total energy of state `(x, y, vx, vy)` with the given feet in contact.
    pub fn energy(&self, y: &[f64; 4], feet: &[f64]) -> f64 {
        let mut e = 0.5 * self.mass * (y[2] * y[2] + y[3] * y[3]) + self.mass * self.gravity * y[1];
        for &f in feet {
            let r = (y[0] - f).hypot(y[1]);
            let c = self.rest_length - r;
            if c > 0.0 {
                e += 0.5 * self.stiffness * c * c;
            }
        }
        e
    }

    /// Horizontal speed at VLO (leg vertical, length y) for energy `e`, height `y`, vertical
    /// speed `vy`; `None` if the energy is too low.
    pub fn vx_at_vlo(&self, e: f64, y: f64, vy: f64) -> Option<f64> {
        let c = self.rest_length - y;
        let spring = if c > 0.0 {
            0.5 * self.stiffness * c * c
        } else {
            0.0
        };
        let ke = e - self.mass * self.gravity * y - spring;
        let v2 = 2.0 * ke / self.mass - vy * vy;
        (v2 > 0.0).then(|| v2.sqrt())
    }

    /// Force of a spring leg on the mass at `(x, y)` with foot at `foot` (zero when unloaded).
    fn leg_force(&self, x: f64, y: f64, foot: f64) -> (f64, f64) {
        let dx = x - foot;
        let r = dx.hypot(y);
        let c = self.rest_length - r;
        let f = self.stiffness * c / r;
        (f * dx, f * y)
    }
}

/// Why a D-SLIP step failed.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum DslipFailure {
    /// The stance leg reached its rest length in single support (flight).
    #[error("flight: stance leg at rest length in single support at t = {t} s")]
    Flight {
        /// time
        t: f64,
    },
    /// The leading leg unloaded before the trailing one in double support.
    #[error("leading leg unloaded in double support at t = {t} s")]
    LeadingLegUnloaded {
        /// time
        t: f64,
    },
    /// The phase did not end within the time limit.
    #[error("phase timeout at t = {t} s")]
    Timeout {
        /// time
        t: f64,
    },
    /// Energy too low for the requested section state.
    #[error("no real horizontal speed at this energy")]
    EnergyTooLow,
    /// Integration or event failure.
    #[error(transparent)]
    Hybrid(#[from] HybridError),
}

struct Single<'a> {
    p: &'a DslipParams,
    foot: f64,
    to_vlo: bool,
}

impl Domain<4> for Single<'_> {
    fn rhs(&self, _t: f64, y: &[f64; 4], dy: &mut [f64; 4]) {
        let (fx, fy) = self.p.leg_force(y[0], y[1], self.foot);
        dy[0] = y[2];
        dy[1] = y[3];
        dy[2] = fx / self.p.mass;
        dy[3] = fy / self.p.mass - self.p.gravity;
    }
    fn guard_count(&self) -> usize {
        2
    }
    fn guard_spec(&self, _j: usize) -> GuardSpec {
        // both guards rise or fall away from zero at the start of the phase: immediate arming
        // needs a strict pre-crossing sign, so a guard at zero at t = 0 cannot fire
        GuardSpec {
            direction: Direction::Rising,
            arming: Arming::Immediate,
        }
    }
    fn guard(&self, j: usize, _t: f64, y: &[f64; 4]) -> f64 {
        match j {
            // 0: end of this phase — VLO (x = foot, rising) or touchdown of the swing leg
            // (hip height down to l0 sin α0, written rising as l0 sin α0 − y)
            0 if self.to_vlo => y[0] - self.foot,
            0 => self.p.rest_length * self.p.touchdown_angle.sin() - y[1],
            // 1: flight
            _ => (y[0] - self.foot).hypot(y[1]) - self.p.rest_length,
        }
    }
}

struct Double<'a> {
    p: &'a DslipParams,
    rear: f64,
    front: f64,
}

impl Domain<4> for Double<'_> {
    fn rhs(&self, _t: f64, y: &[f64; 4], dy: &mut [f64; 4]) {
        let (ax, ay) = self.p.leg_force(y[0], y[1], self.rear);
        let (bx, by) = self.p.leg_force(y[0], y[1], self.front);
        dy[0] = y[2];
        dy[1] = y[3];
        dy[2] = (ax + bx) / self.p.mass;
        dy[3] = (ay + by) / self.p.mass - self.p.gravity;
    }
    fn guard_count(&self) -> usize {
        2
    }
    fn guard_spec(&self, _j: usize) -> GuardSpec {
        GuardSpec {
            direction: Direction::Rising,
            arming: Arming::Immediate,
        }
    }
    fn guard(&self, j: usize, _t: f64, y: &[f64; 4]) -> f64 {
        let foot = if j == 0 { self.rear } else { self.front };
        (y[0] - foot).hypot(y[1]) - self.p.rest_length
    }
}

/// One VLO-to-VLO step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DslipStep {
    /// Section state (y, vx, vy) at the next VLO (foot moved to x = 0).
    pub section: [f64; 3],
    /// Distance between the feet [m].
    pub step_length: f64,
    /// VLO to VLO [s].
    pub step_time: f64,
    /// Double-support duration [s].
    pub ds_time: f64,
    /// Largest vertical force of one leg during its stance [body weights].
    pub peak_vertical_grf_bw: f64,
    /// Largest |E − E0| met at the phase ends [J].
    pub energy_drift: f64,
    /// State at liftoff of the rear leg, (x − front foot, y, vx, vy): the biped's S_AL
    /// coordinates.
    pub liftoff: [f64; 4],
    /// State at touchdown of the front leg, (x − rear foot, y, vx, vy).
    pub touchdown: [f64; 4],
}

/// The walker with its integrator settings.
#[derive(Debug, Clone, Copy)]
pub struct Dslip {
    /// Model parameters.
    pub params: DslipParams,
    /// Integrator tolerances.
    pub settings: Settings,
    /// Event location accuracy.
    pub events: EventSettings,
}

impl Dslip {
    /// Walker with `rtol = atol = 1e-12`.
    pub fn new(params: DslipParams) -> Self {
        Self {
            params,
            settings: Settings::with_tol(1e-12),
            events: EventSettings::default(),
        }
    }

    /// One step from VLO state `(y, vx, vy)` (foot at x = 0) to the next VLO.
    pub fn step(&self, s: &[f64; 3]) -> Result<DslipStep, DslipFailure> {
        let p = &self.params;
        let mut solver = Dopri5::new(self.settings);
        let y0 = [0.0, s[0], s[1], s[2]];
        let e0 = p.energy(&y0, &[0.0]);
        let bw = p.mass * p.gravity;
        let mut peak = 0.0f64;
        let mut drift = 0.0f64;
        let t_lim = 3.0;
        // single support on the old foot until touchdown
        let mut ss = Single {
            p,
            foot: 0.0,
            to_vlo: false,
        };
        let mut obs = |feet: &[f64], d: &crate::hybrid::DenseStep<4>, t_stop: f64| {
            for i in 0..=16 {
                let t = d.t0 + (t_stop - d.t0) * i as f64 / 16.0;
                let y = d.eval(t);
                for &f in feet {
                    peak = peak.max(p.leg_force(y[0], y[1], f).1 / bw);
                }
            }
        };
        let td = match run_domain(
            &mut ss,
            &mut solver,
            &self.events,
            0.0,
            &y0,
            t_lim,
            &mut |_, d, t| obs(&[0.0], d, t),
        )? {
            DomainEnd::Event(e) if e.guard == 0 => e,
            DomainEnd::Event(e) => return Err(DslipFailure::Flight { t: e.t }),
            DomainEnd::TimeLimit { t, .. } => return Err(DslipFailure::Timeout { t }),
        };
        drift = drift.max((p.energy(&td.y, &[0.0]) - e0).abs());
        let front = td.y[0] + p.rest_length * p.touchdown_angle.cos();
        let mut ds = Double {
            p,
            rear: 0.0,
            front,
        };
        let lo = match run_domain(
            &mut ds,
            &mut solver,
            &self.events,
            td.t,
            &td.y,
            td.t + t_lim,
            &mut |_, d, t| obs(&[0.0, front], d, t),
        )? {
            DomainEnd::Event(e) if e.guard == 0 => e,
            DomainEnd::Event(e) => return Err(DslipFailure::LeadingLegUnloaded { t: e.t }),
            DomainEnd::TimeLimit { t, .. } => return Err(DslipFailure::Timeout { t }),
        };
        drift = drift.max((p.energy(&lo.y, &[0.0, front]) - e0).abs());
        let mut ss2 = Single {
            p,
            foot: front,
            to_vlo: true,
        };
        let vlo = match run_domain(
            &mut ss2,
            &mut solver,
            &self.events,
            lo.t,
            &lo.y,
            lo.t + t_lim,
            &mut |_, d, t| obs(&[front], d, t),
        )? {
            DomainEnd::Event(e) if e.guard == 0 => e,
            DomainEnd::Event(e) => return Err(DslipFailure::Flight { t: e.t }),
            DomainEnd::TimeLimit { t, .. } => return Err(DslipFailure::Timeout { t }),
        };
        drift = drift.max((p.energy(&vlo.y, &[front]) - e0).abs());
        Ok(DslipStep {
            section: [vlo.y[1], vlo.y[2], vlo.y[3]],
            step_length: front,
            step_time: vlo.t,
            ds_time: lo.t - td.t,
            peak_vertical_grf_bw: peak,
            energy_drift: drift,
            liftoff: [lo.y[0] - front, lo.y[1], lo.y[2], lo.y[3]],
            touchdown: td.y,
        })
    }

    /// Return map on the energy-fixed 2-D section (y, vy) at energy `e`.
    pub fn map_fixed_energy(&self, e: f64, x: &[f64]) -> Result<Vec<f64>, DslipFailure> {
        let vx = self
            .params
            .vx_at_vlo(e, x[0], x[1])
            .ok_or(DslipFailure::EnergyTooLow)?;
        let s = self.step(&[x[0], vx, x[1]])?;
        Ok(vec![s.section[0], s.section[2]])
    }

    /// Return map on the full 3-D section (y, vx, vy).
    pub fn map_full(&self, x: &[f64]) -> Result<Vec<f64>, DslipFailure> {
        let s = self.step(&[x[0], x[1], x[2]])?;
        Ok(s.section.to_vec())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::poincare::{NewtonOptions, fixed_point, jacobian, spectrum};

    fn solve(
        k: f64,
        alpha: f64,
        e: f64,
        y0: f64,
    ) -> (Dslip, crate::poincare::FixedPoint, DslipStep) {
        let w = Dslip::new(DslipParams::anchors(k, alpha));
        let mut map = |x: &[f64]| w.map_fixed_energy(e, x);
        let fp = fixed_point(&mut map, &[y0, 0.0], &NewtonOptions::default()).unwrap();
        let vx = w.params.vx_at_vlo(e, fp.x[0], fp.x[1]).unwrap();
        let st = w.step(&[fp.x[0], vx, fp.x[1]]).unwrap();
        (w, fp, st)
    }

    fn close(a: f64, b: f64, tol: f64, what: &str) {
        assert!((a - b).abs() <= tol, "{what}: {a} vs golden {b}");
    }

    #[test]
    fn golden_k20_alpha69_e840() {
        // sim-anchors.md §2 row k = 20 kN/m, α0 = 69°, E = 840 J; tolerances are half a unit of
        // the last golden digit
        let (w, fp, st) = solve(20_000.0, 69.0, 840.0, 0.99);
        close(fp.x[0], 0.990359, 5e-7, "y*");
        close(fp.x[1], 0.0, 1e-10, "vy* (symmetric gait)");
        let vx = w.params.vx_at_vlo(840.0, fp.x[0], fp.x[1]).unwrap();
        close(vx, 1.2433, 5e-5, "vx*");
        close(st.step_length, 0.5456, 5e-5, "step length");
        close(st.step_time, 0.4165, 5e-5, "step time");
        close(st.ds_time, 0.1221, 5e-5, "DS time");
        close(st.step_length / st.step_time, 1.3099, 5e-5, "mean speed");
        close(fp.spectral_radius, 0.95461, 5e-6, "spectral radius");
        close(st.peak_vertical_grf_bw, 1.282, 5e-4, "GRF peak");
        // midstance valley: leg vertical with length y*
        let valley = w.params.stiffness * (1.0 - fp.x[0]) / (w.params.mass * 9.81);
        close(valley, 0.246, 5e-4, "GRF valley");
        // energy is conserved to well below 1e-8 relative at tol 1e-12
        assert!(st.energy_drift / 840.0 < 1e-8, "drift {}", st.energy_drift);
    }

    #[test]
    fn touchdown_and_liftoff_states_mirror_each_other() {
        // a symmetric gait of a conservative walker is time-reversible about midstance: liftoff
        // is touchdown with x and vy negated; touchdown happens at y = l0 sin α0 and liftoff
        // with the rear leg back at l0 (step length behind the front foot)
        let (w, _, st) = solve(20_000.0, 69.0, 840.0, 0.99);
        let (td, lo) = (st.touchdown, st.liftoff);
        close(
            td[1],
            w.params.rest_length * w.params.touchdown_angle.sin(),
            1e-12,
            "y at TD",
        );
        close(
            (lo[0] + st.step_length).hypot(lo[1]),
            w.params.rest_length,
            1e-12,
            "rear leg at LO",
        );
        close(lo[0], -td[0], 1e-9, "x at LO");
        close(lo[1], td[1], 1e-9, "y at LO");
        close(lo[2], td[2], 1e-9, "vx at LO");
        close(lo[3], -td[3], 1e-9, "vy at LO");
    }

    #[test]
    fn golden_geyer_k14_alpha69_e816() {
        let (w, fp, st) = solve(14_000.0, 69.0, 816.0, 0.971);
        close(fp.x[0], 0.970835, 5e-7, "y*");
        let vx = w.params.vx_at_vlo(816.0, fp.x[0], fp.x[1]).unwrap();
        close(vx, 1.0970, 5e-5, "vx*");
        close(st.step_length, 0.5142, 5e-5, "step length");
        close(st.step_time, 0.4445, 5e-5, "step time");
        close(st.ds_time, 0.1666, 5e-5, "DS time");
        close(st.step_length / st.step_time, 1.1568, 5e-5, "mean speed");
        close(fp.spectral_radius, 0.97800, 5e-6, "spectral radius");
    }

    #[test]
    fn golden_unstable_k20_alpha69_e820() {
        let (_, fp, st) = solve(20_000.0, 69.0, 820.0, 0.99);
        close(fp.x[0], 0.978235, 5e-7, "y*");
        close(st.step_length, 0.5607, 5e-5, "step length");
        close(fp.spectral_radius, 1.1598, 5e-5, "spectral radius");
    }

    #[test]
    fn passive_full_map_has_eigenvalue_one() {
        // the family of fixed points is parametrised by E, so the 3-D map has λ = 1
        let (w, fp, _) = solve(20_000.0, 69.0, 840.0, 0.99);
        let vx = w.params.vx_at_vlo(840.0, fp.x[0], fp.x[1]).unwrap();
        let x3 = [fp.x[0], vx, fp.x[1]];
        let mut map = |x: &[f64]| w.map_full(x);
        let jac = jacobian(&mut map, &x3, &NewtonOptions::default()).unwrap();
        let (ev, _) = spectrum(&jac);
        let nearest = ev
            .iter()
            .map(|(re, im)| (re - 1.0).hypot(*im))
            .fold(f64::INFINITY, f64::min);
        assert!(
            nearest <= 1e-6,
            "closest eigenvalue to 1 is {nearest} away: {ev:?}"
        );
    }

    #[test]
    fn rk4_order_on_single_stance() {
        // smooth phase: 0.15 s of single stance from the golden VLO state; reference DOPRI5 at
        // tol 1e-13. Global RK4 error must fall 16 ± 1 per halving.
        let p = DslipParams::anchors(20_000.0, 69.0);
        let ss = Single {
            p: &p,
            foot: 0.0,
            to_vlo: false,
        };
        let mut f = |t: f64, y: &[f64; 4], dy: &mut [f64; 4]| ss.rhs(t, y, dy);
        let y0 = [0.0, 0.990359, 1.2433, 0.0];
        let mut s = Dopri5::new(Settings::with_tol(1e-14));
        let exact = s.integrate(&mut f, 0.0, &y0, 0.15, &mut |_| {}).unwrap();
        type Rhs<'a> = dyn FnMut(f64, &[f64; 4], &mut [f64; 4]) + 'a;
        let err = |n: usize, f: &mut Rhs| {
            let mut g = |t: f64, y: &[f64; 4], dy: &mut [f64; 4]| f(t, y, dy);
            let y = crate::hybrid::rk4_integrate(&mut g, 0.0, &y0, 0.15, n);
            (0..4).map(|i| (y[i] - exact[i]).abs()).fold(0.0, f64::max)
        };
        let (e1, e2, e3) = (err(30, &mut f), err(60, &mut f), err(120, &mut f));
        assert!((e1 / e2 - 16.0).abs() <= 1.0, "ratio {}", e1 / e2);
        assert!((e2 / e3 - 16.0).abs() <= 1.0, "ratio {}", e2 / e3);
    }

    #[test]
    fn guards_have_the_right_sign_on_each_side_and_do_not_fire_at_start() {
        let p = DslipParams::anchors(20_000.0, 69.0);
        let td = p.rest_length * p.touchdown_angle.sin();
        let ss = Single {
            p: &p,
            foot: 0.0,
            to_vlo: false,
        };
        // touchdown guard: negative above the touchdown height, positive below
        assert!(ss.guard(0, 0.0, &[0.1, td + 1e-3, 1.0, -0.1]) < 0.0);
        assert!(ss.guard(0, 0.0, &[0.1, td - 1e-3, 1.0, -0.1]) > 0.0);
        // flight guard: negative while compressed, positive beyond l0
        assert!(ss.guard(1, 0.0, &[0.0, 0.99, 1.0, 0.0]) < 0.0);
        assert!(ss.guard(1, 0.0, &[0.0, 1.01, 1.0, 0.0]) > 0.0);
        // VLO guard: zero at the start of the map, negative before, positive after
        let vlo = Single {
            p: &p,
            foot: 0.5,
            to_vlo: true,
        };
        assert!(vlo.guard(0, 0.0, &[0.4, 0.98, 1.0, 0.0]) < 0.0);
        assert!(vlo.guard(0, 0.0, &[0.6, 0.98, 1.0, 0.0]) > 0.0);
        // double support: the new leg starts exactly at l0 (guard 1 = 0) and must not fire;
        // a step from touchdown ends at rear liftoff, not at t = 0
        let w = Dslip::new(p);
        let st = w.step(&[0.990359, 1.2433, 0.0]).unwrap();
        assert!(st.ds_time > 0.1, "DS ended at once: {}", st.ds_time);
    }
}
