//! Development probe: is a gait's orbit stable under the set-point controller? Prints, for
//! each hold rate, the set-point return map's residual at the gait's fixed point, the fixed
//! point of the set-point map itself (Newton, when it converges) and the spectrum of its
//! finite-difference Jacobian there at several difference steps (the held torques and the set
//! point's index along the path make the map piecewise smooth at small scales, so the
//! spectrum is trusted only where the steps agree).
//! `cargo run --release -p gaitlab-fit --example setpoint_spectrum -- GAIT.json [RATE_HZ…]`
//! (a rate of `continuous` for the continuous set point; default: continuous, 1000, 20000);
//! env EPS, KD replace the PD gains the set-point controller shares with the gait's
//! coordination controller (thesis §2.4.1: the same gains).
use gaitlab_fit::biped::{Dynamics, Simulator};
use gaitlab_fit::control::Controller;
use gaitlab_fit::gait::Gait;
use gaitlab_fit::poincare::{NewtonOptions, fixed_point, jacobian, spectrum};

fn label(rate: Option<f64>) -> String {
    rate.map_or("continuous".to_string(), |r| format!("{r} Hz"))
}

fn main() {
    let mut args = std::env::args().skip(1);
    let path = args
        .next()
        .expect("usage: setpoint_spectrum GAIT.json [RATE_HZ…]");
    let g = Gait::load(std::path::Path::new(&path)).unwrap();
    let mut rates: Vec<Option<f64>> = args
        .map(|a| (a != "continuous").then(|| a.parse().unwrap()))
        .collect();
    if rates.is_empty() {
        rates = vec![None, Some(1000.0), Some(20000.0)];
    }
    let env = |k: &str| std::env::var(k).ok().map(|v| v.parse::<f64>().unwrap());
    let (eps, kd) = (env("EPS"), env("KD"));
    let dy = Dynamics::new(g.model);
    let x0 = g.fixed_point;
    for rate in rates {
        let mut sp = g.setpoint_controller(rate).unwrap();
        sp.gains.epsilon = eps.unwrap_or(sp.gains.epsilon);
        sp.gains.kd = kd.unwrap_or(sp.gains.kd);
        let ctrl = Controller::SetPoint(sp);
        let sim = Simulator::new(&dy, &ctrl, g.run_options());
        let mut map = |x: &[f64]| sim.return_map(x);
        match map(&x0) {
            Ok(p) => {
                let r: Vec<String> = p
                    .iter()
                    .zip(&x0)
                    .map(|(a, b)| format!("{:.2e}", a - b))
                    .collect();
                println!("{}: P(x*) − x* = [{}]", label(rate), r.join(", "));
            }
            Err(f) => println!("{}: the map fails from x*: {f}", label(rate)),
        }
        let nopt = NewtonOptions {
            tol: 1e-9,
            max_iter: 30,
            final_jacobian: false,
            ..NewtonOptions::default()
        };
        let at = match fixed_point(&mut map, &x0, &nopt) {
            Ok(fp) => {
                let d: Vec<String> =
                    fp.x.iter()
                        .zip(&x0)
                        .map(|(a, b)| format!("{:.2e}", a - b))
                        .collect();
                println!(
                    "    own fixed point: x − x* = [{}], residual {:.1e}",
                    d.join(", "),
                    fp.residual
                );
                fp.x
            }
            Err(e) => {
                println!("    own fixed point: not found ({e}); spectrum at x*");
                x0.to_vec()
            }
        };
        for fd in [1e-3, 1e-4, 1e-5] {
            let o = NewtonOptions {
                fd_rel: fd,
                ..NewtonOptions::default()
            };
            match jacobian(&mut map, &at, &o) {
                Ok(j) => {
                    let (ev, rho) = spectrum(&j);
                    let ev: Vec<String> = ev
                        .iter()
                        .map(|(re, im)| format!("{re:.3}{im:+.3}i"))
                        .collect();
                    println!("    fd {fd:.0e}: ρ {rho:.3}  [{}]", ev.join(", "));
                }
                Err(f) => println!("    fd {fd:.0e}: the map fails: {f}"),
            }
        }
    }
}
