//! Drawing a [`Prepared`] figure with plotters, to SVG (in memory) or PNG.

use std::path::Path;
use std::sync::OnceLock;

use plotters::backend::{BitMapBackend, DrawingBackend, SVGBackend};
use plotters::chart::{ChartBuilder, ChartContext, SeriesLabelPosition};
use plotters::coord::Shift;
use plotters::coord::cartesian::Cartesian2d;
use plotters::coord::combinators::{BindKeyPoints, IntoLogRange, LogCoord, WithKeyPoints};
use plotters::coord::ranged1d::{Ranged, ValueFormatter};
use plotters::drawing::{DrawingArea, DrawingAreaErrorKind, IntoDrawingArea};
use plotters::element::{Circle, DashedPathElement, PathElement, Polygon, Rectangle};
use plotters::style::{
    Color as _, FontFamily, FontStyle, IntoFont, RGBAColor, RGBColor, ShapeStyle, TextStyle,
};

use super::prepare::{AxisRange, Corner, Geometry, GeometryKind, Prepared, PreparedPanel};
use super::ticks::{TickFormat, log_ticks, tick_values};
use super::{Color, Figure, Scale};
use crate::error::{ImageFormat, ReportError, Result};

/// The font used for all text (registered under the `sans-serif` family).
static FONT_BYTES: &[u8] = include_bytes!("../../../../assets/DejaVuSans.ttf");

/// Registers the embedded font with plotters (once per process).
///
/// Both backends need it: text extents for layout are computed with the
/// registered font even when the SVG backend emits `<text>` elements.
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

fn font(size: f64) -> TextStyle<'static> {
    (FontFamily::SansSerif, size).into_font().color(&TEXT)
}

/// Figure title font size for the whole figure.
fn title_font_size(figure: &Figure) -> f64 {
    (f64::from(figure.width.min(figure.height)) * 0.035).clamp(14.0, 32.0)
}

/// Vertical space taken by the figure title (an upper bound), in pixels.
pub(crate) fn title_height(figure: &Figure) -> u64 {
    if figure.title.is_empty() {
        0
    } else {
        (title_font_size(figure) * 1.25) as u64 + 10
    }
}

/// Sizes derived from a panel's grid cell.
struct Metrics {
    caption: f64,
    desc: f64,
    tick: f64,
    stroke: u32,
    margin: u32,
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
        }
    }
}

/// The SVG document of a prepared figure.
pub(crate) fn render_svg(prepared: &Prepared<'_>, path: &Path) -> Result<String> {
    ensure_font()?;
    let figure = prepared.figure;
    let mut svg = String::with_capacity(256 * 1024);
    {
        let root =
            SVGBackend::with_string(&mut svg, (figure.width, figure.height)).into_drawing_area();
        draw_figure(prepared, &root).map_err(|e| render_error(ImageFormat::Svg, path, e))?;
    }
    Ok(svg)
}

/// Renders a prepared figure as PNG into the file `target` (whose name
/// must end in `.png`); `path` is only used in error messages.
pub(crate) fn render_png(prepared: &Prepared<'_>, target: &Path, path: &Path) -> Result<()> {
    ensure_font()?;
    let figure = prepared.figure;
    let root = BitMapBackend::new(target, (figure.width, figure.height)).into_drawing_area();
    draw_figure(prepared, &root).map_err(|e| render_error(ImageFormat::Png, path, e))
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

fn draw_figure<DB: DrawingBackend>(
    prepared: &Prepared<'_>,
    root: &DrawingArea<DB, Shift>,
) -> DrawResult<(), DB> {
    let figure = prepared.figure;
    root.fill(&WHITE)?;
    let body = if figure.title.is_empty() {
        root.clone()
    } else {
        root.titled(&figure.title, font(title_font_size(figure)))?
    };
    let cells = body.split_evenly((prepared.rows, prepared.columns));
    for (panel, cell) in prepared.panels.iter().zip(&cells) {
        draw_panel(cell, panel)?;
    }
    root.present()
}

/// Label layout of one axis.
struct AxisLabels {
    format: TickFormat,
    /// The tick-count hint that produced these labels.
    max_ticks: usize,
    widest: u32,
    tallest: u32,
}

/// Chooses the tick count (at most `max_ticks`) and label format for one
/// axis; when `room` is given (x axis), fewer ticks are used until the labels
/// fit side by side in `room` pixels.
fn axis_labels<DB: DrawingBackend>(
    cell: &DrawingArea<DB, Shift>,
    range: AxisRange,
    mut max_ticks: usize,
    style: &TextStyle<'_>,
    room: Option<u32>,
) -> DrawResult<AxisLabels, DB> {
    loop {
        let ticks = tick_values(range, max_ticks);
        let format = TickFormat::for_axis(range, &ticks);
        let (mut widest, mut tallest) = (0u32, 0u32);
        for &v in &ticks {
            let (w, h) = cell.estimate_text_size(&format.format(v), style)?;
            widest = widest.max(w);
            tallest = tallest.max(h);
        }
        let fits = match room {
            Some(room) => (ticks.len() as u64) * u64::from(widest + 12) <= u64::from(room),
            None => true,
        };
        if fits || max_ticks <= 2 {
            return Ok(AxisLabels {
                format,
                max_ticks,
                widest,
                tallest,
            });
        }
        max_ticks -= 1;
    }
}

fn draw_panel<DB: DrawingBackend>(
    cell: &DrawingArea<DB, Shift>,
    prepared: &PreparedPanel<'_>,
) -> DrawResult<(), DB> {
    let panel = prepared.panel;
    let (width, height) = cell.dim_in_pixel();
    let m = Metrics::for_cell(width, height);
    let tick_style = font(m.tick);
    let desc_style = font(m.desc);

    let max_y_ticks = ((f64::from(height) / (m.tick * 3.0)) as usize).clamp(2, 10);
    let y_labels = axis_labels(cell, prepared.y, max_y_ticks, &tick_style, None)?;
    let desc_room = |text: &str| if text.is_empty() { 0.0 } else { m.desc * 1.4 };
    let y_area = (f64::from(y_labels.widest) + desc_room(&panel.y_label) + 14.0)
        .min(f64::from(width) * 0.4) as u32;
    let plot_width = width.saturating_sub(y_area + 3 * m.margin + (m.tick * 1.5) as u32);
    let max_x_ticks = ((f64::from(plot_width) / (m.tick * 5.0)) as usize).clamp(2, 10);
    let x_labels = axis_labels(cell, prepared.x, max_x_ticks, &tick_style, Some(plot_width))?;
    let x_area = (f64::from(x_labels.tallest) + desc_room(&panel.x_label) + 16.0)
        .min(f64::from(height) * 0.4) as u32;
    let (x_format, x_ticks) = (x_labels.format, x_labels.max_ticks);
    let (y_format, y_ticks) = (y_labels.format, y_labels.max_ticks);

    let mut builder = ChartBuilder::on(cell);
    builder
        .margin(m.margin)
        .margin_right(m.margin + (m.tick * 1.5) as u32)
        .x_label_area_size(x_area)
        .y_label_area_size(y_area);
    if !panel.title.is_empty() {
        builder.caption(&panel.title, font(m.caption));
    }
    let style = PanelStyle {
        m: &m,
        tick_style: &tick_style,
        desc_style: &desc_style,
        x_format,
        y_format,
        x_ticks,
        y_ticks,
    };
    let (x, y) = (prepared.x, prepared.y);
    match (x.scale, y.scale) {
        (Scale::Linear, Scale::Linear) => {
            let chart = builder.build_cartesian_2d(x.lo..x.hi, y.lo..y.hi)?;
            draw_chart(chart, prepared, &style)
        }
        (Scale::Log, Scale::Linear) => {
            let chart = builder.build_cartesian_2d(log_axis(x, x_ticks), y.lo..y.hi)?;
            draw_chart(chart, prepared, &style)
        }
        (Scale::Linear, Scale::Log) => {
            let chart = builder.build_cartesian_2d(x.lo..x.hi, log_axis(y, y_ticks))?;
            draw_chart(chart, prepared, &style)
        }
        (Scale::Log, Scale::Log) => {
            let chart = builder.build_cartesian_2d(log_axis(x, x_ticks), log_axis(y, y_ticks))?;
            draw_chart(chart, prepared, &style)
        }
    }
}

/// A log axis with our own tick positions (see [`log_ticks`]).
fn log_axis(range: AxisRange, max_ticks: usize) -> WithKeyPoints<LogCoord<f64>> {
    let ticks = log_ticks(range.lo, range.hi, max_ticks);
    (range.lo..range.hi)
        .log_scale()
        .with_key_points(ticks.bold)
        .with_light_points(ticks.light)
}

struct PanelStyle<'s> {
    m: &'s Metrics,
    tick_style: &'s TextStyle<'static>,
    desc_style: &'s TextStyle<'static>,
    x_format: TickFormat,
    y_format: TickFormat,
    x_ticks: usize,
    y_ticks: usize,
}

fn draw_chart<'a, DB, X, Y>(
    mut chart: ChartContext<'a, DB, Cartesian2d<X, Y>>,
    prepared: &PreparedPanel<'_>,
    style: &PanelStyle<'_>,
) -> DrawResult<(), DB>
where
    DB: DrawingBackend + 'a,
    X: Ranged<ValueType = f64> + ValueFormatter<f64>,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    let panel = prepared.panel;
    let x_fmt = |v: &f64| style.x_format.format(*v);
    let y_fmt = |v: &f64| style.y_format.format(*v);
    chart
        .configure_mesh()
        .x_desc(panel.x_label.as_str())
        .y_desc(panel.y_label.as_str())
        .x_labels(style.x_ticks)
        .y_labels(style.y_ticks)
        .x_label_formatter(&x_fmt)
        .y_label_formatter(&y_fmt)
        .label_style(style.tick_style.clone())
        .axis_desc_style(style.desc_style.clone())
        .bold_line_style(RGBColor(0, 0, 0).mix(0.12))
        .light_line_style(RGBColor(0, 0, 0).mix(0.04))
        .axis_style(RGBColor(60, 60, 60))
        .draw()?;

    let stroke = style.m.stroke;
    let mut any_label = false;
    for geometry in &prepared.series {
        any_label |= draw_series(&mut chart, geometry, stroke)?;
    }

    if panel.legend && any_label {
        let position = match prepared.legend_corner {
            Corner::UpperRight => SeriesLabelPosition::UpperRight,
            Corner::UpperLeft => SeriesLabelPosition::UpperLeft,
            Corner::LowerRight => SeriesLabelPosition::LowerRight,
            Corner::LowerLeft => SeriesLabelPosition::LowerLeft,
        };
        chart
            .configure_series_labels()
            .position(position)
            .margin(8)
            .legend_area_size((style.m.tick * 1.8) as u32)
            .label_font(style.tick_style.clone())
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(0, 0, 0).mix(0.35))
            .draw()?;
    }
    Ok(())
}

/// Draws one series; returns whether it got a legend entry.
fn draw_series<'a, DB, X, Y>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<X, Y>>,
    geometry: &Geometry<'_>,
    stroke: u32,
) -> DrawResult<bool, DB>
where
    DB: DrawingBackend + 'a,
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
{
    let color = rgb(geometry.color);
    let line_style = ShapeStyle {
        color: color.to_rgba(),
        filled: false,
        stroke_width: stroke,
    };
    let label = geometry.label;
    let has_label = !label.is_empty();
    let swatch = 20;
    match &geometry.kind {
        GeometryKind::Line {
            dashed,
            runs,
            singles,
        } => {
            let dot = line_style.filled();
            let dot_radius = stroke + 1;
            if *dashed {
                let (dash, gap) = (6 * stroke + 2, 4 * stroke + 1);
                let anno = chart.draw_series(runs.iter().map(|run| {
                    DashedPathElement::new(run.iter().copied(), dash, gap, line_style)
                }))?;
                if has_label {
                    anno.label(label).legend(move |(x, y)| {
                        DashedPathElement::new(
                            vec![(x, y), (x + swatch, y)],
                            swatch / 3,
                            swatch / 6,
                            line_style,
                        )
                    });
                }
            } else {
                let anno = chart.draw_series(
                    runs.iter()
                        .map(|run| PathElement::new(run.as_slice(), line_style)),
                )?;
                if has_label {
                    anno.label(label).legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + swatch, y)], line_style)
                    });
                }
            }
            chart.draw_series(singles.iter().map(|&p| Circle::new(p, dot_radius, dot)))?;
        }
        GeometryKind::Band { opacity, polygons } => {
            let fill: RGBAColor = color.mix(*opacity);
            let fill_style = fill.filled();
            let anno = chart.draw_series(
                polygons
                    .iter()
                    .map(|polygon| Polygon::new(polygon.as_slice(), fill_style)),
            )?;
            if has_label {
                anno.label(label).legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + swatch, y + 5)], fill_style)
                });
            }
        }
        GeometryKind::Points { size, points } => {
            let marker = line_style.filled();
            let radius = *size;
            let anno = chart.draw_series(points.iter().map(|&p| Circle::new(p, radius, marker)))?;
            if has_label {
                anno.label(label).legend(move |(x, y)| {
                    Circle::new((x + swatch / 2, y), radius.clamp(2, 6), marker)
                });
            }
        }
    }
    Ok(has_label)
}
