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

/// The order statistic `k` (0-based) of `values`, reordering them (O(N)).
fn order_statistic(values: &mut [f64], k: usize) -> f64 {
    *values.select_nth_unstable_by(k, f64::total_cmp).1
}

/// The type-7 p-quantile of unsorted `values` by selection (O(N)), reordering them.
fn selected_quantile(values: &mut [f64], p: f64) -> f64 {
    let n = values.len();
    let h = (n - 1) as f64 * p.clamp(0.0, 1.0);
    let k = (h.floor() as usize).min(n - 1);
    let frac = h - k as f64;
    let low = order_statistic(values, k);
    if frac > 0.0 && k + 1 < n {
        // After selection every value beyond k is ≥ the k-th: the next one is their minimum.
        let next = values[k + 1..]
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min);
        low + frac * (next - low)
    } else {
        low
    }
}

/// The same quantiles and standard errors as [`quantile`] on the sorted sample with Silverman's
/// bandwidth ([`super::kde::silverman_bandwidth`]), computed from unsorted `values` by
/// selection in O(N) per probability (no sort), reordering them: for many samples at many
/// recorded times.
///
/// # Panics
///
/// If `values` is empty.
pub fn quantiles_unsorted(values: &mut [f64], probabilities: &[f64]) -> Vec<Quantile> {
    let n = values.len();
    let mean = values.iter().sum::<f64>() / n as f64;
    let sd = if n > 1 {
        (values.iter().map(|y| (y - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
    } else {
        0.0
    };
    let iqr = selected_quantile(values, 0.75) - selected_quantile(values, 0.25);
    let spread = if iqr > 0.0 { sd.min(iqr / 1.34) } else { sd };
    let h = if n > 1 {
        0.9 * spread * (n as f64).powf(-0.2)
    } else {
        0.0
    };
    probabilities
        .iter()
        .map(|&p| {
            let value = selected_quantile(values, p);
            let standard_error = if h > 0.0 {
                let norm = n as f64 * h * (2.0 * std::f64::consts::PI).sqrt();
                let f: f64 = values
                    .iter()
                    .map(|&y| {
                        let u = (value - y) / h;
                        if u.abs() < 8.0 {
                            (-0.5 * u * u).exp()
                        } else {
                            0.0
                        }
                    })
                    .sum::<f64>()
                    / norm;
                (p * (1.0 - p) / n as f64).sqrt() / f
            } else {
                0.0
            };
            Quantile {
                probability: p,
                value,
                standard_error,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::surrogate::kde::silverman_bandwidth;

    #[test]
    fn selection_gives_the_sorted_quantiles() {
        let values: Vec<f64> = (0..1001)
            .map(|i| ((i * 7919) % 1001) as f64 * 0.37 - 3.0)
            .collect();
        let mut sorted = values.clone();
        sorted.sort_by(f64::total_cmp);
        let h = silverman_bandwidth(&sorted);
        let ps = [0.01, 0.05, 0.3333, 0.5, 0.95, 0.999];
        let mut work = values.clone();
        for (a, &p) in quantiles_unsorted(&mut work, &ps).iter().zip(&ps) {
            let b = quantile(&sorted, p, h);
            assert_eq!(a.value, b.value, "p {p}");
            assert!((a.standard_error - b.standard_error).abs() < 1e-12 * b.standard_error);
        }
    }
}
