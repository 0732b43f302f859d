//! Metrics of one gait cycle (two steps from AL), in the units of the thesis's Table 2.
//!
//! Conventions (docs/MODEL.md): stance of a leg = cycle time − its swing time; hip flexion =
//! the assisted thigh's angle from the vertical, positive with the knee ahead of the hip (the
//! model has no trunk, so this is the thigh–vertical angle a lab reports for a vertical
//! trunk); knee flexion = φ_shank − φ_thigh. Peaks are over the whole cycle.

use crate::biped::{PhaseName, Sample, StepRecord};
use serde::{Deserialize, Serialize};

/// Peak |u| per joint over the cycle [N m].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PeakTorques {
    /// u1, assisted hip.
    pub hip_assisted_nm: f64,
    /// u2, assisted knee.
    pub knee_assisted_nm: f64,
    /// u3, unassisted hip.
    pub hip_unassisted_nm: f64,
}

impl PeakTorques {
    /// Largest of the three.
    pub fn max(&self) -> f64 {
        self.hip_assisted_nm
            .max(self.knee_assisted_nm)
            .max(self.hip_unassisted_nm)
    }
}

/// Metrics of one cycle.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GaitMetrics {
    /// Hip displacement over the cycle / cycle time [m/s].
    pub speed_m_s: f64,
    /// Mean of the two steps' toe-to-toe distances [m].
    pub step_length_m: f64,
    /// Assisted step (the assisted foot lands ahead) [m].
    pub step_length_assisted_m: f64,
    /// Unassisted step [m].
    pub step_length_unassisted_m: f64,
    /// 2 steps · 60 / cycle time [steps/min].
    pub cadence_steps_min: f64,
    /// Cycle time [s].
    pub cycle_time_s: f64,
    /// Mean of the two legs' stance fractions [% of the cycle].
    pub stance_pct: f64,
    /// Assisted leg's stance [% of the cycle].
    pub stance_pct_assisted: f64,
    /// Unassisted leg's stance [% of the cycle].
    pub stance_pct_unassisted: f64,
    /// Peak assisted hip flexion (thigh from vertical, knee ahead positive) [deg].
    pub peak_hip_deg: f64,
    /// Peak assisted knee flexion [deg].
    pub peak_knee_deg: f64,
    /// Peak torques [N m].
    pub peak_torque: PeakTorques,
    /// Local maxima of the vertical GRF above 0.1 BW prominence during each leg's stance
    /// (a human-like gait has two: the double hump).
    pub vertical_grf_peaks_assisted: usize,
    /// Same for the unassisted leg.
    pub vertical_grf_peaks_unassisted: usize,
}

/// Stance of the assisted and the unassisted leg over the cycle of steps `a` (assisted swing)
/// and `u` [% of the cycle]: the cycle minus the leg's swing (its step without the double
/// stance after it).
pub fn stance_pcts(a: &StepRecord, u: &StepRecord) -> [f64; 2] {
    let t = a.step_time_s + u.step_time_s;
    let swing_a = a.step_time_s - a.double_stance_s;
    let swing_u = u.step_time_s - u.double_stance_s;
    [100.0 * (t - swing_a) / t, 100.0 * (t - swing_u) / t]
}

/// Metrics of the first two steps of a run recorded with samples. `None` when the run has
/// fewer than two steps or no samples.
pub fn cycle_metrics(samples: &[Sample], steps: &[StepRecord]) -> Option<GaitMetrics> {
    let (a, u) = (steps.first()?, steps.get(1)?);
    let cycle: Vec<&Sample> = samples.iter().filter(|s| s.step < 2).collect();
    if cycle.len() < 3 {
        return None;
    }
    let t = a.step_time_s + u.step_time_s;
    let [stance_a, stance_u] = stance_pcts(a, u);
    let dx = a.speed_m_s * a.step_time_s + u.speed_m_s * u.step_time_s;
    let mut m = GaitMetrics {
        speed_m_s: dx / t,
        step_length_m: 0.5 * (a.step_length_m + u.step_length_m),
        step_length_assisted_m: a.step_length_m,
        step_length_unassisted_m: u.step_length_m,
        cadence_steps_min: 120.0 / t,
        cycle_time_s: t,
        stance_pct: 0.5 * (stance_a + stance_u),
        stance_pct_assisted: stance_a,
        stance_pct_unassisted: stance_u,
        peak_torque: PeakTorques {
            hip_assisted_nm: a.peak_u_hip_assisted_nm.max(u.peak_u_hip_assisted_nm),
            knee_assisted_nm: a.peak_u_knee_assisted_nm.max(u.peak_u_knee_assisted_nm),
            hip_unassisted_nm: a.peak_u_hip_unassisted_nm.max(u.peak_u_hip_unassisted_nm),
        },
        ..GaitMetrics::default()
    };
    m.peak_hip_deg = cycle
        .iter()
        .map(|s| -s.phi_thigh_rad)
        .fold(f64::NEG_INFINITY, f64::max)
        .to_degrees();
    m.peak_knee_deg = cycle
        .iter()
        .map(|s| s.phi_shank_rad - s.phi_thigh_rad)
        .fold(f64::NEG_INFINITY, f64::max)
        .to_degrees();
    let stance = |assisted: bool| -> Vec<f64> {
        cycle
            .iter()
            .filter(|s| {
                if assisted {
                    s.phase != PhaseName::AS
                } else {
                    s.phase != PhaseName::US
                }
            })
            .map(|s| {
                if assisted {
                    s.grf_assisted_y_bw
                } else {
                    s.grf_unassisted_y_bw
                }
            })
            .collect()
    };
    m.vertical_grf_peaks_assisted = prominent_peaks(&stance(true), 0.1);
    m.vertical_grf_peaks_unassisted = prominent_peaks(&stance(false), 0.1);
    Some(m)
}

/// The prominence of every local maximum of `y`, in order: its height above the higher of the
/// two minima that separate it from higher ground on either side, as SciPy's
/// `peak_prominences`.
pub fn peak_prominences(y: &[f64]) -> Vec<f64> {
    let n = y.len();
    let mut out = Vec::new();
    for i in 1..n.saturating_sub(1) {
        if !(y[i] > y[i - 1] && y[i] >= y[i + 1]) {
            continue;
        }
        let mut left_min = y[i];
        for j in (0..i).rev() {
            if y[j] > y[i] {
                break;
            }
            left_min = left_min.min(y[j]);
        }
        let mut right_min = y[i];
        for &v in &y[i + 1..] {
            if v > y[i] {
                break;
            }
            right_min = right_min.min(v);
        }
        out.push(y[i] - left_min.max(right_min));
    }
    out
}

/// Number of local maxima whose prominence ([`peak_prominences`]) is at least
/// `min_prominence`.
pub fn prominent_peaks(y: &[f64], min_prominence: f64) -> usize {
    peak_prominences(y)
        .into_iter()
        .filter(|p| *p >= min_prominence)
        .count()
}

/// The second-largest prominence of `y` (0 with fewer than two maxima): for a double-hump
/// vertical GRF, how far the lower hump stands above the valley between the humps.
pub fn second_prominence(y: &[f64]) -> f64 {
    let mut p = peak_prominences(y);
    p.sort_by(|a, b| b.total_cmp(a));
    p.get(1).copied().unwrap_or(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_second_prominence_is_the_lower_hump_above_the_valley() {
        // humps of 1.2 and 1.0 BW (at s = 0.25, 0.75) over a 0.7 BW sine: the valley between
        // the humps is lowest at s = 0.6775, 0.594 BW (Python on the same samples), so the lower
        // hump stands 0.406 BW above it
        let y: Vec<f64> = (0..=400)
            .map(|k| {
                let s = k as f64 / 400.0;
                let bump = |c: f64, h: f64| h * (-((s - c) / 0.1).powi(2)).exp();
                (bump(0.25, 1.2) + bump(0.75, 1.0)).max(0.7 * (std::f64::consts::PI * s).sin())
            })
            .collect();
        let valley = y[100..=300].iter().copied().fold(f64::INFINITY, f64::min);
        let lower_hump = y[200..].iter().copied().fold(f64::NEG_INFINITY, f64::max);
        assert!((second_prominence(&y) - (lower_hump - valley)).abs() < 1e-12);
        assert!((lower_hump - 1.0).abs() < 1e-9 && (valley - 0.593_957).abs() < 1e-6);
        // one hump: no second prominence
        let single: Vec<f64> = (0..=200)
            .map(|k| (std::f64::consts::PI * k as f64 / 200.0).sin())
            .collect();
        assert_eq!(second_prominence(&single), 0.0);
    }

    #[test]
    fn prominence_counts_a_double_hump_and_ignores_ripple() {
        // two humps of 1.2 BW with a 0.8 BW valley, plus 0.01 BW ripple on the valley
        let y: Vec<f64> = (0..=200)
            .map(|k| {
                let s = k as f64 / 200.0;
                let hump = 1.2 * (std::f64::consts::PI * s).sin()
                    - 0.4 * (std::f64::consts::PI * s).sin().powi(8)
                    + 0.01 * (60.0 * s).sin();
                hump.max(0.0)
            })
            .collect();
        assert_eq!(prominent_peaks(&y, 0.1), 2);
        let single: Vec<f64> = (0..=100)
            .map(|k| (std::f64::consts::PI * k as f64 / 100.0).sin())
            .collect();
        assert_eq!(prominent_peaks(&single, 0.1), 1);
    }
}
