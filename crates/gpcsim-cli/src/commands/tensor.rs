//! `gpcsim tensor`: build a sparse Galerkin tensor and report its size and build time.

use anyhow::bail;
use clap::Args;
use gpcsim::basis::{Basis, Truncation};
use gpcsim::tensor::TensorBuilder;
use std::time::Instant;

use super::quad::{FamilyName, FamilyParameters};

/// Builds a sparse Galerkin tensor and reports its size and build time.
///
/// Builds <Phi_i Phi_j Phi_k> (order 3) or <Phi_i Phi_j Phi_k Phi_l> (order 4) over a total-degree
/// basis and prints `dims,degree,order,family,terms,nonzeros,build_seconds` as CSV. The size is
/// estimated first; above the limits (200,000 terms, 4 GiB of tensor) it refuses unless --force.
#[derive(Debug, Args)]
pub struct TensorArgs {
    #[arg(long)]
    pub dims: usize,
    #[arg(long)]
    pub degree: usize,
    /// Tensor order: 3 or 4 (any order >= 2 is accepted).
    #[arg(long, default_value_t = 3)]
    pub order: usize,
    /// Family of every dimension.
    #[arg(long, value_enum, default_value_t = FamilyName::Hermite)]
    pub family: FamilyName,
    #[command(flatten)]
    pub parameters: FamilyParameters,
    /// Lift the size limits.
    #[arg(long)]
    pub force: bool,
}

pub fn run(args: TensorArgs) -> anyhow::Result<()> {
    if args.dims == 0 {
        bail!("--dims must be at least 1");
    }
    if args.order < 2 {
        bail!("--order must be at least 2, got {}", args.order);
    }
    let family = args.family.family(args.parameters)?;
    let basis =
        crate::output::limited_basis(args.dims, args.degree, Truncation::TotalDegree, args.force)?;
    let families = vec![family; args.dims];
    let slots: Vec<&Basis> = (0..args.order).map(|_| &basis).collect();
    let started = Instant::now();
    let builder = TensorBuilder::new(&families, &slots)?;
    let byte_limit = if args.force {
        u64::MAX
    } else {
        TensorBuilder::DEFAULT_BYTE_LIMIT
    };
    let tensor = builder
        .build_with_limit(byte_limit)
        .map_err(|e| crate::output::force_hint(e, args.force))?;
    let seconds = started.elapsed().as_secs_f64();
    crate::output::print_csv(
        &[
            "dims",
            "degree",
            "order",
            "family",
            "terms",
            "nonzeros",
            "build_seconds",
        ],
        [vec![
            args.dims.to_string(),
            args.degree.to_string(),
            args.order.to_string(),
            family.name().to_string(),
            basis.len().to_string(),
            tensor.nnz().to_string(),
            format!("{seconds:.6}"),
        ]],
    )
}
