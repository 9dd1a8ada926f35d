//! Validation, page layout and geometry preparation, independent of the
//! drawing backend.
//!
//! Everything that can fail because of the figure description is checked
//! here, before any file is touched, and the drawable geometry (filtered,
//! thinned, split at gaps) is computed once for both output formats.

use super::{Color, Figure, LineStyle, MAX_SIDE, MIN_SIDE, Panel, Scale, Series, render};
use crate::error::{Axis, ReportError, Result};

/// Series longer than this are thinned (every k-th point) for drawing.
pub const MAX_DRAWN_POINTS: usize = 4_000;

/// Largest marker radius accepted for [`Series::Points`], in pixels.
pub const MAX_MARKER_SIZE: u32 = 64;

/// Smallest grid cell (per panel) that still leaves room for axes.
pub(crate) const MIN_CELL_WIDTH: u32 = 120;
/// See [`MIN_CELL_WIDTH`].
pub(crate) const MIN_CELL_HEIGHT: u32 = 90;

/// Log axes are clamped to the normal `f64` range (data below `1e-307` on a
/// log axis are not drawn).
const LOG10_MAX: f64 = 308.0;
const LOG10_MIN: f64 = -307.0;
/// Widest log axis, in decades. The ratio of the axis ends must stay finite
/// (plotters' log ticks divide them); data below the bottom is not drawn.
const MAX_DECADES: f64 = 300.0;

/// Share of the distance between bar positions that a group of bars takes.
const BAR_GROUP: f64 = 0.7;
/// Share of its slot that a bar fills.
const BAR_FILL: f64 = 0.9;

/// Where one page sits in the figure, and its size.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct PageLayout {
    /// Index of the page's first panel in `Figure::panels`.
    pub first: usize,
    /// Number of panels on the page.
    pub count: usize,
    pub columns: usize,
    pub rows: usize,
    pub width: u32,
    pub height: u32,
    /// The page's title (the figure's, with the page number when there
    /// are several pages).
    pub title: String,
    /// Height reserved for the title, in pixels.
    pub title_height: u32,
}

/// A validated page, ready to be drawn.
#[derive(Debug)]
pub(crate) struct Prepared<'a> {
    pub layout: PageLayout,
    /// Font size of the title.
    pub title_size: f64,
    pub panels: Vec<PreparedPanel<'a>>,
}

/// A resolved axis range.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct AxisRange {
    pub lo: f64,
    pub hi: f64,
    pub scale: Scale,
}

impl AxisRange {
    /// Position of `v` along the axis, 0 at `lo` and 1 at `hi`.
    pub(crate) fn fraction(&self, v: f64) -> f64 {
        match self.scale {
            Scale::Linear => (v - self.lo) / (self.hi - self.lo),
            Scale::Log => (v / self.lo).ln() / (self.hi / self.lo).ln(),
        }
    }
}

#[derive(Debug)]
pub(crate) struct PreparedPanel<'a> {
    pub panel: &'a Panel,
    pub x: AxisRange,
    pub y: AxisRange,
    pub series: Vec<Geometry<'a>>,
}

#[derive(Debug)]
pub(crate) struct Geometry<'a> {
    pub label: &'a str,
    pub color: Color,
    pub kind: GeometryKind,
}

/// One bar, in data coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Bar {
    pub left: f64,
    pub right: f64,
    /// Where the bar starts (0, or the bottom of a log axis).
    pub base: f64,
    pub top: f64,
    /// The error bar's ends, if any (clamped to a log axis).
    pub error: Option<(f64, f64)>,
}

#[derive(Debug)]
pub(crate) enum GeometryKind {
    /// Connected runs of at least two points, plus isolated single points
    /// (which a polyline cannot show).
    Line {
        style: LineStyle,
        bold: bool,
        runs: Vec<Vec<(f64, f64)>>,
        singles: Vec<(f64, f64)>,
    },
    /// Closed polygons (upper edge forward, lower edge backward).
    Band {
        opacity: f64,
        polygons: Vec<Vec<(f64, f64)>>,
    },
    Points {
        size: u32,
        points: Vec<(f64, f64)>,
    },
    Bars {
        bars: Vec<Bar>,
    },
}

fn usable(v: f64, scale: Scale) -> bool {
    v.is_finite() && (scale == Scale::Linear || v > 0.0)
}

/// Indices drawn for a series of `n` points: every k-th, plus the last.
fn drawn_indices(n: usize) -> impl Iterator<Item = usize> {
    let stride = n.div_ceil(MAX_DRAWN_POINTS).max(1);
    let last = (n > 0 && !(n - 1).is_multiple_of(stride)).then(|| n - 1);
    (0..n).step_by(stride).chain(last)
}

#[derive(Debug, Clone, Copy)]
struct Extent {
    min: f64,
    max: f64,
}

impl Extent {
    const EMPTY: Extent = Extent {
        min: f64::INFINITY,
        max: f64::NEG_INFINITY,
    };
    fn add(&mut self, v: f64) {
        self.min = self.min.min(v);
        self.max = self.max.max(v);
    }
    fn is_empty(&self) -> bool {
        self.min > self.max
    }
}

/// Data statistics of one panel, gathered before ranges are known.
#[derive(Debug)]
struct PanelStats {
    x: Extent,
    y: Extent,
    /// Points with all coordinates finite.
    finite: usize,
    /// Finite points whose x is positive.
    positive_x: usize,
    /// Finite points whose y (band: upper edge) is positive.
    positive_y: usize,
    /// Every finite x value that the x axis can show, whatever its y.
    x_any: Extent,
}

fn check_len(
    panel: usize,
    series: &str,
    field: &'static str,
    expected: usize,
    found: usize,
) -> Result<()> {
    if expected == found {
        Ok(())
    } else {
        Err(ReportError::LengthMismatch {
            panel,
            series: series.to_owned(),
            field,
            expected,
            found,
        })
    }
}

/// How the bars of a panel are laid out: the width of a group of bars at
/// one position, and the number of bars series (slots per group).
#[derive(Debug, Clone, Copy)]
struct BarLayout {
    group: f64,
    slots: usize,
}

impl BarLayout {
    fn of(panel: &Panel) -> Self {
        let mut positions: Vec<f64> = Vec::new();
        let mut slots = 0;
        for series in &panel.series {
            if let Series::Bars { x, .. } = series {
                slots += 1;
                positions.extend(x.iter().copied().filter(|v| v.is_finite()));
            }
        }
        positions.sort_by(f64::total_cmp);
        positions.dedup();
        let spacing = positions
            .windows(2)
            .map(|w| w[1] - w[0])
            .filter(|d| *d > 0.0 && d.is_finite())
            .fold(f64::INFINITY, f64::min);
        let spacing = if spacing.is_finite() {
            spacing.min(1.0e300)
        } else {
            1.0
        };
        Self {
            group: BAR_GROUP * spacing,
            slots: slots.max(1),
        }
    }

    /// Left and right edge of the bar of series `slot` at position `x`.
    fn edges(&self, x: f64, slot: usize) -> (f64, f64) {
        let width = self.group / self.slots as f64;
        let centre = x - self.group / 2.0 + width * (slot as f64 + 0.5);
        let half = width * BAR_FILL / 2.0;
        (centre - half, centre + half)
    }
}

/// The fixed x range of a category axis.
fn category_range(panel: &Panel) -> Option<AxisRange> {
    (!panel.x_categories.is_empty()).then(|| AxisRange {
        lo: -0.5,
        hi: panel.x_categories.len() as f64 - 0.5,
        scale: Scale::Linear,
    })
}

fn panel_stats(index: usize, panel: &Panel) -> Result<PanelStats> {
    let (xs, ys) = (panel.x_scale, panel.y_scale);
    let categories = category_range(panel);
    // On a category axis, data outside the categories is not shown.
    let in_x = |v: f64| usable(v, xs) && categories.is_none_or(|c| (c.lo..=c.hi).contains(&v));
    let bar_layout = BarLayout::of(panel);
    let mut bar_slot = 0;
    let mut stats = PanelStats {
        x: Extent::EMPTY,
        y: Extent::EMPTY,
        finite: 0,
        positive_x: 0,
        positive_y: 0,
        x_any: Extent::EMPTY,
    };
    for series in &panel.series {
        let x = match series {
            Series::Line { x, .. }
            | Series::Band { x, .. }
            | Series::Points { x, .. }
            | Series::Bars { x, .. } => x,
        };
        for &v in x {
            if in_x(v) {
                stats.x_any.add(v);
            }
        }
        if let Series::Points { label, size, .. } = series
            && *size > MAX_MARKER_SIZE
        {
            return Err(ReportError::InvalidStyle {
                panel: index,
                series: label.clone(),
                problem: "marker size must be at most 64 pixels",
            });
        }
        match series {
            Series::Line { label, x, y, .. } | Series::Points { label, x, y, .. } => {
                check_len(index, label, "y", x.len(), y.len())?;
                for (&xv, &yv) in x.iter().zip(y) {
                    if !(xv.is_finite() && yv.is_finite()) {
                        continue;
                    }
                    stats.finite += 1;
                    stats.positive_x += usize::from(xv > 0.0);
                    stats.positive_y += usize::from(yv > 0.0);
                    if in_x(xv) && usable(yv, ys) {
                        stats.x.add(xv);
                        stats.y.add(yv);
                    }
                }
            }
            Series::Band {
                label,
                x,
                lower,
                upper,
                opacity,
                ..
            } => {
                check_len(index, label, "lower", x.len(), lower.len())?;
                check_len(index, label, "upper", x.len(), upper.len())?;
                if !(0.0..=1.0).contains(opacity) {
                    return Err(ReportError::InvalidStyle {
                        panel: index,
                        series: label.clone(),
                        problem: "band opacity must lie in [0, 1]",
                    });
                }
                for ((&xv, &lo), &hi) in x.iter().zip(lower).zip(upper) {
                    if !(xv.is_finite() && lo.is_finite() && hi.is_finite()) {
                        continue;
                    }
                    stats.finite += 1;
                    stats.positive_x += usize::from(xv > 0.0);
                    stats.positive_y += usize::from(hi > 0.0 || lo > 0.0);
                    if in_x(xv) && (usable(hi, ys) || usable(lo, ys)) {
                        stats.x.add(xv);
                        for v in [lo, hi] {
                            if usable(v, ys) {
                                stats.y.add(v);
                            }
                        }
                    }
                }
            }
            Series::Bars {
                label,
                x,
                y,
                errors,
                ..
            } => {
                check_len(index, label, "y", x.len(), y.len())?;
                if !errors.is_empty() {
                    check_len(index, label, "errors", x.len(), errors.len())?;
                }
                for (i, (&xv, &yv)) in x.iter().zip(y).enumerate() {
                    if !(xv.is_finite() && yv.is_finite()) {
                        continue;
                    }
                    stats.finite += 1;
                    stats.positive_x += usize::from(xv > 0.0);
                    stats.positive_y += usize::from(yv > 0.0);
                    if !(in_x(xv) && usable(yv, ys)) {
                        continue;
                    }
                    let (left, right) = bar_layout.edges(xv, bar_slot);
                    for v in [left, right] {
                        if usable(v, xs) {
                            stats.x.add(v);
                        }
                    }
                    stats.y.add(yv);
                    if ys == Scale::Linear {
                        stats.y.add(0.0);
                    }
                    let e = errors.get(i).map_or(f64::NAN, |e| e.abs());
                    if e.is_finite() {
                        for v in [yv - e, yv + e] {
                            if usable(v, ys) {
                                stats.y.add(v);
                            }
                        }
                    }
                }
                bar_slot += 1;
            }
        }
    }
    Ok(stats)
}

fn axis_range(panel: usize, axis: Axis, extent: Extent, scale: Scale) -> Result<AxisRange> {
    let Extent { min, max } = extent;
    match scale {
        Scale::Linear => {
            let span = max - min;
            if !span.is_finite() {
                return Err(ReportError::AxisRangeOverflow {
                    panel,
                    axis,
                    min,
                    max,
                });
            }
            let magnitude = min.abs().max(max.abs());
            let pad = if span <= magnitude * 1e-9 {
                // Constant (or numerically constant) data.
                if magnitude > 0.0 {
                    magnitude * 0.1
                } else {
                    1.0
                }
            } else {
                span * 0.05
            };
            let (lo, hi) = (min - pad, max + pad);
            if !(lo.is_finite() && hi.is_finite() && (hi - lo).is_finite()) {
                return Err(ReportError::AxisRangeOverflow {
                    panel,
                    axis,
                    min,
                    max,
                });
            }
            Ok(AxisRange { lo, hi, scale })
        }
        Scale::Log => {
            let (lmin, lmax) = (min.log10(), max.log10());
            let span = lmax - lmin;
            let pad = if span <= 1e-9 { 0.5 } else { span * 0.05 };
            let hi = (lmax + pad).min(LOG10_MAX);
            let mut lo = (lmin - pad).max(LOG10_MIN).max(hi - MAX_DECADES);
            // Make sure a power of ten lies inside, or the axis gets no labels.
            if hi.floor() < lo {
                lo = lo.floor();
            }
            // Only when all data lie below 1e-307 (and will not be drawn).
            let hi = hi.max(lo + 1.0);
            Ok(AxisRange {
                lo: 10f64.powf(lo),
                hi: 10f64.powf(hi),
                scale,
            })
        }
    }
}

/// The axis of a panel with no data: `[0, 1]`, or `[1, 10]` on a log axis.
fn default_range(panel: usize, axis: Axis, scale: Scale) -> Result<AxisRange> {
    let (min, max) = match scale {
        Scale::Linear => (0.0, 1.0),
        Scale::Log => (1.0, 10.0),
    };
    axis_range(panel, axis, Extent { min, max }, scale)
}

/// Whether `v` can be placed on `axis`: finite, and within the axis on a
/// log axis (which excludes non-positive values, and values cut off by the
/// limits on log axes) or on a category axis.
fn on_axis(v: f64, axis: AxisRange, bounded: bool) -> bool {
    v.is_finite() && (axis.scale == Scale::Linear && !bounded || (axis.lo..=axis.hi).contains(&v))
}

fn geometry<'a>(
    series: &'a Series,
    x_axis: AxisRange,
    y_axis: AxisRange,
    categories: bool,
    bars: (BarLayout, usize),
) -> Geometry<'a> {
    let xs = |v: f64| on_axis(v, x_axis, categories);
    let ys = |v: f64| on_axis(v, y_axis, false);
    match series {
        Series::Line {
            label,
            x,
            y,
            color,
            style,
            bold,
        } => {
            let mut runs = Vec::new();
            let mut singles = Vec::new();
            let mut run: Vec<(f64, f64)> = Vec::new();
            let mut finish = |run: &mut Vec<(f64, f64)>| match run.len() {
                0 => {}
                1 => singles.push(run[0]),
                _ => runs.push(std::mem::take(run)),
            };
            for i in drawn_indices(x.len()) {
                let (xv, yv) = (x[i], y[i]);
                if xs(xv) && ys(yv) {
                    run.push((xv, yv));
                } else {
                    finish(&mut run);
                }
            }
            finish(&mut run);
            Geometry {
                label,
                color: *color,
                kind: GeometryKind::Line {
                    style: *style,
                    bold: *bold,
                    runs,
                    singles,
                },
            }
        }
        Series::Band {
            label,
            x,
            lower,
            upper,
            color,
            opacity,
        } => {
            let mut polygons = Vec::new();
            let mut run: Vec<(f64, f64, f64)> = Vec::new();
            let mut finish = |run: &mut Vec<(f64, f64, f64)>| {
                if run.len() >= 2 {
                    let mut polygon = Vec::with_capacity(2 * run.len());
                    polygon.extend(run.iter().map(|&(x, _, hi)| (x, hi)));
                    polygon.extend(run.iter().rev().map(|&(x, lo, _)| (x, lo)));
                    polygons.push(polygon);
                }
                run.clear();
            };
            for i in drawn_indices(x.len()) {
                let (xv, lo, hi) = (x[i], lower[i], upper[i]);
                // Check finiteness before ordering: `min`/`max` ignore NaN.
                let finite = lo.is_finite() && hi.is_finite();
                let (lo, hi) = (lo.min(hi), lo.max(hi));
                if finite && xs(xv) && ys(hi) {
                    // On a log axis a non-positive lower edge is clamped to
                    // the bottom of the axis.
                    let lo = if ys(lo) { lo } else { y_axis.lo };
                    run.push((xv, lo, hi));
                } else {
                    finish(&mut run);
                }
            }
            finish(&mut run);
            Geometry {
                label,
                color: *color,
                kind: GeometryKind::Band {
                    opacity: *opacity,
                    polygons,
                },
            }
        }
        Series::Points {
            label,
            x,
            y,
            color,
            size,
        } => {
            let points = drawn_indices(x.len())
                .map(|i| (x[i], y[i]))
                .filter(|&(xv, yv)| xs(xv) && ys(yv))
                .collect();
            Geometry {
                label,
                color: *color,
                kind: GeometryKind::Points {
                    size: *size,
                    points,
                },
            }
        }
        Series::Bars {
            label,
            x,
            y,
            errors,
            color,
        } => {
            let (layout, slot) = bars;
            let base = match y_axis.scale {
                Scale::Linear => 0.0,
                Scale::Log => y_axis.lo,
            };
            let clamp = |v: f64| v.clamp(y_axis.lo, y_axis.hi);
            let bars = drawn_indices(x.len())
                .filter(|&i| xs(x[i]) && ys(y[i]))
                .filter_map(|i| {
                    let (left, right) = layout.edges(x[i], slot);
                    if !(xs(left) && xs(right)) {
                        return None;
                    }
                    let e = errors.get(i).map_or(f64::NAN, |e| e.abs());
                    let error = e.is_finite().then(|| {
                        let lo = y[i] - e;
                        let lo = if ys(lo) { lo } else { y_axis.lo };
                        (clamp(lo), clamp(y[i] + e))
                    });
                    Some(Bar {
                        left,
                        right,
                        base,
                        top: y[i],
                        error,
                    })
                })
                .collect();
            Geometry {
                label,
                color: *color,
                kind: GeometryKind::Bars { bars },
            }
        }
    }
}

/// The font size of a figure title (from the size of a full page).
pub(crate) fn title_size(figure: &Figure) -> f64 {
    render::title_font_size(figure.width, figure.height)
}

/// Lays out every page of `figure` and checks that each can be drawn; looks
/// at no data.
pub(crate) fn page_layouts(figure: &Figure) -> Result<Vec<PageLayout>> {
    let (width, height) = (figure.width, figure.height);
    let invalid_size = |width, height| ReportError::InvalidSize {
        width,
        height,
        min: MIN_SIDE,
        max: MAX_SIDE,
    };
    if !(MIN_SIDE..=MAX_SIDE).contains(&width) || !(MIN_SIDE..=MAX_SIDE).contains(&height) {
        return Err(invalid_size(width, height));
    }
    if figure.panels.is_empty() {
        return Err(ReportError::NoPanels {
            title: figure.title.clone(),
        });
    }
    if figure.columns == 0 {
        return Err(ReportError::ZeroColumns {
            title: figure.title.clone(),
        });
    }
    for (index, panel) in figure.panels.iter().enumerate() {
        if !panel.x_categories.is_empty() && panel.x_scale != Scale::Linear {
            return Err(ReportError::InvalidStyle {
                panel: index,
                series: String::new(),
                problem: "a category x axis must be linear",
            });
        }
    }
    let n = figure.panels.len();
    // As `Figure::page_count`: full pages of `per_page` panels, then the rest.
    let per_page = match figure.panels_per_page {
        Some(p) if n > p.get() => p.get(),
        _ => n,
    };
    let pages = n.div_ceil(per_page);
    let columns = figure.columns.min(per_page);
    let full_rows = per_page.div_ceil(columns);
    let title_height = if figure.title.is_empty() {
        0
    } else {
        render::title_height(title_size(figure))
    };
    let cell_height = u64::from(height).saturating_sub(u64::from(title_height)) / full_rows as u64;
    let cell_width = u64::from(width) / columns as u64;

    let mut layouts = Vec::with_capacity(pages);
    for page in 0..pages {
        let first = page * per_page;
        let count = per_page.min(n - first);
        let rows = count.div_ceil(columns);
        let page_height = if rows == full_rows {
            u64::from(height)
        } else {
            u64::from(title_height) + cell_height * rows as u64
        };
        let page_height = u32::try_from(page_height).unwrap_or(u32::MAX);
        if !(MIN_SIDE..=MAX_SIDE).contains(&page_height) {
            return Err(invalid_size(width, page_height));
        }
        if cell_width < u64::from(MIN_CELL_WIDTH) || cell_height < u64::from(MIN_CELL_HEIGHT) {
            return Err(ReportError::PanelTooSmall {
                cell_width: cell_width as u32,
                cell_height: cell_height.min(u64::from(u32::MAX)) as u32,
                min_width: MIN_CELL_WIDTH,
                min_height: MIN_CELL_HEIGHT,
            });
        }
        let title = if pages > 1 && !figure.title.is_empty() {
            format!("{} (page {}/{})", figure.title, page + 1, pages)
        } else {
            figure.title.clone()
        };
        layouts.push(PageLayout {
            first,
            count,
            columns,
            rows,
            width,
            height: page_height,
            title,
            title_height,
        });
    }
    Ok(layouts)
}

/// Checks the data of one panel (`index` in the figure) and returns its
/// axis ranges.
pub(crate) fn check_panel(index: usize, panel: &Panel) -> Result<(AxisRange, AxisRange)> {
    let stats = panel_stats(index, panel)?;
    let categories = category_range(panel);
    if !panel.note.is_empty() && (stats.finite == 0 || categories.is_some() && stats.y.is_empty()) {
        // Nothing to plot, and the note says why: axes of their own.
        let x = match categories {
            Some(range) => range,
            None if !stats.x_any.is_empty() => {
                axis_range(index, Axis::X, stats.x_any, panel.x_scale)?
            }
            None => default_range(index, Axis::X, panel.x_scale)?,
        };
        return Ok((x, default_range(index, Axis::Y, panel.y_scale)?));
    }
    let non_positive = |axis| ReportError::NonPositiveOnLogAxis {
        panel: index,
        title: panel.title.clone(),
        axis,
    };
    if stats.finite == 0 {
        return Err(ReportError::EmptySeries {
            panel: index,
            title: panel.title.clone(),
        });
    }
    if panel.x_scale == Scale::Log && stats.positive_x == 0 {
        return Err(non_positive(Axis::X));
    }
    if panel.y_scale == Scale::Log && stats.positive_y == 0 {
        return Err(non_positive(Axis::Y));
    }
    if stats.x.is_empty() || stats.y.is_empty() {
        if !panel.x_categories.is_empty() && panel.y_scale == Scale::Linear {
            // Finite data, but none at the categories: nothing to show.
            return Err(ReportError::EmptySeries {
                panel: index,
                title: panel.title.clone(),
            });
        }
        // Positive x and positive y exist, but never in the same point.
        let axis = if panel.y_scale == Scale::Log {
            Axis::Y
        } else {
            Axis::X
        };
        return Err(non_positive(axis));
    }
    // The x axis spans every x the axis can show, also where y is not
    // finite: undefined values at the ends stay visible as gaps.
    let x_extent = Extent {
        min: stats.x.min.min(stats.x_any.min),
        max: stats.x.max.max(stats.x_any.max),
    };
    let x = match category_range(panel) {
        Some(range) => range,
        None => axis_range(index, Axis::X, x_extent, panel.x_scale)?,
    };
    let y = axis_range(index, Axis::Y, stats.y, panel.y_scale)?;
    Ok((x, y))
}

/// Computes the drawable geometry of one page (already validated).
pub(crate) fn prepare_page(figure: &Figure, layout: PageLayout) -> Result<Prepared<'_>> {
    let mut panels = Vec::with_capacity(layout.count);
    for index in layout.first..layout.first + layout.count {
        let panel = &figure.panels[index];
        let (x, y) = check_panel(index, panel)?;
        let categories = !panel.x_categories.is_empty();
        let bar_layout = BarLayout::of(panel);
        let mut slot = 0;
        let series = panel
            .series
            .iter()
            .map(|s| {
                let g = geometry(s, x, y, categories, (bar_layout, slot));
                slot += usize::from(matches!(s, Series::Bars { .. }));
                g
            })
            .collect();
        panels.push(PreparedPanel {
            panel,
            x,
            y,
            series,
        });
    }
    Ok(Prepared {
        layout,
        title_size: title_size(figure),
        panels,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drawn_indices_thin_and_keep_last() {
        assert_eq!(drawn_indices(0).count(), 0);
        assert_eq!(drawn_indices(5).collect::<Vec<_>>(), vec![0, 1, 2, 3, 4]);
        let idx: Vec<usize> = drawn_indices(10_001).collect();
        assert!(idx.len() <= MAX_DRAWN_POINTS + 1, "{}", idx.len());
        assert_eq!(idx.first(), Some(&0));
        assert_eq!(idx.last(), Some(&10_000));
        assert!(idx.windows(2).all(|w| w[0] < w[1]));
    }

    #[test]
    fn linear_range_has_margin_and_handles_constants() {
        let r = axis_range(
            0,
            Axis::Y,
            Extent {
                min: 0.0,
                max: 10.0,
            },
            Scale::Linear,
        )
        .expect("r");
        assert!(r.lo < 0.0 && r.hi > 10.0 && r.hi < 11.0);
        let r = axis_range(0, Axis::Y, Extent { min: 5.0, max: 5.0 }, Scale::Linear).expect("r");
        assert!(r.lo < 5.0 && r.hi > 5.0);
        let r = axis_range(0, Axis::Y, Extent { min: 0.0, max: 0.0 }, Scale::Linear).expect("r");
        assert_eq!((r.lo, r.hi), (-1.0, 1.0));
        let err = axis_range(
            0,
            Axis::X,
            Extent {
                min: -f64::MAX,
                max: f64::MAX,
            },
            Scale::Linear,
        )
        .expect_err("overflow");
        assert!(matches!(
            err,
            ReportError::AxisRangeOverflow { axis: Axis::X, .. }
        ));
    }

    #[test]
    fn log_range_contains_a_power_of_ten() {
        for (min, max) in [
            (2.0, 5.0),
            (3.0, 3.0),
            (1e-9, 1e3),
            (0.02, 0.05),
            (1e300, 1e308),
        ] {
            let r = axis_range(0, Axis::Y, Extent { min, max }, Scale::Log).expect("r");
            assert!(r.lo > 0.0 && r.hi.is_finite() && r.lo <= min && r.hi >= max.min(1e308));
            let has_decade = (r.lo.log10().ceil() as i32..=r.hi.log10().floor() as i32)
                .next()
                .is_some();
            assert!(has_decade, "{min}..{max} -> {r:?}");
        }
    }
}
