//! One session's model fit, the work shared by `gaitlab fit` and `gaitlab run`'s fit stage
//! (issue #3, docs/subject-fit.md): the trial analysed as `process` does; model parameters
//! scaled from the subject (Winter 2009) with the leg stiffness estimated from the plates;
//! the coordination patterns fitted to the subject's curves; the model's gait made to walk the
//! subject's speed and step length with the patterns and stance as close as the constraints
//! allow, subject to stability. Writes OUT/subject_fit.json (schema docs/outputs.md),
//! OUT/gait.json (the fitted gait; `gaitlab export` takes it), OUT/figures/fit_cycle.png
//! (thesis Fig. 9) and OUT/tables/table2.csv (a Table 2-style comparison), each atomically,
//! subject_fit.json last; nothing when no gait is found.

use crate::atomic;
use crate::figures;
use gaitlab_analysis::pipeline::{AnalysisSettings, TrialAnalysis, analyse_trial};
use gaitlab_fit::biped::TouchdownModel;
use gaitlab_fit::control::Gains;
use gaitlab_fit::gait::Gait;
use gaitlab_fit::optim::sqp::IterationRecord;
use gaitlab_fit::subject::coordination::{
    CoordinationFit, FitOptions, MeasuredCoordination, assisted_side, fit_coordination,
    heel_strike_offset, measured_coordination,
};
use gaitlab_fit::subject::model_fit::{
    FitTargets, MeasuredStride, ModelFit, ModelFitError, ModelFitSettings, SimulatedCycle,
    curve_rms, fit_model, simulated_cycle,
};
use gaitlab_fit::subject::scaling::{Scaled, scale_subject, trial_stiffness};
use gaitlab_ingest::session::{Session, TrialMode};
use gaitlab_ingest::trial::Side;
use serde_json::json;
use std::path::Path;

/// Value of subject_fit.json's `schema` field, and its layout version.
pub const SUBJECT_FIT_SCHEMA: &str = "gaitlab.subject_fit";
pub const SUBJECT_FIT_FORMAT_VERSION: u32 = 1;

/// The files a fit writes, relative to its output folder; subject_fit.json (written last)
/// says the fit is complete.
pub const FIT_FILES: [&str; 5] = [
    "gait.json",
    "figures/fit_cycle.png",
    "figures/poincare_eigenvalues.png",
    "tables/table2.csv",
    "subject_fit.json",
];

/// Why a session could not be fitted.
pub enum FitError {
    /// Unusable input: the trial, its analysis, the subject's data (the message names it).
    Input(String),
    /// The fit ran but found no gait meeting its constraints; nothing was written.
    NoGait(String),
    /// An output could not be written.
    Output(String),
}

impl std::fmt::Display for FitError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FitError::Input(m) | FitError::NoGait(m) | FitError::Output(m) => f.write_str(m),
        }
    }
}

/// A finished fit.
pub struct FitDone {
    pub gait: Gait,
    pub seconds: f64,
}

/// The trial a session's fit uses when none is named: the one called `Baseline` (the thesis
/// fits the Baseline), else the first trial walked at a constant belt speed.
pub fn default_trial(session: &Session) -> Result<&str, FitError> {
    let trials = &session.config.trials;
    trials
        .iter()
        .find(|t| t.name == "Baseline")
        .or_else(|| trials.iter().find(|t| t.mode == TrialMode::Normal))
        .map(|t| t.name.as_str())
        .ok_or_else(|| {
            FitError::Input(format!(
                "{}: no trial named Baseline and no trial of mode \"normal\" to fit",
                session.dir.join("session.toml").display()
            ))
        })
}

/// The six numbers subject_fit.json compares (`metrics.measured` / `metrics.simulated`).
#[derive(serde::Serialize, Clone, Copy)]
pub struct Six {
    pub speed_m_s: f64,
    pub cadence_steps_min: f64,
    pub step_length_m: f64,
    pub stance_pct: f64,
    pub peak_hip_deg: f64,
    pub peak_knee_deg: f64,
}

fn mean2(a: Option<f64>, b: Option<f64>) -> Option<f64> {
    match (a, b) {
        (Some(a), Some(b)) => Some(0.5 * (a + b)),
        (x, None) | (None, x) => x,
    }
}

/// The subject's numbers: speed, cadence, step length and stance as both sides' mean; peak
/// hip and knee flexion of the assisted side (the model's two-link leg).
fn measured_six(a: &TrialAnalysis, assisted: Side, file: &str) -> Result<Six, FitError> {
    let m = &a.metrics;
    let both = |p: &gaitlab_analysis::pipeline::PerSide<f64>, what: &str| {
        mean2(p.get(Side::Left), p.get(Side::Right))
            .ok_or_else(|| FitError::Input(format!("{file}: the analysis found no {what}")))
    };
    let side = |p: &gaitlab_analysis::pipeline::PerSide<f64>, what: &str| {
        p.get(assisted).ok_or_else(|| {
            FitError::Input(format!(
                "{file}: the analysis found no {what} on the assisted side"
            ))
        })
    };
    Ok(Six {
        speed_m_s: m
            .speed_m_s
            .ok_or_else(|| FitError::Input(format!("{file}: the trial has no walking speed")))?,
        cadence_steps_min: both(&m.cadence_steps_min, "cadence")?,
        step_length_m: both(&m.step_length_m, "step length")?,
        stance_pct: both(&m.stance_pct, "stance")?,
        peak_hip_deg: side(&m.peak_hip_flexion_deg, "peak hip flexion")?,
        peak_knee_deg: side(&m.peak_knee_flexion_deg, "peak knee flexion")?,
    })
}

fn simulated_six(g: &Gait) -> Six {
    let m = &g.metrics;
    Six {
        speed_m_s: m.speed_m_s,
        cadence_steps_min: m.cadence_steps_min,
        step_length_m: m.step_length_m,
        stance_pct: m.stance_pct,
        peak_hip_deg: m.peak_hip_deg,
        peak_knee_deg: m.peak_knee_deg,
    }
}

/// Fits the model to one trial of a session and writes the fit's files into `out`.
pub fn fit_session(
    session: &Session,
    trial_name: &str,
    assisted: Option<Side>,
    out: &Path,
    progress: &(dyn Fn(&IterationRecord) + Sync),
) -> Result<FitDone, FitError> {
    let toml = session.dir.join("session.toml");
    let cfg = session
        .config
        .trials
        .iter()
        .find(|t| t.name == trial_name)
        .ok_or_else(|| {
            FitError::Input(format!(
                "{}: no trial named `{trial_name}` (trials: {}); pass --trial NAME",
                toml.display(),
                session
                    .config
                    .trials
                    .iter()
                    .map(|t| t.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ))
        })?;
    let file = cfg
        .files
        .first()
        .map(|f| session.dir.join(f).display().to_string())
        .unwrap_or_else(|| trial_name.to_string());
    let subject = &session.config.subject;
    let trial = gaitlab_ingest::read::read_trial(session, cfg)
        .map_err(|e| FitError::Input(e.to_string()))?;
    let a = analyse_trial(
        &trial,
        cfg,
        subject,
        &session.config.lab,
        &AnalysisSettings::default(),
    )
    .map_err(|e| FitError::Input(e.to_string()))?;
    let subject_error = |e: String| FitError::Input(format!("{}: {e}", toml.display()));
    // k_leg = F_max / (l0 − l) against the subject's standing leg length (the scaled l0)
    // (the scaling without an estimate: the standing leg length, and the Table 1-scaled
    // stiffness the fit falls back to)
    let table1 = scale_subject(subject, None)
        .map_err(|e| subject_error(e.to_string()))?
        .params;
    let stiffness = trial_stiffness(&trial, &session.config.lab, &a, Some(table1.rest_length_m));
    let scaled = scale_subject(subject, stiffness.as_ref().map(|e| e.stiffness_n_m))
        .map_err(|e| subject_error(e.to_string()))?;
    // The fit walks the compliant touchdown: the only one of the model's touchdowns with a
    // stable gait family at a human's speed and joint loads (docs/RESULTS.md).
    let mut model = scaled.params;
    model.touchdown = TouchdownModel::Compliant;
    let side = assisted_side(subject.pushoff_side, assisted);
    let measured = measured_coordination(&a, side, model.thigh_length_m, scaled.anatomical_shank_m)
        .map_err(|e| FitError::Input(format!("{file}: {e}")))?;
    let data_fit = fit_coordination(&measured, &FitOptions::default(), Gains::default())
        .map_err(|e| FitError::Input(format!("{file}: {e}")))?;
    let six = measured_six(&a, side, &file)?;
    let targets = FitTargets {
        speed_m_s: six.speed_m_s,
        // on a treadmill the distance per step is speed × step time; the markers' step
        // length (heel strike to heel strike, 20 N events) is compared, not fitted
        step_length_m: 60.0 * six.speed_m_s / six.cadence_steps_min,
        stance_pct: six.stance_pct,
    };
    // the curves over the gait cycle the fit's cycle stage adds (Fig. 9's): none without a
    // mean stride of the assisted side
    let stride = a.cycles.get(&side).map(|c| MeasuredStride {
        hip_flexion_deg: c.hip_flexion_deg.mean.clone(),
        knee_flexion_deg: c.knee_flexion_deg.mean.clone(),
        vertical_grf_bw: c.vertical_grf_bw.mean.clone(),
        ap_grf_bw: c.ap_grf_bw.mean.clone(),
    });
    let fit_settings = ModelFitSettings::default();
    let t = std::time::Instant::now();
    let mut stiffness_source = scaled.stiffness_source;
    let mut stiffness_note = None;
    let fit_with = |model| {
        fit_model(
            model,
            &measured,
            stride.as_ref(),
            &targets,
            &fit_settings,
            progress,
        )
    };
    let fitted = match fit_with(model) {
        // The library gait's family can end short of the plates' estimate (measured: the
        // 1.10 m/s gait has no periodic orbit 0.5 % stiffer under its patterns, where it still
        // has one 3 % softer). Its models are Table 1-scaled, so the subject's Table 1-scaled
        // stiffness is the library's own, Froude-similar: the start carries there exactly.
        Err(e @ ModelFitError::Start { .. }) if stiffness.is_some() => {
            let table1 = table1.stiffness_n_m;
            stiffness_note = Some(format!(
                "the plates' estimate is out of the start's reach ({e}); the Table 1-scaled \
                 {table1:.0} N/m is used"
            ));
            stiffness_source = "table1_scaled";
            model.stiffness_n_m = table1;
            fit_with(model)
        }
        r => r,
    }
    .map_err(|e| FitError::NoGait(format!("{}: {e}", session.dir.display())))?;
    let seconds = t.elapsed().as_secs_f64();
    let cycle = simulated_cycle(&fitted.gait).ok_or_else(|| {
        FitError::NoGait(format!(
            "{}: the fitted gait does not repeat two cycles (please report this)",
            session.dir.display()
        ))
    })?;
    let fit = Fit {
        session,
        trial: trial_name,
        a: &a,
        side,
        scaled: &scaled,
        stiffness_estimate: stiffness.as_ref().map(|e| e.stiffness_n_m),
        stiffness_source,
        stiffness_note,
        measured: &measured,
        data_fit: &data_fit,
        six: &six,
        fitted: &fitted,
        settings: &fit_settings,
        cycle: &cycle,
        seconds,
    };
    write_outputs(&fit, out)?;
    Ok(FitDone {
        gait: fitted.gait,
        seconds,
    })
}

/// Everything subject_fit.json and its figure and table are made from.
struct Fit<'a> {
    session: &'a Session,
    trial: &'a str,
    a: &'a TrialAnalysis,
    side: Side,
    scaled: &'a Scaled,
    stiffness_estimate: Option<f64>,
    /// `estimated` or `table1_scaled`, and why the estimate was not used when it was not.
    stiffness_source: &'static str,
    stiffness_note: Option<String>,
    measured: &'a MeasuredCoordination,
    data_fit: &'a CoordinationFit,
    six: &'a Six,
    fitted: &'a ModelFit,
    settings: &'a ModelFitSettings,
    cycle: &'a SimulatedCycle,
    seconds: f64,
}

fn write_outputs(f: &Fit, out: &Path) -> Result<(), FitError> {
    let Fit {
        session,
        trial,
        a,
        side,
        scaled,
        stiffness_estimate,
        stiffness_source,
        ref stiffness_note,
        measured,
        data_fit,
        six,
        fitted,
        settings,
        cycle,
        seconds,
    } = *f;
    let g = &fitted.gait;
    let sim = simulated_six(g);
    let measured_cycle = a.cycles.get(&side);
    let unassisted_cycle = a.cycles.get(&side.other());
    let rms = |s: &[f64], m: Option<&gaitlab_analysis::strides::MeanCycle>| {
        m.and_then(|m| curve_rms(s, &m.mean))
    };
    let over_cycle = json!({
        "assisted_hip_flexion_deg": rms(&cycle.hip_flexion_deg, measured_cycle.map(|c| &c.hip_flexion_deg)),
        "assisted_knee_flexion_deg": rms(&cycle.knee_flexion_deg, measured_cycle.map(|c| &c.knee_flexion_deg)),
        "assisted_vertical_grf_bw": rms(&cycle.vertical_grf_bw, measured_cycle.map(|c| &c.vertical_grf_bw)),
        "assisted_ap_grf_bw": rms(&cycle.ap_grf_bw, measured_cycle.map(|c| &c.ap_grf_bw)),
        "unassisted_vertical_grf_bw": unassisted_cycle.and_then(|c| shifted_rms(&cycle.unassisted_vertical_grf_bw, &c.vertical_grf_bw.mean, a, side)),
        "unassisted_ap_grf_bw": unassisted_cycle.and_then(|c| shifted_rms(&cycle.unassisted_ap_grf_bw, &c.ap_grf_bw.mean, a, side)),
    });
    let rel = |s: f64, m: f64| 100.0 * (s - m) / m;
    let names = ["assisted_hip", "assisted_knee", "unassisted_hip"];
    let doc = json!({
        "schema": SUBJECT_FIT_SCHEMA,
        "format_version": SUBJECT_FIT_FORMAT_VERSION,
        "gaitlab_version": env!("CARGO_PKG_VERSION"),
        "session": session.dir.display().to_string(),
        "subject": {
            "id": session.config.subject.id,
            "body_mass_kg": session.config.subject.body_mass_kg,
            "height_m": session.config.subject.height_m,
        },
        "trial": trial,
        "assisted_side": side.to_string(),
        "model": g.model,
        "model_sources": {
            "scaling": "winter_2009",
            "lengths": {"thigh": scaled.length_sources[0], "shank": scaled.length_sources[1], "leg": scaled.length_sources[2]},
            "anatomical_shank_m": scaled.anatomical_shank_m,
            "stiffness": stiffness_source,
            "stiffness_estimate_n_m": stiffness_estimate,
            "stiffness_note": stiffness_note,
            "touchdown": "compliant",
        },
        "coordination": {
            "fitted_to_data": data_fit.coordination,
            "data_fit_residuals": data_fit.residuals,
            "gait": g.coordination,
            "strides": measured.strides,
        },
        "metrics": { "measured": six, "simulated": sim },
        "residuals": {
            "metrics_pct": {
                "speed_m_s": rel(sim.speed_m_s, six.speed_m_s),
                "cadence_steps_min": rel(sim.cadence_steps_min, six.cadence_steps_min),
                "step_length_m": rel(sim.step_length_m, six.step_length_m),
                "stance_pct": rel(sim.stance_pct, six.stance_pct),
                "peak_hip_deg": rel(sim.peak_hip_deg, six.peak_hip_deg),
                "peak_knee_deg": rel(sim.peak_knee_deg, six.peak_knee_deg),
            },
            "coordination_rms_deg": names.iter().zip(fitted.coordination_rms_deg).map(|(n, v)| (n.to_string(), json!(v))).collect::<serde_json::Map<_, _>>(),
            "over_cycle_rms": over_cycle,
        },
        "gait": {
            "file": "gait.json",
            "spectral_radius": g.spectral_radius,
            "stability_margin_met": fitted.stability_margin_met,
            "cycle_fitted": fitted.cycle_fitted,
            "fixed_point_residual": g.fixed_point_residual,
            "peak_torque_nm": g.metrics.peak_torque,
            "vertical_grf_peaks": [g.metrics.vertical_grf_peaks_assisted, g.metrics.vertical_grf_peaks_unassisted],
        },
        "optimisation": {
            "start": fitted.start,
            "start_spectral_radius": fitted.start_spectral_radius,
            "start_speed_m_s": fitted.start_speed_m_s,
            "stages": fitted.stages,
            "constraints": fitted.constraints.iter().map(|(n, v, l)| json!({"name": n, "value": v, "multiplier": l})).collect::<Vec<_>>(),
            "settings": settings,
            "seconds": seconds,
        },
        "conventions": "docs/subject-fit.md (model fit), docs/MODEL.md (model), docs/conventions.md (lab angles)",
    });
    let mut gait = g.clone();
    gait.provenance = json!({
        "command": "gaitlab fit",
        "session": session.dir.display().to_string(),
        "trial": trial,
        "start": fitted.start,
    });
    let fig = figures::fit::fit_cycle(&session.config.subject.id, trial, a, side, cycle)
        .map_err(|e| FitError::Output(format!("figure fit_cycle.png: {e}")))?;
    let eig = figures::eigenvalues::eigenvalues(
        g,
        &format!("{} · {trial}", session.config.subject.id),
        Some(settings.design.stability_margin),
    )
    .map_err(|e| FitError::Output(format!("figure {}: {e}", figures::eigenvalues::FILE)))?;
    let mut table = String::from("quantity,unit,measured,simulated,difference_pct\n");
    for (q, u, m, s) in [
        ("speed", "m/s", six.speed_m_s, sim.speed_m_s),
        (
            "cadence",
            "steps/min",
            six.cadence_steps_min,
            sim.cadence_steps_min,
        ),
        ("step length", "m", six.step_length_m, sim.step_length_m),
        ("stance", "% of cycle", six.stance_pct, sim.stance_pct),
        (
            "peak hip flexion (assisted)",
            "deg",
            six.peak_hip_deg,
            sim.peak_hip_deg,
        ),
        (
            "peak knee flexion (assisted)",
            "deg",
            six.peak_knee_deg,
            sim.peak_knee_deg,
        ),
    ] {
        table += &format!("{q},{u},{m:.4},{s:.4},{:.2}\n", rel(s, m));
    }
    let write = |p: &Path, bytes: &[u8]| {
        atomic::write_file(p, bytes)
            .map_err(|e| FitError::Output(format!("{}: cannot write: {e}", p.display())))
    };
    write(&out.join("gait.json"), gait.to_json().as_bytes())?;
    write(&out.join("figures").join(&fig.file), &fig.png)?;
    write(&out.join("figures").join(&eig.file), &eig.png)?;
    write(&out.join("tables").join("table2.csv"), table.as_bytes())?;
    let mut text = serde_json::to_string_pretty(&doc).expect("the fit serialises");
    text.push('\n');
    // last, so a subject_fit.json always has its gait and figures beside it
    write(&out.join("subject_fit.json"), text.as_bytes())
}

/// RMS of the unassisted leg's simulated curve (0 % = the assisted touchdown) against the
/// unassisted side's measured mean cycle (0 % = its own heel strike), the latter shifted by
/// the mean offset of the assisted heel strike within an unassisted stride.
fn shifted_rms(sim: &[f64], measured: &[f64], a: &TrialAnalysis, assisted: Side) -> Option<f64> {
    let o = heel_strike_offset(a, assisted)?;
    if measured.len() < 2 {
        return None;
    }
    let n = measured.len();
    let shifted: Vec<f64> = (0..sim.len())
        .map(|j| {
            let p = (j as f64 / (sim.len() - 1) as f64 + o).fract() * (n - 1) as f64;
            let k = (p.floor() as usize).min(n - 2);
            let w = p - k as f64;
            measured[k] + w * (measured[k + 1] - measured[k])
        })
        .collect();
    curve_rms(sim, &shifted)
}
