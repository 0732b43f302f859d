//! The model fit's figure (thesis Fig. 9): the fitted gait's assisted-leg hip and knee angles
//! and ground reaction forces over the gait cycle against the subject's measured mean ± SD on
//! the assisted side.

use super::Figure;
use super::style::{self, DrawResult, LegendEntry};
use gaitlab_analysis::pipeline::{SideCycles, TrialAnalysis};
use gaitlab_analysis::strides::MeanCycle;
use gaitlab_fit::subject::model_fit::SimulatedCycle;
use gaitlab_ingest::trial::Side;
use plotters::prelude::*;

/// One panel: caption, y-axis title, measured mean cycle, simulated curve, 0 inside the
/// range.
type Panel = (
    &'static str,
    &'static str,
    fn(&SideCycles) -> &MeanCycle,
    fn(&SimulatedCycle) -> &[f64],
    bool,
);

const PANELS: [Panel; 4] = [
    (
        "Hip (+ flexion)",
        "Hip flexion (deg)",
        |c| &c.hip_flexion_deg,
        |s| &s.hip_flexion_deg,
        false,
    ),
    (
        "Knee (+ flexion)",
        "Knee flexion (deg)",
        |c| &c.knee_flexion_deg,
        |s| &s.knee_flexion_deg,
        false,
    ),
    (
        "Vertical GRF",
        "Vertical GRF (BW)",
        |c| &c.vertical_grf_bw,
        |s| &s.vertical_grf_bw,
        true,
    ),
    (
        "AP GRF (+ forward)",
        "AP GRF (BW)",
        |c| &c.ap_grf_bw,
        |s| &s.ap_grf_bw,
        true,
    ),
];

/// File name of the figure inside the fit's `figures/`.
pub const FILE: &str = "fit_cycle.png";

/// Fig. 9 of one fit.
pub fn fit_cycle(
    session: &str,
    trial: &str,
    a: &TrialAnalysis,
    assisted: Side,
    sim: &SimulatedCycle,
) -> DrawResult<Figure> {
    let title =
        format!("{session} · {trial}: fitted model vs measured, assisted ({assisted}) side");
    let caption = format!(
        "The fitted model's assisted leg (line) against the subject's {assisted} side (mean ± 1 SD over the used strides) over the gait \
         cycle: 0 % = heel strike (the model's touchdown), 100 % = the next one; hip and knee flexion in degrees, ground reaction \
         force in body weights (BW = m·g)."
    );
    let measured = a.cycles.get(&assisted);
    let model_style = style::trial_style(1);
    let side_style = style::side_style(assisted);
    let (png, w, h) = style::render_png(1400, 440, |root| {
        root.fill(&WHITE)?;
        let (top, body) = root.split_vertically(style::px(34.0));
        let (legend, body) = body.split_vertically(style::px(30.0));
        style::draw_title(&top, &title)?;
        let n = a.metrics.strides_used.get(assisted).unwrap_or(0);
        style::draw_legend(
            &legend,
            &[
                LegendEntry {
                    label: format!("Measured mean ± SD ({n} strides)"),
                    style: side_style,
                    line: true,
                    marker: true,
                    band: true,
                },
                LegendEntry {
                    label: "Fitted model".into(),
                    style: model_style,
                    line: true,
                    marker: true,
                    band: false,
                },
            ],
        )?;
        let areas = body.split_evenly((1, PANELS.len()));
        for ((cap, ydesc, pm, ps, zero), area) in PANELS.iter().zip(&areas) {
            let s = ps(sim);
            let band: Vec<(f64, f64, f64)> = measured
                .map(|c| {
                    let m = pm(c);
                    m.mean
                        .iter()
                        .zip(&m.sd)
                        .map(|(&m, &d)| (m - d.max(0.0), m, m + d.max(0.0)))
                        .collect()
                })
                .unwrap_or_default();
            let values = s
                .iter()
                .copied()
                .chain(band.iter().flat_map(|b| [b.0, b.1, b.2]));
            let Some(y) = style::range_of(values, *zero) else {
                style::draw_no_data(area, cap, "no data")?;
                continue;
            };
            let mut chart = style::build_chart(area, cap, 0f64..100f64, y)?;
            style::draw_mesh(
                &mut chart,
                "Gait cycle (%)",
                ydesc,
                11,
                Some(&|v: &f64| format!("{v:.0}")),
                None,
            )?;
            if *zero {
                style::draw_hline(&mut chart, 0.0, 100.0, 0.0)?;
            }
            let axis = |len: usize| -> Vec<f64> {
                (0..len)
                    .map(|j| 100.0 * j as f64 / (len.max(2) - 1) as f64)
                    .collect()
            };
            if !band.is_empty() {
                let xs = axis(band.len());
                let lo: Vec<f64> = band.iter().map(|b| b.0).collect();
                let mid: Vec<f64> = band.iter().map(|b| b.1).collect();
                let hi: Vec<f64> = band.iter().map(|b| b.2).collect();
                style::draw_band(&mut chart, &xs, &lo, &hi, side_style.band())?;
                style::draw_curve(&mut chart, &xs, &mid, &side_style, 10, 0)?;
            }
            style::draw_curve(&mut chart, &axis(s.len()), s, &model_style, 10, 5)?;
        }
        Ok(())
    })?;
    Ok(Figure {
        file: FILE.to_string(),
        title,
        caption,
        width_px: w,
        height_px: h,
        png,
    })
}
