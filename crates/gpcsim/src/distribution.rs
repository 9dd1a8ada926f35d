//! Distributions of independent uncertain inputs and their Askey families.
//!
//! Each distribution is an affine image x = a + b ξ of a *standard variable* ξ whose density is
//! the weight of one Askey family (Xiu & Karniadakis 2002, Table 4.1):
//!
//! | distribution | standard variable ξ | map x = a + b ξ | family |
//! |---|---|---|---|
//! | Normal(μ, σ) | N(0, 1) | x = μ + σ ξ | probabilists' Hermite |
//! | Uniform(l, h) | U(−1, 1) | x = (l + h)/2 + (h − l)/2 · ξ | Legendre |
//! | Gamma(k, θ) | Gamma(k, 1) | x = θ ξ | Laguerre, α = k − 1 |
//! | Beta(α, β, l, h) | density ∝ (1 − ξ)ᵝ⁻¹ (1 + ξ)ᵅ⁻¹ on `[−1, 1]` | x = (l + h)/2 + (h − l)/2 · ξ | Jacobi, a = β − 1, b = α − 1 |
//!
//! Beta(α, β, l, h) has density ∝ (x − l)ᵅ⁻¹ (h − x)ᵝ⁻¹ on `[l, h]`.
//!
//! ```
//! use gpcsim::distribution::{Distribution, Gamma};
//! use gpcsim::family::Family;
//! let d: Distribution = Gamma::new(2.0, 3.0).unwrap().into();
//! assert_eq!(d.family(), Family::Laguerre { alpha: 1.0 });
//! assert_eq!(d.affine_map(), (0.0, 3.0)); // x = 3 ξ
//! assert_eq!((d.mean(), d.variance()), (6.0, 18.0)); // k θ, k θ²
//! ```
//!
//! Beyond the Askey scheme (arbitrary polynomial chaos, aPC): [`LogNormal`],
//! [`TruncatedNormal`], [`Weibull`] and [`Triangular`] inputs are standardised,
//! x = mean + std · z, and their family is [`Family::Custom`]: the orthogonal polynomials of the
//! law of z, whose recurrence is computed from a high-accuracy discretisation of the measure
//! (see each type and [`crate::family::custom`]). The input is affine in its germ z, so
//! Galerkin projections stay exact. [`Exponential`] is Gamma(1, 1/λ), Laguerre with α = 0.
//!
//! | distribution | family | accurate Gauss points (= highest degree) |
//! |---|---|---|
//! | LogNormal(μ, σ), 0 < σ ≤ 2 | custom | [`LogNormal::max_points`]: ⌊8/σ⌋ within 3..=30 |
//! | TruncatedNormal(μ, σ, l, h) | custom | 50 |
//! | Exponential(λ) | Laguerre(0) | 2000 |
//! | Weibull(k, λ), 0.5 ≤ k ≤ 100 | custom | [`Weibull::max_points`]: ⌊15 k⌋ within 3..=30 |
//! | Triangular(l, c, h) | custom | 60 |
//! | Empirical(data, none) | custom (the data's own measure) | d − 1 (d distinct values), at most 30 |
//! | Empirical(data, kde) | custom (Gaussian kernel, Silverman bandwidth) | 30 |
//!
//! Rules of more points are refused ([`crate::family::FamilyError::TooManyPoints`]).
//!
//! ## Reference
//! D. Xiu, G. E. Karniadakis, *The Wiener–Askey polynomial chaos for stochastic differential
//! equations*, SIAM J. Sci. Comput. 24 (2002) 619–644; S. Oladyshkin, W. Nowak, *Data-driven
//! uncertainty quantification using the arbitrary polynomial chaos expansion*, Reliab. Eng.
//! Syst. Saf. 106 (2012) 179–190.

mod discretise;
mod empirical;
mod exponential;
mod lognormal;
mod triangular;
mod truncated_normal;
mod weibull;

pub use empirical::{Empirical, Smoothing};
pub use exponential::Exponential;
pub use lognormal::LogNormal;
pub use triangular::Triangular;
pub use truncated_normal::TruncatedNormal;
pub use weibull::Weibull;

use crate::family::{Family, FamilyError};
use rand::Rng;
use rand_distr::Distribution as _;
use statrs::distribution::{Continuous, ContinuousCDF};

/// Why a distribution's parameters were refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum DistributionError {
    /// A parameter is NaN or infinite.
    #[error("parameter {name} = {value} is not a finite number")]
    NotFinite {
        /// The parameter's name: `"mean"`, `"std"`, `"low"`, `"high"`, `"shape"`, `"scale"`,
        /// `"alpha"` or `"beta"`.
        name: &'static str,
        /// The value given.
        value: f64,
    },
    /// The standard deviation of a normal distribution is ≤ 0.
    #[error("standard deviation must be > 0, got {std}")]
    NonPositiveStd {
        /// The standard deviation given.
        std: f64,
    },
    /// `low >= high` for a uniform or beta distribution.
    #[error("low must be < high, got low = {low}, high = {high}")]
    EmptyInterval {
        /// The lower end given.
        low: f64,
        /// The upper end given.
        high: f64,
    },
    /// The shape of a gamma distribution is ≤ 0.
    #[error("gamma shape must be > 0, got {shape}")]
    NonPositiveShape {
        /// The shape given.
        shape: f64,
    },
    /// The scale of a gamma distribution is ≤ 0.
    #[error("gamma scale must be > 0, got {scale}")]
    NonPositiveScale {
        /// The scale given.
        scale: f64,
    },
    /// A shape parameter of a beta distribution is ≤ 0.
    #[error("beta parameters must be > 0, got alpha = {alpha}, beta = {beta}")]
    NonPositiveBetaParameter {
        /// The shape α given.
        alpha: f64,
        /// The shape β given.
        beta: f64,
    },
    /// The shape of a gamma distribution is above 10⁶ + 1, beyond which its Laguerre rules
    /// (α = shape − 1, see [`Family::MAX_LAGUERRE_ALPHA`]) lose accuracy.
    #[error(
        "gamma shape must be at most {} (its Laguerre Gauss rules lose accuracy beyond), got {}",
        crate::family::show_parameter(Family::MAX_LAGUERRE_ALPHA + 1.0),
        crate::family::show_parameter(*.shape)
    )]
    ShapeTooLarge {
        /// The shape given.
        shape: f64,
    },
    /// A shape parameter of a beta distribution is outside `[10⁻⁶, 1001]`, where its Jacobi
    /// rules (a = β − 1, b = α − 1, see [`Family::jacobi`]) keep their accuracy.
    #[error(
        "beta {name} must lie in [{}, {}] (its Jacobi Gauss rules lose accuracy outside), got {}",
        crate::family::show_parameter(1e-6), // Family::MIN_JACOBI_PARAMETER + 1, without its rounding
        crate::family::show_parameter(Family::MAX_JACOBI_PARAMETER + 1.0),
        crate::family::show_parameter(*.value)
    )]
    BetaParameterOutOfRange {
        /// `"alpha"` or `"beta"`.
        name: &'static str,
        /// The value given.
        value: f64,
    },
    /// The σ of a lognormal distribution is ≤ 0.
    #[error("lognormal sigma must be > 0, got {sigma}")]
    NonPositiveSigma {
        /// The σ given.
        sigma: f64,
    },
    /// The σ of a lognormal distribution is so large that too few of its moments are usable.
    #[error(
        "lognormal sigma must be at most {max} (its moments grow as exp(k^2 sigma^2 / 2)), got {sigma}"
    )]
    SigmaTooLarge {
        /// The σ given.
        sigma: f64,
        /// The largest accepted, [`LogNormal::MAX_SIGMA`].
        max: f64,
    },
    /// A truncated normal keeps no representable probability between its bounds.
    #[error(
        "truncation to [{low}, {high}] leaves no probability in f64 for normal(mean={mean}, std={std})"
    )]
    NoMass {
        /// The lower bound.
        low: f64,
        /// The upper bound.
        high: f64,
        /// The mean of the untruncated normal.
        mean: f64,
        /// Its standard deviation.
        std: f64,
    },
    /// The rate of an exponential distribution is ≤ 0.
    #[error("exponential rate must be > 0, got {rate}")]
    NonPositiveRate {
        /// The rate given.
        rate: f64,
    },
    /// The shape of a Weibull distribution is ≤ 0.
    #[error("weibull shape must be > 0, got {shape}")]
    NonPositiveWeibullShape {
        /// The shape given.
        shape: f64,
    },
    /// The shape of a Weibull distribution is outside the range where its polynomials are
    /// accurate.
    #[error(
        "weibull shape must lie in [{min}, {max}] (its polynomials lose accuracy outside), got {shape}"
    )]
    WeibullShapeOutOfRange {
        /// The shape given.
        shape: f64,
        /// [`Weibull::MIN_SHAPE`].
        min: f64,
        /// [`Weibull::MAX_SHAPE`].
        max: f64,
    },
    /// The mode of a triangular distribution is outside `[low, high]`.
    #[error(
        "triangular mode must lie in [low, high], got low = {low}, mode = {mode}, high = {high}"
    )]
    ModeOutsideInterval {
        /// The lower end.
        low: f64,
        /// The mode.
        mode: f64,
        /// The upper end.
        high: f64,
    },
    /// Empirical data with fewer than two distinct values.
    #[error("empirical data need at least 2 distinct values, got {distinct}")]
    TooFewDistinct {
        /// The number of distinct values.
        distinct: usize,
    },
    /// The recurrence of a non-Askey measure could not be computed.
    #[error("its orthogonal polynomials: {0}")]
    Family(#[from] FamilyError),
    /// [`Distribution::inverse_cdf`] was given a probability outside `[0, 1]` (or NaN).
    #[error("probability must lie in [0, 1], got {p}")]
    ProbabilityOutOfRange {
        /// The probability given.
        p: f64,
    },
}

fn finite(name: &'static str, value: f64) -> Result<f64, DistributionError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(DistributionError::NotFinite { name, value })
    }
}

/// Normal distribution N(μ, σ²) with mean μ and standard deviation σ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Normal {
    mean: f64,
    std: f64,
}

impl Normal {
    /// A normal distribution; `mean` must be finite, `std` finite and positive.
    ///
    /// # Errors
    ///
    /// [`DistributionError::NotFinite`] or [`DistributionError::NonPositiveStd`].
    ///
    /// ```
    /// use gpcsim::distribution::{Normal, DistributionError};
    /// assert!(Normal::new(1.0, 0.5).is_ok());
    /// assert_eq!(Normal::new(1.0, -0.5), Err(DistributionError::NonPositiveStd { std: -0.5 }));
    /// ```
    pub fn new(mean: f64, std: f64) -> Result<Self, DistributionError> {
        let mean = finite("mean", mean)?;
        let std = finite("std", std)?;
        if std <= 0.0 {
            return Err(DistributionError::NonPositiveStd { std });
        }
        Ok(Self { mean, std })
    }
    /// The mean μ.
    pub fn mean(&self) -> f64 {
        self.mean
    }
    /// The standard deviation σ > 0.
    pub fn std(&self) -> f64 {
        self.std
    }
}

/// Uniform distribution on `[l, h]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Uniform {
    low: f64,
    high: f64,
}

impl Uniform {
    /// A uniform distribution; requires `low < high`, both finite.
    ///
    /// # Errors
    ///
    /// [`DistributionError::NotFinite`] or [`DistributionError::EmptyInterval`].
    ///
    /// ```
    /// use gpcsim::distribution::{DistributionError, Uniform};
    /// assert_eq!(Uniform::new(2.0, 6.0).unwrap().high(), 6.0);
    /// assert_eq!(
    ///     Uniform::new(1.0, 1.0),
    ///     Err(DistributionError::EmptyInterval { low: 1.0, high: 1.0 })
    /// );
    /// ```
    pub fn new(low: f64, high: f64) -> Result<Self, DistributionError> {
        let low = finite("low", low)?;
        let high = finite("high", high)?;
        if low >= high {
            return Err(DistributionError::EmptyInterval { low, high });
        }
        Ok(Self { low, high })
    }
    /// The lower end l.
    pub fn low(&self) -> f64 {
        self.low
    }
    /// The upper end h.
    pub fn high(&self) -> f64 {
        self.high
    }
}

/// Gamma distribution with shape k and scale θ: density ∝ `x^(k−1) e^(−x/θ)` for x > 0; mean
/// k θ, variance k θ².
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gamma {
    shape: f64,
    scale: f64,
}

impl Gamma {
    /// A gamma distribution; requires `0 < shape ≤ 10⁶ + 1` and `scale > 0`, both finite (the
    /// shape's bound is that of its Laguerre family, [`Family::MAX_LAGUERRE_ALPHA`] + 1).
    ///
    /// # Errors
    ///
    /// [`DistributionError::NotFinite`], [`DistributionError::NonPositiveShape`],
    /// [`DistributionError::ShapeTooLarge`] or [`DistributionError::NonPositiveScale`].
    ///
    /// ```
    /// use gpcsim::distribution::{DistributionError, Gamma};
    /// assert!(Gamma::new(50.0, 1.0).is_ok());
    /// assert_eq!(Gamma::new(1e16, 1.0), Err(DistributionError::ShapeTooLarge { shape: 1e16 }));
    /// ```
    pub fn new(shape: f64, scale: f64) -> Result<Self, DistributionError> {
        let shape = finite("shape", shape)?;
        let scale = finite("scale", scale)?;
        if shape <= 0.0 {
            return Err(DistributionError::NonPositiveShape { shape });
        }
        if Family::laguerre(shape - 1.0).is_err() {
            return Err(DistributionError::ShapeTooLarge { shape });
        }
        if scale <= 0.0 {
            return Err(DistributionError::NonPositiveScale { scale });
        }
        Ok(Self { shape, scale })
    }
    /// The shape k.
    pub fn shape(&self) -> f64 {
        self.shape
    }
    /// The scale θ.
    pub fn scale(&self) -> f64 {
        self.scale
    }
}

/// Beta distribution on `[l, h]`: density ∝ (x − l)ᵅ⁻¹ (h − x)ᵝ⁻¹.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Beta {
    alpha: f64,
    beta: f64,
    low: f64,
    high: f64,
}

impl Beta {
    /// A beta distribution; requires `alpha` and `beta` in `[10⁻⁶, 1001]` (the range of its
    /// Jacobi family, [`Family::jacobi`], shifted by one) and `low < high`, all finite.
    ///
    /// # Errors
    ///
    /// [`DistributionError::NotFinite`], [`DistributionError::NonPositiveBetaParameter`],
    /// [`DistributionError::BetaParameterOutOfRange`] or [`DistributionError::EmptyInterval`].
    ///
    /// ```
    /// use gpcsim::distribution::{Beta, Distribution};
    /// use gpcsim::family::Family;
    /// let d: Distribution = Beta::new(2.0, 3.0, -1.0, 4.0).unwrap().into();
    /// assert_eq!(d.family(), Family::Jacobi { a: 2.0, b: 1.0 });
    /// assert_eq!(d.mean(), 1.0); // l + (h − l) α / (α + β)
    /// ```
    pub fn new(alpha: f64, beta: f64, low: f64, high: f64) -> Result<Self, DistributionError> {
        let alpha = finite("alpha", alpha)?;
        let beta = finite("beta", beta)?;
        let low = finite("low", low)?;
        let high = finite("high", high)?;
        if alpha <= 0.0 || beta <= 0.0 {
            return Err(DistributionError::NonPositiveBetaParameter { alpha, beta });
        }
        for (name, value) in [("alpha", alpha), ("beta", beta)] {
            let exponent = value - 1.0;
            if !(Family::MIN_JACOBI_PARAMETER..=Family::MAX_JACOBI_PARAMETER).contains(&exponent) {
                return Err(DistributionError::BetaParameterOutOfRange { name, value });
            }
        }
        if low >= high {
            return Err(DistributionError::EmptyInterval { low, high });
        }
        Ok(Self {
            alpha,
            beta,
            low,
            high,
        })
    }
    /// The shape α (exponent of x − l, plus one).
    pub fn alpha(&self) -> f64 {
        self.alpha
    }
    /// The shape β (exponent of h − x, plus one).
    pub fn beta(&self) -> f64 {
        self.beta
    }
    /// The lower end l.
    pub fn low(&self) -> f64 {
        self.low
    }
    /// The upper end h.
    pub fn high(&self) -> f64 {
        self.high
    }
}

/// An independent uncertain input: one of the distributions of the Wiener–Askey scheme (see the
/// [module documentation](self)).
///
/// Build one from a validated parameter struct with `From`/`into()`.
///
/// ```
/// use gpcsim::distribution::{Distribution, Uniform};
/// use gpcsim::family::Family;
/// let d: Distribution = Uniform::new(2.0, 6.0).unwrap().into();
/// assert_eq!(d.family(), Family::Legendre);
/// assert_eq!(d.affine_map(), (4.0, 2.0)); // x = 4 + 2 ξ
/// assert_eq!(d.from_standard(0.5), 5.0);
/// assert_eq!(d.to_standard(3.0), -0.5);
/// assert_eq!(d.inverse_cdf(0.25).unwrap(), 3.0);
/// assert_eq!(d.describe(), "uniform(low=2, high=6)");
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Distribution {
    /// Normal; standard variable N(0, 1), Hermite polynomials.
    Normal(Normal),
    /// Uniform; standard variable U(−1, 1), Legendre polynomials.
    Uniform(Uniform),
    /// Gamma; standard variable Gamma(k, 1), Laguerre polynomials.
    Gamma(Gamma),
    /// Beta; standard variable on `[−1, 1]`, Jacobi polynomials.
    Beta(Beta),
    /// Lognormal; standardised variable, custom family (aPC).
    LogNormal(LogNormal),
    /// Truncated normal; standardised variable, custom family (aPC).
    TruncatedNormal(TruncatedNormal),
    /// Exponential; standard variable Exp(1), Laguerre polynomials with α = 0.
    Exponential(Exponential),
    /// Weibull; standardised variable, custom family (aPC).
    Weibull(Weibull),
    /// Triangular; standardised variable, custom family (aPC).
    Triangular(Triangular),
    /// Empirical (data, optionally kernel-smoothed); standardised variable, custom family (aPC).
    Empirical(Empirical),
}

impl From<Normal> for Distribution {
    fn from(d: Normal) -> Self {
        Distribution::Normal(d)
    }
}
impl From<Uniform> for Distribution {
    fn from(d: Uniform) -> Self {
        Distribution::Uniform(d)
    }
}
impl From<Gamma> for Distribution {
    fn from(d: Gamma) -> Self {
        Distribution::Gamma(d)
    }
}
impl From<Beta> for Distribution {
    fn from(d: Beta) -> Self {
        Distribution::Beta(d)
    }
}
impl From<LogNormal> for Distribution {
    fn from(d: LogNormal) -> Self {
        Distribution::LogNormal(d)
    }
}
impl From<TruncatedNormal> for Distribution {
    fn from(d: TruncatedNormal) -> Self {
        Distribution::TruncatedNormal(d)
    }
}
impl From<Exponential> for Distribution {
    fn from(d: Exponential) -> Self {
        Distribution::Exponential(d)
    }
}
impl From<Weibull> for Distribution {
    fn from(d: Weibull) -> Self {
        Distribution::Weibull(d)
    }
}
impl From<Empirical> for Distribution {
    fn from(d: Empirical) -> Self {
        Distribution::Empirical(d)
    }
}
impl From<Triangular> for Distribution {
    fn from(d: Triangular) -> Self {
        Distribution::Triangular(d)
    }
}

impl Distribution {
    /// The Askey family orthogonal with respect to the law of the standard variable: Hermite,
    /// Legendre, Laguerre with α = k − 1 for Gamma(k, θ), Jacobi with a = β − 1, b = α − 1 for
    /// Beta(α, β, l, h).
    pub fn family(&self) -> Family {
        match self {
            Distribution::Normal(_) => Family::Hermite,
            Distribution::Uniform(_) => Family::Legendre,
            Distribution::Gamma(g) => Family::Laguerre {
                alpha: g.shape - 1.0,
            },
            Distribution::Beta(b) => Family::Jacobi {
                a: b.beta - 1.0,
                b: b.alpha - 1.0,
            },
            Distribution::LogNormal(d) => d.family(),
            Distribution::TruncatedNormal(d) => d.family(),
            Distribution::Exponential(_) => Family::Laguerre { alpha: 0.0 },
            Distribution::Weibull(d) => d.family(),
            Distribution::Triangular(d) => d.family(),
            Distribution::Empirical(d) => d.family(),
        }
    }

    /// `(shift, scale)` of the affine map x = shift + scale · ξ from the standard variable.
    pub fn affine_map(&self) -> (f64, f64) {
        match self {
            Distribution::Normal(n) => (n.mean, n.std),
            Distribution::Uniform(u) => (0.5 * (u.low + u.high), 0.5 * (u.high - u.low)),
            Distribution::Gamma(g) => (0.0, g.scale),
            Distribution::Beta(b) => (0.5 * (b.low + b.high), 0.5 * (b.high - b.low)),
            Distribution::Exponential(e) => (0.0, 1.0 / e.rate()),
            // aPC: the standardised variable z = (x − mean)/std.
            _ => (self.mean(), self.variance().sqrt()),
        }
    }

    /// The input value x = shift + scale · ξ for a value ξ of the standard variable.
    pub fn from_standard(&self, xi: f64) -> f64 {
        let (shift, scale) = self.affine_map();
        shift + scale * xi
    }

    /// The standard variable ξ = (x − shift) / scale for an input value x.
    pub fn to_standard(&self, x: f64) -> f64 {
        let (shift, scale) = self.affine_map();
        (x - shift) / scale
    }

    /// The support `(low, high)` in physical units (±∞ where unbounded).
    ///
    /// ```
    /// use gpcsim::distribution::{Distribution, Triangular};
    /// let d: Distribution = Triangular::new(1.0, 2.0, 5.0).unwrap().into();
    /// assert_eq!(d.support(), (1.0, 5.0));
    /// ```
    pub fn support(&self) -> (f64, f64) {
        match self {
            Distribution::Normal(_) => (f64::NEG_INFINITY, f64::INFINITY),
            Distribution::Uniform(u) => (u.low, u.high),
            Distribution::Gamma(_) | Distribution::Exponential(_) => (0.0, f64::INFINITY),
            Distribution::LogNormal(_) | Distribution::Weibull(_) => (0.0, f64::INFINITY),
            Distribution::Beta(b) => (b.low, b.high),
            Distribution::TruncatedNormal(d) => (d.low(), d.high()),
            Distribution::Triangular(d) => (d.low(), d.high()),
            Distribution::Empirical(d) => d.support(),
        }
    }

    /// The mean `E[X]`.
    pub fn mean(&self) -> f64 {
        match self {
            Distribution::Normal(n) => n.mean,
            Distribution::Uniform(u) => 0.5 * (u.low + u.high),
            Distribution::Gamma(g) => g.shape * g.scale,
            Distribution::Beta(b) => b.low + (b.high - b.low) * b.alpha / (b.alpha + b.beta),
            Distribution::LogNormal(d) => d.mean(),
            Distribution::TruncatedNormal(d) => d.mean(),
            Distribution::Exponential(e) => 1.0 / e.rate(),
            Distribution::Weibull(d) => d.mean(),
            Distribution::Triangular(d) => d.mean(),
            Distribution::Empirical(d) => d.mean(),
        }
    }

    /// The variance `Var[X]`.
    pub fn variance(&self) -> f64 {
        match self {
            Distribution::Normal(n) => n.std * n.std,
            Distribution::Uniform(u) => (u.high - u.low).powi(2) / 12.0,
            Distribution::Gamma(g) => g.shape * g.scale * g.scale,
            Distribution::Beta(b) => {
                let s = b.alpha + b.beta;
                (b.high - b.low).powi(2) * b.alpha * b.beta / (s * s * (s + 1.0))
            }
            Distribution::LogNormal(d) => d.variance(),
            Distribution::TruncatedNormal(d) => d.variance(),
            Distribution::Exponential(e) => 1.0 / (e.rate() * e.rate()),
            Distribution::Weibull(d) => d.variance(),
            Distribution::Triangular(d) => d.variance(),
            Distribution::Empirical(d) => d.variance(),
        }
    }

    /// Probability density at `x` (zero outside the support).
    pub fn pdf(&self, x: f64) -> f64 {
        match self {
            Distribution::Normal(n) => statrs_normal(n).pdf(x),
            Distribution::Uniform(u) => {
                if x >= u.low && x <= u.high {
                    1.0 / (u.high - u.low)
                } else {
                    0.0
                }
            }
            Distribution::Gamma(g) => statrs_gamma(g).pdf(x),
            Distribution::Beta(b) => {
                let width = b.high - b.low;
                let y = (x - b.low) / width;
                if (0.0..=1.0).contains(&y) {
                    statrs_beta(b).pdf(y) / width
                } else {
                    0.0
                }
            }
            Distribution::LogNormal(d) => d.pdf(x),
            Distribution::TruncatedNormal(d) => d.pdf(x),
            Distribution::Exponential(d) => d.pdf(x),
            Distribution::Weibull(d) => d.pdf(x),
            Distribution::Triangular(d) => d.pdf(x),
            Distribution::Empirical(d) => d.pdf(x),
        }
    }

    /// Cumulative distribution function P(X ≤ x).
    pub fn cdf(&self, x: f64) -> f64 {
        match self {
            Distribution::Normal(n) => statrs_normal(n).cdf(x),
            Distribution::Uniform(u) => ((x - u.low) / (u.high - u.low)).clamp(0.0, 1.0),
            Distribution::Gamma(g) => statrs_gamma(g).cdf(x),
            Distribution::Beta(b) => {
                let y = ((x - b.low) / (b.high - b.low)).clamp(0.0, 1.0);
                statrs_beta(b).cdf(y)
            }
            Distribution::LogNormal(d) => d.cdf(x),
            Distribution::TruncatedNormal(d) => d.cdf(x),
            Distribution::Exponential(d) => d.cdf(x),
            Distribution::Weibull(d) => d.cdf(x),
            Distribution::Triangular(d) => d.cdf(x),
            Distribution::Empirical(d) => d.cdf(x),
        }
    }

    /// Inverse CDF (quantile) for `p` in `[0, 1]`, as Monte Carlo by inversion and QMC need it.
    ///
    /// # Errors
    ///
    /// [`DistributionError::ProbabilityOutOfRange`] if `p` is outside `[0, 1]` or NaN.
    pub fn inverse_cdf(&self, p: f64) -> Result<f64, DistributionError> {
        if !(0.0..=1.0).contains(&p) {
            return Err(DistributionError::ProbabilityOutOfRange { p });
        }
        Ok(match self {
            Distribution::Normal(n) => statrs_normal(n).inverse_cdf(p),
            Distribution::Uniform(u) => u.low + p * (u.high - u.low),
            Distribution::Gamma(g) => statrs_gamma(g).inverse_cdf(p),
            Distribution::Beta(b) => b.low + (b.high - b.low) * statrs_beta(b).inverse_cdf(p),
            Distribution::LogNormal(d) => d.inverse_cdf(p),
            Distribution::TruncatedNormal(d) => d.inverse_cdf(p),
            Distribution::Exponential(d) => d.inverse_cdf(p),
            Distribution::Weibull(d) => d.inverse_cdf(p),
            Distribution::Triangular(d) => d.inverse_cdf(p),
            Distribution::Empirical(d) => d.inverse_cdf(p),
        })
    }

    /// One draw with a caller-supplied generator; the same generator state gives the same draw.
    ///
    /// ```
    /// use gpcsim::distribution::{Distribution, Uniform};
    /// use rand::SeedableRng;
    /// let d: Distribution = Uniform::new(2.0, 6.0).unwrap().into();
    /// let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(7);
    /// let x = d.sample(&mut rng);
    /// assert!((2.0..=6.0).contains(&x));
    /// ```
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> f64 {
        match self {
            Distribution::Normal(n) => {
                let z: f64 = rand_distr::StandardNormal.sample(rng);
                n.mean + n.std * z
            }
            Distribution::Uniform(u) => {
                let v: f64 = rand_distr::StandardUniform.sample(rng);
                u.low + v * (u.high - u.low)
            }
            Distribution::Gamma(g) => rand_distr::Gamma::new(g.shape, g.scale)
                .expect("validated gamma parameters")
                .sample(rng),
            Distribution::Beta(b) => {
                let y = rand_distr::Beta::new(b.alpha, b.beta)
                    .expect("validated beta parameters")
                    .sample(rng);
                b.low + (b.high - b.low) * y
            }
            Distribution::LogNormal(d) => d.sample(rng),
            Distribution::TruncatedNormal(d) => d.sample(rng),
            Distribution::Exponential(d) => d.sample(rng),
            Distribution::Weibull(d) => d.sample(rng),
            Distribution::Triangular(d) => d.sample(rng),
            Distribution::Empirical(d) => d.sample(rng),
        }
    }

    /// A short description, e.g. `normal(mean=1, std=0.1)`.
    pub fn describe(&self) -> String {
        match self {
            Distribution::Normal(n) => format!("normal(mean={}, std={})", n.mean, n.std),
            Distribution::Uniform(u) => format!("uniform(low={}, high={})", u.low, u.high),
            Distribution::Gamma(g) => format!("gamma(shape={}, scale={})", g.shape, g.scale),
            Distribution::Beta(b) => format!(
                "beta(alpha={}, beta={}, low={}, high={})",
                b.alpha, b.beta, b.low, b.high
            ),
            Distribution::LogNormal(d) => format!("lognormal(mu={}, sigma={})", d.mu(), d.sigma()),
            Distribution::TruncatedNormal(d) => format!(
                "truncated_normal(mean={}, std={}, low={}, high={})",
                d.location(),
                d.scale(),
                d.low(),
                d.high()
            ),
            Distribution::Exponential(d) => format!("exponential(rate={})", d.rate()),
            Distribution::Weibull(d) => {
                format!("weibull(shape={}, scale={})", d.shape(), d.scale())
            }
            Distribution::Triangular(d) => format!(
                "triangular(low={}, mode={}, high={})",
                d.low(),
                d.mode(),
                d.high()
            ),
            Distribution::Empirical(d) => format!(
                "empirical({} values, smoothing={})",
                d.values().len(),
                match d.smoothing() {
                    Smoothing::None => "none",
                    Smoothing::Kde => "kde",
                }
            ),
        }
    }
}

/// Φ⁻¹(p) of N(0, 1), accurate in both tails.
fn standard_normal_quantile(p: f64) -> f64 {
    -std::f64::consts::SQRT_2 * statrs::function::erf::erfc_inv(2.0 * p)
}

fn statrs_normal(n: &Normal) -> statrs::distribution::Normal {
    statrs::distribution::Normal::new(n.mean, n.std).expect("validated normal parameters")
}
fn statrs_gamma(g: &Gamma) -> statrs::distribution::Gamma {
    statrs::distribution::Gamma::new(g.shape, 1.0 / g.scale).expect("validated gamma parameters")
}
fn statrs_beta(b: &Beta) -> statrs::distribution::Beta {
    statrs::distribution::Beta::new(b.alpha, b.beta).expect("validated beta parameters")
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn constructors_reject_invalid_parameters() {
        assert!(matches!(
            Normal::new(0.0, 0.0),
            Err(DistributionError::NonPositiveStd { .. })
        ));
        assert!(matches!(
            Normal::new(f64::NAN, 1.0),
            Err(DistributionError::NotFinite { name: "mean", .. })
        ));
        assert!(matches!(
            Uniform::new(1.0, 1.0),
            Err(DistributionError::EmptyInterval { .. })
        ));
        assert!(matches!(
            Gamma::new(-1.0, 1.0),
            Err(DistributionError::NonPositiveShape { .. })
        ));
        assert!(matches!(
            Gamma::new(1.0, 0.0),
            Err(DistributionError::NonPositiveScale { .. })
        ));
        assert!(matches!(
            Beta::new(0.0, 1.0, 0.0, 1.0),
            Err(DistributionError::NonPositiveBetaParameter { .. })
        ));
        assert!(matches!(
            Beta::new(2.0, 1.0, 3.0, 1.0),
            Err(DistributionError::EmptyInterval { .. })
        ));
        assert!(Normal::new(0.0, 1.0).is_ok());
        assert!(Uniform::new(-1.0, 2.0).is_ok());
        assert!(Gamma::new(2.0, 3.0).is_ok());
        assert!(Beta::new(2.0, 3.0, -1.0, 4.0).is_ok());
    }

    #[test]
    fn shapes_are_limited_to_the_ranges_of_their_families() {
        // Gamma(k) has Laguerre alpha = k - 1, at most 1e6.
        assert!(Gamma::new(1e6 + 1.0, 1.0).is_ok());
        assert_eq!(
            Gamma::new(1e16, 2.0).unwrap_err().to_string(),
            "gamma shape must be at most 1000001 (its Laguerre Gauss rules lose accuracy beyond), got 1e16"
        );
        // Beta(alpha, beta) has Jacobi exponents beta - 1 and alpha - 1, in [-1 + 1e-6, 1000].
        assert!(Beta::new(1e-6, 1001.0, 0.0, 1.0).is_ok());
        assert_eq!(
            Beta::new(2.0, 1e20, 0.0, 1.0).unwrap_err(),
            DistributionError::BetaParameterOutOfRange {
                name: "beta",
                value: 1e20
            }
        );
        assert!(matches!(
            Beta::new(1e-9, 2.0, 0.0, 1.0),
            Err(DistributionError::BetaParameterOutOfRange { name: "alpha", .. })
        ));
        assert_eq!(
            Beta::new(1e-9, 2.0, 0.0, 1.0).unwrap_err().to_string(),
            "beta alpha must lie in [1e-6, 1001] (its Jacobi Gauss rules lose accuracy outside), got 1e-9"
        );
        // Every accepted distribution's family is valid, so its Gauss rules can be built.
        for d in [
            Distribution::from(Gamma::new(1e6 + 1.0, 1.0).unwrap()),
            Beta::new(1e-6, 1001.0, 0.0, 1.0).unwrap().into(),
            Beta::new(1001.0, 1e-6, 0.0, 1.0).unwrap().into(),
        ] {
            assert!(d.family().validate().is_ok(), "{d:?}");
        }
    }

    #[test]
    fn inverse_cdf_inverts_cdf() {
        let cases: [Distribution; 4] = [
            Normal::new(2.0, 0.5).unwrap().into(),
            Uniform::new(-1.0, 3.0).unwrap().into(),
            Gamma::new(2.5, 1.5).unwrap().into(),
            Beta::new(2.0, 5.0, 1.0, 3.0).unwrap().into(),
        ];
        for d in cases {
            for p in [0.01, 0.2, 0.5, 0.77, 0.99] {
                let x = d.inverse_cdf(p).unwrap();
                assert!((d.cdf(x) - p).abs() < 1e-9, "{} p={p}", d.describe());
            }
            assert!(d.inverse_cdf(1.5).is_err());
        }
    }

    #[test]
    fn sample_moments_match_closed_forms() {
        let cases: [Distribution; 4] = [
            Normal::new(2.0, 0.5).unwrap().into(),
            Uniform::new(-1.0, 3.0).unwrap().into(),
            Gamma::new(2.5, 1.5).unwrap().into(),
            Beta::new(2.0, 5.0, 1.0, 3.0).unwrap().into(),
        ];
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(7);
        let n = 200_000;
        for d in cases {
            let (mut s, mut s2) = (0.0, 0.0);
            for _ in 0..n {
                let x = d.sample(&mut rng);
                s += x;
                s2 += x * x;
            }
            let mean = s / n as f64;
            let var = s2 / n as f64 - mean * mean;
            // 5 standard errors of the sample mean.
            let se = (d.variance() / n as f64).sqrt();
            assert!((mean - d.mean()).abs() < 5.0 * se, "{}", d.describe());
            assert!((var / d.variance() - 1.0).abs() < 0.02, "{}", d.describe());
        }
    }

    #[test]
    fn affine_map_round_trips() {
        let d: Distribution = Beta::new(2.0, 3.0, -1.0, 4.0).unwrap().into();
        for x in [-0.5, 0.0, 3.9] {
            assert!((d.from_standard(d.to_standard(x)) - x).abs() < 1e-14);
        }
    }
}
