//! Normal distribution N(μ, σ²) truncated to `[low, high]` (either end may be infinite).
//!
//! With a = (low − μ)/σ, b = (high − μ)/σ and Z = Φ(b) − Φ(a), the density is
//! φ((x − μ)/σ) / (σ Z) on `[low, high]`. Bounds that leave Z below the smallest normal f64
//! (about 37.5 σ into one tail) are refused: such a law has no representable mass.
//!
//! Mean, variance and the family (aPC) are computed from a composite Gauss–Legendre rule in
//! t = u − c, c the point of `[a, b]` nearest 0, weighted e^{−(u² − c²)/2} (no underflow, and no
//! cancellation in a far tail); the family depends on (a, b) only.
//!
//! ## Reference
//! N. L. Johnson, S. Kotz, N. Balakrishnan, *Continuous Univariate Distributions*, vol. 1,
//! 2nd ed., Wiley 1994, §10.1.

use super::discretise::{POINTS_PER_PIECE, composite, even, key, mean_std};
use super::{DistributionError, finite};
use crate::family::{CustomId, Family};
use rand::Rng;
use statrs::function::erf::{erfc, erfc_inv};

/// Truncated normal distribution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruncatedNormal {
    mean: f64,
    std: f64,
    low: f64,
    high: f64,
    /// Mean and standard deviation of the truncated law.
    moments: (f64, f64),
    family: CustomId,
}

/// Φ(u), accurate in the lower tail.
fn phi_lower(u: f64) -> f64 {
    0.5 * erfc(-u / std::f64::consts::SQRT_2)
}
/// 1 − Φ(u), accurate in the upper tail.
fn phi_upper(u: f64) -> f64 {
    0.5 * erfc(u / std::f64::consts::SQRT_2)
}

impl TruncatedNormal {
    /// Most Gauss points (and highest degree) of its family.
    pub const MAX_POINTS: usize = 50;

    /// A truncated normal: `mean`, `std` > 0 finite; `low < high`, each finite or infinite.
    ///
    /// # Errors
    ///
    /// [`DistributionError::NotFinite`], [`DistributionError::NonPositiveStd`],
    /// [`DistributionError::EmptyInterval`], [`DistributionError::NoMass`] or
    /// [`DistributionError::Family`].
    ///
    /// ```
    /// use gpcsim::distribution::{Distribution, TruncatedNormal};
    /// // Half-normal: mean σ √(2/π).
    /// let d: Distribution = TruncatedNormal::new(0.0, 1.0, 0.0, f64::INFINITY).unwrap().into();
    /// assert!((d.mean() - (2.0 / std::f64::consts::PI).sqrt()).abs() < 1e-13);
    /// assert!(TruncatedNormal::new(0.0, 1.0, 40.0, f64::INFINITY).is_err());
    /// ```
    pub fn new(mean: f64, std: f64, low: f64, high: f64) -> Result<Self, DistributionError> {
        let mean = finite("mean", mean)?;
        let std = finite("std", std)?;
        if std <= 0.0 {
            return Err(DistributionError::NonPositiveStd { std });
        }
        if low.is_nan() || high.is_nan() || low == f64::INFINITY || high == f64::NEG_INFINITY {
            let (name, value) = if low.is_nan() || low == f64::INFINITY {
                ("low", low)
            } else {
                ("high", high)
            };
            return Err(DistributionError::NotFinite { name, value });
        }
        if low >= high {
            return Err(DistributionError::EmptyInterval { low, high });
        }
        let (a, b) = ((low - mean) / std, (high - mean) / std);
        let mass = if a > 0.0 {
            phi_upper(a) - phi_upper(b)
        } else {
            phi_lower(b) - phi_lower(a)
        };
        // NaN refused too.
        if mass.is_nan() || mass < f64::MIN_POSITIVE {
            return Err(DistributionError::NoMass {
                low,
                high,
                mean,
                std,
            });
        }
        let n = Self::MAX_POINTS;
        let c = 0f64.max(a).min(b);
        // Every needed moment's integrand tᵏ e^{−(u² − c²)/2} lives within this of c.
        let reach = (4 * n + 100) as f64 / c.abs().max(1.0);
        let reach = reach.min(40.0);
        let (lo, hi) = (a.max(c - reach), b.min(c + reach));
        let (u, w) = composite(&even(lo - c, hi - c, 200), POINTS_PER_PIECE)?;
        let w: Vec<f64> = u
            .iter()
            .zip(w)
            .map(|(t, w)| w * (-(t * (t + 2.0 * c)) / 2.0).exp())
            .collect();
        let (mt, st) = mean_std(&u, &w);
        let family = CustomId::intern(
            key("truncated_normal", &[a, b]),
            format!("normal truncated to [{a}, {b}] std, standardised"),
            ((a - c - mt) / st, (b - c - mt) / st),
            n + 1,
            || Ok((u.iter().map(|t| (t - mt) / st).collect(), w)),
        )?;
        Ok(Self {
            mean,
            std,
            low,
            high,
            moments: (mean + std * (c + mt), std * st),
            family,
        })
    }
    /// μ of the untruncated normal.
    pub fn location(&self) -> f64 {
        self.mean
    }
    /// σ of the untruncated normal.
    pub fn scale(&self) -> f64 {
        self.std
    }
    /// Lower bound (may be −∞).
    pub fn low(&self) -> f64 {
        self.low
    }
    /// Upper bound (may be +∞).
    pub fn high(&self) -> f64 {
        self.high
    }
    pub(crate) fn family(&self) -> Family {
        Family::Custom(self.family)
    }
    pub(crate) fn mean(&self) -> f64 {
        self.moments.0
    }
    pub(crate) fn variance(&self) -> f64 {
        self.moments.1 * self.moments.1
    }
    fn bounds(&self) -> (f64, f64) {
        (
            (self.low - self.mean) / self.std,
            (self.high - self.mean) / self.std,
        )
    }
    pub(crate) fn pdf(&self, x: f64) -> f64 {
        if x < self.low || x > self.high {
            return 0.0;
        }
        let (a, b) = self.bounds();
        let u = (x - self.mean) / self.std;
        let mass = if a > 0.0 {
            phi_upper(a) - phi_upper(b)
        } else {
            phi_lower(b) - phi_lower(a)
        };
        (-0.5 * u * u).exp() / (2.0 * std::f64::consts::PI).sqrt() / (mass * self.std)
    }
    pub(crate) fn cdf(&self, x: f64) -> f64 {
        if x <= self.low {
            return 0.0;
        }
        if x >= self.high {
            return 1.0;
        }
        let (a, b) = self.bounds();
        let u = (x - self.mean) / self.std;
        if a > 0.0 {
            (phi_upper(a) - phi_upper(u)) / (phi_upper(a) - phi_upper(b))
        } else {
            (phi_lower(u) - phi_lower(a)) / (phi_lower(b) - phi_lower(a))
        }
    }
    pub(crate) fn inverse_cdf(&self, p: f64) -> f64 {
        let (a, b) = self.bounds();
        let u = if a > 0.0 {
            let (ua, ub) = (phi_upper(a), phi_upper(b));
            let q = ua - p * (ua - ub);
            std::f64::consts::SQRT_2 * erfc_inv(2.0 * q)
        } else {
            let (la, lb) = (phi_lower(a), phi_lower(b));
            let q = la + p * (lb - la);
            -std::f64::consts::SQRT_2 * erfc_inv(2.0 * q)
        };
        (self.mean + self.std * u).clamp(self.low, self.high)
    }
    pub(crate) fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> f64 {
        use rand_distr::Distribution as _;
        let v: f64 = rand_distr::StandardUniform.sample(rng);
        self.inverse_cdf(v)
    }
}
