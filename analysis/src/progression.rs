//! θ, the gait-progression angle (thesis §3.4), and the coordination curves built on it.
//!
//! θ is the angle between the vertical and the line from the stance foot's CoP to the
//! stance-side hip, in the sagittal plane, signed by the right-hand rule about the lab's +z
//! (right) axis: `θ = atan2(−(x_hip − x_cop), y_hip − y_cop)`. It is positive early in stance
//! (hip behind the CoP) and decreases through stance; at push-off it is negative.

use crate::strides::sample_at;
use gaitlab_ingest::trial::TimeBase;

/// θ from a CoP and a hip position (lab frame, m), rad.
pub fn theta(cop_m: [f64; 3], hip_m: [f64; 3]) -> f64 {
    (-(hip_m[0] - cop_m[0])).atan2(hip_m[1] - cop_m[1])
}

/// A hip trajectory sampled on its own clock, interpolated at any time.
pub struct Trajectory<'a> {
    pub time: &'a TimeBase,
    pub x_m: &'a [f64],
    pub y_m: &'a [f64],
}

impl Trajectory<'_> {
    pub fn at(&self, t: f64) -> [f64; 3] {
        [sample_at(self.x_m, self.time, t), sample_at(self.y_m, self.time, t), 0.0]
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
    theta_over_stance(cop_m, plate_time, start_index, end_index, hip).last().map(|&(_, th)| th)
}

/// θ at time `t` (CoP interpolated between plate samples).
pub fn theta_at(cop_m: &[[f64; 3]], plate_time: &TimeBase, t: f64, hip: &Trajectory) -> f64 {
    let i = ((t - plate_time.first_time_s) * plate_time.rate_hz).round();
    if !(i >= 0.0) || i as usize >= cop_m.len() {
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
        let tb = TimeBase { rate_hz: 1000.0, first_time_s: 0.0 };
        let mut cop: Vec<[f64; 3]> = (0..100).map(|i| [0.001 * i as f64, 0.0, 0.0]).collect();
        for c in &mut cop[90..] {
            *c = [f64::NAN; 3];
        }
        let (hx, hy) = (vec![0.5; 10], vec![0.9; 10]);
        let htb = TimeBase { rate_hz: 100.0, first_time_s: 0.0 };
        let hip = Trajectory { time: &htb, x_m: &hx, y_m: &hy };
        let th = theta_at_toe_off(&cop, &tb, 10, 100, &hip).unwrap();
        assert!((th - (-(0.5 - 0.089f64)).atan2(0.9)).abs() < 1e-12, "{th}");
        assert_eq!(normalised_phase(0.1, 0.2, -0.2), 0.25);
        assert_eq!(normalised_phase(0.5, 0.2, -0.2), 0.0);
    }
}
