//! Time-normalised gait-cycle figures of one trial: vertical and AP ground reaction force in
//! body weights, and hip, knee and ankle angles, each the mean ± 1 SD over the used strides
//! of each side (0–100 % from heel strike to the next heel strike of the same side).

use super::style::{self, DrawResult, LegendEntry};
use super::{Figure, Made, Omitted};
use gaitlab_analysis::pipeline::{SideCycles, TrialAnalysis};
use gaitlab_analysis::strides::MeanCycle;
use gaitlab_ingest::trial::Side;
use plotters::prelude::*;

/// One panel: its caption, y-axis title (with unit), which curve of a side it shows, and
/// whether 0 must be inside the y range.
struct Panel {
    caption: &'static str,
    /// The x axis: the gait cycle, or (θ) the stance alone.
    x_desc: &'static str,
    y_desc: &'static str,
    curve: fn(&SideCycles) -> &MeanCycle,
    zero: bool,
}

const GRF: [Panel; 2] = [
    Panel {
        caption: "Vertical",
        x_desc: CYCLE,
        y_desc: "Vertical GRF (BW)",
        curve: |c| &c.vertical_grf_bw,
        zero: true,
    },
    Panel {
        caption: "Anterior–posterior (+ forward)",
        x_desc: CYCLE,
        y_desc: "AP GRF (BW)",
        curve: |c| &c.ap_grf_bw,
        zero: true,
    },
];

const ANGLES: [Panel; 3] = [
    Panel {
        caption: "Hip (+ flexion)",
        x_desc: CYCLE,
        y_desc: "Hip flexion (deg)",
        curve: |c| &c.hip_flexion_deg,
        zero: false,
    },
    Panel {
        caption: "Knee (+ flexion)",
        x_desc: CYCLE,
        y_desc: "Knee flexion (deg)",
        curve: |c| &c.knee_flexion_deg,
        zero: false,
    },
    Panel {
        caption: "Ankle (+ dorsiflexion)",
        x_desc: CYCLE,
        y_desc: "Ankle dorsiflexion (deg)",
        curve: |c| &c.ankle_dorsiflexion_deg,
        zero: false,
    },
];

const CYCLE: &str = "Gait cycle (%)";

const THETA: [Panel; 1] = [Panel {
    caption: "θ: vertical to the CoP → hip line (right-hand rule about +z)",
    x_desc: "Stance (%)",
    y_desc: "θ (deg)",
    curve: |c| &c.theta_stance_deg,
    zero: true,
}];

/// θ over stance of one trial (thesis §3.4).
pub fn theta(session: &str, trial: &str, a: &TrialAnalysis, file: &str) -> DrawResult<Made> {
    let title = format!("{session} · {trial}: gait-progression angle θ over stance, mean ± SD");
    if !has_data(a, &THETA) {
        return Ok(Made::Omitted(Omitted {
            title,
            reason: "no θ: it needs both a force plate (CoP) and the hip marker (see the warnings)"
                .into(),
        }));
    }
    let caption = "θ, the angle between the vertical and the line from the stance foot's CoP to the stance-side hip (thesis §3.4),                    signed by the right-hand rule about the lab's +z (right) axis: positive while the hip is behind the CoP, negative                    at push-off; over the stance (0 % = first loaded sample, 100 % = last); line = mean over the used strides, band = ± 1 SD.";
    draw(title, caption, file, 800, a, &THETA)
}

fn has_data(a: &TrialAnalysis, panels: &[Panel]) -> bool {
    a.cycles.values().any(|c| {
        panels
            .iter()
            .any(|p| (p.curve)(c).mean.iter().any(|v| v.is_finite()))
    })
}

/// Vertical and AP GRF of one trial.
pub fn grf(session: &str, trial: &str, a: &TrialAnalysis, file: &str) -> DrawResult<Made> {
    let title = format!("{session} · {trial}: ground reaction force, mean ± SD");
    if !has_data(a, &GRF) {
        return Ok(Made::Omitted(Omitted {
            title,
            reason: "no force-plate curve: no used stride has GRF data (see the warnings)".into(),
        }));
    }
    let caption = "Vertical and anterior–posterior ground reaction force on the body, in body weights (BW = m·g), over the gait cycle \
                   (0 % = heel strike, 100 % = the next heel strike of the same side); line = mean over the used strides, band = ± 1 SD.";
    draw(title, caption, file, 1000, a, &GRF)
}

/// Hip, knee and ankle angles of one trial.
pub fn angles(session: &str, trial: &str, a: &TrialAnalysis, file: &str) -> DrawResult<Made> {
    let title = format!("{session} · {trial}: sagittal joint angles, mean ± SD");
    if !has_data(a, &ANGLES) {
        return Ok(Made::Omitted(Omitted {
            title,
            reason: "no joint angles: the trial has no usable markers (see the warnings)".into(),
        }));
    }
    let caption = "Hip flexion, knee flexion and ankle dorsiflexion in degrees (flexion positive, docs/conventions.md) over the gait \
                   cycle; line = mean over the used strides, band = ± 1 SD.";
    draw(title, caption, file, 1200, a, &ANGLES)
}

fn draw(
    title: String,
    caption: &str,
    file: &str,
    width: u32,
    a: &TrialAnalysis,
    panels: &[Panel],
) -> DrawResult<Made> {
    let height = 440;
    let sides: Vec<(Side, &SideCycles)> = Side::BOTH
        .iter()
        .filter_map(|&s| a.cycles.get(&s).map(|c| (s, c)))
        .collect();
    let (png, w, h) = style::render_png(width, height, |root| {
        root.fill(&WHITE)?;
        let (top, body) = root.split_vertically(style::px(34.0));
        let (legend, body) = body.split_vertically(style::px(30.0));
        style::draw_title(&top, &title)?;
        let entries: Vec<LegendEntry> = sides
            .iter()
            .map(|(s, _)| {
                let n = a.metrics.strides_used.get(*s).unwrap_or(0);
                LegendEntry {
                    label: format!(
                        "{} mean ± SD ({n} stride{})",
                        capitalise(&s.to_string()),
                        if n == 1 { "" } else { "s" }
                    ),
                    style: style::side_style(*s),
                    line: true,
                    marker: true,
                    band: true,
                }
            })
            .collect();
        style::draw_legend(&legend, &entries)?;
        let areas = body.split_evenly((1, panels.len()));
        for (p, area) in panels.iter().zip(&areas) {
            let values = sides.iter().flat_map(|(_, c)| {
                let m = (p.curve)(c);
                m.mean
                    .iter()
                    .zip(&m.sd)
                    .flat_map(|(&mu, &sd)| [mu - sd.max(0.0), mu + sd.max(0.0), mu])
            });
            let Some(y) = style::range_of(values, p.zero) else {
                style::draw_no_data(area, p.caption, "no data")?;
                continue;
            };
            let mut chart = style::build_chart(area, p.caption, 0f64..100f64, y)?;
            style::draw_mesh(
                &mut chart,
                p.x_desc,
                p.y_desc,
                11,
                Some(&|v: &f64| format!("{v:.0}")),
                None,
            )?;
            if p.zero {
                style::draw_hline(&mut chart, 0.0, 100.0, 0.0)?;
            }
            for (s, c) in &sides {
                let m = (p.curve)(c);
                let xs = cycle_axis(m.mean.len());
                let lo: Vec<f64> = m.mean.iter().zip(&m.sd).map(|(mu, sd)| mu - sd).collect();
                let hi: Vec<f64> = m.mean.iter().zip(&m.sd).map(|(mu, sd)| mu + sd).collect();
                style::draw_band(&mut chart, &xs, &lo, &hi, style::side_style(*s).band())?;
            }
            // Lines over both bands, so neither side's band hides the other's mean.
            for (i, (s, c)) in sides.iter().enumerate() {
                let m = (p.curve)(c);
                style::draw_curve(
                    &mut chart,
                    &cycle_axis(m.mean.len()),
                    &m.mean,
                    &style::side_style(*s),
                    10,
                    5 * i,
                )?;
            }
        }
        Ok(())
    })?;
    Ok(Made::Figure(Figure {
        file: file.to_string(),
        title: title.clone(),
        caption: caption.to_string(),
        width_px: w,
        height_px: h,
        png,
    }))
}

/// 0–100 % over `n` evenly spaced points.
fn cycle_axis(n: usize) -> Vec<f64> {
    (0..n)
        .map(|j| 100.0 * j as f64 / (n.max(2) - 1) as f64)
        .collect()
}

pub(super) fn capitalise(s: &str) -> String {
    let mut c = s.chars();
    match c.next() {
        Some(f) => f.to_uppercase().chain(c).collect(),
        None => String::new(),
    }
}
