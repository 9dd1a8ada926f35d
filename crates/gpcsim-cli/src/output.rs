//! Terminal and stdout helpers.

/// `println!` that ends quietly when stdout is closed (e.g. piped into `head`) instead of
/// panicking; a human-readable summary has nothing left to say to a closed pipe.
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($arg)*);
    }};
}

/// `print!` with the same behaviour as [`outln!`].
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = write!(std::io::stdout(), $($arg)*);
    }};
}

pub(crate) use {out, outln};

use std::io::Write;

/// Folds a multi-line message into one line (clap's usage hints are dropped).
pub fn one_line(message: &str) -> String {
    message
        .lines()
        .map(str::trim)
        .filter(|l| {
            !l.is_empty() && !l.starts_with("Usage:") && !l.starts_with("For more information")
        })
        .collect::<Vec<_>>()
        .join(" ")
}

/// Writes CSV rows to stdout, ending quietly if the reader closed the pipe.
pub fn print_csv(
    header: &[&str],
    rows: impl IntoIterator<Item = Vec<String>>,
) -> anyhow::Result<()> {
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::new(stdout.lock());
    let result = (|| -> std::io::Result<()> {
        if !header.is_empty() {
            writeln!(out, "{}", header.join(","))?;
        }
        for row in rows {
            writeln!(out, "{}", row.join(","))?;
        }
        out.flush()
    })();
    match result {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        other => Ok(other?),
    }
}

/// A size-limited basis: `Basis::DEFAULT_LIMIT` terms unless `force`, with the hint in the error.
pub fn limited_basis(
    dims: usize,
    degree: usize,
    truncation: gpcsim::basis::Truncation,
    force: bool,
) -> anyhow::Result<gpcsim::basis::Basis> {
    let limit = if force {
        usize::MAX
    } else {
        gpcsim::basis::Basis::DEFAULT_LIMIT
    };
    gpcsim::basis::Basis::with_limit(dims, degree, truncation, limit)
        .map_err(|e| force_hint(e, force))
}

/// Appends "pass --force" to a size error unless it was already forced.
pub fn force_hint(e: impl std::fmt::Display, force: bool) -> anyhow::Error {
    if force {
        anyhow::anyhow!("{e}")
    } else {
        anyhow::anyhow!("{e} (pass --force to lift the limit)")
    }
}
