//! `evaluations.csv`: every completed batch appended as it completes, read back to resume.
//!
//! ```text
//! row,x1,x2,x3,y          the design row (0-based), its inputs, the command's outputs
//! 0,0.5,-1.25,3.0,1.75
//! 7,...                   batches complete in any order, so rows do too
//! ```
//!
//! The header is written with the first completed batch (it needs the output names). Each
//! batch is one `write` of whole lines, then flushed, so a killed run leaves complete lines
//! and at most one partial last line; reading drops that line (and cuts it from the file).
//! Reading refuses a file whose header or rows do not belong to the design being run
//! (another inputs file, another design), and a row given twice: resuming must never mix runs.
//!
//! An adaptive design grows while it runs ([`Journal::open_growing`]): rows read back wait
//! until the design has that many points ([`Journal::extend`]), and are checked then.

use super::schedule::Completed;
use anyhow::{Context as _, bail};
use std::fmt::Write as _;
use std::fs::{File, OpenOptions};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

/// The name of the file in the output directory.
pub const EVALUATIONS_FILE: &str = "evaluations.csv";

/// The name of the design row column.
pub const ROW_COLUMN: &str = "row";

/// The evaluations of one design, as far as they are done.
pub struct Journal {
    path: PathBuf,
    file: File,
    inputs: Vec<String>,
    outputs: Option<Vec<String>>,
    /// Per design row, its outputs once evaluated.
    done: Vec<Option<Vec<f64>>>,
    /// A growing design's rows read back beyond its points so far: (line, inputs, outputs).
    waiting: std::collections::BTreeMap<usize, (usize, Vec<f64>, Vec<f64>)>,
    /// Whether the design grows (rows beyond its points wait instead of being refused).
    growing: bool,
}

impl Journal {
    /// Opens (or creates) the journal at `path` for the design `points` (N × `inputs.len()`),
    /// reading the rows an earlier run completed.
    pub fn open(path: &Path, inputs: &[String], points: &[f64]) -> anyhow::Result<Journal> {
        let n = points.len() / inputs.len().max(1);
        let mut journal = Self::create(path, inputs, n, false)?;
        journal.load(points)?;
        Ok(journal)
    }

    /// Opens (or creates) the journal of a design that grows while it runs (an adaptive
    /// grid): rows read back are checked against the design's points once
    /// [`Journal::extend`] has given them.
    pub fn open_growing(path: &Path, inputs: &[String]) -> anyhow::Result<Journal> {
        let mut journal = Self::create(path, inputs, 0, true)?;
        journal.load(&[])?;
        Ok(journal)
    }

    /// The journal file opened for reading and appending, with `rows` design rows not done.
    fn create(
        path: &Path,
        inputs: &[String],
        rows: usize,
        growing: bool,
    ) -> anyhow::Result<Journal> {
        Ok(Journal {
            path: path.to_path_buf(),
            file: OpenOptions::new()
                .read(true)
                .append(true)
                .create(true)
                .open(path)
                .with_context(|| format!("opening {}", path.display()))?,
            inputs: inputs.to_vec(),
            outputs: None,
            done: vec![None; rows],
            waiting: std::collections::BTreeMap::new(),
            growing,
        })
    }

    /// The design now has `points` (all of them, N × d, the earlier ones unchanged): rows
    /// read back for the new ones are checked and count as done.
    pub fn extend(&mut self, points: &[f64]) -> anyhow::Result<()> {
        let d = self.inputs.len();
        let n = points.len() / d.max(1);
        if n > self.done.len() {
            self.done.resize(n, None);
        }
        let ready: Vec<usize> = self.waiting.range(..n).map(|(&r, _)| r).collect();
        for row in ready {
            let (line, inputs, outputs) = self.waiting.remove(&row).unwrap_or_default();
            self.place(row, line, &inputs, outputs, points)?;
        }
        Ok(())
    }

    /// Rows read back that no point of the design has reached (yet).
    pub fn waiting(&self) -> usize {
        self.waiting.len()
    }

    /// The outputs of design row `row`, once evaluated.
    pub fn row(&self, row: usize) -> Option<&[f64]> {
        self.done.get(row)?.as_deref()
    }

    fn place(
        &mut self,
        row: usize,
        line: usize,
        inputs: &[f64],
        outputs: Vec<f64>,
        points: &[f64],
    ) -> anyhow::Result<()> {
        let d = self.inputs.len();
        let file = self.path.display();
        let design = &points[row * d..(row + 1) * d];
        if inputs
            .iter()
            .zip(design)
            .any(|(a, b)| a.to_bits() != b.to_bits())
        {
            bail!(
                "{file} line {line}: the inputs of row {row} differ from the design's: the file \
                 belongs to another design (use another --out directory, or delete the file to start over)"
            );
        }
        if self.done[row].is_some() {
            bail!("{file} line {line}: row {row} appears twice");
        }
        self.done[row] = Some(outputs);
        Ok(())
    }

    /// Reads the file, cutting a partial last line.
    fn load(&mut self, points: &[f64]) -> anyhow::Result<()> {
        let path = self.path.clone();
        let mut text = String::new();
        self.file
            .read_to_string(&mut text)
            .with_context(|| format!("reading {}", path.display()))?;
        let complete = text.rfind('\n').map_or(0, |i| i + 1);
        if complete < text.len() {
            // A line cut by a kill: its batch is run again.
            self.file
                .set_len(complete as u64)
                .with_context(|| format!("cutting the partial last line of {}", path.display()))?;
        }
        self.read(&text[..complete], points)
    }

    fn read(&mut self, text: &str, points: &[f64]) -> anyhow::Result<()> {
        let d = self.inputs.len();
        let file = self.path.display().to_string();
        let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l));
        let Some((_, header)) = lines.next() else {
            return Ok(());
        };
        let columns: Vec<&str> = header.split(',').collect();
        if columns.len() < d + 2
            || columns[0] != ROW_COLUMN
            || columns[1..=d] != self.inputs.iter().map(String::as_str).collect::<Vec<_>>()[..]
        {
            bail!(
                "{file}: header {header:?} is not \"{ROW_COLUMN},{},<outputs>\": the file belongs \
                 to another inputs file (use another --out directory, or delete the file to start over)",
                self.inputs.join(",")
            );
        }
        let outputs: Vec<String> = columns[d + 1..].iter().map(|s| s.to_string()).collect();
        let k = outputs.len();
        self.outputs = Some(outputs);
        for (line, text) in lines {
            let cells: Vec<&str> = text.split(',').collect();
            if cells.len() != 1 + d + k {
                bail!(
                    "{file} line {line}: {} columns, the header has {}",
                    cells.len(),
                    1 + d + k
                );
            }
            let growing = self.growing;
            let row: usize = cells[0]
                .parse()
                .ok()
                .filter(|&r| growing || r < self.done.len())
                .with_context(|| {
                    format!(
                        "{file} line {line}: {:?} is not a row of the design (0 to {})",
                        cells[0],
                        self.done.len().saturating_sub(1)
                    )
                })?;
            let mut numbers: Vec<f64> = Vec::with_capacity(d + k);
            for (j, cell) in cells[1..].iter().enumerate() {
                let v: f64 = cell.parse().with_context(|| {
                    format!(
                        "{file} line {line}, column {:?}: {cell:?} is not a number",
                        columns[j + 1]
                    )
                })?;
                numbers.push(v);
            }
            let outputs = numbers.split_off(d);
            if row < self.done.len() {
                self.place(row, line, &numbers, outputs, points)?;
            } else if self.waiting.insert(row, (line, numbers, outputs)).is_some() {
                bail!("{file} line {line}: row {row} appears twice");
            }
        }
        Ok(())
    }

    /// The output names, once a batch has completed (in this run or an earlier one).
    pub fn outputs(&self) -> Option<&[String]> {
        self.outputs.as_deref()
    }

    /// The design rows not yet evaluated, in order.
    pub fn pending(&self) -> Vec<usize> {
        (0..self.done.len())
            .filter(|&r| self.done[r].is_none())
            .collect()
    }

    /// How many rows are evaluated.
    pub fn completed(&self) -> usize {
        self.done.iter().filter(|r| r.is_some()).count()
    }

    /// Appends a completed batch (the header first, if not written yet) and flushes it.
    pub fn record(&mut self, batch: &Completed, points: &[f64]) -> anyhow::Result<()> {
        let d = self.inputs.len();
        let k = batch.names.len();
        let mut text = String::new();
        match &self.outputs {
            None => {
                let _ = writeln!(
                    text,
                    "{ROW_COLUMN},{},{}",
                    self.inputs.join(","),
                    batch.names.join(",")
                );
                self.outputs = Some(batch.names.clone());
            }
            Some(names) if *names != batch.names => bail!(
                "batch {}: output names {:?} differ from {:?} in {}",
                batch.batch,
                batch.names,
                names,
                self.path.display()
            ),
            Some(_) => {}
        }
        for (i, &row) in batch.rows.iter().enumerate() {
            let _ = write!(text, "{row}");
            for v in points[row * d..(row + 1) * d]
                .iter()
                .chain(&batch.values[i * k..(i + 1) * k])
            {
                let _ = write!(text, ",{v:?}");
            }
            text.push('\n');
            self.done[row] = Some(batch.values[i * k..(i + 1) * k].to_vec());
        }
        self.file
            .write_all(text.as_bytes())
            .and_then(|()| self.file.flush())
            .with_context(|| format!("appending to {}", self.path.display()))
    }

    /// All outputs, N × K row-major, once every row is evaluated.
    pub fn values(&self) -> Option<Vec<f64>> {
        let mut all = Vec::new();
        for row in &self.done {
            all.extend_from_slice(row.as_ref()?);
        }
        Some(all)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    fn completed(batch: usize, rows: Vec<usize>, values: Vec<f64>) -> Completed {
        Completed {
            batch,
            rows,
            names: vec!["y".into()],
            values,
            attempts: 1,
            run_time: Duration::ZERO,
            overhead: Duration::ZERO,
        }
    }

    #[test]
    fn a_journal_resumes_where_it_stopped() {
        let dir = std::env::temp_dir().join(format!("gpcsim-journal-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(EVALUATIONS_FILE);
        let inputs = vec!["a".to_string()];
        let points = [0.1, 0.2, 0.3, 0.4];
        let mut j = Journal::open(&path, &inputs, &points).unwrap();
        assert_eq!(j.pending(), [0, 1, 2, 3]);
        j.record(&completed(1, vec![2, 3], vec![f64::NAN, 4.0]), &points)
            .unwrap();
        drop(j);
        // A kill in the middle of a line: the partial line is dropped.
        let mut f = OpenOptions::new().append(true).open(&path).unwrap();
        f.write_all(b"0,0.1,").unwrap();
        drop(f);
        let mut j = Journal::open(&path, &inputs, &points).unwrap();
        assert_eq!(j.pending(), [0, 1]);
        assert_eq!(j.outputs().unwrap(), ["y"]);
        j.record(&completed(0, vec![0, 1], vec![1.0, 2.0]), &points)
            .unwrap();
        let v = j.values().unwrap();
        assert_eq!(v[..2], [1.0, 2.0]);
        assert!(v[2].is_nan() && v[3] == 4.0);
        assert_eq!(
            std::fs::read_to_string(&path).unwrap(),
            "row,a,y\n2,0.3,NaN\n3,0.4,4.0\n0,0.1,1.0\n1,0.2,2.0\n"
        );
        // Another design, or another inputs file, is refused.
        let e = Journal::open(&path, &inputs, &[0.1, 0.2, 0.35, 0.4])
            .err()
            .unwrap();
        assert!(e.to_string().contains("row 2 differ"), "{e}");
        let e = Journal::open(&path, &["b".to_string()], &points)
            .err()
            .unwrap();
        assert!(e.to_string().contains("another inputs file"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
