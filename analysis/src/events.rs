//! Gait events from the force plates: foot contacts, heel strikes and toe-offs, cross-overs.
//!
//! A contact is an interval where a plate's vertical ground reaction is at or above the
//! threshold (default 20 N, [`gaitlab_ingest::forceplate::DEFAULT_FORCE_THRESHOLD_N`]). Noise
//! near the threshold is handled by hysteresis: the state only changes once the signal has
//! passed `threshold ± hysteresis`, and the event time is then the crossing of the threshold
//! itself (linear interpolation between samples), so the hysteresis removes chatter without
//! biasing the times. Contacts shorter than `min_stance_s` are dropped as spikes; gaps shorter
//! than `min_swing_s` are closed.
//!
//! On a split-belt treadmill each plate lies under one belt, so a plate's contacts are its
//! side's foot — unless a foot lands on the wrong belt (a cross-over). Then one plate carries
//! both feet: its contact runs on through the other foot's stance (much longer than a normal
//! stance), while the other plate misses a stance (a much longer swing). Such contacts are
//! flagged, and every stride whose heel-strike-to-heel-strike interval touches one is excluded
//! and counted (rule in [`crate::strides`]).

use gaitlab_ingest::forceplate::DEFAULT_FORCE_THRESHOLD_N;
use gaitlab_ingest::trial::{Side, TimeBase};
use serde::Serialize;

/// Settings of contact detection (documented defaults).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct EventSettings {
    /// Vertical force at which a contact starts and ends, N.
    pub threshold_n: f64,
    /// The signal must pass `threshold ± hysteresis_n` before the state changes, N.
    pub hysteresis_n: f64,
    /// Contacts shorter than this are spikes, not steps, s.
    pub min_stance_s: f64,
    /// Unloaded gaps shorter than this are closed (one contact), s.
    pub min_swing_s: f64,
    /// A contact longer than this multiple of the median stance carries both feet.
    pub crossover_stance_ratio: f64,
}

impl Default for EventSettings {
    fn default() -> Self {
        EventSettings {
            threshold_n: DEFAULT_FORCE_THRESHOLD_N,
            hysteresis_n: 5.0,
            min_stance_s: 0.2,
            min_swing_s: 0.1,
            crossover_stance_ratio: 1.5,
        }
    }
}

/// One loaded interval of one plate.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Contact {
    /// Index of the plate (or resolved reaction stream) in the trial.
    pub plate: usize,
    /// The side whose belt the plate lies under.
    pub plate_side: Side,
    /// Threshold crossing upward, s.
    pub start_s: f64,
    /// Threshold crossing downward, s; for a contact still loaded at the end of the
    /// recording, the last sample's time.
    pub end_s: f64,
    /// First sample at or above the threshold.
    pub start_index: usize,
    /// One past the last loaded sample.
    pub end_index: usize,
    /// Loaded at the first sample: the true heel strike is not in the recording.
    pub starts_cut: bool,
    /// Loaded at the last sample: the true toe-off is not in the recording.
    pub ends_cut: bool,
    /// This contact carries both feet (a cross-over step onto this belt).
    pub crossover: bool,
}

impl Contact {
    pub fn duration_s(&self) -> f64 {
        self.end_s - self.start_s
    }
}

/// Time at which the segment between samples `i − 1` and `i` crosses `level`.
fn crossing_time(f: &[f64], time: &TimeBase, i: usize, level: f64) -> f64 {
    let (a, b) = (f[i - 1], f[i]);
    if !a.is_finite() || !b.is_finite() {
        // Next to a dropout the crossing cannot be interpolated: take the loaded sample.
        return time.time_s(i);
    }
    let frac = if b != a {
        ((level - a) / (b - a)).clamp(0.0, 1.0)
    } else {
        0.5
    };
    time.time_s(i - 1) + frac * time.dt_s()
}

/// Loaded intervals of one vertical-force signal (N). NaN samples count as unloaded (a plate
/// dropout is never taken for a step).
pub fn detect_contacts(
    vertical_n: &[f64],
    time: &TimeBase,
    plate: usize,
    plate_side: Side,
    s: &EventSettings,
) -> Vec<Contact> {
    let thr = s.threshold_n;
    let (high, low) = (thr + s.hysteresis_n, thr - s.hysteresis_n);
    let n = vertical_n.len();
    let mut raw: Vec<(usize, usize)> = Vec::new(); // [start, end) sample indices
    if n == 0 {
        return Vec::new();
    }
    let v = |i: usize| {
        if vertical_n[i].is_nan() {
            f64::NEG_INFINITY
        } else {
            vertical_n[i]
        }
    };
    let mut loaded = v(0) >= thr;
    // The last sample at which the signal crossed the threshold in the pending direction.
    let mut last_cross: usize = 0;
    let mut start: usize = 0;
    for i in 1..n {
        let (a, b) = (v(i - 1), v(i));
        if !loaded {
            if a < thr && b >= thr {
                last_cross = i;
            }
            if b >= high {
                loaded = true;
                start = if last_cross > 0 && v(last_cross) >= thr {
                    last_cross
                } else {
                    i
                };
            }
        } else {
            if a >= thr && b < thr {
                last_cross = i;
            }
            if b <= low {
                loaded = false;
                let end = if last_cross > start { last_cross } else { i };
                raw.push((start, end));
            }
        }
    }
    if loaded {
        raw.push((start, n));
    }

    let to_contact = |(a, b): (usize, usize)| Contact {
        plate,
        plate_side,
        start_s: if a == 0 {
            time.time_s(0)
        } else {
            crossing_time(vertical_n, time, a, thr)
        },
        end_s: if b >= n {
            time.time_s(n - 1)
        } else {
            crossing_time(vertical_n, time, b, thr)
        },
        start_index: a,
        end_index: b.min(n),
        starts_cut: a == 0,
        ends_cut: b >= n,
        crossover: false,
    };
    let mut contacts: Vec<Contact> = Vec::new();
    for c in raw.into_iter().map(to_contact) {
        match contacts.last_mut() {
            Some(prev) if c.start_s - prev.end_s < s.min_swing_s => {
                prev.end_s = c.end_s;
                prev.end_index = c.end_index;
                prev.ends_cut = c.ends_cut;
            }
            _ => contacts.push(c),
        }
    }
    contacts.retain(|c| c.duration_s() >= s.min_stance_s || c.starts_cut || c.ends_cut);
    contacts
}

/// The median of the finite values (NaN skipped); `None` when there are none.
pub(crate) fn median(v: &[f64]) -> Option<f64> {
    let mut v: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    Some(if v.len() % 2 == 1 {
        v[m]
    } else {
        0.5 * (v[m - 1] + v[m])
    })
}

/// The median duration of the complete (uncut) contacts.
pub fn median_stance_s(contacts: &[Contact]) -> Option<f64> {
    median(
        &contacts
            .iter()
            .filter(|c| !c.starts_cut && !c.ends_cut)
            .map(Contact::duration_s)
            .collect::<Vec<_>>(),
    )
}

/// Flags contacts that carry both feet: longer than `crossover_stance_ratio` × the median
/// stance over all plates. Returns how many were flagged.
pub fn flag_crossovers(contacts: &mut [Contact], s: &EventSettings) -> usize {
    let Some(med) = median_stance_s(contacts) else {
        return 0;
    };
    let mut n = 0;
    for c in contacts.iter_mut() {
        // A cut contact is only judged on what was recorded of it.
        if c.duration_s() > s.crossover_stance_ratio * med {
            c.crossover = true;
            n += 1;
        }
    }
    n
}

#[cfg(test)]
mod tests {
    use super::*;

    const TB: TimeBase = TimeBase {
        rate_hz: 1000.0,
        first_time_s: 2.0,
    };

    /// Steps: a half-sine load of 800 N between the given times, sampled at 1 kHz.
    fn steps(intervals: &[(f64, f64)], duration_s: f64, noise_n: f64) -> Vec<f64> {
        let n = (duration_s * TB.rate_hz) as usize;
        (0..n)
            .map(|i| {
                let t = TB.time_s(i);
                let mut f = 0.0;
                for &(a, b) in intervals {
                    if t > a && t < b {
                        f += 800.0 * (std::f64::consts::PI * (t - a) / (b - a)).sin();
                    }
                }
                // A deterministic ±noise "chatter" around the threshold.
                f + noise_n * if i % 2 == 0 { 1.0 } else { -1.0 }
            })
            .collect()
    }

    /// Time at which a half-sine of amplitude 800 N over [a, b] first reaches 20 N.
    fn t20(a: f64, b: f64) -> f64 {
        a + (b - a) * (20.0f64 / 800.0).asin() / std::f64::consts::PI
    }

    #[test]
    fn contact_times_are_the_threshold_crossings() {
        let f = steps(&[(2.3, 2.9), (3.4, 4.0)], 2.5, 0.0);
        let c = detect_contacts(&f, &TB, 0, Side::Left, &EventSettings::default());
        assert_eq!(c.len(), 2);
        // Linear interpolation of a sine sampled at 1 kHz near its 20 N crossing: error far
        // below 1e-5 s (the curvature there is tiny).
        assert!(
            (c[0].start_s - t20(2.3, 2.9)).abs() < 1e-5,
            "{}",
            c[0].start_s
        );
        assert!((c[0].end_s - (2.9 - (t20(2.3, 2.9) - 2.3))).abs() < 1e-5);
        assert!((c[1].start_s - t20(3.4, 4.0)).abs() < 1e-5);
        assert!(!c[0].starts_cut && !c[1].ends_cut && !c[0].crossover);
    }

    #[test]
    fn chatter_at_the_threshold_does_not_split_or_shift_contacts() {
        // ±4 N alternating noise is inside the 5 N hysteresis band.
        let f = steps(&[(2.3, 2.9), (3.4, 4.0)], 2.5, 4.0);
        let c = detect_contacts(&f, &TB, 0, Side::Right, &EventSettings::default());
        assert_eq!(c.len(), 2, "{c:?}");
        // The crossing found is the last one before the signal clears 25 N: within the few
        // samples where the 800 N sine ± 4 N straddles 20 N (slope ≈ 4.2 N/ms → ≈ 2 ms).
        assert!(
            (c[0].start_s - t20(2.3, 2.9)).abs() < 2.5e-3,
            "{}",
            c[0].start_s
        );
    }

    #[test]
    fn spikes_are_dropped_and_short_gaps_closed() {
        let f = steps(&[(2.3, 2.9), (2.95, 3.5), (3.8, 3.85)], 2.5, 0.0);
        let c = detect_contacts(&f, &TB, 0, Side::Left, &EventSettings::default());
        assert_eq!(
            c.len(),
            1,
            "gap of 0.05 s closed, 0.05 s spike dropped: {c:?}"
        );
        assert!((c[0].end_s - (3.5 - (t20(2.95, 3.5) - 2.95))).abs() < 1e-5);
    }

    #[test]
    fn recordings_that_start_or_end_loaded_are_marked_cut() {
        let f = steps(&[(1.8, 2.4), (4.0, 4.8)], 2.5, 0.0);
        let c = detect_contacts(&f, &TB, 1, Side::Left, &EventSettings::default());
        assert_eq!(c.len(), 2);
        assert!(c[0].starts_cut && c[0].start_s == 2.0);
        assert!(c[1].ends_cut && (c[1].end_s - TB.time_s(2499)).abs() < 1e-12);
    }

    #[test]
    fn nan_dropouts_are_unloaded() {
        let mut f = steps(&[(2.3, 2.9)], 1.0, 0.0);
        for x in &mut f[500..520] {
            *x = f64::NAN;
        }
        let c = detect_contacts(&f, &TB, 0, Side::Left, &EventSettings::default());
        // The 20 ms dropout inside the stance splits nothing (gap < min swing) but never
        // invents load.
        assert_eq!(c.len(), 1);
    }

    #[test]
    fn a_merged_contact_is_flagged_as_crossover() {
        let f = steps(
            &[(2.0, 2.6), (3.1, 3.7), (3.6, 4.2), (4.1, 4.7), (5.2, 5.8)],
            4.0,
            0.0,
        );
        let mut c = detect_contacts(&f, &TB, 0, Side::Left, &EventSettings::default());
        // Three overlapping stances (3.1–4.7 s) load the plate without a break.
        assert_eq!(c.len(), 3, "{c:?}");
        assert_eq!(flag_crossovers(&mut c, &EventSettings::default()), 1);
        assert!(c[1].crossover && !c[0].crossover && !c[2].crossover);
    }
}

/// Kinematic gait events (Zeni, Richards & Higginson 2008) for trials without usable plates:
/// heel strike at each maximum of the heel's position relative to the pelvis along the
/// progression direction, toe-off at each minimum of the toe's. The progression direction is
/// found from the data: the horizontal axis (lab x or z) along which the heel–pelvis distance
/// oscillates most, signed so that the foot moves backward relative to the pelvis for most of
/// the time (stance, at belt speed, lasts longer than swing).
pub fn kinematic_contacts(
    heel_m: &[[f64; 3]],
    toe_m: &[[f64; 3]],
    pelvis_m: &[[f64; 3]],
    time: &TimeBase,
    side: Side,
    s: &EventSettings,
) -> Vec<Contact> {
    let n = heel_m.len().min(toe_m.len()).min(pelvis_m.len());
    let rel = |m: &[[f64; 3]], k: usize| -> Vec<f64> {
        (0..n).map(|i| m[i][k] - pelvis_m[i][k]).collect()
    };
    let spread = |v: &[f64]| {
        let f: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
        f.iter().copied().fold(f64::NEG_INFINITY, f64::max)
            - f.iter().copied().fold(f64::INFINITY, f64::min)
    };
    let axis = if spread(&rel(heel_m, 0)) >= spread(&rel(heel_m, 2)) {
        0
    } else {
        2
    };
    let heel = rel(heel_m, axis);
    let mut vel: Vec<f64> = heel
        .windows(2)
        .map(|w| w[1] - w[0])
        .filter(|d| d.is_finite())
        .collect();
    vel.sort_by(f64::total_cmp);
    let sign = if vel.get(vel.len() / 2).copied().unwrap_or(-1.0) <= 0.0 {
        1.0
    } else {
        -1.0
    };
    let heel: Vec<f64> = heel.iter().map(|x| sign * x).collect();
    let toe: Vec<f64> = rel(toe_m, axis).iter().map(|x| sign * x).collect();
    // Extrema at least half a minimal stance apart: a window of ±min_stance/2.
    let half = ((0.5 * s.min_stance_s * time.rate_hz).round() as usize).max(1);
    let extrema = |v: &[f64], max: bool| -> Vec<usize> {
        (half..n.saturating_sub(half))
            .filter(|&i| {
                let x = v[i];
                x.is_finite()
                    && (i - half..=i + half).all(|j| {
                        j == i || (v[j].is_finite() && if max { v[j] < x } else { v[j] > x })
                    })
            })
            .collect()
    };
    let strikes = extrema(&heel, true);
    let offs = extrema(&toe, false);
    let mut out = Vec::new();
    for &hs in &strikes {
        // The stance ends at the first toe-off after the strike, before the next strike.
        let next_hs = strikes.iter().copied().find(|&x| x > hs).unwrap_or(n);
        if let Some(&to) = offs.iter().find(|&&to| to > hs && to < next_hs) {
            out.push(Contact {
                plate: usize::MAX,
                plate_side: side,
                start_s: time.time_s(hs),
                end_s: time.time_s(to),
                start_index: hs,
                end_index: to,
                starts_cut: false,
                ends_cut: false,
                crossover: false,
            });
        }
    }
    out
}

#[cfg(test)]
mod kinematic_tests {
    use super::*;

    #[test]
    fn zeni_events_on_a_treadmill_gait_walking_along_minus_z() {
        // Progression along −z (a lab whose axes were not mapped): heel relative to pelvis
        // oscillates ±0.3 m with period 1.1 s; stance 60 % (slow backward), swing 40 % (fast).
        let tb = TimeBase {
            rate_hz: 100.0,
            first_time_s: 0.0,
        };
        let period = 1.1;
        let n = 800;
        let pos = |t: f64| {
            let ph = (t / period).fract();
            // Forward-most (+0.3) at ph = 0 (heel strike), back-most (−0.3) at ph = 0.6 (toe-off).
            if ph < 0.6 {
                0.3 - 0.6 * ph / 0.6
            } else {
                -0.3 + 0.6 * (ph - 0.6) / 0.4
            }
        };
        let heel: Vec<[f64; 3]> = (0..n).map(|i| [0.0, 0.05, -pos(tb.time_s(i))]).collect();
        let toe: Vec<[f64; 3]> = (0..n)
            .map(|i| [0.0, 0.05, -pos(tb.time_s(i)) - 0.2])
            .collect();
        let pelvis = vec![[0.0, 1.0, 0.0]; n];
        let c = kinematic_contacts(
            &heel,
            &toe,
            &pelvis,
            &tb,
            Side::Right,
            &EventSettings::default(),
        );
        assert!(c.len() >= 6, "{c:?}");
        for k in &c {
            let ph = (k.start_s / period).fract();
            assert!(ph.min(1.0 - ph) < 0.011, "heel strike at phase {ph}");
            assert!(
                (k.duration_s() - 0.66).abs() < 0.011,
                "stance {}",
                k.duration_s()
            );
        }
    }
}
