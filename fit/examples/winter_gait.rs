//! How tests/data/fit/w70_gait.json (the round trip's generator) was made: the library gait
//! docs/results/stable_compliant_096_gait.json carried to Winter's model of a MASS kg, HEIGHT m
//! subject (`continue_to_model`: Froude similarity, then the parameters), then one nested
//! design at its own speed, step length free, with ρ ≤ 0.98 (spectral radius) from the first
//! iteration. Writes OUT.
//!
//! `cargo run --release -p gaitlab-fit --example winter_gait` (MASS 70, HEIGHT 1.75,
//! OUT tests/data/fit/w70_gait.json by default).
use gaitlab_fit::biped::TouchdownModel;
use gaitlab_fit::gait::Gait;
use gaitlab_fit::gait::design::{DesignSettings, GaitDesign, StabilityMeasure, design, encode};
use gaitlab_fit::optim::sqp::Start;
use gaitlab_fit::subject::model_fit::{LIBRARY, continue_to_model};
use gaitlab_fit::subject::scaling::{MeasuredLengths, scale};

fn env(k: &str, d: f64) -> f64 {
    std::env::var(k).map_or(d, |v| v.parse().unwrap())
}

fn main() {
    let (mass, height) = (env("MASS", 70.0), env("HEIGHT", 1.75));
    let out = std::env::var("OUT").unwrap_or("tests/data/fit/w70_gait.json".into());
    let (name, text) = LIBRARY[0];
    let library = Gait::from_json(text, name).unwrap();
    let mut model = scale(mass, height, &MeasuredLengths::default(), None)
        .unwrap()
        .params;
    model.touchdown = TouchdownModel::Compliant;
    let start = continue_to_model(&library, &model, 10).unwrap();
    eprintln!(
        "carried: ρ {:.4}, {:.4} m/s",
        start.spectral_radius, start.metrics.speed_m_s
    );
    let settings = DesignSettings {
        speed_m_s: start.metrics.speed_m_s,
        step_length_m: None,
        stability_measure: StabilityMeasure::SpectralRadius,
        stability_margin: 0.02,
        // the bound from the first iteration: a first phase without it wanders to ρ ≈ 2 and
        // the second then stalls (measured)
        phase1_stability_cap: Some(0.98),
        compliant_impulse_margin: 0.001,
        max_iterations: 60,
        ..DesignSettings::default()
    };
    let mut problem = GaitDesign::new(model, start.coordination.gains, settings);
    let z = encode(&start.coordination, &start.fixed_point);
    let o = design(
        &mut problem,
        &Start {
            x: z,
            ..Start::default()
        },
        &|r| {
            eprintln!(
                "{:3} f {:.5} violation {:.1e}",
                r.iteration, r.f, r.violation
            )
        },
    )
    .unwrap();
    let mut g = o.gait;
    g.provenance = serde_json::json!({
        "how": "cargo run --release -p gaitlab-fit --example winter_gait",
        "from": name,
        "subject": {"body_mass_kg": mass, "height_m": height, "scaling": "winter_2009"},
        "status": format!("{:?}", o.sqp.status),
    });
    eprintln!(
        "ρ {:.4}, {:.4} m/s, step {:.4}, residual {:e}",
        g.spectral_radius, g.metrics.speed_m_s, g.metrics.step_length_m, g.fixed_point_residual
    );
    if let Some(dir) = std::path::Path::new(&out).parent() {
        std::fs::create_dir_all(dir).unwrap();
    }
    std::fs::write(&out, g.to_json()).unwrap();
}
