//! Strides and gait cycles: segmentation per side, rejection rules, time normalisation.
//!
//! A stride of a side runs from one heel strike of that side to the next (docs/conventions.md).
//! Heel strikes are the starts of the complete contacts on that side's plate. The interval
//! between two consecutive ones is **rejected**, and counted as `round(duration / median
//! stride)` strides (at least 1), when:
//!
//! 1. its own stance is a cross-over contact (the plate carried both feet), or it is longer
//!    than `crossover_stance_ratio` × the median stride (a heel strike is missing because the
//!    foot landed on the other belt) — reason [`RejectReason::Crossover`];
//! 2. the other side does not strike exactly once inside it — [`RejectReason::Alternation`];
//! 3. its duration is an outlier: |T − median| > max(4 · 1.4826 · MAD, 0.1 · median) —
//!    [`RejectReason::Outlier`].
//!
//! With a cross-over stance C, these rules reject exactly the strides whose closed interval
//! [heel strike, next heel strike] intersects C (two on each side for one cross-over), which is
//! the definition the sample data's truth uses.

use crate::events::{Contact, EventSettings, median};
use gaitlab_ingest::trial::{Side, TimeBase};
use serde::Serialize;

/// Points of a time-normalised cycle (0, 1, …, 100 %).
pub const CYCLE_POINTS: usize = 101;

/// Why a stride was not used.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RejectReason {
    Crossover,
    Alternation,
    Outlier,
}

/// One used stride of one side, with the events inside it (all times in s).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Stride {
    pub side: Side,
    pub heel_strike_s: f64,
    pub next_heel_strike_s: f64,
    /// End of this side's stance.
    pub toe_off_s: f64,
    /// The other side's toe-off that ends initial double support.
    pub other_toe_off_s: f64,
    /// The other side's heel strike inside the stride.
    pub other_heel_strike_s: f64,
    /// The own contact (index into the contact list given to [`segment`]).
    pub contact: usize,
    /// The other side's contact that starts inside the stride.
    pub other_contact: usize,
    /// Time both feet are loaded within the stride, s.
    pub double_support_s: f64,
}

impl Stride {
    pub fn duration_s(&self) -> f64 {
        self.next_heel_strike_s - self.heel_strike_s
    }
    pub fn stance_s(&self) -> f64 {
        self.toe_off_s - self.heel_strike_s
    }
}

/// A rejected interval and how many strides it stands for.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Rejected {
    pub side: Side,
    pub start_s: f64,
    pub end_s: f64,
    pub strides: usize,
    pub reason: RejectReason,
}

/// The strides of one side.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct StrideSet {
    pub used: Vec<Stride>,
    pub rejected: Vec<Rejected>,
}

impl StrideSet {
    pub fn rejected_count(&self) -> usize {
        self.rejected.iter().map(|r| r.strides).sum()
    }
}

/// Length of the overlap of [a0, a1] and [b0, b1].
fn overlap(a0: f64, a1: f64, b0: f64, b1: f64) -> f64 {
    (a1.min(b1) - a0.max(b0)).max(0.0)
}

/// Segments the strides of `side` from all contacts of the trial (both plates, any order).
pub fn segment(contacts: &[Contact], side: Side, s: &EventSettings) -> StrideSet {
    let mut own: Vec<usize> = (0..contacts.len())
        .filter(|&i| contacts[i].plate_side == side && !contacts[i].starts_cut)
        .collect();
    own.sort_by(|&a, &b| contacts[a].start_s.total_cmp(&contacts[b].start_s));
    let mut other: Vec<usize> = (0..contacts.len())
        .filter(|&i| contacts[i].plate_side == side.other())
        .collect();
    other.sort_by(|&a, &b| contacts[a].start_s.total_cmp(&contacts[b].start_s));

    let durations: Vec<f64> = own
        .windows(2)
        .map(|w| contacts[w[1]].start_s - contacts[w[0]].start_s)
        .collect();
    let mut out = StrideSet::default();
    let Some(med) = median(&durations) else {
        return out;
    };
    let deviations: Vec<f64> = durations.iter().map(|d| (d - med).abs()).collect();
    let mad = median(&deviations).unwrap_or(0.0);
    let outlier_limit = (4.0 * 1.4826 * mad).max(0.1 * med);

    for (w, &dur) in own.windows(2).zip(&durations) {
        let (k, next) = (w[0], w[1]);
        let c = &contacts[k];
        let (hs, hs_next) = (c.start_s, contacts[next].start_s);
        let reject = |reason| Rejected {
            side,
            start_s: hs,
            end_s: hs_next,
            strides: ((dur / med).round() as usize).max(1),
            reason,
        };
        if c.crossover || dur > s.crossover_stance_ratio * med {
            out.rejected.push(reject(RejectReason::Crossover));
            continue;
        }
        let strikes: Vec<usize> = other
            .iter()
            .copied()
            .filter(|&o| {
                contacts[o].start_s > hs && contacts[o].start_s < hs_next && !contacts[o].starts_cut
            })
            .collect();
        // The other foot's stance that was loaded at this heel strike ends initial double support.
        let prior = other
            .iter()
            .copied()
            .find(|&o| contacts[o].start_s < hs && contacts[o].end_s > hs);
        let (Some(prior), [strike]) = (prior, strikes.as_slice()) else {
            out.rejected.push(reject(RejectReason::Alternation));
            continue;
        };
        if c.ends_cut {
            // The own toe-off is not in the recording.
            out.rejected.push(reject(RejectReason::Alternation));
            continue;
        }
        if (dur - med).abs() > outlier_limit {
            out.rejected.push(reject(RejectReason::Outlier));
            continue;
        }
        let o1 = &contacts[prior];
        let o2 = &contacts[*strike];
        let double_support_s = overlap(hs, hs_next, o1.start_s, o1.end_s.min(c.end_s))
            + overlap(c.start_s, c.end_s.min(hs_next), o2.start_s, o2.end_s);
        out.used.push(Stride {
            side,
            heel_strike_s: hs,
            next_heel_strike_s: hs_next,
            toe_off_s: c.end_s,
            other_toe_off_s: o1.end_s,
            other_heel_strike_s: o2.start_s,
            contact: k,
            other_contact: *strike,
            double_support_s,
        });
    }
    out
}

/// `signal` (sampled on `time`) at `t`, linearly interpolated; NaN outside the recording or
/// next to a gap.
pub fn sample_at(signal: &[f64], time: &TimeBase, t: f64) -> f64 {
    sample_with(signal.len(), time, t, |i| signal[i])
}

/// [`sample_at`] for a signal of `len` samples read through `get` (e.g. one component of a
/// marker trajectory, without copying it out).
pub fn sample_with(len: usize, time: &TimeBase, t: f64, get: impl Fn(usize) -> f64) -> f64 {
    let x = (t - time.first_time_s) * time.rate_hz;
    // NaN x (a NaN time) fails the comparison and returns NaN too.
    if x.is_nan() || x < 0.0 || len == 0 {
        return f64::NAN;
    }
    let i = x.floor() as usize;
    if i + 1 >= len {
        return if i + 1 == len && (x - i as f64) < 1e-9 {
            get(i)
        } else {
            f64::NAN
        };
    }
    let f = x - i as f64;
    get(i) + f * (get(i + 1) - get(i))
}

/// `signal` over [start_s, end_s] resampled to [`CYCLE_POINTS`] points (0–100 %).
pub fn normalise(signal: &[f64], time: &TimeBase, start_s: f64, end_s: f64) -> [f64; CYCLE_POINTS] {
    let mut out = [0.0; CYCLE_POINTS];
    for (j, o) in out.iter_mut().enumerate() {
        *o = sample_at(
            signal,
            time,
            start_s + (end_s - start_s) * j as f64 / (CYCLE_POINTS - 1) as f64,
        );
    }
    out
}

/// Point-wise mean and sample SD (n − 1) of normalised cycles, over the cycles finite at that
/// point; NaN where fewer than one (mean) or two (SD) are.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MeanCycle {
    pub mean: Vec<f64>,
    pub sd: Vec<f64>,
    pub n: Vec<usize>,
}

pub fn mean_cycle(cycles: &[[f64; CYCLE_POINTS]]) -> MeanCycle {
    let mut m = MeanCycle {
        mean: vec![f64::NAN; CYCLE_POINTS],
        sd: vec![f64::NAN; CYCLE_POINTS],
        n: vec![0; CYCLE_POINTS],
    };
    for j in 0..CYCLE_POINTS {
        let vals: Vec<f64> = cycles
            .iter()
            .map(|c| c[j])
            .filter(|x| x.is_finite())
            .collect();
        m.n[j] = vals.len();
        if vals.is_empty() {
            continue;
        }
        let mean = vals.iter().sum::<f64>() / vals.len() as f64;
        m.mean[j] = mean;
        if vals.len() >= 2 {
            m.sd[j] = (vals.iter().map(|v| (v - mean).powi(2)).sum::<f64>()
                / (vals.len() - 1) as f64)
                .sqrt();
        }
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    fn contact(plate_side: Side, start_s: f64, end_s: f64) -> Contact {
        Contact {
            plate: if plate_side == Side::Left { 0 } else { 1 },
            plate_side,
            start_s,
            end_s,
            start_index: 0,
            end_index: 0,
            starts_cut: false,
            ends_cut: false,
            crossover: false,
        }
    }

    /// Symmetric walking: stride 1.0 s, stance 0.6 s, right strikes half a stride after left.
    fn walking(strides: usize) -> Vec<Contact> {
        let mut c = Vec::new();
        for k in 0..strides {
            let t = k as f64;
            c.push(contact(Side::Left, t, t + 0.6));
            c.push(contact(Side::Right, t + 0.5, t + 1.1));
        }
        c
    }

    #[test]
    fn steady_walking_gives_every_stride_and_its_double_support() {
        let c = walking(8);
        let s = segment(&c, Side::Left, &EventSettings::default());
        // 8 left strikes → 7 strides; the first lacks a prior right stance, so it is rejected
        // for alternation.
        assert_eq!(s.used.len(), 6, "{s:?}");
        assert_eq!(s.rejected_count(), 1);
        let st = s.used[0];
        assert!((st.duration_s() - 1.0).abs() < 1e-12 && (st.stance_s() - 0.6).abs() < 1e-12);
        // Initial DS 0.1 s (right toe-off at +0.1) and terminal DS 0.1 s (right strike at +0.5,
        // left toe-off at +0.6): 20 % of the stride.
        assert!(
            (st.double_support_s - 0.2).abs() < 1e-12,
            "{}",
            st.double_support_s
        );
    }

    #[test]
    fn one_crossover_rejects_two_strides_per_side() {
        // The left foot's stance at t = 4 lands on the right belt: the right plate carries
        // right (3.5–4.1), left (4.0–4.6) and right (4.5–5.1) as one contact.
        let mut c: Vec<Contact> = walking(9)
            .into_iter()
            .filter(|x| !(x.plate_side == Side::Left && x.start_s == 4.0))
            .collect();
        c.retain(|x| !(x.plate_side == Side::Right && (x.start_s == 3.5 || x.start_s == 4.5)));
        let mut merged = contact(Side::Right, 3.5, 5.1);
        merged.crossover = true;
        c.push(merged);
        let l = segment(&c, Side::Left, &EventSettings::default());
        let r = segment(&c, Side::Right, &EventSettings::default());
        // Left: strikes 0..8 without 4: the 3→5 interval is two strides, rejected.
        let lx: Vec<_> = l
            .rejected
            .iter()
            .filter(|x| x.reason == RejectReason::Crossover)
            .collect();
        assert_eq!(lx.len(), 1);
        assert_eq!((lx[0].start_s, lx[0].end_s, lx[0].strides), (3.0, 5.0, 2));
        // Right: the merged contact's stride 3.5→5.5 is two strides; 2.5→3.5 stays used.
        let rx: Vec<_> = r
            .rejected
            .iter()
            .filter(|x| x.reason == RejectReason::Crossover)
            .collect();
        assert_eq!(rx.len(), 1);
        assert_eq!((rx[0].start_s, rx[0].end_s, rx[0].strides), (3.5, 5.5, 2));
        assert!(r.used.iter().any(|s| s.heel_strike_s == 2.5));
        // Left stride 5→6 follows the cross-over: the merged contact's end is the right foot's
        // real toe-off, so its initial double support is known and the stride is used.
        let after = l
            .used
            .iter()
            .find(|s| s.heel_strike_s == 5.0)
            .expect("5→6 used");
        assert!((after.other_toe_off_s - 5.1).abs() < 1e-12);
        assert_eq!(
            l.rejected_count(),
            3,
            "the first stride (no prior right stance) + two"
        );
    }

    #[test]
    fn normalisation_hits_the_events_and_interpolates() {
        let tb = TimeBase {
            rate_hz: 100.0,
            first_time_s: 1.0,
        };
        let ramp: Vec<f64> = (0..300).map(|i| tb.time_s(i) * 2.0).collect();
        let n = normalise(&ramp, &tb, 1.234, 2.234);
        assert!(
            (n[0] - 2.468).abs() < 1e-12
                && (n[100] - 4.468).abs() < 1e-12
                && (n[50] - 3.468).abs() < 1e-12
        );
        assert!(
            normalise(&ramp, &tb, 0.5, 1.5)[0].is_nan(),
            "before the recording is NaN"
        );
        let m = mean_cycle(&[n, n.map(|x| x + 2.0)]);
        assert!(
            (m.mean[0] - 3.468).abs() < 1e-12
                && (m.sd[0] - 2f64.sqrt()).abs() < 1e-12
                && m.n[0] == 2
        );
    }
}
