//! The error type shared by every module of this crate.

use std::path::PathBuf;

/// Which axis of a panel an error refers to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Axis {
    /// The horizontal axis.
    X,
    /// The vertical axis.
    Y,
}

impl std::fmt::Display for Axis {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Axis::X => "x",
            Axis::Y => "y",
        })
    }
}

/// Output format of a rendered figure.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ImageFormat {
    /// Scalable vector graphics.
    Svg,
    /// Portable network graphics (raster).
    Png,
}

impl ImageFormat {
    /// The file extension used for this format (without the dot).
    ///
    /// ```
    /// assert_eq!(gpcsim_report::ImageFormat::Png.extension(), "png");
    /// ```
    pub fn extension(self) -> &'static str {
        match self {
            ImageFormat::Svg => "svg",
            ImageFormat::Png => "png",
        }
    }
}

impl std::fmt::Display for ImageFormat {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            ImageFormat::Svg => "SVG",
            ImageFormat::Png => "PNG",
        })
    }
}

/// Everything that can go wrong while writing reports.
///
/// Panels are identified by their zero-based index in [`Figure::panels`](crate::figure::Figure::panels)
/// and series by their label (which may be empty).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReportError {
    /// A filesystem operation failed.
    #[error("I/O error on {}: {source}", path.display())]
    Io {
        /// The file or directory involved.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },

    /// The path has no file-name component (e.g. `/` or `..`), so no sibling
    /// temporary file can be derived from it.
    #[error("output path {} has no file name", path.display())]
    NoFileName {
        /// The offending path.
        path: PathBuf,
    },

    /// The CSV writer failed (I/O or encoding). `path` is `None` when writing
    /// to a caller-supplied writer such as stdout.
    #[error("CSV error{}: {source}", path.as_ref().map(|p| format!(" on {}", p.display())).unwrap_or_default())]
    Csv {
        /// The output file, if any.
        path: Option<PathBuf>,
        /// The underlying error.
        #[source]
        source: csv::Error,
    },

    /// A CSV row did not have as many fields as the header.
    #[error("CSV row {row} has {found} fields but the header has {expected}{}", path.as_ref().map(|p| format!(" (in {})", p.display())).unwrap_or_default())]
    CsvRowWidth {
        /// The output file, if any.
        path: Option<PathBuf>,
        /// Zero-based data row index (the header is not counted).
        row: usize,
        /// Number of header columns.
        expected: usize,
        /// Number of fields in the row.
        found: usize,
    },

    /// Serialising a value to JSON failed.
    #[error("JSON serialisation for {} failed: {source}", path.display())]
    Json {
        /// The output file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: serde_json::Error,
    },

    /// The figure has no panels.
    #[error("figure \"{title}\" has no panels")]
    NoPanels {
        /// The figure title.
        title: String,
    },

    /// `Figure::columns` is zero.
    #[error("figure \"{title}\" has zero panel columns")]
    ZeroColumns {
        /// The figure title.
        title: String,
    },

    /// The figure size is outside the supported range.
    #[error(
        "figure size {width}x{height} is outside the supported range {min}..={max} pixels per side"
    )]
    InvalidSize {
        /// Requested width in pixels.
        width: u32,
        /// Requested height in pixels.
        height: u32,
        /// Smallest supported side length.
        min: u32,
        /// Largest supported side length.
        max: u32,
    },

    /// The grid cell available to each panel is too small to lay out axes.
    #[error(
        "each panel would be only {cell_width}x{cell_height} pixels (minimum {min_width}x{min_height}); enlarge the figure or use fewer panels"
    )]
    PanelTooSmall {
        /// Cell width in pixels.
        cell_width: u32,
        /// Cell height in pixels.
        cell_height: u32,
        /// Minimum cell width.
        min_width: u32,
        /// Minimum cell height.
        min_height: u32,
    },

    /// Two coordinate vectors of a series have different lengths.
    #[error(
        "panel {panel}, series \"{series}\": `{field}` has {found} values but `x` has {expected}"
    )]
    LengthMismatch {
        /// Panel index.
        panel: usize,
        /// Series label.
        series: String,
        /// The field whose length differs from `x` (`"y"`, `"lower"` or `"upper"`).
        field: &'static str,
        /// Length of `x`.
        expected: usize,
        /// Length of `field`.
        found: usize,
    },

    /// A panel has no finite data point at all, so no axis range can be derived.
    #[error("panel {panel} (\"{title}\") has no finite data to plot")]
    EmptySeries {
        /// Panel index.
        panel: usize,
        /// Panel title.
        title: String,
    },

    /// A logarithmic axis has finite data, but none of it is strictly positive.
    #[error(
        "panel {panel} (\"{title}\") uses a log scale on the {axis} axis but has no positive {axis} values"
    )]
    NonPositiveOnLogAxis {
        /// Panel index.
        panel: usize,
        /// Panel title.
        title: String,
        /// The logarithmic axis.
        axis: Axis,
    },

    /// The data span of an axis overflows `f64` (e.g. values near ±`f64::MAX`).
    #[error("panel {panel}: the {axis} data range [{min}, {max}] is too wide to plot")]
    AxisRangeOverflow {
        /// Panel index.
        panel: usize,
        /// The axis.
        axis: Axis,
        /// Smallest value.
        min: f64,
        /// Largest value.
        max: f64,
    },

    /// A series style parameter is invalid (e.g. a band opacity outside `[0, 1]`).
    #[error("panel {panel}, series \"{series}\": {problem}")]
    InvalidStyle {
        /// Panel index.
        panel: usize,
        /// Series label.
        series: String,
        /// What is wrong.
        problem: &'static str,
    },

    /// The embedded font could not be registered with the raster backend.
    #[error("the embedded font could not be loaded")]
    FontUnavailable,

    /// The plotting backend failed while drawing or encoding.
    #[error("rendering {format} to {} failed: {source}", path.display())]
    Render {
        /// The output format.
        format: ImageFormat,
        /// The output file being produced.
        path: PathBuf,
        /// The backend error.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync + 'static>,
    },
}

/// Shorthand for results whose error is [`ReportError`].
pub type Result<T, E = ReportError> = std::result::Result<T, E>;
