//! `gpcsim quad`: a Gauss rule as CSV.

use anyhow::bail;
use clap::{Args, ValueEnum};
use gpcsim::family::{Family, show_parameter};
use gpcsim::quadrature::GaussRule;

/// Gauss rule of an Askey family, as `node,weight` CSV on stdout.
///
/// Weights sum to 1 over the family's probability measure: N(0,1) for hermite (probabilists'),
/// U(-1,1) for legendre, Gamma(alpha+1, 1) for laguerre (weight x^alpha e^-x on [0, inf)), and the
/// Beta measure on [-1, 1] with weight (1-x)^alpha (1+x)^beta for jacobi. At most 2000 points;
/// each rule is checked against its measure (weights sum to 1, mean and variance) before it is
/// printed.
#[derive(Debug, Args)]
pub struct QuadArgs {
    /// Polynomial family (its measure is the rule's).
    #[arg(long, value_enum)]
    pub family: FamilyName,
    /// Number of points N, 1 to 2000 (the rule is exact to degree 2N-1).
    #[arg(long, allow_negative_numbers = true, value_parser = crate::output::usize_at_least::<1>)]
    pub points: usize,
    #[command(flatten)]
    pub parameters: FamilyParameters,
}

/// The parameters of the Laguerre and Jacobi families.
#[derive(Debug, Clone, Copy, Args)]
pub struct FamilyParameters {
    /// Laguerre alpha in (-1, 1e6] (default 0), or Jacobi exponent of (1-x) in [-0.999999, 1000]
    /// (default 0); not for hermite and legendre.
    #[arg(long, allow_negative_numbers = true)]
    pub alpha: Option<f64>,
    /// Jacobi exponent of (1+x) in [-0.999999, 1000] (default 0); jacobi only.
    #[arg(long, allow_negative_numbers = true)]
    pub beta: Option<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum FamilyName {
    Hermite,
    Legendre,
    Laguerre,
    Jacobi,
}

impl FamilyName {
    fn name(self) -> &'static str {
        match self {
            FamilyName::Hermite => "hermite",
            FamilyName::Legendre => "legendre",
            FamilyName::Laguerre => "laguerre",
            FamilyName::Jacobi => "jacobi",
        }
    }

    /// The family with its parameters; refuses parameters that do not apply to it and values
    /// outside the range where its Gauss rules are accurate, naming the option.
    pub fn family(self, parameters: FamilyParameters) -> anyhow::Result<Family> {
        let name = self.name();
        if let Some(alpha) = parameters.alpha
            && matches!(self, FamilyName::Hermite | FamilyName::Legendre)
        {
            bail!(
                "--alpha does not apply to --family {name} (only to laguerre and jacobi), got {}",
                show_parameter(alpha)
            );
        }
        if let Some(beta) = parameters.beta
            && self != FamilyName::Jacobi
        {
            bail!(
                "--beta does not apply to --family {name} (only to jacobi), got {}",
                show_parameter(beta)
            );
        }
        let (alpha, beta) = (
            parameters.alpha.unwrap_or(0.0),
            parameters.beta.unwrap_or(0.0),
        );
        let outside = |option: &str, value: f64, range: String| {
            anyhow::anyhow!(
                "{option} must lie in {range} for --family {name} (outside it the Gauss rules lose accuracy), got {}",
                show_parameter(value)
            )
        };
        Ok(match self {
            FamilyName::Hermite => Family::Hermite,
            FamilyName::Legendre => Family::Legendre,
            FamilyName::Laguerre => Family::laguerre(alpha).map_err(|_| {
                outside(
                    "--alpha",
                    alpha,
                    format!("(-1, {}]", show_parameter(Family::MAX_LAGUERRE_ALPHA)),
                )
            })?,
            FamilyName::Jacobi => {
                let range = format!(
                    "[{}, {}]",
                    show_parameter(Family::MIN_JACOBI_PARAMETER),
                    show_parameter(Family::MAX_JACOBI_PARAMETER)
                );
                for (option, value) in [("--alpha", alpha), ("--beta", beta)] {
                    if Family::jacobi(value, 0.0).is_err() {
                        return Err(outside(option, value, range));
                    }
                }
                Family::jacobi(alpha, beta)?
            }
        })
    }
}

pub fn run(args: QuadArgs) -> anyhow::Result<()> {
    let family = args.family.family(args.parameters)?;
    let rule = GaussRule::new(family, args.points)?;
    crate::output::print_csv(
        &["node", "weight"],
        rule.nodes
            .iter()
            .zip(&rule.weights)
            .map(|(x, w)| vec![format!("{x:e}"), format!("{w:e}")]),
    )
}
