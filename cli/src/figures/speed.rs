//! Scenario II figures (thesis Figures 11–13 and 15a), drawn from speed.json's values (the
//! figures never recompute a statistic):
//!
//! - `speed_steps.png` (Fig. 11): per controller, hip speed and cadence of every step, one
//!   curve per impulse (light → dark with the impulse), assisted steps solid with circles,
//!   unassisted steps dashed with triangles;
//! - `speed_cadence_step_length.png` (Fig. 13): steady cadence and step length against the
//!   impulse, per controller;
//! - `speed_delta.png` (Figs. 12 and 15a): Δspeed against the impulse with each controller's
//!   least-squares line, slope and R² in the legend.

use super::Figure;
use super::style::{self, Dash, DrawResult, LegendEntry, Marker, SeriesStyle};
use gaitlab_fit::scenario::ControllerKind;
use gaitlab_fit::scenario::speed::{SpeedResult, SpeedRun};
use plotters::prelude::*;

pub const STEPS_FILE: &str = "speed_steps.png";
pub const CADENCE_FILE: &str = "speed_cadence_step_length.png";
pub const DELTA_FILE: &str = "speed_delta.png";

fn controller_style(c: ControllerKind) -> SeriesStyle {
    match c {
        ControllerKind::Coordination => SeriesStyle {
            color: RGBColor(0, 114, 178),
            dash: Dash::Solid,
            marker: Marker::Circle,
        },
        ControllerKind::Setpoint => SeriesStyle {
            color: RGBColor(230, 159, 0),
            dash: Dash::Dashed,
            marker: Marker::Triangle,
        },
    }
}

fn label(c: ControllerKind) -> &'static str {
    match c {
        ControllerKind::Coordination => "coordination",
        ControllerKind::Setpoint => "set-point",
    }
}

/// Impulse shade: light (0) to dark (the largest), in the controller's hue.
fn shade(base: RGBColor, v: f64) -> RGBColor {
    let v = v.clamp(0.0, 1.0);
    let f = 0.75 * (1.0 - v);
    let m = |c: u8| (c as f64 + f * (235.0 - c as f64)).round() as u8;
    RGBColor(m(base.0), m(base.1), m(base.2))
}

/// All three figures.
pub fn figures(r: &SpeedResult) -> DrawResult<Vec<Figure>> {
    Ok(vec![steps(r)?, cadence(r)?, delta(r)?])
}

fn runs_of(r: &SpeedResult, c: ControllerKind) -> Vec<&SpeedRun> {
    r.runs.iter().filter(|x| x.controller == c).collect()
}

fn steps(r: &SpeedResult) -> DrawResult<Figure> {
    let imax = r.settings.impulses_bw_s.iter().copied().fold(0.0, f64::max);
    let title = format!(
        "Speed and cadence over steps, push-off at every UL from step {}",
        r.settings.push_off_from_step
    );
    let caption = format!(
        "Thesis Fig. 11: hip speed (m/s, hip displacement / step time) and cadence (60 / step time) of every step, \
         per controller; one curve per push-off impulse (light: 0, dark: {imax} BW·s); assisted steps solid with \
         circles, unassisted steps dashed with triangles. Steps are 0-based; a failed run stops where it failed."
    );
    let all_steps = || r.runs.iter().flat_map(|x| x.steps.iter());
    let nsteps = r.settings.steps as f64;
    let vrange = style::range_of(all_steps().map(|s| s.speed_m_s), false).unwrap_or((0.0, 1.0));
    let crange = style::widen(
        style::range_of(all_steps().map(|s| s.cadence_steps_min), false).unwrap_or((0.0, 1.0)),
        4.0,
    );
    let (png, w, h) = style::render_png(1100, 760, |root| {
        root.fill(&WHITE)?;
        let (top, body) = root.split_vertically(style::px(34.0));
        let (legend, body) = body.split_vertically(style::px(30.0));
        style::draw_title(&top, &title)?;
        let grey = |dash, marker| SeriesStyle {
            color: style::INK,
            dash,
            marker,
        };
        style::draw_legend(
            &legend,
            &[
                LegendEntry {
                    label: "assisted steps".into(),
                    style: grey(Dash::Solid, Marker::Circle),
                    line: true,
                    marker: true,
                    band: false,
                },
                LegendEntry {
                    label: "unassisted steps".into(),
                    style: grey(Dash::Dashed, Marker::Triangle),
                    line: true,
                    marker: true,
                    band: false,
                },
                LegendEntry {
                    label: format!("shade: impulse 0 (light) … {imax} BW·s (dark)"),
                    style: grey(Dash::Solid, Marker::Square),
                    line: false,
                    marker: false,
                    band: false,
                },
            ],
        )?;
        let panels = body.split_evenly((2, 2));
        for (col, &c) in ControllerKind::ALL.iter().enumerate() {
            for (row, (what, yr)) in [("speed", vrange), ("cadence", crange)].iter().enumerate() {
                let area = &panels[row * 2 + col];
                let cap = format!(
                    "{}: {}",
                    label(c),
                    if *what == "speed" {
                        "hip speed"
                    } else {
                        "cadence"
                    }
                );
                let mut chart = style::build_chart(area, &cap, -0.5..nsteps - 0.5, *yr)?;
                let int = |v: &f64| format!("{v:.0}");
                style::draw_mesh(
                    &mut chart,
                    "Step (0-based)",
                    if *what == "speed" {
                        "Speed (m/s)"
                    } else {
                        "Cadence (steps/min)"
                    },
                    10,
                    Some(&int),
                    None,
                )?;
                let base = controller_style(c).color;
                for run in runs_of(r, c) {
                    let v = if imax > 0.0 {
                        run.impulse_bw_s / imax
                    } else {
                        1.0
                    };
                    for (assisted, dash, marker) in [
                        (true, Dash::Solid, Marker::Circle),
                        (false, Dash::Dashed, Marker::Triangle),
                    ] {
                        let st: Vec<_> = run
                            .steps
                            .iter()
                            .filter(|s| s.assisted == assisted)
                            .collect();
                        let xs: Vec<f64> = st.iter().map(|s| s.step as f64).collect();
                        let ys: Vec<f64> = st
                            .iter()
                            .map(|s| {
                                if *what == "speed" {
                                    s.speed_m_s
                                } else {
                                    s.cadence_steps_min
                                }
                            })
                            .collect();
                        let sty = SeriesStyle {
                            color: shade(base, v),
                            dash,
                            marker,
                        };
                        style::draw_curve(&mut chart, &xs, &ys, &sty, 4, 0)?;
                    }
                }
            }
        }
        Ok(())
    })?;
    Ok(Figure {
        file: STEPS_FILE.into(),
        title,
        caption,
        width_px: w,
        height_px: h,
        png,
    })
}

fn impulse_axis(r: &SpeedResult) -> (f64, f64) {
    style::range_of(r.settings.impulses_bw_s.iter().copied(), true).unwrap_or((0.0, 1.0))
}

fn legend_entries(extra: impl Fn(ControllerKind) -> String) -> Vec<LegendEntry> {
    ControllerKind::ALL
        .iter()
        .map(|&c| LegendEntry {
            label: format!("{}{}", label(c), extra(c)),
            style: controller_style(c),
            line: true,
            marker: true,
            band: false,
        })
        .collect()
}

fn cadence(r: &SpeedResult) -> DrawResult<Figure> {
    let title = "Steady cadence and step length against the push-off impulse".to_string();
    let caption = format!(
        "Thesis Fig. 13: steady-state cadence (steps/min) and mean step length (m) over the last {} steps, against \
         the push-off impulse (BW·s), per controller; failed runs are not drawn (speed.json lists them).",
        r.settings.steady_steps
    );
    let x = impulse_axis(r);
    let fmt = style::tick_formatter(x.1 - x.0);
    let survived = || r.runs.iter().filter(|x| x.survived);
    let crange = style::widen(
        style::range_of(survived().filter_map(|x| x.cadence_steps_min), false)
            .unwrap_or((0.0, 1.0)),
        4.0,
    );
    let lrange = style::widen(
        style::range_of(survived().filter_map(|x| x.step_length_m), false).unwrap_or((0.0, 1.0)),
        0.05,
    );
    let (png, w, h) = style::render_png(1100, 460, |root| {
        root.fill(&WHITE)?;
        let (top, body) = root.split_vertically(style::px(34.0));
        let (legend, body) = body.split_vertically(style::px(30.0));
        style::draw_title(&top, &title)?;
        style::draw_legend(&legend, &legend_entries(|_| String::new()))?;
        let (a, b) = body.split_horizontally(body.dim_in_pixel().0 / 2);
        for (area, cap, ydesc, yr, get) in [
            (
                &a,
                "a) cadence",
                "Cadence (steps/min)",
                crange,
                (|x: &SpeedRun| x.cadence_steps_min) as fn(&SpeedRun) -> Option<f64>,
            ),
            (
                &b,
                "b) step length",
                "Step length (m)",
                lrange,
                |x: &SpeedRun| x.step_length_m,
            ),
        ] {
            let mut chart = style::build_chart(area, cap, x.0..x.1, yr)?;
            style::draw_mesh(
                &mut chart,
                "Push-off impulse (BW·s)",
                ydesc,
                7,
                Some(&fmt),
                None,
            )?;
            for &c in &ControllerKind::ALL {
                let pts: Vec<(f64, f64)> = runs_of(r, c)
                    .iter()
                    .filter_map(|x| Some((x.impulse_bw_s, get(x)?)))
                    .collect();
                let (xs, ys): (Vec<f64>, Vec<f64>) = pts.into_iter().unzip();
                style::draw_curve(&mut chart, &xs, &ys, &controller_style(c), 1, 0)?;
            }
        }
        Ok(())
    })?;
    Ok(Figure {
        file: CADENCE_FILE.into(),
        title,
        caption,
        width_px: w,
        height_px: h,
        png,
    })
}

fn delta(r: &SpeedResult) -> DrawResult<Figure> {
    let title = "Change in hip speed against the push-off impulse".to_string();
    let caption = format!(
        "Thesis Figs. 12 and 15a: Δspeed = steady speed over the last {} steps − the gait's speed ({:.4} m/s), \
         against the push-off impulse at every UL (BW·s), per controller, with each least-squares line over the \
         surviving runs (slope in m/s per BW·s, R² in the legend).",
        r.settings.steady_steps, r.nominal_speed_m_s
    );
    let x = impulse_axis(r);
    let fmt = style::tick_formatter(x.1 - x.0);
    let yr = style::range_of(
        r.runs.iter().filter_map(|x| x.delta_speed_m_s).chain([0.0]),
        true,
    )
    .unwrap_or((-1.0, 1.0));
    let fit_text = |c: ControllerKind| {
        let f = r.fits.iter().find(|f| f.controller == c);
        match f.and_then(|f| Some((f.slope?, f.r2?, f.n))) {
            Some((s, r2, n)) => format!(": slope {s:.3} m/s per BW·s, R² = {r2:.3} (n = {n})"),
            None => format!(": no fit (n = {})", f.map_or(0, |f| f.n)),
        }
    };
    let (png, w, h) = style::render_png(820, 540, |root| {
        root.fill(&WHITE)?;
        let (top, body) = root.split_vertically(style::px(34.0));
        let (legend, body) = body.split_vertically(style::px(30.0));
        style::draw_title(&top, &title)?;
        style::draw_legend(&legend, &legend_entries(fit_text))?;
        let mut chart = style::build_chart(&body, "", x.0..x.1, yr)?;
        style::draw_mesh(
            &mut chart,
            "Push-off impulse at every UL (BW·s)",
            "Δ hip speed (m/s)",
            7,
            Some(&fmt),
            None,
        )?;
        style::draw_hline(&mut chart, x.0, x.1, 0.0)?;
        for &c in &ControllerKind::ALL {
            let sty = controller_style(c);
            let pts: Vec<(f64, f64)> = runs_of(r, c)
                .iter()
                .filter_map(|x| Some((x.impulse_bw_s, x.delta_speed_m_s?)))
                .collect();
            if let Some(f) = r.fits.iter().find(|f| f.controller == c)
                && let (Some(s), Some(i)) = (f.slope, f.intercept)
            {
                // over the fitted points' impulses only: no extrapolation, and both ends inside
                // the axes (plotters clamps an outside end to the border, bending the line)
                let lo = pts.iter().map(|p| p.0).fold(f64::INFINITY, f64::min);
                let hi = pts.iter().map(|p| p.0).fold(f64::NEG_INFINITY, f64::max);
                let xs = [lo, hi];
                let ys = xs.map(|v| s * v + i);
                style::draw_curve(&mut chart, &xs, &ys, &sty, 0, 0)?;
            }
            style::draw_markers(&mut chart, &pts, sty.marker, style::px(4.5), sty.color)?;
        }
        Ok(())
    })?;
    Ok(Figure {
        file: DELTA_FILE.into(),
        title,
        caption,
        width_px: w,
        height_px: h,
        png,
    })
}
