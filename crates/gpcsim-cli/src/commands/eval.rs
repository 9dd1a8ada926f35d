//! `gpcsim eval`: a saved surrogate's predictions at given points.

use anyhow::{Context as _, bail};
use clap::Args;
use gpcsim::surrogate::Surrogate;
use std::fmt::Write as _;
use std::path::PathBuf;

/// Predictions of a surrogate at the points of a CSV file. The input columns are found by
/// name (other columns are ignored, so a design.csv with its weight works); the output is a
/// CSV of the inputs followed by the predicted outputs, one row per point.
#[derive(Debug, Args)]
pub struct EvalArgs {
    /// A surrogate.json written by uq or fit.
    pub surrogate: PathBuf,
    /// CSV with a header naming (at least) the surrogate's inputs.
    #[arg(long)]
    pub at: PathBuf,
    /// Write the predictions here (atomically) instead of stdout.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// A numeric CSV table: its header and rows, read strictly (every cell a number).
pub struct Table {
    /// Column names.
    pub header: Vec<String>,
    /// Rows of numbers, each as long as the header.
    pub rows: Vec<Vec<f64>>,
    /// The 1-based line of the file each row came from.
    pub lines: Vec<usize>,
}

impl Table {
    /// Reads `path`; errors name the file, the line and the column.
    pub fn read(path: &std::path::Path) -> anyhow::Result<Table> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).with_context(|| format!("reading {file}"))?;
        Self::parse(&text, &file)
    }

    /// Parses CSV text; `file` names it in errors.
    pub fn parse(text: &str, file: &str) -> anyhow::Result<Table> {
        let clean = |c: &str| {
            let c = c.trim();
            c.strip_prefix('"')
                .and_then(|c| c.strip_suffix('"'))
                .unwrap_or(c)
                .to_string()
        };
        let mut lines = text
            .lines()
            .enumerate()
            .map(|(i, l)| (i + 1, l.trim_end_matches('\r')))
            .filter(|(_, l)| !l.trim().is_empty());
        let Some((_, header)) = lines.next() else {
            bail!("{file}: no header line (the file is empty)");
        };
        let header: Vec<String> = header
            .trim_start_matches('\u{feff}')
            .split(',')
            .map(clean)
            .collect();
        if let Some(j) = (0..header.len()).find(|&j| header[..j].contains(&header[j])) {
            bail!("{file}: column {:?} appears twice in the header", header[j]);
        }
        let mut rows = Vec::new();
        let mut numbers = Vec::new();
        for (line, text) in lines {
            let cells: Vec<String> = text.split(',').map(clean).collect();
            if cells.len() != header.len() {
                bail!(
                    "{file} line {line}: {} cells, the header has {}",
                    cells.len(),
                    header.len()
                );
            }
            let row = cells
                .iter()
                .zip(&header)
                .map(|(cell, column)| {
                    cell.parse::<f64>().map_err(|_| {
                        anyhow::anyhow!(
                            "{file} line {line}, column {column:?}: {cell:?} is not a number"
                        )
                    })
                })
                .collect::<anyhow::Result<Vec<f64>>>()?;
            rows.push(row);
            numbers.push(line);
        }
        if rows.is_empty() {
            bail!("{file}: no data rows below the header");
        }
        Ok(Table {
            header,
            rows,
            lines: numbers,
        })
    }

    /// The index of column `name`, or an error naming the file and the columns it has.
    pub fn column(&self, name: &str, file: &str, role: &str) -> anyhow::Result<usize> {
        self.header.iter().position(|h| h == name).with_context(|| {
            format!(
                "{file}: no column {name:?} ({role}); the columns are {}",
                self.header.join(", ")
            )
        })
    }

    /// The given columns as a row-major matrix.
    pub fn columns(&self, indices: &[usize]) -> Vec<f64> {
        self.rows
            .iter()
            .flat_map(|r| indices.iter().map(move |&j| r[j]))
            .collect()
    }
}

pub fn run(args: EvalArgs) -> anyhow::Result<()> {
    let s = Surrogate::load(&args.surrogate)?;
    let file = args.at.display().to_string();
    let table = Table::read(&args.at)?;
    let columns = s
        .inputs()
        .iter()
        .map(|i| table.column(&i.name, &file, "an input of the surrogate"))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let x = table.columns(&columns);
    let y = s.evaluate_many(&x).map_err(|e| match e {
        gpcsim::surrogate::SurrogateError::OutsideSupport {
            point,
            input,
            value,
            low,
            high,
        } => anyhow::anyhow!(
            "{file} line {}, column {input:?}: {value} is outside the support [{low}, {high}] of the input",
            table.lines[point]
        ),
        e => anyhow::anyhow!("{file}: {e}"),
    })?;
    let (d, k) = (columns.len(), s.outputs().len());
    let mut text = String::new();
    let names: Vec<&str> = s.inputs().iter().map(|i| i.name.as_str()).collect();
    let _ = writeln!(text, "{},{}", names.join(","), s.outputs().join(","));
    for i in 0..table.rows.len() {
        let values = x[i * d..(i + 1) * d].iter().chain(&y[i * k..(i + 1) * k]);
        let cells: Vec<String> = values.map(|v| format!("{v:?}")).collect();
        let _ = writeln!(text, "{}", cells.join(","));
    }
    match &args.out {
        Some(path) => gpcsim_report::atomic::write_atomic(path, text.as_bytes())
            .with_context(|| format!("writing {}", path.display()))?,
        None => crate::output::out!("{text}"),
    }
    Ok(())
}
