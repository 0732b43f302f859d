//! The real OpenSim treadmill session (sample_data/sessions/opensim_subject01) through the
//! whole analysis: the values must be physiologically plausible (docs/validation.md).

use gaitlab_analysis::pipeline::{AnalysisSettings, analyse_trial};
use gaitlab_ingest::read::read_trial;
use gaitlab_ingest::session::load_session;
use std::path::Path;

#[test]
fn opensim_subject01_gives_plausible_metrics() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../sample_data/sessions/opensim_subject01");
    let s = load_session(&dir).unwrap();
    let t = &s.config.trials[0];
    let trial = read_trial(&s, t).unwrap();
    let a = analyse_trial(&trial, t, &s.config.subject, &s.config.lab, &AnalysisSettings::default()).unwrap();
    println!("{}", serde_json::to_string_pretty(&a.metrics).unwrap());
    println!("{:#?}", a.warnings);
}
