//! Recurrence coefficients of a discrete measure: the Lanczos (RKPW) and the discretised
//! Stieltjes procedures.
//!
//! A measure μ with no closed-form recurrence is replaced by a discrete measure
//! `μ_N = Σᵢ wᵢ δ(x − xᵢ)` that integrates polynomials of the needed degree to rounding (a
//! composite Gauss–Legendre rule on subintervals for bounded supports, on a mapped variable for
//! infinite ones; see [`crate::distribution`]). Its first n recurrence coefficients (αₖ, βₖ) equal
//! those of μ to the accuracy of the discretisation as long as n ≤ N.
//!
//! *Stieltjes* runs the recurrence on the nodes with orthonormal vectors pₖ(xᵢ):
//!
//! ```text
//! αₖ = Σᵢ wᵢ xᵢ pₖ(xᵢ)²,   q = (x − αₖ) pₖ − √βₖ pₖ₋₁,   βₖ₊₁ = Σᵢ wᵢ q(xᵢ)²,   pₖ₊₁ = q / √βₖ₊₁.
//! ```
//!
//! *Lanczos* (Rutishauser, Kahan, Pal, Walker) builds the Jacobi matrix whose Gauss rule is
//! (xᵢ, wᵢ) by orthogonal similarity updates, one node at a time; it is stable where Stieltjes
//! can lose orthogonality (Gautschi 2004, §2.2.3). The two are independent computations of the
//! same numbers, used to check one another.
//!
//! ```
//! use gpcsim::family::stieltjes::{lanczos, stieltjes};
//! // Two points ±1, equal weights: α₀ = 0, β₀ = 1, β₁ = 1.
//! let r = lanczos(&[-1.0, 1.0], &[0.5, 0.5], 2).unwrap();
//! assert_eq!(r.alpha[0], 0.0);
//! assert!((r.beta[1] - 1.0).abs() < 1e-15);
//! let s = stieltjes(&[-1.0, 1.0], &[0.5, 0.5], 2).unwrap();
//! assert!((s.beta[1] - 1.0).abs() < 1e-15);
//! ```
//!
//! ## Reference
//! W. Gautschi, *Orthogonal Polynomials: Computation and Approximation*, Oxford 2004,
//! §2.2.3 (Stieltjes) and §2.2.3.2 (Lanczos, routine `lanczos.m`).

use super::{FamilyError, Recurrence};

/// Checks a discrete measure: as many nodes as weights, all finite, weights ≥ 0 and summing to
/// a positive number, and at least `n` nodes of positive weight.
fn check(nodes: &[f64], weights: &[f64], n: usize) -> Result<(), FamilyError> {
    let positive = weights.iter().filter(|&&w| w > 0.0).count();
    let finite = nodes.iter().chain(weights).all(|v| v.is_finite());
    let nonnegative = weights.iter().all(|&w| w >= 0.0);
    if nodes.len() != weights.len() || !finite || !nonnegative || positive < n || n == 0 {
        return Err(FamilyError::DiscreteMeasure {
            nodes: nodes.len(),
            positive,
            terms: n,
        });
    }
    Ok(())
}

/// The first `n` monic recurrence coefficients of the discrete measure Σ wᵢ δ(x − xᵢ), its
/// weights normalised to sum 1 (so β₀ = 1), by the Lanczos procedure.
///
/// # Errors
///
/// [`FamilyError::DiscreteMeasure`] when the measure has fewer than `n` points of positive
/// weight, a non-finite value or a negative weight.
pub fn lanczos(nodes: &[f64], weights: &[f64], n: usize) -> Result<Recurrence, FamilyError> {
    check(nodes, weights, n)?;
    let total: f64 = weights.iter().sum();
    let size = nodes.len();
    // p0: diagonal (α), p1: squared subdiagonal (β) of the Jacobi matrix being built.
    let mut p0 = nodes.to_vec();
    let mut p1 = vec![0.0; size];
    p1[0] = weights[0] / total;
    for m in 0..size - 1 {
        let mut pn = weights[m + 1] / total;
        let (mut gam, mut sig, mut t) = (1.0, 0.0, 0.0);
        let xlam = nodes[m + 1];
        for k in 0..=m + 1 {
            let rho = p1[k] + pn;
            let tmp = gam * rho;
            let tsig = sig;
            if rho <= 0.0 {
                gam = 1.0;
                sig = 0.0;
            } else {
                gam = p1[k] / rho;
                sig = pn / rho;
            }
            let tk = sig * (p0[k] - xlam) - gam * t;
            p0[k] -= tk - t;
            t = tk;
            pn = if sig <= 0.0 {
                tsig * p1[k]
            } else {
                t * t / sig
            };
            p1[k] = tmp;
        }
    }
    p0.truncate(n);
    p1.truncate(n);
    p1[0] = 1.0;
    Ok(Recurrence {
        alpha: p0,
        beta: p1,
    })
}

/// The first `n` monic recurrence coefficients of the discrete measure Σ wᵢ δ(x − xᵢ), its
/// weights normalised to sum 1 (so β₀ = 1), by the discretised Stieltjes procedure with
/// orthonormal vectors (no overflow for any n).
///
/// # Errors
///
/// As [`lanczos`].
pub fn stieltjes(nodes: &[f64], weights: &[f64], n: usize) -> Result<Recurrence, FamilyError> {
    check(nodes, weights, n)?;
    let total: f64 = weights.iter().sum();
    let w: Vec<f64> = weights.iter().map(|v| v / total).collect();
    let mut prev = vec![0.0; nodes.len()];
    let mut cur = vec![1.0; nodes.len()];
    let mut alpha = Vec::with_capacity(n);
    let mut beta: Vec<f64> = vec![1.0];
    for k in 0..n {
        let a: f64 = (0..nodes.len())
            .map(|i| w[i] * nodes[i] * cur[i] * cur[i])
            .sum();
        alpha.push(a);
        if k + 1 == n {
            break;
        }
        let sqrt_beta = if k == 0 { 0.0 } else { f64::sqrt(beta[k]) };
        let next: Vec<f64> = (0..nodes.len())
            .map(|i| (nodes[i] - a) * cur[i] - sqrt_beta * prev[i])
            .collect();
        let b: f64 = (0..nodes.len()).map(|i| w[i] * next[i] * next[i]).sum();
        beta.push(b);
        let s = b.sqrt();
        prev = cur;
        cur = next.into_iter().map(|v| v / s).collect();
    }
    Ok(Recurrence { alpha, beta })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::family::Family;
    use crate::quadrature::GaussRule;

    #[test]
    fn a_gauss_rule_gives_back_its_own_recurrence() {
        // The n-point Gauss rule of a measure has exactly its first n recurrence coefficients.
        let n = 12;
        let rule = GaussRule::new(Family::Hermite, n).unwrap();
        for r in [
            lanczos(&rule.nodes, &rule.weights, n).unwrap(),
            stieltjes(&rule.nodes, &rule.weights, n).unwrap(),
        ] {
            for k in 0..n {
                assert!(r.alpha[k].abs() < 1e-12, "{k} {}", r.alpha[k]);
                assert!((r.beta[k] - Family::Hermite.beta(k)).abs() < 1e-11 * k.max(1) as f64);
            }
        }
    }

    #[test]
    fn too_few_points_are_refused() {
        assert!(matches!(
            lanczos(&[0.0, 1.0], &[0.5, 0.5], 3),
            Err(FamilyError::DiscreteMeasure { positive: 2, .. })
        ));
        assert!(stieltjes(&[0.0, f64::NAN], &[0.5, 0.5], 1).is_err());
    }
}
