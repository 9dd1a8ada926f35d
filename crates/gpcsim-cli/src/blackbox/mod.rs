//! Running a black-box model: an external command that maps rows of inputs to rows of outputs.
//!
//! # The protocol
//!
//! The command line is run by `sh -c COMMAND` (so pipes, redirections and quoting work as in a
//! shell), once per batch of design rows, with the working directory of `gpcsim`. It reads CSV on
//! stdin and writes CSV on stdout:
//!
//! ```text
//! stdin:  x1,x2,x3                        stdout: y,z
//!         0.5,-1.25,3.0                           1.75,0.2
//!         ...  (one row per point)                ...  (one row per input row, same order)
//! ```
//!
//! * The input header holds the input names in the inputs file's order; the values are written
//!   with Rust's shortest round-trip formatting (`{:?}`), so they parse back to the same f64.
//! * The output header names the outputs (non-empty, distinct, not an input's name); every
//!   batch must give the same names in the same order. Values parse as f64; `nan`/`NaN`
//!   (and infinities) mark a failed evaluation of that row: it is kept, reported and left out
//!   of the fit. Cells are separated by commas; spaces around them and blank lines at the end
//!   are ignored.
//! * Exit status 0 means success. Status 127 (the shell's "command not found"), any other
//!   non-zero status (reported with the last lines of stderr), a wrong number of rows or of
//!   columns, a cell that is not a number and a run longer than the timeout (the command's
//!   whole process group is killed) are errors naming the batch and its rows. A batch that
//!   fails is run once more before the error is reported.
//! * Batches run `jobs` at a time, each in its own process group.
//!
//! The modules: [`protocol`] writes and reads the CSV, [`process`] runs one command with a
//! timeout, [`batch`] runs one batch (with its retry), [`schedule`] runs many in parallel,
//! [`journal`] keeps `evaluations.csv` for resuming.

pub mod batch;
pub mod error;
pub mod journal;
pub mod process;
pub mod protocol;
pub mod schedule;

pub use batch::BlackBox;
pub use error::{BatchError, BlackBoxError};
pub use schedule::{Completed, run_batches};

/// Lines of a failing command's stderr kept for its error message.
pub const STDERR_TAIL_LINES: usize = 5;

/// Longest stderr line kept (characters), so that one runaway line cannot flood the message.
pub const STDERR_LINE_CHARS: usize = 300;

/// The rows of a batch for messages: `row 3`, `rows 20-29`, `rows 3, 7-9`.
pub fn show_rows(rows: &[usize]) -> String {
    let mut ranges: Vec<(usize, usize)> = Vec::new();
    for &r in rows {
        match ranges.last_mut() {
            Some((_, end)) if *end + 1 == r => *end = r,
            _ => ranges.push((r, r)),
        }
    }
    let parts: Vec<String> = ranges
        .iter()
        .map(|&(a, b)| {
            if a == b {
                a.to_string()
            } else {
                format!("{a}-{b}")
            }
        })
        .collect();
    let word = if rows.len() == 1 { "row" } else { "rows" };
    format!("{word} {}", parts.join(", "))
}

#[cfg(test)]
mod tests {
    use super::show_rows;

    #[test]
    fn rows_are_shown_as_ranges() {
        assert_eq!(show_rows(&[3]), "row 3");
        assert_eq!(show_rows(&[20, 21, 22]), "rows 20-22");
        assert_eq!(show_rows(&[3, 7, 8, 9, 12]), "rows 3, 7-9, 12");
    }
}
