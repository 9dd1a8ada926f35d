//! Empirical distribution of a data set x₁, …, x_N, unsmoothed or smoothed by a Gaussian kernel.
//!
//! * [`Smoothing::None`]: the data's own discrete measure (1/N) Σ δ(x − xᵢ). Its mean is the
//!   sample mean, its variance the population variance (1/N) Σ (xᵢ − x̄)². With d distinct
//!   values only d polynomials are independent on it, so the degree (and the number of Gauss
//!   points) is at most d − 1, and at most 30. It has no density: `pdf` is 0 and the cdf is the
//!   empirical step function.
//! * [`Smoothing::Kde`]: the kernel density (1/N) Σ φ((x − xᵢ)/h)/h with Silverman's bandwidth
//!   h = 0.9 min(s, IQR/1.34) N^{−1/5}, s the sample standard deviation (Silverman 1986, eq.
//!   3.31). Mean x̄, variance the population variance plus h². Its family is computed from the
//!   density by composite Gauss–Legendre on [min − 12h, max + 12h], pieces of width h/2. Up to 30
//!   points.
//!
//! Data are interned (an append-only registry keyed by the values' bits), so that an
//! [`Empirical`] is `Copy` like every distribution, and equal data share one family.
//!
//! ## Reference
//! B. W. Silverman, *Density Estimation for Statistics and Data Analysis*, Chapman & Hall 1986,
//! §3.4.2; S. Oladyshkin, W. Nowak, Reliab. Eng. Syst. Saf. 106 (2012) 179–190.

use super::DistributionError;
use super::discretise::{POINTS_PER_PIECE, composite, even, key};
use crate::family::{CustomId, Family};
use rand::Rng;
use std::collections::HashMap;
use std::sync::{Mutex, OnceLock};

/// How an empirical distribution turns data into a measure.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Smoothing {
    /// The data's own discrete measure.
    None,
    /// A Gaussian kernel density with Silverman's bandwidth.
    Kde,
}

/// Interned, sorted data.
#[derive(Clone, Copy)]
pub struct Data(&'static [f64]);

impl PartialEq for Data {
    fn eq(&self, other: &Self) -> bool {
        std::ptr::eq(self.0, other.0)
    }
}
impl std::fmt::Debug for Data {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Data({} values)", self.0.len())
    }
}

fn intern_data(sorted: Vec<f64>) -> &'static [f64] {
    static DATA: OnceLock<Mutex<HashMap<Vec<u64>, &'static [f64]>>> = OnceLock::new();
    let bits: Vec<u64> = sorted.iter().map(|v| v.to_bits()).collect();
    let mut map = DATA
        .get_or_init(|| Mutex::new(HashMap::new()))
        .lock()
        .unwrap_or_else(|e| e.into_inner());
    map.entry(bits)
        .or_insert_with(|| Box::leak(sorted.into_boxed_slice()))
}

/// An empirical distribution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Empirical {
    data: Data,
    smoothing: Smoothing,
    mean: f64,
    variance: f64,
    bandwidth: f64,
    family: CustomId,
}

impl Empirical {
    /// Most Gauss points (and highest degree) of either smoothing.
    pub const MAX_POINTS: usize = 30;

    /// An empirical distribution of `values` (any order).
    ///
    /// # Errors
    ///
    /// [`DistributionError::NotFinite`] for a NaN or infinite value,
    /// [`DistributionError::TooFewDistinct`] for fewer than two distinct values,
    /// [`DistributionError::Family`] if its recurrence cannot be computed.
    ///
    /// ```
    /// use gpcsim::distribution::{Distribution, Empirical, Smoothing};
    /// let d: Distribution = Empirical::new(&[1.0, 2.0, 3.0, 6.0], Smoothing::None).unwrap().into();
    /// assert_eq!((d.mean(), d.variance()), (3.0, 3.5));
    /// assert_eq!(d.family().max_points(), Some(3)); // four distinct values
    /// assert_eq!(
    ///     Empirical::new(&[2.0, 2.0], Smoothing::None).unwrap_err().to_string(),
    ///     "empirical data need at least 2 distinct values, got 1"
    /// );
    /// ```
    pub fn new(values: &[f64], smoothing: Smoothing) -> Result<Self, DistributionError> {
        if let Some(&value) = values.iter().find(|v| !v.is_finite()) {
            return Err(DistributionError::NotFinite {
                name: "values",
                value,
            });
        }
        let mut sorted = values.to_vec();
        sorted.sort_by(f64::total_cmp);
        let mut distinct = sorted.clone();
        distinct.dedup();
        if distinct.len() < 2 {
            return Err(DistributionError::TooFewDistinct {
                distinct: distinct.len(),
            });
        }
        let n = sorted.len() as f64;
        let mean = sorted.iter().sum::<f64>() / n;
        let population = sorted.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
        let data = intern_data(sorted);
        let bandwidth = match smoothing {
            Smoothing::None => 0.0,
            Smoothing::Kde => silverman(data),
        };
        let variance = population + bandwidth * bandwidth;
        let std = variance.sqrt();
        let tag = match smoothing {
            Smoothing::None => "empirical",
            Smoothing::Kde => "empirical-kde",
        };
        let mut parameters = data.to_vec();
        parameters.push(bandwidth);
        let (lo, hi) = (data[0], data[data.len() - 1]);
        let support = match smoothing {
            Smoothing::None => ((lo - mean) / std, (hi - mean) / std),
            Smoothing::Kde => (f64::NEG_INFINITY, f64::INFINITY),
        };
        let family = CustomId::intern(
            key(tag, &parameters),
            format!("{tag}({} values), standardised", data.len()),
            support,
            Self::MAX_POINTS + 1,
            || match smoothing {
                Smoothing::None => {
                    // Ties merged: each distinct value with its count.
                    let mut nodes: Vec<f64> = vec![];
                    let mut weights: Vec<f64> = vec![];
                    for &x in data {
                        let z = (x - mean) / std;
                        if nodes.last() == Some(&z) {
                            *weights.last_mut().expect("a node was pushed") += 1.0;
                        } else {
                            nodes.push(z);
                            weights.push(1.0);
                        }
                    }
                    Ok((nodes, weights))
                }
                Smoothing::Kde => {
                    let h = bandwidth;
                    let (a, b) = (lo - 12.0 * h, hi + 12.0 * h);
                    let pieces = (((b - a) / (0.5 * h)).ceil() as usize).max(1);
                    let (x, w) = composite(&even(a, b, pieces), POINTS_PER_PIECE)?;
                    let w = x
                        .iter()
                        .zip(w)
                        .map(|(&x, w)| w * kde_pdf(data, h, x))
                        .collect();
                    Ok((x.iter().map(|x| (x - mean) / std).collect(), w))
                }
            },
        )?;
        Ok(Self {
            data: Data(data),
            smoothing,
            mean,
            variance,
            bandwidth,
            family,
        })
    }
    /// The data, sorted.
    pub fn values(&self) -> &'static [f64] {
        self.data.0
    }
    /// The smoothing.
    pub fn smoothing(&self) -> Smoothing {
        self.smoothing
    }
    /// The kernel bandwidth h (0 without smoothing).
    pub fn bandwidth(&self) -> f64 {
        self.bandwidth
    }
    pub(crate) fn family(&self) -> Family {
        Family::Custom(self.family)
    }
    pub(crate) fn mean(&self) -> f64 {
        self.mean
    }
    pub(crate) fn variance(&self) -> f64 {
        self.variance
    }
    pub(crate) fn support(&self) -> (f64, f64) {
        let d = self.data.0;
        match self.smoothing {
            Smoothing::None => (d[0], d[d.len() - 1]),
            Smoothing::Kde => (f64::NEG_INFINITY, f64::INFINITY),
        }
    }
    pub(crate) fn pdf(&self, x: f64) -> f64 {
        match self.smoothing {
            Smoothing::None => 0.0,
            Smoothing::Kde => kde_pdf(self.data.0, self.bandwidth, x),
        }
    }
    pub(crate) fn cdf(&self, x: f64) -> f64 {
        let d = self.data.0;
        match self.smoothing {
            Smoothing::None => d.partition_point(|&v| v <= x) as f64 / d.len() as f64,
            Smoothing::Kde => {
                let h = self.bandwidth;
                d.iter()
                    .map(|&v| {
                        0.5 * statrs::function::erf::erfc(-(x - v) / (h * std::f64::consts::SQRT_2))
                    })
                    .sum::<f64>()
                    / d.len() as f64
            }
        }
    }
    pub(crate) fn inverse_cdf(&self, p: f64) -> f64 {
        let d = self.data.0;
        match self.smoothing {
            // The smallest value whose step reaches p.
            Smoothing::None => {
                let index = (p * d.len() as f64).ceil() as usize;
                d[index.clamp(1, d.len()) - 1]
            }
            Smoothing::Kde => {
                let h = self.bandwidth;
                if p <= 0.0 {
                    return f64::NEG_INFINITY;
                }
                if p >= 1.0 {
                    return f64::INFINITY;
                }
                // Bisection: the cdf is increasing; 200 halvings reach adjacent doubles.
                let (mut lo, mut hi) = (d[0] - 40.0 * h, d[d.len() - 1] + 40.0 * h);
                for _ in 0..200 {
                    let mid = 0.5 * (lo + hi);
                    if mid <= lo || mid >= hi {
                        break;
                    }
                    if self.cdf(mid) < p {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                0.5 * (lo + hi)
            }
        }
    }
    pub(crate) fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> f64 {
        use rand_distr::Distribution as _;
        let d = self.data.0;
        let v: f64 = rand_distr::StandardUniform.sample(rng);
        let x = d[((v * d.len() as f64) as usize).min(d.len() - 1)];
        match self.smoothing {
            Smoothing::None => x,
            Smoothing::Kde => {
                let z: f64 = rand_distr::StandardNormal.sample(rng);
                x + self.bandwidth * z
            }
        }
    }
}

/// Silverman's rule of thumb, h = 0.9 min(s, IQR/1.34) N^{−1/5} (s with N − 1); s alone when
/// the IQR is 0.
fn silverman(sorted: &[f64]) -> f64 {
    let n = sorted.len() as f64;
    let mean = sorted.iter().sum::<f64>() / n;
    let s = (sorted.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    let quantile = |q: f64| {
        // Linear interpolation between order statistics.
        let pos = q * (n - 1.0);
        let (i, frac) = (pos.floor() as usize, pos.fract());
        let next = sorted[(i + 1).min(sorted.len() - 1)];
        sorted[i] + frac * (next - sorted[i])
    };
    let iqr = quantile(0.75) - quantile(0.25);
    let spread = if iqr > 0.0 { s.min(iqr / 1.34) } else { s };
    0.9 * spread * n.powf(-0.2)
}

fn kde_pdf(data: &[f64], h: f64, x: f64) -> f64 {
    let norm = 1.0 / (h * (2.0 * std::f64::consts::PI).sqrt() * data.len() as f64);
    data.iter()
        .map(|&v| (-0.5 * ((x - v) / h).powi(2)).exp())
        .sum::<f64>()
        * norm
}
