//! Development probe: what one evaluation of the subject fit's design problem costs, on the
//! 1.10 m/s library gait under the fit's settings (docs/PERFORMANCE.md, `gaitlab fit`): a
//! design point with and without its NEC2 Jacobian, one two-step return map, the eigenvalues of
//! the patterns' (re-matched) return map, and the maps each finite-difference coordinate's
//! shifted fixed point takes from the anchor.
//!
//! `cargo run --release -p gaitlab-fit --example eval_cost`
use gaitlab_fit::biped::{RunOptions, Simulator};
use gaitlab_fit::control::Controller;
use gaitlab_fit::gait::design::decode;
use gaitlab_fit::poincare::{NewtonOptions, fixed_point_seeded, jacobian_parallel, spectrum};
use gaitlab_fit::subject::model_fit::{ModelFitSettings, library_design};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

const REPEATS: usize = 40;

fn main() {
    let (mut p, z) = library_design(2);
    let fit = ModelFitSettings::default();
    for (stability, cap) in [(false, None), (true, fit.design.phase1_stability_cap)] {
        p.stability = stability;
        p.settings.phase1_stability_cap = cap;
        let t = Instant::now();
        for _ in 0..REPEATS {
            p.point(&z).expect("the library gait evaluates");
        }
        println!(
            "design point, NEC2 {}: {:.2} ms",
            if stability { "on" } else { "off" },
            t.elapsed().as_secs_f64() * 1e3 / REPEATS as f64
        );
    }
    // the patterns' return map, as the reduced-space design's inner Newton solves it
    let map_opts = RunOptions {
        steps: 2,
        samples_per_phase: 0,
        sample_period_s: 0.0,
        tolerance: p.settings.tolerance,
        contact_checks: false,
        ..RunOptions::default()
    };
    let newton = NewtonOptions {
        tol: 1e-11,
        max_iter: 20,
        final_jacobian: false,
        ..NewtonOptions::default()
    };
    let (c, x) = decode(&z, p.gains);
    let ctrl = Controller::Coordination(c);
    let sim = Simulator::new(&p.dy, &ctrl, map_opts);
    let t = Instant::now();
    for _ in 0..REPEATS {
        sim.return_map(&x).expect("the library gait walks");
    }
    println!(
        "one two-step map: {:.2} ms",
        t.elapsed().as_secs_f64() * 1e3 / REPEATS as f64
    );
    let map = |s: &[f64]| sim.return_map(s);
    let anchor = jacobian_parallel(&map, &x, &newton).expect("the map differences");
    println!(
        "patterns' return map eigenvalues: {:?}",
        spectrum(&anchor).0
    );
    // each coordinate of the patterns shifted by the SQP's finite-difference step
    let fd = gaitlab_fit::gait::design::sqp_settings(&p.settings).fd_step;
    for k in 4..z.len() {
        let mut shifted = z.clone();
        shifted[k] += fd * shifted[k].abs().max(1.0);
        let (c, _) = decode(&shifted, p.gains);
        let ctrl = Controller::Coordination(c);
        let sim = Simulator::new(&p.dy, &ctrl, map_opts);
        let maps = AtomicUsize::new(0);
        let counted = |s: &[f64]| {
            maps.fetch_add(1, Ordering::Relaxed);
            sim.return_map(s)
        };
        let fp = fixed_point_seeded(&counted, &x, anchor.clone(), &newton);
        println!(
            "z[{k:2}] + h: {:2} maps, {}",
            maps.load(Ordering::Relaxed),
            match fp {
                Ok(f) => format!("{} Newton iterations", f.iterations),
                Err(e) => format!("no fixed point: {e}"),
            }
        );
    }
}
