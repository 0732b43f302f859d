//! Development probe: continuation in speed along the stable gaits. From a gait.json, raise
//! the target speed in steps (env `STEP_M_S`, default 0.015) with the spectral radius itself
//! bounded by 1 − `MARGIN` (default 0.02) and the step length free, each solve warm-started
//! from the last feasible one; prints each reached gait and stops at the first infeasible
//! target. Writes the last feasible gait to /tmp/continuation_gait.json.
use gaitlab_fit::gait::Gait;
use gaitlab_fit::gait::design::*;
use gaitlab_fit::optim::sqp::Start;

fn main() {
    let path = std::env::args()
        .nth(1)
        .expect("usage: speed_continuation GAIT.json");
    let g = Gait::load(std::path::Path::new(&path)).unwrap();
    let env = |k: &str, d: f64| std::env::var(k).map_or(d, |v| v.parse().unwrap());
    let dv = env("STEP_M_S", 0.015);
    let margin = env("MARGIN", 0.02);
    let iters = env("ITER", 40.0) as usize;
    let mut z = encode(&g.coordination, &g.fixed_point);
    let mut v = g.metrics.speed_m_s;
    let mut best = g;
    loop {
        v += dv;
        let settings = DesignSettings {
            speed_m_s: v,
            step_length_m: None,
            stability_margin: margin,
            stability_measure: StabilityMeasure::SpectralRadius,
            min_landing_force_bw: Some(0.1),
            max_iterations: iters,
            phase1_stability_cap: Some(1.0 - margin),
            ..DesignSettings::default()
        };
        let mut p = GaitDesign::new(best.model, best.coordination.gains, settings);
        let t = std::time::Instant::now();
        match design(
            &mut p,
            &Start {
                x: z.clone(),
                ..Start::default()
            },
            &|_| {},
        ) {
            Ok(o) => {
                let m = &o.gait.metrics;
                println!(
                    "target {v:.3}: speed {:.4} step {:.4} ({:.3}/{:.3}) cadence {:.1} stance {:.1} hip {:.1} knee {:.1} rho {:.4} u {:.0}/{:.0}/{:.0} ({:.0?})",
                    m.speed_m_s,
                    m.step_length_m,
                    m.step_length_assisted_m,
                    m.step_length_unassisted_m,
                    m.cadence_steps_min,
                    m.stance_pct,
                    m.peak_hip_deg,
                    m.peak_knee_deg,
                    o.gait.spectral_radius,
                    m.peak_torque.hip_assisted_nm,
                    m.peak_torque.knee_assisted_nm,
                    m.peak_torque.hip_unassisted_nm,
                    t.elapsed()
                );
                z = o.sqp.x.clone();
                best = o.gait;
                std::fs::write("/tmp/continuation_gait.json", best.to_json()).unwrap();
            }
            Err(e) => {
                println!("target {v:.3}: stopped: {e}");
                if let DesignError::Infeasible { constraints, .. } = &e {
                    for c in constraints
                        .iter()
                        .filter(|c| c.1 < -1e-6 || c.2.abs() > 1e-6)
                    {
                        println!("  {:28} {:+.3e} λ {:+.3e}", c.0, c.1, c.2);
                    }
                }
                break;
            }
        }
    }
}
