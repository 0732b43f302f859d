//! The per-session pipeline of `gaitlab process` and `gaitlab run`: load, read every trial,
//! analyse, write summary.json and the tables. One session's failure is its own: it is
//! returned as that session's outcome, never a panic or an early exit of the batch.

use crate::atomic;
use crate::tables::Table;
use gaitlab_analysis::pipeline::{AnalysisSettings, SessionSummary, TrialAnalysis, analyse_trial, summarise_session};
use gaitlab_ingest::read::read_trial;
use gaitlab_ingest::session::load_session;
use gaitlab_ingest::trial::Side;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// How one session went.
#[derive(Serialize)]
pub struct SessionOutcome {
    pub folder: PathBuf,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub id: Option<String>,
    /// `ok`, or `failed` when the session or one of its trials could not be processed.
    pub status: &'static str,
    pub errors: Vec<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub output: Option<PathBuf>,
    pub seconds: f64,
    #[serde(skip)]
    pub summary: Option<SessionSummary>,
}

/// Processes the session in `folder`, writing into `out/<id>/`.
pub fn process_session(folder: &Path, out: &Path, settings: &AnalysisSettings) -> SessionOutcome {
    let t0 = Instant::now();
    let mut outcome = SessionOutcome {
        folder: folder.to_path_buf(),
        id: None,
        status: "failed",
        errors: Vec::new(),
        output: None,
        seconds: 0.0,
        summary: None,
    };
    let session = match load_session(folder) {
        Ok(s) => s,
        Err(e) => {
            outcome.errors = e.problems.iter().map(ToString::to_string).collect();
            outcome.seconds = t0.elapsed().as_secs_f64();
            return outcome;
        }
    };
    outcome.id = Some(session.id().to_string());
    let mut analyses: Vec<(String, Result<TrialAnalysis, String>)> = Vec::new();
    for t in &session.config.trials {
        let r = read_trial(&session, t)
            .map_err(|e| e.to_string())
            .and_then(|trial| analyse_trial(&trial, t, &session.config.subject, &session.config.lab, settings).map_err(|e| e.to_string()));
        if let Err(e) = &r {
            outcome.errors.push(format!("trial {}: {e}", t.name));
        }
        analyses.push((t.name.clone(), r));
    }
    let summary = summarise_session(session.id(), &session.config.subject, &analyses, settings);
    let dir = out.join(session.id());
    match write_outputs(&dir, &summary, &analyses) {
        Ok(()) => outcome.output = Some(dir),
        Err(e) => outcome.errors.push(e),
    }
    if outcome.errors.is_empty() {
        outcome.status = "ok";
    }
    outcome.summary = Some(summary);
    outcome.seconds = t0.elapsed().as_secs_f64();
    outcome
}

fn write_outputs(dir: &Path, summary: &SessionSummary, analyses: &[(String, Result<TrialAnalysis, String>)]) -> Result<(), String> {
    let json = serde_json::to_string_pretty(summary).map_err(|e| format!("summary.json: {e}"))?;
    let path = dir.join("summary.json");
    atomic::write_file(&path, json.as_bytes()).map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    let tables = dir.join("tables");
    stride_table(summary, analyses).write(&tables, "strides")?;
    trial_table(summary).write(&tables, "trials")?;
    session_table(summary).write(&tables, "session")?;
    Ok(())
}

fn stride_table(summary: &SessionSummary, analyses: &[(String, Result<TrialAnalysis, String>)]) -> Table {
    let rows: Vec<(&str, &gaitlab_analysis::pipeline::StrideMetrics)> =
        analyses.iter().filter_map(|(n, r)| r.as_ref().ok().map(|a| (n, a))).flat_map(|(n, a)| a.strides.iter().map(move |s| (n.as_str(), s))).collect();
    let mut t = Table::default();
    let f = |g: fn(&gaitlab_analysis::pipeline::StrideMetrics) -> Option<f64>| rows.iter().map(|(_, s)| g(s)).collect();
    t.str("session", vec![summary.id.clone(); rows.len()])
        .str("trial", rows.iter().map(|(n, _)| n.to_string()).collect())
        .str("side", rows.iter().map(|(_, s)| s.side.to_string()).collect())
        .f64("heel_strike_s", f(|s| Some(s.heel_strike_s)))
        .f64("stride_time_s", f(|s| Some(s.stride_time_s)))
        .f64("stance_pct", f(|s| Some(s.stance_pct)))
        .f64("double_support_pct", f(|s| Some(s.double_support_pct)))
        .f64("step_length_m", f(|s| s.step_length_m))
        .f64("peak_hip_flexion_deg", f(|s| s.peak_hip_flexion_deg))
        .f64("peak_knee_flexion_deg", f(|s| s.peak_knee_flexion_deg))
        .f64("vertical_peak1_bw", f(|s| s.vertical_peak1_bw))
        .f64("vertical_valley_bw", f(|s| s.vertical_valley_bw))
        .f64("vertical_peak2_bw", f(|s| s.vertical_peak2_bw))
        .f64("ap_braking_peak_bw", f(|s| s.ap_braking_peak_bw))
        .f64("ap_propulsive_peak_bw", f(|s| s.ap_propulsive_peak_bw))
        .f64("propulsive_impulse_n_s", f(|s| s.propulsive_impulse_n_s))
        .f64("theta_f_deg", f(|s| s.theta_f_deg))
        .f64("i_epo_n_s", f(|s| s.i_epo_n_s));
    t
}

fn trial_table(summary: &SessionSummary) -> Table {
    let rows: Vec<(&gaitlab_analysis::pipeline::TrialMetrics, Side)> =
        summary.trials.iter().flat_map(|m| Side::BOTH.into_iter().map(move |s| (m, s))).collect();
    let mut t = Table::default();
    use gaitlab_analysis::pipeline::{PerSide, TrialMetrics};
    let side = |g: fn(&TrialMetrics) -> &PerSide<f64>| rows.iter().map(|(m, s)| g(m).get(*s)).collect();
    let count = |g: fn(&TrialMetrics) -> &PerSide<usize>| rows.iter().map(|(m, s)| g(m).get(*s).map(|c| c as u64)).collect();
    t.str("session", vec![summary.id.clone(); rows.len()])
        .str("trial", rows.iter().map(|(m, _)| m.name.clone()).collect())
        .str("mode", rows.iter().map(|(m, _)| m.mode.to_string()).collect())
        .str("side", rows.iter().map(|(_, s)| s.to_string()).collect())
        .f64("speed_m_s", rows.iter().map(|(m, _)| m.speed_m_s).collect())
        .f64("belt_speed_m_s", rows.iter().map(|(m, _)| m.belt_speed_m_s).collect())
        .f64("cadence_steps_min", side(|m| &m.cadence_steps_min))
        .f64("step_length_m", side(|m| &m.step_length_m))
        .f64("stride_length_m", side(|m| &m.stride_length_m))
        .f64("stride_time_s", side(|m| &m.stride_time_s))
        .f64("stance_pct", side(|m| &m.stance_pct))
        .f64("swing_pct", side(|m| &m.swing_pct))
        .f64("double_support_pct", side(|m| &m.double_support_pct))
        .f64("peak_hip_flexion_deg", side(|m| &m.peak_hip_flexion_deg))
        .f64("peak_knee_flexion_deg", side(|m| &m.peak_knee_flexion_deg))
        .f64("vertical_peak1_bw", side(|m| &m.vertical_peak1_bw))
        .f64("vertical_valley_bw", side(|m| &m.vertical_valley_bw))
        .f64("vertical_peak2_bw", side(|m| &m.vertical_peak2_bw))
        .f64("ap_braking_peak_bw", side(|m| &m.ap_braking_peak_bw))
        .f64("ap_propulsive_peak_bw", side(|m| &m.ap_propulsive_peak_bw))
        .f64("propulsive_impulse_n_s", side(|m| &m.propulsive_impulse_n_s))
        .f64("theta_f_deg", side(|m| &m.theta_f_deg))
        .f64("i_epo_n_s", side(|m| &m.i_epo_n_s))
        .f64("i_epo_bw_s", side(|m| &m.i_epo_bw_s))
        .u64("strides_used", count(|m| &m.strides_used))
        .u64("strides_rejected", count(|m| &m.strides_rejected));
    t
}

fn session_table(summary: &SessionSummary) -> Table {
    use gaitlab_analysis::pipeline::CorrelationResult;
    let c = match &summary.correlation.result {
        CorrelationResult::Defined(c) => Some(c),
        CorrelationResult::Undefined { .. } => None,
    };
    let mut t = Table::default();
    t.str("session", vec![summary.id.clone()])
        .f64("mass_kg", vec![Some(summary.subject.mass_kg)])
        .f64("height_m", vec![Some(summary.subject.height_m)])
        .str("pushoff_side", vec![summary.subject.pushoff_side.to_string()])
        .u64("trials", vec![Some(summary.trials.len() as u64)])
        .u64("correlation_n", vec![c.map(|c| c.n as u64)])
        .f64("correlation_r", vec![c.map(|c| c.r)])
        .f64("correlation_p", vec![c.map(|c| c.p)])
        .f64("correlation_r2", vec![c.map(|c| c.r2)])
        .f64("slope_m_s_per_bw_s", vec![c.map(|c| c.slope)])
        .f64("intercept_m_s", vec![c.map(|c| c.intercept)]);
    t
}
