//! Triangular distribution on `[l, h]` with mode c: density rising linearly from l to c and
//! falling to h.
//!
//! ```text
//! mean = (l + c + h)/3,   Var = (l² + c² + h² − l c − l h − c h)/18,
//! F(x) = (x − l)² / ((h − l)(c − l)) for x ≤ c,  1 − (h − x)² / ((h − l)(h − c)) above.
//! ```
//!
//! Its family (aPC) depends on the mode's relative position r = (c − l)/(h − l) only; it is
//! computed from the density on `[0, 1]` with Gauss–Legendre pieces that break at r, where the
//! density is linear, so the discretisation is exact for polynomials of degree 2·(n + 1).
//! Up to [`Triangular::MAX_POINTS`] points (a bounded, well-conditioned measure).

use super::discretise::{composite, even, key};
use super::{DistributionError, finite};
use crate::family::{CustomId, Family};
use rand::Rng;

/// Triangular distribution with `low ≤ mode ≤ high`, `low < high`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Triangular {
    low: f64,
    mode: f64,
    high: f64,
    family: CustomId,
}

impl Triangular {
    /// Most Gauss points (and highest degree) of its family.
    pub const MAX_POINTS: usize = 60;

    /// A triangular distribution.
    ///
    /// # Errors
    ///
    /// [`DistributionError::NotFinite`], [`DistributionError::EmptyInterval`],
    /// [`DistributionError::ModeOutsideInterval`] or [`DistributionError::Family`].
    ///
    /// ```
    /// use gpcsim::distribution::{Distribution, Triangular};
    /// let d: Distribution = Triangular::new(0.0, 1.0, 4.0).unwrap().into();
    /// assert!((d.mean() - 5.0 / 3.0).abs() < 1e-15);
    /// assert_eq!(
    ///     Triangular::new(0.0, 5.0, 4.0).unwrap_err().to_string(),
    ///     "triangular mode must lie in [low, high], got low = 0, mode = 5, high = 4"
    /// );
    /// ```
    pub fn new(low: f64, mode: f64, high: f64) -> Result<Self, DistributionError> {
        let low = finite("low", low)?;
        let mode = finite("mode", mode)?;
        let high = finite("high", high)?;
        if low >= high {
            return Err(DistributionError::EmptyInterval { low, high });
        }
        if !(low..=high).contains(&mode) {
            return Err(DistributionError::ModeOutsideInterval { low, mode, high });
        }
        let r = ((mode - low) / (high - low)).clamp(0.0, 1.0);
        let (m, s) = unit_moments(r);
        let n = Self::MAX_POINTS;
        let family = CustomId::intern(
            key("triangular", &[r]),
            format!("triangular(mode at {r} of the interval), standardised"),
            (-m / s, (1.0 - m) / s),
            n + 1,
            || {
                let mut breaks = even(0.0, r, 4);
                breaks.extend(even(r, 1.0, 4).into_iter().skip(1));
                breaks.dedup();
                let (y, w) = composite(&breaks, n + 2)?;
                let w = y.iter().zip(w).map(|(&y, w)| w * unit_pdf(r, y)).collect();
                Ok((y.iter().map(|y| (y - m) / s).collect(), w))
            },
        )?;
        Ok(Self {
            low,
            mode,
            high,
            family,
        })
    }
    /// The lower end l.
    pub fn low(&self) -> f64 {
        self.low
    }
    /// The mode c.
    pub fn mode(&self) -> f64 {
        self.mode
    }
    /// The upper end h.
    pub fn high(&self) -> f64 {
        self.high
    }
    pub(crate) fn family(&self) -> Family {
        Family::Custom(self.family)
    }
    pub(crate) fn mean(&self) -> f64 {
        (self.low + self.mode + self.high) / 3.0
    }
    pub(crate) fn variance(&self) -> f64 {
        let (l, c, h) = (self.low, self.mode, self.high);
        (l * l + c * c + h * h - l * c - l * h - c * h) / 18.0
    }
    pub(crate) fn pdf(&self, x: f64) -> f64 {
        let width = self.high - self.low;
        let r = (self.mode - self.low) / width;
        let y = (x - self.low) / width;
        if (0.0..=1.0).contains(&y) {
            unit_pdf(r, y) / width
        } else {
            0.0
        }
    }
    pub(crate) fn cdf(&self, x: f64) -> f64 {
        let (l, c, h) = (self.low, self.mode, self.high);
        if x <= l {
            0.0
        } else if x >= h {
            1.0
        } else if x <= c {
            (x - l).powi(2) / ((h - l) * (c - l))
        } else {
            1.0 - (h - x).powi(2) / ((h - l) * (h - c))
        }
    }
    pub(crate) fn inverse_cdf(&self, p: f64) -> f64 {
        let (l, c, h) = (self.low, self.mode, self.high);
        let split = (c - l) / (h - l);
        if p <= split {
            l + (p * (h - l) * (c - l)).sqrt()
        } else {
            h - ((1.0 - p) * (h - l) * (h - c)).sqrt()
        }
    }
    pub(crate) fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> f64 {
        use rand_distr::Distribution as _;
        let v: f64 = rand_distr::StandardUniform.sample(rng);
        self.inverse_cdf(v)
    }
}

/// Density on `[0, 1]` with mode r.
fn unit_pdf(r: f64, y: f64) -> f64 {
    if y < r {
        2.0 * y / r
    } else if y > r {
        2.0 * (1.0 - y) / (1.0 - r)
    } else {
        2.0
    }
}

/// Mean and standard deviation on `[0, 1]` with mode r.
fn unit_moments(r: f64) -> (f64, f64) {
    ((1.0 + r) / 3.0, ((1.0 + r * r - r) / 18.0).sqrt())
}
