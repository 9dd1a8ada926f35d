//! `gpcsim tensor`: build a sparse Galerkin tensor and report its size and build time.

use clap::Args;
use gpcsim::basis::{Basis, Truncation, total_degree_count};
use gpcsim::tensor::{TensorBuilder, TensorError, TensorEstimate, TensorLimits};
use std::time::Instant;

use super::quad::{FamilyName, FamilyParameters};
use crate::output::{force_hint, hard_limit};

/// Builds a sparse Galerkin tensor and reports its size and build time.
///
/// Builds <Phi_i Phi_j Phi_k> (order 3) or <Phi_i Phi_j Phi_k Phi_l> (order 4), up to order 8,
/// over a total-degree basis and prints `dims,degree,order,family,terms,nonzeros,build_seconds`
/// as CSV. Sizes are estimated first: above 200,000 terms, 4 GiB of tensor or 10^9 enumeration
/// steps it refuses unless --force; above 64 GiB or 10^11 steps, and for 1-D factor tables above
/// 2^24 entries, even then.
#[derive(Debug, Args)]
pub struct TensorArgs {
    /// Number of dimensions, at least 1.
    #[arg(long, allow_negative_numbers = true, value_parser = crate::output::usize_at_least::<1>)]
    pub dims: usize,
    /// Total degree of the basis (at most 1000).
    #[arg(long, allow_negative_numbers = true, value_parser = crate::output::usize_at_least::<0>)]
    pub degree: usize,
    /// Tensor order: 2 to 8 (3 and 4 are the Galerkin products).
    #[arg(long, default_value_t = 3, allow_negative_numbers = true, value_parser = crate::output::usize_at_least::<2>)]
    pub order: usize,
    /// Family of every dimension.
    #[arg(long, value_enum, default_value_t = FamilyName::Hermite)]
    pub family: FamilyName,
    #[command(flatten)]
    pub parameters: FamilyParameters,
    /// Lift the size limits (200,000 terms, 4 GiB, 10^9 steps) up to 64 GiB and 10^11 steps.
    #[arg(long)]
    pub force: bool,
}

pub fn run(args: TensorArgs) -> anyhow::Result<()> {
    let family = args.family.family(args.parameters)?;
    let (dims, degree, order) = (args.dims, args.degree, args.order);
    // Everything that no --force lifts, in closed form, before anything is built: the order,
    // the basis's degree and memory, the 1-D factor tables, the enumeration work.
    if degree > Basis::MAX_DEGREE || Basis::bytes_for(dims, degree) > Basis::MAX_BYTES as f64 {
        // The basis refuses it with the reason, without allocating.
        crate::output::limited_basis(dims, degree, Truncation::TotalDegree, true)?;
    }
    TensorBuilder::check_tables(&vec![degree; order], 1).map_err(|e| match e {
        TensorError::TablesTooLarge { .. } => hard_limit(e),
        e => e.into(),
    })?;
    let terms = total_degree_count(dims, degree);
    let work = TensorBuilder::enumeration_work(dims, &vec![terms.to_f64(); order]);
    if work > TensorLimits::FORCED.work {
        return Err(hard_limit(TensorError::TooSlow {
            work,
            limit: TensorLimits::FORCED.work,
        }));
    }
    // The limits that --force lifts.
    if !args.force {
        let soft = if terms.exceeds(Basis::DEFAULT_LIMIT as u128) {
            Some(anyhow::Error::from(gpcsim::basis::BasisError::TooLarge {
                dims,
                degree,
                truncation: Truncation::TotalDegree,
                size: terms,
                limit: Basis::DEFAULT_LIMIT,
            }))
        } else if work > TensorLimits::DEFAULT.work {
            Some(
                TensorError::TooSlow {
                    work,
                    limit: TensorLimits::DEFAULT.work,
                }
                .into(),
            )
        } else {
            None
        };
        if let Some(error) = soft {
            // Hint at --force only where a forced build would run; otherwise say what stops it.
            return Err(match forced_check(&args, family) {
                Ok(()) => force_hint(error, true),
                Err(stop) => hard_limit(stop),
            });
        }
    }
    let basis = crate::output::limited_basis(dims, degree, Truncation::TotalDegree, args.force)?;
    let families = vec![family; dims];
    let slots: Vec<&Basis> = vec![&basis; order];
    let started = Instant::now();
    let builder = TensorBuilder::new(&families, &slots)?;
    let estimate = builder.estimate();
    let limits = if args.force {
        TensorLimits::FORCED
    } else {
        TensorLimits::DEFAULT
    };
    if let Err(e) = estimate.check(limits) {
        return Err(if estimate.check(TensorLimits::FORCED).is_ok() {
            force_hint(e, !args.force)
        } else {
            hard_limit(e)
        });
    }
    let tensor = builder.build();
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
            dims.to_string(),
            degree.to_string(),
            order.to_string(),
            family.name().to_string(),
            basis.len().to_string(),
            tensor.nnz().to_string(),
            format!("{seconds:.6}"),
        ]],
    )
}

/// Whether a forced build would pass the limits that remain under --force, judged from the
/// tensor's estimate; the error that would stop it otherwise. Only called once the closed-form
/// checks passed, so the basis is small enough to build quickly (at most about 3·10⁵ terms from
/// order 3 on).
fn forced_check(args: &TensorArgs, family: gpcsim::family::Family) -> Result<(), TensorError> {
    let (dims, degree, order) = (args.dims, args.degree, args.order);
    if order == 2 {
        // The identity: one nonzero per term, 12 bytes each plus 8 per row.
        let nnz = total_degree_count(dims, degree).to_f64();
        return TensorEstimate {
            nnz,
            bytes: 20.0 * nnz,
            work: 2.0 * nnz * dims as f64,
        }
        .check(TensorLimits::FORCED);
    }
    // Within the closed-form limits this basis builds (its memory was checked).
    let Ok(basis) = Basis::with_limit(dims, degree, Truncation::TotalDegree, usize::MAX) else {
        return Ok(());
    };
    let families = vec![family; dims];
    let slots: Vec<&Basis> = vec![&basis; order];
    TensorBuilder::new(&families, &slots)?
        .estimate()
        .check(TensorLimits::FORCED)
}
