//! Drawing a prepared page with plotters, to SVG (in memory) or PNG.
//!
//! plotters draws the grid, the axes, tick marks and the series; all text
//! (titles, captions, tick labels, axis descriptions, legends) goes through
//! [`Painter`] (see [`super::text`] for why), and legends are laid out here
//! (see [`super::legend`]).

use std::ops::Range;
use std::path::Path;
use std::sync::OnceLock;

use plotters::backend::{BitMapBackend, DrawingBackend, SVGBackend};
use plotters::chart::{ChartBuilder, ChartContext};
use plotters::coord::cartesian::Cartesian2d;
use plotters::coord::ranged1d::{KeyPointHint, NoDefaultFormatting, Ranged, ValueFormatter};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::{CoordTranslate, Shift};
use plotters::drawing::{DrawingArea, DrawingAreaErrorKind, IntoDrawingArea};
use plotters::element::{Circle, PathElement, Polygon, Rectangle};
use plotters::style::{Color as _, FontStyle, IntoFont, RGBAColor, RGBColor, ShapeStyle};

use super::legend::{self, Occupied, Rect, Shape};
use super::prepare::{AxisRange, Bar, Geometry, GeometryKind, Prepared, PreparedPanel};
use super::text::{HAlign, Painter, Placement, TextMode, VAlign};
use super::ticks::{TickFormat, log_ticks, tick_values};
use super::{Color, LineStyle, Scale};
use crate::error::{ImageFormat, ReportError, Result};

/// The font used for all text (registered under the `sans-serif` family).
pub(crate) static FONT_BYTES: &[u8] = include_bytes!("../../../../assets/DejaVuSans.ttf");

/// Registers the embedded font with plotters (once per process).
///
/// Both backends need it: glyphs are rasterised with the registered font,
/// and plotters estimates text extents with it.
fn ensure_font() -> Result<()> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, FONT_BYTES).is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(ReportError::FontUnavailable)
    }
}

type DrawResult<T, DB> =
    std::result::Result<T, DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

const TEXT: RGBColor = RGBColor(20, 20, 20);
const WHITE: RGBColor = RGBColor(255, 255, 255);

fn rgb(c: Color) -> RGBColor {
    RGBColor(c.0, c.1, c.2)
}

/// The colour of error bars drawn over bars of colour `c`.
fn darker(c: Color) -> RGBColor {
    RGBColor(c.0 / 2, c.1 / 2, c.2 / 2)
}

/// Figure title font size for a page of the given full size.
pub(crate) fn title_font_size(width: u32, height: u32) -> f64 {
    (f64::from(width.min(height)) * 0.035).clamp(14.0, 32.0)
}

/// Vertical space taken by a figure title of font size `size`, in pixels.
pub(crate) fn title_height(size: f64) -> u32 {
    (size * 1.25) as u32 + 10
}

/// Sizes derived from a panel's grid cell.
struct Metrics {
    caption: f64,
    desc: f64,
    tick: f64,
    stroke: u32,
    margin: u32,
    /// Length of tick marks.
    tick_len: i32,
}

impl Metrics {
    fn for_cell(width: u32, height: u32) -> Self {
        let s = f64::from(width.min(height));
        Self {
            caption: (s * 0.05).clamp(11.0, 24.0),
            desc: (s * 0.04).clamp(10.0, 19.0),
            tick: (s * 0.034).clamp(9.0, 16.0),
            stroke: ((s / 250.0).round() as u32).clamp(1, 4),
            margin: ((s * 0.03) as u32).clamp(4, 16),
            tick_len: 5,
        }
    }
}

/// The SVG document of a prepared page.
pub(crate) fn render_svg(prepared: &Prepared<'_>, path: &Path) -> Result<String> {
    ensure_font()?;
    let layout = &prepared.layout;
    let mut svg = String::with_capacity(256 * 1024);
    {
        let root =
            SVGBackend::with_string(&mut svg, (layout.width, layout.height)).into_drawing_area();
        draw_page(prepared, &root, Painter::new(TextMode::Svg), None)
            .map_err(|e| render_error(ImageFormat::Svg, path, e))?;
    }
    Ok(svg)
}

/// Renders a prepared page as PNG into the file `target` (whose name must
/// end in `.png`); `path` is only used in error messages.
pub(crate) fn render_png(prepared: &Prepared<'_>, target: &Path, path: &Path) -> Result<()> {
    ensure_font()?;
    let layout = &prepared.layout;
    let root = BitMapBackend::new(target, (layout.width, layout.height)).into_drawing_area();
    draw_page(prepared, &root, Painter::new(TextMode::Raster), None)
        .map_err(|e| render_error(ImageFormat::Png, path, e))
}

/// Renders a prepared page into an RGB buffer (tests).
#[cfg(test)]
pub(crate) fn render_rgb(prepared: &Prepared<'_>) -> Result<Vec<u8>> {
    ensure_font()?;
    let layout = &prepared.layout;
    let mut buffer = vec![0u8; layout.width as usize * layout.height as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buffer, (layout.width, layout.height))
            .into_drawing_area();
        draw_page(prepared, &root, Painter::new(TextMode::Raster), None)
            .map_err(|e| render_error(ImageFormat::Png, Path::new("<memory>"), e))?;
    }
    Ok(buffer)
}

/// Draws `text` into an RGB buffer of `size`, anchored at `at` (tests).
#[cfg(test)]
pub(crate) fn render_text_rgb(
    text: &str,
    font_size: f64,
    size: (u32, u32),
    at: Placement,
) -> Result<Vec<u8>> {
    ensure_font()?;
    let mut buffer = vec![255u8; size.0 as usize * size.1 as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buffer, size).into_drawing_area();
        Painter::new(TextMode::Raster)
            .draw(&root, text, font_size, RGBColor(0, 0, 0), at)
            .and_then(|()| root.present())
            .map_err(|e| render_error(ImageFormat::Png, Path::new("<memory>"), e))?;
    }
    Ok(buffer)
}

/// What was drawn in one panel, in backend pixels (tests).
#[derive(Debug, Clone)]
#[cfg_attr(not(test), allow(dead_code))]
pub(crate) struct PanelReport {
    /// The plot area (inside the axes).
    pub plot: Rect,
    /// The series' geometry.
    pub occupied: Occupied,
    /// The legend's rectangle and where it went, if there is a legend.
    pub legend: Option<(Rect, LegendSpot)>,
    /// The legend's swatches, in order.
    pub swatches: Vec<Swatch>,
}

/// Where a legend went.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum LegendSpot {
    /// Inside the plot area, at full size.
    Inside,
    /// Inside the plot area, with smaller text.
    InsideCompact,
    /// Below the plot area.
    Below,
}

/// Renders a prepared page (to SVG, discarded) and reports what each panel
/// drew where (tests).
#[cfg(test)]
pub(crate) fn render_report(prepared: &Prepared<'_>) -> Result<Vec<PanelReport>> {
    ensure_font()?;
    let layout = &prepared.layout;
    let mut svg = String::new();
    let mut reports = Vec::new();
    {
        let root =
            SVGBackend::with_string(&mut svg, (layout.width, layout.height)).into_drawing_area();
        draw_page(
            prepared,
            &root,
            Painter::new(TextMode::Svg),
            Some(&mut reports),
        )
        .map_err(|e| render_error(ImageFormat::Svg, Path::new("<memory>"), e))?;
    }
    Ok(reports)
}

fn render_error<E>(format: ImageFormat, path: &Path, source: DrawingAreaErrorKind<E>) -> ReportError
where
    E: std::error::Error + Send + Sync + 'static,
{
    ReportError::Render {
        format,
        path: path.to_path_buf(),
        source: Box::new(source),
    }
}

fn draw_page<DB: DrawingBackend>(
    prepared: &Prepared<'_>,
    root: &DrawingArea<DB, Shift>,
    painter: Painter,
    mut reports: Option<&mut Vec<PanelReport>>,
) -> DrawResult<(), DB> {
    let layout = &prepared.layout;
    root.fill(&WHITE)?;
    let body = if layout.title.is_empty() {
        root.clone()
    } else {
        let (top, body) = root.split_vertically(layout.title_height);
        let (w, h) = top.dim_in_pixel();
        painter.draw(
            &top,
            &layout.title,
            prepared.title_size,
            TEXT,
            Placement::new((w as i32 / 2, h as i32 / 2), HAlign::Center, VAlign::Center),
        )?;
        body
    };
    let cells = body.split_evenly((layout.rows, layout.columns));
    for (panel, cell) in prepared.panels.iter().zip(&cells) {
        let report = draw_panel(cell, panel, painter)?;
        if let Some(reports) = reports.as_deref_mut() {
            reports.push(report);
        }
    }
    root.present()
}

/// A coordinate axis: linear or logarithmic mapping, with our own tick
/// positions (bold: labelled, light: minor grid lines).
#[derive(Debug, Clone)]
struct AxisCoord {
    range: AxisRange,
    bold: Vec<f64>,
    /// `None`: plotters' own light lines of a linear axis.
    light: Option<Vec<f64>>,
}

impl AxisCoord {
    fn new(range: AxisRange, bold: Vec<f64>, light: Option<Vec<f64>>) -> Self {
        Self { range, bold, light }
    }
}

impl Ranged for AxisCoord {
    type FormatOption = NoDefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        // As plotters maps linear (and, on logarithms, log) coordinates.
        let f = self.range.fraction(*value);
        let length = limit.1 - limit.0;
        if length == 0 || !f.is_finite() {
            return if f < 0.0 { limit.0 } else { limit.1 };
        }
        if length > 0 {
            limit.0 + (f64::from(length) * f + 1e-3).floor() as i32
        } else {
            limit.0 + (f64::from(length) * f - 1e-3).ceil() as i32
        }
    }

    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            match &self.light {
                Some(light) => light.clone(),
                None => RangedCoordf64::from(self.range.lo..self.range.hi).key_points(hint),
            }
        } else {
            self.bold.clone()
        }
    }

    fn range(&self) -> Range<f64> {
        self.range.lo..self.range.hi
    }
}

impl ValueFormatter<f64> for AxisCoord {
    fn format_ext(&self, _value: &f64) -> String {
        // Labels are drawn by the painter.
        String::new()
    }
}

/// Tick values and label texts of one axis.
struct AxisTicks {
    values: Vec<f64>,
    labels: Vec<String>,
    /// plotters' light-line positions (`None`: its own, for linear axes).
    light: Option<Vec<f64>>,
    widest: f64,
}

impl AxisTicks {
    fn coord(&self, range: AxisRange) -> AxisCoord {
        AxisCoord::new(range, self.values.clone(), self.light.clone())
    }
}

/// Chooses the ticks (at most `max_ticks`) and label texts of a numeric
/// axis; when `room` is given (x axis), fewer ticks are used until the
/// labels fit side by side in `room` pixels.
fn numeric_ticks(
    painter: &Painter,
    range: AxisRange,
    mut max_ticks: usize,
    size: f64,
    room: Option<f64>,
) -> AxisTicks {
    loop {
        let values = tick_values(range, max_ticks);
        let format = TickFormat::for_axis(range, &values);
        let labels: Vec<String> = values.iter().map(|&v| format.format(v)).collect();
        let widest = labels
            .iter()
            .map(|l| painter.width(l, size))
            .fold(0.0, f64::max);
        let fits = room.is_none_or(|room| values.len() as f64 * (widest + 12.0) <= room);
        if fits || max_ticks <= 2 {
            let light = match range.scale {
                Scale::Linear => None,
                Scale::Log => Some(log_ticks(range.lo, range.hi, max_ticks).light),
            };
            return AxisTicks {
                values,
                labels,
                light,
                widest,
            };
        }
        max_ticks -= 1;
    }
}

/// Ticks of a category axis: one per category, labelled with its name.
fn category_ticks(painter: &Painter, names: &[String], size: f64) -> AxisTicks {
    AxisTicks {
        values: (0..names.len()).map(|i| i as f64).collect(),
        labels: names.to_vec(),
        light: Some(Vec::new()),
        widest: names
            .iter()
            .map(|l| painter.width(l, size))
            .fold(0.0, f64::max),
    }
}

/// Truncates `text` with an ellipsis to at most `room` pixels.
fn fit_text(painter: &Painter, text: &str, size: f64, room: f64) -> String {
    if painter.width(text, size) <= room {
        return text.to_owned();
    }
    let mut chars: Vec<char> = text.chars().collect();
    while !chars.is_empty() {
        chars.pop();
        let candidate: String = chars.iter().collect::<String>() + "…";
        if painter.width(&candidate, size) <= room {
            return candidate;
        }
    }
    String::new()
}

/// A legend swatch: how a series looks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Swatch {
    Line {
        color: Color,
        style: LineStyle,
        bold: bool,
    },
    Band {
        color: Color,
        opacity: f64,
    },
    Points {
        color: Color,
        size: u32,
    },
    Bars {
        color: Color,
    },
}

impl Swatch {
    fn of(geometry: &Geometry<'_>) -> Self {
        let color = geometry.color;
        match &geometry.kind {
            GeometryKind::Line { style, bold, .. } => Swatch::Line {
                color,
                style: *style,
                bold: *bold,
            },
            GeometryKind::Band { opacity, .. } => Swatch::Band {
                color,
                opacity: *opacity,
            },
            GeometryKind::Points { size, .. } => Swatch::Points { color, size: *size },
            GeometryKind::Bars { .. } => Swatch::Bars { color },
        }
    }
}

/// Stroke width of a line series.
fn line_width(stroke: u32, bold: bool) -> u32 {
    if bold {
        (stroke * 3).div_ceil(2).max(stroke + 1)
    } else {
        stroke
    }
}

/// The on/off lengths of a stroke pattern, in pixels, for stroke width `s`;
/// empty for a solid line.
pub(crate) fn dash_pattern(style: LineStyle, s: u32) -> Vec<f64> {
    let s = f64::from(s);
    match style {
        LineStyle::Solid => Vec::new(),
        LineStyle::Dashed => vec![6.0 * s + 2.0, 4.0 * s + 1.0],
        LineStyle::DashDot => vec![6.0 * s + 2.0, 2.5 * s + 1.5, s + 1.0, 2.5 * s + 1.5],
        LineStyle::Dotted => vec![s + 1.0, 2.0 * s + 1.0],
    }
}

/// Splits a polyline into the pieces a stroke `pattern` draws (the pattern
/// runs on across vertices). An empty pattern draws the whole line.
pub(crate) fn dash(points: &[(f64, f64)], pattern: &[f64]) -> Vec<Vec<(f64, f64)>> {
    if pattern.is_empty() || pattern.iter().any(|&l| l.is_nan() || l <= 0.0) {
        return vec![points.to_vec()];
    }
    let mut pieces = Vec::new();
    let mut current: Vec<(f64, f64)> = Vec::new();
    let (mut index, mut left) = (0, pattern[0]);
    for w in points.windows(2) {
        let (mut a, b) = (w[0], w[1]);
        let mut length = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
        while length > 0.0 {
            let on = index % 2 == 0;
            if on && current.is_empty() {
                current.push(a);
            }
            if length < left {
                left -= length;
                if on {
                    current.push(b);
                }
                length = 0.0;
            } else {
                let t = left / length;
                let p = (a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t);
                if on {
                    current.push(p);
                    pieces.push(std::mem::take(&mut current));
                }
                length -= left;
                a = p;
                index = (index + 1) % pattern.len();
                left = pattern[index];
            }
        }
    }
    if current.len() >= 2 {
        pieces.push(current);
    }
    pieces
}

/// Sizes of a legend laid out as one column.
struct LegendBox {
    font: f64,
    swatch: f64,
    gap: f64,
    pad: f64,
    row: f64,
    width: f64,
    height: f64,
}

impl LegendBox {
    fn new(painter: &Painter, labels: &[&str], font: f64) -> Self {
        let swatch = (font * 2.6).round();
        let (gap, pad) = ((font * 0.5).round(), (font * 0.5).round());
        let row = (Painter::line_height(font) * 1.3).round();
        let widest = labels
            .iter()
            .map(|l| painter.width(l, font))
            .fold(0.0, f64::max);
        Self {
            font,
            swatch,
            gap,
            pad,
            row,
            width: (2.0 * pad + swatch + gap + widest).ceil(),
            height: 2.0 * pad + row * labels.len() as f64,
        }
    }

    /// Width of one entry when entries flow in rows.
    fn entry_width(&self, painter: &Painter, label: &str) -> f64 {
        (self.swatch + self.gap + painter.width(label, self.font) + 2.0 * self.pad).ceil()
    }
}

/// Lays entries of the given widths out in rows of at most `room` pixels;
/// returns each entry's (row, x offset) and the number of rows.
fn flow(widths: &[f64], room: f64) -> (Vec<(usize, f64)>, usize) {
    let mut at = Vec::with_capacity(widths.len());
    let (mut row, mut x) = (0, 0.0);
    for &w in widths {
        if x > 0.0 && x + w > room {
            row += 1;
            x = 0.0;
        }
        at.push((row, x));
        x += w;
    }
    (at, if widths.is_empty() { 0 } else { row + 1 })
}

/// The layout decisions of one panel, computed before drawing.
struct PanelSpec {
    x_ticks: AxisTicks,
    y_ticks: AxisTicks,
    /// Whether category labels are turned upright.
    x_rotated: bool,
    x_area: u32,
    y_area: u32,
}

type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<AxisCoord, AxisCoord>>;

fn build_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    prepared: &PreparedPanel<'_>,
    spec: &PanelSpec,
    m: &Metrics,
) -> DrawResult<Chart<'a, DB>, DB> {
    ChartBuilder::on(area)
        .margin(m.margin)
        .margin_right(m.margin + (m.tick * 1.5) as u32)
        .x_label_area_size(spec.x_area)
        .y_label_area_size(spec.y_area)
        .build_cartesian_2d(
            spec.x_ticks.coord(prepared.x),
            spec.y_ticks.coord(prepared.y),
        )
}

/// The plot area of a chart, in backend pixels.
fn plot_rect<DB: DrawingBackend>(chart: &Chart<'_, DB>) -> Rect {
    let (xs, ys) = chart.plotting_area().get_pixel_range();
    Rect::new(
        f64::from(xs.start),
        f64::from(ys.start),
        f64::from(xs.end - 1),
        f64::from(ys.end - 1),
    )
}

fn px<DB: DrawingBackend>(chart: &Chart<'_, DB>, p: (f64, f64)) -> (f64, f64) {
    let (x, y) = chart.backend_coord(&p);
    (f64::from(x), f64::from(y))
}

/// Radius of the dot that shows an isolated point of a line.
fn dot_radius(stroke: u32) -> u32 {
    stroke + 1
}

/// The panel's note as it fits in the plot area, and where it goes.
fn note_box(
    painter: &Painter,
    panel: &super::Panel,
    plot: &Rect,
    m: &Metrics,
) -> Option<(String, Rect)> {
    if panel.note.is_empty() {
        return None;
    }
    let text = fit_text(painter, &panel.note, m.desc, plot.width() - 8.0);
    let (w, h) = (painter.width(&text, m.desc), Painter::line_height(m.desc));
    let (cx, cy) = ((plot.x0 + plot.x1) / 2.0, (plot.y0 + plot.y1) / 2.0);
    let rect = Rect::new(cx - w / 2.0, cy - h / 2.0, cx + w / 2.0, cy + h / 2.0);
    Some((text, rect))
}

/// Where the drawn series (and the note) lie, in backend pixels.
fn occupied<DB: DrawingBackend>(
    chart: &Chart<'_, DB>,
    prepared: &PreparedPanel<'_>,
    painter: &Painter,
    m: &Metrics,
) -> Occupied {
    let stroke = m.stroke;
    let mut out = Occupied {
        reach: f64::from(stroke),
        ..Occupied::default()
    };
    let square = |(x, y): (f64, f64), r: f64| Rect::new(x - r, y - r, x + r, y + r);
    for geometry in &prepared.series {
        match &geometry.kind {
            GeometryKind::Line {
                runs,
                singles,
                bold,
                ..
            } => {
                let width = line_width(stroke, *bold);
                out.reach = out.reach.max(f64::from(width).div_euclid(2.0) + 1.0);
                out.lines.extend(
                    runs.iter()
                        .filter_map(|run| Shape::new(run.iter().map(|&p| px(chart, p)).collect())),
                );
                let r = f64::from(dot_radius(width));
                out.boxes
                    .extend(singles.iter().map(|&p| square(px(chart, p), r)));
            }
            GeometryKind::Band { polygons, .. } => {
                out.areas.extend(polygons.iter().filter_map(|polygon| {
                    Shape::new(polygon.iter().map(|&p| px(chart, p)).collect())
                }));
            }
            GeometryKind::Points { size, points } => {
                let r = f64::from(*size);
                out.boxes
                    .extend(points.iter().map(|&p| square(px(chart, p), r)));
            }
            GeometryKind::Bars { bars } => {
                for bar in bars {
                    let (a, b) = (
                        px(chart, (bar.left, bar.top)),
                        px(chart, (bar.right, bar.base)),
                    );
                    out.boxes.push(Rect::new(a.0, a.1, b.0, b.1));
                    if let Some((lo, hi)) = bar.error {
                        let centre = (bar.left + bar.right) / 2.0;
                        let (top, bottom) = (px(chart, (centre, hi)), px(chart, (centre, lo)));
                        let cap = (b.0 - a.0).abs() / 4.0;
                        out.boxes
                            .push(Rect::new(top.0 - cap, top.1, bottom.0 + cap, bottom.1));
                    }
                }
            }
        }
    }
    if let Some((_, rect)) = note_box(painter, prepared.panel, &plot_rect(chart), m) {
        out.boxes.push(rect);
    }
    out
}

fn draw_panel<DB: DrawingBackend>(
    cell: &DrawingArea<DB, Shift>,
    prepared: &PreparedPanel<'_>,
    painter: Painter,
) -> DrawResult<PanelReport, DB> {
    let panel = prepared.panel;
    let (width, height) = cell.dim_in_pixel();
    let m = Metrics::for_cell(width, height);

    // Caption above the chart.
    let area = if panel.title.is_empty() {
        cell.clone()
    } else {
        let caption_height = (Painter::line_height(m.caption) * 1.4).ceil() as u32 + m.margin;
        let (top, rest) = cell.split_vertically(caption_height);
        let (w, _) = top.dim_in_pixel();
        let title = fit_text(&painter, &panel.title, m.caption, f64::from(w));
        let anchor = (w as i32 / 2, m.margin as i32);
        painter.draw(
            &top,
            &title,
            m.caption,
            TEXT,
            Placement::new(anchor, HAlign::Center, VAlign::Top),
        )?;
        rest
    };
    let (_, area_height) = area.dim_in_pixel();

    // Axis label areas, from the tick labels.
    let desc_room = |text: &str| {
        if text.is_empty() {
            0.0
        } else {
            Painter::line_height(m.desc) * 1.3
        }
    };
    let tick_room = f64::from(m.tick_len) * 2.0;
    let max_y_ticks = ((f64::from(area_height) / (m.tick * 3.0)) as usize).clamp(2, 10);
    let y_ticks = numeric_ticks(&painter, prepared.y, max_y_ticks, m.tick, None);
    let y_area =
        (y_ticks.widest + desc_room(&panel.y_label) + tick_room + 8.0).min(f64::from(width) * 0.4);
    let plot_width = f64::from(width) - y_area - f64::from(3 * m.margin) - m.tick * 1.5;
    let (x_ticks, x_rotated) = if panel.x_categories.is_empty() {
        let max_x_ticks = ((plot_width / (m.tick * 5.0)) as usize).clamp(2, 10);
        let ticks = numeric_ticks(&painter, prepared.x, max_x_ticks, m.tick, Some(plot_width));
        (ticks, false)
    } else {
        let ticks = category_ticks(&painter, &panel.x_categories, m.tick);
        let slot = plot_width / panel.x_categories.len() as f64;
        let rotated = ticks.widest + 8.0 > slot;
        (ticks, rotated)
    };
    let x_label_height = if x_rotated {
        x_ticks.widest.min(f64::from(area_height) * 0.3)
    } else {
        Painter::line_height(m.tick)
    };
    let x_area = (x_label_height + desc_room(&panel.x_label) + tick_room + 8.0)
        .min(f64::from(area_height) * 0.45);
    let spec = PanelSpec {
        x_ticks,
        y_ticks,
        x_rotated,
        x_area: x_area as u32,
        y_area: y_area as u32,
    };

    // Legend entries.
    let entries: Vec<(&str, Swatch)> = prepared
        .series
        .iter()
        .filter(|g| !g.label.is_empty())
        .map(|g| (g.label, Swatch::of(g)))
        .collect();
    let labels: Vec<&str> = entries.iter().map(|e| e.0).collect();
    let want_legend = panel.legend && !entries.is_empty();

    // Lay out once; if the legend finds no free spot inside, again with a
    // strip below for it.
    let chart = build_chart(&area, prepared, &spec, &m)?;
    let plot = plot_rect(&chart);
    let covered = occupied(&chart, prepared, &painter, &m);
    let margin = 8.0;
    let mut spot = None;
    if want_legend {
        for (font, kind) in [
            (m.tick, LegendSpot::Inside),
            ((m.tick * 0.8).max(8.0), LegendSpot::InsideCompact),
        ] {
            let size = LegendBox::new(&painter, &labels, font);
            if let Some(r) = legend::place(&plot, (size.width, size.height), margin, &covered) {
                spot = Some((r, kind, size));
                break;
            }
        }
    }
    if want_legend && spot.is_none() {
        let size = LegendBox::new(&painter, &labels, (m.tick * 0.9).max(8.0));
        let (w, _) = area.dim_in_pixel();
        let room = f64::from(w) - 2.0 * f64::from(m.margin);
        let widths: Vec<f64> = labels
            .iter()
            .map(|l| size.entry_width(&painter, l))
            .collect();
        let (_, rows) = flow(&widths, room);
        let strip = (rows as f64 * size.row + 2.0 * size.pad).ceil() as u32;
        let (upper, lower) = area.split_vertically(area_height.saturating_sub(strip));
        drop(chart);
        let chart = build_chart(&upper, prepared, &spec, &m)?;
        let report = draw_chart(chart, &upper, prepared, &spec, &m, painter, entries.clone())?;
        let rect = draw_legend_below(&lower, &size, &entries, &widths, room, &m, painter)?;
        return Ok(PanelReport {
            legend: Some((rect, LegendSpot::Below)),
            ..report
        });
    }
    let mut report = draw_chart(chart, &area, prepared, &spec, &m, painter, entries.clone())?;
    if let Some((rect, kind, size)) = spot {
        draw_legend_inside(&area, &rect, &size, &entries, &m, painter)?;
        report.legend = Some((rect, kind));
    }
    Ok(report)
}

/// Draws mesh, tick labels, axis descriptions and series of a built chart
/// on `area` (the area the chart was built on).
fn draw_chart<DB: DrawingBackend>(
    mut chart: Chart<'_, DB>,
    area: &DrawingArea<DB, Shift>,
    prepared: &PreparedPanel<'_>,
    spec: &PanelSpec,
    m: &Metrics,
    painter: Painter,
    entries: Vec<(&str, Swatch)>,
) -> DrawResult<PanelReport, DB> {
    let panel = prepared.panel;
    let empty = |_: &f64| String::new();
    chart
        .configure_mesh()
        .x_labels(spec.x_ticks.values.len().max(1))
        .y_labels(spec.y_ticks.values.len().max(1))
        .x_label_formatter(&empty)
        .y_label_formatter(&empty)
        // Invisible: no (empty) text elements at all.
        .label_style(
            ("sans-serif", 1)
                .into_font()
                .color(&RGBAColor(0, 0, 0, 0.0)),
        )
        .set_all_tick_mark_size(m.tick_len)
        .bold_line_style(RGBColor(0, 0, 0).mix(0.12))
        .light_line_style(RGBColor(0, 0, 0).mix(0.04))
        .axis_style(RGBColor(60, 60, 60))
        .draw()?;

    // Tick labels and axis descriptions, in the area's pixels.
    let plot = plot_rect(&chart);
    let base = area.get_base_pixel();
    let rel = |(x, y): (f64, f64)| (x as i32 - base.0, y as i32 - base.1);
    let (area_w, area_h) = area.dim_in_pixel();
    let gap = f64::from(m.tick_len) * 2.0;
    for (&v, label) in spec.x_ticks.values.iter().zip(&spec.x_ticks.labels) {
        let (x, _) = px(&chart, (v, prepared.y.lo));
        let anchor = rel((x, plot.y1 + gap));
        if spec.x_rotated {
            // Upright, reading upwards, ending just below the axis.
            let room = (f64::from(spec.x_area) - gap).max(0.0);
            let text = fit_text(&painter, label, m.tick, room);
            let at = Placement {
                anchor,
                h: HAlign::Right,
                v: VAlign::Center,
                rotated: true,
            };
            painter.draw(area, &text, m.tick, TEXT, at)?;
        } else {
            let at = Placement::new(anchor, HAlign::Center, VAlign::Top);
            painter.draw(area, label, m.tick, TEXT, at)?;
        }
    }
    for (&v, label) in spec.y_ticks.values.iter().zip(&spec.y_ticks.labels) {
        let (_, y) = px(&chart, (prepared.x.lo, v));
        let at = Placement::new(rel((plot.x0 - gap, y)), HAlign::Right, VAlign::Center);
        painter.draw(area, label, m.tick, TEXT, at)?;
    }
    let centre_x = (plot.x0 + plot.x1) / 2.0;
    let centre_y = (plot.y0 + plot.y1) / 2.0;
    if !panel.x_label.is_empty() {
        let text = fit_text(&painter, &panel.x_label, m.desc, f64::from(area_w));
        let bottom = (plot.y1 + f64::from(spec.x_area)).min(f64::from(base.1) + f64::from(area_h));
        let at = Placement::new(rel((centre_x, bottom)), HAlign::Center, VAlign::Bottom);
        painter.draw(area, &text, m.desc, TEXT, at)?;
    }
    if !panel.y_label.is_empty() {
        let text = fit_text(&painter, &panel.y_label, m.desc, plot.height());
        let left = (plot.x0 - f64::from(spec.y_area)).max(f64::from(base.0)) + 2.0;
        let at = Placement {
            anchor: rel((left, centre_y)),
            h: HAlign::Center,
            v: VAlign::Top,
            rotated: true,
        };
        painter.draw(area, &text, m.desc, TEXT, at)?;
    }

    let plot_area = chart.plotting_area().strip_coord_spec();
    for geometry in &prepared.series {
        draw_series(&mut chart, &plot_area, geometry, m.stroke)?;
    }
    if let Some((text, _)) = note_box(&painter, panel, &plot, m) {
        let at = Placement::new(rel((centre_x, centre_y)), HAlign::Center, VAlign::Center);
        painter.draw(area, &text, m.desc, TEXT, at)?;
    }
    Ok(PanelReport {
        plot,
        occupied: occupied(&chart, prepared, &painter, m),
        legend: None,
        swatches: entries.into_iter().map(|e| e.1).collect(),
    })
}

/// Draws a pixel polyline with a stroke pattern on `area` (whose origin is
/// at backend pixel `base`).
fn draw_patterned<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    points: &[(f64, f64)],
    style: LineStyle,
    width: u32,
    color: RGBColor,
) -> DrawResult<(), DB> {
    let shape = ShapeStyle {
        color: color.to_rgba(),
        filled: false,
        stroke_width: width,
    };
    for piece in dash(points, &dash_pattern(style, width)) {
        let piece: Vec<(i32, i32)> = piece
            .iter()
            .map(|&(x, y)| (x.round() as i32, y.round() as i32))
            .collect();
        area.draw(&PathElement::new(piece, shape))?;
    }
    Ok(())
}

/// Draws one series.
fn draw_series<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    plot_area: &DrawingArea<DB, Shift>,
    geometry: &Geometry<'_>,
    stroke: u32,
) -> DrawResult<(), DB> {
    let color = rgb(geometry.color);
    let base = plot_area.get_base_pixel();
    let coord = chart.as_coord_spec().clone();
    let to_area = |p: (f64, f64)| {
        let (x, y) = coord.translate(&p);
        (f64::from(x - base.0), f64::from(y - base.1))
    };
    match &geometry.kind {
        GeometryKind::Line {
            style,
            bold,
            runs,
            singles,
        } => {
            let width = line_width(stroke, *bold);
            for run in runs {
                let points: Vec<(f64, f64)> = run.iter().map(|&p| to_area(p)).collect();
                draw_patterned(plot_area, &points, *style, width, color)?;
            }
            let dot = ShapeStyle {
                color: color.to_rgba(),
                filled: true,
                stroke_width: width,
            };
            let radius = dot_radius(width);
            chart.draw_series(singles.iter().map(|&p| Circle::new(p, radius, dot)))?;
        }
        GeometryKind::Band { opacity, polygons } => {
            let fill: RGBAColor = color.mix(*opacity);
            let fill_style = fill.filled();
            chart.draw_series(
                polygons
                    .iter()
                    .map(|polygon| Polygon::new(polygon.as_slice(), fill_style)),
            )?;
        }
        GeometryKind::Points { size, points } => {
            let marker = color.filled();
            let radius = *size;
            chart.draw_series(points.iter().map(|&p| Circle::new(p, radius, marker)))?;
        }
        GeometryKind::Bars { bars } => {
            let fill = color.mix(0.85).filled();
            let outline = ShapeStyle {
                color: darker(geometry.color).to_rgba(),
                filled: false,
                stroke_width: 1,
            };
            chart.draw_series(
                bars.iter()
                    .map(|b: &Bar| Rectangle::new([(b.left, b.top), (b.right, b.base)], fill)),
            )?;
            chart.draw_series(
                bars.iter()
                    .map(|b| Rectangle::new([(b.left, b.top), (b.right, b.base)], outline)),
            )?;
            let error = ShapeStyle {
                color: darker(geometry.color).to_rgba(),
                filled: false,
                stroke_width: stroke.max(1),
            };
            for bar in bars {
                let Some((lo, hi)) = bar.error else { continue };
                let centre = (bar.left + bar.right) / 2.0;
                let (top, bottom) = (to_area((centre, hi)), to_area((centre, lo)));
                let (l, r) = (to_area((bar.left, hi)).0, to_area((bar.right, hi)).0);
                let cap = ((r - l).abs() / 4.0).max(2.0);
                for line in [
                    vec![top, bottom],
                    vec![(top.0 - cap, top.1), (top.0 + cap, top.1)],
                    vec![(bottom.0 - cap, bottom.1), (bottom.0 + cap, bottom.1)],
                ] {
                    draw_patterned(
                        plot_area,
                        &line,
                        LineStyle::Solid,
                        error.stroke_width,
                        darker(geometry.color),
                    )?;
                }
            }
        }
    }
    Ok(())
}

/// Draws a swatch of `length` pixels centred vertically on `y`, from `x`.
fn draw_swatch<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    swatch: Swatch,
    (x, y): (f64, f64),
    length: f64,
    row: f64,
    stroke: u32,
) -> DrawResult<(), DB> {
    match swatch {
        Swatch::Line { color, style, bold } => {
            let line = [(x, y), (x + length, y)];
            draw_patterned(area, &line, style, line_width(stroke, bold), rgb(color))
        }
        Swatch::Band { color, opacity } => {
            let h = (row * 0.5).round();
            let r = Rectangle::new(
                [
                    (x as i32, (y - h / 2.0) as i32),
                    ((x + length) as i32, (y + h / 2.0) as i32),
                ],
                rgb(color).mix(opacity).filled(),
            );
            area.draw(&r)
        }
        Swatch::Points { color, size } => {
            let c = Circle::new(
                ((x + length / 2.0) as i32, y as i32),
                size.clamp(2, 6),
                rgb(color).filled(),
            );
            area.draw(&c)
        }
        Swatch::Bars { color } => {
            let (w, h) = ((length * 0.6).round(), (row * 0.7).round());
            let x0 = x + (length - w) / 2.0;
            let corners = [
                (x0 as i32, (y - h / 2.0) as i32),
                ((x0 + w) as i32, (y + h / 2.0) as i32),
            ];
            area.draw(&Rectangle::new(corners, rgb(color).mix(0.85).filled()))?;
            let outline = ShapeStyle {
                color: darker(color).to_rgba(),
                filled: false,
                stroke_width: 1,
            };
            area.draw(&Rectangle::new(corners, outline))
        }
    }
}

/// Draws a one-column legend at `rect` (backend pixels) inside the plot.
fn draw_legend_inside<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    rect: &Rect,
    size: &LegendBox,
    entries: &[(&str, Swatch)],
    m: &Metrics,
    painter: Painter,
) -> DrawResult<(), DB> {
    let base = area.get_base_pixel();
    let (x0, y0) = (rect.x0 - f64::from(base.0), rect.y0 - f64::from(base.1));
    let corners = [
        (x0 as i32, y0 as i32),
        ((x0 + rect.width()) as i32, (y0 + rect.height()) as i32),
    ];
    area.draw(&Rectangle::new(corners, WHITE.mix(0.9).filled()))?;
    area.draw(&Rectangle::new(corners, RGBColor(0, 0, 0).mix(0.35)))?;
    for (i, (label, swatch)) in entries.iter().enumerate() {
        let y = y0 + size.pad + size.row * (i as f64 + 0.5);
        let x = x0 + size.pad;
        draw_swatch(area, *swatch, (x, y), size.swatch, size.row, m.stroke)?;
        let anchor = ((x + size.swatch + size.gap) as i32, y.round() as i32);
        let at = Placement::new(anchor, HAlign::Left, VAlign::Center);
        painter.draw(area, label, size.font, TEXT, at)?;
    }
    Ok(())
}

/// Draws a legend whose entries flow in rows across `area` (a strip below
/// the chart); returns its rectangle in backend pixels.
fn draw_legend_below<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    size: &LegendBox,
    entries: &[(&str, Swatch)],
    widths: &[f64],
    room: f64,
    m: &Metrics,
    painter: Painter,
) -> DrawResult<Rect, DB> {
    let (at, rows) = flow(widths, room);
    let base = area.get_base_pixel();
    let (w, h) = area.dim_in_pixel();
    let used = widths.iter().fold(0.0f64, |acc, &w| acc.max(w)).max(
        at.iter()
            .zip(widths)
            .map(|((_, x), w)| x + w)
            .fold(0.0, f64::max),
    );
    let x_start = ((f64::from(w) - used) / 2.0).max(f64::from(m.margin));
    for ((label, swatch), &(row, x)) in entries.iter().zip(&at) {
        let y = size.pad + size.row * (row as f64 + 0.5);
        let x = x_start + x + size.pad;
        draw_swatch(area, *swatch, (x, y), size.swatch, size.row, m.stroke)?;
        let anchor = ((x + size.swatch + size.gap) as i32, y.round() as i32);
        painter.draw(
            area,
            label,
            size.font,
            TEXT,
            Placement::new(anchor, HAlign::Left, VAlign::Center),
        )?;
    }
    let height = (rows as f64 * size.row + 2.0 * size.pad).min(f64::from(h));
    Ok(Rect::new(
        f64::from(base.0) + x_start,
        f64::from(base.1),
        f64::from(base.0) + x_start + used,
        f64::from(base.1) + height,
    ))
}
