//! Validation of the points and the design matrix `Ψ_{iα} = Φ_α(ξ_i)`.
//!
//! Each point x_i (physical units) is mapped to the germ `ξ_i = to_standard(x_i)` coordinate by
//! coordinate; a point is refused outside the support of its family (e.g. `[−1, 1]` for
//! Legendre/Jacobi, `[0, ∞)` for Laguerre), and any NaN or infinite value is refused, naming
//! the row and the column. The matrix is stored column-major (column α contiguous), the layout
//! the column-wise QR and LARS read; with weights, row i is scaled by `√w̃_i`, where
//! `w̃_i = N w_i / Σ w` are the weights rescaled to mean 1, so that `C = ΨᵀW̃Ψ / N` estimates
//! the Gram matrix `E[Φ_α Φ_β] = δ_{αβ}` of the orthonormal basis.
//!
//! ## Reference
//! G. Blatman, B. Sudret, *Adaptive sparse polynomial chaos expansion based on least angle
//! regression*, J. Comput. Phys. 230 (2011) 2345–2367, §2.3 (the experimental design and its
//! information matrix).

use super::{RegressionError, RegressionMethod, SUPPORT_SLACK};
use crate::basis::Basis;
use crate::distribution::Distribution;
use crate::family::Family;
use crate::pce::BasisEvaluator;

/// Validated points: germ coordinates, outputs and weights.
#[derive(Debug, Clone)]
pub struct Data {
    /// The family of each input.
    pub families: Vec<Family>,
    /// Number of points N.
    pub samples: usize,
    /// Number of outputs K.
    pub outputs: usize,
    /// Germ coordinates, N×d row-major.
    pub xi: Vec<f64>,
    /// Outputs, column-major: output `o` is `y[o*N..(o+1)*N]`.
    pub y: Vec<f64>,
    /// The weights as given (projection uses them as they are).
    pub weights: Option<Vec<f64>>,
    /// The weights rescaled to mean 1 when all are ≥ 0 with a positive sum (least squares and
    /// the LOO error use these); `None` without weights or when some weight is negative.
    pub ls_weights: Option<Vec<f64>>,
}

impl Data {
    /// Number of inputs d.
    pub fn dims(&self) -> usize {
        self.families.len()
    }
    /// Output `o` at every point.
    pub fn output(&self, o: usize) -> &[f64] {
        &self.y[o * self.samples..(o + 1) * self.samples]
    }
    /// Whether least squares on these points may use a weighted hat matrix: no weights, or all
    /// weights ≥ 0 with a positive sum.
    pub fn has_ls_weights(&self) -> bool {
        self.weights.is_none() || self.ls_weights.is_some()
    }
}

/// Checks shapes, finiteness, supports and weights, and maps the points to the germ.
///
/// # Errors
///
/// [`RegressionError::NoInputs`], [`RegressionError::NoOutputs`], [`RegressionError::NoPoints`],
/// [`RegressionError::PointShape`], [`RegressionError::OutputShape`],
/// [`RegressionError::WeightCount`], [`RegressionError::NonFiniteInput`],
/// [`RegressionError::NonFiniteOutput`], [`RegressionError::OutsideSupport`],
/// [`RegressionError::BadWeight`] (NaN or infinite; negative for OLS and LARS),
/// [`RegressionError::WeightSum`], [`RegressionError::ProjectionNeedsWeights`].
///
/// ```
/// use gpcsim::distribution::{Distribution, Uniform};
/// use gpcsim::regression::{design_matrix, RegressionError, RegressionMethod};
/// let inputs: Vec<Distribution> = vec![Uniform::new(0.0, 1.0).unwrap().into()];
/// let err = design_matrix::validate(&inputs, &[0.5, 1.5], &[1.0, 2.0], 1, None, RegressionMethod::Ols)
///     .unwrap_err();
/// assert_eq!(err.to_string(), "input 0 of row 1 is 1.5, outside the support [0, 1] of its distribution");
/// ```
pub fn validate(
    inputs: &[Distribution],
    x: &[f64],
    y: &[f64],
    outputs: usize,
    weights: Option<&[f64]>,
    method: RegressionMethod,
) -> Result<Data, RegressionError> {
    let dims = inputs.len();
    if dims == 0 {
        return Err(RegressionError::NoInputs);
    }
    if outputs == 0 {
        return Err(RegressionError::NoOutputs);
    }
    if !x.len().is_multiple_of(dims) {
        return Err(RegressionError::PointShape {
            values: x.len(),
            dims,
        });
    }
    let samples = x.len() / dims;
    if samples == 0 {
        return Err(RegressionError::NoPoints);
    }
    if y.len() != samples * outputs {
        return Err(RegressionError::OutputShape {
            values: y.len(),
            samples,
            outputs,
        });
    }
    let families: Vec<Family> = inputs.iter().map(Distribution::family).collect();
    let mut xi = vec![0.0; x.len()];
    for (row, (point, germ)) in x.chunks(dims).zip(xi.chunks_mut(dims)).enumerate() {
        for (input, ((&value, g), dist)) in
            point.iter().zip(germ.iter_mut()).zip(inputs).enumerate()
        {
            if !value.is_finite() {
                return Err(RegressionError::NonFiniteInput { row, input, value });
            }
            let z = dist.to_standard(value);
            let (lo, hi) = families[input].support();
            if z < lo - SUPPORT_SLACK || z > hi + SUPPORT_SLACK {
                return Err(RegressionError::OutsideSupport {
                    row,
                    input,
                    value,
                    low: dist.from_standard(lo),
                    high: dist.from_standard(hi),
                });
            }
            *g = z;
        }
    }
    let mut by_output = vec![0.0; y.len()];
    for (row, values) in y.chunks(outputs).enumerate() {
        for (output, &value) in values.iter().enumerate() {
            if !value.is_finite() {
                return Err(RegressionError::NonFiniteOutput { row, output, value });
            }
            by_output[output * samples + row] = value;
        }
    }
    let least_squares = method != RegressionMethod::Projection;
    let (weights, ls_weights) = match weights {
        None if method == RegressionMethod::Projection => {
            return Err(RegressionError::ProjectionNeedsWeights);
        }
        None => (None, None),
        Some(w) => {
            if w.len() != samples {
                return Err(RegressionError::WeightCount {
                    got: w.len(),
                    samples,
                });
            }
            if let Some((row, &weight)) = w
                .iter()
                .enumerate()
                .find(|(_, v)| !v.is_finite() || (least_squares && **v < 0.0))
            {
                return Err(RegressionError::BadWeight { row, weight });
            }
            let sum: f64 = w.iter().sum();
            let nonnegative = w.iter().all(|&v| v >= 0.0);
            if least_squares && sum <= 0.0 {
                return Err(RegressionError::WeightSum { sum });
            }
            let ls = (nonnegative && sum > 0.0)
                .then(|| w.iter().map(|v| v * samples as f64 / sum).collect());
            (Some(w.to_vec()), ls)
        }
    };
    Ok(Data {
        families,
        samples,
        outputs,
        xi,
        y: by_output,
        weights,
        ls_weights,
    })
}

/// `Ψ` (or `W̃^½ Ψ` with `row_scale = Some(√w̃)`), N×M column-major: entry (i, α) is
/// `out[α*N + i]`.
pub fn build(basis: &Basis, data: &Data, row_scale: Option<&[f64]>) -> Vec<f64> {
    let n = data.samples;
    let m = basis.len();
    let dims = data.dims();
    let evaluator = BasisEvaluator::new(basis, &data.families);
    let mut scratch = evaluator.scratch();
    let mut phi = vec![0.0; m];
    let mut psi = vec![0.0; n * m];
    for i in 0..n {
        evaluator.eval_into(&data.xi[i * dims..(i + 1) * dims], &mut scratch, &mut phi);
        let s = row_scale.map_or(1.0, |s| s[i]);
        for (a, &p) in phi.iter().enumerate() {
            psi[a * n + i] = s * p;
        }
    }
    psi
}

/// `√w̃_i` for the least-squares weights of `data`, if any.
pub fn row_scale(data: &Data) -> Option<Vec<f64>> {
    data.ls_weights
        .as_ref()
        .map(|w| w.iter().map(|v| v.sqrt()).collect())
}
