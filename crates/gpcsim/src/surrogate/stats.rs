//! Statistics of a surrogate: moments, Sobol' indices, quantiles, exceedance probabilities and
//! a density, each with how far to trust it.
//!
//! **Mean and standard deviation** are exact from the coefficients: μ = c₀, σ² = Σ_{α≠0} c_α².
//!
//! **Skewness and kurtosis** (γ₁ = E[(y − μ)³]/σ³ and β₂ = E[(y − μ)⁴]/σ⁴, not the excess;
//! 3 for a normal output) are exact when the tensor Gauss rule that integrates (y − μ)⁴ exactly
//! is small: y has degree p_j in input j (the largest α_j of the basis), so (y − μ)⁴ has
//! degree 4 p_j, and the n_j-point rule with 2 n_j − 1 ≥ 4 p_j, n_j = 2 p_j + 1, integrates it
//! exactly. When Π n_j ≤ [`EXACT_MOMENT_NODES`] the moments are sums over that rule
//! ([`Moments::exact`] true, no standard errors). Otherwise they are estimated from the N
//! surrogate samples, with standard errors by batch means: the samples are split into
//! [`BATCHES`] consecutive batches, the statistic computed on each, and
//! SE = sd(batch values)/√B (a consistent estimate of the full-sample estimator's spread for
//! these smooth statistics; Law & Kelton, ch. 9). With σ = 0 both are NaN (undefined).
//!
//! **Sobol' indices** are exact from the coefficients ([`crate::pce::Sobol`]): first-order S_j,
//! total S_j^T and the second-order partial indices S_ij (terms depending on exactly inputs i
//! and j) as a d × d symmetric matrix with a zero diagonal.
//!
//! **Quantiles, exceedances, density** come from N i.i.d. surrogate samples
//! ([`Surrogate::sample`] with the request's seed): see [`super::quantile`] and [`super::kde`].
//! Their standard errors are sampling errors of the surrogate; the surrogate's own error
//! (its LOO or error estimate) comes on top.
//!
//! ```
//! use gpcsim::basis::Basis;
//! use gpcsim::distribution::Normal;
//! use gpcsim::pce::Pce;
//! use gpcsim::surrogate::{statistics, ErrorMeasures, NamedInput, StatsRequest, Surrogate,
//!                         SurrogateSource};
//! use std::sync::Arc;
//! // y = ξ² = 1 + √2 φ₂(ξ), ξ ~ N(0, 1): chi-squared with one degree of freedom.
//! let basis = Arc::new(Basis::total_degree(1, 2).unwrap());
//! let input = NamedInput::new("xi", Normal::new(0.0, 1.0).unwrap());
//! let pce = Pce::new(basis, vec![input.distribution.family()], 1,
//!                    vec![1.0, 0.0, 2f64.sqrt()]).unwrap();
//! let s = Surrogate::new(vec![input], vec!["y".into()], pce, SurrogateSource::Projection,
//!                        ErrorMeasures::default(), 3).unwrap();
//! let stats = statistics(&s, &StatsRequest::default()).unwrap();
//! let m = &stats.outputs[0].moments;
//! assert!(m.exact);
//! assert!((m.skewness - 8f64.sqrt()).abs() < 1e-12 && (m.kurtosis - 15.0).abs() < 1e-11);
//! ```
//!
//! ## Reference
//! B. Sudret, *Global sensitivity analysis using polynomial chaos expansions*, Reliab. Eng. Syst.
//! Saf. 93 (2008) 964–979; A. M. Law, W. D. Kelton, *Simulation Modeling and Analysis*, 3rd ed.,
//! McGraw-Hill 2000 (batch means).

use super::condition::Condition;
use super::{Surrogate, SurrogateError, kde, quantile};
use crate::basis::Count;
use crate::pce::{BasisEvaluator, Pce};
use crate::quadrature::{GaussRule, TensorRule};
use rayon::prelude::*;

/// Largest tensor rule (nodes) for exact skewness and kurtosis; beyond, they are sampled.
pub const EXACT_MOMENT_NODES: usize = 200_000;

/// Fewest surrogate samples [`statistics`] accepts: below, the quantile and KDE asymptotics
/// mean nothing.
pub const MIN_SAMPLES: usize = 100;

/// Batches for the batch-means standard errors of sampled skewness and kurtosis.
pub const BATCHES: usize = 20;

/// Nodes per parallel chunk of the exact moments; fixed so sums do not depend on threads.
const NODE_CHUNK: usize = 4096;

/// Mean, standard deviation, skewness and kurtosis of one output.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Moments {
    /// The mean `E[y]`, exact.
    pub mean: f64,
    /// The standard deviation `√Var[y]`, exact.
    pub std: f64,
    /// E[(y − μ)³]/σ³.
    pub skewness: f64,
    /// E[(y − μ)⁴]/σ⁴ (3 for a normal output).
    pub kurtosis: f64,
    /// Whether skewness and kurtosis are exact (from the coefficients by a Gauss rule) rather
    /// than sampled.
    pub exact: bool,
    /// Standard errors of (mean, std, skewness, kurtosis) when sampled (the first two are 0:
    /// always exact); `None` when exact.
    pub standard_errors: Option<[f64; 4]>,
}

/// One quantile estimate.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Quantile {
    /// The probability p.
    pub probability: f64,
    /// The estimated p-quantile.
    pub value: f64,
    /// Its asymptotic sampling standard error (see [`super::quantile`]).
    pub standard_error: f64,
}

/// One probability estimate from samples.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Probability {
    /// The fraction of samples for which the event holds.
    pub value: f64,
    /// Its binomial standard error (3/N, a 95 % bound, when no sample or every sample holds).
    pub standard_error: f64,
    /// Samples for which the event holds.
    pub events: usize,
    /// Samples in all.
    pub samples: usize,
    /// A caution when fewer than [`quantile::FEW_EVENTS`] samples lie on one side.
    pub note: Option<String>,
}

/// A kernel density estimate on a grid (see [`super::kde`]).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Density {
    /// Grid points.
    pub x: Vec<f64>,
    /// The estimate at each grid point.
    pub pdf: Vec<f64>,
    /// The kernel bandwidth h (Silverman's rule).
    pub bandwidth: f64,
}

/// What to compute beyond the moments and Sobol' indices.
#[derive(Debug, Clone, PartialEq)]
pub struct StatsRequest {
    /// Quantile probabilities, each in (0, 1).
    pub quantiles: Vec<f64>,
    /// Exceedance events.
    pub conditions: Vec<Condition>,
    /// Surrogate samples N (at least [`MIN_SAMPLES`]).
    pub samples: usize,
    /// Seed of the samples.
    pub seed: u64,
}

impl Default for StatsRequest {
    /// The 1 %, 50 % and 99 % quantiles, no conditions, 10⁵ samples, seed 0.
    fn default() -> Self {
        Self {
            quantiles: vec![0.01, 0.5, 0.99],
            conditions: Vec::new(),
            samples: 100_000,
            seed: 0,
        }
    }
}

/// The statistics of one output.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct OutputStatistics {
    /// The output's name.
    pub name: String,
    /// Its moments.
    pub moments: Moments,
    /// First-order Sobol' index of each input.
    pub first: Vec<f64>,
    /// Total Sobol' index of each input.
    pub total: Vec<f64>,
    /// Second-order partial indices S_ij, d × d, symmetric, zero diagonal.
    pub second: Vec<Vec<f64>>,
    /// The requested quantiles.
    pub quantiles: Vec<Quantile>,
    /// The density of the samples.
    pub density: Density,
}

/// Everything [`statistics`] computes.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SurrogateStatistics {
    /// One entry per output, in the surrogate's order.
    pub outputs: Vec<OutputStatistics>,
    /// The requested exceedance probabilities.
    pub exceedances: Vec<(Condition, Probability)>,
    /// Surrogate samples used.
    pub samples: usize,
    /// Their seed.
    pub seed: u64,
}

/// Checks the request against the surrogate's outputs: probabilities in (0, 1), known outputs,
/// enough samples.
pub(crate) fn check_request(
    outputs: &[String],
    request: &StatsRequest,
) -> Result<(), SurrogateError> {
    if let Some(&p) = request.quantiles.iter().find(|p| !(**p > 0.0 && **p < 1.0)) {
        return Err(SurrogateError::QuantileProbability { p });
    }
    for c in &request.conditions {
        if !outputs.contains(&c.output) {
            return Err(SurrogateError::UnknownOutput {
                name: c.output.clone(),
                available: outputs.join(", "),
            });
        }
    }
    if request.samples < MIN_SAMPLES {
        return Err(SurrogateError::TooFewSamples {
            got: request.samples,
            min: MIN_SAMPLES,
        });
    }
    Ok(())
}

/// All statistics of every output of `s` (see the [module documentation](self)).
///
/// # Errors
///
/// [`SurrogateError::QuantileProbability`] for a probability outside (0, 1);
/// [`SurrogateError::UnknownOutput`] for a condition on an output the surrogate lacks;
/// [`SurrogateError::TooFewSamples`] below [`MIN_SAMPLES`].
pub fn statistics(
    s: &Surrogate,
    request: &StatsRequest,
) -> Result<SurrogateStatistics, SurrogateError> {
    check_request(s.outputs(), request)?;
    let k = s.outputs().len();
    let n = request.samples;
    let y = s.sample(n, request.seed);
    let exact = exact_central_moments(s.pce());
    let d = s.inputs().len();
    let mut outputs = Vec::with_capacity(k);
    let mut columns = Vec::with_capacity(k);
    for (o, name) in s.outputs().iter().enumerate() {
        let mut column: Vec<f64> = (0..n).map(|i| y[i * k + o]).collect();
        let (mean, std) = (s.pce().mean(o), s.pce().std(o));
        let moments = match &exact {
            Some(central) => {
                let (m3, m4) = central[o];
                Moments {
                    mean,
                    std,
                    skewness: standardized(m3, std, 3),
                    kurtosis: standardized(m4, std, 4),
                    exact: true,
                    standard_errors: None,
                }
            }
            None => sampled_moments(&column, mean, std),
        };
        let sobol = s.pce().sobol(o);
        let (first, total) = sobol.first_and_total().into_iter().unzip();
        let second: Vec<Vec<f64>> = (0..d)
            .map(|i| {
                (0..d)
                    .map(|j| if i == j { 0.0 } else { sobol.partial(&[i, j]) })
                    .collect()
            })
            .collect();
        column.sort_by(f64::total_cmp);
        let density = kde::density(&column);
        let quantiles = request
            .quantiles
            .iter()
            .map(|&p| quantile::quantile(&column, p, density.bandwidth))
            .collect();
        outputs.push(OutputStatistics {
            name: name.clone(),
            moments,
            first,
            total,
            second,
            quantiles,
            density,
        });
        columns.push(column);
    }
    let exceedances = request
        .conditions
        .iter()
        .map(|c| {
            let o = s.output_index(&c.output).expect("checked above");
            (
                c.clone(),
                quantile::exceedance(columns[o].iter().copied(), c),
            )
        })
        .collect();
    Ok(SurrogateStatistics {
        outputs,
        exceedances,
        samples: n,
        seed: request.seed,
    })
}

fn standardized(central: f64, std: f64, power: i32) -> f64 {
    if std > 0.0 {
        central / std.powi(power)
    } else {
        f64::NAN
    }
}

/// The nodes per input of the Gauss rule that integrates (y − μ)⁴ exactly, and their product.
pub fn exact_moment_rule_size(pce: &Pce) -> (Vec<usize>, Count) {
    let basis = pce.basis();
    let mut degree = vec![0usize; basis.dims()];
    for alpha in basis.iter() {
        for (p, &a) in degree.iter_mut().zip(alpha) {
            *p = (*p).max(a as usize);
        }
    }
    let points: Vec<usize> = degree.iter().map(|&p| 2 * p + 1).collect();
    let total = points
        .iter()
        .fold(Count::new(1), |acc, &n| acc.times(Count::new(n as u128)));
    (points, total)
}

/// `(E[(y_o − μ_o)³], E[(y_o − μ_o)⁴])` of every output by the exact Gauss rule, or `None` when
/// the rule has more than [`EXACT_MOMENT_NODES`] nodes (or cannot be built).
pub fn exact_central_moments(pce: &Pce) -> Option<Vec<(f64, f64)>> {
    let (points, total) = exact_moment_rule_size(pce);
    if total.exceeds(EXACT_MOMENT_NODES as u128) {
        return None;
    }
    let rules = pce
        .families()
        .iter()
        .zip(&points)
        .map(|(&f, &n)| GaussRule::new(f, n))
        .collect::<Result<Vec<_>, _>>()
        .ok()?;
    let rule = TensorRule::with_limit(&rules, EXACT_MOMENT_NODES).ok()?;
    let k = pce.outputs();
    let m = pce.basis().len();
    let d = rule.dims;
    let means: Vec<f64> = (0..k).map(|o| pce.mean(o)).collect();
    let partial: Vec<Vec<(f64, f64)>> = rule
        .nodes
        .par_chunks(NODE_CHUNK * d)
        .zip(rule.weights.par_chunks(NODE_CHUNK))
        .map(|(nodes, weights)| {
            let evaluator = BasisEvaluator::new(pce.basis(), pce.families());
            let mut scratch = evaluator.scratch();
            let mut phi = vec![0.0; m];
            let mut sums = vec![(0.0, 0.0); k];
            for (node, &w) in nodes.chunks(d).zip(weights) {
                evaluator.eval_into(node, &mut scratch, &mut phi);
                for (o, sum) in sums.iter_mut().enumerate() {
                    let y: f64 = pce
                        .coefficients(o)
                        .iter()
                        .zip(&phi)
                        .map(|(c, p)| c * p)
                        .sum();
                    let e = y - means[o];
                    let e3 = e * e * e;
                    sum.0 += w * e3;
                    sum.1 += w * e3 * e;
                }
            }
            sums
        })
        .collect();
    // Chunks are summed in order: the same result on any thread count.
    let mut out = vec![(0.0, 0.0); k];
    for sums in partial {
        for (acc, s) in out.iter_mut().zip(sums) {
            acc.0 += s.0;
            acc.1 += s.1;
        }
    }
    Some(out)
}

/// Sample skewness and kurtosis about the exact mean and std, with batch-means standard errors.
fn sampled_moments(y: &[f64], mean: f64, std: f64) -> Moments {
    let stat = |ys: &[f64]| -> (f64, f64) {
        let n = ys.len() as f64;
        let (mut m3, mut m4) = (0.0, 0.0);
        for &v in ys {
            let e = v - mean;
            m3 += e * e * e;
            m4 += e * e * e * e;
        }
        (standardized(m3 / n, std, 3), standardized(m4 / n, std, 4))
    };
    let (skewness, kurtosis) = stat(y);
    let size = y.len() / BATCHES;
    let batches: Vec<(f64, f64)> = (0..BATCHES)
        .map(|b| stat(&y[b * size..(b + 1) * size]))
        .collect();
    let se = |pick: fn(&(f64, f64)) -> f64| -> f64 {
        let values: Vec<f64> = batches.iter().map(pick).collect();
        let avg = values.iter().sum::<f64>() / BATCHES as f64;
        let var = values.iter().map(|v| (v - avg).powi(2)).sum::<f64>() / (BATCHES - 1) as f64;
        (var / BATCHES as f64).sqrt()
    };
    Moments {
        mean,
        std,
        skewness,
        kurtosis,
        exact: false,
        standard_errors: Some([0.0, 0.0, se(|b| b.0), se(|b| b.1)]),
    }
}
