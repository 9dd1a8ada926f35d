//! Declarative figures rendered to SVG and PNG.
//!
//! A [`Figure`] is a grid of [`Panel`]s; each panel has its own axes (linear
//! or logarithmic, see [`Scale`]) and a list of [`Series`]: lines (solid or
//! dashed), filled bands (e.g. mean ± 2σ) and point markers.
//! [`Figure::save`] validates the description, then writes `stem.svg` and
//! `stem.png`, each atomically (see [`crate::atomic`]).
//!
//! # Data handling
//!
//! * `x` and the value vectors of a series must have equal lengths
//!   ([`ReportError::LengthMismatch`] otherwise).
//! * Non-finite values (NaN, ±∞) are skipped; a line is broken at a skipped
//!   point rather than bridging the gap.
//! * On a logarithmic axis non-positive values are skipped as well. For a
//!   band on a logarithmic y axis, a non-positive lower edge is clamped to the
//!   bottom of the axis (so `mean − 2σ < 0` still shades down to the axis).
//!   A panel whose data has no positive value on a log axis is an error
//!   ([`ReportError::NonPositiveOnLogAxis`]); a panel with no finite data at
//!   all is [`ReportError::EmptySeries`].
//! * Axis ranges come from the data with a 5 % margin; constant data get a
//!   non-degenerate range. Log axes always include at least one power of ten
//!   so that they carry labelled ticks.
//! * Series longer than [`MAX_DRAWN_POINTS`] are thinned for drawing only
//!   (every k-th point, the last point kept); ranges use all points.
//!
//! Series are drawn in the order given, so put bands before the lines they
//! surround. A legend lists every series with a non-empty label; it is
//! placed in the panel corner covering the fewest data points.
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

mod prepare;
mod render;
mod ticks;

use std::ffi::OsString;
use std::path::{Path, PathBuf};

use crate::atomic::{write_atomic, write_via_temp_path_with_extension};
use crate::error::{ImageFormat, ReportError, Result};

pub use prepare::{MAX_DRAWN_POINTS, MAX_MARKER_SIZE};

/// Smallest supported figure side, in pixels.
pub const MIN_SIDE: u32 = 64;
/// Largest supported figure side, in pixels.
pub const MAX_SIDE: u32 = 8_192;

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
        /// Draw dashed instead of solid.
        dashed: bool,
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
}

impl Series {
    /// A solid line.
    pub fn line(label: impl Into<String>, x: Vec<f64>, y: Vec<f64>, color: Color) -> Self {
        Series::Line {
            label: label.into(),
            x,
            y,
            color,
            dashed: false,
        }
    }

    /// A dashed line.
    pub fn dashed(label: impl Into<String>, x: Vec<f64>, y: Vec<f64>, color: Color) -> Self {
        Series::Line {
            label: label.into(),
            x,
            y,
            color,
            dashed: true,
        }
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

    /// The legend label.
    pub fn label(&self) -> &str {
        match self {
            Series::Line { label, .. }
            | Series::Band { label, .. }
            | Series::Points { label, .. } => label,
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
    /// Data, drawn in order (later series on top).
    pub series: Vec<Series>,
    /// Whether to draw a legend (only labelled series are listed).
    pub legend: bool,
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
            series: Vec::new(),
            legend: true,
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
}

/// A figure: a title above a grid of panels, filled row by row.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// Title above all panels (may be empty).
    pub title: String,
    /// The panels, laid out row-major.
    pub panels: Vec<Panel>,
    /// Number of grid columns (≥ 1); rows follow from the panel count.
    pub columns: usize,
    /// Width in pixels (also the SVG width).
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
}

impl Figure {
    /// An empty single-column figure.
    pub fn new(title: impl Into<String>, width: u32, height: u32) -> Self {
        Self {
            title: title.into(),
            panels: Vec::new(),
            columns: 1,
            width,
            height,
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

    /// Checks the figure without rendering: returns the first error that
    /// [`save`](Figure::save) would report about the description itself.
    ///
    /// # Errors
    ///
    /// Every error about the description: [`ReportError::InvalidSize`],
    /// [`ReportError::NoPanels`], [`ReportError::ZeroColumns`],
    /// [`ReportError::PanelTooSmall`], [`ReportError::LengthMismatch`],
    /// [`ReportError::InvalidStyle`], [`ReportError::EmptySeries`],
    /// [`ReportError::NonPositiveOnLogAxis`] and
    /// [`ReportError::AxisRangeOverflow`].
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
        prepare::prepare(self).map(drop)
    }

    /// Renders the figure as an SVG document.
    ///
    /// # Errors
    ///
    /// As [`Figure::validate`], plus [`ReportError::FontUnavailable`] and
    /// [`ReportError::Render`].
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
        let prepared = prepare::prepare(self)?;
        render::render_svg(&prepared, Path::new("<memory>"))
    }

    /// Renders and writes an SVG file atomically.
    ///
    /// # Errors
    ///
    /// As [`Figure::render_svg`] and [`write_atomic`].
    pub fn save_svg(&self, path: &Path) -> Result<()> {
        let prepared = prepare::prepare(self)?;
        self.write_svg(&prepared, path)
    }

    /// Renders and writes a PNG file atomically.
    ///
    /// # Errors
    ///
    /// As [`Figure::validate`], plus [`ReportError::FontUnavailable`],
    /// [`ReportError::Render`] and the I/O errors of
    /// [`write_via_temp_path`](crate::atomic::write_via_temp_path).
    pub fn save_png(&self, path: &Path) -> Result<()> {
        let prepared = prepare::prepare(self)?;
        self.write_png(&prepared, path)
    }

    /// Writes `stem.svg` and `stem.png` (the extensions are appended to the
    /// full stem, so `out/fig.v2` gives `out/fig.v2.svg`) and returns both
    /// paths. The figure is validated before anything is written; each file
    /// is published atomically.
    ///
    /// # Errors
    ///
    /// [`ReportError::NoFileName`] if `stem` has no file name, otherwise as
    /// [`Figure::save_svg`] and [`Figure::save_png`]. If the PNG fails, the SVG
    /// has already been published.
    pub fn save(&self, stem: &Path) -> Result<Vec<PathBuf>> {
        if stem.file_name().is_none() {
            return Err(ReportError::NoFileName {
                path: stem.to_path_buf(),
            });
        }
        let prepared = prepare::prepare(self)?;
        let svg = with_appended_extension(stem, ImageFormat::Svg);
        let png = with_appended_extension(stem, ImageFormat::Png);
        self.write_svg(&prepared, &svg)?;
        self.write_png(&prepared, &png)?;
        Ok(vec![svg, png])
    }

    fn write_svg(&self, prepared: &prepare::Prepared<'_>, path: &Path) -> Result<()> {
        let text = render::render_svg(prepared, path)?;
        write_atomic(path, text.as_bytes())
    }

    fn write_png(&self, prepared: &prepare::Prepared<'_>, path: &Path) -> Result<()> {
        // The raster encoder picks the format from the extension, so the
        // temporary file always ends in `.png`.
        let extension = Some(std::ffi::OsStr::new(ImageFormat::Png.extension()));
        write_via_temp_path_with_extension(path, extension, |temp| {
            render::render_png(prepared, temp, path)
        })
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
