//! Development probe: the reduced-space (nested) design from a full design vector or a
//! gait.json (FROM; default: the default guess), printing the SQP log, the constraints and
//! the polished gait (/tmp/nested_z.json, /tmp/nested_gait.json). Env: SETTINGS (a design
//! settings TOML), then SPEED, STEP (a number or `none`), ASYM, LANDF, EIG (ρ itself as the
//! stability measure), MARGIN, ITER override it; STAB imposes the stability bound; COMPLIANT
//! the compliant touchdown; EPS, KD the PD gains (default: the FROM gait's); FEAS a
//! feasibility-only solve.
use gaitlab_fit::biped::BipedParams;
use gaitlab_fit::control::Gains;
use gaitlab_fit::gait::design::*;
use gaitlab_fit::gait::nested::*;
use gaitlab_fit::optim::sqp::{Problem, Start, solve};

fn main() {
    let mut settings: DesignSettings = match std::env::var("SETTINGS") {
        Ok(p) => toml::from_str(&std::fs::read_to_string(p).unwrap()).unwrap(),
        Err(_) => DesignSettings::default(),
    };
    if let Ok(v) = std::env::var("STEP") {
        settings.step_length_m = v.parse().ok();
    }
    if let Ok(v) = std::env::var("ASYM") {
        settings.max_step_asymmetry_m = v.parse().unwrap();
    }
    if let Ok(v) = std::env::var("SPEED") {
        settings.speed_m_s = v.parse().unwrap();
    }
    if let Ok(v) = std::env::var("LANDF") {
        settings.min_landing_force_bw = Some(v.parse().unwrap());
    }
    if std::env::var_os("EIG").is_some() {
        settings.stability_measure = StabilityMeasure::SpectralRadius;
    }
    if let Ok(v) = std::env::var("MARGIN") {
        settings.stability_margin = v.parse().unwrap();
    }
    if let Ok(v) = std::env::var("ITER") {
        settings.max_iterations = v.parse().unwrap();
    }
    let z0: Vec<f64> = match std::env::var("FROM") {
        Ok(f) => {
            let v: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(&f).unwrap()).unwrap();
            if v.get("coordination").is_some() {
                let g = gaitlab_fit::gait::Gait::from_json(&v.to_string(), &f).unwrap();
                encode(&g.coordination, &g.fixed_point)
            } else {
                let z = if v.is_array() { v } else { v["z"].clone() };
                serde_json::from_value(z).unwrap()
            }
        }
        Err(_) => default_guess(),
    };
    // a gait.json's own model (MODEL_TABLE1=1: Table 1's), else Table 1's
    let own_model = std::env::var("FROM")
        .ok()
        .filter(|f| f.ends_with(".json"))
        .and_then(|f| {
            gaitlab_fit::gait::Gait::load(std::path::Path::new(&f))
                .ok()
                .map(|g| g.model)
        });
    let base = match own_model {
        Some(m) if std::env::var_os("MODEL_TABLE1").is_none() => m,
        _ => BipedParams::default(),
    };
    let model = BipedParams {
        touchdown: if std::env::var_os("COMPLIANT").is_some() {
            gaitlab_fit::biped::TouchdownModel::Compliant
        } else {
            gaitlab_fit::biped::TouchdownModel::Rigid
        },
        ..base
    };
    let gains = match std::env::var("FROM") {
        Ok(f) if f.ends_with(".json") => gaitlab_fit::gait::Gait::load(std::path::Path::new(&f))
            .map_or(Gains::default(), |g| g.coordination.gains),
        _ => Gains::default(),
    };
    let mut gains = gains;
    if let Ok(v) = std::env::var("EPS") {
        gains.epsilon = v.parse().unwrap();
    }
    if let Ok(v) = std::env::var("KD") {
        gains.kd = v.parse().unwrap();
    }
    let mut p = GaitDesign::new(model, gains, settings);
    p.stability = std::env::var_os("STAB").is_some();
    let t = std::time::Instant::now();
    let mut nd = NestedDesign::new(&p, &z0).unwrap();
    nd.feasibility_only = std::env::var_os("FEAS").is_some();
    eprintln!("anchor {:?}", t.elapsed());
    let zp0 = patterns_of(&z0);
    let t = std::time::Instant::now();
    let e = nd.eval(&zp0).unwrap();
    eprintln!("one eval {:?}", t.elapsed());
    let (en, inn) = constraint_names(&p.settings);
    for (n, v) in en[PERIODICITY_ROWS..].iter().zip(&e.eq) {
        eprintln!("eq   {n:28} {v:+.5}");
    }
    for (n, v) in inn.iter().zip(&e.ineq) {
        eprintln!("ineq {n:28} {v:+.5}");
    }
    let s = sqp_settings(&p.settings);
    let t = std::time::Instant::now();
    let res = solve(
        &nd,
        &Start {
            x: zp0,
            ..Default::default()
        },
        &s,
        &|r| {
            eprintln!(
                "{:3} f {:.6} viol {:.2e} kkt {:.2e} step {:.2e} a {:.3} rho {:.1e} el {} ev {} {:.0?}",
                r.iteration, r.f, r.violation, r.kkt, r.step, r.alpha, r.rho, r.elastic,
                r.evaluations, t.elapsed()
            )
        },
    )
    .unwrap_or_else(|e| {
        eprintln!("the SQP could not run: {e:?}");
        std::process::exit(2)
    });
    eprintln!("status {:?} in {:?}", res.status, t.elapsed());
    for (k, n) in en[PERIODICITY_ROWS..].iter().enumerate() {
        eprintln!(
            "eq   {n:28} {:+.3e} λ {:+.3e}",
            res.value.eq[k], res.lambda_eq[k]
        );
    }
    for (k, n) in inn.iter().enumerate() {
        eprintln!(
            "ineq {n:28} {:+.3e} λ {:+.3e}",
            res.value.ineq[k], res.lambda_ineq[k]
        );
    }
    let z = nd.full_vector(&res.x).unwrap();
    let pt = p.point(&z).unwrap();
    let m = gaitlab_fit::gait::cycle_metrics(&pt.run.samples, &pt.run.steps);
    eprintln!("metrics {m:?}");
    eprintln!(
        "steps {:.3} / {:.3}",
        pt.run.steps[0].step_length_m, pt.run.steps[1].step_length_m
    );
    for st in &pt.run.steps[..2] {
        eprintln!("touchdown {:?}", st.touchdown());
    }
    std::fs::write("/tmp/nested_z.json", serde_json::to_string(&z).unwrap()).unwrap();
    let (c, x) = decode(&z, p.gains);
    match gaitlab_fit::gait::solve_gait(
        p.model,
        &c,
        &x,
        p.polish_options(),
        &gaitlab_fit::poincare::NewtonOptions::default(),
    ) {
        Ok(mut g) => {
            g.setpoint_metric_tau_s = p.settings.setpoint_metric_tau_s;
            eprintln!(
                "polished: rho {:.4} ev {:?}",
                g.spectral_radius, g.eigenvalues
            );
            std::fs::write("/tmp/nested_gait.json", g.to_json()).unwrap();
        }
        Err(e) => eprintln!("polish failed: {e}"),
    }
}
