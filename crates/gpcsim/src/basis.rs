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
    /// degree (a hyperbolic basis is enumerated from it), is above the limit
    /// ([`Basis::DEFAULT_LIMIT`] unless given to [`Basis::with_limit`]).
    #[error("{}", too_large(*.dims, *.degree, *.truncation, .size, *.limit))]
    TooLarge {
        /// Number of dimensions n requested.
        dims: usize,
        /// Degree p requested.
        degree: usize,
        /// The truncation requested.
        truncation: Truncation,
        /// Number of terms of the total-degree basis, [`total_degree_count`]`(dims, degree)`.
        size: Count,
        /// The limit on the number of terms.
        limit: usize,
    },
    /// The multi-indices (2 bytes per dimension and term) and ranking tables would take more
    /// than [`Basis::MAX_BYTES`], whatever the limit on terms.
    #[error(
        "the multi-indices of a basis of {dims} dimensions and degree {degree} ({size} terms) would take {}, above the limit of {}",
        format_byte_count(.bytes),
        format_bytes(Basis::MAX_BYTES as f64)
    )]
    TooMuchMemory {
        /// Number of dimensions n requested.
        dims: usize,
        /// Degree p requested.
        degree: usize,
        /// Number of terms of the total-degree basis.
        size: Count,
        /// The memory the basis would take, in bytes ([`Basis::memory`]).
        bytes: Count,
    },
    /// The memory of the multi-indices could not be reserved.
    #[error("cannot reserve {} for the multi-indices of the basis", format_bytes(*.bytes))]
    OutOfMemory {
        /// The memory asked for, in bytes.
        bytes: f64,
    },
    /// A multi-index given to [`Basis::from_multi_indices`] has the wrong number of entries.
    #[error("multi-index {index} has {got} entries, expected {dims}")]
    WrongLength {
        /// Position of the multi-index in the list given.
        index: usize,
        /// Its number of entries.
        got: usize,
        /// Number of dimensions of the basis.
        dims: usize,
    },
    /// A multi-index appears twice in the list given to [`Basis::from_multi_indices`].
    #[error("multi-index {alpha:?} appears more than once")]
    Duplicate {
        /// The repeated multi-index.
        alpha: Vec<u16>,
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

fn too_large(
    dims: usize,
    degree: usize,
    truncation: Truncation,
    size: &Count,
    limit: usize,
) -> String {
    match truncation {
        Truncation::TotalDegree | Truncation::Selected => format!(
            "a basis of {dims} dimensions and degree {degree} has {size} terms, above the limit of {limit}"
        ),
        Truncation::Hyperbolic { .. } => format!(
            "a {truncation} basis of {dims} dimensions and degree {degree} is enumerated from a total-degree basis of {size} terms, above the limit of {limit}"
        ),
    }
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
    /// An explicit set of multi-indices, such as the terms a sparse regression selected
    /// ([`Basis::from_multi_indices`]); it always holds the constant term.
    Selected,
}

impl std::fmt::Display for Truncation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Truncation::TotalDegree => f.write_str("total-degree"),
            Truncation::Hyperbolic { q } => write!(f, "hyperbolic (q = {q})"),
            Truncation::Selected => f.write_str("selected"),
        }
    }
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

/// A count of terms, nodes, entries or bytes that may exceed 128 bits: exact while it fits in a
/// `u128`, otherwise known by its decimal logarithm.
///
/// Displays its digits up to `u64::MAX` and as a power of ten above, e.g. `about 9.05e58` for
/// C(200, 100), never a saturated value.
///
/// ```
/// use gpcsim::basis::{Count, binomial};
/// assert_eq!(binomial(10, 3).to_string(), "120");
/// assert_eq!(binomial(200, 100).to_string(), "about 9.05e58");
/// assert_eq!(binomial(200, 100).exact(), None); // above 2¹²⁸
/// assert_eq!(binomial(100, 50).exact(), Some(100891344545564193334812497256));
/// assert!(binomial(1 << 40, 1000).exceeds(u128::MAX));
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Count(Repr);

/// An exact value as two 64-bit halves (low, high), so that a count (and the errors that hold
/// one) stays small: 24 bytes.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Repr {
    Exact([u64; 2]),
    About(f64),
}

impl Count {
    /// An exact count.
    pub fn new(n: u128) -> Self {
        Self(Repr::Exact([n as u64, (n >> 64) as u64]))
    }

    /// A count above `u128::MAX` known by its decimal logarithm (a smaller one is not
    /// representable this way: use [`Count::new`]).
    pub fn from_log10(log10: f64) -> Self {
        Self(Repr::About(log10))
    }

    /// A count from a non-negative floating-point estimate: exact (rounded) below 2¹²⁸, by its
    /// logarithm above; NaN and negative values count as 0.
    pub fn from_f64(x: f64) -> Self {
        if x.is_nan() || x <= 0.0 {
            Self::new(0)
        } else if x < 3.0e38 {
            Self::new(x.round() as u128)
        } else {
            Self::from_log10(x.log10())
        }
    }

    /// The exact value, when it fits in 128 bits.
    pub fn exact(&self) -> Option<u128> {
        match self.0 {
            Repr::Exact([lo, hi]) => Some(u128::from(lo) | (u128::from(hi) << 64)),
            Repr::About(_) => None,
        }
    }

    /// The decimal logarithm (−∞ for 0).
    pub fn log10(&self) -> f64 {
        match (self.exact(), self.0) {
            (Some(0), _) => f64::NEG_INFINITY,
            (Some(n), _) => (n as f64).log10(),
            (None, Repr::About(l)) => l,
            (None, Repr::Exact(_)) => unreachable!("exact counts have a value"),
        }
    }

    /// The value as a float (+∞ beyond `f64::MAX`).
    pub fn to_f64(&self) -> f64 {
        match self.exact() {
            Some(n) => n as f64,
            None => 10f64.powf(self.log10()),
        }
    }

    /// The value, or `u128::MAX` when it does not fit (for comparisons with a limit only).
    pub fn saturating_u128(&self) -> u128 {
        self.exact().unwrap_or(u128::MAX)
    }

    /// Whether the count is above `limit`.
    pub fn exceeds(&self, limit: u128) -> bool {
        self.exact().is_none_or(|n| n > limit)
    }

    /// The product of two counts.
    pub fn times(self, other: Count) -> Count {
        match (self.exact(), other.exact()) {
            (Some(a), Some(b)) => match a.checked_mul(b) {
                Some(p) => Count::new(p),
                None => Count::from_log10(self.log10() + other.log10()),
            },
            (Some(0), _) | (_, Some(0)) => Count::new(0),
            _ => Count::from_log10(self.log10() + other.log10()),
        }
    }

    /// The sum of two counts.
    pub fn plus(self, other: Count) -> Count {
        if let (Some(a), Some(b)) = (self.exact(), other.exact())
            && let Some(sum) = a.checked_add(b)
        {
            return Count::new(sum);
        }
        let (hi, lo) = if self.log10() >= other.log10() {
            (self.log10(), other.log10())
        } else {
            (other.log10(), self.log10())
        };
        Count::from_log10(hi + (1.0 + 10f64.powf(lo - hi)).log10())
    }
}

impl std::fmt::Display for Count {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.exact() {
            Some(n) if n <= u64::MAX as u128 => write!(f, "{n}"),
            _ => f.write_str(&about(self.log10())),
        }
    }
}

/// `about 9.05e58` from a decimal logarithm: three significant digits.
pub(crate) fn about(log10: f64) -> String {
    if !log10.is_finite() {
        return "about infinitely many".to_string();
    }
    let mut exponent = log10.floor();
    let mut mantissa = 10f64.powf(log10 - exponent);
    if (mantissa * 100.0).round() >= 1000.0 {
        mantissa /= 10.0;
        exponent += 1.0;
    }
    format!("about {mantissa:.2}e{exponent}")
}

/// A count written as its digits up to 10¹⁵ and as `about 1.23e17` above (for estimates).
pub(crate) fn approx_f64(x: f64) -> String {
    if x.is_finite() && x < 1e15 {
        format!("{}", x.round())
    } else {
        about(x.log10())
    }
}

/// Bytes in binary units, e.g. `12.0 GiB`, with the exact count of bytes where it is short.
pub(crate) fn format_bytes(x: f64) -> String {
    const UNITS: [&str; 7] = ["KiB", "MiB", "GiB", "TiB", "PiB", "EiB", "ZiB"];
    if x < 1024.0 {
        return format!("{} bytes", x.round());
    }
    let mut value = x / 1024.0;
    for unit in UNITS {
        if value < 1024.0 {
            return format!("{value:.1} {unit}");
        }
        value /= 1024.0;
    }
    format!("{} bytes", about(x.log10()))
}

/// [`format_bytes`] of a [`Count`] of bytes, which may be beyond any float.
pub(crate) fn format_byte_count(c: &Count) -> String {
    let x = c.to_f64();
    if x.is_finite() {
        format_bytes(x)
    } else {
        format!("{} bytes", about(c.log10()))
    }
}

/// The binomial coefficient C(n, k), exact while it fits in 128 bits, otherwise by its logarithm;
/// at most ~130 steps of exact arithmetic, then a closed form (no loop over `k`).
pub fn binomial(n: u128, k: u128) -> Count {
    if k > n {
        return Count::new(0);
    }
    let k = k.min(n - k);
    let mut r: u128 = 1;
    let mut i: u128 = 1;
    while i <= k {
        // r = C(n − k + i − 1, i − 1), and r (n − k + i) / i = C(n − k + i, i) is an integer:
        // with g = gcd(r, i), i/g divides n − k + i, so nothing overflows unless the result does.
        let g = gcd(r, i);
        let Some(p) = (r / g).checked_mul((n - k + i) / (i / g)) else {
            return Count::from_log10(log10_binomial(n as f64, k as f64));
        };
        r = p;
        i += 1;
    }
    Count::new(r)
}

fn gcd(mut a: u128, mut b: u128) -> u128 {
    while b != 0 {
        (a, b) = (b, a % b);
    }
    a
}

/// log₁₀ C(n, k) for large arguments (k ≤ n/2): a direct sum for k ≤ 10⁵, Stirling's series
/// otherwise, written without cancellation.
fn log10_binomial(n: f64, k: f64) -> f64 {
    let ln = if k <= 1e5 {
        (1..=k as u64)
            .map(|i| ((n - k + i as f64) / i as f64).ln())
            .sum::<f64>()
    } else {
        let m = n - k;
        // ln C = k ln(n/k) + m ln(n/m) + ½ ln(n / (2π k m)) + O(1/k)
        k * (n / k).ln() - m * (-k / n).ln_1p()
            + 0.5 * (n / (2.0 * std::f64::consts::PI * k * m)).ln()
    };
    ln / std::f64::consts::LN_10
}

/// Size C(n+p, p) of the total-degree basis of degree p = `degree` in n = `dims` dimensions, as a
/// [`Count`]: exact while it fits in 128 bits; computed in at most `min(n, p)` steps (never a
/// loop over a huge `dims`).
///
/// ```
/// use gpcsim::basis::total_degree_count;
/// assert_eq!(total_degree_count(4, 4).exact(), Some(70));
/// assert_eq!(total_degree_count(1_000_000_000_000, 2).to_string(), "about 5.00e23");
/// assert_eq!(total_degree_count(100, 100).to_string(), "about 9.05e58");
/// ```
pub fn total_degree_count(dims: usize, degree: usize) -> Count {
    binomial(dims as u128 + degree as u128, degree as u128)
}

/// Size C(n+p, n) = (n+p)! / (n! p!) of the total-degree basis of degree p = `degree` in
/// n = `dims` dimensions.
///
/// Saturates at `u128::MAX` instead of overflowing (see [`total_degree_count`] for the size as a
/// [`Count`]); computed in at most `min(n, p)` steps.
///
/// ```
/// use gpcsim::basis::total_degree_size;
/// assert_eq!(total_degree_size(4, 4), 70); // C(8, 4)
/// assert_eq!(total_degree_size(10, 4), 1001); // C(14, 4)
/// assert_eq!(total_degree_size(3, 0), 1); // the constant alone
/// assert_eq!(total_degree_size(200, 100), u128::MAX); // C(300, 100), about 4.16e81
/// ```
pub fn total_degree_size(dims: usize, degree: usize) -> u128 {
    total_degree_count(dims, degree).saturating_u128()
}

impl Basis {
    /// Largest number of terms [`Basis::total_degree`] and [`Basis::hyperbolic`] accept;
    /// [`Basis::with_limit`] takes any limit.
    pub const DEFAULT_LIMIT: usize = 200_000;
    /// Largest supported degree. Degrees are stored in 16 bits; practical degrees are far below.
    pub const MAX_DEGREE: usize = 1000;
    /// Most memory a basis may take, whatever the limit on terms: 4 GiB of multi-indices (2 bytes
    /// per dimension and term) and ranking tables (8 bytes per degree and dimension).
    pub const MAX_BYTES: u64 = 4 << 30;

    /// Memory in bytes of the total-degree basis of `degree` in `dims` dimensions (its
    /// multi-indices and ranking tables), in floating point so that it cannot overflow.
    ///
    /// ```
    /// use gpcsim::basis::Basis;
    /// assert_eq!(Basis::bytes_for(4, 4), (70 * 4 * 2 + 5 * 5 * 8) as f64);
    /// ```
    pub fn bytes_for(dims: usize, degree: usize) -> f64 {
        Self::memory(dims, degree).to_f64()
    }

    /// [`Basis::bytes_for`] as a [`Count`], for sizes beyond any float.
    pub fn memory(dims: usize, degree: usize) -> Count {
        let (n, p) = (dims as u128, degree as u128);
        total_degree_count(dims, degree)
            .times(Count::new(2 * n))
            .plus(Count::new(8 * (p + 1)).times(Count::new(n + 1)))
    }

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
    /// * [`BasisError::TooLarge`] if the total-degree size is above `limit`;
    /// * [`BasisError::TooMuchMemory`] if the basis would take more than [`Basis::MAX_BYTES`];
    /// * [`BasisError::OutOfMemory`] if its memory cannot be reserved.
    ///
    /// All of these are decided in closed form before anything is allocated.
    ///
    /// ```
    /// use gpcsim::basis::{Basis, BasisError, Count, Truncation};
    /// let err = Basis::with_limit(10, 4, Truncation::TotalDegree, 1000).unwrap_err();
    /// assert_eq!(
    ///     err,
    ///     BasisError::TooLarge {
    ///         dims: 10,
    ///         degree: 4,
    ///         truncation: Truncation::TotalDegree,
    ///         size: Count::new(1001),
    ///         limit: 1000
    ///     }
    /// );
    /// assert_eq!(
    ///     err.to_string(),
    ///     "a basis of 10 dimensions and degree 4 has 1001 terms, above the limit of 1000"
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
        // A selection is made by `from_multi_indices`; asked for here it means all terms.
        let truncation = match truncation {
            Truncation::Selected => Truncation::TotalDegree,
            t => t,
        };
        if let Truncation::Hyperbolic { q } = truncation
            && !(q > 0.0 && q <= 1.0)
        {
            return Err(BasisError::InvalidQ { q });
        }
        // The total-degree size bounds every q-norm basis of the same degree. Of the limit on
        // terms and the one on memory, the tighter is reported.
        let size = total_degree_count(dims, degree);
        let memory = Self::memory(dims, degree);
        let limit_memory = 2.0 * limit as f64 * dims as f64;
        let too_large = size.exceeds(limit as u128);
        let too_much = memory.exceeds(Self::MAX_BYTES as u128);
        if too_much && (!too_large || limit_memory > Self::MAX_BYTES as f64) {
            return Err(BasisError::TooMuchMemory {
                dims,
                degree,
                size,
                bytes: memory,
            });
        }
        if too_large {
            return Err(BasisError::TooLarge {
                dims,
                degree,
                truncation,
                size,
                limit,
            });
        }
        // Both fit: size * dims * 2 <= MAX_BYTES.
        let entries = size.saturating_u128() as usize * dims;
        let mut indices = Vec::new();
        indices
            .try_reserve_exact(entries)
            .map_err(|_| BasisError::OutOfMemory {
                bytes: memory.to_f64(),
            })?;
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
            Truncation::Hyperbolic { .. } | Truncation::Selected => map_lookup(&indices, dims),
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

    /// A basis of the given multi-indices ([`Truncation::Selected`]), such as the terms a sparse
    /// regression kept. They are put in the graded order of every basis (by total degree, then
    /// lexicographically descending), so term `i` of the result need not be the `i`-th given:
    /// look terms up with [`Basis::index_of`]. The constant term is added when missing, so that
    /// coefficient 0 is always the mean. The degree is the largest total degree given.
    ///
    /// # Errors
    ///
    /// [`BasisError::ZeroDimensions`], [`BasisError::WrongLength`] for a multi-index with other
    /// than `dims` entries, [`BasisError::Duplicate`] for one given twice,
    /// [`BasisError::DegreeTooHigh`] above [`Basis::MAX_DEGREE`].
    ///
    /// ```
    /// use gpcsim::basis::{Basis, Truncation};
    /// let b = Basis::from_multi_indices(2, &[vec![0, 3], vec![1, 0], vec![2, 1]]).unwrap();
    /// assert_eq!(b.len(), 4); // the constant term is added
    /// assert_eq!(b.multi_index(0), &[0, 0]);
    /// assert_eq!(b.multi_index(1), &[1, 0]);
    /// assert_eq!(b.index_of(&[2, 1]), Some(2)); // degree 3, before [0, 3]
    /// assert_eq!((b.degree(), b.truncation()), (3, Truncation::Selected));
    /// assert_eq!(b.len_up_to_degree(1), 2);
    /// ```
    pub fn from_multi_indices(dims: usize, multi_indices: &[Vec<u16>]) -> Result<Self, BasisError> {
        if dims == 0 {
            return Err(BasisError::ZeroDimensions);
        }
        let mut terms: Vec<(usize, &[u16])> = Vec::with_capacity(multi_indices.len() + 1);
        for (index, alpha) in multi_indices.iter().enumerate() {
            if alpha.len() != dims {
                return Err(BasisError::WrongLength {
                    index,
                    got: alpha.len(),
                    dims,
                });
            }
            let degree: usize = alpha.iter().map(|&a| a as usize).sum();
            if degree > Self::MAX_DEGREE {
                return Err(BasisError::DegreeTooHigh {
                    degree,
                    max: Self::MAX_DEGREE,
                });
            }
            terms.push((degree, alpha));
        }
        let zero = vec![0u16; dims];
        if !multi_indices.iter().any(|a| a.iter().all(|&x| x == 0)) {
            terms.push((0, &zero));
        }
        // Graded, then lexicographically descending within a degree (as `push_compositions`).
        terms.sort_by(|(ga, a), (gb, b)| ga.cmp(gb).then_with(|| b.cmp(a)));
        if let Some(w) = terms.windows(2).find(|w| w[0].1 == w[1].1) {
            return Err(BasisError::Duplicate {
                alpha: w[0].1.to_vec(),
            });
        }
        let degree = terms.last().map_or(0, |&(g, _)| g);
        let mut degree_start = vec![0usize; degree + 2];
        for &(g, _) in &terms {
            degree_start[g + 1] += 1;
        }
        for g in 1..degree_start.len() {
            degree_start[g] += degree_start[g - 1];
        }
        let indices: Vec<u16> = terms.iter().flat_map(|&(_, a)| a.iter().copied()).collect();
        let lookup = map_lookup(&indices, dims);
        Ok(Self {
            dims,
            degree,
            truncation: Truncation::Selected,
            indices,
            degree_start,
            lookup,
        })
    }

    /// The basis of the terms `keep` of this one (positions in this basis, any order, the
    /// constant term added when missing), as [`Basis::from_multi_indices`].
    ///
    /// # Panics
    ///
    /// If a position is out of range or repeated.
    pub fn select(&self, keep: &[usize]) -> Self {
        let alphas: Vec<Vec<u16>> = keep.iter().map(|&i| self.multi_index(i).to_vec()).collect();
        Self::from_multi_indices(self.dims, &alphas).expect("distinct terms of a valid basis")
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
    /// hyperbolic and selected bases, which are looked up by hashing.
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

fn map_lookup(indices: &[u16], dims: usize) -> Lookup {
    Lookup::Map(
        indices
            .chunks(dims)
            .enumerate()
            .map(|(i, a)| (a.to_vec().into_boxed_slice(), i))
            .collect(),
    )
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
        Truncation::TotalDegree | Truncation::Selected => true,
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
    fn selecting_every_term_gives_the_same_order_and_a_subset_keeps_it() {
        for (n, p) in [(1, 5), (3, 4), (4, 3)] {
            let full = Basis::total_degree(n, p).unwrap();
            let all: Vec<usize> = (0..full.len()).rev().collect();
            let same = full.select(&all);
            assert!(full.iter().eq(same.iter()));
            assert_eq!(same.degree_start, full.degree_start);
            // Every third term: the order within the subset is the full basis's.
            let some: Vec<usize> = (1..full.len()).step_by(3).collect();
            let sub = full.select(&some);
            assert_eq!(sub.len(), some.len() + 1);
            let positions: Vec<usize> = sub.iter().map(|a| full.index_of(a).unwrap()).collect();
            assert!(positions.windows(2).all(|w| w[0] < w[1]));
            for (i, a) in sub.iter().enumerate() {
                assert_eq!(sub.index_of(a), Some(i));
                assert!(sub.len_up_to_degree(sub.term_degree(i)) > i);
            }
        }
    }

    #[test]
    fn selected_bases_refuse_bad_multi_indices() {
        assert_eq!(
            Basis::from_multi_indices(2, &[vec![1, 0], vec![1]]).unwrap_err(),
            BasisError::WrongLength {
                index: 1,
                got: 1,
                dims: 2
            }
        );
        assert_eq!(
            Basis::from_multi_indices(2, &[vec![1, 0], vec![0, 0], vec![1, 0]]).unwrap_err(),
            BasisError::Duplicate { alpha: vec![1, 0] }
        );
        assert_eq!(
            Basis::from_multi_indices(0, &[]).unwrap_err(),
            BasisError::ZeroDimensions
        );
        let constant = Basis::from_multi_indices(3, &[]).unwrap();
        assert_eq!((constant.len(), constant.degree()), (1, 0));
    }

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

    #[test]
    fn sizes_are_closed_form_and_never_saturate() {
        // Against Pascal's rule for small arguments.
        for n in 0..40u128 {
            for k in 0..=n {
                let expected = if k == 0 || k == n {
                    1
                } else {
                    binomial(n - 1, k - 1).exact().unwrap() + binomial(n - 1, k).exact().unwrap()
                };
                assert_eq!(binomial(n, k).exact(), Some(expected), "C({n}, {k})");
            }
        }
        // Exact up to the last value that fits: C(130, 65) ~ 9.5e37 < 2^128.
        assert_eq!(
            binomial(130, 65).exact(),
            Some(95067625827960698145584333020095113100)
        );
        // Beyond 128 bits: by the logarithm, written as a power of ten.
        let c = total_degree_count(100, 100); // C(200, 100) = 9.0549e58
        assert_eq!(c.exact(), None);
        assert!((c.log10() - 58.956_881_330_608_67).abs() < 1e-9);
        assert_eq!(c.to_string(), "about 9.05e58");
        // Huge dims: no loop over dimensions (this would take hours otherwise).
        let t = std::time::Instant::now();
        let c = total_degree_count(usize::MAX, 1000);
        assert!(c.exceeds(u128::MAX) && c.log10() > 10_000.0);
        assert_eq!(
            total_degree_count(1_000_000_000_000, 2).exact(),
            Some(500_000_000_001_500_000_000_001)
        );
        assert!(t.elapsed().as_secs_f64() < 0.5);
        // Stirling branch against the direct sum where both apply.
        let (n, k) = (1e7, 2e5);
        let direct: f64 = (1..=k as u64)
            .map(|i| ((n - k + i as f64) / i as f64).log10())
            .sum();
        assert!((log10_binomial(n, k) - direct).abs() < 1e-6 * direct);
        assert_eq!(
            Count::new(18_446_744_073_709_551_615).to_string(),
            "18446744073709551615"
        );
        assert_eq!(
            Count::new(18_446_744_073_709_551_616).to_string(),
            "about 1.84e19"
        );
        assert_eq!(about(2.999_999_9), "about 1.00e3");
    }

    #[test]
    fn huge_requests_are_refused_at_once() {
        let t = std::time::Instant::now();
        // Degree 0 has one term but 10^12 dimensions of it: memory, not terms, refuses it.
        let err = Basis::with_limit(1_000_000_000_000, 0, Truncation::TotalDegree, usize::MAX)
            .unwrap_err();
        assert!(matches!(err, BasisError::TooMuchMemory { .. }), "{err}");
        assert!(err.to_string().contains("TiB"), "{err}");
        // Beyond any float, still a power of ten.
        let err =
            Basis::with_limit(usize::MAX, 1000, Truncation::TotalDegree, usize::MAX).unwrap_err();
        assert!(
            err.to_string()
                .contains("(about 2.07e16698 terms) would take about 7.62e16717 bytes"),
            "{err}"
        );
        // Here even the limit of 200,000 terms would not fit in memory: memory is reported.
        let err = Basis::total_degree(1_000_000_000_000, 2).unwrap_err();
        assert_eq!(
            err.to_string(),
            "the multi-indices of a basis of 1000000000000 dimensions and degree 2 (about 5.00e23 terms) would take about 1.00e36 bytes, above the limit of 4.0 GiB"
        );
        // Otherwise the limit on terms.
        let err = Basis::total_degree(1_000, 2).unwrap_err();
        assert_eq!(
            err.to_string(),
            "a basis of 1000 dimensions and degree 2 has 501501 terms, above the limit of 200000"
        );
        let err = Basis::hyperbolic(200, 100, 0.5).unwrap_err();
        assert_eq!(
            err.to_string(),
            "a hyperbolic (q = 0.5) basis of 200 dimensions and degree 100 is enumerated from a total-degree basis of about 4.16e81 terms, above the limit of 200000"
        );
        assert!(t.elapsed().as_secs_f64() < 0.5);
    }
}
