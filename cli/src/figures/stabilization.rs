//! Scenario I maps (thesis Figure 10): one map per controller of the peak joint torque over
//! the grid of knee (x) and hip (y) deviations at AL. A cell is coloured by the run's peak
//! |u| when the run survived; a survived run over the torque limit also carries a cross; a run
//! that failed is grey. The nominal point (no deviation) is ringed. One colour scale spans
//! both maps, so the controllers compare by colour.

use super::Figure;
use super::style::{self, DrawResult};
use gaitlab_fit::biped::StartBelowGround;
use gaitlab_fit::scenario::ControllerKind;
use gaitlab_fit::scenario::stabilization::StabilizationResult;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// Colour of a failed cell.
const FAILED: RGBColor = RGBColor(200, 200, 200);

/// Viridis at 0 ≤ v ≤ 1 (five anchors, linear in between): perceptually ordered, readable in
/// greyscale (lightness rises monotonically) and with colour-vision deficiencies.
pub fn viridis(v: f64) -> RGBColor {
    const A: [(f64, f64, f64); 5] = [
        (68.0, 1.0, 84.0),
        (59.0, 82.0, 139.0),
        (33.0, 145.0, 140.0),
        (94.0, 201.0, 98.0),
        (253.0, 231.0, 37.0),
    ];
    let v = if v.is_finite() {
        v.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = v * 4.0;
    let i = (x.floor() as usize).min(3);
    let f = x - i as f64;
    let mix = |a: f64, b: f64| (a + f * (b - a)).round() as u8;
    RGBColor(
        mix(A[i].0, A[i + 1].0),
        mix(A[i].1, A[i + 1].1),
        mix(A[i].2, A[i + 1].2),
    )
}

/// File name of a controller's map.
pub fn file(c: ControllerKind) -> String {
    format!("stabilization_{}.png", c.name())
}

fn title_of(c: ControllerKind) -> &'static str {
    match c {
        ControllerKind::Coordination => "Coordination controller",
        ControllerKind::Setpoint => "Set-point controller",
    }
}

/// Both maps.
pub fn maps(r: &StabilizationResult) -> DrawResult<Vec<Figure>> {
    let peaks = r
        .points
        .iter()
        .filter(|p| p.survived)
        .filter_map(|p| p.peak_torque_nm);
    let (t0, t1) = peaks.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    let (t0, t1) = if t0.is_finite() {
        if t1 - t0 < 1e-9 {
            (t0 - 1.0, t1 + 1.0)
        } else {
            (t0, t1)
        }
    } else {
        (0.0, 1.0)
    };
    ControllerKind::ALL
        .iter()
        .map(|&c| map(r, c, (t0, t1)))
        .collect()
}

fn map(r: &StabilizationResult, c: ControllerKind, scale: (f64, f64)) -> DrawResult<Figure> {
    let s = &r.settings;
    let summary = r.controllers.iter().find(|x| x.controller == c);
    let range_text = |v: Option<gaitlab_fit::scenario::ValueRange>, unit: &str| match v {
        Some(v) => format!("[{:+.0}, {:+.0}] {unit}", v.lo, v.hi),
        None => "none (nominal point intolerable)".into(),
    };
    let hip = summary.and_then(|x| x.tolerable_hip_range_pct);
    let knee = summary.and_then(|x| x.tolerable_knee_range_deg);
    let title = format!(
        "{}: peak joint torque after a deviation at AL ({} steps)",
        title_of(c),
        s.steps
    );
    let caption = format!(
        "Thesis Fig. 10: peak |u| (N·m, largest of the three joints, over {} steps) after deviating the assisted \
         hip (% of its nominal angle, y) and knee (deg, x) at AL. Grey: the run failed; ×: it survived but its peak \
         |u| reached the {:.0} N·m limit; plain colour: tolerable. Ring: the nominal point. Tolerable hip range at \
         nominal knee {}, knee range at nominal hip {}. A deviation that puts the foot below the ground {}.",
        s.steps,
        s.torque_limit_nm,
        range_text(hip, "%"),
        range_text(knee, "deg"),
        match s.start_below_ground {
            StartBelowGround::Scuff => "fails at t = 0 (a toe scuff)",
            StartBelowGround::PassThrough => "lets the foot pass up through the ground",
        },
    );
    let (hs, ks) = (s.hip_dev_pct.step, s.knee_dev_deg.step);
    let x = (
        r.knee_dev_deg[0] - ks / 2.0,
        r.knee_dev_deg[r.knee_dev_deg.len() - 1] + ks / 2.0,
    );
    let y = (
        r.hip_dev_pct[0] - hs / 2.0,
        r.hip_dev_pct[r.hip_dev_pct.len() - 1] + hs / 2.0,
    );
    let (png, w, h) = style::render_png(820, 640, |root| {
        root.fill(&WHITE)?;
        let (top, body) = root.split_vertically(style::px(34.0));
        let (legend, body) = body.split_vertically(style::px(30.0));
        style::draw_title(&top, &title)?;
        draw_key(&legend, s.torque_limit_nm)?;
        let (main, bar) = body.split_horizontally(body.dim_in_pixel().0 - style::px(110.0) as u32);
        let mut chart = style::build_chart(&main, "", x.0..x.1, y)?;
        let xf = style::tick_formatter(x.1 - x.0);
        let yf = style::tick_formatter(y.1 - y.0);
        style::draw_mesh(
            &mut chart,
            "Knee deviation at AL (deg)",
            "Hip deviation at AL (% of nominal)",
            9,
            Some(&xf),
            Some(&yf),
        )?;
        let cross = RGBColor(20, 20, 20).stroke_width(style::px(1.0) as u32);
        for p in r.points.iter().filter(|p| p.controller == c) {
            let (kx, hy) = (p.knee_dev_deg, p.hip_dev_pct);
            let cell = [
                (kx - ks / 2.0, hy - hs / 2.0),
                (kx + ks / 2.0, hy + hs / 2.0),
            ];
            let color = match (p.survived, p.peak_torque_nm) {
                (true, Some(t)) => viridis((t - scale.0) / (scale.1 - scale.0)),
                _ => FAILED,
            };
            chart.draw_series(std::iter::once(Rectangle::new(cell, color.filled())))?;
            if p.survived && !p.tolerable {
                let r = style::px(3.0);
                chart.draw_series(std::iter::once(
                    EmptyElement::at((kx, hy))
                        + PathElement::new(vec![(-r, -r), (r, r)], cross)
                        + PathElement::new(vec![(-r, r), (r, -r)], cross),
                ))?;
            }
        }
        chart.draw_series(std::iter::once(Circle::new(
            (0.0, 0.0),
            style::px(7.0),
            BLACK.stroke_width(style::px(2.0) as u32),
        )))?;
        // colour bar
        bar.draw(&Text::new(
            "peak |u| (N·m)",
            (style::px(8.0), style::px(22.0)),
            style::text(11.5).pos(Pos::new(HPos::Left, VPos::Center)),
        ))?;
        let bar = bar.margin(
            style::px(46.0),
            style::px(56.0),
            style::px(10.0),
            style::px(40.0),
        );
        let mut cb = ChartBuilder::on(&bar)
            .y_label_area_size(style::px(0.0))
            .right_y_label_area_size(style::px(44.0))
            .build_cartesian_2d(0.0..1.0, scale.0..scale.1)?
            .set_secondary_coord(0.0..1.0, scale.0..scale.1);
        let n = 64;
        let dt = (scale.1 - scale.0) / n as f64;
        cb.draw_series((0..n).map(|k| {
            let v0 = scale.0 + k as f64 * dt;
            Rectangle::new(
                [(0.0, v0), (1.0, v0 + dt)],
                viridis((k as f64 + 0.5) / n as f64).filled(),
            )
        }))?;
        let fmt = style::tick_formatter(scale.1 - scale.0);
        cb.configure_secondary_axes()
            .y_labels(6)
            .y_label_formatter(&fmt)
            .label_style(style::text(10.5))
            .axis_style(style::INK.stroke_width(style::px(1.0) as u32))
            .draw()?;
        Ok(())
    })?;
    Ok(Figure {
        file: file(c),
        title,
        caption,
        width_px: w,
        height_px: h,
        png,
    })
}

/// The key strip: grey = failed, × = over the torque limit, ring = nominal.
fn draw_key(
    area: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    limit_nm: f64,
) -> DrawResult {
    let (w, h) = area.dim_in_pixel();
    let y = h as i32 / 2;
    let font = style::text(12.5).pos(Pos::new(HPos::Left, VPos::Center));
    let r = style::px(6.0);
    let mut x = w as i32 / 2 - style::px(330.0);
    area.draw(&Rectangle::new(
        [(x, y - r), (x + 2 * r, y + r)],
        FAILED.filled(),
    ))?;
    area.draw(&Text::new(
        "failed",
        (x + 2 * r + style::px(6.0), y),
        font.clone(),
    ))?;
    x += style::px(90.0);
    let cross = RGBColor(20, 20, 20).stroke_width(style::px(1.0) as u32);
    area.draw(&Rectangle::new(
        [(x, y - r), (x + 2 * r, y + r)],
        viridis(0.6).filled(),
    ))?;
    area.draw(&PathElement::new(
        vec![(x + r / 2, y - r / 2), (x + 3 * r / 2, y + r / 2)],
        cross,
    ))?;
    area.draw(&PathElement::new(
        vec![(x + r / 2, y + r / 2), (x + 3 * r / 2, y - r / 2)],
        cross,
    ))?;
    area.draw(&Text::new(
        format!("survived, peak |u| ≥ {limit_nm:.0} N·m"),
        (x + 2 * r + style::px(6.0), y),
        font.clone(),
    ))?;
    x += style::px(225.0);
    area.draw(&Rectangle::new(
        [(x, y - r), (x + 2 * r, y + r)],
        viridis(0.6).filled(),
    ))?;
    area.draw(&Text::new(
        "tolerable",
        (x + 2 * r + style::px(6.0), y),
        font.clone(),
    ))?;
    x += style::px(95.0);
    area.draw(&Circle::new(
        (x + r, y),
        r,
        BLACK.stroke_width(style::px(2.0) as u32),
    ))?;
    area.draw(&Text::new(
        "nominal (no deviation)",
        (x + 2 * r + style::px(6.0), y),
        font,
    ))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::viridis;

    #[test]
    fn viridis_ends_and_lightness_order() {
        assert_eq!(viridis(0.0), plotters::style::RGBColor(68, 1, 84));
        assert_eq!(viridis(1.0), plotters::style::RGBColor(253, 231, 37));
        let l = |c: plotters::style::RGBColor| {
            0.299 * c.0 as f64 + 0.587 * c.1 as f64 + 0.114 * c.2 as f64
        };
        let ls: Vec<f64> = (0..=10).map(|k| l(viridis(k as f64 / 10.0))).collect();
        assert!(ls.windows(2).all(|w| w[1] > w[0]), "{ls:?}");
        assert_eq!(viridis(f64::NAN), viridis(0.0));
    }
}
