//! The noise-free truth of a trial: contact events, strides, and the per-side metrics written to
//! `truth.json` with the names and structure of the analysis's `summary.json` `trials[]`.
//!
//! Definitions (also in docs/sample-data.md; the analysis uses the same):
//! * events: heel strike / toe-off where the noise-free vertical GRF of that foot crosses 20 N
//!   (exact crossing of the continuous force curve);
//! * a stride is heel strike to the next heel strike of the same side, both inside the
//!   recording; it is rejected when a cross-over stance of either foot touches it (closed);
//! * every per-side value is the mean over that side's used strides; a stride's stance-derived
//!   values (stance, propulsion, θ_f, I_EPO) are those of the stance that opens it;
//! * angles and θ are evaluated on the 2000 Hz grid of the noise-free model.

use crate::gait::{CONTACT_THRESHOLD_N, G, PLATE_RATE_HZ};
use crate::kinematics::Walker;
use crate::shapes::{bisect, simpson};
use gaitlab_ingest::trial::Side;
use serde::Serialize;

/// A value per side, serialised as `{"left": …, "right": …}`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PerSide<T> {
    pub left: T,
    pub right: T,
}

impl<T: Copy> PerSide<T> {
    pub fn get(&self, side: Side) -> T {
        match side {
            Side::Left => self.left,
            Side::Right => self.right,
        }
    }
}

/// One trial's truth, as written to truth.json.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TrialTruth {
    pub name: String,
    pub mode: String,
    pub speed_m_s: f64,
    pub cadence_steps_min: PerSide<f64>,
    pub step_length_m: PerSide<f64>,
    pub stance_pct: PerSide<f64>,
    pub double_support_pct: PerSide<f64>,
    pub peak_hip_flexion_deg: PerSide<f64>,
    pub peak_knee_flexion_deg: PerSide<f64>,
    pub propulsive_impulse_n_s: PerSide<f64>,
    pub theta_f_deg: PerSide<f64>,
    pub i_epo_n_s: PerSide<f64>,
    pub i_epo_bw_s: PerSide<f64>,
    pub strides_used: PerSide<usize>,
    pub strides_rejected: PerSide<usize>,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SubjectTruth {
    pub mass_kg: f64,
    pub height_m: f64,
    pub pushoff_side: Side,
}

/// A session's truth.json.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SessionTruth {
    pub id: String,
    pub subject: SubjectTruth,
    pub trials: Vec<TrialTruth>,
}

/// One foot contact's noise-free events.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    pub side: Side,
    /// Index into the dynamics' stances.
    pub stance: usize,
    pub heel_strike_s: f64,
    pub toe_off_s: f64,
    pub crossover: bool,
}

/// One complete stride with its noise-free values (SI, degrees for angles).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stride {
    pub side: Side,
    /// The contact (index into the contact list) that opens the stride, and the next one.
    pub contact: usize,
    pub next_contact: usize,
    pub start_s: f64,
    pub end_s: f64,
    pub stance_s: f64,
    pub double_support_s: f64,
    pub step_length_m: f64,
    pub peak_hip_flexion_deg: f64,
    pub peak_knee_flexion_deg: f64,
    pub propulsive_impulse_n_s: f64,
    pub theta_f_rad: f64,
    pub rejected: bool,
}

/// The noise-free events of every stance.
pub fn contacts(walker: &Walker) -> Vec<Contact> {
    walker
        .dynamics
        .stances
        .iter()
        .enumerate()
        .map(|(i, st)| {
            let f = |t: f64| st.fy(t) - CONTACT_THRESHOLD_N;
            let d = st.duration_s;
            Contact {
                side: st.side,
                stance: i,
                heel_strike_s: bisect(f, st.contact_s, st.contact_s + st.vertical.s_peak1 * d),
                toe_off_s: bisect(f, st.contact_s + st.vertical.s_peak2 * d, st.end_s()),
                crossover: st.crossover,
            }
        })
        .collect()
}

fn overlap(a0: f64, a1: f64, b0: f64, b1: f64) -> f64 {
    (a1.min(b1) - a0.max(b0)).max(0.0)
}

/// Every complete stride of both sides inside the recording [0, t_last].
pub fn strides(walker: &Walker, contacts: &[Contact]) -> Vec<Stride> {
    let plan = &walker.dynamics.plan;
    let t_last = (plan.plate_samples - 1) as f64 / PLATE_RATE_HZ;
    let mut out = Vec::new();
    for side in Side::BOTH {
        let own: Vec<usize> = (0..contacts.len())
            .filter(|&c| contacts[c].side == side)
            .collect();
        for w in own.windows(2) {
            let (c, c2) = (&contacts[w[0]], &contacts[w[1]]);
            let (hs1, hs2) = (c.heel_strike_s, c2.heel_strike_s);
            if hs1 < 0.0 || hs2 > t_last {
                continue;
            }
            let st = &walker.dynamics.stances[c.stance];
            let double_support: f64 = contacts
                .iter()
                .filter(|o| o.side != side)
                .map(|o| overlap(hs1, c.toe_off_s, o.heel_strike_s, o.toe_off_s))
                .sum();
            let heel_other = walker.foot(side.other(), hs1).heel[0];
            let step_length = walker.foot(side, hs1).heel[0] - heel_other;
            let (k0, k1) = (
                (hs1 * PLATE_RATE_HZ).ceil() as i64,
                (hs2 * PLATE_RATE_HZ).floor() as i64,
            );
            let (mut hip_max, mut knee_max) = (f64::NEG_INFINITY, f64::NEG_INFINITY);
            for k in k0..=k1 {
                let leg = walker.leg(side, k as f64 / PLATE_RATE_HZ);
                hip_max = hip_max.max(leg.hip_flexion_deg());
                knee_max = knee_max.max(leg.knee_flexion_deg());
            }
            let propulsion = simpson(|t| st.fx(t), st.prop_start_s(), c.toe_off_s, 4000);
            // θ_f at the last plate sample of stance still loaded ≥ 20 N.
            let mut k_last = (c.toe_off_s * PLATE_RATE_HZ).floor() as i64;
            while st.fy(k_last as f64 / PLATE_RATE_HZ) < CONTACT_THRESHOLD_N {
                k_last -= 1;
            }
            let t_f = k_last as f64 / PLATE_RATE_HZ;
            let hip = walker.hip(side, t_f);
            let cop = walker.cop(st, t_f);
            let theta_f = (-(hip[0] - cop[0])).atan2(hip[1] - cop[1]);
            // Closed intervals: a stride that ends at the cross-over's heel strike is rejected
            // too, since that heel strike lands on the wrong plate and cannot be seen by its own.
            let rejected = contacts
                .iter()
                .any(|o| o.crossover && o.heel_strike_s <= hs2 && o.toe_off_s >= hs1);
            out.push(Stride {
                side,
                contact: w[0],
                next_contact: w[1],
                start_s: hs1,
                end_s: hs2,
                stance_s: c.toe_off_s - hs1,
                double_support_s: double_support,
                step_length_m: step_length,
                peak_hip_flexion_deg: hip_max,
                peak_knee_flexion_deg: knee_max,
                propulsive_impulse_n_s: propulsion,
                theta_f_rad: theta_f,
                rejected,
            });
        }
    }
    out
}

/// Rounds to 1e-6 so truth.json stays readable (far below any tolerance that matters).
fn r6(x: f64) -> f64 {
    (x * 1e6).round() / 1e6
}

/// Why a trial's truth could not be formed.
#[derive(Debug, thiserror::Error)]
#[error("trial {trial}: the {side} side has no usable complete stride")]
pub struct NoStrides {
    pub trial: String,
    pub side: Side,
}

/// The truth.json entry of one trial.
pub fn trial_truth(walker: &Walker, strides: &[Stride]) -> Result<TrialTruth, NoStrides> {
    let plan = &walker.dynamics.plan;
    let bw = walker.dynamics.mass_kg * G;
    let n = plan.plate_samples;
    let t_last = (n - 1) as f64 / PLATE_RATE_HZ;
    let belt_mean = (0..n)
        .map(|k| plan.belt.speed(k as f64 / PLATE_RATE_HZ))
        .sum::<f64>()
        / n as f64;
    let pelvis_drift = (walker.dynamics.com(t_last)[0] - walker.dynamics.com(0.0)[0]) / t_last;
    let name = plan.kind.name().to_string();
    let side_mean = |side: Side, f: &dyn Fn(&Stride) -> f64| -> Result<f64, NoStrides> {
        let used: Vec<&Stride> = strides
            .iter()
            .filter(|s| s.side == side && !s.rejected)
            .collect();
        if used.is_empty() {
            return Err(NoStrides {
                trial: name.clone(),
                side,
            });
        }
        Ok(r6(
            used.iter().map(|s| f(s)).sum::<f64>() / used.len() as f64
        ))
    };
    let per = |f: &dyn Fn(&Stride) -> f64| -> Result<PerSide<f64>, NoStrides> {
        Ok(PerSide {
            left: side_mean(Side::Left, f)?,
            right: side_mean(Side::Right, f)?,
        })
    };
    let count = |rejected: bool| PerSide {
        left: strides
            .iter()
            .filter(|s| s.side == Side::Left && s.rejected == rejected)
            .count(),
        right: strides
            .iter()
            .filter(|s| s.side == Side::Right && s.rejected == rejected)
            .count(),
    };
    let mean_stride = per(&|s| s.end_s - s.start_s)?;
    let i_epo = |s: &Stride| s.propulsive_impulse_n_s * (-s.theta_f_rad).sin();
    Ok(TrialTruth {
        name: name.clone(),
        mode: plan.kind.mode().as_str().to_string(),
        speed_m_s: r6(belt_mean + pelvis_drift),
        // From the mean stride time (not a mean of per-stride cadences).
        cadence_steps_min: PerSide {
            left: r6(120.0 / mean_stride.left),
            right: r6(120.0 / mean_stride.right),
        },
        step_length_m: per(&|s| s.step_length_m)?,
        stance_pct: per(&|s| 100.0 * s.stance_s / (s.end_s - s.start_s))?,
        double_support_pct: per(&|s| 100.0 * s.double_support_s / (s.end_s - s.start_s))?,
        peak_hip_flexion_deg: per(&|s| s.peak_hip_flexion_deg)?,
        peak_knee_flexion_deg: per(&|s| s.peak_knee_flexion_deg)?,
        propulsive_impulse_n_s: per(&|s| s.propulsive_impulse_n_s)?,
        theta_f_deg: per(&|s| s.theta_f_rad.to_degrees())?,
        i_epo_n_s: per(&i_epo)?,
        i_epo_bw_s: per(&|s| i_epo(s) / bw)?,
        strides_used: count(false),
        strides_rejected: count(true),
    })
}
