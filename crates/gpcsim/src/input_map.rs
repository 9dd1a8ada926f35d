//! The inputs as a function of an independent germ: x = T(ξ), one germ variable per input.
//!
//! Every method of gpcsim works on an independent germ ξ = (ξ₁, …, ξₙ) and reaches the inputs
//! x through this map. Three kinds of map are offered:
//!
//! ```text
//! native germ (default)    x_j = a_j + b_j ξ_j                 ξ_j of x_j's own Askey family
//! germ = "hermite"         x_j = F_j⁻¹(Φ(ξ_j))                 ξ_j standard normal
//! [correlation]            z = L ξ,  x_j = F_j⁻¹(Φ(z_j))        ξ standard normal, R = L Lᵀ
//! ```
//!
//! Φ is the standard normal CDF, F_j the CDF of input j and L the lower Cholesky factor of the
//! correlated inputs' normal-copula correlation matrix R (the Gaussian copula, or Nataf
//! transform). For a normal input F_j⁻¹(Φ(z)) = μ_j + σ_j z, so all-normal correlated inputs map
//! linearly, x = μ + D·L·ξ (D = diag σ), and stochastic Galerkin stays exact: each input's PCE
//! has first-order coefficients on several germ variables. Any other marginal makes T a
//! non-polynomial function of ξ: collocation and Monte Carlo evaluate it pointwise (exactly),
//! Galerkin projects it onto the basis by a Gauss rule and is flagged approximate
//! ([`InputMap::approximations`]).
//!
//! **Correlation kinds.** A Pearson matrix is accepted only when every correlated input is
//! normal (then R is the given matrix). A Spearman (rank) matrix ρ_S is accepted for any
//! marginals; ranks are invariant under the monotone maps F_j⁻¹∘Φ, and for the normal copula
//!
//! ```text
//! R_ij = 2 sin(π ρ_S,ij / 6)
//! ```
//!
//! (Pearson 1904; Kruskal 1958). Nataf with a *Pearson* target for non-normal marginals would
//! need the solution of an integral equation per pair and is refused
//! ([`InputMapError::PearsonNeedsNormal`]).
//!
//! **Germ ↔ input.** Germ variable j belongs to input j. Within a correlated block, in the order
//! the block lists its inputs, z_j = Σ_{k ≤ j} L_jk ξ_k: germ variable j is the part of input j
//! that is independent of the inputs listed before it (the Cholesky, or Rosenblatt, ordering).
//! Sobol' indices computed from the PCE are the germ's indices: for dependent inputs they are
//! not the inputs' own (which are defined in several inequivalent ways), and depend on that
//! ordering.
//!
//! **Inverse map.** A table of inputs x (a design run elsewhere, points to evaluate a
//! surrogate at) is taken back to the germ by [`InputMap::inverse`]:
//!
//! ```text
//! native germ        ξ_j = (x_j − a_j) / b_j
//! germ = "hermite"   ξ_j = Φ⁻¹(F_j(x_j))
//! [correlation]      z_j = Φ⁻¹(F_j(x_j))  (z_j = (x_j − μ_j)/σ_j for a normal input),  ξ = L⁻¹ z
//! ```
//!
//! (all-normal Cholesky: ξ = L⁻¹ D⁻¹ (x − μ)), L⁻¹ z by forward substitution. A coordinate
//! that is not finite or lies outside its input's support is refused
//! ([`InputMapError::OutsideSupport`]). T⁻¹(T(ξ)) = ξ holds to the conditioning of the CDFs:
//! an error of one ulp in F(x) ≈ 1 moves ξ by ε/φ(ξ), 10⁻⁹ at ξ = 6. For an empirical input
//! without smoothing (a discrete measure) F is a step function: T⁻¹ returns the germ of the
//! upper end of x's step, one germ point of the many that map to x.
//!
//! **Tails.** Φ(z) rounds to 1 for z ≳ 8.3; the probability fed to F⁻¹ is clamped between
//! [`PROBABILITY_FLOOR`] and 1 − ε/2, so unbounded marginals saturate at about their
//! 1 − 10⁻¹⁶ quantile there, a region of germ probability below 10⁻¹⁶.
//!
//! ```
//! use gpcsim::distribution::Normal;
//! use gpcsim::input_map::{Correlation, CorrelationKind, InputMap};
//! use gpcsim::system::Input;
//! let inputs = vec![
//!     Input { name: "a".into(), distribution: Normal::new(1.0, 2.0).unwrap().into() },
//!     Input { name: "b".into(), distribution: Normal::new(-1.0, 0.5).unwrap().into() },
//! ];
//! let r = Correlation::new(vec!["a".into(), "b".into()], vec![vec![1.0, 0.6], vec![0.6, 1.0]],
//!     CorrelationKind::Pearson);
//! let map = InputMap::new(&inputs, &[], Some(&r)).unwrap();
//! assert!(map.is_linear());
//! // x_b = μ_b + σ_b (0.6 ξ_a + 0.8 ξ_b)
//! let (shift, slopes) = map.linear(1).unwrap();
//! assert_eq!(shift, -1.0);
//! assert!((slopes[0] - 0.3).abs() < 1e-15 && (slopes[1] - 0.4).abs() < 1e-15);
//! assert_eq!(map.map(&[0.0, 0.0]), vec![1.0, -1.0]);
//! ```
//!
//! ## Reference
//!
//! - A. Nataf, *Détermination des distributions de probabilités dont les marges sont données*,
//!   C. R. Acad. Sci. Paris 225 (1962) 42–43.
//! - P.-L. Liu, A. Der Kiureghian, *Multivariate distribution models with prescribed marginals
//!   and covariances*, Probabilistic Engineering Mechanics 1 (1986) 105–112.
//! - K. Pearson, *Mathematical contributions to the theory of evolution XIII: on the theory of
//!   contingency*, Drapers' Company Research Memoirs, 1904 (the 2 sin(π ρ_S / 6) relation).
//! - D. Xiu, G. E. Karniadakis, *The Wiener–Askey polynomial chaos for stochastic differential
//!   equations*, SIAM J. Sci. Comput. 24 (2002) 619–644 (isoprobabilistic germs).

use crate::distribution::Distribution;
use crate::family::Family;
use crate::system::Input;
use statrs::distribution::ContinuousCDF;

/// A matrix entry counts as symmetric when its mirror differs by at most this: a matrix typed
/// by hand is symmetric exactly; this only forgives the last digit of a 15-digit value.
pub const SYMMETRY: f64 = 1e-12;

/// A diagonal entry counts as 1 within this, for the same reason as [`SYMMETRY`].
pub const UNIT_DIAGONAL: f64 = 1e-12;

/// A Cholesky pivot (squared) below this refuses the matrix as not positive definite: such a
/// matrix is singular within round-off, and L⁻¹ would amplify round-off by more than 10⁶.
pub const PIVOT_FLOOR: f64 = 1e-12;

/// The smallest probability fed to an inverse CDF: Φ(−37.5), far below anything a Gauss rule or
/// a sample reaches, keeps quantiles of unbounded marginals finite.
pub const PROBABILITY_FLOOR: f64 = 1e-300;

/// A value x_j counts as inside its support when it is at most this far (relative to
/// max(1, |bound|)) beyond a bound: the forward map clamps F⁻¹ at the bounds, and data written
/// with 15 digits may round just outside.
pub const SUPPORT_SLACK: f64 = 1e-12;

/// The germ of one input.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum Germ {
    /// The input's own Askey family, mapped affinely (exact everywhere).
    #[default]
    Native,
    /// A standard normal germ, x = F⁻¹(Φ(ξ)) (the isoprobabilistic transform).
    Hermite,
}

impl Germ {
    /// The model-file spelling.
    pub fn name(&self) -> &'static str {
        match self {
            Germ::Native => "native",
            Germ::Hermite => "hermite",
        }
    }
}

/// What a correlation matrix measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum CorrelationKind {
    /// Linear (Pearson) correlation; only for all-normal inputs.
    Pearson,
    /// Rank (Spearman) correlation; any marginals.
    Spearman,
}

impl CorrelationKind {
    /// The model-file spelling.
    pub fn name(&self) -> &'static str {
        match self {
            CorrelationKind::Pearson => "pearson",
            CorrelationKind::Spearman => "spearman",
        }
    }
}

/// A correlation matrix over named inputs, as given (checked by [`InputMap::new`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Correlation {
    /// The correlated inputs, in the order of the matrix's rows (the Cholesky order).
    pub inputs: Vec<String>,
    /// The matrix, row by row.
    pub matrix: Vec<Vec<f64>>,
    /// What it measures.
    pub kind: CorrelationKind,
}

impl Correlation {
    /// A correlation `matrix` of `kind` over `inputs` (row order).
    pub fn new(inputs: Vec<String>, matrix: Vec<Vec<f64>>, kind: CorrelationKind) -> Self {
        Self {
            inputs,
            matrix,
            kind,
        }
    }
}

/// Why an input map was refused. Every message names the inputs concerned.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum InputMapError {
    /// More germs given than inputs.
    #[error("{germs} germs given for {inputs} inputs")]
    GermCount {
        /// Germs given.
        germs: usize,
        /// Inputs of the system.
        inputs: usize,
    },
    /// The correlation names an input the system does not have.
    #[error("correlation: unknown input `{name}`")]
    UnknownInput {
        /// The name.
        name: String,
    },
    /// The correlation names an input twice.
    #[error("correlation: input `{name}` is listed twice")]
    RepeatedInput {
        /// The name.
        name: String,
    },
    /// Fewer than two inputs correlated.
    #[error("correlation needs at least 2 inputs, got {got}")]
    TooFewInputs {
        /// Inputs listed.
        got: usize,
    },
    /// The matrix does not have one row per input.
    #[error("correlation matrix has {rows} rows, expected {expected} (one per input of {inputs})")]
    WrongRows {
        /// Rows given.
        rows: usize,
        /// Inputs listed.
        expected: usize,
        /// The inputs, comma-separated.
        inputs: String,
    },
    /// A row does not have one entry per input.
    #[error("correlation matrix row of `{input}` has {got} entries, expected {expected}")]
    WrongColumns {
        /// The row's input.
        input: String,
        /// Entries given.
        got: usize,
        /// Inputs listed.
        expected: usize,
    },
    /// An entry is not finite.
    #[error("correlation of `{first}` and `{second}` is {value}, not a finite number")]
    NotFinite {
        /// Row input.
        first: String,
        /// Column input.
        second: String,
        /// The entry.
        value: f64,
    },
    /// A diagonal entry is not 1.
    #[error("correlation of `{input}` with itself is {value}, must be 1")]
    DiagonalNotOne {
        /// The input.
        input: String,
        /// The entry.
        value: f64,
    },
    /// An off-diagonal entry outside [−1, 1].
    #[error("correlation of `{first}` and `{second}` is {value}, outside [-1, 1]")]
    OutOfRange {
        /// Row input.
        first: String,
        /// Column input.
        second: String,
        /// The entry.
        value: f64,
    },
    /// `matrix[i][j] != matrix[j][i]`.
    #[error(
        "correlation matrix is not symmetric: `{first}`,`{second}` is {upper} but `{second}`,`{first}` is {lower}"
    )]
    NotSymmetric {
        /// Row input of the upper entry.
        first: String,
        /// Column input of the upper entry.
        second: String,
        /// `matrix[i][j]`.
        upper: f64,
        /// `matrix[j][i]`.
        lower: f64,
    },
    /// The (normal-copula) matrix is not positive definite.
    #[error(
        "correlation matrix of {inputs} is not positive definite{after} (Cholesky fails at `{at}`)"
    )]
    NotPositiveDefinite {
        /// The inputs, comma-separated.
        inputs: String,
        /// The input whose pivot failed.
        at: String,
        /// Empty, or a note that the failing matrix is the Spearman-converted one.
        after: &'static str,
    },
    /// An input value that is not finite or lies outside its input's support, so that no germ
    /// point maps to it.
    #[error("input `{input}`: {value} is outside the support [{low}, {high}]")]
    OutsideSupport {
        /// The input.
        input: String,
        /// The value given.
        value: f64,
        /// Lower end of the support.
        low: f64,
        /// Upper end of the support.
        high: f64,
    },
    /// A Pearson correlation on a non-normal input.
    #[error(
        "Pearson correlation needs normal inputs, but `{input}` is {distribution}; give kind = \"spearman\""
    )]
    PearsonNeedsNormal {
        /// The input.
        input: String,
        /// Its distribution.
        distribution: String,
    },
}

/// How one input is reached from the germ.
#[derive(Debug, Clone, PartialEq)]
enum Transform {
    /// x = shift + scale · ξ on the input's own family.
    Affine { shift: f64, scale: f64 },
    /// x = mean + std · z (a normal input on a normal germ).
    Normal { mean: f64, std: f64 },
    /// x = F⁻¹(Φ(z)).
    Iso,
}

/// A correlated block: inputs `members` with z = L ξ over them.
#[derive(Debug, Clone, PartialEq)]
struct Block {
    members: Vec<usize>,
    /// Lower Cholesky factor, row-major k × k.
    cholesky: Vec<f64>,
    kind: CorrelationKind,
}

/// The map x = T(ξ) from an independent germ to the inputs (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct InputMap {
    distributions: Vec<Distribution>,
    names: Vec<String>,
    germs: Vec<Germ>,
    transforms: Vec<Transform>,
    block: Option<Block>,
    /// The correlation as given (for writing it back, e.g. into a surrogate file).
    correlation: Option<Correlation>,
}

fn standard_normal() -> statrs::distribution::Normal {
    statrs::distribution::Normal::standard()
}

/// Φ(z), the standard normal CDF, to a few ulps (statrs 0.19's is off by 1.4 · 10⁻¹¹ at z = 1).
///
/// With x = |z|/√2: for x < 1 the all-positive series
/// erf x = (2/√π) e^(−x²) Σₙ 2ⁿ x^(2n+1) / (1·3···(2n+1)) (A&S 7.1.6), no cancellation;
/// beyond, the continued fraction erfc x = (e^(−x²)/√π) / (x + (1/2)/(x + 1/(x + (3/2)/(x + …))))
/// (A&S 7.1.14), evaluated backwards from 200 terms, which keeps full relative accuracy in the
/// lower tail.
fn phi(z: f64) -> f64 {
    if z.is_nan() {
        return z;
    }
    let x = z.abs() / std::f64::consts::SQRT_2;
    let erfc = if x < 1.0 {
        let (mut term, mut sum, mut n) = (x, x, 0.0);
        while term > 1e-17 * sum {
            n += 1.0;
            term *= 2.0 * x * x / (2.0 * n + 1.0);
            sum += term;
        }
        1.0 - std::f64::consts::FRAC_2_SQRT_PI * (-x * x).exp() * sum
    } else {
        let mut f = x;
        for n in (1..=200).rev() {
            f = x + 0.5 * n as f64 / f;
        }
        (-x * x).exp() / (std::f64::consts::PI.sqrt() * f)
    };
    if z < 0.0 {
        0.5 * erfc
    } else {
        1.0 - 0.5 * erfc
    }
}

/// Φ⁻¹(p), the standard normal quantile, to the conditioning of the problem: statrs's
/// quantile refined by two Newton steps on [`phi`] in the lower half (where Φ keeps full
/// relative accuracy); the upper half by symmetry, Φ⁻¹(p) = −Φ⁻¹(1 − p), with 1 − p exact for
/// p ≥ 1/2 (Sterbenz). `p` must lie in (0, 1).
fn phi_inverse(p: f64) -> f64 {
    if p > 0.5 {
        return -phi_inverse(1.0 - p);
    }
    let mut z = standard_normal().inverse_cdf(p);
    for _ in 0..2 {
        let density = (-0.5 * z * z).exp() / (2.0 * std::f64::consts::PI).sqrt();
        if density > 0.0 {
            z -= (phi(z) - p) / density;
        }
    }
    z
}

impl InputMap {
    /// The default map: independent inputs, each on its own family's germ.
    pub fn independent(inputs: &[Input]) -> Self {
        Self::new(inputs, &[], None).expect("independent native germs always map")
    }

    /// The map of `inputs` with per-input `germs` (missing ones native; a correlated input's
    /// germ is Hermite whatever is given) and an optional `correlation`.
    ///
    /// # Errors
    ///
    /// [`InputMapError`]: more germs than inputs, or a correlation that names unknown or
    /// repeated inputs, has the wrong size, a non-finite entry, a diagonal ≠ 1, an entry
    /// outside [−1, 1], is not symmetric, is not positive definite (after the Spearman
    /// conversion, for Spearman), or is Pearson on a non-normal input.
    pub fn new(
        inputs: &[Input],
        germs: &[Germ],
        correlation: Option<&Correlation>,
    ) -> Result<Self, InputMapError> {
        let n = inputs.len();
        if germs.len() > n {
            return Err(InputMapError::GermCount {
                germs: germs.len(),
                inputs: n,
            });
        }
        let mut germs: Vec<Germ> = (0..n)
            .map(|j| germs.get(j).copied().unwrap_or_default())
            .collect();
        let block = match correlation {
            Some(c) => Some(Self::block(inputs, c)?),
            None => None,
        };
        if let Some(b) = &block {
            for &j in &b.members {
                germs[j] = Germ::Hermite;
            }
        }
        let transforms = inputs
            .iter()
            .zip(&germs)
            .map(|(input, germ)| {
                let d = &input.distribution;
                match germ {
                    Germ::Native => {
                        let (shift, scale) = d.affine_map();
                        Transform::Affine { shift, scale }
                    }
                    Germ::Hermite if d.family() == Family::Hermite => Transform::Normal {
                        mean: d.mean(),
                        std: d.variance().sqrt(),
                    },
                    Germ::Hermite => Transform::Iso,
                }
            })
            .collect();
        // `clone`, not a copy: distributions built from data need not stay `Copy`.
        #[allow(clippy::clone_on_copy)]
        let distributions = inputs.iter().map(|i| i.distribution.clone()).collect();
        Ok(Self {
            distributions,
            names: inputs.iter().map(|i| i.name.clone()).collect(),
            germs,
            transforms,
            block,
            correlation: correlation.cloned(),
        })
    }

    fn block(inputs: &[Input], c: &Correlation) -> Result<Block, InputMapError> {
        let k = c.inputs.len();
        if k < 2 {
            return Err(InputMapError::TooFewInputs { got: k });
        }
        let mut members = Vec::with_capacity(k);
        for name in &c.inputs {
            let j = inputs
                .iter()
                .position(|i| &i.name == name)
                .ok_or_else(|| InputMapError::UnknownInput { name: name.clone() })?;
            if members.contains(&j) {
                return Err(InputMapError::RepeatedInput { name: name.clone() });
            }
            members.push(j);
        }
        let listed = c.inputs.join(", ");
        if c.matrix.len() != k {
            return Err(InputMapError::WrongRows {
                rows: c.matrix.len(),
                expected: k,
                inputs: listed,
            });
        }
        for (row, name) in c.matrix.iter().zip(&c.inputs) {
            if row.len() != k {
                return Err(InputMapError::WrongColumns {
                    input: name.clone(),
                    got: row.len(),
                    expected: k,
                });
            }
        }
        let name = |i: usize| c.inputs[i].clone();
        for i in 0..k {
            for j in 0..k {
                let v = c.matrix[i][j];
                if !v.is_finite() {
                    return Err(InputMapError::NotFinite {
                        first: name(i),
                        second: name(j),
                        value: v,
                    });
                }
            }
        }
        for i in 0..k {
            let v = c.matrix[i][i];
            if (v - 1.0).abs() > UNIT_DIAGONAL {
                return Err(InputMapError::DiagonalNotOne {
                    input: name(i),
                    value: v,
                });
            }
        }
        for i in 0..k {
            for j in i + 1..k {
                let (upper, lower) = (c.matrix[i][j], c.matrix[j][i]);
                for v in [upper, lower] {
                    if v.abs() > 1.0 {
                        let (first, second) = if v == upper { (i, j) } else { (j, i) };
                        return Err(InputMapError::OutOfRange {
                            first: name(first),
                            second: name(second),
                            value: v,
                        });
                    }
                }
                if (upper - lower).abs() > SYMMETRY {
                    return Err(InputMapError::NotSymmetric {
                        first: name(i),
                        second: name(j),
                        upper,
                        lower,
                    });
                }
            }
        }
        if c.kind == CorrelationKind::Pearson {
            for &j in &members {
                if inputs[j].distribution.family() != Family::Hermite {
                    return Err(InputMapError::PearsonNeedsNormal {
                        input: inputs[j].name.clone(),
                        distribution: inputs[j].distribution.describe(),
                    });
                }
            }
        }
        // The normal copula's correlation (symmetrised from the upper triangle).
        let mut r = vec![0.0; k * k];
        for i in 0..k {
            r[i * k + i] = 1.0;
            for j in i + 1..k {
                let v = match c.kind {
                    CorrelationKind::Pearson => c.matrix[i][j],
                    CorrelationKind::Spearman => {
                        2.0 * (std::f64::consts::PI * c.matrix[i][j] / 6.0).sin()
                    }
                };
                r[i * k + j] = v;
                r[j * k + i] = v;
            }
        }
        let cholesky = cholesky(&r, k).map_err(|at| InputMapError::NotPositiveDefinite {
            inputs: listed,
            at: name(at),
            after: match c.kind {
                CorrelationKind::Pearson => "",
                CorrelationKind::Spearman => " after the Spearman-to-normal conversion",
            },
        })?;
        Ok(Block {
            members,
            cholesky,
            kind: c.kind,
        })
    }

    /// Whether the map was built over exactly `inputs` (names and distributions, in order).
    pub fn is_over(&self, inputs: &[Input]) -> bool {
        self.names.len() == inputs.len()
            && inputs
                .iter()
                .zip(self.names.iter().zip(&self.distributions))
                .all(|(i, (n, d))| &i.name == n && &i.distribution == d)
    }

    /// Number of inputs (and germ variables).
    pub fn len(&self) -> usize {
        self.germs.len()
    }

    /// Whether there are no inputs.
    pub fn is_empty(&self) -> bool {
        self.germs.is_empty()
    }

    /// Each input's germ (correlated inputs have [`Germ::Hermite`]).
    pub fn germs(&self) -> &[Germ] {
        &self.germs
    }

    /// The family of each germ variable: the input's own for a native germ, Hermite otherwise.
    pub fn germ_families(&self) -> Vec<Family> {
        self.germs
            .iter()
            .zip(&self.distributions)
            .map(|(g, d)| match g {
                Germ::Native => d.family(),
                Germ::Hermite => Family::Hermite,
            })
            .collect()
    }

    /// Whether the inputs are independent (no correlation block).
    pub fn is_independent(&self) -> bool {
        self.block.is_none()
    }

    /// Whether every germ is the input's own (the map of [`InputMap::independent`]).
    pub fn is_native(&self) -> bool {
        self.block.is_none() && self.germs.iter().all(|g| *g == Germ::Native)
    }

    /// Whether input `j` is an affine function of the germ.
    pub fn is_linear_in(&self, j: usize) -> bool {
        !matches!(self.transforms[j], Transform::Iso)
    }

    /// Whether T is affine (Galerkin then represents every input monomial exactly).
    pub fn is_linear(&self) -> bool {
        (0..self.len()).all(|j| self.is_linear_in(j))
    }

    /// The correlated inputs in Cholesky order, with the normal copula's lower factor L
    /// (row-major), if any.
    pub fn cholesky(&self) -> Option<(Vec<usize>, &[f64])> {
        self.block
            .as_ref()
            .map(|b| (b.members.clone(), b.cholesky.as_slice()))
    }

    /// x_j = shift + Σ_k slopes_k ξ_k when input `j` is affine in the germ, else `None`.
    pub fn linear(&self, j: usize) -> Option<(f64, Vec<f64>)> {
        let mut slopes = vec![0.0; self.len()];
        match self.transforms[j] {
            Transform::Affine { shift, scale } => {
                slopes[j] = scale;
                Some((shift, slopes))
            }
            Transform::Normal { mean, std } => {
                match self.block_row(j) {
                    Some((b, row)) => {
                        let k = b.members.len();
                        for c in 0..=row {
                            slopes[b.members[c]] = std * b.cholesky[row * k + c];
                        }
                    }
                    None => slopes[j] = std,
                }
                Some((mean, slopes))
            }
            Transform::Iso => None,
        }
    }

    fn block_row(&self, j: usize) -> Option<(&Block, usize)> {
        let b = self.block.as_ref()?;
        b.members.iter().position(|&m| m == j).map(|row| (b, row))
    }

    /// z_j: the standard normal (or, for native germs, standard) variable that input `j` is a
    /// function of.
    fn z(&self, j: usize, xi: &[f64]) -> f64 {
        match self.block_row(j) {
            Some((b, row)) => {
                let k = b.members.len();
                (0..=row)
                    .map(|c| b.cholesky[row * k + c] * xi[b.members[c]])
                    .sum()
            }
            None => xi[j],
        }
    }

    /// Input `j` at germ point `xi` (all germ variables).
    pub fn input(&self, j: usize, xi: &[f64]) -> f64 {
        let z = self.z(j, xi);
        match self.transforms[j] {
            Transform::Affine { shift, scale } => shift + scale * z,
            Transform::Normal { mean, std } => mean + std * z,
            Transform::Iso => {
                let p = phi(z).clamp(PROBABILITY_FLOOR, 1.0 - f64::EPSILON / 2.0);
                self.distributions[j]
                    .inverse_cdf(p)
                    .expect("a probability clamped inside (0, 1) has a quantile")
            }
        }
    }

    /// x = T(ξ) into `x` (one per input).
    pub fn map_into(&self, xi: &[f64], x: &mut [f64]) {
        for (j, out) in x.iter_mut().enumerate().take(self.len()) {
            *out = self.input(j, xi);
        }
    }

    /// x = T(ξ).
    pub fn map(&self, xi: &[f64]) -> Vec<f64> {
        let mut x = vec![0.0; self.len()];
        self.map_into(xi, &mut x);
        x
    }

    /// The standard germ value of germ variable `j` at probability `p` (for quasi-random
    /// sampling by inversion): Φ⁻¹(p) for Hermite germs, the input's standardised quantile for
    /// native ones.
    ///
    /// # Errors
    ///
    /// If `p` is outside [0, 1].
    pub fn germ_quantile(
        &self,
        j: usize,
        p: f64,
    ) -> Result<f64, crate::distribution::DistributionError> {
        match self.germs[j] {
            Germ::Native => {
                let d = &self.distributions[j];
                Ok(d.to_standard(d.inverse_cdf(p)?))
            }
            Germ::Hermite => {
                if !(0.0..=1.0).contains(&p) {
                    return Err(
                        crate::distribution::DistributionError::ProbabilityOutOfRange { p },
                    );
                }
                Ok(standard_normal().inverse_cdf(p))
            }
        }
    }

    /// One draw of germ variable `j` from `rng`.
    pub fn sample_germ<R: rand::Rng + ?Sized>(&self, j: usize, rng: &mut R) -> f64 {
        use rand_distr::Distribution as _;
        match self.germs[j] {
            Germ::Native => {
                let d = &self.distributions[j];
                d.to_standard(d.sample(rng))
            }
            Germ::Hermite => rand_distr::StandardNormal.sample(rng),
        }
    }

    /// The input names, in germ order.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// The input distributions (the marginals), in germ order.
    pub fn distributions(&self) -> &[Distribution] {
        &self.distributions
    }

    /// The correlation as given, if any.
    pub fn correlation(&self) -> Option<&Correlation> {
        self.correlation.as_ref()
    }

    /// The distributions whose standard variables are the germ: the input's own for a native
    /// germ, N(0, 1) for a Hermite germ. Designs and fits over the germ use these, in the
    /// coordinates of [`InputMap::to_germ_units`].
    pub fn germ_distributions(&self) -> Vec<Distribution> {
        // `clone`, not a copy: distributions built from data need not stay `Copy`.
        #[allow(clippy::clone_on_copy)]
        self.germs
            .iter()
            .zip(&self.distributions)
            .map(|(g, d)| match g {
                Germ::Native => d.clone(),
                Germ::Hermite => crate::distribution::Normal::new(0.0, 1.0)
                    .expect("N(0, 1) is valid")
                    .into(),
            })
            .collect()
    }

    /// A point in the units of [`InputMap::germ_distributions`] → the inputs x: native
    /// coordinates are already inputs and are kept bit for bit; the others go through T.
    pub fn from_germ_units(&self, g: &[f64]) -> Vec<f64> {
        // A Hermite germ's unit is N(0, 1), its own standard variable (no germ law to build).
        let xi: Vec<f64> = g
            .iter()
            .zip(self.germs.iter().zip(&self.distributions))
            .map(|(&v, (germ, d))| match germ {
                Germ::Native => d.to_standard(v),
                Germ::Hermite => v,
            })
            .collect();
        (0..self.len())
            .map(|j| match self.germs[j] {
                Germ::Native => g[j],
                Germ::Hermite => self.input(j, &xi),
            })
            .collect()
    }

    /// The inputs x → the point in the units of [`InputMap::germ_distributions`]: x_j itself
    /// for a native germ, ξ_j = (T⁻¹(x))_j for a Hermite germ.
    ///
    /// # Errors
    ///
    /// As [`InputMap::inverse`].
    pub fn to_germ_units(&self, x: &[f64]) -> Result<Vec<f64>, InputMapError> {
        let mut g = self.inverse(x)?;
        for (j, v) in g.iter_mut().enumerate() {
            if self.germs[j] == Germ::Native {
                *v = x[j];
            }
        }
        Ok(g)
    }

    /// ξ = T⁻¹(x), the germ point of the inputs `x` (one per input; see the module docs).
    ///
    /// # Errors
    ///
    /// [`InputMapError::OutsideSupport`] for a coordinate that is not finite or lies outside
    /// its input's support (beyond [`SUPPORT_SLACK`]).
    ///
    /// # Panics
    ///
    /// If `x` does not have one value per input.
    pub fn inverse(&self, x: &[f64]) -> Result<Vec<f64>, InputMapError> {
        assert_eq!(x.len(), self.len(), "one value per input");
        // z_j: the standard germ value of each input on its own.
        let mut z = Vec::with_capacity(x.len());
        for (j, &v) in x.iter().enumerate() {
            let d = &self.distributions[j];
            let (low, high) = d.support();
            let slack = |b: f64| SUPPORT_SLACK * b.abs().max(1.0);
            if !(v.is_finite() && v >= low - slack(low) && v <= high + slack(high)) {
                return Err(InputMapError::OutsideSupport {
                    input: self.names[j].clone(),
                    value: v,
                    low,
                    high,
                });
            }
            z.push(match self.transforms[j] {
                Transform::Affine { shift, scale } => (v - shift) / scale,
                Transform::Normal { mean, std } => (v - mean) / std,
                Transform::Iso => {
                    let p = d.cdf(v).clamp(PROBABILITY_FLOOR, 1.0 - f64::EPSILON / 2.0);
                    phi_inverse(p)
                }
            });
        }
        // ξ = L⁻¹ z over the correlated block, by forward substitution in Cholesky order.
        if let Some(b) = &self.block {
            let k = b.members.len();
            let zb: Vec<f64> = b.members.iter().map(|&m| z[m]).collect();
            let mut xi = vec![0.0; k];
            for row in 0..k {
                let s: f64 = (0..row).map(|c| b.cholesky[row * k + c] * xi[c]).sum();
                xi[row] = (zb[row] - s) / b.cholesky[row * k + row];
            }
            for (row, &m) in b.members.iter().enumerate() {
                z[m] = xi[row];
            }
        }
        Ok(z)
    }

    /// One germ point ξ (one value per input) drawn from `rng`, germ variable by germ variable
    /// ([`InputMap::sample_germ`]).
    pub fn sample_germ_point<R: rand::Rng + ?Sized>(&self, rng: &mut R, xi: &mut [f64]) {
        for (j, v) in xi.iter_mut().enumerate().take(self.len()) {
            *v = self.sample_germ(j, rng);
        }
    }

    /// One line per approximation the map forces on stochastic Galerkin (empty when T is
    /// affine).
    pub fn approximations(&self) -> Vec<String> {
        let nonlinear: Vec<&str> = (0..self.len())
            .filter(|&j| !self.is_linear_in(j))
            .map(|j| self.names[j].as_str())
            .collect();
        if nonlinear.is_empty() {
            Vec::new()
        } else {
            vec![format!(
                "inputs {} are non-polynomial functions of the germ (x = F^-1(Phi(z))), projected onto the basis by a Gauss rule",
                nonlinear.join(", ")
            )]
        }
    }

    /// One line per germ variable saying which input it belongs to, and a note that Sobol'
    /// indices are the germ's; empty for independent native germs.
    pub fn germ_notes(&self) -> Vec<String> {
        if self.is_native() {
            return Vec::new();
        }
        let mut notes = Vec::new();
        for (j, name) in self.names.iter().enumerate() {
            let family = match self.germs[j] {
                Germ::Native => "native",
                Germ::Hermite => "standard normal",
            };
            let line = match self.block_row(j) {
                Some((_, 0)) => format!(
                    "germ {} ({family}) belongs to input {name}: first of its correlated group",
                    j + 1
                ),
                Some((b, row)) => {
                    let before: Vec<&str> = b.members[..row]
                        .iter()
                        .map(|&m| self.names[m].as_str())
                        .collect();
                    format!(
                        "germ {} ({family}) belongs to input {name}: the part of {name} independent of {}",
                        j + 1,
                        before.join(", ")
                    )
                }
                None => format!("germ {} ({family}) belongs to input {name}", j + 1),
            };
            notes.push(line);
        }
        if let Some(b) = &self.block {
            notes.push(format!(
                "inputs are dependent ({} correlation, Gaussian copula): Sobol' indices are those of the independent germ, in the Cholesky order above",
                b.kind.name()
            ));
        }
        notes
    }
}

/// Lower Cholesky factor of the symmetric k × k `r` (row-major); `Err(i)` at the first pivot
/// not above [`PIVOT_FLOOR`].
fn cholesky(r: &[f64], k: usize) -> Result<Vec<f64>, usize> {
    let mut l = vec![0.0; k * k];
    for i in 0..k {
        for j in 0..=i {
            let s: f64 = (0..j).map(|c| l[i * k + c] * l[j * k + c]).sum();
            if i == j {
                let pivot = r[i * k + i] - s;
                if pivot <= PIVOT_FLOOR {
                    return Err(i);
                }
                l[i * k + i] = pivot.sqrt();
            } else {
                l[i * k + j] = (r[i * k + j] - s) / l[j * k + j];
            }
        }
    }
    Ok(l)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::distribution::{Gamma, Normal, Uniform};

    fn input(name: &str, d: Distribution) -> Input {
        Input {
            name: name.into(),
            distribution: d,
        }
    }

    #[test]
    fn phi_matches_reference_values() {
        // 0.5 erfc(−z/√2) from CPython's math.erfc (Cody-accurate, ≈ 1 ulp).
        let table = [
            (-30.0, 4.906713927148764e-198),
            (-8.0, 6.220960574271819e-16),
            (-5.0, 2.866515718791946e-07),
            (-3.6, 0.000159108590157534),
            (-3.5, 0.00023262907903552504),
            (-2.0, 0.02275013194817922),
            (-1.42, 0.07780384052654642),
            (-1.41, 0.07926984145339241),
            (1.42, 0.9221961594734536),
            (-0.9, 0.1840601253467595),
            (-1.0, 0.15865525393145707),
            (-0.3, 0.3820885778110474),
            (0.0, 0.5),
            (0.3, 0.6179114221889526),
            (1.0, 0.8413447460685429),
            (2.0, 0.9772498680518208),
            (3.5, 0.9997673709209645),
            (5.0, 0.9999997133484281),
            (8.0, 0.9999999999999993),
        ];
        for (z, want) in table {
            let got = phi(z);
            assert!(
                (got - want).abs() <= 1e-14 * want,
                "Φ({z}) = {got}, want {want}"
            );
        }
    }

    #[test]
    fn cholesky_reproduces_the_matrix() {
        let r = [1.0, 0.5, 0.2, 0.5, 1.0, -0.3, 0.2, -0.3, 1.0];
        let l = cholesky(&r, 3).unwrap();
        for i in 0..3 {
            for j in 0..3 {
                let v: f64 = (0..3).map(|c| l[i * 3 + c] * l[j * 3 + c]).sum();
                assert!((v - r[i * 3 + j]).abs() < 1e-15);
            }
        }
        assert_eq!(cholesky(&[1.0, 1.0, 1.0, 1.0], 2), Err(1));
    }

    #[test]
    fn hermite_germ_on_uniform_is_its_cdf_transform() {
        let inputs = [input("u", Uniform::new(2.0, 4.0).unwrap().into())];
        let map = InputMap::new(&inputs, &[Germ::Hermite], None).unwrap();
        assert_eq!(map.germ_families(), vec![Family::Hermite]);
        assert!(!map.is_linear());
        // Φ(0) = 1/2 → the median 3; Φ(1) = 0.841344746068543 (A&S table 26.1).
        assert!((map.map(&[0.0])[0] - 3.0).abs() < 1e-15);
        let v = map.map(&[1.0])[0];
        assert!(
            (v - (2.0 + 2.0 * 0.841_344_746_068_543)).abs() < 1e-12,
            "{v}"
        );
        // The extreme tails stay finite.
        assert!(map.map(&[40.0])[0] <= 4.0 && map.map(&[-40.0])[0] >= 2.0);
    }

    /// A uniform and a gamma input with Spearman correlation 0.5 (Nataf over a normal copula).
    fn uniform_gamma_spearman() -> InputMap {
        let inputs = [
            input("u", Uniform::new(0.0, 1.0).unwrap().into()),
            input("g", Gamma::new(2.0, 1.0).unwrap().into()),
        ];
        let c = Correlation::new(
            vec!["u".into(), "g".into()],
            vec![vec![1.0, 0.5], vec![0.5, 1.0]],
            CorrelationKind::Spearman,
        );
        InputMap::new(&inputs, &[], Some(&c)).unwrap()
    }

    #[test]
    fn spearman_converts_to_the_normal_copula() {
        let map = uniform_gamma_spearman();
        let (_, l) = map.cholesky().unwrap();
        // 2 sin(π/12) = (√6 − √2)/2
        let r = (6f64.sqrt() - 2f64.sqrt()) / 2.0;
        assert!((l[2] - r).abs() < 1e-15);
        assert!(map.approximations()[0].contains("u, g"));
        assert_eq!(map.germ_notes().len(), 3);
    }

    #[test]
    fn pearson_refuses_non_normal_inputs() {
        let inputs = [
            input("a", Normal::new(0.0, 1.0).unwrap().into()),
            input("g", Gamma::new(2.0, 1.0).unwrap().into()),
        ];
        let c = Correlation::new(
            vec!["a".into(), "g".into()],
            vec![vec![1.0, 0.5], vec![0.5, 1.0]],
            CorrelationKind::Pearson,
        );
        let e = InputMap::new(&inputs, &[], Some(&c)).unwrap_err();
        assert!(matches!(e, InputMapError::PearsonNeedsNormal { ref input, .. } if input == "g"));
    }

    /// ε/φ(ξ) per germ coordinate: one ulp of a probability near 1 moves Φ⁻¹ by this, the
    /// conditioning of the round trip through F and F⁻¹.
    fn conditioning(xi: f64) -> f64 {
        let density = (-0.5 * xi * xi).exp() / (2.0 * std::f64::consts::PI).sqrt();
        f64::EPSILON * (1.0 + xi.abs()) / density
    }

    /// The marginals' F(F⁻¹(p)) = p only to this, absolute: the lognormal and truncated normal
    /// go through statrs's normal CDF, off by 1.4 · 10⁻¹¹ at z = 1 (see [`phi`]), divided by
    /// the truncated mass; it moves ξ by this/φ(ξ).
    const MARGINAL_CDF: f64 = 1e-10;

    /// The round-trip error allowed at germ coordinate z: 64 × the conditioning (Φ, F⁻¹, F and
    /// Φ⁻¹ are each accurate to a few ulps of their result) plus the marginals' CDF error.
    fn allowed(z: f64) -> f64 {
        let density = (-0.5 * z * z).exp() / (2.0 * std::f64::consts::PI).sqrt();
        64.0 * conditioning(z) + MARGINAL_CDF / density
    }

    fn round_trip(map: &InputMap, points: usize, spread: f64) -> f64 {
        use rand::SeedableRng;
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(3);
        let mut worst: f64 = 0.0;
        for _ in 0..points {
            // Germ draws, the normal ones spread wider to reach into the tails.
            let mut xi = vec![0.0; map.len()];
            map.sample_germ_point(&mut rng, &mut xi);
            for (v, g) in xi.iter_mut().zip(map.germs()) {
                if *g == Germ::Hermite {
                    *v *= spread;
                }
            }
            let x = map.map(&xi);
            let back = map.inverse(&x).unwrap();
            // A correlated coordinate carries the conditioning of every z before it.
            let bound: f64 = (0..map.len()).map(|j| allowed(map.z(j, &xi))).sum();
            for (a, b) in back.iter().zip(&xi) {
                let e = (a - b).abs();
                assert!(
                    e <= bound,
                    "xi {xi:?} -> x {x:?} -> {back:?}: error {e:e} > {bound:e}"
                );
                worst = worst.max(e / bound);
            }
        }
        worst
    }

    #[test]
    fn the_inverse_map_undoes_the_map() {
        use crate::distribution::{Beta, LogNormal, Triangular, TruncatedNormal, Weibull};
        // Cholesky: all normal, linear.
        let normals = [
            input("a", Normal::new(1.0, 2.0).unwrap().into()),
            input("b", Normal::new(-1.0, 0.5).unwrap().into()),
            input("c", Normal::new(3.0, 0.1).unwrap().into()),
        ];
        let r = Correlation::new(
            vec!["c".into(), "a".into(), "b".into()],
            vec![
                vec![1.0, 0.5, -0.3],
                vec![0.5, 1.0, 0.2],
                vec![-0.3, 0.2, 1.0],
            ],
            CorrelationKind::Pearson,
        );
        let map = InputMap::new(&normals, &[], Some(&r)).unwrap();
        round_trip(&map, 2000, 2.0);
        // Linear: no CDF in the way, round-off of the substitution only.
        for xi in [[0.3, -1.2, 2.5], [-4.0, 0.0, 1e-3]] {
            let back = map.inverse(&map.map(&xi)).unwrap();
            for (a, b) in back.iter().zip(&xi) {
                assert!((a - b).abs() <= 1e-14 * (1.0 + b.abs()) * 8.0, "{a} vs {b}");
            }
        }
        // Nataf: non-normal marginals, Spearman; plus an independent Hermite germ and a native one.
        let mixed = [
            input("l", LogNormal::new(0.1, 0.4).unwrap().into()),
            input("u", Uniform::new(2.0, 4.0).unwrap().into()),
            input("w", Weibull::new(1.5, 2.0).unwrap().into()),
            input("t", Triangular::new(0.0, 0.3, 1.0).unwrap().into()),
            input(
                "n",
                TruncatedNormal::new(0.0, 1.0, -1.0, 2.0).unwrap().into(),
            ),
            input("g", Gamma::new(2.5, 1.5).unwrap().into()),
            input("b", Beta::new(2.0, 3.0, 0.0, 1.0).unwrap().into()),
        ];
        let r = Correlation::new(
            vec!["l".into(), "u".into(), "w".into()],
            vec![
                vec![1.0, 0.6, 0.3],
                vec![0.6, 1.0, -0.2],
                vec![0.3, -0.2, 1.0],
            ],
            CorrelationKind::Spearman,
        );
        let germs = [
            Germ::Native,
            Germ::Native,
            Germ::Native,
            Germ::Hermite,
            Germ::Hermite,
            Germ::Native,
            Germ::Native,
        ];
        let map = InputMap::new(&mixed, &germs, Some(&r)).unwrap();
        let worst = round_trip(&map, 2000, 1.5);
        assert!(worst < 1.0);
        // Native-germ coordinates (gamma, beta) come back to round-off; to_germ_units keeps
        // their x; from_germ_units inverts it.
        let x = map.map(&[0.3, -1.0, 0.5, 1.2, -0.7, 0.4, -0.2]);
        let g = map.to_germ_units(&x).unwrap();
        assert_eq!((g[5], g[6]), (x[5], x[6]));
        for (a, b) in map.from_germ_units(&g).iter().zip(&x) {
            assert!((a - b).abs() <= 1e-12 * b.abs().max(1.0), "{a} vs {b}");
        }
    }

    #[test]
    fn phi_inverse_inverts_phi() {
        for &z in &[
            -37.0, -20.0, -8.0, -3.0, -1.0, -1e-3, 0.0, 0.5, 2.0, 5.0, 8.0,
        ] {
            let back = phi_inverse(phi(z));
            let bound = if z > 0.0 {
                conditioning(z)
            } else {
                1e-14 * z.abs().max(1.0)
            };
            assert!((back - z).abs() <= 4.0 * bound, "{z}: {back}");
        }
    }

    #[test]
    fn the_inverse_refuses_points_outside_the_support() {
        let map = uniform_gamma_spearman();
        let e = map.inverse(&[0.5, -0.1]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "input `g`: -0.1 is outside the support [0, inf]"
        );
        assert!(map.inverse(&[f64::NAN, 1.0]).is_err());
        assert!(map.inverse(&[1.5, 1.0]).is_err());
        // The bounds themselves map to finite (saturated) germ values.
        assert!(
            map.inverse(&[1.0, 0.0])
                .unwrap()
                .iter()
                .all(|v| v.is_finite())
        );
    }
}
