//! Tick positions and tick label text.
//!
//! Tick values are the ones plotters itself will use (we ask the same
//! coordinate types for their key points), and labels are formatted with just
//! enough digits to tell neighbouring ticks apart: `0.5, 1.0, 1.5`,
//! `2e-5, 4e-5`, `1e-3, 1e-2`, never `0.30000000000000004`.

use plotters::coord::ranged1d::Ranged;
use plotters::coord::types::RangedCoordf64;

use super::Scale;
use super::prepare::AxisRange;

/// The labelled tick values for `range` with at most `max_ticks` ticks.
///
/// Linear axes use plotters' own key points (so these are exactly the ticks
/// the mesh draws); log axes use [`log_ticks`], which the renderer installs
/// explicitly.
pub(crate) fn tick_values(range: AxisRange, max_ticks: usize) -> Vec<f64> {
    match range.scale {
        Scale::Linear => RangedCoordf64::from(range.lo..range.hi).key_points(max_ticks),
        Scale::Log => log_ticks(range.lo, range.hi, max_ticks).bold,
    }
}

/// Tick positions of a log axis.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct LogTicks {
    /// Labelled ticks with bold grid lines.
    pub bold: Vec<f64>,
    /// Unlabelled ticks with light grid lines.
    pub light: Vec<f64>,
}

/// Log-axis ticks for `[lo, hi]` (`0 < lo < hi`), at most `max_ticks` labelled.
///
/// plotters' own log key points drop every tick below `f64::EPSILON` and
/// misbehave when `hi / lo` overflows, so we place them ourselves: powers of
/// ten (every s-th decade when there are too many), plus 2× and 5× multiples
/// when the axis spans few decades.
pub(crate) fn log_ticks(lo: f64, hi: f64, max_ticks: usize) -> LogTicks {
    let max_ticks = max_ticks.max(2);
    let inside = |v: f64| v >= lo * (1.0 - 1e-9) && v <= hi * (1.0 + 1e-9);
    let first = (lo.log10() - 1e-9).ceil() as i32;
    let last = (hi.log10() + 1e-9).floor() as i32;
    let decades: Vec<i32> = (first..=last).collect();
    // Parsing gives the correctly rounded power (`powi` is off by an ulp
    // for large |k|).
    let power = |k: i32| format!("1e{k}").parse::<f64>().unwrap_or(f64::NAN);
    // Multiples of the decades just below and inside the range.
    let multiples = |factors: &[f64]| -> Vec<f64> {
        let mut v: Vec<f64> = (first - 1..=last)
            .flat_map(|k| factors.iter().map(move |&m| m * power(k)))
            .filter(|&v| inside(v))
            .collect();
        v.sort_by(f64::total_cmp);
        v
    };
    let n = decades.len();
    if n > max_ticks {
        let stride = n.div_ceil(max_ticks) as i32;
        let bold = decades
            .iter()
            .filter(|&&k| k.rem_euclid(stride) == 0)
            .map(|&k| power(k))
            .collect();
        let light = if n <= 60 {
            decades.iter().map(|&k| power(k)).collect()
        } else {
            Vec::new()
        };
        return LogTicks { bold, light };
    }
    let light = if n <= 30 {
        multiples(&[2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0])
    } else {
        Vec::new()
    };
    let with_125 = multiples(&[1.0, 2.0, 5.0]);
    let bold = if n >= 2 && (with_125.len() > max_ticks || n >= 4) {
        decades.iter().map(|&k| power(k)).collect()
    } else if with_125.len() <= max_ticks && with_125.len() >= 2 {
        with_125
    } else {
        let all = multiples(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]);
        let stride = all.len().div_ceil(max_ticks).max(1);
        all.into_iter().step_by(stride).collect()
    };
    LogTicks { bold, light }
}

/// How to print the labels of one axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum TickFormat {
    /// Fixed-point with a given number of decimals.
    Fixed { decimals: usize, zero: f64 },
    /// Scientific with a given number of significant digits.
    Scientific { significant: usize, zero: f64 },
    /// Each label on its own (log axes: ticks are 1, 2, 5 × 10ᵏ and alike).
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
        assert!(l.contains(&"1e-5".to_owned()), "{l:?}");
        assert!(l.contains(&"0.01".to_owned()), "{l:?}");
        assert!(l.contains(&"100".to_owned()), "{l:?}");
        let l = labels(1.0, 5.0, Scale::Log, 10);
        assert!(l.len() >= 2, "{l:?}");
        // Ticks far below f64::EPSILON are kept (plotters drops them).
        let l = labels(1e-40, 1.0, Scale::Log, 6);
        assert!(
            l.contains(&"1e-40".to_owned()) || l.contains(&"1e-35".to_owned()),
            "{l:?}"
        );
        assert!(l.len() >= 4 && l.len() <= 6, "{l:?}");
        // Huge ranges do not hang and stay within the limit.
        let t = log_ticks(1e-300, 1e300, 8);
        assert!(t.bold.len() <= 8 && t.bold.len() >= 4, "{t:?}");
        let l = labels(3.0, 40.0, Scale::Log, 10);
        assert_eq!(l, ["5", "10", "20"], "{l:?}");
    }
}
