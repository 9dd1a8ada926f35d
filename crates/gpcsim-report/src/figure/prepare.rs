//! Validation and geometry preparation, independent of the drawing backend.
//!
//! Everything that can fail because of the figure description is checked
//! here, before any file is touched, and the drawable geometry (filtered,
//! thinned, split at gaps) is computed once for both output formats.

use super::{Color, Figure, MAX_SIDE, MIN_SIDE, Panel, Scale, Series, render};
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

/// A validated figure, ready to be drawn.
#[derive(Debug)]
pub(crate) struct Prepared<'a> {
    pub figure: &'a Figure,
    pub rows: usize,
    pub columns: usize,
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
    fn fraction(&self, v: f64) -> f64 {
        match self.scale {
            Scale::Linear => (v - self.lo) / (self.hi - self.lo),
            Scale::Log => (v / self.lo).ln() / (self.hi / self.lo).ln(),
        }
    }
}

/// Where the legend goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Corner {
    UpperRight,
    UpperLeft,
    LowerRight,
    LowerLeft,
}

#[derive(Debug)]
pub(crate) struct PreparedPanel<'a> {
    pub panel: &'a Panel,
    pub x: AxisRange,
    pub y: AxisRange,
    pub series: Vec<Geometry<'a>>,
    pub legend_corner: Corner,
}

#[derive(Debug)]
pub(crate) struct Geometry<'a> {
    pub label: &'a str,
    pub color: Color,
    pub kind: GeometryKind,
}

#[derive(Debug)]
pub(crate) enum GeometryKind {
    /// Connected runs of at least two points, plus isolated single points
    /// (which a polyline cannot show).
    Line {
        dashed: bool,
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

fn panel_stats(index: usize, panel: &Panel) -> Result<PanelStats> {
    let (xs, ys) = (panel.x_scale, panel.y_scale);
    let mut stats = PanelStats {
        x: Extent::EMPTY,
        y: Extent::EMPTY,
        finite: 0,
        positive_x: 0,
        positive_y: 0,
    };
    for series in &panel.series {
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
                    if usable(xv, xs) && usable(yv, ys) {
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
                    if usable(xv, xs) && (usable(hi, ys) || usable(lo, ys)) {
                        stats.x.add(xv);
                        for v in [lo, hi] {
                            if usable(v, ys) {
                                stats.y.add(v);
                            }
                        }
                    }
                }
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

/// Whether `v` can be placed on `axis`: finite, and on a log axis within the
/// axis (which excludes non-positive values, and values cut off by the
/// limits on log axes).
fn on_axis(v: f64, axis: AxisRange) -> bool {
    v.is_finite() && (axis.scale == Scale::Linear || (axis.lo..=axis.hi).contains(&v))
}

fn geometry<'a>(series: &'a Series, x_axis: AxisRange, y_axis: AxisRange) -> Geometry<'a> {
    let usable = |v: f64, axis: AxisRange| on_axis(v, axis);
    let (xs, ys) = (x_axis, y_axis);
    match series {
        Series::Line {
            label,
            x,
            y,
            color,
            dashed,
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
                if usable(xv, xs) && usable(yv, ys) {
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
                    dashed: *dashed,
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
                if finite && usable(xv, xs) && usable(hi, ys) {
                    // On a log axis a non-positive lower edge is clamped to
                    // the bottom of the axis.
                    let lo = if usable(lo, ys) { lo } else { y_axis.lo };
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
                .filter(|&(xv, yv)| usable(xv, xs) && usable(yv, ys))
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
    }
}

/// Picks the corner whose box (40 % wide, 30 % high) holds the fewest points.
fn legend_corner(series: &[Geometry<'_>], x: AxisRange, y: AxisRange) -> Corner {
    const CORNERS: [Corner; 4] = [
        Corner::UpperRight,
        Corner::UpperLeft,
        Corner::LowerRight,
        Corner::LowerLeft,
    ];
    let mut counts = [0usize; 4];
    let mut count = |&(px, py): &(f64, f64)| {
        let (fx, fy) = (x.fraction(px), y.fraction(py));
        let right = fx > 0.6;
        let left = fx < 0.4;
        let top = fy > 0.7;
        let bottom = fy < 0.3;
        counts[0] += usize::from(right && top);
        counts[1] += usize::from(left && top);
        counts[2] += usize::from(right && bottom);
        counts[3] += usize::from(left && bottom);
    };
    for g in series {
        match &g.kind {
            GeometryKind::Line { runs, singles, .. } => {
                runs.iter().flatten().chain(singles).for_each(&mut count);
            }
            GeometryKind::Band { polygons, .. } => polygons.iter().flatten().for_each(&mut count),
            GeometryKind::Points { points, .. } => points.iter().for_each(&mut count),
        }
    }
    let best = (0..4).min_by_key(|&i| counts[i]).unwrap_or(0);
    CORNERS[best]
}

/// Validates `figure` and computes all drawable geometry.
pub(crate) fn prepare(figure: &Figure) -> Result<Prepared<'_>> {
    let (width, height) = (figure.width, figure.height);
    if !(MIN_SIDE..=MAX_SIDE).contains(&width) || !(MIN_SIDE..=MAX_SIDE).contains(&height) {
        return Err(ReportError::InvalidSize {
            width,
            height,
            min: MIN_SIDE,
            max: MAX_SIDE,
        });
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
    let columns = figure.columns.min(figure.panels.len());
    let rows = figure.panels.len().div_ceil(columns);
    // Both are ≤ MAX_SIDE (the panel count can be huge, so compare in u64).
    let cell_width = u64::from(width) / columns as u64;
    let cell_height = u64::from(height).saturating_sub(render::title_height(figure)) / rows as u64;
    if cell_width < u64::from(MIN_CELL_WIDTH) || cell_height < u64::from(MIN_CELL_HEIGHT) {
        return Err(ReportError::PanelTooSmall {
            cell_width: cell_width as u32,
            cell_height: cell_height as u32,
            min_width: MIN_CELL_WIDTH,
            min_height: MIN_CELL_HEIGHT,
        });
    }

    let mut panels = Vec::with_capacity(figure.panels.len());
    for (index, panel) in figure.panels.iter().enumerate() {
        let stats = panel_stats(index, panel)?;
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
            // Positive x and positive y exist, but never in the same point.
            let axis = if panel.y_scale == Scale::Log {
                Axis::Y
            } else {
                Axis::X
            };
            return Err(non_positive(axis));
        }
        let x = axis_range(index, Axis::X, stats.x, panel.x_scale)?;
        let y = axis_range(index, Axis::Y, stats.y, panel.y_scale)?;
        let series: Vec<Geometry<'_>> = panel.series.iter().map(|s| geometry(s, x, y)).collect();
        let legend_corner = legend_corner(&series, x, y);
        panels.push(PreparedPanel {
            panel,
            x,
            y,
            series,
            legend_corner,
        });
    }
    Ok(Prepared {
        figure,
        rows,
        columns,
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
