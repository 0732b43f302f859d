//! `gaitlab run`: discover session folders and take each through the pipeline.
//!
//! Stages built so far: validation and `process` (ingest + analysis, tables, per-session
//! summary.json). One bad session never stops the others: each is reported with its cause in
//! `OUT/summary.json` and on stderr, and the exit code is 2. Later stages (fit, report, export)
//! land here as they are built.

use super::{Failure, Outcome};
use crate::atomic;
use crate::batch::SessionOutcome;
use serde::Serialize;
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
pub struct RunArgs {
    /// Session folders, or parents of several (searched recursively for session.toml).
    #[arg(required = true)]
    pub paths: Vec<PathBuf>,
    /// Output folder (never inside an input session folder).
    #[arg(long)]
    pub out: PathBuf,
    /// Print the batch summary as JSON on stdout instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Print nothing but errors.
    #[arg(long)]
    pub quiet: bool,
}

#[derive(Serialize)]
struct BatchEntry<'a> {
    #[serde(flatten)]
    outcome: &'a SessionOutcome,
    #[serde(skip_serializing_if = "Option::is_none")]
    summary: Option<&'a gaitlab_analysis::pipeline::SessionSummary>,
}

#[derive(Serialize)]
struct Batch<'a> {
    gaitlab_version: &'static str,
    sessions: Vec<BatchEntry<'a>>,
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

fn fmt(v: Option<f64>, digits: usize) -> String {
    v.map(|x| format!("{x:.digits$}")).unwrap_or_else(|| "–".into())
}

pub fn run(args: &RunArgs) -> Result<Outcome, Failure> {
    let outcomes = super::process::process_all(&args.paths, &args.out)?;
    let batch = Batch {
        gaitlab_version: env!("CARGO_PKG_VERSION"),
        sessions: outcomes.iter().map(|o| BatchEntry { outcome: o, summary: o.summary.as_ref() }).collect(),
    };
    let json = serde_json::to_string_pretty(&batch).map_err(|e| Failure::Input(format!("summary.json: {e}")))?;
    let path = args.out.join("summary.json");
    atomic::write_file(&path, json.as_bytes()).map_err(|e| Failure::Input(format!("cannot write {}: {e}", path.display())))?;

    let failed = outcomes.iter().filter(|o| o.status != "ok").count();
    if args.json {
        println!("{json}");
    } else if !args.quiet {
        println!("{:<20} {:<7} {:>6} {:>10} {:>8} {:>7}", "session", "status", "trials", "speed m/s", "r(IEPO)", "time s");
        for o in &outcomes {
            let id = o.id.clone().unwrap_or_else(|| o.folder.display().to_string());
            let (n, speed, r) = match &o.summary {
                Some(s) => {
                    let speed = s.trials.first().and_then(|t| t.speed_m_s);
                    let r = match &s.correlation.result {
                        gaitlab_analysis::pipeline::CorrelationResult::Defined(c) => Some(c.r),
                        _ => None,
                    };
                    (s.trials.len(), speed, r)
                }
                None => (0, None, None),
            };
            println!("{id:<20} {:<7} {n:>6} {:>10} {:>8} {:>7.2}", o.status, fmt(speed, 3), fmt(r, 3), o.seconds);
        }
        println!("{} session(s): {} ok, {failed} failed; wrote {}", outcomes.len(), outcomes.len() - failed, path.display());
    }
    for o in outcomes.iter().filter(|o| o.status != "ok") {
        let id = o.id.clone().unwrap_or_else(|| o.folder.display().to_string());
        for e in &o.errors {
            eprintln!("{id}: {e}");
        }
    }
    Ok(if failed == 0 { Outcome::AllOk } else { Outcome::SomeFailed })
}
