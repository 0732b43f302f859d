//! θ, the gait-progression angle (thesis §3.4), and the coordination curves built on it.
//!
//! θ is the angle between the vertical and the line from the stance foot's CoP to the
//! stance-side hip, in the sagittal plane, signed by the right-hand rule about the lab's +z
//! (right) axis: `θ = atan2(−(x_hip − x_cop), y_hip − y_cop)`. It is positive early in stance
//! (hip behind the CoP) and decreases through stance; at push-off it is negative.

use crate::strides::sample_with;
use gaitlab_ingest::trial::TimeBase;

/// θ from a CoP and a hip position (lab frame, m), rad.
pub fn theta(cop_m: [f64; 3], hip_m: [f64; 3]) -> f64 {
    (-(hip_m[0] - cop_m[0])).atan2(hip_m[1] - cop_m[1])
}

/// A hip trajectory sampled on its own clock, interpolated at any time.
pub struct Trajectory<'a> {
    pub time: &'a TimeBase,
    /// Lab-frame positions, m; NaN in gaps.
    pub points_m: &'a [[f64; 3]],
}

impl Trajectory<'_> {
    /// The sagittal position (x, y, 0) at `t`, linearly interpolated; NaN outside or in a gap.
    pub fn at(&self, t: f64) -> [f64; 3] {
        let p = self.points_m;
        let comp = |k: usize| sample_with(p.len(), self.time, t, |i| p[i][k]);
        [comp(0), comp(1), 0.0]
    }
}

/// θ at every plate sample of `[start_index, end_index)` where the CoP is defined: (time s, θ rad).
pub fn theta_over_stance(
    cop_m: &[[f64; 3]],
    plate_time: &TimeBase,
    start_index: usize,
    end_index: usize,
    hip: &Trajectory,
) -> Vec<(f64, f64)> {
    (start_index..end_index.min(cop_m.len()))
        .filter_map(|i| {
            let t = plate_time.time_s(i);
            let th = theta(cop_m[i], hip.at(t));
            th.is_finite().then_some((t, th))
        })
        .collect()
}

/// θ at the last sample of the stance with a defined CoP (the terminal configuration θ_f).
pub fn theta_at_toe_off(
    cop_m: &[[f64; 3]],
    plate_time: &TimeBase,
    start_index: usize,
    end_index: usize,
    hip: &Trajectory,
) -> Option<f64> {
    theta_over_stance(cop_m, plate_time, start_index, end_index, hip)
        .last()
        .map(|&(_, th)| th)
}

/// θ at time `t` (CoP interpolated between plate samples).
pub fn theta_at(cop_m: &[[f64; 3]], plate_time: &TimeBase, t: f64, hip: &Trajectory) -> f64 {
    let i = ((t - plate_time.first_time_s) * plate_time.rate_hz).round();
    if i.is_nan() || i < 0.0 || i as usize >= cop_m.len() {
        return f64::NAN;
    }
    theta(cop_m[i as usize], hip.at(t))
}

/// The phase s ∈ [0, 1] of θ between its values at the start and end of single support,
/// clamped (as the thesis's phase variable is, eq. 52).
pub fn normalised_phase(theta: f64, theta_start: f64, theta_end: f64) -> f64 {
    ((theta - theta_start) / (theta_end - theta_start)).clamp(0.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sign_follows_the_right_hand_rule_about_z() {
        // Hip 0.2 m ahead of the CoP and 0.9 m above: the leg leans forward, θ < 0.
        let th = theta([0.0, 0.0, 0.1], [0.2, 0.9, 0.1]);
        assert!((th - (-(0.2f64).atan2(0.9))).abs() < 1e-15 && th < 0.0);
        // Hip behind the CoP (heel strike): θ > 0.
        assert!(theta([0.3, 0.0, 0.0], [0.0, 0.9, 0.0]) > 0.0);
        assert_eq!(theta([0.0, 0.0, 0.0], [0.0, 1.0, 0.0]), 0.0);
    }

    #[test]
    fn terminal_theta_is_the_last_defined_sample() {
        let tb = TimeBase {
            rate_hz: 1000.0,
            first_time_s: 0.0,
        };
        let mut cop: Vec<[f64; 3]> = (0..100).map(|i| [0.001 * i as f64, 0.0, 0.0]).collect();
        for c in &mut cop[90..] {
            *c = [f64::NAN; 3];
        }
        let hip_m = vec![[0.5, 0.9, 0.0]; 10];
        let htb = TimeBase {
            rate_hz: 100.0,
            first_time_s: 0.0,
        };
        let hip = Trajectory {
            time: &htb,
            points_m: &hip_m,
        };
        let th = theta_at_toe_off(&cop, &tb, 10, 100, &hip).unwrap();
        assert!((th - (-(0.5 - 0.089f64)).atan2(0.9)).abs() < 1e-12, "{th}");
        assert_eq!(normalised_phase(0.1, 0.2, -0.2), 0.25);
        assert_eq!(normalised_phase(0.5, 0.2, -0.2), 0.0);
    }
}

/// Points of a coordination curve over s ∈ [0, 1].
pub const COORDINATION_POINTS: usize = 51;

/// The thesis's coordination curves (Figure 14): the assisted side's hip and knee angles
/// against the unassisted stance leg's θ, normalised to s ∈ [0, 1] over the unassisted single
/// support (the assisted swing), averaged over strides.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct CoordinationCurve {
    pub s: Vec<f64>,
    pub hip_flexion_deg: Vec<f64>,
    pub knee_flexion_deg: Vec<f64>,
    pub strides: usize,
}

/// One stride's samples (s, hip, knee) resampled onto the uniform s grid by linear
/// interpolation after sorting by s; grid points outside the stride's s range are NaN.
pub fn resample_on_phase(samples: &mut [(f64, f64, f64)]) -> Vec<(f64, f64)> {
    samples.sort_by(|a, b| a.0.total_cmp(&b.0));
    (0..COORDINATION_POINTS)
        .map(|j| {
            let s = j as f64 / (COORDINATION_POINTS - 1) as f64;
            let k = samples.partition_point(|p| p.0 < s);
            let pick = |f: fn(&(f64, f64, f64)) -> f64| -> f64 {
                if k < samples.len() && samples[k].0 == s {
                    return f(&samples[k]);
                }
                if k == 0 || k >= samples.len() {
                    return f64::NAN;
                }
                let (a, b) = (&samples[k - 1], &samples[k]);
                let w = (s - a.0) / (b.0 - a.0);
                f(a) + w * (f(b) - f(a))
            };
            (pick(|p| p.1), pick(|p| p.2))
        })
        .collect()
}

/// Similarity of two coordination curves: RMS difference and Pearson r of hip and of knee,
/// over the points where both are defined.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct CurveSimilarity {
    pub hip_rms_deg: Option<f64>,
    pub knee_rms_deg: Option<f64>,
    pub hip_r: Option<f64>,
    pub knee_r: Option<f64>,
}

pub fn similarity(a: &CoordinationCurve, b: &CoordinationCurve) -> CurveSimilarity {
    let one = |x: &[f64], y: &[f64]| {
        let (xs, ys): (Vec<f64>, Vec<f64>) = x
            .iter()
            .zip(y)
            .filter(|(p, q)| p.is_finite() && q.is_finite())
            .map(|(p, q)| (*p, *q))
            .unzip();
        if xs.is_empty() {
            return (None, None);
        }
        let rms = (xs
            .iter()
            .zip(&ys)
            .map(|(p, q)| (p - q).powi(2))
            .sum::<f64>()
            / xs.len() as f64)
            .sqrt();
        (Some(rms), crate::stats::pearson(&xs, &ys).ok().map(|c| c.r))
    };
    let (hip_rms_deg, hip_r) = one(&a.hip_flexion_deg, &b.hip_flexion_deg);
    let (knee_rms_deg, knee_r) = one(&a.knee_flexion_deg, &b.knee_flexion_deg);
    CurveSimilarity {
        hip_rms_deg,
        knee_rms_deg,
        hip_r,
        knee_r,
    }
}

#[cfg(test)]
mod coordination_tests {
    use super::*;

    #[test]
    fn phase_resampling_interpolates_and_leaves_uncovered_points_nan() {
        // hip = 10 + 20 s, knee = 5 s², samples from s = 0.1 to 0.9 in reverse time order.
        let mut v: Vec<(f64, f64, f64)> = (1..=9)
            .rev()
            .map(|k| {
                let s = k as f64 / 10.0;
                (s, 10.0 + 20.0 * s, 5.0 * s * s)
            })
            .collect();
        let r = resample_on_phase(&mut v);
        assert!(r[0].0.is_nan() && r[50].0.is_nan());
        // s = 0.5 is a sample; s = 0.26 lies between 0.2 and 0.3 (linear in hip: exact).
        assert!((r[25].0 - 20.0).abs() < 1e-12 && (r[25].1 - 1.25).abs() < 1e-12);
        assert!((r[13].0 - (10.0 + 20.0 * 0.26)).abs() < 1e-12);
        let c = CoordinationCurve {
            s: vec![],
            hip_flexion_deg: r.iter().map(|p| p.0).collect(),
            knee_flexion_deg: r.iter().map(|p| p.1).collect(),
            strides: 1,
        };
        let d = CoordinationCurve {
            hip_flexion_deg: c.hip_flexion_deg.iter().map(|h| h + 3.0).collect(),
            ..c.clone()
        };
        let sim = similarity(&c, &d);
        assert!(
            (sim.hip_rms_deg.unwrap() - 3.0).abs() < 1e-12
                && (sim.hip_r.unwrap() - 1.0).abs() < 1e-12
        );
        assert_eq!(sim.knee_rms_deg, Some(0.0));
    }
}

/// Length of the late-stance window the toe-off CoP is extrapolated from, s.
pub const TOE_OFF_COP_WINDOW_S: f64 = 0.02;
/// The vertical load, as a fraction of body weight, above which the CoP is trusted for that
/// extrapolation.
pub const TOE_OFF_COP_MIN_LOAD_BW: f64 = 0.1;

/// The CoP at toe-off, extrapolated from late stance.
///
/// In the last milliseconds before toe-off the load falls through a few tens of newtons, where
/// a CoP computed from filtered forces and moments is unreliable: the zero-lag filter mixes in
/// the heavier load of the preceding ~10 ms (the CoP lags ≈ 1–2 cm behind the toe's motion on
/// a moving belt), and without filtering the noise of the moments divided by a small force
/// dominates. So the CoP at toe-off is taken from a straight line fitted (least squares, x and y
/// against time) through the CoP over the last [`TOE_OFF_COP_WINDOW_S`] of stance during which
/// the load is at least [`TOE_OFF_COP_MIN_LOAD_BW`] × body weight, evaluated at the toe-off
/// time. Late in stance the CoP sits under the toe and moves with the belt, so a line is the
/// right local model. `None` with fewer than 5 such samples.
pub fn cop_at_toe_off(
    cop_m: &[[f64; 3]],
    vertical_n: &[f64],
    time: &TimeBase,
    start_index: usize,
    end_index: usize,
    min_load_n: f64,
    toe_off_s: f64,
) -> Option<[f64; 3]> {
    let end = end_index.min(cop_m.len()).min(vertical_n.len());
    let last = (start_index..end)
        .rev()
        .find(|&i| vertical_n[i] >= min_load_n && cop_m[i][0].is_finite())?;
    let t_last = time.time_s(last);
    let pts: Vec<(f64, [f64; 3])> = (start_index..=last)
        .filter(|&i| {
            time.time_s(i) >= t_last - TOE_OFF_COP_WINDOW_S
                && vertical_n[i] >= min_load_n
                && cop_m[i].iter().all(|x| x.is_finite())
        })
        .map(|i| (time.time_s(i) - t_last, cop_m[i]))
        .collect();
    if pts.len() < 5 {
        return None;
    }
    let n = pts.len() as f64;
    let mt = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let stt = pts.iter().map(|p| (p.0 - mt).powi(2)).sum::<f64>();
    let dt = toe_off_s - t_last - mt;
    let mut out = [0.0; 3];
    for (k, o) in out.iter_mut().enumerate() {
        let m = pts.iter().map(|p| p.1[k]).sum::<f64>() / n;
        let slope = if stt > 0.0 {
            pts.iter().map(|p| (p.0 - mt) * (p.1[k] - m)).sum::<f64>() / stt
        } else {
            0.0
        };
        *o = m + slope * dt;
    }
    Some(out)
}

#[cfg(test)]
mod toe_off_tests {
    use super::*;

    #[test]
    fn a_cop_moving_with_the_belt_is_extrapolated_to_toe_off() {
        // CoP x = 0.1 − 1.5 t (the toe riding a 1.5 m/s belt), load falling linearly from
        // 600 N to 0 at t = 0.4 s; toe-off (20 N) at t = 0.4 − 20/1500.
        let tb = TimeBase {
            rate_hz: 2000.0,
            first_time_s: 0.0,
        };
        let n = 800;
        let fz: Vec<f64> = (0..n)
            .map(|i| (1500.0 * (0.4 - tb.time_s(i))).max(0.0))
            .collect();
        let cop: Vec<[f64; 3]> = (0..n)
            .map(|i| [0.1 - 1.5 * tb.time_s(i), 0.0, 0.2])
            .collect();
        let t_to = 0.4 - 20.0 / 1500.0;
        let c = cop_at_toe_off(&cop, &fz, &tb, 0, n, 60.0, t_to).unwrap();
        assert!(
            (c[0] - (0.1 - 1.5 * t_to)).abs() < 1e-12 && (c[2] - 0.2).abs() < 1e-12,
            "{c:?}"
        );
        assert!(cop_at_toe_off(&cop, &fz, &tb, 0, 3, 60.0, t_to).is_none());
    }
}
