//! Development probe: evaluate the default design guess and run the design, printing the log.
use gaitlab_fit::biped::BipedParams;
use gaitlab_fit::control::Gains;
use gaitlab_fit::gait::design::*;
use gaitlab_fit::optim::sqp::Start;

fn main() {
    let mut settings = DesignSettings::default();
    if let Ok(v) = std::env::var("STEP") {
        settings.step_length_m = v.parse().ok();
    }
    if let Ok(v) = std::env::var("CAP1") {
        settings.phase1_stability_cap = Some(v.parse().unwrap());
    }
    if std::env::var_os("PHASE1").is_some() {
        settings.impose_stability = false;
    }
    if let Ok(v) = std::env::var("ASYM") {
        settings.max_step_asymmetry_m = v.parse().unwrap();
    }
    if let Ok(v) = std::env::var("SPEED") {
        settings.speed_m_s = v.parse().unwrap();
    }
    let z0 = match std::env::var("FROM") {
        Ok(f) => serde_json::from_str::<Vec<f64>>(&std::fs::read_to_string(f).unwrap()).unwrap(),
        Err(_) => default_guess(),
    };
    let model = BipedParams {
        touchdown: if std::env::var_os("COMPLIANT").is_some() {
            gaitlab_fit::biped::TouchdownModel::Compliant
        } else {
            gaitlab_fit::biped::TouchdownModel::Rigid
        },
        ..BipedParams::default()
    };
    let mut p = GaitDesign::new(model, Gains::default(), settings);
    let t = std::time::Instant::now();
    let pt = p.point(&z0).unwrap();
    eprintln!("one eval {:?}", t.elapsed());
    let (en, inn) = constraint_names(&p.settings);
    for (n, v) in en.iter().zip(&pt.value.eq) {
        eprintln!("eq   {n:28} {v:+.5}");
    }
    for (n, v) in inn.iter().zip(&pt.value.ineq) {
        eprintln!("ineq {n:28} {v:+.5}");
    }
    eprintln!("f {}", pt.value.f);
    if std::env::args().nth(1).as_deref() == Some("eval") {
        return;
    }
    let out = design(
        &mut p,
        &Start {
            x: z0,
            ..Default::default()
        },
        &|r| {
            eprintln!(
                "{:3} f {:.6} viol {:.2e} kkt {:.2e} step {:.2e} a {:.3} rho {:.1e} el {} ev {}",
                r.iteration,
                r.f,
                r.violation,
                r.kkt,
                r.step,
                r.alpha,
                r.rho,
                r.elastic,
                r.evaluations
            )
        },
    );
    match out {
        Ok(o) => {
            for c in &o.constraints {
                eprintln!("{:28} {:+.3e} λ {:+.3e}", c.0, c.1, c.2);
            }
            std::fs::write("/tmp/last_z.json", serde_json::to_string(&o.sqp.x).unwrap()).unwrap();
            println!("{}", o.gait.to_json());
        }
        Err(e) => {
            eprintln!("{e}");
            if let DesignError::Infeasible { z, .. } = &e {
                std::fs::write("/tmp/last_z.json", serde_json::to_string(z).unwrap()).unwrap();
            }
            if let DesignError::Infeasible { constraints, z, .. } = &e {
                for c in constraints {
                    eprintln!("{:28} {:+.3e} λ {:+.3e}", c.0, c.1, c.2);
                }
                eprintln!("z = {z:?}");
            }
        }
    }
}
