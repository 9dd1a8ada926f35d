//! Tick positions and tick label text.
//!
//! Tick values are the ones plotters itself will use (we ask the same
//! coordinate types for their key points), and labels are formatted with just
//! enough digits to tell neighbouring ticks apart: `0.5, 1.0, 1.5`,
//! `2e-5, 4e-5`, `1e-3, 1e-2`, never `0.30000000000000004`.

use plotters::coord::combinators::{IntoLogRange, LogCoord};
use plotters::coord::ranged1d::Ranged;
use plotters::coord::types::RangedCoordf64;

use super::Scale;
use super::prepare::AxisRange;

/// The tick values plotters will label for `range` with at most `max_ticks`.
pub(crate) fn tick_values(range: AxisRange, max_ticks: usize) -> Vec<f64> {
    match range.scale {
        Scale::Linear => RangedCoordf64::from(range.lo..range.hi).key_points(max_ticks),
        Scale::Log => LogCoord::from((range.lo..range.hi).log_scale()).key_points(max_ticks),
    }
}

/// How to print the labels of one axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum TickFormat {
    /// Fixed-point with a given number of decimals.
    Fixed { decimals: usize, zero: f64 },
    /// Scientific with a given number of significant digits.
    Scientific { significant: usize, zero: f64 },
    /// Each label on its own (log axes: ticks are 1, 2, 5 × 10^k and alike).
    Independent,
}

/// Smallest number of decimals that represents `step` (to 1 ppm).
fn decimals_for(step: f64) -> usize {
    (0..=15)
        .find(|&d| {
            let scaled = step * 10f64.powi(d as i32);
            (scaled.round() - scaled).abs() <= 1e-6 * scaled.abs().max(1e-300)
        })
        .unwrap_or(15)
}

impl TickFormat {
    /// Chooses the format for an axis whose labelled ticks are `ticks`.
    pub(crate) fn for_axis(range: AxisRange, ticks: &[f64]) -> Self {
        if range.scale == Scale::Log {
            return TickFormat::Independent;
        }
        let step = match ticks {
            [a, b, ..] => (b - a).abs(),
            _ => (range.hi - range.lo).abs() / 5.0,
        };
        if !(step.is_finite() && step > 0.0) {
            return TickFormat::Independent;
        }
        let zero = step * 1e-9;
        let magnitude = ticks
            .iter()
            .chain([&range.lo, &range.hi])
            .fold(0.0f64, |m, v| m.max(v.abs()));
        let decimals = decimals_for(step);
        if magnitude < 1e6 && decimals <= 4 {
            return TickFormat::Fixed { decimals, zero };
        }
        let step_exp = step.log10().floor();
        let step_digits = decimals_for(step / 10f64.powf(step_exp));
        let top_exp = magnitude.log10().floor();
        let significant = (top_exp - step_exp) as i64 + 1 + step_digits as i64;
        TickFormat::Scientific {
            significant: significant.clamp(1, 15) as usize,
            zero,
        }
    }

    /// The label text of tick value `v`.
    pub(crate) fn format(&self, v: f64) -> String {
        match *self {
            TickFormat::Fixed { decimals, zero } => {
                if v.abs() <= zero {
                    format!("{:.decimals$}", 0.0)
                } else {
                    format!("{v:.decimals$}")
                }
            }
            TickFormat::Scientific { significant, zero } => {
                if v.abs() <= zero {
                    "0".to_owned()
                } else {
                    trim_scientific(&format!("{:.*e}", significant - 1, v))
                }
            }
            TickFormat::Independent => format_independent(v),
        }
    }
}

/// `1.50e5` → `1.5e5`, `2.0e-3` → `2e-3`.
fn trim_scientific(text: &str) -> String {
    match text.split_once('e') {
        Some((mantissa, exponent)) => {
            let mantissa = if mantissa.contains('.') {
                mantissa.trim_end_matches('0').trim_end_matches('.')
            } else {
                mantissa
            };
            format!("{mantissa}e{exponent}")
        }
        None => text.to_owned(),
    }
}

/// A label for a value on its own: 6 significant digits, plain notation for
/// moderate magnitudes, scientific otherwise.
fn format_independent(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{}", if v == 0.0 { 0.0 } else { v });
    }
    let magnitude = v.abs();
    if (1e-3..1e5).contains(&magnitude) {
        let decimals = (5 - magnitude.log10().floor() as i32).clamp(0, 8) as usize;
        let text = format!("{v:.decimals$}");
        if text.contains('.') {
            text.trim_end_matches('0').trim_end_matches('.').to_owned()
        } else {
            text
        }
    } else {
        trim_scientific(&format!("{v:.5e}"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn labels(lo: f64, hi: f64, scale: Scale, n: usize) -> Vec<String> {
        let range = AxisRange { lo, hi, scale };
        let ticks = tick_values(range, n);
        let format = TickFormat::for_axis(range, &ticks);
        ticks.iter().map(|&v| format.format(v)).collect()
    }

    #[test]
    fn linear_labels_are_clean() {
        let l = labels(-0.05, 1.05, Scale::Linear, 6);
        assert_eq!(l, ["0.0", "0.2", "0.4", "0.6", "0.8", "1.0"]);
        let l = labels(-3.0, 103.0, Scale::Linear, 6);
        assert_eq!(l, ["0", "20", "40", "60", "80", "100"]);
        let l = labels(0.0, 3e-7, Scale::Linear, 4);
        assert!(l.iter().all(|s| s == "0" || s.contains("e-")), "{l:?}");
        let l = labels(1.0e9, 1.3e9, Scale::Linear, 4);
        assert!(l.iter().all(|s| s.contains("e9")), "{l:?}");
        // Distinct ticks get distinct labels.
        let l = labels(1000.0, 1000.001, Scale::Linear, 5);
        let mut dedup = l.clone();
        dedup.dedup();
        assert_eq!(dedup.len(), l.len(), "{l:?}");
    }

    #[test]
    fn log_labels() {
        let l = labels(1e-6, 1e2, Scale::Log, 10);
        assert!(l.contains(&"1e-6".to_owned()), "{l:?}");
        assert!(l.contains(&"0.01".to_owned()), "{l:?}");
        assert!(l.contains(&"100".to_owned()), "{l:?}");
        let l = labels(1.0, 5.0, Scale::Log, 10);
        assert!(l.len() >= 2, "{l:?}");
    }
}
