//! The coordination figure (thesis Fig. 14): the assisted side's hip and knee flexion against
//! the normalised gait-progression angle s = (θ − θ_s)/(θ_f − θ_s) of the unassisted stance
//! leg, one curve per trial, overlaid so the change with speed is visible.

use super::cycles::capitalise;
use super::style::{self, DrawResult, LegendEntry};
use super::{Figure, Made, Omitted};
use gaitlab_analysis::pipeline::TrialAnalysis;
use gaitlab_analysis::progression::CoordinationCurve;
use gaitlab_ingest::trial::Side;
use plotters::prelude::*;

pub const FILE: &str = "coordination.png";

/// Which curve of a trial a panel shows.
type CurveOf = fn(&CoordinationCurve) -> &Vec<f64>;

/// `trials` are the analysed trials in session order; `pushoff` is the unassisted side.
pub fn coordination(
    session: &str,
    pushoff: Side,
    trials: &[(&str, &TrialAnalysis)],
) -> DrawResult<Made> {
    let assisted = pushoff.other();
    let title = format!(
        "{session}: {assisted} (assisted) hip and knee against the normalised θ of the {pushoff} leg"
    );
    // Each trial keeps its position in the session, so its style matches the other
    // across-trial figures even when an earlier trial has no curve.
    let curves: Vec<(usize, &str, &TrialAnalysis, &CoordinationCurve)> = trials
        .iter()
        .enumerate()
        .filter_map(|(i, (n, a))| a.coordination.as_ref().map(|c| (i, *n, *a, c)))
        .collect();
    if curves.is_empty() {
        return Ok(Made::Omitted(Omitted {
            title,
            reason: "no trial has a coordination curve: it needs markers and force plates on both sides (see the warnings)".into(),
        }));
    }
    let caption = format!(
        "Thesis Fig. 14: during each {pushoff} single support (the {assisted} swing), the {assisted} hip and knee flexion (deg) against \
         s = (θ − θ_s)/(θ_f − θ_s), where θ is the {pushoff} stance leg's gait-progression angle and θ_s, θ_f its values at the {assisted} toe-off \
         and heel strike; mean over strides, one curve per trial."
    );
    let (png, w, h) = style::render_png(1100, 460, |root| {
        root.fill(&WHITE)?;
        let (top, body) = root.split_vertically(style::px(34.0));
        let (legend, body) = body.split_vertically(style::px(30.0));
        style::draw_title(&top, &title)?;
        let entries: Vec<LegendEntry> = curves
            .iter()
            .map(|(i, n, a, c)| LegendEntry {
                label: match a.metrics.speed_m_s {
                    Some(v) => format!("{n} ({v:.2} m/s, {} strides)", c.strides),
                    None => format!("{n} ({} strides)", c.strides),
                },
                style: style::trial_style(*i),
                line: true,
                marker: true,
                band: false,
            })
            .collect();
        style::draw_legend(&legend, &entries)?;
        let areas = body.split_evenly((1, 2));
        let panels: [(&str, String, CurveOf); 2] = [
            (
                "Hip",
                format!("{} hip flexion (deg)", capitalise(&assisted.to_string())),
                |c| &c.hip_flexion_deg,
            ),
            (
                "Knee",
                format!("{} knee flexion (deg)", capitalise(&assisted.to_string())),
                |c| &c.knee_flexion_deg,
            ),
        ];
        for ((caption, y_desc, get), area) in panels.iter().zip(&areas) {
            let Some(y) = style::range_of(
                curves
                    .iter()
                    .flat_map(|(_, _, _, c)| get(c).iter().copied()),
                false,
            ) else {
                style::draw_no_data(area, caption, "no data")?;
                continue;
            };
            let mut chart = style::build_chart(area, caption, 0f64..1f64, y)?;
            style::draw_mesh(
                &mut chart,
                &format!("Normalised θ of the {pushoff} leg, s (1)"),
                y_desc,
                11,
                Some(&|v: &f64| format!("{v:.1}")),
                None,
            )?;
            for (k, (i, _, _, c)) in curves.iter().enumerate() {
                style::draw_curve(&mut chart, &c.s, get(c), &style::trial_style(*i), 5, k)?;
            }
        }
        Ok(())
    })?;
    Ok(Made::Figure(Figure {
        file: FILE.into(),
        title,
        caption,
        width_px: w,
        height_px: h,
        png,
    }))
}
