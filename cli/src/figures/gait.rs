//! Figures of one gait cycle (two steps from AL), drawn from a cycle recorded at 1 ms with the
//! gait's stored (frozen) controller:
//!
//! - `gait_cycle.png` (thesis Fig. 8): hip height and hip velocities over the cycle with a
//!   labelled line at every event (AL, AI, UL, UI, AL), and the torque profiles of each swing
//!   (u1, u2 over the assisted swing; u3 over the unassisted swing) against the swing's
//!   normalised time;
//! - `gait_grf.png`: vertical and fore-aft GRF of both legs over the cycle in body weights,
//!   each leg's stance shaded.
//!
//! Event times come from the step records (exact event times), not from the 1 ms samples.

use super::Figure;
use super::style::{self, Chart, Dash, DrawResult, LegendEntry, Marker, SeriesStyle};
use gaitlab_fit::biped::{PhaseName, RunResult, Sample};
use gaitlab_fit::gait::Gait;
use plotters::coord::ranged1d::Ranged;
use plotters::element::{DashedPathElement, Rectangle, Text};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

pub const CYCLE_FILE: &str = "gait_cycle.png";
pub const GRF_FILE: &str = "gait_grf.png";

const ASSISTED: SeriesStyle = SeriesStyle {
    color: RGBColor(0, 114, 178),
    dash: Dash::Solid,
    marker: Marker::Circle,
};
const UNASSISTED: SeriesStyle = SeriesStyle {
    color: RGBColor(230, 159, 0),
    dash: Dash::Dashed,
    marker: Marker::Triangle,
};
const THIRD: SeriesStyle = SeriesStyle {
    color: RGBColor(0, 158, 115),
    dash: Dash::Dotted,
    marker: Marker::Square,
};
const EVENT: RGBColor = RGBColor(110, 110, 110);

/// Event times of the cycle [s from its AL]: AL, AI, UL, UI, AL.
pub fn events(r: &RunResult) -> [(&'static str, f64); 5] {
    let (a, u) = (&r.steps[0], &r.steps[1]);
    let ul = a.step_time_s;
    let end = ul + u.step_time_s;
    [
        ("AL", 0.0),
        ("AI", a.step_time_s - a.double_stance_s),
        ("UL", ul),
        ("UI", end - u.double_stance_s),
        ("AL", end),
    ]
}

fn cycle_samples(r: &RunResult) -> Vec<&Sample> {
    r.samples.iter().filter(|s| s.step < 2).collect()
}

fn legend(label: &str, style: SeriesStyle) -> LegendEntry {
    LegendEntry {
        label: label.into(),
        style,
        line: true,
        marker: true,
        band: false,
    }
}

/// Dashed vertical lines at the events, labelled just below the top of the panel.
fn draw_events<X: Ranged<ValueType = f64>>(
    chart: &mut Chart<'_, '_, X>,
    ev: &[(&'static str, f64)],
    y: (f64, f64),
) -> DrawResult {
    let stroke = EVENT.stroke_width(style::px(1.0) as u32);
    let end = ev.last().map_or(0.0, |e| e.1);
    for &(name, t) in ev {
        chart.draw_series(std::iter::once(DashedPathElement::new(
            vec![(t, y.0), (t, y.1)],
            style::px(5.0),
            style::px(4.0),
            stroke,
        )))?;
        // labels inside the axes: left-aligned after the line, right-aligned before the last
        let h = if t >= end { HPos::Right } else { HPos::Left };
        let dx = 0.006 * end * if t >= end { -1.0 } else { 1.0 };
        chart.draw_series(std::iter::once(Text::new(
            name.to_string(),
            (t + dx, y.1 - 0.03 * (y.1 - y.0)),
            style::text(11.5).color(&EVENT).pos(Pos::new(h, VPos::Top)),
        )))?;
    }
    Ok(())
}

/// The event lines' y range: the panel's, with headroom for the labels.
fn with_headroom(r: (f64, f64)) -> (f64, f64) {
    (r.0, r.1 + 0.12 * (r.1 - r.0))
}

/// Both figures.
pub fn figures(g: &Gait, r: &RunResult) -> DrawResult<Vec<Figure>> {
    Ok(vec![cycle(g, r)?, grf(r)?])
}

fn cycle(g: &Gait, r: &RunResult) -> DrawResult<Figure> {
    let ev = events(r);
    let cyc = cycle_samples(r);
    let t: Vec<f64> = cyc.iter().map(|s| s.t_s).collect();
    let end = ev[4].1;
    let m = &g.metrics;
    let title = format!(
        "Gait cycle: {:.3} m/s, step {:.3} m, {:.1} steps/min, stance {:.1} %",
        m.speed_m_s, m.step_length_m, m.cadence_steps_min, m.stance_pct
    );
    let caption = format!(
        "Thesis Fig. 8: one cycle (two steps from AL, t = 0) of the gait with its stored controller, recorded at 1 ms. \
         a) hip height y (m, above the ground); b) hip horizontal velocity ẋ (forward positive) and vertical velocity ẏ \
         (up positive) (m/s); dashed lines: the events AL (assisted leg lift-off), AI (assisted impact), UL \
         (unassisted lift-off), UI (unassisted impact). c) assisted-swing torques u1 (hip) and u2 (knee), d) \
         unassisted-swing torque u3 (hip), in N·m (the motor's torque on the thigh / shank, model sign convention, \
         docs/MODEL.md), against the swing's normalised time (0 = lift-off, 1 = impact; the assisted swing lasts \
         {:.3} s, the unassisted {:.3} s). Cycle time {:.3} s; spectral radius {:.3}.",
        ev[1].1,
        ev[3].1 - ev[2].1,
        end,
        g.spectral_radius
    );
    let col = |f: fn(&Sample) -> f64| cyc.iter().map(|s| f(s)).collect::<Vec<f64>>();
    let y = col(|s| s.y_hip_m);
    let vx = col(|s| s.vx_hip_m_s);
    let vy = col(|s| s.vy_hip_m_s);
    // a swing's samples against its normalised time
    let swing = |phase: PhaseName, t0: f64, t1: f64, f: fn(&Sample) -> f64| {
        cyc.iter()
            .filter(|s| s.phase == phase)
            .map(|s| ((s.t_s - t0) / (t1 - t0), f(s)))
            .unzip::<f64, f64, Vec<f64>, Vec<f64>>()
    };
    let (sa, u1) = swing(PhaseName::AS, ev[0].1, ev[1].1, |s| s.u_hip_assisted_nm);
    let (_, u2) = swing(PhaseName::AS, ev[0].1, ev[1].1, |s| s.u_knee_assisted_nm);
    let (su, u3) = swing(PhaseName::US, ev[2].1, ev[3].1, |s| s.u_hip_unassisted_nm);
    let yr = with_headroom(style::widen(
        style::range_of(y.iter().copied(), false).unwrap_or((0.0, 1.0)),
        0.02,
    ));
    let vr =
        with_headroom(style::range_of(vx.iter().chain(&vy).copied(), true).unwrap_or((-1.0, 1.0)));
    let ur_a = style::range_of(u1.iter().chain(&u2).copied(), true).unwrap_or((-1.0, 1.0));
    let ur_u = style::range_of(u3.iter().copied(), true).unwrap_or((-1.0, 1.0));
    let hip = SeriesStyle {
        color: style::INK,
        dash: Dash::Solid,
        marker: Marker::Diamond,
    };
    let every = (t.len() / 14).max(1);
    let (png, w, h) = style::render_png(1100, 800, |root| {
        root.fill(&WHITE)?;
        let (top, body) = root.split_vertically(style::px(34.0));
        let (leg, body) = body.split_vertically(style::px(30.0));
        style::draw_title(&top, &title)?;
        style::draw_legend(
            &leg,
            &[
                legend("a) hip height y", hip),
                legend("b) hip ẋ;  c) u1 assisted hip", ASSISTED),
                legend("b) hip ẏ;  c) u2 assisted knee", UNASSISTED),
                legend("d) u3 unassisted hip", THIRD),
            ],
        )?;
        let p = body.split_evenly((2, 2));
        let fmt_t = style::tick_formatter(end);
        {
            let mut c = style::build_chart(&p[0], "a) hip height", 0.0..end, yr)?;
            style::draw_mesh(
                &mut c,
                "Time from AL (s)",
                "Hip height (m)",
                8,
                Some(&fmt_t),
                None,
            )?;
            draw_events(&mut c, &ev, yr)?;
            style::draw_curve(&mut c, &t, &y, &hip, every, 0)?;
        }
        {
            let mut c = style::build_chart(&p[1], "b) hip velocity", 0.0..end, vr)?;
            style::draw_mesh(
                &mut c,
                "Time from AL (s)",
                "Velocity (m/s)",
                8,
                Some(&fmt_t),
                None,
            )?;
            style::draw_hline(&mut c, 0.0, end, 0.0)?;
            draw_events(&mut c, &ev, vr)?;
            style::draw_curve(&mut c, &t, &vx, &ASSISTED, every, 0)?;
            style::draw_curve(&mut c, &t, &vy, &UNASSISTED, every, every / 2)?;
        }
        let fmt_s = style::tick_formatter(1.0);
        let n_every = |n: usize| (n / 10).max(1);
        {
            let mut c = style::build_chart(&p[2], "c) assisted swing (AL → AI)", 0.0..1.0, ur_a)?;
            style::draw_mesh(
                &mut c,
                "Normalised swing time",
                "Torque (N·m)",
                6,
                Some(&fmt_s),
                None,
            )?;
            style::draw_hline(&mut c, 0.0, 1.0, 0.0)?;
            let e = n_every(sa.len());
            style::draw_curve(&mut c, &sa, &u1, &ASSISTED, e, 0)?;
            style::draw_curve(&mut c, &sa, &u2, &UNASSISTED, e, e / 2)?;
        }
        {
            let mut c = style::build_chart(&p[3], "d) unassisted swing (UL → UI)", 0.0..1.0, ur_u)?;
            style::draw_mesh(
                &mut c,
                "Normalised swing time",
                "Torque (N·m)",
                6,
                Some(&fmt_s),
                None,
            )?;
            style::draw_hline(&mut c, 0.0, 1.0, 0.0)?;
            style::draw_curve(&mut c, &su, &u3, &THIRD, n_every(su.len()), 0)?;
        }
        Ok(())
    })?;
    Ok(Figure {
        file: CYCLE_FILE.into(),
        title,
        caption,
        width_px: w,
        height_px: h,
        png,
    })
}

fn grf(r: &RunResult) -> DrawResult<Figure> {
    let ev = events(r);
    let cyc = cycle_samples(r);
    let end = ev[4].1;
    let t: Vec<f64> = cyc.iter().map(|s| s.t_s).collect();
    // a leg's force over its stance; NaN (a gap in the curve) while it swings
    let col = |swing: PhaseName, f: fn(&Sample) -> f64| {
        cyc.iter()
            .map(|s| if s.phase == swing { f64::NAN } else { f(s) })
            .collect::<Vec<f64>>()
    };
    let ay = col(PhaseName::AS, |s| s.grf_assisted_y_bw);
    let uy = col(PhaseName::US, |s| s.grf_unassisted_y_bw);
    let ax = col(PhaseName::AS, |s| s.grf_assisted_x_bw);
    let ux = col(PhaseName::US, |s| s.grf_unassisted_x_bw);
    let title = "Ground reaction forces over the gait cycle".to_string();
    let caption = format!(
        "Vertical (up positive) and fore-aft (forward positive) ground reaction force on each foot, in body weights \
         (BW = total mass × g), over one cycle from AL (t = 0, cycle time {end:.3} s), recorded at 1 ms. Shaded: \
         each leg's stance (assisted leg from AI to the next AL, unassisted leg from the cycle start to UL and from \
         UI on); where both shadings overlap is double stance. A leg's curve is drawn over its stance only (a swing leg carries no force)."
    );
    let vr =
        with_headroom(style::range_of(ay.iter().chain(&uy).copied(), true).unwrap_or((0.0, 1.0)));
    let hr =
        with_headroom(style::range_of(ax.iter().chain(&ux).copied(), true).unwrap_or((-1.0, 1.0)));
    let stance_a = [(ev[1].1, end)];
    let stance_u = [(0.0, ev[2].1), (ev[3].1, end)];
    let every = (t.len() / 14).max(1);
    let (png, w, h) = style::render_png(1100, 720, |root| {
        root.fill(&WHITE)?;
        let (top, body) = root.split_vertically(style::px(34.0));
        let (leg, body) = body.split_vertically(style::px(30.0));
        style::draw_title(&top, &title)?;
        style::draw_legend(
            &leg,
            &[
                LegendEntry {
                    band: true,
                    ..legend("assisted leg (shaded: its stance)", ASSISTED)
                },
                LegendEntry {
                    band: true,
                    ..legend("unassisted leg (shaded: its stance)", UNASSISTED)
                },
            ],
        )?;
        let (a, b) = body.split_vertically(body.dim_in_pixel().1 / 2);
        let fmt_t = style::tick_formatter(end);
        for (area, cap, ydesc, yr, (ya, yu)) in [
            (&a, "a) vertical GRF", "Vertical GRF (BW)", vr, (&ay, &uy)),
            (&b, "b) fore-aft GRF", "Fore-aft GRF (BW)", hr, (&ax, &ux)),
        ] {
            let mut c = style::build_chart(area, cap, 0.0..end, yr)?;
            for (spans, s) in [(&stance_a[..], ASSISTED), (&stance_u[..], UNASSISTED)] {
                c.draw_series(spans.iter().map(|&(t0, t1)| {
                    Rectangle::new([(t0, yr.0), (t1, yr.1)], s.color.mix(0.12).filled())
                }))?;
            }
            style::draw_mesh(&mut c, "Time from AL (s)", ydesc, 8, Some(&fmt_t), None)?;
            style::draw_hline(&mut c, 0.0, end, 0.0)?;
            draw_events(&mut c, &ev, yr)?;
            style::draw_curve(&mut c, &t, ya, &ASSISTED, every, 0)?;
            style::draw_curve(&mut c, &t, yu, &UNASSISTED, every, every / 2)?;
        }
        Ok(())
    })?;
    Ok(Figure {
        file: GRF_FILE.into(),
        title,
        caption,
        width_px: w,
        height_px: h,
        png,
    })
}
