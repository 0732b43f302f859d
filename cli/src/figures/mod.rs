//! The PNG figures of a session report (plotters, bitmap backend, embedded font).
//!
//! Which figures a session gets, their file names and captions live here; how each kind is
//! drawn lives in its own module, and the look they share in [`style`]. A figure whose data
//! are missing is not drawn empty: it is returned as [`Omitted`] with the reason, and the
//! report says so.

mod coordination;
mod correlation;
mod cycles;
pub mod eigenvalues;
pub mod fit;
pub mod gait;
mod metrics;
pub mod speed;
pub mod stabilization;
pub mod style;

pub use correlation::p_value;

use gaitlab_analysis::pipeline::{SessionSummary, TrialAnalysis};

/// One rendered figure.
pub struct Figure {
    /// File name inside the session's `figures/` folder.
    pub file: String,
    pub title: String,
    /// What the figure shows, in one or two sentences (the report's caption and alt text).
    pub caption: String,
    /// Device size of the PNG (2 × the logical size it is shown at).
    pub width_px: u32,
    pub height_px: u32,
    pub png: Vec<u8>,
}

/// A figure that was not drawn, and why.
pub struct Omitted {
    pub title: String,
    pub reason: String,
}

/// A figure, or the reason it is missing.
pub enum Made {
    Figure(Figure),
    Omitted(Omitted),
}

/// The figures of one trial.
pub struct TrialFigures {
    pub trial: String,
    pub figures: Vec<Made>,
}

/// Every figure of a session: the session-level ones (across trials) and each analysed
/// trial's own.
pub struct SessionFigures {
    pub session: Vec<Made>,
    pub trials: Vec<TrialFigures>,
}

impl SessionFigures {
    /// Every rendered figure, session-level first.
    pub fn all(&self) -> impl Iterator<Item = &Figure> {
        self.session
            .iter()
            .chain(self.trials.iter().flat_map(|t| t.figures.iter()))
            .filter_map(|m| match m {
                Made::Figure(f) => Some(f),
                Made::Omitted(_) => None,
            })
    }
}

/// A file-name-safe form of a trial name: ASCII letters, digits, `-` and `_` kept, anything
/// else `_`. Names are prefixed with the trial's position, so two names that map to the same
/// slug still get distinct files.
fn slug(name: &str) -> String {
    let s: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if s.is_empty() { "trial".into() } else { s }
}

/// Draws every figure of a session. A drawing failure (not missing data, which is
/// [`Omitted`]) is an error naming the figure.
pub fn session_figures(
    summary: &SessionSummary,
    analyses: &[(String, Result<TrialAnalysis, String>)],
) -> Result<SessionFigures, String> {
    let ok: Vec<(&str, &TrialAnalysis)> = analyses
        .iter()
        .filter_map(|(n, r)| r.as_ref().ok().map(|a| (n.as_str(), a)))
        .collect();
    let id = summary.id.as_str();
    let named = |what: &str, r: style::DrawResult<Made>| {
        r.map_err(|e| format!("figure {what}: cannot draw: {e}"))
    };
    let session = vec![
        named("metrics", metrics::per_trial_metrics(id, &summary.trials))?,
        named("iepo_speed", correlation::iepo_speed(id, summary))?,
        named(
            "coordination",
            coordination::coordination(id, summary.subject.pushoff_side, &ok),
        )?,
    ];
    let mut trials = Vec::new();
    for (i, (name, a)) in analyses.iter().enumerate() {
        let Ok(a) = a else { continue };
        let stem = format!("{:02}_{}", i + 1, slug(name));
        trials.push(TrialFigures {
            trial: name.clone(),
            figures: vec![
                named(
                    &format!("{stem}_grf"),
                    cycles::grf(id, name, a, &format!("{stem}_grf.png")),
                )?,
                named(
                    &format!("{stem}_angles"),
                    cycles::angles(id, name, a, &format!("{stem}_angles.png")),
                )?,
                named(
                    &format!("{stem}_theta"),
                    cycles::theta(id, name, a, &format!("{stem}_theta.png")),
                )?,
            ],
        });
    }
    Ok(SessionFigures { session, trials })
}

#[cfg(test)]
mod tests {
    use super::slug;

    #[test]
    fn slugs_are_file_name_safe() {
        assert_eq!(slug("20Fast"), "20Fast");
        assert_eq!(slug("walk 1/ä"), "walk_1__");
        assert_eq!(slug(""), "trial");
    }
}
