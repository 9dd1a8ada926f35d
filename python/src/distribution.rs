//! Uncertain inputs for black-box models: `normal(mean, std)`, `uniform(low, high)`,
//! `gamma(shape, scale)`, `beta(alpha, beta, low=0, high=1)`, each a validated `Distribution`
//! with the family of its germ (Hermite, Legendre, Laguerre, Jacobi: the Askey scheme), and
//! the inputs argument of `uq` and `fit`: a dict `{name: Distribution}`, a list of
//! `(name, Distribution)` pairs, or a `Model` (its uncertain inputs).
//!
//! ```text
//! normal(μ, σ):       x = μ + σ ξ,                       ξ ~ N(0, 1)       Hermite
//! uniform(a, b):      x = a + (b − a)(ξ + 1)/2,           ξ ~ U(−1, 1)      Legendre
//! gamma(k, θ):        x = θ ξ,                            ξ ~ Gamma(k, 1)   Laguerre(k − 1)
//! beta(α, β, a, b):   x = a + (b − a)(ξ + 1)/2,           ξ on [−1, 1]      Jacobi(β − 1, α − 1)
//! ```
//!
//! ## Reference
//! D. Xiu, G. E. Karniadakis, *The Wiener–Askey polynomial chaos for stochastic differential
//! equations*, SIAM J. Sci. Comput. 24 (2002) 619–644.

use gpcsim::distribution::{Beta, Distribution, Gamma, Normal, Uniform};
use gpcsim::surrogate::NamedInput;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::{invalid, value_error};
use crate::guard::guarded;
use crate::model::PyModel;
use crate::quadrature::PyFamily;

/// A probability distribution of an uncertain input.
#[pyclass(name = "Distribution", module = "gpcsim", frozen)]
#[derive(Clone)]
pub(crate) struct PyDistribution {
    pub(crate) distribution: Distribution,
}

fn wrap(d: impl Into<Distribution>) -> PyDistribution {
    PyDistribution {
        distribution: d.into(),
    }
}

/// `normal(mean, std)`: N(mean, std²), std > 0.
#[pyfunction]
pub(crate) fn normal(mean: f64, std: f64) -> PyResult<PyDistribution> {
    guarded(|| Ok(wrap(Normal::new(mean, std).map_err(invalid)?)))
}

/// `uniform(low, high)`: U(low, high), low < high.
#[pyfunction]
pub(crate) fn uniform(low: f64, high: f64) -> PyResult<PyDistribution> {
    guarded(|| Ok(wrap(Uniform::new(low, high).map_err(invalid)?)))
}

/// `gamma(shape, scale)`: Gamma(shape, scale), both > 0.
#[pyfunction]
pub(crate) fn gamma(shape: f64, scale: f64) -> PyResult<PyDistribution> {
    guarded(|| Ok(wrap(Gamma::new(shape, scale).map_err(invalid)?)))
}

/// `beta(alpha, beta, low=0.0, high=1.0)`: Beta(alpha, beta) on [low, high].
#[pyfunction]
#[pyo3(signature = (alpha, beta, low=0.0, high=1.0))]
pub(crate) fn beta(alpha: f64, beta: f64, low: f64, high: f64) -> PyResult<PyDistribution> {
    guarded(|| Ok(wrap(Beta::new(alpha, beta, low, high).map_err(invalid)?)))
}

#[pymethods]
impl PyDistribution {
    /// The mean.
    #[getter]
    fn mean(&self) -> f64 {
        self.distribution.mean()
    }
    /// The standard deviation.
    #[getter]
    fn std(&self) -> f64 {
        self.distribution.variance().sqrt()
    }
    /// The orthonormal family of its germ.
    #[getter]
    fn family(&self) -> PyFamily {
        PyFamily {
            family: self.distribution.family(),
        }
    }
    /// The density at `x`.
    fn pdf(&self, x: f64) -> f64 {
        self.distribution.pdf(x)
    }
    /// The cumulative distribution at `x`.
    fn cdf(&self, x: f64) -> f64 {
        self.distribution.cdf(x)
    }
    /// The quantile of probability `p`, 0 < p < 1.
    fn inverse_cdf(&self, p: f64) -> PyResult<f64> {
        guarded(|| self.distribution.inverse_cdf(p).map_err(invalid))
    }
    /// The germ ξ of a physical value x.
    fn to_standard(&self, x: f64) -> f64 {
        self.distribution.to_standard(x)
    }
    /// The physical value x of a germ ξ (the Python name mirrors the library's).
    #[allow(clippy::wrong_self_convention)]
    fn from_standard(&self, xi: f64) -> f64 {
        self.distribution.from_standard(xi)
    }
    fn __repr__(&self) -> String {
        self.distribution.describe()
    }
    fn __eq__(&self, other: &Self) -> bool {
        self.distribution == other.distribution
    }
}

/// The named inputs of a `uq`/`fit` call: a dict, a list of (name, Distribution), or a Model.
pub(crate) fn extract_inputs(value: &Bound<'_, PyAny>) -> PyResult<Vec<NamedInput>> {
    let pair = |name: Bound<'_, PyAny>, d: Bound<'_, PyAny>| -> PyResult<NamedInput> {
        let name: String = name.extract()?;
        let d = d.cast::<PyDistribution>().map_err(|_| {
            pyo3::exceptions::PyTypeError::new_err(format!(
                "input {name:?} must be a gpcsim.Distribution (e.g. gpcsim.uniform(-1, 1))"
            ))
        })?;
        Ok(NamedInput::new(name, d.get().distribution))
    };
    let inputs = if let Ok(model) = value.cast::<PyModel>() {
        model
            .get()
            .model
            .system
            .inputs
            .iter()
            .map(|i| NamedInput::new(i.name.clone(), i.distribution))
            .collect()
    } else if let Ok(dict) = value.cast::<PyDict>() {
        dict.iter()
            .map(|(k, v)| pair(k, v))
            .collect::<PyResult<Vec<_>>>()?
    } else {
        value
            .try_iter()?
            .map(|item| {
                let (k, v): (Bound<'_, PyAny>, Bound<'_, PyAny>) = item?.extract()?;
                pair(k, v)
            })
            .collect::<PyResult<Vec<_>>>()?
    };
    if inputs.is_empty() {
        return Err(value_error("no uncertain inputs given"));
    }
    Ok(inputs)
}
