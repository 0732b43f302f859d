//! `gaitlab process SESSION… --out DIR`: ingest + analysis of each session, in parallel.

use super::{Failure, Outcome};
use crate::batch::{BatchOptions, Feedback, SessionOutcome, Stages, run_sessions};
use gaitlab_analysis::pipeline::AnalysisSettings;
use gaitlab_ingest::session::discover_sessions;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct ProcessArgs {
    /// Session folders, or parents of several.
    #[arg(required = true)]
    pub paths: Vec<PathBuf>,
    /// Output folder: DIR/<id>/summary.json and DIR/<id>/tables/ (never inside an input folder).
    #[arg(long)]
    pub out: PathBuf,
}

/// Runs the per-session pipeline (the `process` stage only, always recomputed) over every
/// discovered session; returns the outcomes in discovery order.
pub fn process_all(
    paths: &[PathBuf],
    out: &std::path::Path,
) -> Result<Vec<SessionOutcome>, Failure> {
    let folders = discover_sessions(paths).map_err(Failure::Input)?;
    super::run::check_out(out, &folders)?;
    let opts = BatchOptions {
        settings: AnalysisSettings::default(),
        stages: Stages::PROCESS,
        skip_unchanged: false,
        force: true,
        feedback: Feedback::Quiet,
    };
    Ok(run_sessions(&folders, out, &opts))
}

pub fn run(args: &ProcessArgs) -> Result<Outcome, Failure> {
    let outcomes = process_all(&args.paths, &args.out)?;
    let mut failed = 0;
    for o in &outcomes {
        let name =
            o.id.clone()
                .unwrap_or_else(|| o.folder.display().to_string());
        match o.status {
            "ok" => println!(
                "{name}: ok ({:.2} s) → {}",
                o.seconds,
                o.output
                    .as_ref()
                    .map(|p| p.display().to_string())
                    .unwrap_or_default()
            ),
            _ => {
                failed += 1;
                println!("{name}: FAILED");
                for e in &o.errors {
                    eprintln!("{name}: {e}");
                }
            }
        }
    }
    Ok(if failed == 0 {
        Outcome::AllOk
    } else {
        Outcome::SomeFailed
    })
}
