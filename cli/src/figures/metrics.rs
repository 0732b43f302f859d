//! Per-trial metrics across a session's trials (the protocol's five: Baseline, PA, 20Fast,
//! 40Fast, 60Fast): cadence, step length, stance and double support, peak hip and knee
//! flexion, each per side, so asymmetries and the trend with speed show at a glance.

use super::cycles::capitalise;
use super::style::{self, DrawResult, LegendEntry};
use super::{Figure, Made, Omitted};
use gaitlab_analysis::pipeline::{PerSide, TrialMetrics};
use gaitlab_ingest::trial::Side;
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint, Ranged};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

pub const FILE: &str = "metrics.png";

struct Panel {
    caption: &'static str,
    y_desc: &'static str,
    get: fn(&TrialMetrics) -> &PerSide<f64>,
    /// The smallest y span shown: about the between-stride variability of healthy walking,
    /// so a panel never magnifies a difference smaller than that.
    min_span: f64,
}

const PANELS: [Panel; 6] = [
    Panel {
        caption: "Cadence",
        y_desc: "Cadence (steps/min)",
        get: |m| &m.cadence_steps_min,
        min_span: 4.0,
    },
    Panel {
        caption: "Step length",
        y_desc: "Step length (m)",
        get: |m| &m.step_length_m,
        min_span: 0.05,
    },
    Panel {
        caption: "Stance",
        y_desc: "Stance (% of stride)",
        get: |m| &m.stance_pct,
        min_span: 2.0,
    },
    Panel {
        caption: "Double support",
        y_desc: "Double support (% of stride)",
        get: |m| &m.double_support_pct,
        min_span: 2.0,
    },
    Panel {
        caption: "Peak hip flexion",
        y_desc: "Peak hip flexion (deg)",
        get: |m| &m.peak_hip_flexion_deg,
        min_span: 4.0,
    },
    Panel {
        caption: "Peak knee flexion",
        y_desc: "Peak knee flexion (deg)",
        get: |m| &m.peak_knee_flexion_deg,
        min_span: 4.0,
    },
];

pub fn per_trial_metrics(session: &str, trials: &[TrialMetrics]) -> DrawResult<Made> {
    let title = format!("{session}: gait metrics per trial and side");
    if trials.is_empty() {
        return Ok(Made::Omitted(Omitted {
            title,
            reason: "no trial was analysed".into(),
        }));
    }
    let caption = "Mean over each trial's used strides, per side (docs/outputs.md defines each metric); trials in session order. \
                   A missing point is a value that could not be computed (see the warnings)."
        .to_string();
    let names: Vec<String> = trials.iter().map(|t| t.name.clone()).collect();
    let n = trials.len();
    let (png, w, h) = style::render_png(1200, 800, |root| {
        root.fill(&WHITE)?;
        let (top, body) = root.split_vertically(style::px(34.0));
        let (legend, body) = body.split_vertically(style::px(30.0));
        style::draw_title(&top, &title)?;
        let entries: Vec<LegendEntry> = Side::BOTH
            .iter()
            .map(|&s| LegendEntry {
                label: capitalise(&s.to_string()),
                style: style::side_style(s),
                line: true,
                marker: true,
                band: false,
            })
            .collect();
        style::draw_legend(&legend, &entries)?;
        let areas = body.split_evenly((2, 3));
        let xs: Vec<f64> = (0..n).map(|i| i as f64).collect();
        let fmt = |v: &f64| {
            let i = v.round();
            // Ticks sit only on the trial positions (key points); label them with the name.
            if (v - i).abs() < 1e-9 && i >= 0.0 {
                names.get(i as usize).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        };
        for (p, area) in PANELS.iter().zip(&areas) {
            let values = trials
                .iter()
                .flat_map(|t| Side::BOTH.map(|s| (p.get)(t).get(s).unwrap_or(f64::NAN)));
            let Some(y) = style::range_of(values, false).map(|r| style::widen(r, p.min_span))
            else {
                style::draw_no_data(area, p.caption, "not computed for any trial")?;
                continue;
            };
            let x = TrialAxis {
                n,
                inner: (-0.5f64..n as f64 - 0.5).into(),
            };
            let mut chart = style::build_chart(area, p.caption, x, y)?;
            style::draw_mesh(&mut chart, "Trial", p.y_desc, n, Some(&fmt), None)?;
            for (k, s) in Side::BOTH.iter().enumerate() {
                let ys: Vec<f64> = trials
                    .iter()
                    .map(|t| (p.get)(t).get(*s).unwrap_or(f64::NAN))
                    .collect();
                // Left and right are nudged apart so equal values do not hide each other.
                let shifted: Vec<f64> = xs
                    .iter()
                    .map(|x| x + if k == 0 { -0.06 } else { 0.06 })
                    .collect();
                style::draw_curve(&mut chart, &shifted, &ys, &style::side_style(*s), 1, 0)?;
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

/// A categorical x axis of `n` trials at 0, 1, …, n − 1: ticks only at the trials (labelled
/// with their names by the mesh's formatter), whatever the number of labels asked for.
struct TrialAxis {
    n: usize,
    inner: RangedCoordf64,
}

impl Ranged for TrialAxis {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;
    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        self.inner.map(value, limit)
    }
    fn key_points<Hint: KeyPointHint>(&self, _hint: Hint) -> Vec<f64> {
        (0..self.n).map(|i| i as f64).collect()
    }
    fn range(&self) -> std::ops::Range<f64> {
        self.inner.range()
    }
}
