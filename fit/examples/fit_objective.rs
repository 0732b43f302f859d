//! Development probe: the model fit's coordination residuals (`Tracking::rms_deg`) of gait
//! files against a session's measured Baseline curves. Args: SESSION GAIT.json...
use gaitlab_analysis::pipeline::{AnalysisSettings, analyse_trial};
use gaitlab_fit::gait::Gait;
use gaitlab_fit::gait::design::Tracking;
use gaitlab_fit::subject::coordination::{assisted_side, measured_coordination};
use gaitlab_fit::subject::model_fit::tracking_rows;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let session = gaitlab_ingest::session::load_session(std::path::Path::new(&args[1])).unwrap();
    let subject = &session.config.subject;
    let cfg = &session.config.trials[0];
    let trial = gaitlab_ingest::read::read_trial(&session, cfg).unwrap();
    let a = analyse_trial(
        &trial,
        cfg,
        subject,
        &session.config.lab,
        &AnalysisSettings::default(),
    )
    .unwrap();
    for g in &args[2..] {
        let g = Gait::load(std::path::Path::new(g)).unwrap();
        let side = assisted_side(subject.pushoff_side, None);
        let shank = 0.246 * subject.height_m;
        let m = measured_coordination(&a, side, g.model.thigh_length_m, shank).unwrap();
        let tr = Tracking {
            rows: tracking_rows(&m),
            joint_weight: 1e-3,
            stance_pct: None,
            step_length_m: None,
            effort_weight: 0.0,
        };
        println!(
            "rms {:?} θs AS {:.4} θf AS {:.4} | measured θ {:.4}..{:.4}; cost {:.1} ρ {:.3} step {:.4}",
            tr.rms_deg(&g.coordination),
            g.coordination.assisted.theta_start_rad,
            g.coordination.assisted.theta_end_rad,
            m.assisted.theta_start_rad,
            m.assisted.theta_end_rad,
            g.cost,
            g.spectral_radius,
            g.metrics.step_length_m
        );
    }
}
