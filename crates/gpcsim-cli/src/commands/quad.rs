//! `gpcsim quad`: a Gauss rule as CSV.

use anyhow::{Context, bail};
use clap::{Args, ValueEnum};
use gpcsim::family::Family;
use gpcsim::quadrature::GaussRule;

/// Gauss rule of an Askey family, as `node,weight` CSV on stdout.
///
/// Weights sum to 1 over the family's probability measure: N(0,1) for hermite (probabilists'),
/// U(-1,1) for legendre, Gamma(alpha+1, 1) for laguerre (weight x^alpha e^-x on [0, inf)), and the
/// Beta measure on [-1, 1] with weight (1-x)^alpha (1+x)^beta for jacobi.
#[derive(Debug, Args)]
pub struct QuadArgs {
    /// Polynomial family (its measure is the rule's).
    #[arg(long, value_enum)]
    pub family: FamilyName,
    /// Number of points N (the rule is exact to degree 2N-1).
    #[arg(long)]
    pub points: usize,
    #[command(flatten)]
    pub parameters: FamilyParameters,
    /// Allow more than 10,000 points (the solver is O(N^2)).
    #[arg(long)]
    pub force: bool,
}

/// The parameters of the Laguerre and Jacobi families.
#[derive(Debug, Clone, Copy, Args)]
pub struct FamilyParameters {
    /// Laguerre alpha, or Jacobi exponent of (1-x); > -1.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub alpha: f64,
    /// Jacobi exponent of (1+x); > -1.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub beta: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum FamilyName {
    Hermite,
    Legendre,
    Laguerre,
    Jacobi,
}

impl FamilyName {
    pub fn family(self, parameters: FamilyParameters) -> anyhow::Result<Family> {
        let FamilyParameters { alpha, beta } = parameters;
        Ok(match self {
            FamilyName::Hermite => Family::Hermite,
            FamilyName::Legendre => Family::Legendre,
            FamilyName::Laguerre => Family::laguerre(alpha)?,
            FamilyName::Jacobi => Family::jacobi(alpha, beta)?,
        })
    }
}

/// Largest rule without `--force`.
pub const MAX_POINTS: usize = 10_000;

pub fn run(args: QuadArgs) -> anyhow::Result<()> {
    if args.points == 0 {
        bail!("--points must be at least 1");
    }
    if args.points > MAX_POINTS && !args.force {
        bail!(
            "--points {} is above {MAX_POINTS} (the eigen-solver is O(N^2)); pass --force to compute it anyway",
            args.points
        );
    }
    let family = args.family.family(args.parameters)?;
    let rule = GaussRule::new(family, args.points)
        .with_context(|| format!("{} rule of {} points", family.name(), args.points))?;
    crate::output::print_csv(
        &["node", "weight"],
        rule.nodes
            .iter()
            .zip(&rule.weights)
            .map(|(x, w)| vec![format!("{x:e}"), format!("{w:e}")]),
    )
}
