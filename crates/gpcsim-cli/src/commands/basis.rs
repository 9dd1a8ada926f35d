//! `gpcsim basis`: the multi-indices of a basis.

use clap::Args;
use gpcsim::basis::Truncation;

/// The multi-indices of a basis, one per line.
///
/// Multi-indices of a total-degree (or hyperbolic) basis, one per line, comma-separated, in the
/// library's order: graded by total degree, lexicographically descending within a degree. The
/// size C(dims + degree, degree) is checked before anything is built: above 200,000 terms it
/// refuses unless --force, and above 4 GiB of multi-indices even then.
#[derive(Debug, Args)]
pub struct BasisArgs {
    /// Number of dimensions (uncertain inputs), at least 1.
    #[arg(long, allow_negative_numbers = true, value_parser = crate::output::usize_at_least::<1>)]
    pub dims: usize,
    /// Largest total degree P (at most 1000).
    #[arg(long, allow_negative_numbers = true, value_parser = crate::output::usize_at_least::<0>)]
    pub degree: usize,
    /// q-norm of hyperbolic truncation, 0 < q <= 1 (1: total degree).
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub q: f64,
    /// Allow bases above 200,000 terms (up to 4 GiB of multi-indices).
    #[arg(long)]
    pub force: bool,
}

pub fn run(args: BasisArgs) -> anyhow::Result<()> {
    let truncation = if args.q == 1.0 {
        Truncation::TotalDegree
    } else {
        Truncation::Hyperbolic { q: args.q }
    };
    let basis = crate::output::limited_basis(args.dims, args.degree, truncation, args.force)?;
    print_multi_indices(&basis)
}

/// Writes the multi-indices as CSV lines without a string per entry (a forced basis may have
/// 10⁹ entries); ends quietly if the reader closed the pipe.
fn print_multi_indices(basis: &gpcsim::basis::Basis) -> anyhow::Result<()> {
    use std::io::Write;
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::with_capacity(1 << 16, stdout.lock());
    let mut line = Vec::with_capacity(8 * basis.dims());
    let result = (|| -> std::io::Result<()> {
        for alpha in basis.iter() {
            line.clear();
            for (d, &a) in alpha.iter().enumerate() {
                if d > 0 {
                    line.push(b',');
                }
                push_decimal(&mut line, a);
            }
            line.push(b'\n');
            out.write_all(&line)?;
        }
        out.flush()
    })();
    match result {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        other => Ok(other?),
    }
}

/// Appends the decimal digits of `a`.
fn push_decimal(line: &mut Vec<u8>, a: u16) {
    if a < 10 {
        line.push(b'0' + a as u8);
        return;
    }
    let mut digits = [0u8; 5];
    let mut n = a;
    let mut i = digits.len();
    while n > 0 {
        i -= 1;
        digits[i] = b'0' + (n % 10) as u8;
        n /= 10;
    }
    line.extend_from_slice(&digits[i..]);
}

#[cfg(test)]
mod tests {
    #[test]
    fn decimals_are_written_like_display() {
        for a in [0u16, 7, 10, 99, 100, 1000, 65535] {
            let mut line = Vec::new();
            super::push_decimal(&mut line, a);
            assert_eq!(String::from_utf8(line).unwrap(), a.to_string());
        }
    }
}
