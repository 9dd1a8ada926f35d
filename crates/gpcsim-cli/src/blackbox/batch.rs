//! One batch: the rows written to the command, its output read and checked, one retry.

use super::process::run_command;
use super::protocol::{input_csv, parse_output_csv};
use super::{BatchError, BlackBoxError, show_rows};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

/// Runs per batch before its error is reported: the run and one retry.
pub const ATTEMPTS: usize = 2;

/// A black-box model: a command line and the names of the inputs it reads.
#[derive(Debug, Clone)]
pub struct BlackBox {
    /// The command line, run by `sh -c`.
    pub command: String,
    /// The input names, the header of what the command reads.
    pub inputs: Vec<String>,
    /// The longest a run may take, if limited.
    pub timeout: Option<Duration>,
}

/// A batch that ran.
#[derive(Debug, Clone)]
pub struct BatchOutput {
    /// The output names.
    pub names: Vec<String>,
    /// `rows × names.len()` values, row-major; NaN where the command gave NaN.
    pub values: Vec<f64>,
    /// How many runs it took (1, or 2 after a retry).
    pub attempts: usize,
    /// The successful run's time, from the spawn to the exit.
    pub run_time: Duration,
    /// Time spent on the batch here beyond the successful run: writing the input CSV,
    /// starting the process, reading and checking the output (failed attempts excluded).
    pub overhead: Duration,
}

impl BlackBox {
    /// Runs the command once on `rows` of `points` (row-major, one value per input a row);
    /// `names` pins the output names once a batch has given them (the first sets them).
    pub fn run_once(
        &self,
        points: &[f64],
        rows: &[usize],
        names: &OnceLock<Vec<String>>,
    ) -> Result<(Vec<String>, Vec<f64>, Duration, Duration), BatchError> {
        let start = Instant::now();
        let stdin = input_csv(&self.inputs, points, rows);
        let out = run_command(&self.command, &stdin, self.timeout)?;
        let (found, values) = parse_output_csv(
            &out.stdout,
            rows.len(),
            &self.inputs,
            names.get().map(|v| &v[..]),
        )?;
        // Another batch may have set the names meanwhile: compare with the winner.
        let pinned = names.get_or_init(|| found.clone());
        if *pinned != found {
            return Err(BatchError::HeaderChanged {
                expected: pinned.clone(),
                found,
            });
        }
        let total = start.elapsed();
        Ok((
            found,
            values,
            out.run_time,
            total.saturating_sub(out.run_time),
        ))
    }

    /// Runs batch number `batch` (its `rows`), once more if the first run fails; a retry is
    /// announced on stderr.
    pub fn run_batch(
        &self,
        batch: usize,
        points: &[f64],
        rows: &[usize],
        names: &OnceLock<Vec<String>>,
    ) -> Result<BatchOutput, BlackBoxError> {
        let mut attempt = 0;
        loop {
            attempt += 1;
            match self.run_once(points, rows, names) {
                Ok((names, values, run_time, overhead)) => {
                    return Ok(BatchOutput {
                        names,
                        values,
                        attempts: attempt,
                        run_time,
                        overhead,
                    });
                }
                Err(error) if attempt >= ATTEMPTS => {
                    return Err(BlackBoxError {
                        batch,
                        rows: rows.to_vec(),
                        attempts: attempt,
                        error,
                    });
                }
                Err(error) => {
                    eprintln!(
                        "warning: batch {batch} ({}) failed, running it once more: {error}",
                        show_rows(rows)
                    );
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn black_box(command: &str) -> BlackBox {
        BlackBox {
            command: command.to_string(),
            inputs: vec!["a".into(), "b".into()],
            timeout: Some(Duration::from_secs(20)),
        }
    }

    #[test]
    fn a_batch_maps_its_rows_in_order() {
        let points = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        let sum = black_box("awk -F, 'NR==1{print \"s\"} NR>1{print $1+$2}'");
        let names = OnceLock::new();
        let out = sum.run_batch(0, &points, &[2, 0], &names).unwrap();
        assert_eq!(out.names, ["s"]);
        assert_eq!(out.values, [11.0, 3.0]);
        assert_eq!(out.attempts, 1);
        let other = black_box("awk 'NR==1{print \"t\"} NR>1{print 0}'");
        let e = other.run_batch(1, &points, &[1], &names).unwrap_err();
        assert!(matches!(e.error, BatchError::HeaderChanged { .. }), "{e}");
        assert_eq!(e.attempts, ATTEMPTS);
    }

    #[test]
    fn a_batch_that_fails_once_is_retried() {
        let dir = std::env::temp_dir().join(format!("gpcsim-batch-retry-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let marker = dir.join("marker");
        let flaky = black_box(&format!(
            "if [ -e '{m}' ]; then echo y; echo 1; else touch '{m}'; exit 1; fi",
            m = marker.display()
        ));
        let out = flaky
            .run_batch(0, &[0.0, 0.0], &[0], &OnceLock::new())
            .unwrap();
        assert_eq!(out.attempts, 2);
        assert_eq!(out.values, [1.0]);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
