//! Leave-one-out errors of a least-squares fit in closed form.
//!
//! For least squares `ŷ = H y` with hat matrix `H = Ψ(ΨᵀWΨ)⁻¹ΨᵀW` (diagonal `h_i`, which is
//! `Σ_j Q_ij²` for `W^½Ψ = QR`), the prediction at x_i of the fit without point i differs from
//! `y_i` by (Sherman–Morrison)
//!
//! ```text
//! e_i = (y_i − ŷ_i) / (1 − h_i),
//! Err_LOO  = (1/N) Σ_i w_i e_i² / V̂ar(y),   V̂ar(y) = Σ_i w_i (y_i − ȳ)² / (N − 1),
//! Err_LOO* = Err_LOO · T(P, N),   T(P, N) = N/(N − P) · (1 + tr(C⁻¹)/N),   C = ΨᵀWΨ / N,
//! ```
//!
//! with weights of mean 1 (all 1 without weights), ȳ the weighted mean, P the number of terms;
//! `tr(C⁻¹)/N = ‖R⁻¹‖_F²`. The corrected error is +∞ for P ≥ N; the plain one is +∞ when some
//! `h_i = 1` (a point the fit interpolates whatever its value); both are +∞ for P ≥ N. An output
//! constant to rounding (`V̂ar(y) ≤ (ε ȳ)²`) is fitted exactly by the constant term: its errors
//! are 0 (for P < N).
//!
//! ## Reference
//! * G. Blatman, B. Sudret, *Adaptive sparse polynomial chaos expansion based on least angle
//!   regression*, J. Comput. Phys. 230 (2011) 2345–2367, eqs. (38)–(41).
//! * O. Chapelle, V. Vapnik, Y. Bengio, *Model selection for small sample regression*, Machine
//!   Learning 48 (2002) 9–23.

/// The relative LOO error and its corrected form.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LooErrors {
    /// `Err_LOO`.
    pub relative: f64,
    /// `Err_LOO · T(P, N)`.
    pub corrected: f64,
}

/// The weighted sample variance `Σ w_i (y_i − ȳ)² / (N − 1)` (weights of mean 1, or all 1),
/// and the weighted mean ȳ.
pub fn sample_variance(y: &[f64], weights: Option<&[f64]>) -> (f64, f64) {
    let n = y.len() as f64;
    let w = |i: usize| weights.map_or(1.0, |w| w[i]);
    let mean = y.iter().enumerate().map(|(i, v)| w(i) * v).sum::<f64>() / n;
    let ss: f64 = y
        .iter()
        .enumerate()
        .map(|(i, v)| w(i) * (v - mean).powi(2))
        .sum();
    (if n > 1.0 { ss / (n - 1.0) } else { 0.0 }, mean)
}

/// The correction factor `T(P, N) = N/(N − P) · (1 + tr(C⁻¹)/N)`, +∞ for P ≥ N;
/// `trace_over_n` is `tr(C⁻¹)/N = ‖R⁻¹‖_F²`.
///
/// ```
/// // An orthonormal design (C = I): T = N/(N−P) · (1 + P/N).
/// let t = gpcsim::regression::loo::correction(10, 100, 10.0 / 100.0);
/// assert!((t - 100.0 / 90.0 * 1.1).abs() < 1e-15);
/// ```
pub fn correction(terms: usize, samples: usize, trace_over_n: f64) -> f64 {
    if terms >= samples {
        return f64::INFINITY;
    }
    let n = samples as f64;
    n / (n - terms as f64) * (1.0 + trace_over_n)
}

/// LOO errors of a fit of P = `terms` terms: `residual` is the weighted residual
/// `√w_i (y_i − ŷ_i)`, `hat` the hat diagonal, `variance` and `mean` those of
/// [`sample_variance`], `trace_over_n` = ‖R⁻¹‖_F².
pub fn loo_errors(
    residual: &[f64],
    hat: &[f64],
    (variance, mean): (f64, f64),
    terms: usize,
    trace_over_n: f64,
) -> LooErrors {
    let n = residual.len();
    if terms >= n {
        return LooErrors {
            relative: f64::INFINITY,
            corrected: f64::INFINITY,
        };
    }
    if variance <= (f64::EPSILON * mean).powi(2) {
        return LooErrors {
            relative: 0.0,
            corrected: 0.0,
        };
    }
    let mut sum = 0.0;
    for (r, h) in residual.iter().zip(hat) {
        let d = 1.0 - h;
        if d <= 0.0 {
            sum = f64::INFINITY;
            break;
        }
        sum += (r / d).powi(2);
    }
    let relative = sum / n as f64 / variance;
    let corrected = relative * correction(terms, n, trace_over_n);
    LooErrors {
        relative,
        corrected: if corrected.is_nan() {
            f64::INFINITY
        } else {
            corrected
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The closed form against brute force: refit without each point.
    #[test]
    fn closed_form_equals_refitting_without_each_point() {
        // Straight-line fit y ≈ c0 + c1 t at 6 points.
        let t = [0.0, 1.0, 2.0, 3.0, 4.0, 6.0];
        let y = [1.0, 2.5, 2.9, 4.2, 5.1, 6.0];
        let line = |skip: Option<usize>| {
            let idx: Vec<usize> = (0..6).filter(|&i| Some(i) != skip).collect();
            let n = idx.len() as f64;
            let (st, sy) = idx
                .iter()
                .fold((0.0, 0.0), |a, &i| (a.0 + t[i], a.1 + y[i]));
            let (mt, my) = (st / n, sy / n);
            let sxy: f64 = idx.iter().map(|&i| (t[i] - mt) * (y[i] - my)).sum();
            let sxx: f64 = idx.iter().map(|&i| (t[i] - mt).powi(2)).sum();
            let b = sxy / sxx;
            (my - b * mt, b)
        };
        let brute: f64 = (0..6)
            .map(|i| {
                let (a, b) = line(Some(i));
                (y[i] - a - b * t[i]).powi(2)
            })
            .sum::<f64>()
            / 6.0;
        let mut qr = super::super::qr::IncrementalQr::new(6);
        let mut res = super::super::qr::Residual::new(&y);
        for col in [vec![1.0; 6], t.to_vec()] {
            let q = qr.push(&col).unwrap().to_vec();
            res.absorb(&q);
        }
        let v = sample_variance(&y, None);
        let e = loo_errors(&res.r, qr.hat(), v, 2, qr.rinv_frobenius2());
        assert!(
            (e.relative - brute / v.0).abs() < 1e-13 * e.relative,
            "{e:?}"
        );
        assert!(e.corrected > e.relative);
    }
}
