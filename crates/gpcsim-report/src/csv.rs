//! CSV output.
//!
//! * [`CsvOut`] streams rows into a file that is published atomically on
//!   [`CsvOut::finish`] (see [`crate::atomic`]).
//! * [`write_csv_to`] writes a whole table to any [`Write`]r, e.g. stdout.
//! * [`CsvTable`] is an owned table that can go to either destination.
//!
//! Numbers are written with [`format_f64`], which round-trips exactly through
//! `str::parse::<f64>()`; a missing value (`None`) becomes an empty field.
//! Rows whose width differs from the header are rejected with
//! [`ReportError::CsvRowWidth`] before anything of the row is written.

use std::borrow::Cow;
use std::fmt::Write as _;
use std::io::Write;
use std::path::{Path, PathBuf};

use crate::atomic::AtomicFile;
use crate::error::{ReportError, Result};

/// Formats a float so that parsing the text gives back the identical value.
///
/// Uses the shortest round-trip representation: plain decimal notation for
/// magnitudes in `[1e-5, 1e16)` (and zero), scientific notation (`1.5e-7`)
/// otherwise, so tiny or huge values stay short. Non-finite values are
/// written as `NaN`, `inf` and `-inf`, which Rust's float parser accepts.
///
/// ```
/// use gpcsim_report::csv::format_f64;
/// assert_eq!(format_f64(0.1), "0.1");
/// assert_eq!(format_f64(1.5e-7), "1.5e-7");
/// assert_eq!(format_f64(1.0 / 3.0).parse::<f64>(), Ok(1.0 / 3.0));
/// assert_eq!(format_f64(f64::NEG_INFINITY), "-inf");
/// ```
pub fn format_f64(value: f64) -> String {
    let mut out = String::new();
    push_f64(&mut out, value);
    out
}

/// Appends [`format_f64`]`(value)` to `out` without allocating a new string.
pub fn push_f64(out: &mut String, value: f64) {
    let magnitude = value.abs();
    // `write!` into a `String` cannot fail.
    let _ = if value.is_finite() && magnitude != 0.0 && !(1e-5..1e16).contains(&magnitude) {
        write!(out, "{value:e}")
    } else {
        write!(out, "{value}")
    };
}

/// Formats an optional float: `None` becomes the empty string.
///
/// ```
/// use gpcsim_report::csv::format_opt_f64;
/// assert_eq!(format_opt_f64(Some(2.0)), "2");
/// assert_eq!(format_opt_f64(None), "");
/// ```
pub fn format_opt_f64(value: Option<f64>) -> String {
    value.map(format_f64).unwrap_or_default()
}

/// A value that can be written as one CSV field.
///
/// Implemented for floats, optional floats, integers, `bool`, strings and
/// [`Field`] (for rows mixing text and numbers), and for references to any of
/// them.
pub trait CsvField {
    /// Appends the field's text to `out` (unquoted; the CSV writer quotes).
    fn write_field(&self, out: &mut String);
}

impl CsvField for f64 {
    fn write_field(&self, out: &mut String) {
        push_f64(out, *self);
    }
}

impl CsvField for f32 {
    fn write_field(&self, out: &mut String) {
        // `f32` Display is also shortest round-trip for `f32`.
        let _ = write!(out, "{self}");
    }
}

impl CsvField for Option<f64> {
    fn write_field(&self, out: &mut String) {
        if let Some(v) = self {
            push_f64(out, *v);
        }
    }
}

macro_rules! display_field {
    ($($t:ty),*) => {$(
        impl CsvField for $t {
            fn write_field(&self, out: &mut String) {
                let _ = write!(out, "{self}");
            }
        }
    )*};
}
display_field!(u8, u16, u32, u64, usize, i8, i16, i32, i64, isize, bool);

impl CsvField for str {
    fn write_field(&self, out: &mut String) {
        out.push_str(self);
    }
}

impl CsvField for String {
    fn write_field(&self, out: &mut String) {
        out.push_str(self);
    }
}

impl CsvField for Cow<'_, str> {
    fn write_field(&self, out: &mut String) {
        out.push_str(self);
    }
}

impl<T: CsvField + ?Sized> CsvField for &T {
    fn write_field(&self, out: &mut String) {
        (**self).write_field(out);
    }
}

/// A heterogeneous CSV field, for rows that mix text and numbers:
///
/// ```
/// use gpcsim_report::csv::{Field, write_csv_to};
/// let row = [Field::from("x1"), Field::from(0.25), Field::from(None::<f64>), Field::from(3u64)];
/// let mut out = Vec::new();
/// write_csv_to(&mut out, &["name", "value", "missing", "count"], [row])?;
/// assert_eq!(out, b"name,value,missing,count\nx1,0.25,,3\n");
/// # Ok::<(), gpcsim_report::ReportError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Field<'a> {
    /// Text, written as is (quoted if needed).
    Text(&'a str),
    /// A float, written with [`format_f64`].
    Num(f64),
    /// An optional float; `None` is an empty field.
    Opt(Option<f64>),
    /// A signed integer.
    Int(i64),
    /// An unsigned integer.
    UInt(u64),
}

impl CsvField for Field<'_> {
    fn write_field(&self, out: &mut String) {
        match self {
            Field::Text(s) => out.push_str(s),
            Field::Num(v) => push_f64(out, *v),
            Field::Opt(v) => v.write_field(out),
            Field::Int(v) => v.write_field(out),
            Field::UInt(v) => v.write_field(out),
        }
    }
}

impl<'a> From<&'a str> for Field<'a> {
    fn from(v: &'a str) -> Self {
        Field::Text(v)
    }
}
impl<'a> From<&'a String> for Field<'a> {
    fn from(v: &'a String) -> Self {
        Field::Text(v)
    }
}
impl From<f64> for Field<'_> {
    fn from(v: f64) -> Self {
        Field::Num(v)
    }
}
impl From<Option<f64>> for Field<'_> {
    fn from(v: Option<f64>) -> Self {
        Field::Opt(v)
    }
}
impl From<i64> for Field<'_> {
    fn from(v: i64) -> Self {
        Field::Int(v)
    }
}
impl From<u64> for Field<'_> {
    fn from(v: u64) -> Self {
        Field::UInt(v)
    }
}
impl From<usize> for Field<'_> {
    fn from(v: usize) -> Self {
        Field::UInt(v as u64)
    }
}

/// Writes one record to a `csv::Writer`, reusing `buf` for field text.
fn write_record<W: Write, F: CsvField>(
    writer: &mut ::csv::Writer<W>,
    buf: &mut String,
    fields: &[F],
) -> std::result::Result<(), ::csv::Error> {
    for field in fields {
        buf.clear();
        field.write_field(buf);
        writer.write_field(buf.as_bytes())?;
    }
    writer.write_record(None::<&[u8]>)
}

/// A CSV file being written row by row; published atomically by
/// [`finish`](CsvOut::finish). Dropping it unfinished discards the output.
///
/// ```no_run
/// # fn main() -> Result<(), gpcsim_report::ReportError> {
/// use gpcsim_report::csv::CsvOut;
/// let mut out = CsvOut::create("results/mean.csv".as_ref(), &["t", "mean", "std"])?;
/// out.row(&[0.0, 1.0, 0.1])?;
/// out.finish()?;
/// # Ok(()) }
/// ```
#[derive(Debug)]
pub struct CsvOut {
    writer: ::csv::Writer<AtomicFile>,
    path: PathBuf,
    columns: usize,
    rows_written: usize,
    buf: String,
}

impl CsvOut {
    /// Creates the (temporary) output file and writes the header row.
    ///
    /// # Errors
    ///
    /// [`ReportError::NoFileName`], [`ReportError::Io`] if the directory or
    /// file cannot be created, [`ReportError::Csv`] if the header cannot be
    /// written.
    pub fn create<H: AsRef<str>>(path: &Path, header: &[H]) -> Result<Self> {
        let file = AtomicFile::create(path)?;
        let writer = ::csv::WriterBuilder::new()
            .buffer_capacity(64 * 1024)
            .from_writer(file);
        let mut out = Self {
            writer,
            path: path.to_path_buf(),
            columns: header.len(),
            rows_written: 0,
            buf: String::new(),
        };
        let header: Vec<&str> = header.iter().map(AsRef::as_ref).collect();
        write_record(&mut out.writer, &mut out.buf, &header).map_err(|e| out.csv_err(e))?;
        Ok(out)
    }

    fn csv_err(&self, source: ::csv::Error) -> ReportError {
        ReportError::Csv {
            path: Some(self.path.clone()),
            source,
        }
    }

    /// The final output path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Number of data rows written so far.
    pub fn rows_written(&self) -> usize {
        self.rows_written
    }

    /// Writes one data row; it must have exactly as many fields as the header.
    ///
    /// # Errors
    ///
    /// [`ReportError::CsvRowWidth`] (nothing of the row is written) or
    /// [`ReportError::Csv`].
    pub fn row<F: CsvField>(&mut self, fields: &[F]) -> Result<()> {
        if fields.len() != self.columns {
            return Err(ReportError::CsvRowWidth {
                path: Some(self.path.clone()),
                row: self.rows_written,
                expected: self.columns,
                found: fields.len(),
            });
        }
        write_record(&mut self.writer, &mut self.buf, fields).map_err(|e| self.csv_err(e))?;
        self.rows_written += 1;
        Ok(())
    }

    /// Flushes all rows and atomically publishes the file under its final
    /// name, which it returns.
    ///
    /// # Errors
    ///
    /// [`ReportError::Io`] if flushing, syncing or renaming fails; nothing is
    /// published then.
    pub fn finish(self) -> Result<PathBuf> {
        let Self { writer, path, .. } = self;
        let file = writer.into_inner().map_err(|e| ReportError::Io {
            path: path.clone(),
            source: e.into_error(),
        })?;
        file.commit()?;
        Ok(path)
    }
}

/// Writes `header` and `rows` as CSV to `writer` (e.g. `std::io::stdout().lock()`).
///
/// Each row must have as many fields as the header. Output is flushed before
/// returning.
///
/// # Errors
///
/// [`ReportError::CsvRowWidth`] for a row of the wrong width (the rows before
/// it have been written), [`ReportError::Csv`] if writing fails.
///
/// ```
/// use gpcsim_report::csv::write_csv_to;
/// let mut out = Vec::new();
/// let rows = vec![vec![1.0, 0.25], vec![2.0, f64::NAN]];
/// write_csv_to(&mut out, &["t", "y"], &rows)?;
/// assert_eq!(out, b"t,y\n1,0.25\n2,NaN\n");
/// # Ok::<(), gpcsim_report::ReportError>(())
/// ```
pub fn write_csv_to<W, H, R, F>(writer: W, header: &[H], rows: R) -> Result<()>
where
    W: Write,
    H: AsRef<str>,
    R: IntoIterator,
    R::Item: AsRef<[F]>,
    F: CsvField,
{
    let csv_err = |source| ReportError::Csv { path: None, source };
    let mut writer = ::csv::Writer::from_writer(writer);
    let mut buf = String::new();
    let header: Vec<&str> = header.iter().map(AsRef::as_ref).collect();
    write_record(&mut writer, &mut buf, &header).map_err(csv_err)?;
    for (index, row) in rows.into_iter().enumerate() {
        let row = row.as_ref();
        if row.len() != header.len() {
            return Err(ReportError::CsvRowWidth {
                path: None,
                row: index,
                expected: header.len(),
                found: row.len(),
            });
        }
        write_record(&mut writer, &mut buf, row).map_err(csv_err)?;
    }
    writer.flush().map_err(|e| csv_err(e.into()))
}

/// An owned table of text cells.
///
/// ```
/// use gpcsim_report::csv::{CsvTable, Field};
/// let mut table = CsvTable::new(&["name", "x"]);
/// table.push_row(&[Field::from("a"), Field::from(0.1)]);
/// table.push_row(&[Field::from("b"), Field::from(None::<f64>)]);
/// assert_eq!(table.rows[1], ["b", ""]);
/// let mut out = Vec::new();
/// table.write_to(&mut out)?;
/// assert_eq!(out, b"name,x\na,0.1\nb,\n");
/// # Ok::<(), gpcsim_report::ReportError>(())
/// ```
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct CsvTable {
    /// Column names.
    pub header: Vec<String>,
    /// Data rows; each must have `header.len()` cells.
    pub rows: Vec<Vec<String>>,
}

impl CsvTable {
    /// Creates an empty table with the given column names.
    pub fn new<H: AsRef<str>>(header: &[H]) -> Self {
        Self {
            header: header.iter().map(|h| h.as_ref().to_owned()).collect(),
            rows: Vec::new(),
        }
    }

    /// Appends a row, converting each field to text.
    pub fn push_row<F: CsvField>(&mut self, fields: &[F]) {
        self.rows.push(
            fields
                .iter()
                .map(|f| {
                    let mut s = String::new();
                    f.write_field(&mut s);
                    s
                })
                .collect(),
        );
    }

    /// Writes the table to `writer` (see [`write_csv_to`]).
    ///
    /// # Errors
    ///
    /// As [`write_csv_to`]: a row of the wrong width is rejected.
    pub fn write_to<W: Write>(&self, writer: W) -> Result<()> {
        write_csv_to(writer, &self.header, &self.rows)
    }

    /// Writes the table to `path` atomically (see [`CsvOut`]) and returns the
    /// path.
    ///
    /// # Errors
    ///
    /// As [`CsvOut::create`], [`CsvOut::row`] and [`CsvOut::finish`]; nothing
    /// is published on error.
    pub fn save(&self, path: &Path) -> Result<PathBuf> {
        let mut out = CsvOut::create(path, &self.header)?;
        for row in &self.rows {
            out.row(row)?;
        }
        out.finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::atomic::tests::{dir_entries, scratch_dir};

    fn tricky_values() -> Vec<f64> {
        vec![
            0.0,
            -0.0,
            1.0,
            -1.5,
            0.1,
            1.0 / 3.0,
            std::f64::consts::PI,
            1e-300,
            5e-324,
            f64::MIN_POSITIVE,
            f64::MAX,
            f64::MIN,
            1e16,
            123_456_789.123_456_79,
            9.999999999999999e-6,
            f64::EPSILON,
            -2.2250738585072014e-308,
        ]
    }

    #[test]
    fn format_f64_round_trips_bitwise() {
        for v in tricky_values() {
            let text = format_f64(v);
            let back: f64 = text.parse().expect("parse");
            assert_eq!(back.to_bits(), v.to_bits(), "{v:?} -> {text}");
        }
        assert_eq!(format_f64(0.5), "0.5");
        assert_eq!(format_f64(1e-7), "1e-7");
        assert!(format_f64(f64::NAN).parse::<f64>().expect("nan").is_nan());
        assert_eq!(
            format_f64(f64::INFINITY).parse::<f64>().ok(),
            Some(f64::INFINITY)
        );
        assert_eq!(format_f64(f64::NEG_INFINITY), "-inf");
        assert_eq!(format_opt_f64(None), "");
        assert_eq!(format_opt_f64(Some(2.0)), "2");
    }

    #[test]
    fn csv_out_round_trip_with_csv_reader() {
        let dir = scratch_dir("csv-roundtrip");
        let path = dir.join("sub/values.csv");
        let values = tricky_values();
        let mut out = CsvOut::create(&path, &["i", "value", "maybe", "note"]).expect("create");
        for (i, v) in values.iter().enumerate() {
            let maybe = if i % 2 == 0 { Some(*v * 0.5) } else { None };
            out.row(&[
                Field::from(i),
                Field::from(*v),
                Field::from(maybe),
                Field::from("a, \"quoted\"\nnote"),
            ])
            .expect("row");
        }
        assert!(!path.exists(), "not visible before finish");
        assert_eq!(out.finish().expect("finish"), path);
        assert_eq!(dir_entries(&dir.join("sub")), vec!["values.csv"]);

        let mut reader = ::csv::Reader::from_path(&path).expect("open");
        let header = reader.headers().expect("headers").clone();
        assert_eq!(
            header.iter().collect::<Vec<_>>(),
            ["i", "value", "maybe", "note"]
        );
        let records: Vec<_> = reader.records().map(|r| r.expect("record")).collect();
        assert_eq!(records.len(), values.len());
        for (i, (record, v)) in records.iter().zip(&values).enumerate() {
            assert_eq!(record[0].parse::<usize>().expect("i"), i);
            let back: f64 = record[1].parse().expect("value");
            assert_eq!(back.to_bits(), v.to_bits());
            if i % 2 == 0 {
                let back: f64 = record[2].parse().expect("maybe");
                assert_eq!(back.to_bits(), (*v * 0.5).to_bits());
            } else {
                assert_eq!(&record[2], "");
            }
            assert_eq!(&record[3], "a, \"quoted\"\nnote");
        }
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn row_width_mismatch_is_an_error_and_nothing_is_published() {
        let dir = scratch_dir("csv-width");
        let path = dir.join("bad.csv");
        let mut out = CsvOut::create(&path, &["a", "b"]).expect("create");
        out.row(&[1.0, 2.0]).expect("ok row");
        let err = out.row(&[1.0]).expect_err("short row");
        assert!(
            matches!(
                err,
                ReportError::CsvRowWidth {
                    row: 1,
                    expected: 2,
                    found: 1,
                    ..
                }
            ),
            "{err}"
        );
        drop(out);
        assert!(dir_entries(&dir).is_empty());
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn write_csv_to_memory() {
        let mut buf = Vec::new();
        let rows = vec![vec![1.0, 0.25], vec![2.0, f64::NAN]];
        write_csv_to(&mut buf, &["t", "y"], &rows).expect("write");
        assert_eq!(
            String::from_utf8(buf).expect("utf8"),
            "t,y\n1,0.25\n2,NaN\n"
        );

        let mut buf = Vec::new();
        let err =
            write_csv_to(&mut buf, &["t", "y"], [vec!["only one".to_string()]]).expect_err("width");
        assert!(matches!(err, ReportError::CsvRowWidth { row: 0, .. }));
    }

    #[test]
    fn csv_table_save_and_write() {
        let dir = scratch_dir("csv-table");
        let mut table = CsvTable::new(&["name", "x"]);
        table.push_row(&[Field::from("a"), Field::from(0.1)]);
        table.push_row(&[Field::from("b"), Field::from(None::<f64>)]);
        let path = table.save(&dir.join("t.csv")).expect("save");
        assert_eq!(
            std::fs::read_to_string(&path).expect("read"),
            "name,x\na,0.1\nb,\n"
        );
        let mut buf = Vec::new();
        table.write_to(&mut buf).expect("write");
        assert_eq!(buf, std::fs::read(&path).expect("read"));
        std::fs::remove_dir_all(&dir).ok();
    }
}
