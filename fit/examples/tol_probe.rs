//! Development probe: what the design's integration tolerance buys and costs on the 1.10 m/s
//! library gait under the fit's settings, NEC2 on: time per design point and per gradient, and
//! the gradient's distance from the one at tolerance 1e-12.
use gaitlab_fit::gait::design::sqp_settings;
use gaitlab_fit::gait::nested::{NestedDesign, patterns_of};
use gaitlab_fit::optim::sqp::{Problem, fd_gradients};
use gaitlab_fit::subject::model_fit::library_design;
use std::time::Instant;

fn main() {
    let tols = [1e-12, 1e-11, 1e-10, 1e-9, 1e-8];
    let mut reference: Option<Vec<Vec<f64>>> = None;
    for tol in tols {
        let (mut design, z) = library_design(2);
        design.stability = true;
        design.settings.tolerance = tol;
        let nested = NestedDesign::new(&design, &z).expect("fixed point");
        let zp = patterns_of(&z);
        let t = Instant::now();
        let at = nested.eval(&zp).expect("evaluable");
        for _ in 0..9 {
            nested.eval(&zp).expect("evaluable");
        }
        let point_ms = t.elapsed().as_secs_f64() * 100.0;
        let settings = sqp_settings(&design.settings);
        let (lo, hi) = nested.bounds();
        let t = Instant::now();
        let (g, evals) = fd_gradients(&nested, &zp, &at, &settings, &lo, &hi, 0).expect("fd");
        let grad_s = t.elapsed().as_secs_f64();
        let rows: Vec<Vec<f64>> = g.rows().cloned().collect();
        let worst = reference.as_ref().map(|r| {
            let mut w: (f64, usize) = (0.0, 0);
            for (k, (a, b)) in rows.iter().zip(r).enumerate() {
                for (x, y) in a.iter().zip(b) {
                    let d = (x - y).abs() / y.abs().max(1.0);
                    if d > w.0 {
                        w = (d, k);
                    }
                }
            }
            w
        });
        println!(
            "tol {tol:e}: f {:.12} point {point_ms:.1} ms, gradient {grad_s:.2} s ({evals} evals), worst vs 1e-12 {:?}",
            at.f, worst
        );
        if reference.is_none() {
            reference = Some(rows);
        }
    }
}
