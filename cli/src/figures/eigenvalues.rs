//! The Poincaré eigenvalues of a gait in the unit circle: the spectrum of the return map's
//! Jacobian at the fixed point (frozen patterns, the controller a device runs), which decides
//! whether a deviation from the gait dies out (every |λ| < 1) and how fast (the largest |λ|,
//! the spectral radius ρ).

use super::Figure;
use super::style::{self, DrawResult, LegendEntry, Marker, SeriesStyle};
use gaitlab_fit::gait::Gait;
use plotters::prelude::*;

/// File name of the figure.
pub const FILE: &str = "poincare_eigenvalues.png";

const EIGEN: SeriesStyle = SeriesStyle {
    color: RGBColor(213, 94, 0),
    dash: style::Dash::Solid,
    marker: Marker::Diamond,
};
const CIRCLE: SeriesStyle = SeriesStyle {
    color: RGBColor(60, 60, 60),
    dash: style::Dash::Solid,
    marker: Marker::Circle,
};
const MARGIN: SeriesStyle = SeriesStyle {
    color: RGBColor(0, 114, 178),
    dash: style::Dash::Dashed,
    marker: Marker::Circle,
};

/// The eigenvalues of `g` in the complex plane with the unit circle and, when given, the
/// circle of radius `1 − margin` the design asked ρ to stay inside.
pub fn eigenvalues(g: &Gait, context: &str, margin: Option<f64>) -> DrawResult<Figure> {
    let title = format!(
        "{context}: Poincaré eigenvalues, ρ = {:.4}",
        g.spectral_radius
    );
    let stable = if g.spectral_radius < 1.0 {
        "inside it: the gait is stable"
    } else {
        "one outside it: the gait is unstable"
    };
    let caption = format!(
        "The {} eigenvalues of the Jacobian of the gait's return map (the section at the assisted leg's lift-off, AL, \
         patterns frozen as the controller runs them) in the complex plane, against the unit circle ({stable}); the \
         largest modulus, the spectral radius, is how much of a deviation survives each cycle.{}",
        g.eigenvalues.len(),
        margin.map_or(String::new(), |m| format!(
            " Dashed: the bound ρ ≤ {:.2} the optimisation asked for.",
            1.0 - m
        ))
    );
    // a circle of radius r as (x, y) columns, 256 chords
    let circle = |r: f64| -> (Vec<f64>, Vec<f64>) {
        (0..=256)
            .map(|k| {
                let a = std::f64::consts::TAU * k as f64 / 256.0;
                (r * a.cos(), r * a.sin())
            })
            .unzip()
    };
    // the plane out to the unit circle, or further where an eigenvalue lies outside it
    let reach = g
        .eigenvalues
        .iter()
        .map(|[re, im]| re.hypot(*im))
        .fold(1.0f64, f64::max)
        * 1.1;
    let points: Vec<(f64, f64)> = g.eigenvalues.iter().map(|&[re, im]| (re, im)).collect();
    let mut legend = vec![
        LegendEntry {
            label: "eigenvalue".into(),
            style: EIGEN,
            line: false,
            marker: true,
            band: false,
        },
        LegendEntry {
            label: "unit circle |λ| = 1".into(),
            style: CIRCLE,
            line: true,
            marker: false,
            band: false,
        },
    ];
    if let Some(m) = margin {
        legend.push(LegendEntry {
            label: format!("bound |λ| = {:.2}", 1.0 - m),
            style: MARGIN,
            line: true,
            marker: false,
            band: false,
        });
    }
    // a square plot area (the circle round): the width less the y-label area and margins
    // equals the height less the title, legend, caption and x-label strips
    let (png, w, h) = style::render_png(640, 700, |root| {
        root.fill(&WHITE)?;
        let (top, body) = root.split_vertically(style::px(34.0));
        let (leg, body) = body.split_vertically(style::px(30.0));
        style::draw_title(&top, &title)?;
        style::draw_legend(&leg, &legend)?;
        let mut chart = style::build_chart(&body, "Complex plane", -reach..reach, (-reach, reach))?;
        let fmt = |v: &f64| format!("{v:.1}");
        style::draw_mesh(&mut chart, "Re λ", "Im λ", 9, Some(&fmt), Some(&fmt))?;
        style::draw_hline(&mut chart, -reach, reach, 0.0)?;
        let bounds = std::iter::once((1.0, &CIRCLE)).chain(margin.map(|m| (1.0 - m, &MARGIN)));
        for (r, look) in bounds {
            let (xs, ys) = circle(r);
            style::draw_curve(&mut chart, &xs, &ys, look, 0, 0)?;
        }
        style::draw_markers(
            &mut chart,
            &points,
            EIGEN.marker,
            style::px(5.0),
            EIGEN.color,
        )?;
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
