//! Weibull distribution with shape k and scale λ: F(x) = 1 − exp(−(x/λ)ᵏ) on x ≥ 0,
//! E[Xʲ] = λʲ Γ(1 + j/k).
//!
//! Its family (aPC) depends on k only. With s = (x/λ)ᵏ ~ Exp(1), the moments are
//! ∫ s^{j/k} e^{−s} ds; they are discretised in s with Gauss–Legendre pieces graded
//! geometrically toward 0 (where s^{j/k} is singular), then of width 1 up to the point where
//! every needed moment's integrand has decayed below rounding.
//!
//! For k < 1 the moments grow like Γ(1 + j/k) and, below k = 1/2, the moment problem is
//! indeterminate; the accurate number of points, [`Weibull::max_points`], falls with k.

use super::discretise::{POINTS_PER_PIECE, composite, even, graded_unit, key, mean_std};
use super::{DistributionError, finite};
use crate::family::{CustomId, Family};
use rand::Rng;

/// Weibull distribution with shape k > 0 and scale λ > 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Weibull {
    shape: f64,
    scale: f64,
    family: CustomId,
}

impl Weibull {
    /// Smallest shape accepted: below, fewer than 3 points are accurate.
    pub const MIN_SHAPE: f64 = 0.5;
    /// Largest shape accepted: above, the law is a spike whose standardised recurrence loses
    /// accuracy to cancellation in (x − mean).
    pub const MAX_SHAPE: f64 = 100.0;

    /// The most Gauss points (and highest degree) accurate for shape k: measured so that the
    /// n-point rule integrates zʲ, j ≤ 2n − 1, to 10⁻¹⁰ relative.
    ///
    /// ```
    /// use gpcsim::distribution::Weibull;
    /// assert_eq!(Weibull::max_points(2.0), 30);
    /// ```
    pub fn max_points(shape: f64) -> usize {
        ((15.0 * shape).floor() as usize).clamp(3, 30)
    }

    /// A Weibull distribution; `shape` in `[0.5, 100]`, `scale` > 0, both finite.
    ///
    /// # Errors
    ///
    /// [`DistributionError::NotFinite`], [`DistributionError::NonPositiveWeibullShape`],
    /// [`DistributionError::WeibullShapeOutOfRange`], [`DistributionError::NonPositiveScale`] or
    /// [`DistributionError::Family`].
    ///
    /// ```
    /// use gpcsim::distribution::{Distribution, Weibull};
    /// let d: Distribution = Weibull::new(1.0, 2.0).unwrap().into(); // exponential, mean 2
    /// assert!((d.mean() - 2.0).abs() < 1e-13);
    /// assert_eq!(
    ///     Weibull::new(0.0, 1.0).unwrap_err().to_string(),
    ///     "weibull shape must be > 0, got 0"
    /// );
    /// ```
    pub fn new(shape: f64, scale: f64) -> Result<Self, DistributionError> {
        let shape = finite("shape", shape)?;
        let scale = finite("scale", scale)?;
        if shape <= 0.0 {
            return Err(DistributionError::NonPositiveWeibullShape { shape });
        }
        if !(Self::MIN_SHAPE..=Self::MAX_SHAPE).contains(&shape) {
            return Err(DistributionError::WeibullShapeOutOfRange {
                shape,
                min: Self::MIN_SHAPE,
                max: Self::MAX_SHAPE,
            });
        }
        if scale <= 0.0 {
            return Err(DistributionError::NonPositiveScale { scale });
        }
        let n = Self::max_points(shape);
        let (x, w) = unit_discretisation(shape, n)?;
        let (m, s) = mean_std(&x, &w);
        let family = CustomId::intern(
            key("weibull", &[shape]),
            format!("weibull(shape={shape}), standardised"),
            (-m / s, f64::INFINITY),
            n + 1,
            || Ok((x.iter().map(|x| (x - m) / s).collect(), w)),
        )?;
        Ok(Self {
            shape,
            scale,
            family,
        })
    }
    /// The shape k.
    pub fn shape(&self) -> f64 {
        self.shape
    }
    /// The scale λ.
    pub fn scale(&self) -> f64 {
        self.scale
    }
    pub(crate) fn family(&self) -> Family {
        Family::Custom(self.family)
    }
    pub(crate) fn mean(&self) -> f64 {
        self.scale * statrs::function::gamma::gamma(1.0 + 1.0 / self.shape)
    }
    pub(crate) fn variance(&self) -> f64 {
        let g1 = statrs::function::gamma::gamma(1.0 + 1.0 / self.shape);
        let g2 = statrs::function::gamma::gamma(1.0 + 2.0 / self.shape);
        self.scale * self.scale * (g2 - g1 * g1)
    }
    pub(crate) fn pdf(&self, x: f64) -> f64 {
        if x < 0.0 {
            return 0.0;
        }
        let (k, l) = (self.shape, self.scale);
        let t = x / l;
        k / l * t.powf(k - 1.0) * (-t.powf(k)).exp()
    }
    pub(crate) fn cdf(&self, x: f64) -> f64 {
        if x <= 0.0 {
            0.0
        } else {
            -(-(x / self.scale).powf(self.shape)).exp_m1()
        }
    }
    pub(crate) fn inverse_cdf(&self, p: f64) -> f64 {
        self.scale * (-(-p).ln_1p()).powf(1.0 / self.shape)
    }
    pub(crate) fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> f64 {
        use rand_distr::Distribution as _;
        let v: f64 = rand_distr::StandardUniform.sample(rng);
        self.inverse_cdf(v)
    }
}

/// Nodes x = s^{1/k} and weights e^{−s} ds of Weibull(k, 1), resolving moments to degree
/// 2n + 2.
fn unit_discretisation(shape: f64, n: usize) -> Result<(Vec<f64>, Vec<f64>), DistributionError> {
    let top_power = (2 * n + 2) as f64 / shape;
    // s^a e^{−s} peaks at a and is below 10⁻²⁰ of its peak beyond a + 10 √a + 50.
    let top = (top_power + 10.0 * top_power.sqrt() + 50.0).ceil();
    let mut breaks = graded_unit();
    breaks.extend(even(1.0, top, (top - 1.0) as usize).into_iter().skip(1));
    let (s, w) = composite(&breaks, POINTS_PER_PIECE)?;
    let x = s.iter().map(|s| s.powf(1.0 / shape)).collect();
    let w = s.iter().zip(w).map(|(s, w)| w * (-s).exp()).collect();
    Ok((x, w))
}
