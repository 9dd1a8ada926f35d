//! Multi-index bases of tensor-product orthonormal polynomials.
//!
//! A term is a multi-index α = (α₁, …, αₙ), one degree per input dimension, and stands for the
//! product of the one-dimensional orthonormal polynomials `φ⁽ᵈ⁾` of each dimension's family (see
//! [`crate::family`]):
//!
//! ```text
//! Φ_α(ξ) = ∏_{d=1..n} φ⁽ᵈ⁾_{α_d}(ξ_d)
//! ```
//!
//! **Total degree** p in n dimensions keeps |α| = α₁ + … + αₙ ≤ p; its size (see
//! [`total_degree_size`]) is
//!
//! ```text
//! M = C(n+p, n) = (n+p)! / (n! p!)
//! ```
//!
//! **Hyperbolic** (q-norm) truncation keeps `(α₁^q + … + αₙ^q)^(1/q) ≤ p` for 0 < q ≤ 1
//! (q = 1 is total degree); it drops high-order interactions first.
//!
//! **Order.** Graded: all multi-indices of degree 0, then all of degree 1, and so on. Within one
//! degree the order is *lexicographic, descending*: α comes before β when, at the first
//! dimension d where they differ, `α_d > β_d`. In two dimensions of degree 2:
//! `[0,0], [1,0], [0,1], [2,0], [1,1], [0,2]`. Index 0 is the constant, indices `1..=n` are the
//! linear terms ξ₁, …, ξₙ. So a total-degree basis of degree p is a prefix of the one of degree
//! p + 1, which lets products be projected onto a larger basis and truncated.
//!
//! ```
//! use gpcsim::basis::Basis;
//! let b = Basis::total_degree(2, 2).unwrap();
//! let order: Vec<Vec<u16>> = b.iter().map(<[u16]>::to_vec).collect();
//! assert_eq!(order, [[0, 0], [1, 0], [0, 1], [2, 0], [1, 1], [0, 2]]);
//! assert_eq!(b.index_of(&[1, 1]), Some(4));
//! ```
//!
//! ## Reference
//! G. Blatman, B. Sudret, *Adaptive sparse polynomial chaos expansion based on least angle
//! regression*, J. Comput. Phys. 230 (2011) 2345–2367 (hyperbolic truncation).

use std::collections::HashMap;

/// Why a basis was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum BasisError {
    /// The basis was asked for zero dimensions.
    #[error("a basis needs at least one dimension")]
    ZeroDimensions,
    /// The exponent of a hyperbolic truncation is outside `(0, 1]` (or NaN).
    #[error("q must lie in (0, 1], got {q}")]
    InvalidQ {
        /// The exponent given.
        q: f64,
    },
    /// The total-degree size C(n+p, n) of the request, which bounds every truncation of that
    /// degree, is above the limit ([`Basis::DEFAULT_LIMIT`] unless given to
    /// [`Basis::with_limit`]).
    #[error(
        "basis of {dims} dimensions and degree {degree} has {size} terms, above the limit of {limit}"
    )]
    TooLarge {
        /// Number of dimensions n requested.
        dims: usize,
        /// Degree p requested.
        degree: usize,
        /// Number of terms of the total-degree basis, [`total_degree_size`]`(dims, degree)`.
        size: u128,
        /// The limit on the number of terms.
        limit: usize,
    },
    /// The degree is above [`Basis::MAX_DEGREE`].
    #[error("degree {degree} is above the supported maximum {max}")]
    DegreeTooHigh {
        /// Degree requested.
        degree: usize,
        /// The maximum, [`Basis::MAX_DEGREE`].
        max: usize,
    },
}

/// How multi-indices are truncated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Truncation {
    /// Keep every multi-index of total degree |α| = α₁ + … + αₙ ≤ p.
    TotalDegree,
    /// Keep the multi-indices with q-norm `(α₁^q + … + αₙ^q)^(1/q) ≤ p`.
    ///
    /// [`Basis::with_limit`] accepts 0 < q ≤ 1 (q = 1 keeps the total-degree terms, looked up
    /// by hashing); [`Basis::hyperbolic`] turns q = 1 into [`Truncation::TotalDegree`].
    Hyperbolic {
        /// The exponent q, in `(0, 1]`.
        q: f64,
    },
}

/// A multi-index basis in graded, within-degree lexicographic-descending order (see the
/// [module documentation](self)).
///
/// Built by [`Basis::total_degree`], [`Basis::hyperbolic`] or [`Basis::with_limit`]. Term `i`
/// has the multi-index [`Basis::multi_index`]`(i)`, and [`Basis::index_of`] inverts it: by
/// combinatorial ranking in O(n) for total-degree bases, by a hash map for hyperbolic ones.
#[derive(Debug, Clone)]
pub struct Basis {
    dims: usize,
    degree: usize,
    truncation: Truncation,
    /// Row-major multi-indices: term `i` is `indices[i*dims..(i+1)*dims]`.
    indices: Vec<u16>,
    /// Start of each degree block: terms of degree `g` are `degree_start[g]..degree_start[g+1]`.
    degree_start: Vec<usize>,
    lookup: Lookup,
}

#[derive(Debug, Clone)]
enum Lookup {
    /// Combinatorial ranking: `compositions[r][m]` = number of ways to write at most r as m
    /// ordered parts, i.e. `Σ_{x ≤ r} C(x+m−1, m−1) = C(r+m, m)`.
    Ranked {
        compositions: Vec<Vec<usize>>,
    },
    Map(HashMap<Box<[u16]>, usize>),
}

/// Size C(n+p, n) = (n+p)! / (n! p!) of the total-degree basis of degree p = `degree` in
/// n = `dims` dimensions.
///
/// Computed in 128-bit arithmetic that saturates instead of overflowing: a size too large for
/// `u128` comes out as a huge value (at least `u128::MAX / dims`), never as a wrapped small one.
///
/// ```
/// use gpcsim::basis::total_degree_size;
/// assert_eq!(total_degree_size(4, 4), 70); // C(8, 4)
/// assert_eq!(total_degree_size(10, 4), 1001); // C(14, 4)
/// assert_eq!(total_degree_size(3, 0), 1); // the constant alone
/// ```
pub fn total_degree_size(dims: usize, degree: usize) -> u128 {
    let mut r: u128 = 1;
    for k in 1..=dims as u128 {
        r = r.saturating_mul(degree as u128 + k) / k;
    }
    r
}

impl Basis {
    /// Largest number of terms [`Basis::total_degree`] and [`Basis::hyperbolic`] accept;
    /// [`Basis::with_limit`] takes any limit.
    pub const DEFAULT_LIMIT: usize = 200_000;
    /// Largest supported degree. Degrees are stored in 16 bits; practical degrees are far below.
    pub const MAX_DEGREE: usize = 1000;

    /// Total-degree basis of degree `degree` in `dims` dimensions: all multi-indices with
    /// |α| ≤ `degree`, C(n+p, n) terms.
    ///
    /// # Errors
    ///
    /// As [`Basis::with_limit`] with [`Basis::DEFAULT_LIMIT`].
    ///
    /// ```
    /// use gpcsim::basis::Basis;
    /// let b = Basis::total_degree(4, 4).unwrap();
    /// assert_eq!(b.len(), 70);
    /// assert_eq!(b.multi_index(1), &[1, 0, 0, 0]);
    /// // 15 terms of degree <= 2, then [3,0,0,0], three [2,..], six [1,..], [0,3,0,0]
    /// assert_eq!(b.index_of(&[0, 2, 1, 0]), Some(26));
    /// ```
    pub fn total_degree(dims: usize, degree: usize) -> Result<Self, BasisError> {
        Self::with_limit(dims, degree, Truncation::TotalDegree, Self::DEFAULT_LIMIT)
    }

    /// Hyperbolic (q-norm) basis: the multi-indices with `(α₁^q + … + αₙ^q)^(1/q) ≤ degree`,
    /// in the same order as [`Basis::total_degree`]. q = 1 gives the total-degree basis.
    ///
    /// # Errors
    ///
    /// [`BasisError::InvalidQ`] unless 0 < q ≤ 1; otherwise as [`Basis::with_limit`] with
    /// [`Basis::DEFAULT_LIMIT`] (the limit applies to the total-degree size).
    ///
    /// ```
    /// use gpcsim::basis::Basis;
    /// let b = Basis::hyperbolic(2, 4, 0.5).unwrap();
    /// // (√α₁ + √α₂)² ≤ 4 keeps [1, 1], [3, 0], [4, 0] but drops [2, 1], [2, 2], [3, 1], ...
    /// assert_eq!(b.len(), 10); // of the 15 total-degree terms
    /// assert_eq!(b.index_of(&[1, 1]), Some(4));
    /// assert_eq!(b.index_of(&[2, 1]), None);
    /// ```
    pub fn hyperbolic(dims: usize, degree: usize, q: f64) -> Result<Self, BasisError> {
        let truncation = if q == 1.0 {
            Truncation::TotalDegree
        } else {
            Truncation::Hyperbolic { q }
        };
        Self::with_limit(dims, degree, truncation, Self::DEFAULT_LIMIT)
    }

    /// A basis of any truncation, with an explicit limit on the number of terms.
    ///
    /// The limit is checked against the total-degree size [`total_degree_size`]`(dims, degree)`,
    /// which bounds every truncation of that degree, before anything is allocated; so a
    /// hyperbolic basis is refused when that bound is above `limit`, even if it would itself be
    /// smaller.
    ///
    /// # Errors
    ///
    /// * [`BasisError::ZeroDimensions`] if `dims == 0`;
    /// * [`BasisError::DegreeTooHigh`] if `degree > Basis::MAX_DEGREE`;
    /// * [`BasisError::InvalidQ`] for [`Truncation::Hyperbolic`] unless 0 < q ≤ 1;
    /// * [`BasisError::TooLarge`] if the total-degree size is above `limit`.
    ///
    /// ```
    /// use gpcsim::basis::{Basis, BasisError, Truncation};
    /// let err = Basis::with_limit(10, 4, Truncation::TotalDegree, 1000).unwrap_err();
    /// assert_eq!(
    ///     err,
    ///     BasisError::TooLarge { dims: 10, degree: 4, size: 1001, limit: 1000 }
    /// );
    /// ```
    pub fn with_limit(
        dims: usize,
        degree: usize,
        truncation: Truncation,
        limit: usize,
    ) -> Result<Self, BasisError> {
        if dims == 0 {
            return Err(BasisError::ZeroDimensions);
        }
        if degree > Self::MAX_DEGREE {
            return Err(BasisError::DegreeTooHigh {
                degree,
                max: Self::MAX_DEGREE,
            });
        }
        if let Truncation::Hyperbolic { q } = truncation
            && !(q > 0.0 && q <= 1.0)
        {
            return Err(BasisError::InvalidQ { q });
        }
        // The total-degree size bounds every q-norm basis of the same degree.
        let size = total_degree_size(dims, degree);
        if size > limit as u128 {
            return Err(BasisError::TooLarge {
                dims,
                degree,
                size,
                limit,
            });
        }
        let mut indices = Vec::with_capacity(size as usize * dims);
        let mut degree_start = Vec::with_capacity(degree + 2);
        let mut current = vec![0u16; dims];
        for g in 0..=degree {
            degree_start.push(indices.len() / dims);
            push_compositions(g, 0, &mut current, &mut |alpha| {
                if keep(alpha, degree, truncation) {
                    indices.extend_from_slice(alpha);
                }
            });
        }
        degree_start.push(indices.len() / dims);
        let lookup = match truncation {
            Truncation::TotalDegree => {
                let mut compositions = vec![vec![0usize; dims + 1]; degree + 1];
                for (r, row) in compositions.iter_mut().enumerate() {
                    for (m, c) in row.iter_mut().enumerate() {
                        *c = total_degree_size(m, r) as usize;
                    }
                }
                Lookup::Ranked { compositions }
            }
            Truncation::Hyperbolic { .. } => Lookup::Map(
                indices
                    .chunks(dims)
                    .enumerate()
                    .map(|(i, a)| (a.to_vec().into_boxed_slice(), i))
                    .collect(),
            ),
        };
        Ok(Self {
            dims,
            degree,
            truncation,
            indices,
            degree_start,
            lookup,
        })
    }

    /// Number of dimensions n (uncertain inputs).
    pub fn dims(&self) -> usize {
        self.dims
    }
    /// The degree p: the largest total degree of a term.
    pub fn degree(&self) -> usize {
        self.degree
    }
    /// The truncation rule the basis was built with.
    pub fn truncation(&self) -> Truncation {
        self.truncation
    }
    /// Number of terms M.
    pub fn len(&self) -> usize {
        self.indices.len() / self.dims
    }
    /// Whether the basis has no terms; never the case for a built basis, which always holds
    /// the constant term.
    pub fn is_empty(&self) -> bool {
        self.indices.is_empty()
    }
    /// Multi-index of term `i`, one degree per dimension.
    ///
    /// # Panics
    ///
    /// If `i >= self.len()`.
    #[inline]
    pub fn multi_index(&self, i: usize) -> &[u16] {
        &self.indices[i * self.dims..(i + 1) * self.dims]
    }
    /// Iterator over all multi-indices in order.
    pub fn iter(&self) -> impl Iterator<Item = &[u16]> {
        self.indices.chunks(self.dims)
    }
    /// Number of terms of total degree at most `g` (all of them when `g >= self.degree()`).
    /// Because of the graded order these are the first terms of the basis.
    pub fn len_up_to_degree(&self, g: usize) -> usize {
        self.degree_start[(g + 1).min(self.degree + 1)]
    }
    /// Total degree |α| of term `i`.
    ///
    /// # Panics
    ///
    /// If `i >= self.len()`.
    pub fn term_degree(&self, i: usize) -> usize {
        self.multi_index(i).iter().map(|&a| a as usize).sum()
    }

    /// For total-degree bases, the ranking tables `(compositions, degree_start)`; `None` for
    /// hyperbolic bases, which are looked up by hashing.
    ///
    /// `compositions[r][m]` is the number of compositions of at most `r` into `m` parts,
    /// C(r+m, m), and terms of degree g are `degree_start[g]..degree_start[g+1]`. The index of α
    /// is `degree_start[|α|]` plus, for each `d < dims-1` with suffix sum
    /// `s = Σ_{d' > d} α_{d'} > 0`, `compositions[s-1][dims-d-1]`.
    pub fn ranking(&self) -> Option<(&[Vec<usize>], &[usize])> {
        match &self.lookup {
            Lookup::Ranked { compositions } => Some((compositions, &self.degree_start)),
            Lookup::Map(_) => None,
        }
    }

    /// Position of a multi-index, or `None` if it is not in the basis (or has the wrong
    /// number of dimensions).
    pub fn index_of(&self, alpha: &[u16]) -> Option<usize> {
        if alpha.len() != self.dims {
            return None;
        }
        match &self.lookup {
            Lookup::Ranked { compositions } => {
                let g: usize = alpha.iter().map(|&a| a as usize).sum();
                if g > self.degree {
                    return None;
                }
                let mut rank = self.degree_start[g];
                let mut remaining = g;
                for (d, &ad) in alpha.iter().enumerate().take(self.dims - 1) {
                    let a = ad as usize;
                    let parts = self.dims - d - 1;
                    // Terms with a larger value v in dimension d come first: they number
                    // sum over v in a+1..=remaining of compositions(remaining - v, parts).
                    if a < remaining {
                        rank += compositions[remaining - a - 1][parts];
                    }
                    remaining -= a;
                }
                Some(rank)
            }
            Lookup::Map(map) => map.get(alpha).copied(),
        }
    }
}

/// Calls `f` on every composition of `g` into `alpha[d..]`, lexicographically descending.
fn push_compositions(g: usize, d: usize, alpha: &mut [u16], f: &mut impl FnMut(&[u16])) {
    let n = alpha.len();
    if d == n - 1 {
        alpha[d] = g as u16;
        f(alpha);
        return;
    }
    for v in (0..=g).rev() {
        alpha[d] = v as u16;
        push_compositions(g - v, d + 1, alpha, f);
    }
    alpha[d] = 0;
}

fn keep(alpha: &[u16], degree: usize, truncation: Truncation) -> bool {
    match truncation {
        Truncation::TotalDegree => true,
        Truncation::Hyperbolic { q } => {
            let s: f64 = alpha.iter().map(|&a| f64::from(a).powf(q)).sum();
            // Relative slack of a few ulps so that e.g. (2^q + 2^q)^(1/q) = 2^(1+1/q) is decided exactly.
            s.powf(1.0 / q) <= degree as f64 * (1.0 + 4.0 * f64::EPSILON)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_match_binomial() {
        for n in 1..=6 {
            for p in 0..=6 {
                let b = Basis::total_degree(n, p).unwrap();
                assert_eq!(b.len() as u128, total_degree_size(n, p));
            }
        }
        assert_eq!(total_degree_size(4, 4), 70);
        assert_eq!(total_degree_size(10, 4), 1001);
    }

    #[test]
    fn order_is_graded_lex_descending_and_lookup_inverts_it() {
        let b = Basis::total_degree(2, 2).unwrap();
        let all: Vec<Vec<u16>> = b.iter().map(|a| a.to_vec()).collect();
        assert_eq!(
            all,
            vec![
                vec![0, 0],
                vec![1, 0],
                vec![0, 1],
                vec![2, 0],
                vec![1, 1],
                vec![0, 2]
            ]
        );
        for (n, p) in [(1, 5), (3, 4), (4, 5), (6, 3)] {
            let b = Basis::total_degree(n, p).unwrap();
            for i in 0..b.len() {
                assert_eq!(b.index_of(b.multi_index(i)), Some(i));
            }
            let mut over = vec![0u16; n];
            over[0] = p as u16 + 1;
            assert_eq!(b.index_of(&over), None);
        }
    }

    #[test]
    fn degree_p_is_a_prefix_of_degree_p_plus_one() {
        let small = Basis::total_degree(4, 3).unwrap();
        let big = Basis::total_degree(4, 4).unwrap();
        for i in 0..small.len() {
            assert_eq!(small.multi_index(i), big.multi_index(i));
        }
        assert_eq!(big.len_up_to_degree(3), small.len());
    }

    #[test]
    fn hyperbolic_truncation_keeps_low_interactions() {
        let b = Basis::hyperbolic(2, 4, 0.5).unwrap();
        // (a^0.5 + b^0.5)^2 <= 4: keeps [4,0],[0,4],[1,1]; drops [2,1], [2,2], [3,1].
        assert!(b.index_of(&[4, 0]).is_some());
        assert!(b.index_of(&[1, 1]).is_some());
        assert!(b.index_of(&[2, 1]).is_none());
        assert!(b.len() < Basis::total_degree(2, 4).unwrap().len());
        for i in 0..b.len() {
            assert_eq!(b.index_of(b.multi_index(i)), Some(i));
        }
    }

    #[test]
    fn invalid_requests_are_refused() {
        assert_eq!(
            Basis::total_degree(0, 3).unwrap_err(),
            BasisError::ZeroDimensions
        );
        assert!(matches!(
            Basis::hyperbolic(3, 3, 1.5),
            Err(BasisError::InvalidQ { .. })
        ));
        assert!(matches!(
            Basis::total_degree(40, 20),
            Err(BasisError::TooLarge { .. })
        ));
    }
}
