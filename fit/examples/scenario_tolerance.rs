//! The measured comparison behind the scenarios' integration tolerance (docs/scenarios.md):
//! a sample of stabilisation grid points and speed impulses of a gait run at 1e-8 and at
//! 1e-10, outcomes compared, with the time each took.
//! `cargo run --release -p gaitlab-fit --example scenario_tolerance -- GAIT.json`
use gaitlab_fit::biped::Dynamics;
use gaitlab_fit::gait::Gait;
use gaitlab_fit::scenario::speed::{SpeedSettings, run_impulse, summarize_run};
use gaitlab_fit::scenario::stabilization::{StabilizationSettings, run_point};
use gaitlab_fit::scenario::{SETPOINT_RATE_HZ, controllers};
use std::time::Instant;

fn main() {
    let path = std::env::args()
        .nth(1)
        .expect("usage: scenario_tolerance GAIT.json");
    let g = Gait::load(std::path::Path::new(&path)).unwrap_or_else(|e| panic!("{e}"));
    let dy = Dynamics::new(g.model);
    let ctrls = controllers(&g, SETPOINT_RATE_HZ, None).expect("controllers");
    // every 4th hip value × every 3rd knee value of the default grid: 8 × 11 = 88 points
    let hips: Vec<f64> = (0..8).map(|k| -100.0 + 20.0 * k as f64).collect();
    let knees: Vec<f64> = (0..11).map(|k| -45.0 + 9.0 * k as f64).collect();
    let (mut same, mut total, mut worst_rel) = (0, 0, 0.0f64);
    for (kind, ctrl) in &ctrls {
        let mut t = [0.0; 2];
        for (i, tol) in [1e-8, 1e-10].into_iter().enumerate() {
            let s = StabilizationSettings {
                tolerance: tol,
                ..Default::default()
            };
            let t0 = Instant::now();
            for &h in &hips {
                for &k in &knees {
                    let _ = run_point(&g, &dy, *kind, ctrl, &s, h, k);
                }
            }
            t[i] = t0.elapsed().as_secs_f64();
        }
        for &h in &hips {
            for &k in &knees {
                let a = run_point(
                    &g,
                    &dy,
                    *kind,
                    ctrl,
                    &StabilizationSettings {
                        tolerance: 1e-8,
                        ..Default::default()
                    },
                    h,
                    k,
                );
                let b = run_point(
                    &g,
                    &dy,
                    *kind,
                    ctrl,
                    &StabilizationSettings {
                        tolerance: 1e-10,
                        ..Default::default()
                    },
                    h,
                    k,
                );
                total += 1;
                let kind_of = |f: &Option<String>| {
                    f.as_ref().map(|s| s.split(' ').next().unwrap().to_string())
                };
                if a.survived == b.survived
                    && a.steps_completed == b.steps_completed
                    && kind_of(&a.failure) == kind_of(&b.failure)
                {
                    same += 1;
                } else {
                    println!(
                        "differs {} hip {h} knee {k}: 1e-8 {:?} {:?} | 1e-10 {:?} {:?}",
                        kind.name(),
                        a.steps_completed,
                        a.failure,
                        b.steps_completed,
                        b.failure
                    );
                }
                if let (Some(pa), Some(pb)) = (a.peak_torque_nm, b.peak_torque_nm)
                    && a.survived
                    && b.survived
                {
                    worst_rel = worst_rel.max((pa - pb).abs() / pb);
                }
            }
        }
        println!(
            "{}: {} points, 1e-8 {:.2} s, 1e-10 {:.2} s (one thread)",
            kind.name(),
            hips.len() * knees.len(),
            t[0],
            t[1]
        );
    }
    println!(
        "stabilisation: {same}/{total} points with the same outcome (survived, steps, failure kind); largest relative peak-torque difference among survivors {worst_rel:.2e}"
    );
    let bw = g.model.body_weight();
    for (kind, ctrl) in &ctrls {
        for imp in [0.0, 0.002, 0.005, 0.01] {
            let r: Vec<_> = [1e-8, 1e-10]
                .into_iter()
                .map(|tol| {
                    let s = SpeedSettings {
                        tolerance: tol,
                        ..Default::default()
                    };
                    let run = run_impulse(&g, &dy, ctrl, &s, imp);
                    summarize_run(*kind, imp, &run, &s, g.metrics.speed_m_s, bw)
                })
                .collect();
            println!(
                "speed {} impulse {imp}: Δspeed 1e-8 {:?} vs 1e-10 {:?} ({:?} / {:?})",
                kind.name(),
                r[0].delta_speed_m_s,
                r[1].delta_speed_m_s,
                r[0].failure,
                r[1].failure
            );
        }
    }
}
