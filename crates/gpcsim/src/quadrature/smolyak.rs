//! Smolyak sparse grids by the combination technique (Smolyak 1963; Gerstner & Griebel 1998).
//!
//! With `Q⁽ⁿ⁾` the `n`-point Gauss rule of each input's family, `n(l) = l` points at 1-D level
//! `l ≥ 1` (linear growth; Gauss rules are not nested) and `q = d + ℓ` for the grid level
//! `ℓ ≥ 0`,
//!
//! ```text
//! A(q, d) = Σ_{max(d, q−d+1) ≤ |l| ≤ q} (−1)^(q−|l|) · C(d−1, q−|l|) · Q^(l₁) ⊗ … ⊗ Q^(l_d)
//! ```
//!
//! Nodes with exactly equal coordinates (e.g. the 0 of every odd symmetric rule) are merged by
//! adding their weights (some weights are negative). `A(d + ℓ, d)` integrates every polynomial
//! of *total* degree `≤ 2ℓ + 1` exactly (Novak & Ritter 1999). Level 0 is the single node at the
//! means' standard points; in one dimension level `ℓ` is the `(ℓ+1)`-point rule. With linear
//! growth the sparse grid only saves nodes from about four inputs on (in 3-D, level 3 has ~80
//! nodes against the 64 of the 4³ tensor grid; in 6-D, level 2 has at most 91 against 3⁶ = 729).
//!
//! ## References
//! T. Gerstner, M. Griebel, *Numerical integration using sparse grids*, Numer. Algorithms 18
//! (1998) 209–232; E. Novak, K. Ritter, *Simple cubature formulas with high polynomial
//! exactness*, Constr. Approx. 15 (1999) 499–522.

use super::{GaussRule, QuadratureError, TensorRule};
use crate::family::Family;
use std::collections::HashMap;

/// The binomial coefficient `C(n, k)` in floating point (small arguments: exact).
fn binomial(n: usize, k: usize) -> f64 {
    (0..k).fold(1.0, |acc, i| acc * (n - i) as f64 / (i + 1) as f64)
}

/// Upper bound on the Smolyak grid's nodes (before merging): `Σ_l Π_i l_i` over the
/// combination's multi-indices, by a convolution over dimensions (no enumeration); saturates at
/// `u128::MAX`, and is 0 for no dimensions.
///
/// ```
/// use gpcsim::quadrature::smolyak::smolyak_size_bound;
/// assert_eq!(smolyak_size_bound(1, 3), 4); // the 4-point rule
/// assert_eq!(smolyak_size_bound(6, 2), 91);
/// ```
pub fn smolyak_size_bound(dims: usize, level: usize) -> u128 {
    if dims == 0 {
        return 0;
    }
    let q = dims + level;
    // ways[m] = sum over l in N_{>=1}^k with |l| = m of prod l_i, for k dims so far.
    let mut ways: Vec<u128> = (0..=q).map(|m| m as u128).collect();
    ways[0] = 0;
    for _ in 1..dims {
        let mut next = vec![0u128; q + 1];
        for (m, &w) in ways.iter().enumerate() {
            if w == 0 {
                continue;
            }
            for (l, slot) in next.iter_mut().enumerate().take(q + 1).skip(m + 1) {
                *slot = slot.saturating_add(w.saturating_mul((l - m) as u128));
            }
        }
        ways = next;
    }
    let low = dims.max((q + 1).saturating_sub(dims));
    ways[low..=q]
        .iter()
        .fold(0u128, |acc, &w| acc.saturating_add(w))
}

/// The Smolyak rule of grid level `level` over `families` (see the module); refuses grids whose
/// bound exceeds `limit` before building anything. With no families it is the single node of
/// the empty product, weight 1.
///
/// # Errors
///
/// [`QuadratureError::TooLarge`] if [`smolyak_size_bound`] exceeds `limit`; those of
/// [`GaussRule::new`].
///
/// ```
/// use gpcsim::family::Family;
/// use gpcsim::quadrature::smolyak::{smolyak_rule, smolyak_size_bound};
/// let rule = smolyak_rule(&[Family::Hermite; 3], 2, 1_000).unwrap();
/// assert!(rule.len() as u128 <= smolyak_size_bound(3, 2));
/// // Exact for total degree ≤ 2·2 + 1 = 5: E[ξ₀² ξ₁²] = 1, E[ξ₂⁴] = 3 for N(0, 1).
/// let e = |f: fn(&[f64]) -> f64| -> f64 {
///     (0..rule.len()).map(|q| rule.weights[q] * f(rule.node(q))).sum()
/// };
/// assert!((e(|_| 1.0) - 1.0).abs() < 1e-13);
/// assert!((e(|x| x[0] * x[0] * x[1] * x[1]) - 1.0).abs() < 1e-12);
/// assert!((e(|x| x[2].powi(4)) - 3.0).abs() < 1e-12);
/// ```
pub fn smolyak_rule(
    families: &[Family],
    level: usize,
    limit: usize,
) -> Result<TensorRule, QuadratureError> {
    let d = families.len();
    if d == 0 {
        // The empty product: one node, weight 1.
        return Ok(TensorRule {
            nodes: Vec::new(),
            weights: vec![1.0],
            dims: 0,
        });
    }
    let estimated = smolyak_size_bound(d, level);
    if estimated > limit as u128 {
        return Err(QuadratureError::TooLarge {
            points: estimated,
            limit,
        });
    }
    let q = d + level;
    let max_points = level + 1;
    let rules: Vec<Vec<GaussRule>> = families
        .iter()
        .map(|&f| (1..=max_points).map(|n| GaussRule::new(f, n)).collect())
        .collect::<Result<_, _>>()?;
    let low = d.max((q + 1).saturating_sub(d));
    let mut index: HashMap<Vec<u64>, usize> = HashMap::new();
    let mut nodes: Vec<f64> = Vec::new();
    let mut weights: Vec<f64> = Vec::new();
    let mut l = vec![1usize; d];
    let mut key = vec![0u64; d];
    let mut point = vec![0.0f64; d];
    let mut counter = vec![0usize; d];
    loop {
        let norm: usize = l.iter().sum();
        if (low..=q).contains(&norm) {
            let j = q - norm;
            let sign = if j.is_multiple_of(2) { 1.0 } else { -1.0 };
            let coefficient = sign * binomial(d - 1, j);
            // Tensor product of rules[i][l_i - 1] (odometer, dimension d-1 fastest).
            counter.iter_mut().for_each(|c| *c = 0);
            loop {
                let mut w = coefficient;
                for i in 0..d {
                    let r = &rules[i][l[i] - 1];
                    // -0.0 and 0.0 are the same node.
                    let x = r.nodes[counter[i]] + 0.0;
                    point[i] = x;
                    key[i] = x.to_bits();
                    w *= r.weights[counter[i]];
                }
                match index.get(&key) {
                    Some(&at) => weights[at] += w,
                    None => {
                        index.insert(key.clone(), weights.len());
                        nodes.extend_from_slice(&point);
                        weights.push(w);
                    }
                }
                let mut finished = true;
                for i in (0..d).rev() {
                    counter[i] += 1;
                    if counter[i] < l[i] {
                        finished = false;
                        break;
                    }
                    counter[i] = 0;
                }
                if finished {
                    break;
                }
            }
        }
        // Next multi-index with all l_i >= 1 and |l| <= q (odometer, dimension d-1 fastest;
        // after a carry at i every later entry is 1, so none is skipped).
        let mut finished = true;
        for i in (0..d).rev() {
            l[i] += 1;
            if l.iter().sum::<usize>() <= q {
                finished = false;
                break;
            }
            l[i] = 1;
        }
        if finished {
            break;
        }
    }
    // Drop nodes whose merged weight cancelled exactly.
    let mut rule = TensorRule {
        nodes: Vec::with_capacity(nodes.len()),
        weights: Vec::with_capacity(weights.len()),
        dims: d,
    };
    for (qn, &w) in weights.iter().enumerate() {
        if w != 0.0 {
            rule.nodes.extend_from_slice(&nodes[qn * d..(qn + 1) * d]);
            rule.weights.push(w);
        }
    }
    Ok(rule)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn smolyak_rule_structure() {
        let fams = [Family::Hermite, Family::Legendre, Family::Legendre];
        for level in 0..5 {
            let rule = smolyak_rule(&fams, level, usize::MAX).unwrap();
            let sum: f64 = rule.weights.iter().sum();
            assert!((sum - 1.0).abs() < 1e-13, "level {level}: {sum}");
            assert!(rule.len() as u128 <= smolyak_size_bound(3, level));
            // Exact for total degree 2 level + 1: E[xi0^2 xi1^2 xi2^(2l-3)] etc.
            let exact = |a: i32, b: i32, c: i32| -> f64 {
                let h = |k: i32| {
                    if k % 2 == 1 {
                        0.0
                    } else {
                        (1..k).step_by(2).map(f64::from).product::<f64>()
                    }
                };
                let lg = |k: i32| {
                    if k % 2 == 1 {
                        0.0
                    } else {
                        1.0 / f64::from(k + 1)
                    }
                };
                h(a) * lg(b) * lg(c)
            };
            let deg = 2 * level as i32 + 1;
            for (a, b) in [(0, 0), (deg - 1, 1), (2, deg - 2), (deg, 0)] {
                let c = deg - a - b;
                if a < 0 || b < 0 || c < 0 {
                    continue;
                }
                let approx: f64 = (0..rule.len())
                    .map(|q| {
                        let x = rule.node(q);
                        rule.weights[q] * x[0].powi(a) * x[1].powi(b) * x[2].powi(c)
                    })
                    .sum();
                assert!(
                    (approx - exact(a, b, c)).abs() < 1e-12 * exact(a, b, c).abs().max(1.0),
                    "level {level}: {a} {b} {c}: {approx}"
                );
            }
        }
        // Level 0 is the single node at the standard means; 1-D level l is the (l+1)-point rule.
        let zero = smolyak_rule(&fams, 0, 10).unwrap();
        assert_eq!((zero.len(), zero.node(0)), (1, &[0.0, 0.0, 0.0][..]));
        let one_d = smolyak_rule(&[Family::Hermite], 4, 10).unwrap();
        assert_eq!(
            one_d,
            TensorRule::new(&[GaussRule::new(Family::Hermite, 5).unwrap()]).unwrap()
        );
        // Merging: without it, level 2 in 3-D would have the bound's node count.
        let two = smolyak_rule(&fams, 2, usize::MAX).unwrap();
        assert!((two.len() as u128) < smolyak_size_bound(3, 2));
        // Sparse pays off in more dimensions: 6-D level 2 (exact to total degree 5) vs 3^6.
        let six = smolyak_rule(&[Family::Legendre; 6], 2, usize::MAX).unwrap();
        assert!(six.len() < 729 / 5, "{}", six.len());
        // Bound by enumeration for small cases: level 1 in 2-D is 2x1 + 1x2 + 1x1 = 5 nodes.
        assert_eq!(smolyak_size_bound(2, 1), 5);
    }
}
