//! A-posteriori error estimates of spectral solutions.
//!
//! **Estimator.** A gPC solution of degree `p` is compared with the same method one level
//! lower — Galerkin of degree `p − 1`; collocation of degree `p − 1` on the grid one level
//! smaller (`n − 1` points per input, or Smolyak level `ℓ − 1`) — and the change of every
//! statistic is taken as the estimate of the error of the degree-`p` statistic:
//!
//! ```text
//! ε_μ(s, t) = |μ_p(s, t) − μ_{p−1}(s, t)|       ε_σ(s, t) = |σ_p(s, t) − σ_{p−1}(s, t)|
//! ```
//!
//! When the expansion converges (spectrally, for smooth dependence on the inputs), the error of
//! degree `p` is smaller than the change from `p − 1` to `p`, so the estimate is conservative;
//! where the expansion has stopped converging (gPC's long-time failure on oscillators, a
//! non-smooth output) the change stays large and the estimate says so. The estimate is
//! reported per state as its maximum over the recorded steps and its value at the last step,
//! and judged relative to the state's scale `max_t max(|μ(t)|, σ(t))`.
//!
//! ## Reference
//! D. Xiu, *Numerical Methods for Stochastic Computations*, Princeton 2010, §6.4 and §7.2 (the
//! error of gPC Galerkin and collocation, and its estimation by successive degrees);
//! O. Le Maître, O. Knio, *Spectral Methods for Uncertainty Quantification*, Springer 2010,
//! §4.5.

use crate::method::ErrorEstimate;
use crate::stats::Statistics;

/// The default tolerance of the relative error estimate.
pub const DEFAULT_TOLERANCE: f64 = 1e-3;

/// Per state, `max_t max(|μ(t)|, σ(t))`: the scale errors are judged against (1 where it is 0).
pub fn state_scales(stats: &Statistics) -> Vec<f64> {
    (0..stats.states)
        .map(|s| {
            let scale = (0..stats.len())
                .map(|r| stats.mean(r, s).abs().max(stats.std(r, s)))
                .fold(0.0, f64::max);
            if scale > 0.0 && scale.is_finite() {
                scale
            } else {
                1.0
            }
        })
        .collect()
}

/// The change of every statistic from `lower` to `higher` (same recorded steps) as the error
/// estimate of `higher`, judged against `tolerance` relative to each state's scale.
pub fn change_estimate(
    lower: &Statistics,
    higher: &Statistics,
    estimator: impl Into<String>,
    tolerance: f64,
) -> ErrorEstimate {
    let states = higher.states;
    let steps = higher.len().min(lower.len());
    let last = steps.saturating_sub(1);
    let mut mean_max = vec![0.0f64; states];
    let mut std_max = vec![0.0f64; states];
    for r in 0..steps {
        for s in 0..states {
            mean_max[s] = mean_max[s].max((higher.mean(r, s) - lower.mean(r, s)).abs());
            std_max[s] = std_max[s].max((higher.std(r, s) - lower.std(r, s)).abs());
        }
    }
    let mean_at_end: Vec<f64> = (0..states)
        .map(|s| (higher.mean(last, s) - lower.mean(last, s)).abs())
        .collect();
    let std_at_end: Vec<f64> = (0..states)
        .map(|s| (higher.std(last, s) - lower.std(last, s)).abs())
        .collect();
    ErrorEstimate::new(
        estimator.into(),
        mean_max,
        mean_at_end,
        std_max,
        std_at_end,
        state_scales(higher),
        tolerance,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stats(values: &[(f64, f64)]) -> Statistics {
        let mut s = Statistics::with_capacity(1, values.len());
        for (r, &(m, d)) in values.iter().enumerate() {
            s.push(r as f64, &[m], &[d]);
        }
        s
    }

    #[test]
    fn the_change_between_degrees_is_the_estimate() {
        let low = stats(&[(1.0, 0.0), (2.0, 0.5), (3.0, 1.0)]);
        let high = stats(&[(1.0, 0.0), (2.1, 0.5), (3.0, 1.2)]);
        let e = change_estimate(&low, &high, "change", 1e-3);
        assert!((e.mean_max[0] - 0.1).abs() < 1e-12);
        assert_eq!(e.mean_at_end[0], 0.0);
        assert!((e.std_max[0] - 0.2).abs() < 1e-12);
        assert!((e.std_at_end[0] - 0.2).abs() < 1e-12);
        // Scale 3: relative 0.2 / 3 exceeds 1e-3.
        assert_eq!(e.scale[0], 3.0);
        assert!(e.exceeds_tolerance);
        let e = change_estimate(&high, &high, "change", 1e-3);
        assert!(!e.exceeds_tolerance);
    }
}
