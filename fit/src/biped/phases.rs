//! The biped's continuous domains AS, DS (DS1 and DS2) and US as hybrid-system domains: the
//! closed-loop vector field on the state (q, q̇, work, effort) and every guard with its
//! direction and arming rule — the terminal events (AI, UL, UI, AL) and the failure guards
//! (fall, flight, unloading, friction, singular decoupling).

use super::dynamics::{Dynamics, Mode, NQ, Terms, Toes};
use crate::control::{ActiveSwing, ControlError, Controller};
use crate::hybrid::{Arming, Direction, Domain, GuardSpec, events::MAX_GUARDS};

/// State length: q (4), q̇ (4), ∫ q̇ᵀBu dt, ∫ |u|² dt.
pub const NX: usize = 10;

/// What a guard means.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GuardKind {
    /// Swing foot reaches the ground (AI in AS, UI in US).
    Touchdown,
    /// Trailing leg reaches l0 in double stance (UL in DS1, AL in DS2).
    Liftoff,
    /// Hip below the fall height.
    Fall,
    /// Stance leg (single support) or leading leg (double support) reaches l0.
    Flight {
        /// which leg
        unassisted: bool,
    },
    /// Normal ground force of a stance leg through zero (armed once positive).
    NegativeGrf {
        /// which leg
        unassisted: bool,
    },
    /// Tangential force leaves the friction cone (armed once inside).
    Friction {
        /// which leg
        unassisted: bool,
    },
    /// |det L_gL_f h| down to the singularity threshold.
    Decoupling,
}

const AS_GUARDS: [GuardKind; 6] = [
    GuardKind::Touchdown,
    GuardKind::Fall,
    GuardKind::Flight { unassisted: true },
    GuardKind::NegativeGrf { unassisted: true },
    GuardKind::Friction { unassisted: true },
    GuardKind::Decoupling,
];
const US_GUARDS: [GuardKind; 6] = [
    GuardKind::Touchdown,
    GuardKind::Fall,
    GuardKind::Flight { unassisted: false },
    GuardKind::NegativeGrf { unassisted: false },
    GuardKind::Friction { unassisted: false },
    GuardKind::Decoupling,
];
const DS1_GUARDS: [GuardKind; 7] = [
    GuardKind::Liftoff,
    GuardKind::Flight { unassisted: false },
    GuardKind::Fall,
    GuardKind::NegativeGrf { unassisted: true },
    GuardKind::NegativeGrf { unassisted: false },
    GuardKind::Friction { unassisted: true },
    GuardKind::Friction { unassisted: false },
];
const DS2_GUARDS: [GuardKind; 7] = [
    GuardKind::Liftoff,
    GuardKind::Flight { unassisted: true },
    GuardKind::Fall,
    GuardKind::NegativeGrf { unassisted: true },
    GuardKind::NegativeGrf { unassisted: false },
    GuardKind::Friction { unassisted: true },
    GuardKind::Friction { unassisted: false },
];

/// Threshold of the decoupling guard.
pub const DECOUPLING_GUARD: f64 = 1e-6;

/// One continuous domain of the biped with its controller and per-swing pattern. Borrows the
/// immutable model and controller; the rest is this run's workspace.
pub struct BipedDomain<'a> {
    /// Model.
    pub dy: &'a Dynamics,
    /// Domain.
    pub mode: Mode,
    /// Stance toes.
    pub toes: Toes,
    /// Controller.
    pub ctrl: &'a Controller,
    /// Pattern of the current swing (coordination controller).
    pub swing: Option<ActiveSwing>,
    /// In double stance: whether the unassisted leg is the trailing one (DS1).
    pub trailing_unassisted: bool,
    /// Zero-order-held torques.
    pub held: [f64; 3],
    /// Error of the last zero-order-hold sample (the held torque is then zero).
    pub held_error: Option<ControlError>,
    /// Set-point controller: index of this swing's last set point along the nominal path
    /// (advanced only at the hold samples, which are accepted states).
    pub set_point: usize,
    /// Last closed-loop evaluation (state, result): the step end is evaluated by the FSAL
    /// derivative, the guards and the observer; this cache makes it one evaluation.
    pub cache: std::cell::Cell<Option<([f64; NX], Eval)>>,
    /// Physical contact checks. If false (the prototype's rules, research/biped-spike.md):
    /// the assisted foot may dip below the ground in mid-swing (AI needs the foot ahead of the
    /// hip and s > 0.5) and the normal-force and friction guards never fire.
    pub contact_checks: bool,
    /// Without contact checks: the least phase s of the assisted swing at which its foot
    /// falling through the ground is AI (`RunOptions::late_touchdown_phase`).
    pub late_touchdown_phase: f64,
}

/// Evaluated closed loop at one state.
#[derive(Debug, Clone, Copy)]
pub struct Eval {
    /// Terms of the dynamics.
    pub terms: Terms,
    /// Torques.
    pub u: [f64; 3],
    /// det(L_gL_f h) (1 without outputs).
    pub det: f64,
    /// Accelerations (NaN if D is singular).
    pub qdd: [f64; NQ],
    /// Controller failure, if any (torques are then zero).
    pub control_error: Option<ControlError>,
}

/// Split the state into (q, q̇).
pub fn split(y: &[f64; NX]) -> ([f64; NQ], [f64; NQ]) {
    let mut q = [0.0; NQ];
    let mut qd = [0.0; NQ];
    q.copy_from_slice(&y[..NQ]);
    qd.copy_from_slice(&y[NQ..2 * NQ]);
    (q, qd)
}

impl BipedDomain<'_> {
    fn guards(&self) -> &'static [GuardKind] {
        match self.mode {
            Mode::AssistedSwing => &AS_GUARDS,
            Mode::UnassistedSwing => &US_GUARDS,
            Mode::DoubleStance if self.trailing_unassisted => &DS1_GUARDS,
            Mode::DoubleStance => &DS2_GUARDS,
        }
    }

    /// Meaning of guard `j`.
    pub fn guard_kind(&self, j: usize) -> GuardKind {
        self.guards()[j]
    }

    /// Closed-loop evaluation at state `y`, reusing the last one when the state is the same.
    pub fn eval(&self, y: &[f64; NX]) -> Eval {
        if let Some((yc, ev)) = self.cache.get()
            && yc == *y
        {
            return ev;
        }
        let ev = self.eval_uncached(y);
        self.cache.set(Some((*y, ev)));
        ev
    }

    /// Closed-loop evaluation at state `y` (one factorisation of D).
    pub fn eval_uncached(&self, y: &[f64; NX]) -> Eval {
        let (q, qd) = split(y);
        let terms = self.dy.terms(self.mode, &self.toes, &q, &qd);
        let Some(f) = terms.factor() else {
            return Eval {
                terms,
                u: [0.0; 3],
                det: 0.0,
                qdd: [f64::NAN; NQ],
                control_error: Some(ControlError::SingularInertia),
            };
        };
        let (u, det, control_error) = if self.ctrl.zoh_period().is_some() {
            (self.held, 1.0, None)
        } else {
            // not a zero-order-hold controller, so no set-point index to keep
            let mut unused = 0;
            match self
                .ctrl
                .torque(&terms, &f, &q, &qd, self.swing.as_ref(), &mut unused)
            {
                Ok((u, det)) => (u, det, None),
                Err(e) => {
                    let det = match e {
                        ControlError::SingularDecoupling { det } => det,
                        _ => 0.0,
                    };
                    ([0.0; 3], det, Some(e))
                }
            }
        };
        let qdd = terms.accelerations_with(&f, &qd, &u);
        Eval {
            terms,
            u,
            det,
            qdd,
            control_error,
        }
    }

    /// Guard `j` from an evaluation already made at `y`.
    pub fn guard_from(&self, j: usize, y: &[f64; NX], ev: &Eval) -> f64 {
        let p = &self.dy.params;
        match self.guards()[j] {
            GuardKind::Touchdown
            | GuardKind::Liftoff
            | GuardKind::Flight { .. }
            | GuardKind::Fall => self.guard_geometric(j, y),
            GuardKind::NegativeGrf { .. } | GuardKind::Friction { .. } if !self.contact_checks => {
                1.0
            }
            GuardKind::NegativeGrf { unassisted } => {
                self.grf(ev, y, unassisted).map_or(1.0, |f| f[1])
            }
            GuardKind::Friction { unassisted } => {
                // violated only while the leg carries at least the contact threshold: the
                // ratio |F_x|/F_y is meaningless as a leg unloads towards liftoff
                self.grf(ev, y, unassisted).map_or(1.0, |f| {
                    (p.friction_mu * f[1] - f[0].abs()).max(p.contact_threshold_n - f[1])
                })
            }
            GuardKind::Decoupling => {
                if matches!(self.ctrl, Controller::Passive) {
                    return 1.0;
                }
                if self.ctrl.zoh_period().is_some() {
                    // ZOH: the held torque is used; a failed sample stops the domain itself
                    return 1.0;
                }
                match ev.control_error {
                    None | Some(ControlError::SingularDecoupling { .. }) => {
                        ev.det.abs() - DECOUPLING_GUARD
                    }
                    Some(_) => -1.0,
                }
            }
        }
    }

    fn guard_geometric(&self, j: usize, y: &[f64; NX]) -> f64 {
        let (q, _) = split(y);
        let p = &self.dy.params;
        let stance_len = |toe: f64| (q[0] - toe).hypot(q[1]) - p.rest_length_m;
        match self.guards()[j] {
            GuardKind::Touchdown => match self.mode {
                Mode::AssistedSwing => self.dy.assisted_foot(&q).0[1],
                _ => self.dy.unassisted_foot(&q).0[1],
            },
            GuardKind::Liftoff => stance_len(if self.trailing_unassisted {
                self.toes.unassisted
            } else {
                self.toes.assisted
            }),
            GuardKind::Flight { unassisted } => stance_len(if unassisted {
                self.toes.unassisted
            } else {
                self.toes.assisted
            }),
            GuardKind::Fall => q[1] - p.fall_height_m,
            _ => {
                let ev = self.eval(y);
                self.guard_from(j, y, &ev)
            }
        }
    }

    fn needs_eval(&self, j: usize) -> bool {
        matches!(
            self.guards()[j],
            GuardKind::NegativeGrf { .. } | GuardKind::Friction { .. } | GuardKind::Decoupling
        )
    }

    /// r̈ of the leading leg in double stance (the one that just landed) at `y`.
    pub fn leading_leg_acceleration(&self, y: &[f64; NX]) -> f64 {
        let ev = self.eval(y);
        let (_, qd) = split(y);
        let leg = if self.trailing_unassisted {
            ev.terms.stance_a
        } else {
            ev.terms.stance_u
        };
        leg.map_or(0.0, |l| {
            let v2 = qd[0] * qd[0] + qd[1] * qd[1];
            l.u[0] * ev.qdd[0] + l.u[1] * ev.qdd[1] + (v2 - l.rd * l.rd) / l.r
        })
    }

    /// Ground reaction force of a stance leg at `y` (None if that leg is not in stance).
    pub fn grf(&self, ev: &Eval, y: &[f64; NX], unassisted: bool) -> Option<[f64; 2]> {
        let (_, qd) = split(y);
        self.dy.grf(&ev.terms, unassisted, &qd, &ev.qdd, &ev.u)
    }
}

impl Domain<NX> for BipedDomain<'_> {
    fn rhs(&self, _t: f64, y: &[f64; NX], dy: &mut [f64; NX]) {
        let ev = self.eval(y);
        let (_, qd) = split(y);
        let n = ev.terms.n;
        let mut power = 0.0;
        for (i, ui) in ev.u.iter().enumerate() {
            let bq: f64 = (0..n).map(|k| ev.terms.b[k][i] * qd[k]).sum();
            power += ui * bq;
        }
        dy.fill(0.0);
        dy[..n].copy_from_slice(&qd[..n]);
        dy[NQ..NQ + n].copy_from_slice(&ev.qdd[..n]);
        dy[2 * NQ] = power;
        dy[2 * NQ + 1] = ev.u.iter().map(|v| v * v).sum();
    }

    fn guard_count(&self) -> usize {
        self.guards().len()
    }

    fn guard_spec(&self, j: usize) -> GuardSpec {
        match self.guards()[j] {
            GuardKind::Touchdown | GuardKind::Fall | GuardKind::Decoupling => GuardSpec {
                direction: Direction::Falling,
                arming: Arming::Immediate,
            },
            // the leading leg of double stance starts exactly at l0 with ṙ = 0 (the impact
            // stops the hip along it): watch it once it has compressed; the run checks r̈ ≤ 0
            // at the start so that an immediately unloading leg is still a failure
            GuardKind::Flight { .. } if self.mode == Mode::DoubleStance => GuardSpec {
                direction: Direction::Rising,
                arming: Arming::AfterLeaving(1e-12),
            },
            GuardKind::Liftoff | GuardKind::Flight { .. } => GuardSpec {
                direction: Direction::Rising,
                arming: Arming::Immediate,
            },
            // a leg that has just landed starts unloaded: watch it once it carries load
            GuardKind::NegativeGrf { .. } | GuardKind::Friction { .. } => GuardSpec {
                direction: Direction::Falling,
                arming: Arming::AfterLeaving(0.0),
            },
        }
    }

    fn guard(&self, j: usize, _t: f64, y: &[f64; NX]) -> f64 {
        if self.needs_eval(j) {
            let ev = self.eval(y);
            self.guard_from(j, y, &ev)
        } else {
            // geometric guards do not need the dynamics; they get a default (unused) evaluation
            self.guard_geometric(j, y)
        }
    }

    fn guards_all(&self, _t: f64, y: &[f64; NX], out: &mut [f64; MAX_GUARDS]) {
        let ev = self.eval(y);
        for (j, o) in out.iter_mut().enumerate().take(self.guard_count()) {
            *o = self.guard_from(j, y, &ev);
        }
    }

    fn accept(&self, j: usize, _t: f64, y: &[f64; NX]) -> bool {
        if self.mode == Mode::AssistedSwing
            && self.guards()[j] == GuardKind::Touchdown
            && !self.contact_checks
        {
            let (q, qd) = split(y);
            let ahead = self.dy.assisted_foot(&q).0[0] > q[0];
            let late = self.swing.as_ref().is_none_or(|sw| {
                let t = self.dy.terms(self.mode, &self.toes, &q, &qd);
                t.stance_u
                    .is_some_and(|l| sw.phase(l.phi) > self.late_touchdown_phase)
            });
            return ahead && late;
        }
        // the rigid unassisted swing leg passes under the ground behind the hip (its length is
        // l0 > hip height); only a touchdown in front of the hip is UI (eq. 26)
        if self.mode == Mode::UnassistedSwing && self.guards()[j] == GuardKind::Touchdown {
            let (q, _) = split(y);
            return self.dy.unassisted_foot(&q).0[0] > q[0];
        }
        true
    }

    fn zoh_period(&self) -> Option<f64> {
        self.ctrl.zoh_period()
    }

    fn sample(&mut self, _t: f64, y: &[f64; NX]) -> bool {
        if self.ctrl.zoh_period().is_some() {
            let (q, qd) = split(y);
            let terms = self.dy.terms(self.mode, &self.toes, &q, &qd);
            let r = match terms.factor() {
                Some(f) => self.ctrl.torque(
                    &terms,
                    &f,
                    &q,
                    &qd,
                    self.swing.as_ref(),
                    &mut self.set_point,
                ),
                None => Err(ControlError::SingularInertia),
            };
            (self.held, self.held_error) = match r {
                Ok((u, _)) => (u, None),
                Err(e) => ([0.0; 3], Some(e)),
            };
            self.cache.set(None);
        }
        self.held_error.is_none()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::biped::BipedParams;
    use crate::biped::sim::LATE_TOUCHDOWN_PHASE;

    fn domain<'a>(
        dy: &'a Dynamics,
        ctrl: &'a Controller,
        mode: Mode,
        toes: Toes,
        trailing_u: bool,
    ) -> BipedDomain<'a> {
        BipedDomain {
            dy,
            mode,
            toes,
            ctrl,
            swing: None,
            trailing_unassisted: trailing_u,
            held: [0.0; 3],
            held_error: None,
            set_point: 0,
            cache: Default::default(),
            contact_checks: true,
            late_touchdown_phase: LATE_TOUCHDOWN_PHASE,
        }
    }

    fn state(q: [f64; 4], qd: [f64; 4]) -> [f64; NX] {
        let mut y = [0.0; NX];
        y[..4].copy_from_slice(&q);
        y[4..8].copy_from_slice(&qd);
        y
    }

    #[test]
    fn touchdown_guards_sign_and_no_trigger_at_liftoff() {
        let dy = Dynamics::new(BipedParams::default());
        let ctrl = Controller::Passive;
        let y0 = 0.95f64;
        let back = (1.0 - y0 * y0).sqrt();
        let toes = Toes {
            unassisted: 0.2,
            assisted: -back,
        };
        let d = domain(&dy, &ctrl, Mode::AssistedSwing, toes, false);
        let phi = (back).atan2(y0);
        // at AL the assisted foot is on the ground: guard 0 and moving up (no trigger)
        let g0 = d.guard(0, 0.0, &state([0.0, y0, phi, phi], [1.0, 0.0, 0.0, 0.0]));
        assert!(g0.abs() < 1e-12);
        // above the ground positive, below negative
        assert!(d.guard(0, 0.0, &state([0.0, y0, phi, phi + 0.3], [0.0; 4])) > 0.0);
        assert!(d.guard(0, 0.0, &state([0.0, y0 - 0.01, phi, phi], [0.0; 4])) < 0.0);
        // unassisted swing: a touchdown behind the hip is passed over, in front accepted
        let du = domain(&dy, &ctrl, Mode::UnassistedSwing, toes, false);
        let behind = state([0.0, y0, phi, 0.0], [0.0; 4]);
        let ahead = state([0.0, y0, -phi, 0.0], [0.0; 4]);
        assert!(!du.accept(0, 0.0, &behind));
        assert!(du.accept(0, 0.0, &ahead));
        assert!(du.guard(0, 0.0, &state([0.0, y0, -phi - 0.05, 0.0], [0.0; 4])) > 0.0);
        assert!(du.guard(0, 0.0, &state([0.0, y0, -phi + 0.05, 0.0], [0.0; 4])) < 0.0);
    }

    #[test]
    fn without_contact_checks_an_assisted_touchdown_counts_only_ahead_and_late_enough() {
        use crate::control::ActiveSwing;
        use crate::control::bezier::Bezier;
        let dy = Dynamics::new(BipedParams::default());
        let ctrl = Controller::Passive;
        let y0 = 0.95f64;
        // unassisted toe 0.1 m behind the hip: its leg angle φ_U = atan2(0.1, y0) = 0.1049 rad
        let toes = Toes {
            unassisted: -0.1,
            assisted: 0.0,
        };
        let phi_u = 0.1f64.atan2(y0);
        let flat = || Bezier::new(&[0.0, 0.0]).unwrap();
        // s = (φ_U − θ_s)/(θ_f − θ_s): 0.61 for θ_f 0.3, 0.87 for θ_f 0.15 (θ_s −0.2)
        let swing = |theta_f: f64| ActiveSwing {
            rows: [flat(), flat()],
            n: 2,
            theta_s: -0.2,
            theta_f,
        };
        assert!(((phi_u + 0.2) / 0.5 - 0.6098).abs() < 1e-4);
        let ahead = state([0.0, y0, -0.3, -0.3], [0.0; 4]);
        let behind = state([0.0, y0, 0.3, 0.3], [0.0; 4]);
        for (theta_f, late, counts) in [
            (0.3, LATE_TOUCHDOWN_PHASE, true), // s 0.61 past the prototype's 0.5
            (0.3, 0.75, false),                // … but inside a design's clearance window
            (0.15, 0.75, true),                // s 0.87 past both
        ] {
            let mut d = domain(&dy, &ctrl, Mode::AssistedSwing, toes, false);
            d.contact_checks = false;
            d.late_touchdown_phase = late;
            d.swing = Some(swing(theta_f));
            assert_eq!(
                d.accept(0, 0.0, &ahead),
                counts,
                "θ_f {theta_f}, late {late}"
            );
            // a foot behind the hip never lands
            assert!(!d.accept(0, 0.0, &behind));
            // with the contact checks on every crossing is the touchdown (a scuff is checked
            // where the run handles it)
            d.contact_checks = true;
            assert!(d.accept(0, 0.0, &ahead) && d.accept(0, 0.0, &behind));
        }
    }

    #[test]
    fn liftoff_and_flight_guards_sign() {
        let dy = Dynamics::new(BipedParams::default());
        let ctrl = Controller::Passive;
        let toes = Toes {
            unassisted: -0.3,
            assisted: 0.25,
        };
        let d1 = domain(&dy, &ctrl, Mode::DoubleStance, toes, true);
        // trailing (unassisted) leg: compressed → negative, beyond l0 → positive
        let compressed = state([0.0, 0.9, 0.0, 0.0], [0.0; 4]);
        assert!(d1.guard(0, 0.0, &compressed) < 0.0);
        let long = state([0.1, 0.99, 0.0, 0.0], [0.0; 4]);
        assert!(d1.guard(0, 0.0, &long) > 0.0);
        // the leading leg's guard (1) at its touchdown length l0 is exactly zero and is
        // rising-only with a strict negative pre-value, so it cannot fire at t = 0
        let y = (1.0f64 - 0.25 * 0.25).sqrt();
        let at_touchdown = state([0.0, y, 0.0, 0.0], [0.0; 4]);
        assert!(d1.guard(1, 0.0, &at_touchdown).abs() < 1e-12);
        assert_eq!(d1.guard_spec(1).direction, Direction::Rising);
        // fall guard
        assert!(d1.guard(2, 0.0, &state([0.0, 0.5, 0.0, 0.0], [0.0; 4])) < 0.0);
        assert!(d1.guard(2, 0.0, &compressed) > 0.0);
    }

    #[test]
    fn grf_guards_sign() {
        let dy = Dynamics::new(BipedParams::default());
        let ctrl = Controller::Passive;
        let toes = Toes {
            unassisted: -0.3,
            assisted: 0.25,
        };
        let d = domain(&dy, &ctrl, Mode::DoubleStance, toes, true);
        // both springs compressed, at rest: both legs pushed into the ground → positive normal
        // force; inside the friction cone near vertical legs with μ = 0.8
        let s = state([0.0, 0.9, 0.0, 0.0], [0.0; 4]);
        assert!(d.guard(3, 0.0, &s) > 0.0 && d.guard(4, 0.0, &s) > 0.0);
        // a leg leaning 40° from vertical with a compressed spring pushes outward harder than
        // μ = 0.3 allows
        let p = BipedParams {
            friction_mu: 0.3,
            ..BipedParams::default()
        };
        let dy2 = Dynamics::new(p);
        let d2 = domain(
            &dy2,
            &ctrl,
            Mode::DoubleStance,
            Toes {
                unassisted: -0.6,
                assisted: 0.6,
            },
            true,
        );
        assert!(d2.guard(5, 0.0, &state([0.0, 0.7, 0.0, 0.0], [0.0; 4])) < 0.0);
    }

    #[test]
    fn decoupling_guard_is_positive_on_a_regular_swing_state() {
        // reference AL state: L_gL_f h is regular; the passive controller never fires it
        use crate::biped::impact::ds_to_as;
        use crate::control::Coordination;
        let dy = Dynamics::new(BipedParams::default());
        let ctrl = Controller::Coordination(Coordination::reference());
        let s = Coordination::REFERENCE_SECTION;
        let toes = Toes {
            unassisted: 0.0,
            assisted: s[0] - (1.0f64 - s[1] * s[1]).sqrt(),
        };
        let (q, qd) = ds_to_as(&dy, &toes, &[s[0], s[1], 0.0, 0.0], &[s[2], s[3], 0.0, 0.0]);
        let t = dy.terms(Mode::AssistedSwing, &toes, &q, &qd);
        let mut d = domain(&dy, &ctrl, Mode::AssistedSwing, toes, true);
        d.swing = ctrl.start_swing(&t, &q, &qd).unwrap();
        let y = state(q, qd);
        assert_eq!(d.guard_kind(5), GuardKind::Decoupling);
        assert!(d.guard(5, 0.0, &y) > 0.0);
        let passive = Controller::Passive;
        let dp = domain(&dy, &passive, Mode::AssistedSwing, toes, true);
        assert_eq!(dp.guard(5, 0.0, &y), 1.0);
    }
}
