//! Development probe: the simultaneous design (section state among the variables, periodicity
//! as equalities, the form `gait design` left for the reduced space) from a gait.json (FROM)
//! that need not be periodic under its model: speed SPEED, ρ bounded with EIG + STAB (margin
//! MARGIN), ITER iterations; the result in /tmp/simul_z.json and /tmp/simul_gait.json.
use gaitlab_fit::gait::Gait;
use gaitlab_fit::gait::design::*;
use gaitlab_fit::optim::sqp::{Evaluation, NotEvaluable, Problem, Start, solve};

struct Simultaneous<'a>(&'a GaitDesign);

impl Problem for Simultaneous<'_> {
    fn dim(&self) -> usize {
        Layout::N
    }
    fn eval(&self, z: &[f64]) -> Result<Evaluation, NotEvaluable> {
        self.0.point(z).map(|p| p.value)
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        self.0.bounds()
    }
}

fn main() {
    let path = std::env::var("FROM").unwrap();
    let g = Gait::load(std::path::Path::new(&path)).unwrap();
    let mut settings = DesignSettings {
        step_length_m: None,
        speed_m_s: std::env::var("SPEED").map_or(g.metrics.speed_m_s, |v| v.parse().unwrap()),
        ..DesignSettings::default()
    };
    if let Ok(v) = std::env::var("ASYM") {
        settings.max_step_asymmetry_m = v.parse().unwrap();
    }
    if std::env::var_os("EIG").is_some() {
        settings.stability_measure = StabilityMeasure::SpectralRadius;
    }
    if let Ok(v) = std::env::var("MARGIN") {
        settings.stability_margin = v.parse().unwrap();
    }
    if let Ok(v) = std::env::var("MINTD") {
        settings.min_touchdown_speed_m_s = v.parse().unwrap();
    }
    let iters: usize = std::env::var("ITER").map_or(60, |v| v.parse().unwrap());
    let mut p = GaitDesign::new(g.model, g.coordination.gains, settings);
    p.stability = std::env::var_os("STAB").is_some();
    let mut c = g.coordination.clone();
    c.assisted.match_start = true;
    c.unassisted.match_start = true;
    let z0 = encode(&c, &g.fixed_point);
    let e = p.point(&z0).unwrap().value;
    let (en, inn) = constraint_names(&p.settings);
    for (n, v) in en.iter().zip(&e.eq) {
        eprintln!("eq   {n:28} {v:+.5}");
    }
    for (n, v) in inn.iter().zip(&e.ineq) {
        eprintln!("ineq {n:28} {v:+.5}");
    }
    let t = std::time::Instant::now();
    let prob = Simultaneous(&p);
    let res = solve(
        &prob,
        &Start {
            x: z0,
            ..Default::default()
        },
        &gaitlab_fit::optim::SqpSettings {
            max_iterations: iters,
            ..sqp_settings(&DesignSettings::default())
        },
        &|r| {
            eprintln!(
                "{:3} f {:.6} viol {:.2e} kkt {:.2e} step {:.2e} a {:.3} rho {:.1e} el {} ev {} {:.0?}",
                r.iteration, r.f, r.violation, r.kkt, r.step, r.alpha, r.rho, r.elastic,
                r.evaluations, t.elapsed()
            )
        },
    )
    .unwrap();
    eprintln!("status {:?} in {:?}", res.status, t.elapsed());
    for (k, n) in en.iter().enumerate() {
        eprintln!("eq   {n:28} {:+.3e}", res.value.eq[k]);
    }
    for (k, n) in inn.iter().enumerate() {
        eprintln!("ineq {n:28} {:+.3e}", res.value.ineq[k]);
    }
    std::fs::write("/tmp/simul_z.json", serde_json::to_string(&res.x).unwrap()).unwrap();
    let (c, x) = decode(&res.x, p.gains);
    match gaitlab_fit::gait::solve_gait(
        p.model,
        &c,
        &x,
        p.polish_options(),
        &gaitlab_fit::poincare::NewtonOptions::default(),
    ) {
        Ok(g) => {
            let m = &g.metrics;
            eprintln!(
                "polished: rho {:.4} ev {:.4?} speed {:.4} step {:.4}/{:.4} cad {:.2} stance {:.1} hip {:.1} knee {:.1} u {:?} humps {}/{}",
                g.spectral_radius,
                g.eigenvalues,
                m.speed_m_s,
                m.step_length_assisted_m,
                m.step_length_unassisted_m,
                m.cadence_steps_min,
                m.stance_pct,
                m.peak_hip_deg,
                m.peak_knee_deg,
                m.peak_torque,
                m.vertical_grf_peaks_assisted,
                m.vertical_grf_peaks_unassisted
            );
            std::fs::write("/tmp/simul_gait.json", g.to_json()).unwrap();
        }
        Err(e) => eprintln!("polish failed: {e}"),
    }
}
