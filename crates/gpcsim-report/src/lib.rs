//! Report output for gpcsim: atomic CSV/JSON files, SVG/PNG figures and
//! plain-text tables.
//!
//! * [`atomic`]: write-to-temporary-then-rename primitives; nothing
//!   half-written ever appears under a final file name.
//! * [`csv`]: streaming CSV files ([`csv::CsvOut`]), CSV to any writer
//!   ([`csv::write_csv_to`]) and exact float formatting ([`csv::format_f64`]).
//! * [`json`]: pretty-printed JSON files ([`json::write_json_atomic`]).
//! * [`outdir`]: a run owns its output directory ([`outdir::OutputDir`]): claimed and
//!   locked before computing, written in a staging directory, swapped in whole with a
//!   `manifest.json` on commit.
//! * [`figure`]: declarative multi-panel figures rendered to SVG and PNG
//!   ([`figure::Figure::save`]).
//! * [`table`]: aligned terminal tables ([`table::format_table`]).
//!
//! All fallible operations return [`ReportError`]; invalid input (mismatched
//! lengths, NaN data, non-positive values on log axes, …) yields an error or
//! is skipped as documented, never a panic.

#![warn(missing_docs)]

pub mod atomic;
pub mod csv;
mod error;
pub mod figure;
pub mod json;
pub mod outdir;
pub mod study;
pub mod table;

pub use error::{Axis, ImageFormat, ReportError, Result};
pub use figure::{Color, Figure, LineStyle, Panel, Scale, Series};
