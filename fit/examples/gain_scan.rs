//! Development probe: spectral radius of a gait.json's frozen coordination controller over the
//! PD gains (the orbit does not depend on them: patterns are matched on it).
use gaitlab_fit::gait::{Gait, evaluate_frozen};
use gaitlab_fit::poincare::NewtonOptions;

fn main() {
    let g = Gait::load(std::path::Path::new(&std::env::args().nth(1).unwrap())).unwrap();
    for eps in [0.02, 0.03, 0.05, 0.07, 0.1, 0.15, 0.2] {
        let mut line = format!("eps {eps:5}:");
        for kd in [1.0, 1.5, 2.0, 3.0, 4.0] {
            let mut c = g.coordination.clone();
            c.gains.epsilon = eps;
            c.gains.kd = kd;
            match evaluate_frozen(
                g.model,
                c,
                g.fixed_point,
                g.run_options(),
                &NewtonOptions::default(),
            ) {
                Ok(e) => {
                    line += &format!(
                        " kd{kd}: {:7.3} ({:.1e})",
                        e.spectral_radius, e.fixed_point_residual
                    )
                }
                Err(_) => line += &format!(" kd{kd}: fail"),
            }
        }
        println!("{line}");
    }
}
