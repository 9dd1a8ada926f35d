//! Quantiles and exceedance probabilities of sampled outputs, with standard errors.
//!
//! **Quantile.** From N i.i.d. samples sorted as y₍₀₎ ≤ … ≤ y₍N−1₎, the estimate of the
//! p-quantile interpolates between order statistics (Hyndman & Fan type 7):
//!
//! ```text
//! h = (N − 1) p,   q̂_p = y₍⌊h⌋₎ + (h − ⌊h⌋) (y₍⌊h⌋+1₎ − y₍⌊h⌋₎)
//! ```
//!
//! Its asymptotic standard error (Bahadur; Serfling 1980, §2.3.3) is
//!
//! ```text
//! SE(q̂_p) = √(p (1 − p) / N) / f(q_p)
//! ```
//!
//! with the density f estimated by the Gaussian KDE of [`super::kde`] at q̂_p. It is 0 for a
//! constant output, and unreliable where f is small (the extreme tails) or N p (1 − p) < 10.
//!
//! **Exceedance.** P(y > c) is estimated by the fraction p̂ of samples with y > c, with the
//! binomial standard error `√(p̂ (1 − p̂) / N)`. With fewer than [`FEW_EVENTS`] samples on one
//! side (N p̂ < 10 or N (1 − p̂) < 10) the normal approximation fails; the result then carries
//! a note and, for p̂ = 0 or 1, the one-sided 95 % bound 3/N ("rule of three") as its standard
//! error instead of 0.
//!
//! ```
//! use gpcsim::surrogate::quantile::{empirical_quantile, exceedance};
//! use gpcsim::surrogate::Condition;
//! let sorted = [1.0, 2.0, 3.0, 4.0, 5.0];
//! assert_eq!(empirical_quantile(&sorted, 0.5), 3.0);
//! assert_eq!(empirical_quantile(&sorted, 0.125), 1.5);
//! let c: Condition = "y > 3.5".parse().unwrap();
//! let p = exceedance(sorted.iter().copied(), &c);
//! assert_eq!((p.value, p.events, p.samples), (0.4, 2, 5));
//! assert!((p.standard_error - (0.4f64 * 0.6 / 5.0).sqrt()).abs() < 1e-15);
//! assert!(p.note.is_some()); // 2 events: the standard error is rough
//! ```
//!
//! ## Reference
//! R. J. Hyndman, Y. Fan, *Sample quantiles in statistical packages*, Amer. Statist. 50 (1996)
//! 361–365; R. J. Serfling, *Approximation Theorems of Mathematical Statistics*, Wiley 1980;
//! B. D. Jovanovic, P. S. Levy, *A look at the rule of three*, Amer. Statist. 51 (1997) 137–139.

use super::condition::Condition;
use super::kde::density_at;
use super::stats::{Probability, Quantile};

/// Below this many samples on either side of a threshold, the binomial standard error is rough.
pub const FEW_EVENTS: usize = 10;

/// The type-7 p-quantile of a sorted, non-empty sample (p in `[0, 1]`).
///
/// # Panics
///
/// If `sorted` is empty.
pub fn empirical_quantile(sorted: &[f64], p: f64) -> f64 {
    let n = sorted.len();
    let h = (n - 1) as f64 * p.clamp(0.0, 1.0);
    let k = (h.floor() as usize).min(n - 1);
    let frac = h - k as f64;
    if k + 1 < n {
        sorted[k] + frac * (sorted[k + 1] - sorted[k])
    } else {
        sorted[k]
    }
}

/// The p-quantile of a sorted sample with its asymptotic standard error, the density taken from
/// the KDE of bandwidth `bandwidth` (0 for a constant sample: the error is then 0).
///
/// # Panics
///
/// If `sorted` is empty.
pub fn quantile(sorted: &[f64], p: f64, bandwidth: f64) -> Quantile {
    let value = empirical_quantile(sorted, p);
    let n = sorted.len() as f64;
    let standard_error = if bandwidth > 0.0 {
        (p * (1.0 - p) / n).sqrt() / density_at(sorted, bandwidth, value)
    } else {
        0.0
    };
    Quantile {
        probability: p,
        value,
        standard_error,
    }
}

/// The fraction of `values` satisfying `condition`, with its binomial standard error (see the
/// [module documentation](self)).
pub fn exceedance(values: impl IntoIterator<Item = f64>, condition: &Condition) -> Probability {
    let (mut events, mut samples) = (0usize, 0usize);
    for y in values {
        samples += 1;
        events += usize::from(condition.holds(y));
    }
    probability(events, samples)
}

/// The probability estimate of `events` out of `samples` (see the [module documentation](self)).
pub fn probability(events: usize, samples: usize) -> Probability {
    let n = samples.max(1) as f64;
    let value = events as f64 / n;
    let mut standard_error = (value * (1.0 - value) / n).sqrt();
    let fewest = events.min(samples - events.min(samples));
    let note = (fewest < FEW_EVENTS).then(|| {
        format!(
            "only {fewest} of {samples} samples on one side of the threshold: the standard error is rough; take more samples"
        )
    });
    if fewest == 0 {
        // No event seen: a 95 % one-sided bound instead of a standard error of 0.
        standard_error = 3.0 / n;
    }
    Probability {
        value,
        standard_error,
        events,
        samples,
        note,
    }
}
