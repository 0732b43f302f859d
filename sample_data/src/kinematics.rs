//! The walker's sagittal linkage: feet first, then the hip from the CoM, then the knee by
//! two-link inverse kinematics, giving the Plug-in-Gait-like markers of both legs.
//!
//! * Stance: the foot rides on the belt (every point of a flat foot moves backward at belt
//!   speed). Heel rocker — the foot pitches down about the heel, which sits on the belt surface
//!   from heel strike; foot flat; toe rocker — the foot pitches up about the toe tip, which stays
//!   on the belt until toe-off. So the heel marker is at the belt surface at heel strike and the
//!   toe marker leaves it at toe-off, exactly when the stance's force starts and ends.
//! * Swing: cubic Hermite curves for the ankle position and the foot pitch that match position
//!   and velocity at toe-off and heel strike (C¹), plus a mid-swing lift that clears the toe.
//! * Hip: the hip joint centres move with the CoM from [`crate::gait`]; their mean height is the
//!   highest at which the leg never needs more than `MIN_KNEE_FLEXION_DEG` of knee extension
//!   reserve, so the stance knee stays slightly bent and the IK never fails.
//! * Knee: two links (thigh, shank) from hip to ankle, the knee bending forward.

use crate::gait::{Dynamics, Stance, cadence_steps_min, gauss};
use crate::protocol::SubjectSpec;
use crate::shapes::{Bump, hermite, smoothstep};
use gaitlab_ingest::trial::Side;
use rand::Rng;

/// The straightest the knee may get anywhere in the trial, deg.
pub const MIN_KNEE_FLEXION_DEG: f64 = 4.0;

/// Segment dimensions from height (Winter's anthropometric fractions).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Body {
    pub thigh_m: f64,
    pub shank_m: f64,
    pub foot_m: f64,
    pub ankle_height_m: f64,
    /// Ankle joint ahead of the heel contact point, m.
    pub ankle_fwd_m: f64,
    pub hip_half_width_m: f64,
    pub asis_fwd_m: f64,
    pub asis_up_m: f64,
    pub asis_half_width_m: f64,
}

impl Body {
    pub fn of(subject: &SubjectSpec) -> Body {
        let h = subject.height_m;
        let foot = 0.152 * h;
        Body {
            thigh_m: 0.245 * h,
            shank_m: 0.246 * h,
            foot_m: foot,
            ankle_height_m: 0.039 * h,
            ankle_fwd_m: 0.2 * foot,
            hip_half_width_m: 0.05 * h,
            asis_fwd_m: 0.03 * h,
            asis_up_m: 0.05 * h,
            asis_half_width_m: 0.07 * h,
        }
    }

    /// Hip joint centre height when standing straight, m.
    pub fn leg_m(&self) -> f64 {
        self.thigh_m + self.shank_m + self.ankle_height_m
    }

    fn heel(&self) -> [f64; 2] {
        [0.0, 0.0]
    }
    fn ankle(&self) -> [f64; 2] {
        [self.ankle_fwd_m, self.ankle_height_m]
    }
    fn toe(&self) -> [f64; 2] {
        [self.foot_m, 0.0]
    }
}

/// A foot's sagittal pose: heel and toe markers (at sole level), ankle joint, pitch (toe up
/// positive, rad) and lateral position.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FootPose {
    pub heel: [f64; 2],
    pub ankle: [f64; 2],
    pub toe: [f64; 2],
    pub pitch_rad: f64,
    pub z_m: f64,
}

/// One leg's landmarks, lab frame, m.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LegPose {
    pub asis: [f64; 3],
    pub hip: [f64; 3],
    pub knee: [f64; 3],
    pub ankle: [f64; 3],
    pub heel: [f64; 3],
    pub toe: [f64; 3],
}

impl LegPose {
    /// Hip flexion: the thigh from the downward vertical, positive with the knee ahead, deg.
    pub fn hip_flexion_deg(&self) -> f64 {
        (self.knee[0] - self.hip[0])
            .atan2(self.hip[1] - self.knee[1])
            .to_degrees()
    }
    /// Knee flexion: the angle from the thigh direction to the shank direction, flexed
    /// positive, deg.
    pub fn knee_flexion_deg(&self) -> f64 {
        let th = [self.knee[0] - self.hip[0], self.knee[1] - self.hip[1]];
        let sh = [self.ankle[0] - self.knee[0], self.ankle[1] - self.knee[1]];
        let cross = th[0] * sh[1] - th[1] * sh[0];
        let dot = th[0] * sh[0] + th[1] * sh[1];
        (-cross).atan2(dot).to_degrees()
    }
}

fn rot(p: [f64; 2], a: f64) -> [f64; 2] {
    let (s, c) = a.sin_cos();
    [c * p[0] - s * p[1], s * p[0] + c * p[1]]
}
fn add(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] + b[0], a[1] + b[1]]
}
fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

/// Why the linkage could not be built (parameters out of a walkable range).
#[derive(Debug, thiserror::Error)]
#[error("the leg cannot reach the foot at t = {time_s:.3} s ({side} side): {what}")]
pub struct ReachError {
    pub time_s: f64,
    pub side: Side,
    pub what: String,
}

/// The dynamics plus the linkage: everything needed to pose both legs at any time.
#[derive(Clone, Debug)]
pub struct Walker {
    pub dynamics: Dynamics,
    pub body: Body,
    /// Mean hip joint centre height over the recording, m.
    pub hip_height_m: f64,
    /// Indices into `dynamics.stances` per side (left, right), in time order.
    by_side: [Vec<usize>; 2],
}

fn side_index(side: Side) -> usize {
    match side {
        Side::Left => 0,
        Side::Right => 1,
    }
}

impl Walker {
    /// Places the feet (heel strike ahead of the hip by ≈ 0.42 step length, 1 % jitter) and
    /// finds the hip height that keeps the knee bent.
    pub fn new(
        subject: &SubjectSpec,
        mut dynamics: Dynamics,
        rng: &mut impl Rng,
    ) -> Result<Walker, ReachError> {
        let body = Body::of(subject);
        for i in 0..dynamics.stances.len() {
            let h = dynamics.stances[i].contact_s;
            let v = dynamics.plan.walking_speed(h);
            let step_m = v * 60.0 / cadence_steps_min(subject, v);
            let ahead = 0.42 * step_m * (1.0 + gauss(rng, 0.01));
            dynamics.stances[i].heel_x_at_contact_m = dynamics.com(h)[0] + ahead;
        }
        let by_side = [
            dynamics.side_stances(Side::Left).map(|(i, _)| i).collect(),
            dynamics.side_stances(Side::Right).map(|(i, _)| i).collect(),
        ];
        let mut w = Walker {
            dynamics,
            body,
            hip_height_m: f64::NAN,
            by_side,
        };
        let (a, b) = (body.thigh_m, body.shank_m);
        let kmin = MIN_KNEE_FLEXION_DEG.to_radians();
        let reach = (a * a + b * b + 2.0 * a * b * kmin.cos()).sqrt();
        let mut c0 = f64::INFINITY;
        for k in 0..w.dynamics.plan.plate_samples as i64 {
            let t = k as f64 / crate::gait::PLATE_RATE_HZ;
            let com = w.dynamics.com_at(k);
            for side in Side::BOTH {
                let f = w.foot(side, t);
                let dx = f.ankle[0] - com[0];
                if dx.abs() >= reach {
                    return Err(ReachError {
                        time_s: t,
                        side,
                        what: format!("ankle {dx:.3} m from the hip, leg reach {reach:.3} m"),
                    });
                }
                c0 = c0.min(f.ankle[1] - com[1] + (reach * reach - dx * dx).sqrt());
            }
        }
        w.hip_height_m = c0;
        Ok(w)
    }

    fn stance(&self, i: usize) -> &Stance {
        &self.dynamics.stances[i]
    }

    /// The foot of one side at time t.
    pub fn foot(&self, side: Side, t: f64) -> FootPose {
        let list = &self.by_side[side_index(side)];
        // The last stance of this side that has started by t.
        let n = list.partition_point(|&i| self.stance(i).contact_s <= t);
        assert!(
            n > 0 && n < list.len(),
            "time {t} s outside the simulated walk"
        );
        let cur = self.stance(list[n - 1]);
        if t <= cur.end_s() {
            self.stance_pose(cur, t)
        } else {
            self.swing_pose(cur, self.stance(list[n]), t)
        }
    }

    /// The heel contact point of the flat foot: belt-fixed, so it moves backward with the belt.
    fn belt_point(&self, st: &Stance, t: f64) -> f64 {
        let belt = &self.dynamics.plan.belt;
        st.heel_x_at_contact_m - (belt.position(t) - belt.position(st.contact_s))
    }

    fn pose_about(
        &self,
        pivot_world: [f64; 2],
        pivot_foot: [f64; 2],
        pitch: f64,
        z: f64,
    ) -> FootPose {
        let b = &self.body;
        let place = |p: [f64; 2]| add(pivot_world, rot(sub(p, pivot_foot), pitch));
        FootPose {
            heel: place(b.heel()),
            ankle: place(b.ankle()),
            toe: place(b.toe()),
            pitch_rad: pitch,
            z_m: z,
        }
    }

    fn stance_pose(&self, st: &Stance, t: f64) -> FootPose {
        let s = st.s(t).clamp(0.0, 1.0);
        let p = self.belt_point(st, t);
        let r = st.roll;
        if s < r.s_flat {
            let pitch = r.pitch_hs_rad * (1.0 - smoothstep(s / r.s_flat));
            self.pose_about([p, 0.0], self.body.heel(), pitch, st.foot_z_m)
        } else if s < r.s_heel_off {
            self.pose_about([p, 0.0], self.body.heel(), 0.0, st.foot_z_m)
        } else {
            let u = (s - r.s_heel_off) / (1.0 - r.s_heel_off);
            self.pose_about(
                [p + self.body.foot_m, 0.0],
                self.body.toe(),
                -r.pitch_to_rad * u * u,
                st.foot_z_m,
            )
        }
    }

    fn swing_pose(&self, from: &Stance, to: &Stance, t: f64) -> FootPose {
        let belt = &self.dynamics.plan.belt;
        let (t0, t1) = (from.end_s(), to.contact_s);
        let tsw = t1 - t0;
        let tau = ((t - t0) / tsw).clamp(0.0, 1.0);
        let start = self.stance_pose(from, t0);
        let end = self.stance_pose(to, t1);
        // Toe rocker at toe-off: pitch −φ·u², so ω = −2φ / ((1 − s_heel_off)·D); the ankle
        // moves with the belt plus ω × (ankle − toe).
        let omega0 =
            -2.0 * from.roll.pitch_to_rad / ((1.0 - from.roll.s_heel_off) * from.duration_s);
        let r = sub(start.ankle, start.toe);
        let v0 = [-belt.speed(t0) - omega0 * r[1], omega0 * r[0]];
        // Heel rocker at heel strike: no rotation yet, the ankle moves with the belt.
        let v1 = [-belt.speed(t1), 0.0];
        let lift = Bump { a: 2.0, b: 4.0 };
        let ankle = [
            hermite(start.ankle[0], v0[0] * tsw, end.ankle[0], v1[0] * tsw, tau),
            hermite(start.ankle[1], v0[1] * tsw, end.ankle[1], v1[1] * tsw, tau)
                + to.swing_lift_m * lift.eval(tau),
        ];
        let pitch = hermite(start.pitch_rad, omega0 * tsw, end.pitch_rad, 0.0, tau);
        let z = from.foot_z_m + (to.foot_z_m - from.foot_z_m) * smoothstep(tau);
        self.pose_about(ankle, self.body.ankle(), pitch, z)
    }

    /// The centre of pressure of a stance at time t, lab frame (on the belt surface, y = 0):
    /// along the sole from the heel contact point, from the lateral heel to the medial
    /// forefoot, riding backward with the belt.
    pub fn cop(&self, st: &Stance, t: f64) -> [f64; 3] {
        let frac = st.cop_fraction(st.s(t).clamp(0.0, 1.0));
        let lateral = if st.side == Side::Right { 1.0 } else { -1.0 };
        let z = st.foot_z_m + lateral * 0.012 * (1.0 - 2.0 * (frac - 0.03) / 0.94);
        [self.belt_point(st, t) + frac * self.body.foot_m, 0.0, z]
    }

    /// The hip joint centre of one side at time t.
    pub fn hip(&self, side: Side, t: f64) -> [f64; 3] {
        let c = self.dynamics.com(t);
        let lateral = if side == Side::Right { 1.0 } else { -1.0 };
        [
            c[0],
            self.hip_height_m + c[1],
            c[2] + lateral * self.body.hip_half_width_m,
        ]
    }

    /// Every landmark of one leg at time t.
    pub fn leg(&self, side: Side, t: f64) -> LegPose {
        let b = &self.body;
        let c = self.dynamics.com(t);
        let lateral = if side == Side::Right { 1.0 } else { -1.0 };
        let hip = self.hip(side, t);
        let f = self.foot(side, t);
        let knee2 = knee_ik([hip[0], hip[1]], f.ankle, b.thigh_m, b.shank_m);
        let knee_z = hip[2] + (f.z_m - hip[2]) * b.thigh_m / (b.thigh_m + b.shank_m);
        LegPose {
            asis: [
                hip[0] + b.asis_fwd_m,
                hip[1] + b.asis_up_m,
                c[2] + lateral * b.asis_half_width_m,
            ],
            hip,
            knee: [knee2[0], knee2[1], knee_z],
            ankle: [f.ankle[0], f.ankle[1], f.z_m],
            heel: [f.heel[0], f.heel[1], f.z_m],
            toe: [f.toe[0], f.toe[1], f.z_m],
        }
    }
}

/// The knee of a two-link leg (thigh `a`, shank `b`) from hip to ankle, bending forward (+x).
/// The hip height is chosen so the ankle is always within reach; a distance beyond reach (only
/// by rounding) is treated as a straight leg.
pub fn knee_ik(hip: [f64; 2], ankle: [f64; 2], a: f64, b: f64) -> [f64; 2] {
    let d_vec = sub(ankle, hip);
    let d = (d_vec[0] * d_vec[0] + d_vec[1] * d_vec[1]).sqrt();
    let e = [d_vec[0] / d, d_vec[1] / d];
    let cos_alpha = ((a * a + d * d - b * b) / (2.0 * a * d)).clamp(-1.0, 1.0);
    // Rotating the hip→ankle direction (pointing down) counter-clockwise about +z turns it
    // forward: that is where the knee goes.
    let thigh = rot(e, cos_alpha.acos());
    [hip[0] + a * thigh[0], hip[1] + a * thigh[1]]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ik_bends_the_knee_forward_and_keeps_lengths() {
        let hip = [0.0, 0.9];
        let ankle = [0.1, 0.12];
        let k = knee_ik(hip, ankle, 0.43, 0.43);
        assert!(k[0] > 0.05, "knee ahead: {k:?}");
        let l1 = ((k[0] - hip[0]).powi(2) + (k[1] - hip[1]).powi(2)).sqrt();
        let l2 = ((k[0] - ankle[0]).powi(2) + (k[1] - ankle[1]).powi(2)).sqrt();
        assert!((l1 - 0.43).abs() < 1e-12 && (l2 - 0.43).abs() < 1e-12);
        let leg = LegPose {
            asis: [0.0; 3],
            hip: [0.0, 0.9, 0.0],
            knee: [k[0], k[1], 0.0],
            ankle: [0.1, 0.12, 0.0],
            heel: [0.0; 3],
            toe: [0.0; 3],
        };
        assert!(leg.knee_flexion_deg() > 0.0 && leg.hip_flexion_deg() > 0.0);
    }
}
