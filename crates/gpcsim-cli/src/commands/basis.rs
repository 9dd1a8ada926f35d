//! `gpcsim basis`: the multi-indices of a basis.

use anyhow::bail;
use clap::Args;
use gpcsim::basis::{Truncation, total_degree_size};

/// The multi-indices of a basis, one per line.
///
/// Multi-indices of a total-degree (or hyperbolic) basis, one per line, comma-separated, in the
/// library's order: graded by total degree, lexicographically descending within a degree.
#[derive(Debug, Args)]
pub struct BasisArgs {
    /// Number of dimensions (uncertain inputs).
    #[arg(long)]
    pub dims: usize,
    /// Largest total degree P.
    #[arg(long)]
    pub degree: usize,
    /// q-norm of hyperbolic truncation, 0 < q <= 1 (1: total degree).
    #[arg(long, default_value_t = 1.0)]
    pub q: f64,
    /// Allow bases above 200,000 terms.
    #[arg(long)]
    pub force: bool,
}

pub fn run(args: BasisArgs) -> anyhow::Result<()> {
    if args.dims == 0 {
        bail!("--dims must be at least 1");
    }
    let truncation = if args.q == 1.0 {
        Truncation::TotalDegree
    } else {
        Truncation::Hyperbolic { q: args.q }
    };
    let size = total_degree_size(args.dims, args.degree);
    if size > u32::MAX as u128 {
        bail!(
            "a basis of {} dimensions and degree {} has {size} terms: too large to enumerate",
            args.dims,
            args.degree
        );
    }
    let basis = crate::output::limited_basis(args.dims, args.degree, truncation, args.force)?;
    crate::output::print_csv(
        &[],
        basis
            .iter()
            .map(|alpha| alpha.iter().map(|a| a.to_string()).collect()),
    )
}
