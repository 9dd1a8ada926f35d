//! Exponential distribution with rate λ: density λ e^{−λx} on x ≥ 0, E[Xᵏ] = k!/λᵏ.
//!
//! It is Gamma(1, 1/λ), so its family is Askey: Laguerre with α = 0, x = ξ/λ.

use super::{DistributionError, finite};
use rand::Rng;

/// Exponential distribution with rate λ > 0 (mean 1/λ).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Exponential {
    rate: f64,
}

impl Exponential {
    /// An exponential distribution; `rate` finite and > 0.
    ///
    /// # Errors
    ///
    /// [`DistributionError::NotFinite`] or [`DistributionError::NonPositiveRate`].
    ///
    /// ```
    /// use gpcsim::distribution::{Distribution, Exponential};
    /// use gpcsim::family::Family;
    /// let d: Distribution = Exponential::new(2.0).unwrap().into();
    /// assert_eq!(d.family(), Family::Laguerre { alpha: 0.0 });
    /// assert_eq!((d.mean(), d.variance()), (0.5, 0.25));
    /// assert!(Exponential::new(0.0).is_err());
    /// ```
    pub fn new(rate: f64) -> Result<Self, DistributionError> {
        let rate = finite("rate", rate)?;
        if rate <= 0.0 {
            return Err(DistributionError::NonPositiveRate { rate });
        }
        Ok(Self { rate })
    }
    /// The rate λ.
    pub fn rate(&self) -> f64 {
        self.rate
    }
    pub(crate) fn pdf(&self, x: f64) -> f64 {
        if x < 0.0 {
            0.0
        } else {
            self.rate * (-self.rate * x).exp()
        }
    }
    pub(crate) fn cdf(&self, x: f64) -> f64 {
        if x <= 0.0 {
            0.0
        } else {
            -(-self.rate * x).exp_m1()
        }
    }
    pub(crate) fn inverse_cdf(&self, p: f64) -> f64 {
        -(-p).ln_1p() / self.rate
    }
    pub(crate) fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> f64 {
        use rand_distr::Distribution as _;
        let v: f64 = rand_distr::StandardUniform.sample(rng);
        self.inverse_cdf(v)
    }
}
