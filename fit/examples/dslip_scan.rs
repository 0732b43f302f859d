//! Development probe: symmetric D-SLIP walking fixed points (k = K N/m, 80 kg, l0 1 m) over the
//! touchdown angle and energy: speed, step, cadence, double support, ρ of the energy-fixed map.
use gaitlab_fit::dslip::{Dslip, DslipParams};
use gaitlab_fit::poincare::{NewtonOptions, fixed_point};

fn main() {
    let k: f64 = std::env::var("K").map_or(20000.0, |v| v.parse().unwrap());
    for a10 in (660..=760).step_by(10) {
        let alpha = a10 as f64 / 10.0;
        for e in (760..=860).step_by(10) {
            let w = Dslip::new(DslipParams::anchors(k, alpha));
            let e = e as f64;
            let mut map = |x: &[f64]| w.map_fixed_energy(e, x);
            let mut best = None;
            for y0 in [0.97, 0.98, 0.99, 1.0] {
                if let Ok(fp) = fixed_point(&mut map, &[y0, 0.0], &NewtonOptions::default())
                    && fp.x[1].abs() < 1e-6
                {
                    best = Some(fp);
                    break;
                }
            }
            let Some(fp) = best else { continue };
            let Some(vx) = w.params.vx_at_vlo(e, fp.x[0], fp.x[1]) else {
                continue;
            };
            let Ok(st) = w.step(&[fp.x[0], vx, fp.x[1]]) else {
                continue;
            };
            let speed = st.step_length / st.step_time;
            println!(
                "alpha {alpha:.1} E {e:.0} y* {:.4} speed {speed:.3} step {:.3} cadence {:.1} DS {:.3} stance {:.1} rho {:.3} grf {:.2}",
                fp.x[0],
                st.step_length,
                60.0 / st.step_time,
                st.ds_time,
                100.0 * (st.step_time + st.ds_time) / (2.0 * st.step_time),
                fp.spectral_radius,
                st.peak_vertical_grf_bw
            );
        }
    }
}
