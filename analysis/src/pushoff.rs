//! Push-off: the propulsive impulse of a stance, I_EPO (thesis eq. 63) and the PA trial's
//! visual target (thesis §3.1).
//!
//! The propulsive phase runs from the stance's last braking → propulsion zero crossing of the
//! anterior–posterior GRF (+x, forward on the body) to toe-off (the 20 N crossing of the
//! vertical GRF). Its impulse is the trapezoidal integral of the AP GRF over that interval,
//! with the partial first and last sample intervals interpolated linearly.
//! I_EPO = impulse · sin(−θ_f): the projection on the trailing limb, θ_f being θ at toe-off
//! (negative at push-off under the lab's right-hand rule, docs/conventions.md).

use gaitlab_ingest::trial::TimeBase;

/// The propulsive phase and impulse of one stance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Propulsion {
    /// Braking → propulsion zero crossing, s.
    pub start_s: f64,
    /// Toe-off, s.
    pub end_s: f64,
    /// ∫ AP GRF dt over the propulsive phase, N·s.
    pub impulse_n_s: f64,
}

/// The propulsive phase of the stance `[start_index, end_index)` whose toe-off is at
/// `toe_off_s`; `None` if the AP force never turns propulsive.
pub fn propulsion(
    ap_grf_n: &[f64],
    time: &TimeBase,
    start_index: usize,
    end_index: usize,
    toe_off_s: f64,
) -> Option<Propulsion> {
    let end = end_index.min(ap_grf_n.len());
    if end < start_index + 2 {
        return None;
    }
    // Last upward zero crossing inside the stance.
    let k = (start_index + 1..end)
        .rev()
        .find(|&k| ap_grf_n[k - 1] <= 0.0 && ap_grf_n[k] > 0.0)?;
    let (a, b) = (ap_grf_n[k - 1], ap_grf_n[k]);
    let t0 = time.time_s(k - 1) + (-a / (b - a)) * time.dt_s();
    // From the crossing (value 0) to sample k, then whole intervals, then to the toe-off time.
    let mut impulse = 0.5 * b * (time.time_s(k) - t0);
    let mut i = k;
    while i + 1 < ap_grf_n.len() && time.time_s(i + 1) <= toe_off_s {
        impulse += 0.5 * (ap_grf_n[i] + ap_grf_n[i + 1]) * time.dt_s();
        i += 1;
    }
    if i + 1 < ap_grf_n.len() && toe_off_s > time.time_s(i) {
        let h = toe_off_s - time.time_s(i);
        let f_end = ap_grf_n[i] + (ap_grf_n[i + 1] - ap_grf_n[i]) * h / time.dt_s();
        impulse += 0.5 * (ap_grf_n[i] + f_end) * h;
    }
    impulse.is_finite().then_some(Propulsion {
        start_s: t0,
        end_s: toe_off_s,
        impulse_n_s: impulse,
    })
}

/// I_EPO = impulse · sin(−θ_f), N·s.
pub fn effective_pushoff_impulse(impulse_n_s: f64, theta_f_rad: f64) -> f64 {
    impulse_n_s * (-theta_f_rad).sin()
}

/// The PA trial's visual target (thesis §3.1): the mean of the `n` (20) largest AP GRF samples
/// of the Baseline trial's push-off side, N; `None` with fewer than `n` finite samples.
pub fn visual_target_n(ap_grf_n: &[f64], n: usize) -> Option<f64> {
    let mut v: Vec<f64> = ap_grf_n.iter().copied().filter(|x| x.is_finite()).collect();
    if v.len() < n || n == 0 {
        return None;
    }
    v.sort_by(|a, b| b.total_cmp(a));
    Some(v[..n].iter().sum::<f64>() / n as f64)
}

/// Number of largest AGRF samples averaged for the PA target (thesis §3.1).
pub const VISUAL_TARGET_SAMPLES: usize = 20;

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn impulse_of_a_sine_propulsion_matches_the_integral() {
        // AP force −100 sin(2πt/T) over a 0.6 s stance: braking for the first half, propulsion
        // for the second; ∫ over the propulsive half = 100·T/π.
        let tb = TimeBase {
            rate_hz: 2000.0,
            first_time_s: 0.0,
        };
        let t_stance = 0.6;
        let n = (t_stance * 2000.0) as usize + 1;
        let f: Vec<f64> = (0..n + 50)
            .map(|i| {
                if i < n {
                    -100.0 * (2.0 * PI * tb.time_s(i) / t_stance).sin()
                } else {
                    0.0
                }
            })
            .collect();
        let p = propulsion(&f, &tb, 0, n, t_stance).unwrap();
        assert!((p.start_s - 0.3).abs() < 1e-9, "{}", p.start_s);
        // Trapezoid error = −h²/12 · [f′] over the interval = (5e-4 s)²/12 · 200·(2π/0.6)
        // ≈ 4.4e-5 N·s (the rule underestimates a concave arch).
        let exact = 100.0 * t_stance / PI;
        let trapezoid_error = (5e-4f64).powi(2) / 12.0 * 200.0 * 2.0 * PI / t_stance;
        assert!(
            (p.impulse_n_s - (exact - trapezoid_error)).abs() < 1e-7,
            "{}",
            p.impulse_n_s
        );
    }

    #[test]
    fn toe_off_between_samples_is_interpolated() {
        let tb = TimeBase {
            rate_hz: 10.0,
            first_time_s: 1.0,
        };
        let f = [-1.0, 1.0, 2.0, 2.0, 0.0];
        // Crossing at 1.05 s; ∫ from 1.05 to 1.25: 0.5·1·0.05 + 0.5·(1+2)·0.1 + 0.5·(2+2)·0.05.
        let p = propulsion(&f, &tb, 0, 5, 1.25).unwrap();
        assert!((p.start_s - 1.05).abs() < 1e-12);
        assert!(
            (p.impulse_n_s - (0.025 + 0.15 + 0.1)).abs() < 1e-12,
            "{}",
            p.impulse_n_s
        );
        assert!(propulsion(&[-1.0, -2.0, -1.0], &tb, 0, 3, 1.2).is_none());
    }

    #[test]
    fn iepo_and_target() {
        assert!((effective_pushoff_impulse(20.0, -(30f64).to_radians()) - 10.0).abs() < 1e-12);
        let v: Vec<f64> = (1..=30).map(f64::from).collect();
        assert_eq!(
            visual_target_n(&v, 20),
            Some((11..=30).sum::<i32>() as f64 / 20.0)
        );
        assert_eq!(visual_target_n(&v[..5], 20), None);
    }
}
