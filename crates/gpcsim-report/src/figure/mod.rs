//! Declarative figures rendered to SVG and PNG.
//!
//! A [`Figure`] is a grid of [`Panel`]s; each panel has its own axes (linear
//! or logarithmic, see [`Scale`], or named categories, see
//! [`Panel::x_categories`]) and a list of [`Series`]: lines (solid, dashed,
//! dash-dotted or dotted, see [`LineStyle`]), filled bands (e.g. mean ± 2σ),
//! point markers and bars with error bars. [`Figure::save`] validates the
//! description, then writes `stem.svg` and `stem.png`, each atomically (see
//! [`crate::atomic`]).
//!
//! # Pages
//!
//! A figure with more panels than [`Figure::panels_per_page`] is written as
//! several pages, each at most `panels_per_page` panels, filled in order:
//! `stem-1.svg`, `stem-1.png`, `stem-2.svg`, … (numbers from 1, zero-padded
//! to the width of the page count, so that they sort: `stem-01` … `stem-12`).
//! A figure that fits on one page is written as `stem.svg` and `stem.png`,
//! as without pagination. [`Figure::page_stems`] tells the names beforehand.
//! `width` and `height` are the size of a full page; a last page with fewer
//! rows is as much shorter, so every panel has the same size. Page titles
//! carry `(page i/n)`. Errors name panels by their index in
//! [`Figure::panels`], whatever page they are on.
//!
//! # Validation
//!
//! [`Figure::validate_layout`] checks, without looking at any data, that
//! every page can be laid out (sizes, columns, cells large enough): it is
//! what a caller checks before an expensive computation, with the panels'
//! count and titles known but no data yet. [`Figure::validate`] checks the
//! data too (lengths, styles, something finite to draw, log-axis rules),
//! without drawing; everything [`Figure::save`] can reject about the
//! description is reported by `validate` before any file is written.
//!
//! # Data handling
//!
//! * `x` and the value vectors of a series must have equal lengths
//!   ([`ReportError::LengthMismatch`] otherwise).
//! * Non-finite values (NaN, ±∞) are skipped; a line is broken at a skipped
//!   point rather than bridging the gap (use NaN for "undefined here").
//! * On a logarithmic axis non-positive values are skipped as well. For a
//!   band on a logarithmic y axis, a non-positive lower edge is clamped to the
//!   bottom of the axis (so `mean − 2σ < 0` still shades down to the axis);
//!   bars on a log axis start at the bottom of the axis. A panel whose data
//!   has no positive value on a log axis is an error
//!   ([`ReportError::NonPositiveOnLogAxis`]); a panel with no finite data at
//!   all is [`ReportError::EmptySeries`].
//! * Axis ranges come from the data with a 5 % margin (the x range also
//!   covers x values whose y is not finite, so that gaps at the ends show);
//!   constant data get a
//!   non-degenerate range. Log axes always include at least one power of ten
//!   so that they carry labelled ticks. Linear y axes of panels with bars
//!   include 0, where bars start.
//! * Series longer than [`MAX_DRAWN_POINTS`] are thinned for drawing only
//!   (every k-th point, the last point kept); ranges use all points.
//!
//! # Legends
//!
//! Series are drawn in the order given, so put bands before the lines they
//! surround. A legend lists every series with a non-empty label, each with a
//! swatch in the series' own style (line pattern and weight, band fill,
//! marker, bar). It is placed inside the plot area where it covers no drawn
//! data (lines, band areas, markers, bars): the corners first, then the edge
//! midpoints, then any other free position; where no such spot exists, a
//! smaller legend is tried, and failing that the legend goes below the plot
//! area, outside it.
//!
//! # Example
//!
//! ```no_run
//! use gpcsim_report::figure::{Color, Figure, Panel, Scale, Series};
//! # fn main() -> Result<(), gpcsim_report::ReportError> {
//! let t: Vec<f64> = (0..100).map(|i| i as f64 * 0.1).collect();
//! let mean: Vec<f64> = t.iter().map(|t| (-t).exp()).collect();
//! let sd: Vec<f64> = mean.iter().map(|m| 0.1 * m).collect();
//! let mut panel = Panel::new("Decay", "time [s]", "concentration [mol/L]");
//! panel.y_scale = Scale::Log;
//! panel.series.push(Series::band(
//!     "mean ± 2σ",
//!     t.clone(),
//!     mean.iter().zip(&sd).map(|(m, s)| m - 2.0 * s).collect(),
//!     mean.iter().zip(&sd).map(|(m, s)| m + 2.0 * s).collect(),
//!     Color::palette(0),
//! ));
//! panel.series.push(Series::line("mean", t, mean, Color::palette(0)));
//! let figure = Figure::new("Example", 800, 600).with_panel(panel);
//! let written = figure.save("out/decay".as_ref())?; // out/decay.svg, out/decay.png
//! # let _ = written; Ok(()) }
//! ```

pub mod density;
mod legend;
mod prepare;
mod render;
pub mod sobol;
mod text;
mod ticks;

use std::ffi::OsString;
use std::num::NonZeroUsize;
use std::path::{Path, PathBuf};

use crate::atomic::{write_atomic, write_via_temp_path_with_extension};
use crate::error::{ImageFormat, ReportError, Result};

pub use prepare::{MAX_DRAWN_POINTS, MAX_MARKER_SIZE};

/// Smallest supported figure side, in pixels.
pub const MIN_SIDE: u32 = 64;
/// Largest supported figure side, in pixels.
pub const MAX_SIDE: u32 = 8_192;
/// The page size the study figures use (4 rows of 2 panels); see
/// [`Figure::with_panels_per_page`].
pub const DEFAULT_PANELS_PER_PAGE: usize = 8;

/// An opaque RGB colour: `Color(red, green, blue)`, 0–255 each.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Color(pub u8, pub u8, pub u8);

impl Color {
    /// Black.
    pub const BLACK: Color = Color(0, 0, 0);
    /// A neutral grey, e.g. for reference lines.
    pub const GREY: Color = Color(120, 120, 120);

    /// The Okabe–Ito palette (colour-blind safe), ordered so that the first
    /// few entries contrast well on white: blue, vermillion, bluish green,
    /// orange, reddish purple, sky blue, yellow, black.
    pub const OKABE_ITO: [Color; 8] = [
        Color(0, 114, 178),
        Color(213, 94, 0),
        Color(0, 158, 115),
        Color(230, 159, 0),
        Color(204, 121, 167),
        Color(86, 180, 233),
        Color(240, 228, 66),
        Color(0, 0, 0),
    ];

    /// The `index`-th palette colour (cycling through [`Color::OKABE_ITO`]).
    ///
    /// ```
    /// use gpcsim_report::Color;
    /// assert_eq!(Color::palette(0), Color(0, 114, 178));
    /// assert_eq!(Color::palette(9), Color::palette(1));
    /// ```
    pub fn palette(index: usize) -> Color {
        Self::OKABE_ITO[index % Self::OKABE_ITO.len()]
    }
}

/// Axis scale.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Scale {
    /// Linear axis.
    #[default]
    Linear,
    /// Base-10 logarithmic axis; only positive values can be shown.
    Log,
}

/// The stroke pattern of a [`Series::Line`]; the legend swatch shows the
/// same pattern. Pattern lengths scale with the panel's stroke width.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum LineStyle {
    /// A continuous line.
    #[default]
    Solid,
    /// Long dashes.
    Dashed,
    /// Alternating dashes and dots.
    DashDot,
    /// Dots.
    Dotted,
}

/// One data series of a panel.
#[derive(Debug, Clone, PartialEq)]
pub enum Series {
    /// A polyline through `(x[i], y[i])`.
    Line {
        /// Legend text; empty to omit from the legend.
        label: String,
        /// Abscissae.
        x: Vec<f64>,
        /// Ordinates (same length as `x`).
        y: Vec<f64>,
        /// Line colour.
        color: Color,
        /// Stroke pattern.
        style: LineStyle,
        /// Draw with a heavier stroke (one and a half times the panel's
        /// stroke width, at least one pixel more).
        bold: bool,
    },
    /// A filled area between `lower` and `upper` (e.g. mean ± 2σ).
    Band {
        /// Legend text; empty to omit from the legend.
        label: String,
        /// Abscissae.
        x: Vec<f64>,
        /// Lower edge (same length as `x`).
        lower: Vec<f64>,
        /// Upper edge (same length as `x`).
        upper: Vec<f64>,
        /// Fill colour.
        color: Color,
        /// Fill opacity in `[0, 1]`.
        opacity: f64,
    },
    /// Filled circular markers at `(x[i], y[i])`.
    Points {
        /// Legend text; empty to omit from the legend.
        label: String,
        /// Abscissae.
        x: Vec<f64>,
        /// Ordinates (same length as `x`).
        y: Vec<f64>,
        /// Marker colour.
        color: Color,
        /// Marker radius in pixels (at most [`MAX_MARKER_SIZE`]).
        size: u32,
    },
    /// Vertical bars from 0 (the bottom of a log axis) to `y[i]`, centred
    /// on `x[i]`, with optional error bars `y[i] ± errors[i]`.
    ///
    /// The bars series of a panel are drawn side by side: at each position
    /// the k-th of `n` bars series takes the k-th of `n` slots of a group
    /// 0.7 times as wide as the smallest distance between bar positions
    /// (0.7 when there is only one position). On a category axis
    /// ([`Panel::x_categories`]) the positions are the category indices.
    /// A bar whose height is not finite is not drawn (nor its error bar).
    Bars {
        /// Legend text; empty to omit from the legend.
        label: String,
        /// Bar positions.
        x: Vec<f64>,
        /// Bar heights (same length as `x`).
        y: Vec<f64>,
        /// Error-bar half lengths, e.g. 2σ (same length as `x`), or empty
        /// for no error bars; non-finite entries draw no error bar, negative
        /// ones count by their magnitude.
        errors: Vec<f64>,
        /// Fill colour (error bars are drawn in a darker shade).
        color: Color,
    },
}

impl Series {
    /// A solid line.
    pub fn line(label: impl Into<String>, x: Vec<f64>, y: Vec<f64>, color: Color) -> Self {
        Self::styled(label, x, y, color, LineStyle::Solid)
    }

    /// A dashed line.
    pub fn dashed(label: impl Into<String>, x: Vec<f64>, y: Vec<f64>, color: Color) -> Self {
        Self::styled(label, x, y, color, LineStyle::Dashed)
    }

    /// A line with the given stroke pattern.
    pub fn styled(
        label: impl Into<String>,
        x: Vec<f64>,
        y: Vec<f64>,
        color: Color,
        style: LineStyle,
    ) -> Self {
        Series::Line {
            label: label.into(),
            x,
            y,
            color,
            style,
            bold: false,
        }
    }

    /// The same series drawn with a heavier stroke (lines only; other
    /// series are returned unchanged).
    ///
    /// ```
    /// use gpcsim_report::{Color, Series};
    /// let s = Series::dashed("mean", vec![0.0, 1.0], vec![1.0, 2.0], Color::BLACK).bold();
    /// assert!(matches!(s, Series::Line { bold: true, .. }));
    /// ```
    pub fn bold(mut self) -> Self {
        if let Series::Line { bold, .. } = &mut self {
            *bold = true;
        }
        self
    }

    /// A band with the default opacity of 0.25.
    pub fn band(
        label: impl Into<String>,
        x: Vec<f64>,
        lower: Vec<f64>,
        upper: Vec<f64>,
        color: Color,
    ) -> Self {
        Series::Band {
            label: label.into(),
            x,
            lower,
            upper,
            color,
            opacity: 0.25,
        }
    }

    /// Point markers of radius 3 px.
    pub fn points(label: impl Into<String>, x: Vec<f64>, y: Vec<f64>, color: Color) -> Self {
        Series::Points {
            label: label.into(),
            x,
            y,
            color,
            size: 3,
        }
    }

    /// Bars at `x` of heights `y`, with error bars of half lengths `errors`
    /// (empty for none).
    ///
    /// ```
    /// use gpcsim_report::{Color, Figure, Panel, Series};
    /// let bars = Series::bars("mean ± 2σ", vec![0.0, 1.0], vec![3.0, 5.0], vec![0.5, 1.0], Color::palette(0));
    /// let panel = Panel::new("", "", "value").with_categories(["a", "b"]).with_series(bars);
    /// Figure::new("", 400, 300).with_panel(panel).validate()?;
    /// # Ok::<(), gpcsim_report::ReportError>(())
    /// ```
    pub fn bars(
        label: impl Into<String>,
        x: Vec<f64>,
        y: Vec<f64>,
        errors: Vec<f64>,
        color: Color,
    ) -> Self {
        Series::Bars {
            label: label.into(),
            x,
            y,
            errors,
            color,
        }
    }

    /// The legend label.
    pub fn label(&self) -> &str {
        match self {
            Series::Line { label, .. }
            | Series::Band { label, .. }
            | Series::Points { label, .. }
            | Series::Bars { label, .. } => label,
        }
    }
}

/// One set of axes.
#[derive(Debug, Clone, PartialEq)]
pub struct Panel {
    /// Caption above the plot (may be empty).
    pub title: String,
    /// X axis description, including units, e.g. `"time [s]"`.
    pub x_label: String,
    /// Y axis description, including units.
    pub y_label: String,
    /// X axis scale.
    pub x_scale: Scale,
    /// Y axis scale.
    pub y_scale: Scale,
    /// Names of the x positions 0, 1, …, n − 1. When not empty, the x axis
    /// is labelled with these names at those positions instead of numbers
    /// and spans `[−0.5, n − 0.5]` (data outside is not shown); it must be
    /// linear. Meant for [`Series::Bars`].
    pub x_categories: Vec<String>,
    /// Data, drawn in order (later series on top).
    pub series: Vec<Series>,
    /// Whether to draw a legend (only labelled series are listed).
    pub legend: bool,
    /// A remark drawn in the middle of the plot area (may be empty), e.g.
    /// why there is nothing to plot. A panel with a note may have no finite
    /// data: instead of [`ReportError::EmptySeries`] it gets axes spanning
    /// its finite x values (or the categories, or `[0, 1]`) and `[0, 1]` in y
    /// (`[1, 10]` on a log axis).
    pub note: String,
}

impl Panel {
    /// A panel with linear axes, no series and the legend enabled.
    pub fn new(
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
    ) -> Self {
        Self {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            x_scale: Scale::Linear,
            y_scale: Scale::Linear,
            x_categories: Vec::new(),
            series: Vec::new(),
            legend: true,
            note: String::new(),
        }
    }

    /// Adds a series (builder style).
    pub fn with_series(mut self, series: Series) -> Self {
        self.series.push(series);
        self
    }

    /// Sets both axis scales (builder style).
    pub fn with_scales(mut self, x_scale: Scale, y_scale: Scale) -> Self {
        self.x_scale = x_scale;
        self.y_scale = y_scale;
        self
    }

    /// Sets the note (builder style); see [`Panel::note`].
    ///
    /// ```
    /// use gpcsim_report::{Color, Figure, Panel, Series};
    /// let undefined = Series::line("S", vec![0.0, 1.0], vec![f64::NAN; 2], Color::BLACK);
    /// let panel = Panel::new("", "t [s]", "S [-]").with_series(undefined).with_note("undefined: variance 0");
    /// Figure::new("", 400, 300).with_panel(panel).validate()?;
    /// # Ok::<(), gpcsim_report::ReportError>(())
    /// ```
    pub fn with_note(mut self, note: impl Into<String>) -> Self {
        self.note = note.into();
        self
    }

    /// Names the x positions 0, 1, … (builder style); see
    /// [`Panel::x_categories`].
    pub fn with_categories<S: Into<String>>(mut self, names: impl IntoIterator<Item = S>) -> Self {
        self.x_categories = names.into_iter().map(Into::into).collect();
        self
    }
}

/// A figure: a title above a grid of panels, filled row by row, on one page
/// or several (see the [module documentation](self#pages)).
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// Title above all panels (may be empty).
    pub title: String,
    /// The panels, laid out row-major.
    pub panels: Vec<Panel>,
    /// Number of grid columns (≥ 1); rows follow from the panel count.
    pub columns: usize,
    /// Width in pixels (also the SVG width) of a page.
    pub width: u32,
    /// Height in pixels of a full page.
    pub height: u32,
    /// At most this many panels per page; `None` puts all on one page.
    pub panels_per_page: Option<NonZeroUsize>,
}

impl Figure {
    /// An empty single-column, single-page figure.
    pub fn new(title: impl Into<String>, width: u32, height: u32) -> Self {
        Self {
            title: title.into(),
            panels: Vec::new(),
            columns: 1,
            width,
            height,
            panels_per_page: None,
        }
    }

    /// Adds a panel (builder style).
    pub fn with_panel(mut self, panel: Panel) -> Self {
        self.panels.push(panel);
        self
    }

    /// Sets the number of grid columns (builder style).
    pub fn with_columns(mut self, columns: usize) -> Self {
        self.columns = columns;
        self
    }

    /// Puts at most `panels` panels on a page (builder style); 0 puts all
    /// panels on one page. `width` and `height` then give the size of a
    /// full page.
    ///
    /// ```
    /// use gpcsim_report::{Color, Figure, Panel, Series};
    /// let line = Series::line("y", vec![0.0, 1.0], vec![0.0, 1.0], Color::BLACK);
    /// let mut figure = Figure::new("37 panels", 1200, 1800).with_columns(2).with_panels_per_page(8);
    /// figure.panels = vec![Panel::new("", "x", "y").with_series(line); 37];
    /// assert_eq!(figure.page_count(), 5);
    /// figure.validate()?;
    /// let stems = figure.page_stems("out/stats".as_ref());
    /// assert_eq!(stems[0], std::path::Path::new("out/stats-1"));
    /// # Ok::<(), gpcsim_report::ReportError>(())
    /// ```
    pub fn with_panels_per_page(mut self, panels: usize) -> Self {
        self.panels_per_page = NonZeroUsize::new(panels);
        self
    }

    /// Number of pages the figure is written as (1 for a figure without
    /// panels, which is invalid).
    pub fn page_count(&self) -> usize {
        match self.panels_per_page {
            Some(per_page) if self.panels.len() > per_page.get() => {
                self.panels.len().div_ceil(per_page.get())
            }
            _ => 1,
        }
    }

    /// The file stems [`Figure::save`] writes for `stem`, one per page:
    /// `[stem]` for one page, `[stem-1, stem-2, …]` for several (numbers
    /// zero-padded to the width of the page count).
    pub fn page_stems(&self, stem: &Path) -> Vec<PathBuf> {
        let pages = self.page_count();
        (0..pages)
            .map(|page| page_stem(stem, page, pages))
            .collect()
    }

    /// Checks that every page can be laid out, without looking at the
    /// series: cheap, and possible before any data exist (panels without
    /// series pass).
    ///
    /// # Errors
    ///
    /// [`ReportError::InvalidSize`] (also for a page's computed size),
    /// [`ReportError::NoPanels`], [`ReportError::ZeroColumns`] and
    /// [`ReportError::PanelTooSmall`]; a category axis on a log scale is
    /// [`ReportError::InvalidStyle`].
    ///
    /// ```
    /// use gpcsim_report::{Figure, Panel, ReportError};
    /// // Too many panels on one page: cells would be too small.
    /// let mut figure = Figure::new("", 1200, 1800).with_columns(2);
    /// figure.panels = vec![Panel::new("", "x", "y"); 60];
    /// assert!(matches!(figure.validate_layout(), Err(ReportError::PanelTooSmall { .. })));
    /// // Paginated, the same panels fit.
    /// assert!(figure.with_panels_per_page(8).validate_layout().is_ok());
    /// ```
    pub fn validate_layout(&self) -> Result<()> {
        prepare::page_layouts(self).map(drop)
    }

    /// Checks the figure without drawing: returns the first error that
    /// [`save`](Figure::save) would report about the description itself, for
    /// every page. Cost: one pass over the data, no allocation per point.
    ///
    /// # Errors
    ///
    /// Every error about the description: those of
    /// [`validate_layout`](Figure::validate_layout), plus
    /// [`ReportError::LengthMismatch`], [`ReportError::InvalidStyle`],
    /// [`ReportError::EmptySeries`], [`ReportError::NonPositiveOnLogAxis`]
    /// and [`ReportError::AxisRangeOverflow`].
    ///
    /// ```
    /// use gpcsim_report::{Color, Figure, Panel, ReportError, Series};
    /// let empty = Figure::new("nothing", 800, 600);
    /// assert!(matches!(empty.validate(), Err(ReportError::NoPanels { .. })));
    /// let line = Series::line("y", vec![0.0, 1.0], vec![1.0], Color::BLACK);
    /// let figure = Figure::new("short y", 800, 600).with_panel(Panel::new("", "x", "y").with_series(line));
    /// assert!(matches!(
    ///     figure.validate(),
    ///     Err(ReportError::LengthMismatch { field: "y", expected: 2, found: 1, .. })
    /// ));
    /// ```
    pub fn validate(&self) -> Result<()> {
        prepare::page_layouts(self)?;
        for (index, panel) in self.panels.iter().enumerate() {
            prepare::check_panel(index, panel)?;
        }
        Ok(())
    }

    /// Renders the first page as an SVG document (the whole figure when it
    /// fits on one page; see [`Figure::render_svg_pages`] for all pages).
    ///
    /// # Errors
    ///
    /// As [`Figure::validate`] (for all pages), plus
    /// [`ReportError::FontUnavailable`] and [`ReportError::Render`].
    ///
    /// ```
    /// use gpcsim_report::{Color, Figure, Panel, Series};
    /// let line = Series::line("x²", vec![0.0, 1.0, 2.0], vec![0.0, 1.0, 4.0], Color::palette(0));
    /// let figure = Figure::new("", 320, 240).with_panel(Panel::new("", "x", "y").with_series(line));
    /// let svg = figure.render_svg()?;
    /// assert!(svg.starts_with("<svg"));
    /// # Ok::<(), gpcsim_report::ReportError>(())
    /// ```
    pub fn render_svg(&self) -> Result<String> {
        let pages = self.prepare_pages()?;
        render::render_svg(&pages[0], Path::new("<memory>"))
    }

    /// Renders every page as an SVG document, in page order.
    ///
    /// # Errors
    ///
    /// As [`Figure::render_svg`].
    pub fn render_svg_pages(&self) -> Result<Vec<String>> {
        let pages = self.prepare_pages()?;
        pages
            .iter()
            .map(|page| render::render_svg(page, Path::new("<memory>")))
            .collect()
    }

    /// Renders and writes the SVG file of every page atomically: `path`
    /// itself for one page; for several, `path` with `-1`, `-2`, … inserted
    /// before its extension (`fig.svg` → `fig-1.svg`, as
    /// [`Figure::page_stems`]).
    ///
    /// # Errors
    ///
    /// As [`Figure::render_svg`] and [`write_atomic`].
    pub fn save_svg(&self, path: &Path) -> Result<()> {
        let pages = self.prepare_pages()?;
        let n = pages.len();
        for (i, page) in pages.iter().enumerate() {
            write_svg(page, &page_path(path, i, n))?;
        }
        Ok(())
    }

    /// Renders and writes the PNG file of every page atomically, named as in
    /// [`Figure::save_svg`].
    ///
    /// # Errors
    ///
    /// As [`Figure::validate`], plus [`ReportError::FontUnavailable`],
    /// [`ReportError::Render`] and the I/O errors of
    /// [`write_via_temp_path`](crate::atomic::write_via_temp_path).
    pub fn save_png(&self, path: &Path) -> Result<()> {
        let pages = self.prepare_pages()?;
        let n = pages.len();
        for (i, page) in pages.iter().enumerate() {
            write_png(page, &page_path(path, i, n))?;
        }
        Ok(())
    }

    /// Writes `stem.svg` and `stem.png` (the extensions are appended to the
    /// full stem, so `out/fig.v2` gives `out/fig.v2.svg`), or, for a figure
    /// of several pages, `stem-1.svg`, `stem-1.png`, `stem-2.svg`, … (see
    /// [`Figure::page_stems`]), and returns every path written, in that
    /// order. All pages are validated before anything is written; each file
    /// is published atomically.
    ///
    /// # Errors
    ///
    /// [`ReportError::NoFileName`] if `stem` has no file name, otherwise as
    /// [`Figure::save_svg`] and [`Figure::save_png`]. If a later file fails,
    /// the earlier ones have already been published.
    pub fn save(&self, stem: &Path) -> Result<Vec<PathBuf>> {
        if stem.file_name().is_none() {
            return Err(ReportError::NoFileName {
                path: stem.to_path_buf(),
            });
        }
        let pages = self.prepare_pages()?;
        let n = pages.len();
        let mut written = Vec::with_capacity(2 * n);
        for (i, page) in pages.iter().enumerate() {
            let page_stem = page_stem(stem, i, n);
            let svg = with_appended_extension(&page_stem, ImageFormat::Svg);
            let png = with_appended_extension(&page_stem, ImageFormat::Png);
            write_svg(page, &svg)?;
            write_png(page, &png)?;
            written.push(svg);
            written.push(png);
        }
        Ok(written)
    }

    /// Validates everything, then prepares every page's geometry.
    fn prepare_pages(&self) -> Result<Vec<prepare::Prepared<'_>>> {
        self.validate()?;
        prepare::page_layouts(self)?
            .into_iter()
            .map(|layout| prepare::prepare_page(self, layout))
            .collect()
    }
}

fn write_svg(prepared: &prepare::Prepared<'_>, path: &Path) -> Result<()> {
    let text = render::render_svg(prepared, path)?;
    write_atomic(path, text.as_bytes())
}

fn write_png(prepared: &prepare::Prepared<'_>, path: &Path) -> Result<()> {
    // The raster encoder picks the format from the extension, so the
    // temporary file always ends in `.png`.
    let extension = Some(std::ffi::OsStr::new(ImageFormat::Png.extension()));
    write_via_temp_path_with_extension(path, extension, |temp| {
        render::render_png(prepared, temp, path)
    })
}

/// The page number suffix, `-1` … (zero-padded to the width of `pages`),
/// empty for a single page.
fn page_suffix(page: usize, pages: usize) -> String {
    if pages <= 1 {
        String::new()
    } else {
        let width = pages.to_string().len();
        format!("-{:0width$}", page + 1)
    }
}

fn page_stem(stem: &Path, page: usize, pages: usize) -> PathBuf {
    let mut name = OsString::from(stem.as_os_str());
    name.push(page_suffix(page, pages));
    PathBuf::from(name)
}

/// `path` with the page suffix inserted before its extension.
fn page_path(path: &Path, page: usize, pages: usize) -> PathBuf {
    if pages <= 1 {
        return path.to_path_buf();
    }
    match (path.file_stem(), path.extension()) {
        (Some(stem), Some(extension)) => {
            let mut name = OsString::from(stem);
            name.push(page_suffix(page, pages));
            name.push(".");
            name.push(extension);
            path.with_file_name(name)
        }
        _ => page_stem(path, page, pages),
    }
}

fn with_appended_extension(stem: &Path, format: ImageFormat) -> PathBuf {
    let mut name = OsString::from(stem.as_os_str());
    name.push(".");
    name.push(format.extension());
    PathBuf::from(name)
}

#[cfg(test)]
mod tests;
