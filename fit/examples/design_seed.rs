//! Development probe: random search for an evaluable start of the gait design under a model
//! variant (`COMPLIANT=1`), around a given z; prints the best by ℓ1 violation to /tmp/seed_z.json.
use gaitlab_fit::biped::{BipedParams, TouchdownModel};
use gaitlab_fit::control::Gains;
use gaitlab_fit::gait::design::*;
use rand::{Rng, SeedableRng};
use rayon::prelude::*;

fn main() {
    let z0: Vec<f64> = match std::env::var("FROM") {
        Ok(f) => serde_json::from_str(&std::fs::read_to_string(f).unwrap()).unwrap(),
        Err(_) => default_guess(),
    };
    let model = BipedParams {
        touchdown: TouchdownModel::Compliant,
        ..BipedParams::default()
    };
    let s = DesignSettings {
        step_length_m: None,
        max_step_asymmetry_m: 1.0,
        speed_m_s: std::env::var("SPEED").map_or(0.75, |v| v.parse().unwrap()),
        ..DesignSettings::default()
    };
    let p = GaitDesign::new(model, Gains::default(), s);
    let n: usize = std::env::var("N")
        .map(|v| v.parse().unwrap())
        .unwrap_or(2000);
    let scale: f64 = std::env::var("SCALE")
        .map(|v| v.parse().unwrap())
        .unwrap_or(0.05);
    let best = (0..n)
        .into_par_iter()
        .filter_map(|k| {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(k as u64);
            let z: Vec<f64> = z0
                .iter()
                .enumerate()
                .map(|(i, v)| {
                    let sc = if i < 4 { scale * 0.5 } else { scale };
                    v + sc * rng.random_range(-1.0..1.0)
                })
                .collect();
            let e = p.point(&z).ok()?.value;
            let viol: f64 = e.eq.iter().map(|v| v.abs()).sum::<f64>()
                + e.ineq.iter().map(|v| (-v).max(0.0)).sum::<f64>();
            Some((viol, z))
        })
        .min_by(|a, b| a.0.total_cmp(&b.0));
    match best {
        Some((v, z)) => {
            eprintln!("best ℓ1 violation {v}");
            std::fs::write("/tmp/seed_z.json", serde_json::to_string(&z).unwrap()).unwrap();
        }
        None => eprintln!("nothing evaluable"),
    }
}
