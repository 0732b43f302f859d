//! The speed–push-off figure (thesis Fig. 15b): walking speed against the push-off side's
//! effective push-off impulse I_EPO (BW·s), one point per trial, with the least-squares line
//! and r, p, R² of `summary.correlation` (the figure draws what the analysis computed; it
//! never recomputes the statistics).

use super::style::{self, DrawResult, LegendEntry, Marker, SeriesStyle};
use super::{Figure, Made, Omitted};
use gaitlab_analysis::pipeline::{CorrelationResult, SessionSummary};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

pub const FILE: &str = "iepo_speed.png";

pub fn iepo_speed(session: &str, summary: &SessionSummary) -> DrawResult<Made> {
    let side = summary.subject.pushoff_side;
    let title = format!("{session}: walking speed against the {side} (push-off side) I_EPO");
    // The same pairs the correlation was computed over: trials with both values.
    let points: Vec<(usize, &str, f64, f64)> = summary
        .trials
        .iter()
        .enumerate()
        .filter_map(|(i, t)| Some((i, t.name.as_str(), t.i_epo_bw_s.get(side)?, t.speed_m_s?)))
        .collect();
    if points.is_empty() {
        return Ok(Made::Omitted(Omitted {
            title,
            reason: format!(
                "no trial has both a speed and an I_EPO of the {side} side (see the warnings)"
            ),
        }));
    }
    let (stats, line) = match &summary.correlation.result {
        CorrelationResult::Defined(c) => (
            format!(
                "r = {:.3}, p = {}, R² = {:.3}, n = {}",
                c.r,
                p_value(c.p),
                c.r2,
                c.n
            ),
            Some((
                c.slope,
                c.intercept,
                format!(
                    "least squares: speed = {:.2} · I_EPO + {:.3} m/s",
                    c.slope, c.intercept
                ),
            )),
        ),
        CorrelationResult::Undefined { undefined, .. } => {
            (format!("correlation undefined: {undefined}"), None)
        }
    };
    let caption = format!(
        "Thesis Fig. 15b: each point is one trial's walking speed (m/s) against the mean effective push-off impulse of the {side} side, \
         I_EPO = propulsive impulse · sin(−θ_f) / (m·g), in BW·s; {stats}."
    );
    let point_style = SeriesStyle {
        color: style::INK,
        dash: style::Dash::Solid,
        marker: Marker::Circle,
    };
    let line_style = SeriesStyle {
        color: RGBColor(213, 94, 0),
        dash: style::Dash::Dashed,
        marker: Marker::Diamond,
    };
    let (png, w, h) = style::render_png(820, 540, |root| {
        root.fill(&WHITE)?;
        let (top, body) = root.split_vertically(style::px(34.0));
        let (legend, body) = body.split_vertically(style::px(30.0));
        style::draw_title(&top, &title)?;
        let mut entries = vec![LegendEntry {
            label: "trial".into(),
            style: point_style,
            line: false,
            marker: true,
            band: false,
        }];
        if let Some((_, _, label)) = &line {
            entries.push(LegendEntry {
                label: label.clone(),
                style: line_style,
                line: true,
                marker: false,
                band: false,
            });
        }
        style::draw_legend(&legend, &entries)?;
        let (x0, x1) =
            style::range_of(points.iter().map(|p| p.2), false).expect("points are finite");
        // Extra room to the right for the trial labels, and above for the statistics.
        let x1 = x1 + 0.12 * (x1 - x0);
        let (y0, y1) =
            style::range_of(points.iter().map(|p| p.3), false).expect("points are finite");
        let y1 = y1 + 0.12 * (y1 - y0);
        let mut chart = style::build_chart(&body, "", x0..x1, (y0, y1))?;
        let fmt = style::tick_formatter(x1 - x0);
        style::draw_mesh(
            &mut chart,
            &format!("I_EPO, {side} side (BW·s)"),
            "Walking speed (m/s)",
            7,
            Some(&fmt),
            None,
        )?;
        if let Some((slope, intercept, _)) = &line {
            let xs = [x0, x1];
            let ys = xs.map(|x| slope * x + intercept);
            style::draw_curve(&mut chart, &xs, &ys, &line_style, 0, 0)?;
        }
        let xy: Vec<(f64, f64)> = points.iter().map(|p| (p.2, p.3)).collect();
        style::draw_markers(
            &mut chart,
            &xy,
            Marker::Circle,
            style::px(5.0),
            point_style.color,
        )?;
        let label_font = style::text(11.5).pos(Pos::new(HPos::Left, VPos::Center));
        chart.draw_series(points.iter().map(|p| {
            EmptyElement::at((p.2, p.3))
                + Text::new(
                    p.1.to_string(),
                    (style::px(9.0), -style::px(9.0)),
                    label_font.clone(),
                )
        }))?;
        // The statistics in the headroom kept above the highest point.
        let at = ((x0 + x1) / 2.0, y1 - 0.045 * (y1 - y0));
        chart.draw_series(std::iter::once(Text::new(
            stats.clone(),
            at,
            style::text(12.5).pos(Pos::new(HPos::Center, VPos::Center)),
        )))?;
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

/// p with 3 significant digits, or "< 0.001".
pub fn p_value(p: f64) -> String {
    if p < 0.001 {
        "< 0.001".into()
    } else {
        format!("{p:.3}")
    }
}

#[cfg(test)]
mod tests {
    use super::p_value;

    #[test]
    fn small_p_values_are_bounded() {
        assert_eq!(p_value(0.0001), "< 0.001");
        assert_eq!(p_value(0.4284), "0.428");
    }
}
