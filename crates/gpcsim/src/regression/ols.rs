//! Ordinary (or weighted) least squares on a whole candidate basis.
//!
//! ```text
//! min_c Σ_i w_i (y_i − ψ_iᵀ c)²,   W^½ Ψ = Q R,   c = R⁻¹ Qᵀ W^½ y,   κ₂ = σ_max(R)/σ_min(R),
//! ```
//!
//! one factorisation shared by all outputs, with the closed-form LOO errors of [`super::loo`].
//! N < M is refused ([`RegressionError::UnderDetermined`]), and so is a design matrix without
//! full column rank ([`RegressionError::RankDeficient`]).
//!
//! ## Reference
//! Å. Björck, *Numerical Methods for Least Squares Problems*, SIAM 1996, §2.4 (least squares by
//! Gram–Schmidt QR).

use super::design_matrix::{self, Data};
use super::loo;
use super::qr::{IncrementalQr, Residual};
use super::{OutputFit, RegressionError, SelectedTerms};
use crate::basis::Basis;

/// Least squares of every output of `data` on all of `basis`.
///
/// # Errors
///
/// [`RegressionError::UnderDetermined`] if N < M, [`RegressionError::RankDeficient`] if a
/// column of the design matrix depends on the earlier ones.
pub fn fit(basis: &Basis, data: &Data) -> Result<Vec<SelectedTerms>, RegressionError> {
    let (n, m) = (data.samples, basis.len());
    if n < m {
        return Err(RegressionError::UnderDetermined {
            samples: n,
            terms: m,
        });
    }
    let scale = design_matrix::row_scale(data);
    let psi = design_matrix::build(basis, data, scale.as_deref());
    let mut qr = IncrementalQr::new(n);
    let mut residuals: Vec<Residual> = (0..data.outputs)
        .map(|o| Residual::new(&weighted(data.output(o), scale.as_deref())))
        .collect();
    for term in 0..m {
        let q = qr.push(&psi[term * n..(term + 1) * n]).map_err(|_| {
            RegressionError::RankDeficient {
                samples: n,
                terms: m,
                term,
            }
        })?;
        for r in &mut residuals {
            r.absorb(q);
        }
    }
    let condition_number = qr.condition_number(m);
    let trace = qr.rinv_frobenius2();
    Ok(residuals
        .iter()
        .enumerate()
        .map(|(o, r)| {
            let v = loo::sample_variance(data.output(o), data.ls_weights.as_deref());
            SelectedTerms {
                terms: (0..m).collect(),
                coefficients: qr.solve(&r.z),
                fit: OutputFit::new(loo::loo_errors(&r.r, qr.hat(), v, m, trace), m),
                condition_number,
            }
        })
        .collect())
}

/// `√w_i y_i`, or `y` without weights.
pub fn weighted(y: &[f64], scale: Option<&[f64]>) -> Vec<f64> {
    match scale {
        Some(s) => y.iter().zip(s).map(|(v, s)| v * s).collect(),
        None => y.to_vec(),
    }
}
