//! `gaitlab fit SESSION --out DIR`: the walking model fitted to one subject (issue #3,
//! docs/subject-fit.md); the work itself is [`crate::subject_fit`], shared with `gaitlab run`'s
//! fit stage. Exit 0 with the fit's files written, 2 when no gait was found (nothing written),
//! 1 on unusable input.

use super::{Failure, Outcome};
use crate::subject_fit::{FitError, default_trial, fit_session};
use gaitlab_ingest::trial::Side;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct FitArgs {
    /// The session folder (holding session.toml).
    pub session: PathBuf,
    /// Output folder (created; never inside the session folder).
    #[arg(long)]
    pub out: PathBuf,
    /// The trial to fit (default: the one named Baseline, else the first of mode "normal").
    #[arg(long)]
    pub trial: Option<String>,
    /// The assisted side (default: the side that is not session.toml's push-off side).
    #[arg(long, value_parser = parse_side)]
    pub assisted_side: Option<Side>,
    /// No progress lines.
    #[arg(long)]
    pub quiet: bool,
}

fn parse_side(s: &str) -> Result<Side, String> {
    match s {
        "left" => Ok(Side::Left),
        "right" => Ok(Side::Right),
        _ => Err(format!("expected `left` or `right`, found `{s}`")),
    }
}

pub fn run(args: &FitArgs) -> Result<Outcome, Failure> {
    let folder = &args.session;
    super::run::check_out(&args.out, std::slice::from_ref(folder))?;
    let session =
        gaitlab_ingest::session::load_session(folder).map_err(|e| Failure::Input(e.to_string()))?;
    let trial = match &args.trial {
        Some(t) => t.clone(),
        None => default_trial(&session)
            .map_err(|e| Failure::Input(e.to_string()))?
            .to_string(),
    };
    let t = std::time::Instant::now();
    let quiet = args.quiet;
    let progress = move |r: &gaitlab_fit::optim::sqp::IterationRecord| {
        if !quiet {
            eprintln!(
                "fit: iteration {:3}  f {:.5}  violation {:.1e}  step α {:.1e}  evaluations {:5}  ({:.0} s)",
                r.iteration,
                r.f,
                r.violation,
                r.alpha,
                r.evaluations,
                t.elapsed().as_secs_f64()
            );
        }
    };
    let done = match fit_session(&session, &trial, args.assisted_side, &args.out, &progress) {
        Ok(d) => d,
        Err(FitError::NoGait(e)) => {
            eprintln!("gaitlab fit: {e}; nothing was written");
            return Ok(Outcome::SomeFailed);
        }
        Err(e) => return Err(Failure::Input(e.to_string())),
    };
    if !args.quiet {
        let g = &done.gait;
        println!(
            "{}: fitted in {:.0} s → {} (speed {:.3} m/s, step {:.3} m, cadence {:.1}, ρ {:.3})",
            session.config.subject.id,
            done.seconds,
            args.out.display(),
            g.metrics.speed_m_s,
            g.metrics.step_length_m,
            g.metrics.cadence_steps_min,
            g.spectral_radius
        );
    }
    Ok(Outcome::AllOk)
}
