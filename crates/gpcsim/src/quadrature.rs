//! Gauss quadrature by Golub–Welsch, from a family's recurrence; tensor-product rules.
//!
//! The n-point Gauss rule of a probability measure μ has as nodes the eigenvalues of the
//! symmetric tridiagonal Jacobi matrix of the family's recurrence (see [`crate::family`])
//!
//! ```text
//!      ┌ α₀     √β₁                         ┐
//!      │ √β₁    α₁     √β₂                  │
//! Jₙ = │        ⋱      ⋱      ⋱             │
//!      │               √βₙ₋₂  αₙ₋₂   √βₙ₋₁  │
//!      └                      √βₙ₋₁  αₙ₋₁   ┘
//! ```
//!
//! and as weights `w_i = β₀ v_{i,0}²`, with `v_{i,0}` the first component of the i-th
//! normalized eigenvector. The rule integrates every polynomial of degree ≤ 2n − 1 exactly.
//!
//! [`golub_welsch`] is an implicit QL iteration with Wilkinson shifts that carries only the first
//! row of the accumulated rotations, O(n²) in all. [`GaussRule::new`] then polishes each node
//! with a Newton step on φₙ and recomputes each weight from the Christoffel function
//!
//! ```text
//! w_i = 1 / Σ_{k<n} φ_k(x_i)²
//! ```
//!
//! (an identity for Gauss rules), which keeps full *relative* accuracy in the tiny weights at the
//! ends of Hermite and Laguerre rules, where squared eigenvector components only have absolute
//! accuracy.
//!
//! ## Reference
//! G. H. Golub, J. H. Welsch, *Calculation of Gauss quadrature rules*, Math. Comp. 23 (1969)
//! 221–230; W. Gautschi, *Orthogonal Polynomials: Computation and Approximation*, §3.1.1.

pub mod adaptive;
pub mod genz;
pub mod nested;
pub mod smolyak;

use crate::basis::Count;
use crate::family::{Family, FamilyError, Recurrence};

/// Why a rule could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum QuadratureError {
    /// A rule of zero points was asked for.
    #[error("a Gauss rule needs at least one point")]
    ZeroPoints,
    /// [`golub_welsch`] was given fewer recurrence coefficients than points.
    #[error(
        "a rule of n points needs n recurrence coefficients: asked for {points} points, got {got} coefficients"
    )]
    ShortRecurrence {
        /// Number of coefficients available (the shorter of `alpha` and `beta`).
        got: usize,
        /// Number of points asked for.
        points: usize,
    },
    /// The QL iteration did not converge within 60 iterations for one eigenvalue (not expected
    /// for the families of this crate).
    #[error("QL iteration did not converge for eigenvalue {index} in {iterations} iterations")]
    NoConvergence {
        /// Index of the eigenvalue being computed.
        index: usize,
        /// Iterations spent on it.
        iterations: usize,
    },
    /// A tensor rule would have more points than the limit.
    #[error("a tensor rule of {points} points is above the limit of {limit}")]
    TooLarge {
        /// Number of points: the product of the one-dimensional sizes.
        points: Count,
        /// The limit ([`TensorRule::DEFAULT_LIMIT`] unless given to [`TensorRule::with_limit`]).
        limit: usize,
    },
    /// More points than [`GaussRule::MAX_POINTS`] were asked for.
    #[error(
        "a Gauss rule of {points} points is above the maximum of {max} (the eigen-solver is O(n²) and rules of more points are neither needed nor checked)"
    )]
    TooManyPoints {
        /// Number of points asked for.
        points: usize,
        /// The maximum, [`GaussRule::MAX_POINTS`].
        max: usize,
    },
    /// A family's parameters are outside the range where its rules are accurate.
    #[error(transparent)]
    Family(#[from] FamilyError),
    /// The computed rule fails its own check: its weights do not sum to 1, or its first or
    /// second moment differs from the closed form (relative to the standard deviation) by more
    /// than [`GAUSS_SELF_CHECK`](crate::tolerance::GAUSS_SELF_CHECK).
    #[error(
        "the {points}-point Gauss rule of {family} is inaccurate: its {what} is off by {error:.1e} (tolerance {tolerance:.0e})"
    )]
    Inaccurate {
        /// The family's name and parameters, e.g. `laguerre(alpha = 3)`.
        family: String,
        /// Number of points.
        points: usize,
        /// Which check failed: `weight sum`, `mean` or `variance`.
        what: &'static str,
        /// The error found (relative).
        error: f64,
        /// The tolerance.
        tolerance: f64,
    },
    /// A Smolyak level above [`smolyak::MAX_LEVEL`].
    #[error(
        "Smolyak level {level} is above the maximum of {max} (level l needs the Gauss rule of l + 1 points, at most {} points)",
        GaussRule::MAX_POINTS
    )]
    SmolyakLevelTooHigh {
        /// The level asked for.
        level: usize,
        /// The maximum, [`smolyak::MAX_LEVEL`].
        max: usize,
    },
}

/// Eigenvalues (ascending) and squared first eigenvector components of the `n × n` Jacobi
/// matrix of `rec`, times β₀: the raw Golub–Welsch nodes and weights. Uses the first `n`
/// coefficients of `rec.alpha` and `rec.beta`.
///
/// # Errors
///
/// [`QuadratureError::ZeroPoints`] if `n == 0`, [`QuadratureError::ShortRecurrence`] if `rec`
/// has fewer than `n` coefficients, [`QuadratureError::NoConvergence`] if the iteration fails.
///
/// ```
/// use gpcsim::{family::Family, quadrature::golub_welsch};
/// // 2-point Gauss–Legendre for U(−1, 1): nodes ±1/√3, weights 1/2.
/// let (nodes, weights) = golub_welsch(&Family::Legendre.recurrence(2), 2).unwrap();
/// assert!((nodes[1] - 1.0 / 3f64.sqrt()).abs() < 1e-14);
/// assert!((nodes[0] + nodes[1]).abs() < 1e-14);
/// assert!((weights[0] - 0.5).abs() < 1e-14);
/// ```
pub fn golub_welsch(rec: &Recurrence, n: usize) -> Result<(Vec<f64>, Vec<f64>), QuadratureError> {
    if n == 0 {
        return Err(QuadratureError::ZeroPoints);
    }
    if rec.alpha.len() < n || rec.beta.len() < n {
        return Err(QuadratureError::ShortRecurrence {
            got: rec.alpha.len().min(rec.beta.len()),
            points: n,
        });
    }
    let mut d = rec.alpha[..n].to_vec();
    // e[i] couples d[i] and d[i+1]; e[n-1] = 0.
    let mut e: Vec<f64> = (1..n).map(|k| rec.beta[k].sqrt()).chain([0.0]).collect();
    // First row of the accumulated orthogonal transformation.
    let mut z = vec![0.0; n];
    z[0] = 1.0;
    const MAX_ITERATIONS: usize = 60;
    for l in 0..n {
        let mut iterations = 0;
        loop {
            let mut m = l;
            while m + 1 < n {
                let dd = d[m].abs() + d[m + 1].abs();
                if e[m].abs() <= f64::EPSILON * dd {
                    break;
                }
                m += 1;
            }
            if m == l {
                break;
            }
            iterations += 1;
            if iterations > MAX_ITERATIONS {
                return Err(QuadratureError::NoConvergence {
                    index: l,
                    iterations,
                });
            }
            // Wilkinson shift from the leading 2x2 block.
            let mut g = (d[l + 1] - d[l]) / (2.0 * e[l]);
            let mut r = g.hypot(1.0);
            g = d[m] - d[l] + e[l] / (g + r.copysign(g));
            let (mut s, mut c, mut p) = (1.0, 1.0, 0.0);
            let mut deflated = false;
            for i in (l..m).rev() {
                let f = s * e[i];
                let b = c * e[i];
                r = f.hypot(g);
                e[i + 1] = r;
                if r == 0.0 {
                    // Underflow: the matrix splits; recover and restart this eigenvalue.
                    d[i + 1] -= p;
                    e[m] = 0.0;
                    deflated = true;
                    break;
                }
                s = f / r;
                c = g / r;
                g = d[i + 1] - p;
                r = (d[i] - g) * s + 2.0 * c * b;
                p = s * r;
                d[i + 1] = g + p;
                g = c * r - b;
                let zf = z[i + 1];
                z[i + 1] = s * z[i] + c * zf;
                z[i] = c * z[i] - s * zf;
            }
            if deflated {
                continue;
            }
            d[l] -= p;
            e[l] = g;
            e[m] = 0.0;
        }
    }
    let mut pairs: Vec<(f64, f64)> = d
        .into_iter()
        .zip(z)
        .map(|(x, v)| (x, rec.beta[0] * v * v))
        .collect();
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    Ok(pairs.into_iter().unzip())
}

/// A one-dimensional Gauss rule for a family's probability measure.
#[derive(Debug, Clone, PartialEq)]
pub struct GaussRule {
    /// The family whose probability measure the rule integrates.
    pub family: Family,
    /// Nodes, ascending.
    pub nodes: Vec<f64>,
    /// Weights, positive, summing to 1.
    pub weights: Vec<f64>,
}

impl GaussRule {
    /// Most points of one rule: 2000.
    ///
    /// Golub–Welsch here is O(n²) (the QL iteration and the Christoffel weights): measured
    /// 0.05 s at n = 1000, 0.2 s at 2000, 0.8 s at 4000, so a request of 10⁷ points would take
    /// days. Rules stay accurate to 4000 points (weights sum to 1 within 10⁻¹³ for every
    /// family, parameters within their ranges to 10⁻¹⁰); 2000 covers the exact moments of
    /// polynomials of degree 3999, e.g. the square of a 1000-step Euler solution. Larger
    /// requests are refused at once.
    pub const MAX_POINTS: usize = 2000;

    /// The `n`-point Gauss rule of `family`: Golub–Welsch, then Newton polish and Christoffel
    /// weights. For a symmetric family the nodes are made exactly antisymmetric and the weights
    /// symmetric. The rule is then checked against its measure: the weights sum to 1, and the
    /// mean and (for n ≥ 2) variance of the nodes equal the closed forms α₀ and β₁, relative to
    /// the standard deviation √β₁, within
    /// [`GAUSS_SELF_CHECK`](crate::tolerance::GAUSS_SELF_CHECK).
    ///
    /// # Errors
    ///
    /// [`QuadratureError::ZeroPoints`] if `n == 0`; [`QuadratureError::TooManyPoints`] above
    /// [`GaussRule::MAX_POINTS`]; [`QuadratureError::Family`] if the family's parameters are
    /// outside their range (see [`Family::validate`]); [`QuadratureError::NoConvergence`] if the
    /// eigenvalue iteration fails; [`QuadratureError::Inaccurate`] if the rule fails its check.
    ///
    /// ```
    /// use gpcsim::{family::Family, quadrature::{GaussRule, QuadratureError}};
    /// let rule = GaussRule::new(Family::Hermite, 3).unwrap();
    /// // nodes 0, ±√3 with weights 2/3, 1/6 for N(0, 1)
    /// assert!((rule.nodes[2] - 3f64.sqrt()).abs() < 1e-14);
    /// assert!((rule.weights[1] - 2.0 / 3.0).abs() < 1e-14);
    /// assert!(matches!(
    ///     GaussRule::new(Family::Hermite, 10_000_000),
    ///     Err(QuadratureError::TooManyPoints { .. })
    /// ));
    /// ```
    pub fn new(family: Family, n: usize) -> Result<Self, QuadratureError> {
        if n == 0 {
            return Err(QuadratureError::ZeroPoints);
        }
        if n > Self::MAX_POINTS {
            return Err(QuadratureError::TooManyPoints {
                points: n,
                max: Self::MAX_POINTS,
            });
        }
        family.validate()?;
        family.check_points(n)?;
        let rec = family.recurrence(n + 1);
        let (mut nodes, raw_weights) = golub_welsch(&rec, n)?;
        let mut phi = vec![0.0; n + 1];
        let mut weights = Vec::with_capacity(n);
        for (x, &raw) in nodes.iter_mut().zip(&raw_weights) {
            // One Newton step on phi_n; phi_n' from differentiating the recurrence.
            let (value, derivative) = orthonormal_and_derivative(&family, *x, n);
            if derivative != 0.0 && derivative.is_finite() && value.is_finite() {
                let step = value / derivative;
                if step.abs() <= 1e-6 * (1.0 + x.abs()) {
                    *x -= step;
                }
            }
            family.orthonormal_into(*x, &mut phi);
            let christoffel: f64 = phi[..n].iter().map(|v| v * v).sum();
            let w = 1.0 / christoffel;
            weights.push(if w.is_finite() && w > 0.0 { w } else { raw });
        }
        if family.is_symmetric() {
            symmetrize(&mut nodes, &mut weights);
        }
        let rule = Self {
            family,
            nodes,
            weights,
        };
        rule.self_check()?;
        Ok(rule)
    }

    /// The rule's own check (see [`GaussRule::new`]).
    fn self_check(&self) -> Result<(), QuadratureError> {
        let tolerance = crate::tolerance::GAUSS_SELF_CHECK;
        let (mean, sd) = self.family.xi_coefficients();
        let n = self.len();
        let sum: f64 = self.weights.iter().sum();
        let first = self.integrate(|x| (x - mean) / sd);
        let second = self.integrate(|x| ((x - mean) / sd).powi(2));
        let checks = [
            ("weight sum", (sum - 1.0).abs()),
            ("mean", first.abs()),
            ("variance", if n >= 2 { (second - 1.0).abs() } else { 0.0 }),
        ];
        for (what, error) in checks {
            // NaN fails too.
            if error.is_nan() || error > tolerance {
                return Err(QuadratureError::Inaccurate {
                    family: describe(&self.family),
                    points: n,
                    what,
                    error,
                    tolerance,
                });
            }
        }
        Ok(())
    }

    /// Number of points n.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }
    /// Whether the rule has no points; never the case for a rule from [`GaussRule::new`].
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// `Σ_i w_i f(x_i)`, the rule's value for `E[f(ξ)]`: exact for polynomials of degree
    /// ≤ 2n − 1.
    ///
    /// ```
    /// use gpcsim::{family::Family, quadrature::GaussRule};
    /// let rule = GaussRule::new(Family::Hermite, 3).unwrap();
    /// assert!((rule.integrate(|x| x.powi(4)) - 3.0).abs() < 1e-13); // E[ξ⁴] = 3 for N(0, 1)
    /// ```
    pub fn integrate(&self, f: impl Fn(f64) -> f64) -> f64 {
        self.nodes
            .iter()
            .zip(&self.weights)
            .map(|(&x, &w)| w * f(x))
            .sum()
    }

    /// The number of points that integrates degree `degree` exactly: ⌈(degree + 1)/2⌉ =
    /// ⌊degree/2⌋ + 1.
    ///
    /// ```
    /// use gpcsim::quadrature::GaussRule;
    /// assert_eq!(GaussRule::points_for_degree(5), 3);
    /// assert_eq!(GaussRule::points_for_degree(6), 4);
    /// ```
    pub fn points_for_degree(degree: usize) -> usize {
        degree / 2 + 1
    }
}

/// A family with its parameters, for messages: `hermite`, `laguerre(alpha = 3)`,
/// `jacobi(a = 1, b = 0.5)`.
fn describe(family: &Family) -> String {
    use crate::family::show_parameter as show;
    match *family {
        Family::Hermite | Family::Legendre => family.name().to_string(),
        Family::Laguerre { alpha } => format!("laguerre(alpha = {})", show(alpha)),
        Family::Jacobi { a, b } => format!("jacobi(a = {}, b = {})", show(a), show(b)),
        Family::Custom(id) => format!("custom({})", id.label()),
    }
}

/// φₙ(x) and φₙ′(x) by the recurrence and its derivative.
fn orthonormal_and_derivative(family: &Family, x: f64, n: usize) -> (f64, f64) {
    let (mut p_prev, mut p) = (0.0, 1.0);
    let (mut d_prev, mut d) = (0.0, 0.0);
    let mut sb_prev = 0.0;
    for k in 0..n {
        let sb = family.beta(k + 1).sqrt();
        let a = family.alpha(k);
        let p_next = ((x - a) * p - sb_prev * p_prev) / sb;
        let d_next = (p + (x - a) * d - sb_prev * d_prev) / sb;
        p_prev = p;
        p = p_next;
        d_prev = d;
        d = d_next;
        sb_prev = sb;
    }
    (p, d)
}

/// Makes nodes exactly antisymmetric and weights symmetric (structure of a symmetric measure).
fn symmetrize(nodes: &mut [f64], weights: &mut [f64]) {
    let n = nodes.len();
    for i in 0..n / 2 {
        let j = n - 1 - i;
        let x = 0.5 * (nodes[j] - nodes[i]);
        let w = 0.5 * (weights[i] + weights[j]);
        nodes[i] = -x;
        nodes[j] = x;
        weights[i] = w;
        weights[j] = w;
    }
    if n % 2 == 1 {
        nodes[n / 2] = 0.0;
    }
}

/// A tensor-product rule `⊗_d GaussRule_d` in several dimensions: every combination of one node
/// per dimension, weighted by the product of their weights.
///
/// ```
/// use gpcsim::{family::Family, quadrature::TensorRule};
/// let rule = TensorRule::isotropic(&[Family::Hermite, Family::Legendre], 2).unwrap();
/// assert_eq!((rule.len(), rule.dims), (4, 2));
/// // E[ξ₀² ξ₁²] = 1 · 1/3, exact: degree 2 ≤ 2·2 − 1 in each dimension
/// let v: f64 = (0..rule.len())
///     .map(|q| {
///         let x = rule.node(q);
///         rule.weights[q] * x[0] * x[0] * x[1] * x[1]
///     })
///     .sum();
/// assert!((v - 1.0 / 3.0).abs() < 1e-14);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct TensorRule {
    /// Node coordinates, node-major: node `q` is `nodes[q*dims..(q+1)*dims]`.
    pub nodes: Vec<f64>,
    /// Weights, one per node: products of the one-dimensional weights (they sum to 1).
    pub weights: Vec<f64>,
    /// Number of dimensions.
    pub dims: usize,
}

impl TensorRule {
    /// Refuses rules with more than this many points unless built with [`TensorRule::with_limit`].
    pub const DEFAULT_LIMIT: usize = 50_000_000;

    /// The tensor product of `rules` (dimension 0 varies slowest).
    ///
    /// # Errors
    ///
    /// [`QuadratureError::TooLarge`] above [`TensorRule::DEFAULT_LIMIT`] points.
    pub fn new(rules: &[GaussRule]) -> Result<Self, QuadratureError> {
        Self::with_limit(rules, Self::DEFAULT_LIMIT)
    }

    /// The tensor product of `rules` (dimension 0 varies slowest), refused above `limit`
    /// points (checked before anything is allocated).
    ///
    /// # Errors
    ///
    /// [`QuadratureError::TooLarge`] if the product of the rule sizes is above `limit`.
    pub fn with_limit(rules: &[GaussRule], limit: usize) -> Result<Self, QuadratureError> {
        let points = rules.iter().fold(Count::new(1), |acc, r| {
            acc.times(Count::new(r.len() as u128))
        });
        if points.exceeds(limit as u128) {
            return Err(QuadratureError::TooLarge { points, limit });
        }
        let dims = rules.len();
        let total = points.saturating_u128() as usize;
        let mut nodes = Vec::with_capacity(total * dims);
        let mut weights = Vec::with_capacity(total);
        let mut counter = vec![0usize; dims];
        for _ in 0..total {
            let mut w = 1.0;
            for (d, r) in rules.iter().enumerate() {
                nodes.push(r.nodes[counter[d]]);
                w *= r.weights[counter[d]];
            }
            weights.push(w);
            for d in (0..dims).rev() {
                counter[d] += 1;
                if counter[d] < rules[d].len() {
                    break;
                }
                counter[d] = 0;
            }
        }
        Ok(Self {
            nodes,
            weights,
            dims,
        })
    }

    /// The `points`-point Gauss rule of each of `families`, one per dimension, and their tensor
    /// product.
    ///
    /// # Errors
    ///
    /// [`QuadratureError::ZeroPoints`] if `points == 0` (and `families` is not empty), or those
    /// of [`TensorRule::new`] and [`GaussRule::new`].
    pub fn isotropic(families: &[Family], points: usize) -> Result<Self, QuadratureError> {
        let rules = families
            .iter()
            .map(|&f| GaussRule::new(f, points))
            .collect::<Result<Vec<_>, _>>()?;
        Self::new(&rules)
    }

    /// Number of nodes: the product of the one-dimensional sizes.
    pub fn len(&self) -> usize {
        self.weights.len()
    }
    /// Whether the rule has no nodes; never the case for a product of Gauss rules.
    pub fn is_empty(&self) -> bool {
        self.weights.is_empty()
    }
    /// Coordinates of node `q`, one per dimension.
    ///
    /// # Panics
    ///
    /// If `q >= self.len()`.
    pub fn node(&self, q: usize) -> &[f64] {
        &self.nodes[q * self.dims..(q + 1) * self.dims]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tolerance::{QUADRATURE_TABLE, WEIGHT_SUM};

    fn families() -> Vec<Family> {
        vec![
            Family::Hermite,
            Family::Legendre,
            Family::laguerre(0.0).unwrap(),
            Family::laguerre(1.5).unwrap(),
            Family::jacobi(0.5, -0.3).unwrap(),
            Family::jacobi(2.0, 2.0).unwrap(),
        ]
    }

    /// Moments `E[ξ^k]` of each standard measure in closed form.
    fn moment(f: Family, k: i32) -> f64 {
        match f {
            Family::Hermite => {
                if k % 2 == 1 {
                    0.0
                } else {
                    (1..k).step_by(2).map(f64::from).product()
                }
            }
            Family::Legendre => {
                if k % 2 == 1 {
                    0.0
                } else {
                    1.0 / f64::from(k + 1)
                }
            }
            // E[X^k] for Gamma(alpha+1, 1) = (alpha+1)(alpha+2)...(alpha+k)
            Family::Laguerre { alpha } => (1..=k).map(|j| alpha + f64::from(j)).product(),
            Family::Jacobi { .. } | Family::Custom(_) => {
                unreachable!("checked against dense quadrature instead")
            }
        }
    }

    #[test]
    fn rule_is_exact_to_degree_2n_minus_1() {
        for f in families() {
            if matches!(f, Family::Jacobi { .. }) {
                continue;
            }
            for n in 1..=12 {
                let rule = GaussRule::new(f, n).unwrap();
                for k in 0..(2 * n as i32) {
                    let q = rule.integrate(|x| x.powi(k));
                    let exact = moment(f, k);
                    let scale = moment(f, k + k % 2).abs().max(1.0);
                    assert!(
                        (q - exact).abs() <= 1e-13 * scale,
                        "{f:?} n={n} k={k}: {q} vs {exact}"
                    );
                }
            }
        }
    }

    #[test]
    fn orthonormality_holds_under_the_rule() {
        for f in families() {
            let p = 8;
            let rule = GaussRule::new(f, p + 1).unwrap();
            for a in 0..=p {
                for b in 0..=p {
                    let g = rule.integrate(|x| {
                        let v = f.orthonormal(x, p);
                        v[a] * v[b]
                    });
                    let expected = if a == b { 1.0 } else { 0.0 };
                    assert!((g - expected).abs() < 1e-12, "{f:?} {a} {b}: {g}");
                }
            }
        }
    }

    #[test]
    fn closed_form_small_rules() {
        // Gauss–Legendre n = 5 (weights for dx/2): x = ±(1/3)√(5 ± 2√(10/7)), w = (322 ± 13√70)/1800.
        let r = GaussRule::new(Family::Legendre, 5).unwrap();
        let x1 = (5.0 - 2.0 * (10.0f64 / 7.0).sqrt()).sqrt() / 3.0;
        let x2 = (5.0 + 2.0 * (10.0f64 / 7.0).sqrt()).sqrt() / 3.0;
        let w1 = (322.0 + 13.0 * 70f64.sqrt()) / 1800.0;
        let w2 = (322.0 - 13.0 * 70f64.sqrt()) / 1800.0;
        let expect = [
            (-x2, w2),
            (-x1, w1),
            (0.0, 128.0 / 450.0),
            (x1, w1),
            (x2, w2),
        ];
        for (i, (x, w)) in expect.iter().enumerate() {
            assert!((r.nodes[i] - x).abs() <= QUADRATURE_TABLE * x.abs().max(1e-300) + 1e-16);
            assert!((r.weights[i] - w).abs() <= QUADRATURE_TABLE * w);
        }
        // Gauss–Hermite (probabilists') n = 4: x = ±√(3 ∓ √6), w = 1/(4(3 ∓ √6)).
        let r = GaussRule::new(Family::Hermite, 4).unwrap();
        let s6 = 6f64.sqrt();
        let expect = [
            (-(3.0 + s6).sqrt(), 1.0 / (4.0 * (3.0 + s6))),
            (-(3.0 - s6).sqrt(), 1.0 / (4.0 * (3.0 - s6))),
            ((3.0 - s6).sqrt(), 1.0 / (4.0 * (3.0 - s6))),
            ((3.0 + s6).sqrt(), 1.0 / (4.0 * (3.0 + s6))),
        ];
        for (i, (x, w)) in expect.iter().enumerate() {
            assert!((r.nodes[i] - x).abs() <= QUADRATURE_TABLE * x.abs());
            assert!((r.weights[i] - w).abs() <= QUADRATURE_TABLE * w);
        }
    }

    /// Abramowitz & Stegun, *Handbook of Mathematical Functions*, Table 25.4 (Gauss–Legendre,
    /// n = 10, weight 1 on `[-1, 1]`) and Table 25.10 (Gauss–Hermite, n = 10, weight `e^(−x²)`),
    /// 15 significant digits; converted to the probability measures U(-1,1) and N(0,1).
    #[test]
    fn published_tables_n10() {
        let legendre = [
            (0.148874338981631, 0.295524224714753),
            (0.433395394129247, 0.269266719309996),
            (0.679409568299024, 0.219086362515982),
            (0.865063366688985, 0.149451349150581),
            (0.973906528517172, 0.066671344308688),
        ];
        let r = GaussRule::new(Family::Legendre, 10).unwrap();
        for (i, (x, w)) in legendre.iter().enumerate() {
            let (xn, wn) = (r.nodes[5 + i], r.weights[5 + i]);
            assert!(
                (xn - x).abs() <= QUADRATURE_TABLE * x,
                "node {i}: {xn} vs {x}"
            );
            assert!(
                (wn - w / 2.0).abs() <= QUADRATURE_TABLE * w / 2.0,
                "weight {i}: {wn}"
            );
            // Symmetric partner.
            assert_eq!(r.nodes[4 - i], -xn);
        }
        let hermite = [
            (0.342901327223705, 0.610862633735326),
            (1.036610829789514, 0.240138611082315),
            (1.756683649299882, 0.338743944554811e-1),
            (2.53273167423279, 0.134364574678124e-2),
            (3.436159118837738, 0.764043285523262e-5),
        ];
        let r = GaussRule::new(Family::Hermite, 10).unwrap();
        let (s2, spi) = (2f64.sqrt(), std::f64::consts::PI.sqrt());
        for (i, (x, w)) in hermite.iter().enumerate() {
            let (xn, wn) = (r.nodes[5 + i] / s2, r.weights[5 + i] * spi);
            assert!(
                (xn - x).abs() <= QUADRATURE_TABLE * x,
                "node {i}: {xn} vs {x}"
            );
            assert!(
                (wn - w).abs() <= QUADRATURE_TABLE * w,
                "weight {i}: {wn} vs {w}"
            );
        }
    }

    #[test]
    fn stable_to_200_points() {
        for f in families() {
            for n in [50, 100, 200] {
                if matches!(f, Family::Laguerre { .. }) && n > 150 {
                    // The 200-point Laguerre rule's last weights are near e^-780 ~ 1e-339,
                    // below the smallest double: positivity is not representable there.
                    continue;
                }
                let r = GaussRule::new(f, n).unwrap();
                let (lo, hi) = f.support();
                assert!(r.weights.iter().all(|&w| w > 0.0), "{f:?} n={n}");
                assert!(r.nodes.iter().all(|&x| x > lo && x < hi), "{f:?} n={n}");
                assert!(r.nodes.windows(2).all(|w| w[0] < w[1]), "{f:?} n={n}");
                let sum: f64 = r.weights.iter().sum();
                assert!((sum - 1.0).abs() < WEIGHT_SUM, "{f:?} n={n}: {sum}");
            }
        }
    }

    #[test]
    fn eigensolver_matches_dense_solver() {
        for f in families() {
            for n in [1, 2, 7, 40] {
                let rec = f.recurrence(n);
                let (nodes, weights) = golub_welsch(&rec, n).unwrap();
                let mut j = nalgebra::DMatrix::<f64>::zeros(n, n);
                for k in 0..n {
                    j[(k, k)] = rec.alpha[k];
                    if k + 1 < n {
                        let s = rec.beta[k + 1].sqrt();
                        j[(k, k + 1)] = s;
                        j[(k + 1, k)] = s;
                    }
                }
                let eig = j.symmetric_eigen();
                let mut dense: Vec<(f64, f64)> = (0..n)
                    .map(|i| (eig.eigenvalues[i], eig.eigenvectors[(0, i)].powi(2)))
                    .collect();
                dense.sort_by(|a, b| a.0.total_cmp(&b.0));
                let scale = nodes.iter().fold(1.0f64, |m, x| m.max(x.abs()));
                for i in 0..n {
                    assert!((nodes[i] - dense[i].0).abs() < 1e-12 * scale, "{f:?} n={n}");
                    assert!((weights[i] - dense[i].1).abs() < 1e-12, "{f:?} n={n}");
                }
            }
        }
    }

    #[test]
    fn polished_weights_agree_with_eigenvector_weights() {
        for f in families() {
            let n = 30;
            let (_, raw) = golub_welsch(&f.recurrence(n), n).unwrap();
            let r = GaussRule::new(f, n).unwrap();
            for (a, b) in raw.iter().zip(&r.weights) {
                assert!((a - b).abs() < 1e-13, "{f:?}: {a} vs {b}");
            }
        }
    }

    #[test]
    fn tensor_rule_integrates_products() {
        let fams = [
            Family::Hermite,
            Family::Legendre,
            Family::laguerre(1.0).unwrap(),
        ];
        let rule = TensorRule::isotropic(&fams, 4).unwrap();
        assert_eq!(rule.len(), 64);
        // E[x0^2 x1^2 x2] = 1 * 1/3 * 2
        let v: f64 = (0..rule.len())
            .map(|q| {
                let x = rule.node(q);
                rule.weights[q] * x[0] * x[0] * x[1] * x[1] * x[2]
            })
            .sum();
        assert!((v - 2.0 / 3.0).abs() < 1e-14);
    }

    /// `E[y^k]` for y = (1 + x)/2 under the Jacobi measure ∝ (1 − x)ᵃ (1 + x)ᵇ on [−1, 1]:
    /// y ~ Beta(b + 1, a + 1), so `E[y^k] = Π_{i<k} (b + 1 + i) / (a + b + 2 + i)` (a product of
    /// positive factors, without the cancellation of the moments of x).
    fn jacobi_moment(a: f64, b: f64, k: i32) -> f64 {
        (0..k)
            .map(|i| (b + 1.0 + f64::from(i)) / (a + b + 2.0 + f64::from(i)))
            .product()
    }

    #[test]
    fn accepted_parameters_give_exact_rules_and_refused_ones_say_why() {
        // Laguerre alpha = 50 (the Gamma(51, 1) measure): exact to degree 2n - 1.
        let f = Family::laguerre(50.0).unwrap();
        for n in 1..=12 {
            let rule = GaussRule::new(f, n).unwrap();
            for k in 0..(2 * n as i32) {
                let (q, exact) = (rule.integrate(|x| x.powi(k)), moment(f, k));
                assert!(
                    (q - exact).abs() <= 1e-13 * exact,
                    "n={n} k={k}: {q} vs {exact}"
                );
            }
        }
        // Jacobi within the range, near both of its ends: exact against the closed form.
        for (a, b) in [(2.0, 3.0), (-0.5, 0.5), (1000.0, 0.0), (-0.999_999, 1.0)] {
            let f = Family::jacobi(a, b).unwrap();
            for n in 1..=8 {
                let rule = GaussRule::new(f, n).unwrap();
                for k in 0..(2 * n as i32) {
                    let q = rule.integrate(|x| (0.5 * (1.0 + x)).powi(k));
                    let exact = jacobi_moment(a, b, k);
                    assert!(
                        (q - exact).abs() <= 1e-12 * exact.max(1e-3),
                        "({a}, {b}) n={n} k={k}: {q} vs {exact}"
                    );
                }
            }
        }
        // Outside the ranges: refused, naming the parameter and the range, even when the
        // variant is built directly.
        let err = GaussRule::new(Family::Laguerre { alpha: 1e16 }, 5).unwrap_err();
        assert_eq!(
            err,
            QuadratureError::Family(FamilyError::LaguerreAlpha { alpha: 1e16 })
        );
        assert!(
            err.to_string()
                .contains("alpha = 1e16 is outside (-1, 1000000]"),
            "{err}"
        );
        let err = GaussRule::new(Family::Jacobi { a: 1e20, b: 0.0 }, 5).unwrap_err();
        assert!(err.to_string().contains("a = 1e20"), "{err}");
    }

    #[test]
    fn every_rule_up_to_the_maximum_passes_its_own_check() {
        let t = std::time::Instant::now();
        for f in [
            Family::Hermite,
            Family::Legendre,
            Family::laguerre(Family::MAX_LAGUERRE_ALPHA).unwrap(),
            Family::laguerre(-0.999).unwrap(),
            Family::jacobi(Family::MIN_JACOBI_PARAMETER, Family::MAX_JACOBI_PARAMETER).unwrap(),
        ] {
            let rule = GaussRule::new(f, GaussRule::MAX_POINTS).unwrap();
            assert_eq!(rule.len(), GaussRule::MAX_POINTS);
        }
        // Five 2000-point rules: O(n^2) each, well under a second apiece.
        assert!(t.elapsed().as_secs_f64() < 10.0, "{:?}", t.elapsed());
        let t = std::time::Instant::now();
        assert_eq!(
            GaussRule::new(Family::Hermite, 10_000_000),
            Err(QuadratureError::TooManyPoints {
                points: 10_000_000,
                max: GaussRule::MAX_POINTS
            })
        );
        assert!(t.elapsed().as_secs_f64() < 0.1);
    }

    #[test]
    fn the_self_check_refuses_a_wrong_rule() {
        let mut rule = GaussRule::new(Family::Legendre, 4).unwrap();
        assert_eq!(rule.self_check(), Ok(()));
        rule.weights[0] *= 1.0 + 1e-6;
        let err = rule.self_check().unwrap_err();
        assert!(
            matches!(
                err,
                QuadratureError::Inaccurate {
                    what: "weight sum",
                    ..
                }
            ),
            "{err}"
        );
        assert!(
            err.to_string().starts_with(
                "the 4-point Gauss rule of legendre is inaccurate: its weight sum is off by"
            ),
            "{err}"
        );
        let mut rule = GaussRule::new(Family::laguerre(3.0).unwrap(), 3).unwrap();
        rule.nodes[2] += 1e-3;
        let err = rule.self_check().unwrap_err();
        assert!(err.to_string().contains("laguerre(alpha = 3)"), "{err}");
        assert!(
            matches!(err, QuadratureError::Inaccurate { what: "mean", .. }),
            "{err}"
        );
        rule.nodes[2] = f64::NAN;
        assert!(rule.self_check().is_err());
    }

    #[test]
    fn huge_tensor_rules_are_refused_without_overflow() {
        let rule = GaussRule::new(Family::Hermite, 1000).unwrap();
        let rules = vec![rule; 30]; // 1000^30 = 1e90 points
        let err = TensorRule::new(&rules).unwrap_err();
        assert_eq!(
            err.to_string(),
            "a tensor rule of about 1.00e90 points is above the limit of 50000000"
        );
    }

    #[test]
    fn zero_points_and_oversized_rules_are_refused() {
        assert_eq!(
            GaussRule::new(Family::Hermite, 0),
            Err(QuadratureError::ZeroPoints)
        );
        let r = GaussRule::new(Family::Hermite, 10).unwrap();
        let rules = vec![r; 9];
        assert!(matches!(
            TensorRule::with_limit(&rules, 1000),
            Err(QuadratureError::TooLarge { .. })
        ));
    }
}
