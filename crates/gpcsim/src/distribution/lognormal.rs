//! Lognormal distribution: X = exp(μ + σ U), U ~ N(0, 1).
//!
//! ```text
//! E[Xᵏ] = exp(k μ + k² σ² / 2),   mean = exp(μ + σ²/2),   Var = (exp(σ²) − 1) exp(2μ + σ²).
//! ```
//!
//! Its family is computed (aPC): the recurrence of z = (X − mean)/std, which depends on σ only,
//! from the composite Gauss–Legendre rule in u on `[−10, (2n + 2) σ + 10]` (pieces of width
//! 1/2), where the integrand uᵏ-weighted e^{kσu} φ(u) of every moment needed lives.
//!
//! The lognormal moment problem is indeterminate (Berg 1988): its polynomials are not dense
//! and the moments grow as exp(k² σ²/2), so only a few are usable in f64. Rules of up to
//! [`LogNormal::max_points`] points are accurate (moments to 10⁻¹⁰ relative, measured); more are
//! refused.
//!
//! ## Reference
//! C. Berg, *The cube of a normal distribution is indeterminate*, Ann. Probab. 16 (1988) 910–913;
//! S. Oladyshkin, W. Nowak, Reliab. Eng. Syst. Saf. 106 (2012) 179–190.

use super::discretise::{POINTS_PER_PIECE, composite, even, key};
use super::{DistributionError, finite};
use crate::family::{CustomId, Family};
use rand::Rng;
use statrs::distribution::{Continuous, ContinuousCDF};

/// Lognormal distribution with parameters μ, σ of the log.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LogNormal {
    mu: f64,
    sigma: f64,
    family: CustomId,
}

impl LogNormal {
    /// Largest σ accepted: beyond, fewer than [`LogNormal::MIN_POINTS`] points are accurate.
    pub const MAX_SIGMA: f64 = 2.0;
    /// Fewest Gauss points every accepted lognormal supports.
    pub const MIN_POINTS: usize = 3;

    /// The most Gauss points (and the highest polynomial degree) accurate for σ: measured so
    /// that an n-point rule integrates zᵏ, k ≤ 2n − 1, to 10⁻¹⁰ relative.
    ///
    /// ```
    /// use gpcsim::distribution::LogNormal;
    /// assert_eq!(LogNormal::max_points(0.1), 30);
    /// assert_eq!(LogNormal::max_points(1.0), 8);
    /// ```
    pub fn max_points(sigma: f64) -> usize {
        // n σ ≤ 8 keeps the largest moment's growth e^{(2n)² σ²/2} where f64 rules keep 10⁻¹⁰
        // (measured: 10⁻¹⁴ at the limit for σ in [0.1, 2]); capped at 30.
        ((8.0 / sigma).floor() as usize).clamp(Self::MIN_POINTS, 30)
    }

    /// A lognormal distribution; `mu` finite, `sigma` in `(0, 2]`.
    ///
    /// # Errors
    ///
    /// [`DistributionError::NotFinite`], [`DistributionError::NonPositiveSigma`],
    /// [`DistributionError::SigmaTooLarge`], or [`DistributionError::Family`] if its recurrence
    /// cannot be computed.
    ///
    /// ```
    /// use gpcsim::distribution::{Distribution, LogNormal};
    /// let d: Distribution = LogNormal::new(0.0, 0.5).unwrap().into();
    /// assert!((d.mean() - (0.125f64).exp()).abs() < 1e-15);
    /// assert_eq!(
    ///     LogNormal::new(0.0, 0.0).unwrap_err().to_string(),
    ///     "lognormal sigma must be > 0, got 0"
    /// );
    /// ```
    pub fn new(mu: f64, sigma: f64) -> Result<Self, DistributionError> {
        let mu = finite("mu", mu)?;
        let sigma = finite("sigma", sigma)?;
        if sigma <= 0.0 {
            return Err(DistributionError::NonPositiveSigma { sigma });
        }
        if sigma > Self::MAX_SIGMA {
            return Err(DistributionError::SigmaTooLarge {
                sigma,
                max: Self::MAX_SIGMA,
            });
        }
        let n = Self::max_points(sigma);
        let (m, s) = standard_moments(sigma);
        let support = ((0.0 - m) / s, f64::INFINITY);
        let family = CustomId::intern(
            key("lognormal", &[sigma]),
            format!("lognormal(sigma={sigma}), standardised"),
            support,
            n + 1,
            || {
                let top = (2 * n + 2) as f64 * sigma + 10.0;
                let pieces = ((top + 10.0) * 2.0).ceil() as usize;
                let (u, w) = composite(&even(-10.0, top, pieces), POINTS_PER_PIECE)?;
                let z = u.iter().map(|u| ((sigma * u).exp() - m) / s).collect();
                let w = u
                    .iter()
                    .zip(w)
                    .map(|(u, w)| w * (-0.5 * u * u).exp())
                    .collect();
                Ok((z, w))
            },
        )?;
        Ok(Self { mu, sigma, family })
    }
    /// μ, the mean of the log.
    pub fn mu(&self) -> f64 {
        self.mu
    }
    /// σ, the standard deviation of the log.
    pub fn sigma(&self) -> f64 {
        self.sigma
    }
    pub(crate) fn family(&self) -> Family {
        Family::Custom(self.family)
    }
    pub(crate) fn mean(&self) -> f64 {
        (self.mu + 0.5 * self.sigma * self.sigma).exp()
    }
    pub(crate) fn variance(&self) -> f64 {
        let s2 = self.sigma * self.sigma;
        s2.exp_m1() * (2.0 * self.mu + s2).exp()
    }
    fn statrs(&self) -> statrs::distribution::LogNormal {
        statrs::distribution::LogNormal::new(self.mu, self.sigma)
            .expect("validated lognormal parameters")
    }
    pub(crate) fn pdf(&self, x: f64) -> f64 {
        if x <= 0.0 { 0.0 } else { self.statrs().pdf(x) }
    }
    pub(crate) fn cdf(&self, x: f64) -> f64 {
        if x <= 0.0 { 0.0 } else { self.statrs().cdf(x) }
    }
    pub(crate) fn inverse_cdf(&self, p: f64) -> f64 {
        (self.mu + self.sigma * super::standard_normal_quantile(p)).exp()
    }
    pub(crate) fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> f64 {
        use rand_distr::Distribution as _;
        let u: f64 = rand_distr::StandardNormal.sample(rng);
        (self.mu + self.sigma * u).exp()
    }
}

/// Mean and standard deviation of e^{σU}, U ~ N(0, 1).
fn standard_moments(sigma: f64) -> (f64, f64) {
    let s2 = sigma * sigma;
    let m = (0.5 * s2).exp();
    (m, m * s2.exp_m1().sqrt())
}
