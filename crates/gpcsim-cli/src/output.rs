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

/// An error and its causes as one message, `context: cause: cause`, each fact once: a cause
/// whose text the message already holds (errors that display their source) is left out.
pub fn chain_message(e: &anyhow::Error) -> String {
    let mut message = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if message.is_empty() {
            message = text;
        } else if !message.contains(&text) {
            message.push_str(": ");
            message.push_str(&text);
        }
    }
    message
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

/// Parses a whole number of at least `MIN` for clap (`value_parser = at_least::<1>`), so that
/// negative, fractional and oversized values get a clear message instead of a parse error, e.g.
/// `invalid value '-1' for '--dims <DIMS>': must be at least 1`.
pub fn at_least<const MIN: u64>(s: &str) -> Result<u64, String> {
    use std::num::IntErrorKind;
    let t = s.trim();
    match t.parse::<i128>() {
        Ok(v) if v < MIN as i128 => Err(format!("must be at least {MIN}")),
        Ok(v) if v > u64::MAX as i128 => Err(format!("must be at most {}", u64::MAX)),
        Ok(v) => Ok(v as u64),
        Err(e) => match e.kind() {
            IntErrorKind::PosOverflow => Err(format!("must be at most {}", u64::MAX)),
            IntErrorKind::NegOverflow => Err(format!("must be at least {MIN}")),
            _ => match t.parse::<f64>() {
                Ok(x) if !x.is_finite() => Err("expected a whole number".to_string()),
                Ok(x) if x < MIN as f64 => Err(format!("must be a whole number of at least {MIN}")),
                Ok(x) if x.fract() == 0.0 && x > u64::MAX as f64 => {
                    Err(format!("must be at most {}", u64::MAX))
                }
                Ok(_) => Err("must be a whole number (no fraction or exponent)".to_string()),
                Err(_) => Err("expected a whole number".to_string()),
            },
        },
    }
}

/// [`at_least`] as a `usize`.
pub fn usize_at_least<const MIN: u64>(s: &str) -> Result<usize, String> {
    let v = at_least::<MIN>(s)?;
    usize::try_from(v).map_err(|_| format!("must be at most {}", usize::MAX))
}

/// A basis of at most `Basis::DEFAULT_LIMIT` terms unless `force` (then up to the memory limit
/// `Basis::MAX_BYTES`), with the `--force` hint only where forcing would build it.
pub fn limited_basis(
    dims: usize,
    degree: usize,
    truncation: gpcsim::basis::Truncation,
    force: bool,
) -> anyhow::Result<gpcsim::basis::Basis> {
    use gpcsim::basis::{Basis, BasisError};
    let limit = if force {
        usize::MAX
    } else {
        Basis::DEFAULT_LIMIT
    };
    Basis::with_limit(dims, degree, truncation, limit).map_err(|e| match e {
        BasisError::TooLarge { .. }
            if Basis::bytes_for(dims, degree) <= Basis::MAX_BYTES as f64 =>
        {
            force_hint(e, !force)
        }
        BasisError::TooMuchMemory { .. } => hard_limit(e),
        e => e.into(),
    })
}

/// Appends "pass --force" to a size error where forcing would lift it.
pub fn force_hint(e: impl std::fmt::Display, helps: bool) -> anyhow::Error {
    if helps {
        anyhow::anyhow!("{e} (pass --force to lift the limit)")
    } else {
        anyhow::anyhow!("{e}")
    }
}

/// A size error of a command with `--force` that no forcing lifts, saying so.
pub fn hard_limit(e: impl std::fmt::Display) -> anyhow::Error {
    anyhow::anyhow!("{e} (not lifted by --force)")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn causes_already_in_the_message_are_not_repeated() {
        let io = std::io::Error::new(
            std::io::ErrorKind::NotFound,
            "Not a directory (os error 20)",
        );
        #[derive(Debug)]
        struct Shows(std::io::Error);
        impl std::fmt::Display for Shows {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                write!(f, "I/O error on /x: {}", self.0)
            }
        }
        impl std::error::Error for Shows {
            fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
                Some(&self.0)
            }
        }
        let e = anyhow::Error::new(Shows(io)).context("writing outputs");
        assert_eq!(
            chain_message(&e),
            "writing outputs: I/O error on /x: Not a directory (os error 20)"
        );
        let e = anyhow::anyhow!("inner").context("outer");
        assert_eq!(chain_message(&e), "outer: inner");
    }

    #[test]
    fn whole_numbers_are_judged_with_one_message() {
        assert_eq!(at_least::<1>("3"), Ok(3));
        assert_eq!(at_least::<0>(" 0 "), Ok(0));
        assert_eq!(at_least::<1>("-1"), Err("must be at least 1".to_string()));
        assert_eq!(at_least::<2>("1"), Err("must be at least 2".to_string()));
        assert_eq!(
            at_least::<1>("-99999999999999999999999999999999999999999"),
            Err("must be at least 1".to_string())
        );
        assert_eq!(
            at_least::<1>("99999999999999999999999999999999999999999"),
            Err("must be at most 18446744073709551615".to_string())
        );
        assert_eq!(
            at_least::<1>("18446744073709551616"),
            Err("must be at most 18446744073709551615".to_string())
        );
        assert_eq!(
            at_least::<1>("1e30"),
            Err("must be at most 18446744073709551615".to_string())
        );
        assert_eq!(
            at_least::<1>("2.5"),
            Err("must be a whole number (no fraction or exponent)".to_string())
        );
        assert_eq!(
            at_least::<1>("-0.5"),
            Err("must be a whole number of at least 1".to_string())
        );
        assert_eq!(
            at_least::<1>("x"),
            Err("expected a whole number".to_string())
        );
        assert_eq!(
            at_least::<1>("nan"),
            Err("expected a whole number".to_string())
        );
        assert_eq!(usize_at_least::<1>("7"), Ok(7));
    }
}
