//! Discrete transitions of the biped: the inelastic impacts AI and UI solved as the augmented
//! system of eq. 11, `[D −Eᵀ; E 0][q̇⁺; F] = [D q̇⁻; 0]`, with every contact that is active
//! afterwards in E (the pinned stance toe is built into the reduced coordinates; its reaction
//! impulse follows from the momentum balance), the changes of representation Γ at AI, UL, UI
//! and AL, and the push-off impulse at UL along the unassisted leg.

use super::dynamics::{Dynamics, Mode, NQ, Terms, Toes};
use super::params::TouchdownModel;
use nalgebra::{SMatrix, SVector};

/// Largest KKT size: 4 coordinates + 3 constraint rows.
const K: usize = 7;

/// Result of an impact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Impact {
    /// Post-impact rates (in the pre-impact coordinates).
    pub qd_plus: [f64; NQ],
    /// Impulse of the ground on the landing foot [N s] (x, y).
    pub foot_impulse: [f64; 2],
    /// Impulse of the ground on the pinned stance toe [N s] (x, y), from Δ(momentum).
    pub stance_impulse: [f64; 2],
    /// Kinetic energy before [J].
    pub kinetic_before: f64,
    /// Kinetic energy after [J].
    pub kinetic_after: f64,
    /// Carnot's ½(q̇⁻ − q̇⁺)ᵀ D (q̇⁻ − q̇⁺) [J].
    pub carnot_loss: f64,
    /// Multiplier of the first constraint row [N s].
    pub lambda_first: f64,
}

/// Solve the augmented impact system for constraint rows `rows` (m ≤ 3).
pub fn solve_impact(t: &Terms, rows: &[[f64; NQ]], qd: &[f64; NQ]) -> Option<Impact> {
    let n = t.n;
    let m = rows.len();
    let mut a = SMatrix::<f64, K, K>::identity();
    let mut b = SVector::<f64, K>::zeros();
    for i in 0..n {
        for j in 0..n {
            a[(i, j)] = t.d[i][j];
        }
        b[i] = (0..n).map(|j| t.d[i][j] * qd[j]).sum();
    }
    for (r, row) in rows.iter().enumerate() {
        for j in 0..n {
            a[(n + r, j)] = row[j];
            a[(j, n + r)] = -row[j];
        }
        a[(n + r, n + r)] = 0.0;
    }
    for i in n + m..K {
        a[(i, i)] = 1.0;
    }
    let x = a.lu().solve(&b)?;
    if x.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let mut qd_plus = [0.0; NQ];
    qd_plus[..n].copy_from_slice(&x.as_slice()[..n]);
    let ke = |v: &[f64; NQ]| -> f64 {
        let mut s = 0.0;
        for i in 0..n {
            for j in 0..n {
                s += 0.5 * v[i] * t.d[i][j] * v[j];
            }
        }
        s
    };
    let mut diff = [0.0; NQ];
    for i in 0..n {
        diff[i] = qd[i] - qd_plus[i];
    }
    let foot_impulse = if m >= 2 { [x[n], x[n + 1]] } else { [0.0, 0.0] };
    Some(Impact {
        qd_plus,
        foot_impulse,
        stance_impulse: [0.0, 0.0],
        kinetic_before: ke(qd),
        kinetic_after: ke(&qd_plus),
        carnot_loss: ke(&diff),
        lambda_first: if m >= 1 { x[n] } else { 0.0 },
    })
}

/// Unit vector across the hip–foot line (the leg's normal; its sign does not matter).
fn across_leg(q: &[f64; NQ], foot: [f64; 2]) -> [f64; 2] {
    let (dx, dy) = (q[0] - foot[0], q[1] - foot[1]);
    let r = dx.hypot(dy);
    [dy / r, -dx / r]
}

/// n · J: the Jacobian row of the foot's velocity along n.
fn combine(n: [f64; 2], jf: &[[f64; NQ]; 2]) -> [f64; NQ] {
    let mut row = [0.0; NQ];
    for k in 0..NQ {
        row[k] = n[0] * jf[0][k] + n[1] * jf[1][k];
    }
    row
}

fn momentum(t: &Terms) -> [f64; 2] {
    t.momentum
}

impl Dynamics {
    /// Assisted-leg impact (AI) in AS coordinates: the assisted foot is pinned (2 rows) and the
    /// knee locks (1 row), because the leg continues as a rigid SLIP leg in double stance.
    /// With [`TouchdownModel::Compliant`] only the foot's velocity across the hip–foot line is
    /// stopped (1 row) with the knee lock.
    pub fn assisted_impact(&self, toes: &Toes, q: &[f64; NQ], qd: &[f64; NQ]) -> Option<Impact> {
        let t = self.terms(Mode::AssistedSwing, toes, q, qd);
        let (foot, jf) = self.assisted_foot(q);
        let knee_lock = [0.0, 0.0, -1.0, 1.0];
        let mut imp = match self.params.touchdown {
            TouchdownModel::Rigid => solve_impact(&t, &[jf[0], jf[1], knee_lock], qd)?,
            TouchdownModel::Compliant => {
                let n = across_leg(q, foot);
                let row = combine(n, &jf);
                let mut imp = solve_impact(&t, &[row, knee_lock], qd)?;
                let f = imp.lambda_first;
                imp.foot_impulse = [f * n[0], f * n[1]];
                imp
            }
        };
        let after = self.terms(Mode::AssistedSwing, toes, q, &imp.qd_plus);
        let (p0, p1) = (momentum(&t), momentum(&after));
        imp.stance_impulse = [
            p1[0] - p0[0] - imp.foot_impulse[0],
            p1[1] - p0[1] - imp.foot_impulse[1],
        ];
        Some(imp)
    }

    /// Unassisted-leg impact (UI) in US coordinates: the unassisted foot is pinned (2 rows).
    pub fn unassisted_impact(&self, toes: &Toes, q: &[f64; NQ], qd: &[f64; NQ]) -> Option<Impact> {
        let t = self.terms(Mode::UnassistedSwing, toes, q, qd);
        let (foot, jf) = self.unassisted_foot(q);
        let mut imp = match self.params.touchdown {
            TouchdownModel::Rigid => solve_impact(&t, &jf, qd)?,
            TouchdownModel::Compliant => {
                let n = across_leg(q, foot);
                let mut imp = solve_impact(&t, &[combine(n, &jf)], qd)?;
                let f = imp.lambda_first;
                imp.foot_impulse = [f * n[0], f * n[1]];
                imp
            }
        };
        let after = self.terms(Mode::UnassistedSwing, toes, q, &imp.qd_plus);
        let (p0, p1) = (momentum(&t), momentum(&after));
        imp.stance_impulse = [
            p1[0] - p0[0] - imp.foot_impulse[0],
            p1[1] - p0[1] - imp.foot_impulse[1],
        ];
        Some(imp)
    }

    /// Push-off at UL in US coordinates: impulse `magnitude_ns` [N s] at the unassisted toe,
    /// along the leg from the toe towards the hip; q̇⁺ = q̇⁻ + D⁻¹ Jᵀ ι. The assisted stance
    /// toe's reaction is implied by the reduced coordinates.
    pub fn push_off(
        &self,
        toes: &Toes,
        q: &[f64; NQ],
        qd: &[f64; NQ],
        magnitude_ns: f64,
    ) -> Option<([f64; NQ], [f64; 2])> {
        let t = self.terms(Mode::UnassistedSwing, toes, q, qd);
        let (_, j) = self.unassisted_foot(q);
        let dir = [q[2].sin(), q[2].cos()];
        let iota = [magnitude_ns * dir[0], magnitude_ns * dir[1]];
        let mut genf = [0.0; NQ];
        for (k, g) in genf.iter_mut().enumerate().take(t.n) {
            *g = j[0][k] * iota[0] + j[1][k] * iota[1];
        }
        let dq = t.solve(&genf)?;
        let mut out = *qd;
        for k in 0..t.n {
            out[k] += dq[k];
        }
        Some((out, iota))
    }
}

/// Γ at AI: AS state → DS state. The hip is kept; the assisted foot at `foot_x` becomes the
/// assisted toe; the two-link leg is replaced by the SLIP leg joining hip and toe.
pub fn as_to_ds(
    toes: &Toes,
    q: &[f64; NQ],
    qd: &[f64; NQ],
    foot_x: f64,
) -> (Toes, [f64; NQ], [f64; NQ]) {
    (
        Toes {
            unassisted: toes.unassisted,
            assisted: foot_x,
        },
        [q[0], q[1], 0.0, 0.0],
        [qd[0], qd[1], 0.0, 0.0],
    )
}

/// Γ at UI: US state → DS state (the rigid unassisted leg becomes the SLIP leg; exact because
/// both have the same body and the pinned foot makes the swing angle the stance angle).
pub fn us_to_ds(
    toes: &Toes,
    q: &[f64; NQ],
    qd: &[f64; NQ],
    foot_x: f64,
) -> (Toes, [f64; NQ], [f64; NQ]) {
    (
        Toes {
            unassisted: foot_x,
            assisted: toes.assisted,
        },
        [q[0], q[1], 0.0, 0.0],
        [qd[0], qd[1], 0.0, 0.0],
    )
}

/// Γ at UL: DS → US, the unassisted SLIP leg (at l0) becomes the rigid swing leg with the
/// same angle and angular rate. Exact (same body, no impulse: the spring is at rest length).
pub fn ds_to_us(
    dy: &Dynamics,
    toes: &Toes,
    q: &[f64; NQ],
    qd: &[f64; NQ],
) -> ([f64; NQ], [f64; NQ]) {
    let t = dy.terms(Mode::DoubleStance, toes, q, qd);
    let leg = t.stance_u.unwrap_or_default();
    ([q[0], q[1], leg.phi, 0.0], [qd[0], qd[1], leg.phid, 0.0])
}

/// Γ⁻¹ at AL: DS → AS, the assisted SLIP leg (at l0) becomes a straight two-link leg with the
/// same angle and rate. Exact when the two-link leg has the SLIP leg's mass distribution
/// (`BipedParams::swap_is_exact`).
pub fn ds_to_as(
    dy: &Dynamics,
    toes: &Toes,
    q: &[f64; NQ],
    qd: &[f64; NQ],
) -> ([f64; NQ], [f64; NQ]) {
    let t = dy.terms(Mode::DoubleStance, toes, q, qd);
    let leg = t.stance_a.unwrap_or_default();
    (
        [q[0], q[1], leg.phi, leg.phi],
        [qd[0], qd[1], leg.phid, leg.phid],
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::biped::BipedParams;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A pre-AI state: U toe ahead-of or under the hip region, A foot on the ground ahead of
    /// the hip and moving down.
    fn pre_ai(rng: &mut ChaCha8Rng, dy: &Dynamics, straight: bool) -> (Toes, [f64; NQ], [f64; NQ]) {
        let p = &dy.params;
        let y = rng.random_range(0.9..0.97);
        let knee = if straight {
            0.0
        } else {
            rng.random_range(0.05..0.4)
        };
        // choose φ1 so that the foot is on the ground: y = l1 cos φ1 + l2 cos(φ1 + knee)
        let mut phi1: f64 = -0.3;
        for _ in 0..60 {
            let f = p.thigh_length_m * phi1.cos() + p.shank_length_m * (phi1 + knee).cos() - y;
            let df = -p.thigh_length_m * phi1.sin() - p.shank_length_m * (phi1 + knee).sin();
            phi1 -= f / df;
        }
        let q = [0.0, y, phi1, phi1 + knee];
        let toes = Toes {
            unassisted: rng.random_range(-0.35..-0.1),
            assisted: 0.0,
        };
        let mut qd = [
            rng.random_range(0.8..1.3),
            rng.random_range(-0.4..-0.1),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        ];
        // make sure the foot moves down
        let (_, j) = dy.assisted_foot(&q);
        let vy: f64 = (0..4).map(|k| j[1][k] * qd[k]).sum();
        if vy > -0.05 {
            qd[1] -= vy + 0.1;
        }
        (toes, q, qd)
    }

    #[test]
    fn assisted_impact_identities() {
        let dy = Dynamics::new(BipedParams::default());
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for k in 0..100 {
            let (toes, q, qd) = pre_ai(&mut rng, &dy, k % 2 == 0);
            let imp = dy.assisted_impact(&toes, &q, &qd).unwrap();
            // the foot stops: post-impact contact velocity ≤ 1e-12 m/s
            let (_, j) = dy.assisted_foot(&q);
            for r in 0..2 {
                let v: f64 = (0..4).map(|c| j[r][c] * imp.qd_plus[c]).sum();
                assert!(v.abs() <= 1e-12, "foot velocity {v}");
            }
            // knee locked
            assert!((imp.qd_plus[2] - imp.qd_plus[3]).abs() <= 1e-12);
            // energy lost, and exactly Carnot's
            let loss = imp.kinetic_before - imp.kinetic_after;
            assert!(loss >= 0.0);
            assert!(
                (loss - imp.carnot_loss).abs() <= 1e-10 * imp.kinetic_before,
                "{loss} vs {}",
                imp.carnot_loss
            );
            // idempotent
            let again = dy.assisted_impact(&toes, &q, &imp.qd_plus).unwrap();
            for c in 0..4 {
                assert!((again.qd_plus[c] - imp.qd_plus[c]).abs() <= 1e-12);
            }
            // a foot landing downwards is pushed up: normal impulse ≥ 0
            assert!(imp.foot_impulse[1] >= 0.0, "{:?}", imp.foot_impulse);
        }
    }

    #[test]
    fn compliant_touchdown_stops_only_the_motion_across_the_leg() {
        // Compliant touchdown: the foot's velocity across the hip–foot line is stopped, along
        // it the motion goes on (the spring takes it up). Identities: across-leg velocity 0
        // after; impulse across the leg only; loss = Carnot ≥ 0 and never more than the rigid
        // impact's (fewer constraints, Bertrand/Kelvin); a foot already moving along the leg
        // lands with no impulse and no loss.
        let rigid = Dynamics::new(BipedParams::default());
        let dy = Dynamics::new(BipedParams {
            touchdown: TouchdownModel::Compliant,
            ..BipedParams::default()
        });
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for k in 0..100 {
            let (toes, q, qd) = pre_ai(&mut rng, &dy, k % 2 == 0);
            let imp = dy.assisted_impact(&toes, &q, &qd).unwrap();
            let (foot, j) = dy.assisted_foot(&q);
            let n = across_leg(&q, foot);
            let v = |qd: &[f64; NQ], r: usize| -> f64 { (0..4).map(|c| j[r][c] * qd[c]).sum() };
            let across = n[0] * v(&imp.qd_plus, 0) + n[1] * v(&imp.qd_plus, 1);
            assert!(across.abs() <= 1e-12, "across-leg foot velocity {across}");
            let i = imp.foot_impulse;
            let e = [-n[1], n[0]]; // along the leg
            assert!((i[0] * e[0] + i[1] * e[1]).abs() <= 1e-9 * (1.0 + i[0].hypot(i[1])));
            assert!((imp.qd_plus[2] - imp.qd_plus[3]).abs() <= 1e-12);
            let loss = imp.kinetic_before - imp.kinetic_after;
            assert!(loss >= -1e-12 && (loss - imp.carnot_loss).abs() <= 1e-10 * imp.kinetic_before);
            let r = rigid.assisted_impact(&toes, &q, &qd).unwrap();
            assert!(loss <= r.kinetic_before - r.kinetic_after + 1e-9);
            // the post-impact state lands again without impulse or loss
            let again = dy.assisted_impact(&toes, &q, &imp.qd_plus).unwrap();
            assert!(again.foot_impulse[0].hypot(again.foot_impulse[1]) <= 1e-9);
            assert!((again.kinetic_before - again.kinetic_after).abs() <= 1e-9);
        }
        // the unassisted leg likewise
        let y: f64 = 0.95;
        let phi = -(1.0 - y * y).sqrt().atan2(y);
        let q = [0.0, y, phi, 0.0];
        let toes = Toes {
            unassisted: 0.0,
            assisted: -0.3,
        };
        let qd = [1.0, -0.2, -1.5, 0.0];
        let imp = dy.unassisted_impact(&toes, &q, &qd).unwrap();
        let (foot, j) = dy.unassisted_foot(&q);
        let n = across_leg(&q, foot);
        let across: f64 = (0..3)
            .map(|c| (n[0] * j[0][c] + n[1] * j[1][c]) * imp.qd_plus[c])
            .sum();
        assert!(across.abs() <= 1e-12);
        let r = rigid.unassisted_impact(&toes, &q, &qd).unwrap();
        assert!(
            imp.kinetic_before - imp.kinetic_after < r.kinetic_before - r.kinetic_after,
            "compliant loss must be below the rigid one"
        );
    }

    #[test]
    fn unassisted_impact_identities_and_exact_representation_change() {
        let p = BipedParams::default();
        let dy = Dynamics::new(p);
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        for _ in 0..100 {
            let y = rng.random_range(0.9..0.97);
            let phi = -(p.rest_length_m.powi(2) - y * y).sqrt().atan2(y); // foot ahead on the ground
            let q = [0.0, y, phi, 0.0];
            let toes = Toes {
                unassisted: 0.0,
                assisted: rng.random_range(-0.35..-0.1),
            };
            let qd = [
                rng.random_range(0.8..1.3),
                rng.random_range(-0.4..-0.1),
                rng.random_range(-2.0..0.0),
                0.0,
            ];
            let imp = dy.unassisted_impact(&toes, &q, &qd).unwrap();
            let (foot, j) = dy.unassisted_foot(&q);
            assert!(foot[1].abs() < 1e-12);
            for r in 0..2 {
                let v: f64 = (0..3).map(|c| j[r][c] * imp.qd_plus[c]).sum();
                assert!(v.abs() <= 1e-12);
            }
            let loss = imp.kinetic_before - imp.kinetic_after;
            assert!(loss >= 0.0 && (loss - imp.carnot_loss).abs() <= 1e-10 * imp.kinetic_before);
            assert!(imp.foot_impulse[1] >= 0.0);
            // Γ at UI conserves the energy exactly
            let t_us = dy.terms(Mode::UnassistedSwing, &toes, &q, &imp.qd_plus);
            let (toes2, q2, qd2) = us_to_ds(&toes, &q, &imp.qd_plus, foot[0]);
            let t_ds = dy.terms(Mode::DoubleStance, &toes2, &q2, &qd2);
            assert!((t_us.energy() - t_ds.energy()).abs() <= 1e-10 * t_us.energy());
        }
    }

    #[test]
    fn liftoff_changes_of_representation_conserve_energy() {
        // at AL/UL the lifting leg is at l0; with the uniform-rod mass distribution the
        // straight two-link leg is the same rigid body as the SLIP leg, so Γ is exact
        let p = BipedParams::default();
        let dy = Dynamics::new(p);
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        for _ in 0..100 {
            let y = rng.random_range(0.9..0.99);
            let back = (1.0f64 - y * y).sqrt();
            let toes = Toes {
                unassisted: rng.random_range(0.05..0.35),
                assisted: -back,
            };
            let q = [0.0, y, 0.0, 0.0];
            let qd = [
                rng.random_range(0.8..1.3),
                rng.random_range(-0.4..0.4),
                0.0,
                0.0,
            ];
            let e_ds = dy.terms(Mode::DoubleStance, &toes, &q, &qd).energy();
            let (qa, qda) = ds_to_as(&dy, &toes, &q, &qd);
            let e_as = dy.terms(Mode::AssistedSwing, &toes, &qa, &qda).energy();
            assert!((e_ds - e_as).abs() <= 1e-12 * e_ds, "AL: {e_ds} vs {e_as}");
            // the assisted foot is exactly on the ground at AL
            assert!(dy.assisted_foot(&qa).0[1].abs() < 1e-12);
            // UL: mirror, the unassisted leg lifting
            let toes_ul = Toes {
                unassisted: -back,
                assisted: toes.unassisted,
            };
            let e_ds = dy.terms(Mode::DoubleStance, &toes_ul, &q, &qd).energy();
            let (qu, qdu) = ds_to_us(&dy, &toes_ul, &q, &qd);
            let e_us = dy
                .terms(Mode::UnassistedSwing, &toes_ul, &qu, &qdu)
                .energy();
            assert!((e_ds - e_us).abs() <= 1e-12 * e_ds, "UL: {e_ds} vs {e_us}");
        }
    }

    #[test]
    fn push_off_energy_and_momentum() {
        // ΔE = ιᵀ J q̇⁻ + ½ ιᵀ (J D⁻¹ Jᵀ) ι; the momentum changes by ι plus the stance toe's
        // reaction, whose horizontal part cannot be zero in general, so check the energy law
        let p = BipedParams::default();
        let dy = Dynamics::new(p);
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        for _ in 0..100 {
            let y = rng.random_range(0.9..0.99);
            let back = (1.0f64 - y * y).sqrt();
            let toes = Toes {
                unassisted: -back,
                assisted: rng.random_range(0.05..0.35),
            };
            let q = [0.0, y, 0.0, 0.0];
            let qd = [
                rng.random_range(0.8..1.3),
                rng.random_range(-0.4..0.4),
                0.0,
                0.0,
            ];
            let (qu, qdu) = ds_to_us(&dy, &toes, &q, &qd);
            let mag = rng.random_range(0.0..0.05) * p.body_weight();
            let (qd_plus, iota) = dy.push_off(&toes, &qu, &qdu, mag).unwrap();
            let t = dy.terms(Mode::UnassistedSwing, &toes, &qu, &qdu);
            let e0 = t.energy();
            let e1 = dy
                .terms(Mode::UnassistedSwing, &toes, &qu, &qd_plus)
                .energy();
            let (_, j) = dy.unassisted_foot(&qu);
            let jq: [f64; 2] = [0, 1].map(|r| (0..3).map(|c| j[r][c] * qdu[c]).sum());
            let jt = [0, 1, 2, 3].map(|c| {
                if c < 3 {
                    j[0][c] * iota[0] + j[1][c] * iota[1]
                } else {
                    0.0
                }
            });
            let dinv = t.solve(&jt).unwrap();
            let quad: f64 = (0..3).map(|c| jt[c] * dinv[c]).sum();
            let expected = iota[0] * jq[0] + iota[1] * jq[1] + 0.5 * quad;
            assert!(
                (e1 - e0 - expected).abs() <= 1e-10 * e0,
                "{} vs {expected}",
                e1 - e0
            );
            // a push on a lifting toe (ṙ ≥ 0, toe velocity ṙ u along the push) adds energy
            let rd = dy
                .terms(Mode::DoubleStance, &toes, &q, &qd)
                .stance_u
                .unwrap()
                .rd;
            if rd >= 0.0 {
                assert!(e1 >= e0);
            }
        }
    }
}
