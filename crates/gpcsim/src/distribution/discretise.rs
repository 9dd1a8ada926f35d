//! Composite Gauss–Legendre discretisations of a density, from which the recurrence of a
//! non-Askey measure is computed (see [`crate::family::custom`]).

use crate::family::{Family, FamilyError};
use crate::quadrature::GaussRule;

/// Gauss–Legendre points per subinterval: exact for polynomials of degree 2·16 − 1 = 31 on each
/// piece, and the integrands here (polynomial × smooth density) are resolved far beyond.
pub(crate) const POINTS_PER_PIECE: usize = 16;

/// Nodes and weights of the composite m-point Gauss–Legendre rule on the pieces between
/// consecutive `breaks` (ascending), weights carrying the lengths: Σ wᵢ f(xᵢ) ≈ ∫ f.
pub(crate) fn composite(breaks: &[f64], m: usize) -> Result<(Vec<f64>, Vec<f64>), FamilyError> {
    let rule = GaussRule::new(Family::Legendre, m).map_err(|_| FamilyError::DiscreteMeasure {
        nodes: 0,
        positive: 0,
        terms: m,
    })?;
    let mut nodes = Vec::with_capacity(breaks.len() * m);
    let mut weights = Vec::with_capacity(breaks.len() * m);
    for piece in breaks.windows(2) {
        let (mid, half) = (0.5 * (piece[0] + piece[1]), 0.5 * (piece[1] - piece[0]));
        for (&t, &w) in rule.nodes.iter().zip(&rule.weights) {
            nodes.push(mid + half * t);
            // Legendre weights are those of U(−1, 1): times the length 2·half.
            weights.push(2.0 * half * w);
        }
    }
    Ok((nodes, weights))
}

/// `count` equal pieces from `low` to `high`, as breakpoints.
pub(crate) fn even(low: f64, high: f64, count: usize) -> Vec<f64> {
    (0..=count)
        .map(|i| low + (high - low) * i as f64 / count as f64)
        .collect()
}

/// Breakpoints 0, 2⁻⁶⁰, 2⁻⁵⁹, …, 1/2, 1: geometric grading toward 0, where an algebraic
/// singularity sᵃ is then resolved to rounding on every piece (each piece sees sᵃ on
/// `[h, 2h]`, a smooth function).
pub(crate) fn graded_unit() -> Vec<f64> {
    let mut breaks = vec![0.0];
    breaks.extend((0..=60).rev().map(|i| 0.5f64.powi(i)));
    breaks
}

/// Weighted mean and standard deviation of a discrete measure (weights normalised here).
pub(crate) fn mean_std(nodes: &[f64], weights: &[f64]) -> (f64, f64) {
    let total: f64 = weights.iter().sum();
    let mean: f64 = nodes.iter().zip(weights).map(|(x, w)| w * x).sum::<f64>() / total;
    let var: f64 = nodes
        .iter()
        .zip(weights)
        .map(|(x, w)| w * (x - mean).powi(2))
        .sum::<f64>()
        / total;
    (mean, var.sqrt())
}

/// The key of an interned family: a name and its parameters' exact bits.
pub(crate) fn key(name: &str, parameters: &[f64]) -> String {
    let mut key = name.to_string();
    for p in parameters {
        key.push_str(&format!(":{:016x}", p.to_bits()));
    }
    key
}
