//! `gaitlab run`: discover session folders and take each through the pipeline's stages.
//!
//! The stages, in run order: `process` (ingest + analysis, tables, per-session summary.json),
//! `fit` (the model fitted to the Baseline, `<id>/fit/`), `export` (the fitted controller,
//! `<id>/export/`) and `report` (figures and report.html, with the fit and the controller's
//! parameters when those are current). One bad session never stops the others: each is
//! reported with its cause in `DIR/summary.json`, `DIR/index.html` and on stderr, and the exit
//! code is 2. A stage whose inputs are unchanged since its outputs were written is kept
//! (content hash, docs/outputs.md) unless `--force`.

use super::{Failure, Outcome};
use crate::atomic;
use crate::batch::{BatchOptions, Feedback, SessionOutcome, Stages, run_sessions};
use crate::report::index::{IndexEntry, render_index, report_link, session_link};
use gaitlab_analysis::pipeline::AnalysisSettings;
use gaitlab_ingest::session::discover_sessions;
use serde::Serialize;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
pub struct RunArgs {
    /// Session folders, or parents of several (searched recursively for session.toml).
    #[arg(required = true)]
    pub paths: Vec<PathBuf>,
    /// Output folder (never inside an input session folder).
    #[arg(long)]
    pub out: PathBuf,
    /// The stages to run, comma-separated, in any order (they run as process, fit, export,
    /// report): process (summary.json, tables), fit (the model fitted to the Baseline, fit/;
    /// one to three minutes per session), export (the fitted controller, export/), report
    /// (figures, report.html). Default: all four; process,report takes seconds.
    #[arg(long, default_value = "process,fit,export,report")]
    pub stages: String,
    /// Sessions run at once, each with this many threads for its parallel work (the trials,
    /// the fits' finite differences; default: one per CPU core).
    #[arg(long, value_name = "N")]
    pub jobs: Option<usize>,
    /// Redo every stage even when a session's inputs are unchanged since its outputs were
    /// written.
    #[arg(long)]
    pub force: bool,
    /// Print the batch summary as JSON on stdout instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Print nothing but errors (no progress, no table).
    #[arg(long)]
    pub quiet: bool,
}

#[derive(Serialize)]
struct BatchEntry<'a> {
    #[serde(flatten)]
    outcome: &'a SessionOutcome,
    #[serde(skip_serializing_if = "Option::is_none")]
    summary: Option<&'a serde_json::Value>,
    /// The model fit's headline (fit/subject_fit.json has the rest).
    #[serde(skip_serializing_if = "Option::is_none")]
    fit: Option<serde_json::Value>,
}

#[derive(Serialize)]
struct Batch<'a> {
    gaitlab_version: &'static str,
    stages: Vec<&'static str>,
    sessions: Vec<BatchEntry<'a>>,
    /// Speed against push-off I_EPO pooled over every processed session.
    pooled: Pooled,
}

#[derive(Serialize)]
struct Pooled {
    sessions: usize,
    /// One pair per trial: the push-off side's I_EPO (BW·s) and the trial's speed.
    trials: gaitlab_analysis::pipeline::CorrelationSummary,
    /// One pair per used stride of each session's push-off side.
    strides: gaitlab_analysis::pipeline::CorrelationSummary,
}

/// Pools the sessions' summaries (read from their summary.json values, so sessions kept
/// unchanged from an earlier run count too).
fn pool(summaries: &[&serde_json::Value]) -> Pooled {
    let (mut tx, mut ty, mut sx, mut sy) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for s in summaries {
        let side = s["subject"]["pushoff_side"].as_str().unwrap_or("");
        for t in s["trials"].as_array().into_iter().flatten() {
            if let (Some(x), Some(y)) = (t["i_epo_bw_s"][side].as_f64(), t["speed_m_s"].as_f64()) {
                tx.push(x);
                ty.push(y);
            }
        }
        for p in s["pushoff_stride_pairs"].as_array().into_iter().flatten() {
            if let (Some(x), Some(y)) = (p[0].as_f64(), p[1].as_f64()) {
                sx.push(x);
                sy.push(y);
            }
        }
    }
    Pooled {
        sessions: summaries.len(),
        trials: gaitlab_analysis::pipeline::correlate(&tx, &ty),
        strides: gaitlab_analysis::pipeline::correlate(&sx, &sy),
    }
}

/// Refuses an output folder inside (or equal to) an input session folder.
pub fn check_out(out: &Path, sessions: &[PathBuf]) -> Result<(), Failure> {
    let abs = |p: &Path| std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
    let out_abs = abs(out);
    for s in sessions {
        if out_abs.starts_with(abs(s)) {
            return Err(Failure::Input(format!(
                "--out {} is inside the session folder {}; gaitlab never writes into input folders",
                out.display(),
                s.display()
            )));
        }
    }
    Ok(())
}

pub fn run(args: &RunArgs) -> Result<Outcome, Failure> {
    let stages = Stages::parse(&args.stages).map_err(Failure::Input)?;
    if args.jobs == Some(0) {
        return Err(Failure::Input("--jobs must be at least 1".into()));
    }
    let folders = discover_sessions(&args.paths).map_err(Failure::Input)?;
    check_out(&args.out, &folders)?;
    // indicatif would hide its bars by itself off a terminal; choosing here lets CI logs
    // and pipes get plain lines instead of nothing.
    let feedback = if args.quiet {
        Feedback::Quiet
    } else if std::io::stderr().is_terminal() {
        Feedback::Bars(indicatif::MultiProgress::new())
    } else {
        Feedback::Log
    };
    let opts = BatchOptions {
        settings: AnalysisSettings::default(),
        stages,
        skip_unchanged: true,
        force: args.force,
        feedback,
    };
    let outcomes = match args.jobs {
        Some(n) => rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .map_err(|e| Failure::Input(format!("cannot start {n} worker threads: {e}")))?
            .install(|| run_sessions(&folders, &args.out, &opts)),
        None => run_sessions(&folders, &args.out, &opts),
    };

    let batch = Batch {
        gaitlab_version: env!("CARGO_PKG_VERSION"),
        stages: stages.names(),
        sessions: outcomes
            .iter()
            .map(|o| BatchEntry {
                outcome: o,
                summary: o.summary.as_ref(),
                fit: o.fit.as_ref().map(fit_headline),
            })
            .collect(),
        pooled: pool(
            &outcomes
                .iter()
                .filter_map(|o| o.summary.as_ref())
                .collect::<Vec<_>>(),
        ),
    };
    let json = serde_json::to_string_pretty(&batch)
        .map_err(|e| Failure::Input(format!("summary.json: {e}")))?;
    let summary_path = args.out.join("summary.json");
    atomic::write_file(&summary_path, json.as_bytes())
        .map_err(|e| Failure::Input(format!("cannot write {}: {e}", summary_path.display())))?;
    let index_path = args.out.join("index.html");
    let entries: Vec<IndexEntry<'_>> = outcomes
        .iter()
        .map(|o| IndexEntry {
            id: o.id.as_deref(),
            folder: &o.folder,
            status: o.status,
            errors: &o.errors,
            report: o
                .report
                .as_ref()
                .filter(|p| p.is_file())
                .and(o.id.as_deref())
                .map(report_link),
            summary: o.summary.as_ref(),
            seconds: o.seconds,
            skipped: o.unchanged(),
            fit: o.fit.as_ref(),
            fit_link: o
                .fit
                .as_ref()
                .and(o.id.as_deref())
                .map(|id| session_link(id, "fit/subject_fit.json")),
            controller_link: o
                .stages
                .get("export")
                .filter(|s| matches!(**s, "written" | "unchanged"))
                .and(o.id.as_deref())
                .map(|id| session_link(id, "export/controller.json")),
        })
        .collect();
    let html = render_index(&entries, &stages.names()).map_err(Failure::Input)?;
    atomic::write_file(&index_path, html.as_bytes())
        .map_err(|e| Failure::Input(format!("cannot write {}: {e}", index_path.display())))?;

    let failed = outcomes.iter().filter(|o| o.status != "ok").count();
    if args.json {
        println!("{json}");
    } else if !args.quiet {
        print_table(&outcomes);
        println!(
            "{} session(s): {} ok, {failed} failed; wrote {} and {}",
            outcomes.len(),
            outcomes.len() - failed,
            summary_path.display(),
            index_path.display()
        );
    }
    for o in outcomes.iter().filter(|o| o.status != "ok") {
        for e in &o.errors {
            eprintln!("{}: {e}", o.name());
        }
    }
    Ok(if failed == 0 {
        Outcome::AllOk
    } else {
        Outcome::SomeFailed
    })
}

/// What summary.json holds of a session's fit: the trial, the measured and simulated metrics
/// and their differences, the gait's stability, and where the full record is.
fn fit_headline(f: &serde_json::Value) -> serde_json::Value {
    serde_json::json!({
        "file": "fit/subject_fit.json",
        "trial": f["trial"],
        "assisted_side": f["assisted_side"],
        "metrics": f["metrics"],
        "residuals_pct": f["residuals"]["metrics_pct"],
        "spectral_radius": f["gait"]["spectral_radius"],
        "fixed_point_residual": f["gait"]["fixed_point_residual"],
    })
}

fn fmt(v: Option<f64>, digits: usize) -> String {
    v.map(|x| format!("{x:.digits$}"))
        .unwrap_or_else(|| "–".into())
}

/// The final summary: one line per session.
fn print_table(outcomes: &[SessionOutcome]) {
    println!(
        "{:<20} {:<7} {:>6} {:>13} {:>8} {:<32} {:>7}",
        "session", "status", "trials", "speed m/s", "r(IEPO)", "stages", "time s"
    );
    for o in outcomes {
        let s = o.summary.as_ref();
        let trials = s.and_then(|s| s["trials"].as_array());
        let speeds: Vec<f64> = trials
            .map(|t| t.iter().filter_map(|t| t["speed_m_s"].as_f64()).collect())
            .unwrap_or_default();
        let speed = match (
            speeds.iter().copied().reduce(f64::min),
            speeds.iter().copied().reduce(f64::max),
        ) {
            (Some(lo), Some(hi)) if hi - lo >= 5e-4 => format!("{lo:.2}–{hi:.2}"),
            (Some(lo), _) => fmt(Some(lo), 3),
            _ => "–".into(),
        };
        let r = s.and_then(|s| s["correlation"]["r"].as_f64());
        let stages = o
            .stages
            .iter()
            .map(|(k, v)| format!("{k} {v}"))
            .collect::<Vec<_>>()
            .join(", ");
        println!(
            "{:<20} {:<7} {:>6} {:>13} {:>8} {:<32} {:>7.2}",
            o.name(),
            o.status,
            trials.map_or(0, Vec::len),
            speed,
            fmt(r, 3),
            if stages.is_empty() {
                "–".into()
            } else {
                stages
            },
            o.seconds
        );
    }
}
