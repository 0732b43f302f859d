//! The look shared by every report figure: the embedded font, the 2× pixel scale, the
//! colour + line-style + marker of each series, and the drawing helpers (curves with gaps,
//! SD bands, the legend strip, PNG encoding).
//!
//! Figures must survive greyscale printing, so a series is never told apart by colour alone:
//! each one also has its own dash pattern and marker shape. The colours are the Okabe–Ito
//! palette (distinguishable with the common colour-vision deficiencies) ordered so that
//! neighbouring series also differ in lightness.

use plotters::coord::Shift;
use plotters::coord::ranged1d::Ranged;
use plotters::coord::ranged1d::ValueFormatter;
use plotters::coord::types::RangedCoordf64;
use plotters::element::{
    Circle, DashedPathElement, EmptyElement, PathElement, Polygon, Rectangle, Text,
};
use plotters::prelude::{
    BitMapBackend, Cartesian2d, ChartContext, DrawingArea, IntoDrawingArea, IntoFont, TextStyle,
};
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{Color, FontStyle, RGBAColor, RGBColor, ShapeStyle};
use std::error::Error;
use std::sync::OnceLock;

/// Pixels per logical pixel. Figures are laid out in logical pixels (the size the HTML report
/// shows them at) and rendered at twice that, so text stays sharp on high-density screens and
/// in print.
pub const SCALE: u32 = 2;

/// The font family name the embedded DejaVu Sans is registered under.
const FAMILY: &str = "sans-serif";

/// A drawing error of any backend, boxed so every figure function has one error type.
pub type DrawResult<T = ()> = Result<T, Box<dyn Error>>;

/// A chart with an f64 y axis over an x axis of type `X` on the bitmap backend.
pub type Chart<'a, 'b, X> = ChartContext<'a, BitMapBackend<'b>, Cartesian2d<X, RangedCoordf64>>;

/// Registers the embedded font once per process. plotters' `ab_glyph` backend has no font
/// until one is registered, and without one every text draw fails (research/crates.md §3.9);
/// the font is compiled into the binary, so no system font is ever looked up.
pub fn ensure_font() -> Result<(), String> {
    static REGISTERED: OnceLock<Result<(), String>> = OnceLock::new();
    REGISTERED
        .get_or_init(|| {
            plotters::style::register_font(FAMILY, FontStyle::Normal, dejavu::sans::regular())
                .and_then(|()| {
                    plotters::style::register_font(FAMILY, FontStyle::Bold, dejavu::sans::bold())
                })
                .map_err(|_| "the embedded DejaVu Sans font could not be loaded".to_string())
        })
        .clone()
}

/// A logical length in device pixels.
pub fn px(logical: f64) -> i32 {
    (logical * SCALE as f64).round() as i32
}

/// The regular text style at a logical size.
pub fn text(size_logical: f64) -> TextStyle<'static> {
    (FAMILY, size_logical * SCALE as f64)
        .into_font()
        .color(&INK)
}

/// The bold text style at a logical size (titles).
pub fn bold(size_logical: f64) -> TextStyle<'static> {
    (FAMILY, size_logical * SCALE as f64)
        .into_font()
        .style(FontStyle::Bold)
        .color(&INK)
}

/// Text colour: near-black reads as black in print and is softer on screen.
pub const INK: RGBColor = RGBColor(25, 25, 25);
/// Grid lines: light enough to stay behind the data in greyscale.
pub const GRID: RGBColor = RGBColor(225, 225, 225);

/// How a line is stroked.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dash {
    Solid,
    /// Medium dashes.
    Dashed,
    /// Short dashes with short gaps: reads as dotted at line widths this thick.
    Dotted,
    /// Long dashes.
    Long,
}

/// The shape drawn on a series' points.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Marker {
    Circle,
    Triangle,
    Square,
    Diamond,
    Cross,
}

/// Everything that identifies one series in a figure.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SeriesStyle {
    pub color: RGBColor,
    pub dash: Dash,
    pub marker: Marker,
}

impl SeriesStyle {
    /// The stroke of the series' line (logical width 2.25).
    pub fn stroke(&self) -> ShapeStyle {
        self.color.stroke_width(px(2.25) as u32)
    }
    /// The fill of its SD band: the line colour, light.
    pub fn band(&self) -> RGBAColor {
        self.color.mix(0.2)
    }
}

const BLUE: RGBColor = RGBColor(0, 114, 178);
const ORANGE: RGBColor = RGBColor(230, 159, 0);
const VERMILION: RGBColor = RGBColor(213, 94, 0);
const GREEN: RGBColor = RGBColor(0, 158, 115);
const PURPLE: RGBColor = RGBColor(204, 121, 167);
const SKY: RGBColor = RGBColor(86, 180, 233);

/// Left side: dark blue, solid, circles. Right side: light orange, dashed, triangles. The pair
/// is far apart in lightness, so it also separates in greyscale.
pub fn side_style(side: gaitlab_ingest::trial::Side) -> SeriesStyle {
    match side {
        gaitlab_ingest::trial::Side::Left => SeriesStyle {
            color: BLUE,
            dash: Dash::Solid,
            marker: Marker::Circle,
        },
        gaitlab_ingest::trial::Side::Right => SeriesStyle {
            color: ORANGE,
            dash: Dash::Dashed,
            marker: Marker::Triangle,
        },
    }
}

/// The style of the i-th trial of a session (cycling after six, with distinct dash + marker
/// pairs for the protocol's five trials).
pub fn trial_style(i: usize) -> SeriesStyle {
    const STYLES: [SeriesStyle; 6] = [
        SeriesStyle {
            color: INK,
            dash: Dash::Solid,
            marker: Marker::Circle,
        },
        SeriesStyle {
            color: VERMILION,
            dash: Dash::Dashed,
            marker: Marker::Triangle,
        },
        SeriesStyle {
            color: BLUE,
            dash: Dash::Dotted,
            marker: Marker::Square,
        },
        SeriesStyle {
            color: GREEN,
            dash: Dash::Long,
            marker: Marker::Diamond,
        },
        SeriesStyle {
            color: PURPLE,
            dash: Dash::Solid,
            marker: Marker::Cross,
        },
        SeriesStyle {
            color: SKY,
            dash: Dash::Dashed,
            marker: Marker::Square,
        },
    ];
    STYLES[i % STYLES.len()]
}

/// Dash length and gap in device pixels, or None for a solid line.
fn dash_pattern(d: Dash) -> Option<(i32, i32)> {
    match d {
        Dash::Solid => None,
        Dash::Dashed => Some((px(7.0), px(4.0))),
        Dash::Dotted => Some((px(2.5), px(3.0))),
        Dash::Long => Some((px(14.0), px(5.0))),
    }
}

/// The outline of a polygonal marker of radius `r` around (0, 0), in device pixels; None for
/// the circle and the cross, which are not polygons.
fn marker_polygon(m: Marker, r: i32) -> Option<Vec<(i32, i32)>> {
    let h = r + r / 3;
    match m {
        Marker::Square => Some(vec![(-r, -r), (r, -r), (r, r), (-r, r)]),
        Marker::Triangle => Some(vec![(0, -h), (h, h * 2 / 3), (-h, h * 2 / 3)]),
        Marker::Diamond => Some(vec![(0, -h), (h, 0), (0, h), (-h, 0)]),
        Marker::Circle | Marker::Cross => None,
    }
}

/// The stroke of a cross marker: thick enough to read as a marker, not a line.
fn cross_stroke(color: RGBColor, r: i32) -> ShapeStyle {
    color.stroke_width((r / 2).max(2) as u32)
}

/// Draws `m` markers of radius `r` (device pixels) at data points. Each marker kind is its
/// own concrete element type: plotters' boxed `DynElement` would need a `'static` backend.
pub fn draw_markers<X: Ranged<ValueType = f64>>(
    chart: &mut Chart<'_, '_, X>,
    points: &[(f64, f64)],
    m: Marker,
    r: i32,
    color: RGBColor,
) -> DrawResult {
    let fill = color.filled();
    match (m, marker_polygon(m, r)) {
        (_, Some(poly)) => {
            chart.draw_series(
                points
                    .iter()
                    .map(|&p| EmptyElement::at(p) + Polygon::new(poly.clone(), fill)),
            )?;
        }
        (Marker::Cross, None) => {
            let s = cross_stroke(color, r);
            chart.draw_series(points.iter().map(|&p| {
                EmptyElement::at(p)
                    + PathElement::new(vec![(-r, -r), (r, r)], s)
                    + PathElement::new(vec![(-r, r), (r, -r)], s)
            }))?;
        }
        (_, None) => {
            chart.draw_series(
                points
                    .iter()
                    .map(|&p| EmptyElement::at(p) + Circle::new((0, 0), r, fill)),
            )?;
        }
    }
    Ok(())
}

/// Draws one marker at a device-pixel position of `area` (legend swatches).
fn draw_marker_px(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    at: (i32, i32),
    m: Marker,
    r: i32,
    color: RGBColor,
) -> DrawResult {
    let fill = color.filled();
    match (m, marker_polygon(m, r)) {
        (_, Some(poly)) => area.draw(&(EmptyElement::at(at) + Polygon::new(poly, fill)))?,
        (Marker::Cross, None) => {
            let s = cross_stroke(color, r);
            area.draw(
                &(EmptyElement::at(at)
                    + PathElement::new(vec![(-r, -r), (r, r)], s)
                    + PathElement::new(vec![(-r, r), (r, -r)], s)),
            )?
        }
        (_, None) => area.draw(&(EmptyElement::at(at) + Circle::new((0, 0), r, fill)))?,
    }
    Ok(())
}

/// The maximal runs of consecutive points whose coordinates are both finite: a gap in the
/// data (NaN) breaks the line instead of being bridged or drawn at zero.
pub fn finite_runs(xs: &[f64], ys: &[f64]) -> Vec<Vec<(f64, f64)>> {
    let mut runs = Vec::new();
    let mut cur = Vec::new();
    for (&x, &y) in xs.iter().zip(ys) {
        if x.is_finite() && y.is_finite() {
            cur.push((x, y));
        } else if !cur.is_empty() {
            runs.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        runs.push(cur);
    }
    runs
}

/// Draws a curve with its dash pattern, breaking it at gaps, and a marker on every
/// `marker_every`-th point starting at `marker_offset` (offsets differ between series so
/// overlapping curves keep visible markers); `marker_every` 0 draws no marker.
pub fn draw_curve<X: Ranged<ValueType = f64>>(
    chart: &mut Chart<'_, '_, X>,
    xs: &[f64],
    ys: &[f64],
    style: &SeriesStyle,
    marker_every: usize,
    marker_offset: usize,
) -> DrawResult {
    let stroke = style.stroke();
    for run in finite_runs(xs, ys) {
        match dash_pattern(style.dash) {
            None => {
                chart.draw_series(std::iter::once(PathElement::new(run.clone(), stroke)))?;
            }
            Some((len, gap)) => {
                chart.draw_series(std::iter::once(DashedPathElement::new(
                    run.clone(),
                    len,
                    gap,
                    stroke,
                )))?;
            }
        }
    }
    if marker_every == 0 {
        return Ok(());
    }
    let every = marker_every;
    let points: Vec<(f64, f64)> = xs
        .iter()
        .zip(ys)
        .enumerate()
        .filter(|(i, (x, y))| *i % every == marker_offset % every && x.is_finite() && y.is_finite())
        .map(|(_, (&x, &y))| (x, y))
        .collect();
    draw_markers(chart, &points, style.marker, px(3.5), style.color)
}

/// Draws the band between `lo` and `hi` (e.g. mean − SD and mean + SD) as filled polygons,
/// one per run where both bounds are finite.
pub fn draw_band<X: Ranged<ValueType = f64>>(
    chart: &mut Chart<'_, '_, X>,
    xs: &[f64],
    lo: &[f64],
    hi: &[f64],
    fill: RGBAColor,
) -> DrawResult {
    let mut start = None;
    let finite = |i: usize| xs[i].is_finite() && lo[i].is_finite() && hi[i].is_finite();
    let n = xs.len().min(lo.len()).min(hi.len());
    for i in 0..=n {
        let ok = i < n && finite(i);
        match (ok, start) {
            (true, None) => start = Some(i),
            (false, Some(s)) => {
                let mut poly: Vec<(f64, f64)> = (s..i).map(|k| (xs[k], hi[k])).collect();
                poly.extend((s..i).rev().map(|k| (xs[k], lo[k])));
                if i - s >= 2 {
                    chart.draw_series(std::iter::once(Polygon::new(poly, fill.filled())))?;
                }
                start = None;
            }
            _ => {}
        }
    }
    Ok(())
}

/// One legend entry: its label and the series style it explains. `line: false` draws the
/// marker alone (for scatter points).
pub struct LegendEntry {
    pub label: String,
    pub style: SeriesStyle,
    pub line: bool,
    /// Draw the series' marker on the swatch.
    pub marker: bool,
    /// Draw a band swatch behind the line (mean ± SD curves).
    pub band: bool,
}

/// Draws the legend as one centred row of entries across `area` (a strip above the panels, so
/// it can never hide data).
pub fn draw_legend(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    entries: &[LegendEntry],
) -> DrawResult {
    let font = text(12.5);
    let swatch = px(34.0);
    let gap = px(8.0);
    let spacing = px(22.0);
    let widths: Vec<i32> = entries
        .iter()
        .map(|e| {
            area.estimate_text_size(&e.label, &font)
                .map(|(w, _)| w as i32)
        })
        .collect::<Result<_, _>>()?;
    let total: i32 = widths.iter().map(|w| swatch + gap + w).sum::<i32>()
        + spacing * (entries.len() as i32 - 1).max(0);
    let (w, h) = area.dim_in_pixel();
    let mut x = ((w as i32 - total) / 2).max(px(4.0));
    let y = h as i32 / 2;
    for (e, tw) in entries.iter().zip(widths) {
        if e.band {
            area.draw(&Rectangle::new(
                [(x, y - px(7.0)), (x + swatch, y + px(7.0))],
                e.style.band().filled(),
            ))?;
        }
        if e.line {
            let pts = vec![(x, y), (x + swatch, y)];
            match dash_pattern(e.style.dash) {
                None => area.draw(&PathElement::new(pts, e.style.stroke()))?,
                Some((len, g)) => {
                    area.draw(&DashedPathElement::new(pts, len, g, e.style.stroke()))?
                }
            }
        }
        if e.marker {
            draw_marker_px(
                area,
                (x + swatch / 2, y),
                e.style.marker,
                px(3.5),
                e.style.color,
            )?;
        }
        area.draw(&Text::new(
            e.label.clone(),
            (x + swatch + gap, y),
            font.pos(Pos::new(HPos::Left, VPos::Center)),
        ))?;
        x += swatch + gap + tw + spacing;
    }
    Ok(())
}

/// Writes `message` centred in `area`: a panel whose data are missing says so instead of
/// showing empty axes.
pub fn draw_no_data(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    title: &str,
    message: &str,
) -> DrawResult {
    let (w, h) = area.dim_in_pixel();
    area.draw(&Text::new(
        title.to_string(),
        (w as i32 / 2, px(16.0)),
        bold(14.0).pos(Pos::new(HPos::Center, VPos::Center)),
    ))?;
    area.draw(&Text::new(
        message.to_string(),
        (w as i32 / 2, h as i32 / 2),
        text(13.0).pos(Pos::new(HPos::Center, VPos::Center)),
    ))?;
    Ok(())
}

/// An axis range covering `values` (finite ones) with 6 % headroom each side; `zero` forces
/// 0 into the range (forces, so the baseline is visible). Falls back to ±1 around a single
/// value.
pub fn range_of(values: impl IntoIterator<Item = f64>, zero: bool) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = values
        .into_iter()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return None;
    }
    if zero {
        lo = lo.min(0.0);
        hi = hi.max(0.0);
    }
    if hi - lo < 1e-12 {
        let pad = if lo.abs() > 1e-12 {
            lo.abs() * 0.1
        } else {
            1.0
        };
        return Some((lo - pad, hi + pad));
    }
    let pad = 0.06 * (hi - lo);
    Some((lo - pad, hi + pad))
}

/// `range` widened symmetrically to at least `min_span`, so that differences far below a
/// metric's meaningful resolution (0.1 steps/min of cadence) are not blown up to fill the
/// panel.
pub fn widen(range: (f64, f64), min_span: f64) -> (f64, f64) {
    let (lo, hi) = range;
    if hi - lo >= min_span {
        return range;
    }
    let mid = (lo + hi) / 2.0;
    (mid - min_span / 2.0, mid + min_span / 2.0)
}

/// Draws `draw` onto a white canvas of `w_logical` × `h_logical` logical pixels and returns
/// the PNG bytes with their device size. The PNG records 144 dpi (2 × 72) so viewers that
/// honour it show the figure at its logical size.
pub fn render_png(
    w_logical: u32,
    h_logical: u32,
    draw: impl FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> DrawResult,
) -> DrawResult<(Vec<u8>, u32, u32)> {
    ensure_font()?;
    let (w, h) = (w_logical * SCALE, h_logical * SCALE);
    let mut rgb = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        draw(&root)?;
        root.present()?;
    }
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, w, h);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_compression(png::Compression::Default);
        // 144 dpi in pixels per metre.
        enc.set_pixel_dims(Some(png::PixelDimensions {
            xppu: 5669,
            yppu: 5669,
            unit: png::Unit::Meter,
        }));
        let mut writer = enc.write_header()?;
        writer.write_image_data(&rgb)?;
        writer.finish()?;
    }
    Ok((out, w, h))
}

/// Draws a figure title centred in `area`.
pub fn draw_title(area: &DrawingArea<BitMapBackend<'_>, Shift>, title: &str) -> DrawResult {
    let (w, h) = area.dim_in_pixel();
    area.draw(&Text::new(
        title.to_string(),
        (w as i32 / 2, h as i32 / 2),
        bold(16.0).pos(Pos::new(HPos::Center, VPos::Center)),
    ))?;
    Ok(())
}

/// A panel's chart: caption, axes areas sized for the 2× fonts, and the data ranges.
pub fn build_chart<'a, 'b, X, XR>(
    area: &'a DrawingArea<BitMapBackend<'b>, Shift>,
    caption: &str,
    x: XR,
    y: (f64, f64),
) -> DrawResult<Chart<'a, 'b, X>>
where
    X: Ranged<ValueType = f64>,
    XR: plotters::coord::ranged1d::AsRangedCoord<CoordDescType = X, Value = f64>,
{
    let chart = plotters::chart::ChartBuilder::on(area)
        .caption(caption, bold(13.5))
        .margin(px(10.0))
        // Room for the last x tick label, which is centred on the axis end.
        .margin_right(px(22.0))
        .x_label_area_size(px(46.0))
        .y_label_area_size(px(64.0))
        .build_cartesian_2d(x, y.0..y.1)?;
    Ok(chart)
}

/// Axes, grid, tick labels and axis titles (with units) of a panel. `x_fmt` / `y_fmt` format
/// the tick labels when the default does not suit (category names, small numbers).
pub fn draw_mesh<X: Ranged<ValueType = f64> + ValueFormatter<f64>>(
    chart: &mut Chart<'_, '_, X>,
    x_desc: &str,
    y_desc: &str,
    x_labels: usize,
    x_fmt: Option<&dyn Fn(&f64) -> String>,
    y_fmt: Option<&dyn Fn(&f64) -> String>,
) -> DrawResult {
    let y = chart.y_range();
    let auto = tick_formatter(y.end - y.start);
    let mut mesh = chart.configure_mesh();
    mesh.x_desc(x_desc)
        .y_desc(y_desc)
        .x_labels(x_labels)
        .y_labels(7)
        .label_style(text(11.5))
        .axis_desc_style(text(12.5))
        .axis_style(INK.stroke_width(px(1.0) as u32))
        .bold_line_style(GRID.stroke_width(px(0.5).max(1) as u32))
        .light_line_style(plotters::style::TRANSPARENT)
        .set_all_tick_mark_size(px(4.0));
    if let Some(f) = x_fmt {
        mesh.x_label_formatter(f);
    }
    mesh.y_label_formatter(y_fmt.unwrap_or(&auto));
    mesh.draw()?;
    Ok(())
}

/// A tick-label formatter for an axis spanning `span`: as many decimals as neighbouring
/// ticks (about span/6 apart) need to differ, and never "-0".
pub fn tick_formatter(span: f64) -> impl Fn(&f64) -> String {
    let digits = tick_digits(span);
    move |v: &f64| {
        let s = format!("{v:.digits$}");
        // A tick a rounding error below zero prints as "-0.0".
        if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
            s[1..].to_string()
        } else {
            s
        }
    }
}

/// Decimals that resolve ticks about span/6 apart (I_EPO in BW·s spans ~0.004: 4 decimals).
pub fn tick_digits(span: f64) -> usize {
    if !(span.is_finite() && span > 0.0) {
        return 2;
    }
    (-(span / 6.0).log10()).ceil().clamp(0.0, 6.0) as usize
}

/// Draws a horizontal reference line at y across the chart's x range (zero force).
pub fn draw_hline<X: Ranged<ValueType = f64>>(
    chart: &mut Chart<'_, '_, X>,
    x0: f64,
    x1: f64,
    y: f64,
) -> DrawResult {
    chart.draw_series(std::iter::once(PathElement::new(
        vec![(x0, y), (x1, y)],
        RGBColor(120, 120, 120).stroke_width(px(0.75) as u32),
    )))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tick_labels_resolve_the_ticks_without_minus_zero() {
        assert_eq!(tick_digits(0.004), 4);
        assert_eq!(tick_digits(1.2), 1);
        assert_eq!(tick_digits(50.0), 0);
        let f = tick_formatter(0.4);
        assert_eq!(f(&-0.0001), "0.00");
        assert_eq!(f(&-0.1), "-0.10");
    }

    #[test]
    fn gaps_break_curves() {
        let runs = finite_runs(
            &[0.0, 1.0, 2.0, 3.0, 4.0],
            &[1.0, f64::NAN, 2.0, 3.0, f64::INFINITY],
        );
        assert_eq!(runs, vec![vec![(0.0, 1.0)], vec![(2.0, 2.0), (3.0, 3.0)]]);
    }

    #[test]
    fn ranges_pad_and_include_zero_when_asked() {
        let (lo, hi) = range_of([1.0, 2.0, f64::NAN], true).unwrap();
        assert!(lo < 0.0 && hi > 2.0);
        assert!(range_of([f64::NAN], false).is_none());
        let (lo, hi) = range_of([5.0], false).unwrap();
        assert!(lo < 5.0 && hi > 5.0);
        let (lo, hi) = widen((97.7, 97.9), 10.0);
        assert!((hi - lo - 10.0).abs() < 1e-9 && ((lo + hi) / 2.0 - 97.8).abs() < 1e-9);
        assert_eq!(widen((0.0, 20.0), 10.0), (0.0, 20.0));
    }

    #[test]
    fn a_figure_renders_with_the_embedded_font() {
        let (png, w, h) = render_png(200, 100, |root| {
            root.fill(&plotters::style::WHITE)?;
            draw_title(root, "θ ± SD · BW")
        })
        .unwrap();
        assert_eq!((w, h), (400, 200));
        assert_eq!(&png[1..4], b"PNG");
    }
}
