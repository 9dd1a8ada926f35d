//! What can go wrong when a black box runs a batch.

use super::show_rows;

/// Why one run of the command on one batch failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum BatchError {
    /// The shell could not find the command (exit status 127).
    #[error("command not found (exit status 127){}", tail(stderr))]
    NotFound {
        /// The last lines of stderr.
        stderr: Vec<String>,
    },
    /// The command exited with a non-zero status, or was killed by a signal.
    #[error("the command {status}{}", tail(stderr))]
    Failed {
        /// `exited with status 3` or `was killed by signal 9`.
        status: String,
        /// The last lines of stderr.
        stderr: Vec<String>,
    },
    /// The command ran longer than the timeout and was killed.
    #[error("the command ran longer than the timeout of {seconds} s and was killed")]
    Timeout {
        /// The timeout.
        seconds: f64,
    },
    /// The command could not be started (not the shell's "not found": `sh` itself failed).
    #[error("could not run the command: {message}")]
    Spawn {
        /// The operating system's message.
        message: String,
    },
    /// stdout had no header line.
    #[error("the command wrote nothing on stdout (expected a header of output names)")]
    NoHeader,
    /// An output name is empty, repeated or an input's name.
    #[error("output header {header:?}: {problem}")]
    BadHeader {
        /// The header line.
        header: String,
        /// What is wrong with it.
        problem: String,
    },
    /// The output names differ from those of earlier batches.
    #[error("output header {found:?} differs from the earlier batches' {expected:?}")]
    HeaderChanged {
        /// The names of the earlier batches.
        expected: Vec<String>,
        /// The names of this batch.
        found: Vec<String>,
    },
    /// The number of output rows is not the number of input rows.
    #[error("the command wrote {found} output rows for {expected} input rows")]
    RowCount {
        /// Input rows.
        expected: usize,
        /// Output rows.
        found: usize,
    },
    /// A row has the wrong number of cells.
    #[error("output line {line} has {found} columns, the header {expected}")]
    ColumnCount {
        /// 1-based line of stdout.
        line: usize,
        /// Columns of the header.
        expected: usize,
        /// Columns of the line.
        found: usize,
    },
    /// A cell is not a number.
    #[error("output line {line}, column {column:?}: {cell:?} is not a number")]
    NonNumeric {
        /// 1-based line of stdout.
        line: usize,
        /// The column's output name.
        column: String,
        /// The cell's text.
        cell: String,
    },
}

fn tail(stderr: &[String]) -> String {
    if stderr.is_empty() {
        String::new()
    } else {
        format!("; stderr ends: {}", stderr.join(" | "))
    }
}

/// A batch that failed twice (the run and its retry), with the rows it held.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("batch {batch} ({}) failed {}: {error}", show_rows(rows), times(*attempts))]
pub struct BlackBoxError {
    /// 0-based batch number.
    pub batch: usize,
    /// The design rows of the batch (0-based).
    pub rows: Vec<usize>,
    /// How many times it was run.
    pub attempts: usize,
    /// The last attempt's error.
    pub error: BatchError,
}

fn times(n: usize) -> String {
    match n {
        1 => "once".to_string(),
        2 => "twice (retried once)".to_string(),
        n => format!("{n} times"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_name_the_batch_rows_and_cause() {
        let e = BlackBoxError {
            batch: 2,
            rows: vec![20, 21, 22],
            attempts: 2,
            error: BatchError::Failed {
                status: "exited with status 3".into(),
                stderr: vec!["bad input".into()],
            },
        };
        assert_eq!(
            e.to_string(),
            "batch 2 (rows 20-22) failed twice (retried once): the command exited with status 3; \
             stderr ends: bad input"
        );
    }
}
