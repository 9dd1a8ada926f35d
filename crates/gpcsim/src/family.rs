//! Orthogonal polynomial families, each defined by its three-term recurrence.
//!
//! A family is the monic recurrence of its probability measure μ,
//!
//! ```text
//! π_{k+1}(x) = (x − α_k) π_k(x) − β_k π_{k−1}(x),      π_0 = 1,  π_{−1} = 0,
//! ```
//!
//! with β₀ = μ(ℝ) = 1. The orthonormal polynomials φₖ = πₖ / ‖πₖ‖ follow from it without any
//! monomial coefficient:
//!
//! ```text
//! √β_{k+1} φ_{k+1}(x) = (x − α_k) φ_k(x) − √β_k φ_{k−1}(x),
//! ```
//!
//! and ‖πₖ‖² = β₀ β₁ ⋯ βₖ.
//!
//! | family | measure | αₖ | βₖ (k ≥ 1) |
//! |---|---|---|---|
//! | Hermite (probabilists') | N(0, 1) | 0 | k |
//! | Legendre | U(−1, 1) | 0 | k² / (4k² − 1) |
//! | Laguerre(α) | Gamma(α + 1, 1) | 2k + α + 1 | k (k + α) |
//! | Jacobi(a, b) | ∝ (1 − x)ᵃ (1 + x)ᵇ on `[−1, 1]` | (b² − a²) / ((2k+a+b) (2k+a+b+2)) | 4k (k+a) (k+b) (k+a+b) / ((2k+a+b)² (2k+a+b+1) (2k+a+b−1)) |
//!
//! For Jacobi, α₀ = (b − a) / (a + b + 2) and β₁ = 4 (a+1) (b+1) / ((a+b+2)² (a+b+3)), the
//! limits of the general formulas where they read 0/0 (a + b = 0 and a + b = −1).
//!
//! A family is *symmetric* when every αₖ is zero: then φₖ(−x) = (−1)ᵏ φₖ(x), which gives the
//! parity rule used to exclude zeros of Galerkin tensors by structure.
//!
//! ```
//! use gpcsim::family::Family;
//! // Legendre: β₁ = 1/3, so φ₁(x) = √3 x.
//! let phi = Family::Legendre.orthonormal(0.5, 1);
//! assert!((phi[1] - 0.5 * 3f64.sqrt()).abs() < 1e-15);
//! ```
//!
//! A [`Family::Custom`] family is the recurrence of any other measure, computed numerically
//! and interned ([`custom`], [`stieltjes`]); it is never assumed symmetric, so no structural
//! zero is claimed for it that its numbers do not prove.
//!
//! ## Reference
//! W. Gautschi, *Orthogonal Polynomials: Computation and Approximation*, Oxford 2004, Table 1.1.

pub mod custom;
pub mod stieltjes;

pub use custom::CustomId;

/// An Askey family of orthogonal polynomials over its probability measure.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Family {
    /// Probabilists' Hermite polynomials Heₖ, orthogonal for N(0, 1).
    Hermite,
    /// Legendre polynomials Pₖ, orthogonal for U(−1, 1).
    Legendre,
    /// Generalized Laguerre polynomials L⁽ᵅ⁾ₖ, orthogonal for Gamma(α + 1, 1); −1 < α ≤ 10⁶
    /// ([`Family::MAX_LAGUERRE_ALPHA`]).
    ///
    /// Build it with [`Family::laguerre`], which checks the parameter.
    Laguerre {
        /// The parameter α, −1 < α ≤ 10⁶ (the Gamma shape minus one).
        alpha: f64,
    },
    /// Jacobi polynomials `P^(a,b)_k`, orthogonal for the weight (1 − x)ᵃ (1 + x)ᵇ on `[−1, 1]`;
    /// −1 + 10⁻⁶ ≤ a, b ≤ 10³ ([`Family::MIN_JACOBI_PARAMETER`], [`Family::MAX_JACOBI_PARAMETER`]).
    ///
    /// Build it with [`Family::jacobi`], which checks the parameters.
    Jacobi {
        /// Exponent a of (1 − x), within the range of [`Family::jacobi`].
        a: f64,
        /// Exponent b of (1 + x), within the range of [`Family::jacobi`].
        b: f64,
    },
    /// The polynomials of a measure without an Askey family (arbitrary polynomial chaos): its
    /// recurrence, computed from a discretisation of the measure and interned (see [`custom`]).
    Custom(CustomId),
}

/// Why a family's parameters were refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum FamilyError {
    /// The Laguerre parameter α is not finite or outside `(−1, Family::MAX_LAGUERRE_ALPHA]`.
    #[error(
        "Laguerre alpha = {} is outside (-1, {}], where its Gauss rules keep their accuracy",
        show_parameter(*.alpha),
        show_parameter(Family::MAX_LAGUERRE_ALPHA)
    )]
    LaguerreAlpha {
        /// The parameter given.
        alpha: f64,
    },
    /// A Jacobi parameter is not finite or outside
    /// `[Family::MIN_JACOBI_PARAMETER, Family::MAX_JACOBI_PARAMETER]`.
    #[error(
        "Jacobi parameters a = {}, b = {}: each must lie in [{}, {}], where the Gauss rules keep their accuracy",
        show_parameter(*.a),
        show_parameter(*.b),
        show_parameter(Family::MIN_JACOBI_PARAMETER),
        show_parameter(Family::MAX_JACOBI_PARAMETER)
    )]
    JacobiParameters {
        /// The exponent a given.
        a: f64,
        /// The exponent b given.
        b: f64,
    },
    /// A discrete measure has too few points of positive weight for the terms asked, or a
    /// non-finite node or weight, or a negative weight.
    #[error(
        "a discrete measure of {nodes} nodes ({positive} of positive weight, all finite and >= 0 needed) cannot give {terms} recurrence terms"
    )]
    DiscreteMeasure {
        /// Nodes given.
        nodes: usize,
        /// Nodes of positive weight.
        positive: usize,
        /// Terms asked for.
        terms: usize,
    },
    /// Lanczos and Stieltjes disagree on a recurrence term: the discretisation is unstable.
    #[error("recurrence term {term}: Lanczos and Stieltjes differ by {difference:e} (relative)")]
    RecurrenceDisagrees {
        /// The term k.
        term: usize,
        /// The relative difference.
        difference: f64,
    },
    /// A rule of more points (or polynomials of higher degree) than a custom family's
    /// recurrence table holds accurately.
    #[error(
        "{measure}: at most {max} Gauss points (polynomial degree {max}) are accurate for this measure, {points} asked"
    )]
    TooManyPoints {
        /// The measure.
        measure: String,
        /// Points (or degree) asked for.
        points: usize,
        /// The most the table supports.
        max: usize,
    },
}

/// A parameter value for a message: its shortest digits for ordinary magnitudes, and
/// exponent notation (`1e16`, `1e-9`) for values at or above 10⁷ or below 10⁻⁴.
///
/// ```
/// use gpcsim::family::show_parameter;
/// assert_eq!(show_parameter(0.5), "0.5");
/// assert_eq!(show_parameter(1e16), "1e16");
/// ```
pub fn show_parameter(x: f64) -> String {
    if x != 0.0 && x.is_finite() && (x.abs() >= 1e7 || x.abs() < 1e-4) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

/// Monic recurrence coefficients α₀, …, αₙ₋₁ and β₀, …, βₙ₋₁ (see the
/// [module documentation](self)), as [`Family::recurrence`] returns them and
/// [`golub_welsch`](crate::quadrature::golub_welsch) takes them.
#[derive(Debug, Clone, PartialEq)]
pub struct Recurrence {
    /// αₖ for k = 0, …, n − 1.
    pub alpha: Vec<f64>,
    /// βₖ for k = 0, …, n − 1; β₀ = 1 for a probability measure.
    pub beta: Vec<f64>,
}

impl Family {
    /// Largest Laguerre α accepted: 10⁶.
    ///
    /// The Jacobi matrix of Laguerre(α) has diagonal 2k + α + 1 while its eigenvalues spread over
    /// about √α, so Golub–Welsch loses about ε √α of relative accuracy in the nodes about the mean;
    /// at α = 10⁶ a rule's weights still sum to 1 and its first two moments are right to 10⁻¹³
    /// (up to [`GaussRule::MAX_POINTS`](crate::quadrature::GaussRule::MAX_POINTS) points), at
    /// α = 10¹⁶ its first central moment is wrong by 100 %. A Gamma(k, θ) input has α = k − 1.
    pub const MAX_LAGUERRE_ALPHA: f64 = 1e6;
    /// Largest Jacobi exponent a or b accepted: 10³. Above, the measure concentrates at one end
    /// and the rules lose accuracy as ε·max(a, b); at 10³ their moments are right to 10⁻¹³, at
    /// 10⁵ only to 10⁻¹², at 10²⁰ the weights sum to 2.4.
    pub const MAX_JACOBI_PARAMETER: f64 = 1e3;
    /// Smallest Jacobi exponent a or b accepted: −1 + 10⁻⁶. Closer to −1 the weight's endpoint
    /// singularity makes the rules' moments wrong (to 10⁻⁶ at −1 + 10⁻¹⁵); from −1 + 10⁻⁶ on they
    /// are right to 10⁻¹⁰ (up to 2000 points).
    pub const MIN_JACOBI_PARAMETER: f64 = -1.0 + 1e-6;

    /// A generalized Laguerre family, validated.
    ///
    /// # Errors
    ///
    /// [`FamilyError::LaguerreAlpha`] unless `alpha` is finite, > −1 and at most
    /// [`Family::MAX_LAGUERRE_ALPHA`].
    ///
    /// ```
    /// use gpcsim::family::{Family, FamilyError};
    /// assert_eq!(Family::laguerre(0.5), Ok(Family::Laguerre { alpha: 0.5 }));
    /// assert_eq!(Family::laguerre(-1.0), Err(FamilyError::LaguerreAlpha { alpha: -1.0 }));
    /// assert_eq!(
    ///     Family::laguerre(1e16).unwrap_err().to_string(),
    ///     "Laguerre alpha = 1e16 is outside (-1, 1000000], where its Gauss rules keep their accuracy"
    /// );
    /// ```
    pub fn laguerre(alpha: f64) -> Result<Self, FamilyError> {
        let family = Family::Laguerre { alpha };
        family.validate().map(|()| family)
    }

    /// A Jacobi family, validated.
    ///
    /// # Errors
    ///
    /// [`FamilyError::JacobiParameters`] unless `a` and `b` are finite and within
    /// `[Family::MIN_JACOBI_PARAMETER, Family::MAX_JACOBI_PARAMETER]`.
    ///
    /// ```
    /// use gpcsim::family::Family;
    /// assert!(Family::jacobi(0.5, -0.5).is_ok());
    /// assert!(Family::jacobi(1e20, 0.0).is_err());
    /// assert!(Family::jacobi(-1.0, 0.0).is_err());
    /// ```
    pub fn jacobi(a: f64, b: f64) -> Result<Self, FamilyError> {
        let family = Family::Jacobi { a, b };
        family.validate().map(|()| family)
    }

    /// Checks the parameters of a family built directly from its variant: the ranges of
    /// [`Family::laguerre`] and [`Family::jacobi`]. Gauss rules are built only for valid
    /// families.
    ///
    /// # Errors
    ///
    /// [`FamilyError::LaguerreAlpha`] or [`FamilyError::JacobiParameters`].
    pub fn validate(&self) -> Result<(), FamilyError> {
        match *self {
            Family::Hermite | Family::Legendre | Family::Custom(_) => Ok(()),
            Family::Laguerre { alpha } => {
                if alpha > -1.0 && alpha <= Self::MAX_LAGUERRE_ALPHA {
                    Ok(())
                } else {
                    Err(FamilyError::LaguerreAlpha { alpha })
                }
            }
            Family::Jacobi { a, b } => {
                let range = Self::MIN_JACOBI_PARAMETER..=Self::MAX_JACOBI_PARAMETER;
                if range.contains(&a) && range.contains(&b) {
                    Ok(())
                } else {
                    Err(FamilyError::JacobiParameters { a, b })
                }
            }
        }
    }

    /// Lower-case name, as used on the command line.
    pub fn name(&self) -> &'static str {
        match self {
            Family::Hermite => "hermite",
            Family::Legendre => "legendre",
            Family::Laguerre { .. } => "laguerre",
            Family::Jacobi { .. } => "jacobi",
            Family::Custom(_) => "custom",
        }
    }

    /// The most Gauss points (and the highest polynomial degree) the family supports: `None`
    /// (no limit of its own) for the Askey families, the size of its table less one for a
    /// custom family.
    pub fn max_points(&self) -> Option<usize> {
        match self {
            Family::Custom(id) => Some(id.len() - 1),
            _ => None,
        }
    }

    /// Checks that an `n`-point rule (or polynomials up to degree `n`) are within
    /// [`Family::max_points`].
    ///
    /// # Errors
    ///
    /// [`FamilyError::TooManyPoints`].
    pub fn check_points(&self, n: usize) -> Result<(), FamilyError> {
        match (self, self.max_points()) {
            (Family::Custom(id), Some(max)) if n > max => Err(FamilyError::TooManyPoints {
                measure: id.label().to_string(),
                points: n,
                max,
            }),
            _ => Ok(()),
        }
    }

    /// Monic recurrence coefficient αₖ (see the table in the [module documentation](self)).
    pub fn alpha(&self, k: usize) -> f64 {
        let kf = k as f64;
        match *self {
            Family::Hermite | Family::Legendre => 0.0,
            Family::Custom(id) => id.alpha(k),
            Family::Laguerre { alpha } => 2.0 * kf + alpha + 1.0,
            Family::Jacobi { a, b } => {
                if k == 0 {
                    (b - a) / (a + b + 2.0)
                } else {
                    let s = 2.0 * kf + a + b;
                    (b * b - a * a) / (s * (s + 2.0))
                }
            }
        }
    }

    /// Monic recurrence coefficient βₖ; β₀ = 1 (probability measure).
    ///
    /// ```
    /// use gpcsim::family::Family;
    /// assert_eq!(Family::Hermite.beta(3), 3.0);
    /// assert!((Family::Legendre.beta(2) - 4.0 / 15.0).abs() < 1e-16);
    /// ```
    pub fn beta(&self, k: usize) -> f64 {
        if k == 0 {
            return 1.0;
        }
        let kf = k as f64;
        match *self {
            Family::Custom(id) => id.beta(k),
            Family::Hermite => kf,
            Family::Legendre => kf * kf / (4.0 * kf * kf - 1.0),
            Family::Laguerre { alpha } => kf * (kf + alpha),
            Family::Jacobi { a, b } => {
                if k == 1 {
                    // The general formula has (a+b+1)/(a+b+1), which is 0/0 at a+b = -1.
                    4.0 * (1.0 + a) * (1.0 + b) / ((2.0 + a + b).powi(2) * (3.0 + a + b))
                } else {
                    let s = 2.0 * kf + a + b;
                    4.0 * kf * (kf + a) * (kf + b) * (kf + a + b) / (s * s * (s + 1.0) * (s - 1.0))
                }
            }
        }
    }

    /// The first `n` recurrence coefficients, α₀, …, αₙ₋₁ and β₀, …, βₙ₋₁.
    ///
    /// ```
    /// use gpcsim::family::Family;
    /// let r = Family::laguerre(0.0).unwrap().recurrence(3);
    /// assert_eq!(r.alpha, [1.0, 3.0, 5.0]); // 2k + 1
    /// assert_eq!(r.beta, [1.0, 1.0, 4.0]); // β₀ = 1, then k²
    /// ```
    pub fn recurrence(&self, n: usize) -> Recurrence {
        Recurrence {
            alpha: (0..n).map(|k| self.alpha(k)).collect(),
            beta: (0..n).map(|k| self.beta(k)).collect(),
        }
    }

    /// True when all αₖ = 0 (Hermite, Legendre, and Jacobi with a = b), so that φₖ has the
    /// parity of k: φₖ(−x) = (−1)ᵏ φₖ(x). Never for a custom family: its computed αₖ are
    /// zero only to rounding, which proves no structural zero.
    pub fn is_symmetric(&self) -> bool {
        match *self {
            Family::Hermite | Family::Legendre => true,
            Family::Laguerre { .. } | Family::Custom(_) => false,
            Family::Jacobi { a, b } => a == b,
        }
    }

    /// The support `(lower, upper)` of the measure; unbounded ends are ±∞.
    pub fn support(&self) -> (f64, f64) {
        match self {
            Family::Hermite => (f64::NEG_INFINITY, f64::INFINITY),
            Family::Legendre | Family::Jacobi { .. } => (-1.0, 1.0),
            Family::Laguerre { .. } => (0.0, f64::INFINITY),
            Family::Custom(id) => id.support(),
        }
    }

    /// A description of the probability measure, for help texts and reports.
    pub fn measure(&self) -> String {
        match self {
            Family::Hermite => "N(0, 1)".to_string(),
            Family::Legendre => "U(-1, 1)".to_string(),
            Family::Laguerre { alpha } => format!("Gamma({}, 1)", alpha + 1.0),
            Family::Jacobi { a, b } => format!("(1-x)^{a} (1+x)^{b} on [-1, 1], normalized"),
            Family::Custom(id) => id.label().to_string(),
        }
    }

    /// Orthonormal polynomials φ₀(x), …, φₚ(x) into `out[0..=p]`, p = `out.len() − 1`, by the
    /// recurrence (nothing is written when `out` is empty).
    ///
    /// ```
    /// use gpcsim::family::Family;
    /// let mut v = [0.0; 3];
    /// Family::Hermite.orthonormal_into(2.0, &mut v);
    /// // He_2(x) = x^2 - 1, norm sqrt(2)
    /// assert!((v[2] - 3.0 / 2f64.sqrt()).abs() < 1e-15);
    /// ```
    pub fn orthonormal_into(&self, x: f64, out: &mut [f64]) {
        if out.is_empty() {
            return;
        }
        out[0] = 1.0;
        if out.len() == 1 {
            return;
        }
        let mut sqrt_beta_prev = 0.0; // sqrt(beta_0) multiplies phi_{-1} = 0
        let mut prev = 0.0;
        for k in 0..out.len() - 1 {
            let sqrt_beta_next = self.beta(k + 1).sqrt();
            let next = ((x - self.alpha(k)) * out[k] - sqrt_beta_prev * prev) / sqrt_beta_next;
            prev = out[k];
            out[k + 1] = next;
            sqrt_beta_prev = sqrt_beta_next;
        }
    }

    /// Allocating form of [`Family::orthonormal_into`] for degrees `0..=p`.
    pub fn orthonormal(&self, x: f64, p: usize) -> Vec<f64> {
        let mut out = vec![0.0; p + 1];
        self.orthonormal_into(x, &mut out);
        out
    }

    /// ‖πₖ‖² = β₀ β₁ ⋯ βₖ, the squared norm of the monic polynomial of degree k.
    ///
    /// ```
    /// use gpcsim::family::Family;
    /// assert_eq!(Family::Hermite.monic_norm_squared(3), 6.0); // ‖He₃‖² = 3!
    /// ```
    pub fn monic_norm_squared(&self, k: usize) -> f64 {
        (0..=k).map(|j| self.beta(j)).product()
    }

    /// Coefficients (c₀, c₁) of the standard variable ξ = c₀ φ₀ + c₁ φ₁, that is (α₀, √β₁): the
    /// mean and standard deviation of ξ under the family's measure.
    ///
    /// ```
    /// use gpcsim::family::Family;
    /// assert_eq!(Family::Hermite.xi_coefficients(), (0.0, 1.0));
    /// // Gamma(2, 1): mean 2, variance 2
    /// assert_eq!(Family::laguerre(1.0).unwrap().xi_coefficients(), (2.0, 2f64.sqrt()));
    /// ```
    pub fn xi_coefficients(&self) -> (f64, f64) {
        (self.alpha(0), self.beta(1).sqrt())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Monic polynomial πₖ by its recurrence, to compare with closed forms.
    fn monic(f: Family, k: usize, x: f64) -> f64 {
        let (mut p0, mut p1) = (0.0, 1.0);
        for j in 0..k {
            let p2 = (x - f.alpha(j)) * p1 - if j == 0 { 0.0 } else { f.beta(j) * p0 };
            p0 = p1;
            p1 = p2;
        }
        p1
    }

    #[test]
    fn hermite_and_legendre_match_closed_forms() {
        for x in [-1.3, -0.2, 0.0, 0.7, 2.1] {
            let v = Family::Hermite.orthonormal(x, 4);
            let he4 = x.powi(4) - 6.0 * x * x + 3.0;
            assert!((v[4] - he4 / 24f64.sqrt()).abs() < 1e-13);
            let v = Family::Legendre.orthonormal(x, 3);
            let p3 = 0.5 * (5.0 * x.powi(3) - 3.0 * x);
            assert!((v[3] - p3 * 7f64.sqrt()).abs() < 1e-13);
        }
    }

    #[test]
    fn laguerre_matches_closed_form() {
        // L_2^(a)(x) = ((x^2 - 2(a+2)x + (a+1)(a+2)) / 2, monic form x^2 - 2(a+2)x + (a+1)(a+2).
        let a = 0.5;
        let f = Family::laguerre(a).unwrap();
        for x in [0.1, 1.0, 3.5] {
            let m = x * x - 2.0 * (a + 2.0) * x + (a + 1.0) * (a + 2.0);
            assert!((monic(f, 2, x) - m).abs() < 1e-13);
        }
    }

    #[test]
    fn jacobi_reduces_to_legendre() {
        let j = Family::jacobi(0.0, 0.0).unwrap();
        for k in 0..6 {
            assert!((j.alpha(k) - Family::Legendre.alpha(k)).abs() < 1e-15);
            assert!((j.beta(k) - Family::Legendre.beta(k)).abs() < 1e-15);
        }
        // a + b = -1 is regular thanks to the k = 1 special case.
        let j = Family::jacobi(-0.5, -0.5).unwrap();
        assert!(j.beta(1).is_finite() && j.beta(1) > 0.0);
        assert!((j.beta(1) - 0.5).abs() < 1e-15); // Chebyshev first kind: beta_1 = 1/2
    }

    #[test]
    fn invalid_parameters_are_refused() {
        assert!(Family::laguerre(-1.0).is_err());
        assert!(Family::laguerre(f64::NAN).is_err());
        assert!(Family::laguerre(f64::INFINITY).is_err());
        assert!(Family::jacobi(0.0, -2.0).is_err());
        assert!(Family::jacobi(f64::NAN, 0.0).is_err());
    }

    #[test]
    fn parameter_ranges_are_inclusive_where_documented() {
        assert!(Family::laguerre(Family::MAX_LAGUERRE_ALPHA).is_ok());
        assert!(Family::laguerre(-0.999_999_999).is_ok());
        assert!(Family::laguerre(1.000_001e6).is_err());
        let (lo, hi) = (Family::MIN_JACOBI_PARAMETER, Family::MAX_JACOBI_PARAMETER);
        assert!(Family::jacobi(lo, hi).is_ok());
        assert!(Family::jacobi(hi, lo).is_ok());
        assert!(Family::jacobi(-0.999_999_9, 0.0).is_err());
        assert!(Family::jacobi(0.0, 1000.5).is_err());
        // The variants can be built directly; validate() applies the same ranges.
        assert!(Family::Laguerre { alpha: 1e16 }.validate().is_err());
        assert!(Family::Jacobi { a: 1e20, b: 0.0 }.validate().is_err());
        assert_eq!(
            Family::Jacobi { a: 1e20, b: 0.0 }
                .validate()
                .unwrap_err()
                .to_string(),
            "Jacobi parameters a = 1e20, b = 0: each must lie in [-0.999999, 1000], where the Gauss rules keep their accuracy"
        );
        assert!(Family::Hermite.validate().is_ok());
    }
}
