//! Families and Gauss rules: `Family`, `gauss(family, n, **params)`, `TensorRule`.
//!
//! ```text
//! gauss(f, n) → (x, w):  Σᵢ wᵢ p(xᵢ) = E[p(ξ)] for every polynomial p of degree ≤ 2n − 1,
//!                        ξ distributed by the family's probability measure (weights sum to 1)
//! ```
//!
//! A family is named by a string (`"hermite"`, `"legendre"`, `"laguerre"`, `"jacobi"`) with
//! its parameters as keywords (`alpha` for Laguerre; `alpha`, `beta` for Jacobi), or given as a
//! `Family` object.
//!
//! ## Reference
//! G. H. Golub, J. H. Welsch, *Calculation of Gauss quadrature rules*, Math. Comp. 23 (1969)
//! 221–230.

use gpcsim::family::{Family, show_parameter};
use gpcsim::quadrature::{GaussRule, TensorRule, smolyak::smolyak_rule};
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;

use crate::arrays::shaped;
use crate::errors::{count, invalid, value_error};
use crate::guard::guarded;

/// An orthonormal polynomial family of the Askey scheme, over its probability measure.
#[pyclass(name = "Family", module = "gpcsim", frozen, eq)]
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct PyFamily {
    pub(crate) family: Family,
}

/// A family from its name and parameters, refusing parameters that do not apply.
pub(crate) fn family_from(name: &str, alpha: Option<f64>, beta: Option<f64>) -> PyResult<Family> {
    let lower = name.to_ascii_lowercase();
    if alpha.is_some() && matches!(lower.as_str(), "hermite" | "legendre") {
        return Err(value_error(format!(
            "alpha does not apply to family {lower} (only to laguerre and jacobi), got {}",
            show_parameter(alpha.unwrap_or_default())
        )));
    }
    if beta.is_some() && lower != "jacobi" {
        return Err(value_error(format!(
            "beta does not apply to family {lower} (only to jacobi), got {}",
            show_parameter(beta.unwrap_or_default())
        )));
    }
    let (a, b) = (alpha.unwrap_or(0.0), beta.unwrap_or(0.0));
    match lower.as_str() {
        "hermite" => Ok(Family::Hermite),
        "legendre" => Ok(Family::Legendre),
        "laguerre" => Family::laguerre(a).map_err(invalid),
        "jacobi" => Family::jacobi(a, b).map_err(invalid),
        _ => Err(value_error(format!(
            "unknown family {name:?}: use hermite, legendre, laguerre or jacobi"
        ))),
    }
}

/// A family from a Python value: a `Family`, or a name (default parameters).
pub(crate) fn extract_family(value: &Bound<'_, PyAny>) -> PyResult<Family> {
    if let Ok(f) = value.cast::<PyFamily>() {
        return Ok(f.get().family);
    }
    if let Ok(name) = value.extract::<String>() {
        return family_from(&name, None, None);
    }
    Err(pyo3::exceptions::PyTypeError::new_err(format!(
        "a family must be a gpcsim.Family or a name such as \"hermite\", got {}",
        value.get_type().name()?
    )))
}

/// A list of families from a Python sequence of families or names.
pub(crate) fn extract_families(values: &Bound<'_, PyAny>) -> PyResult<Vec<Family>> {
    if values.extract::<String>().is_ok() {
        return Err(pyo3::exceptions::PyTypeError::new_err(
            "families must be a sequence of families or names, e.g. [\"hermite\", \"legendre\"]",
        ));
    }
    values.try_iter()?.map(|v| extract_family(&v?)).collect()
}

#[pymethods]
impl PyFamily {
    /// `Family(name, alpha=None, beta=None)`: `"hermite"` (N(0, 1)), `"legendre"` (U(−1, 1)),
    /// `"laguerre"` (Gamma(alpha + 1, 1)), `"jacobi"` (weight (1 − x)^alpha (1 + x)^beta).
    #[new]
    #[pyo3(signature = (name, alpha=None, beta=None))]
    fn new(name: &str, alpha: Option<f64>, beta: Option<f64>) -> PyResult<Self> {
        guarded(|| {
            Ok(Self {
                family: family_from(name, alpha, beta)?,
            })
        })
    }
    /// The family's name: `hermite`, `legendre`, `laguerre` or `jacobi`.
    #[getter]
    fn name(&self) -> &'static str {
        self.family.name()
    }
    /// The parameters: `{}` for Hermite and Legendre, `{"alpha"}` for Laguerre,
    /// `{"alpha", "beta"}` for Jacobi.
    #[getter]
    fn parameters(&self) -> Vec<(&'static str, f64)> {
        match self.family {
            Family::Laguerre { alpha } => vec![("alpha", alpha)],
            Family::Jacobi { a, b } => vec![("alpha", a), ("beta", b)],
            _ => Vec::new(),
        }
    }
    /// The support (low, high) of the measure.
    #[getter]
    fn support(&self) -> (f64, f64) {
        self.family.support()
    }
    /// The measure, e.g. `N(0, 1)`.
    #[getter]
    fn measure(&self) -> String {
        self.family.measure()
    }
    /// The orthonormal polynomials φ₀ … φ_degree at `x` (an array of degree + 1 values).
    fn orthonormal<'py>(
        &self,
        py: Python<'py>,
        x: f64,
        degree: i64,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        guarded(|| {
            let p = count("degree", degree, 0)?;
            if p > u16::MAX as usize {
                return Err(value_error(format!("degree {p} is above {}", u16::MAX)));
            }
            Ok(PyArray1::from_vec(py, self.family.orthonormal(x, p)))
        })
    }
    fn __repr__(&self) -> String {
        let params: Vec<String> = self
            .parameters()
            .iter()
            .map(|(k, v)| format!(", {k}={}", show_parameter(*v)))
            .collect();
        format!("Family({:?}{})", self.family.name(), params.concat())
    }
}

/// A one-dimensional rule as numpy arrays.
type NodesAndWeights<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

/// `gauss(family, n, *, alpha=None, beta=None) -> (nodes, weights)`: the n-point Gauss rule of
/// a family's probability measure (weights sum to 1, nodes ascending).
#[pyfunction]
#[pyo3(signature = (family, n, *, alpha=None, beta=None))]
pub(crate) fn gauss<'py>(
    py: Python<'py>,
    family: &Bound<'py, PyAny>,
    n: i64,
    alpha: Option<f64>,
    beta: Option<f64>,
) -> PyResult<NodesAndWeights<'py>> {
    guarded(|| {
        let family = match family.extract::<String>() {
            Ok(name) => family_from(&name, alpha, beta)?,
            Err(_) => {
                if alpha.is_some() || beta.is_some() {
                    return Err(value_error(
                        "alpha and beta go with a family name, not with a Family object",
                    ));
                }
                extract_family(family)?
            }
        };
        let n = count("n", n, 1)?;
        let rule = py.detach(|| GaussRule::new(family, n)).map_err(invalid)?;
        Ok((
            PyArray1::from_vec(py, rule.nodes),
            PyArray1::from_vec(py, rule.weights),
        ))
    })
}

/// A tensor (or Smolyak) quadrature rule over several families, for projecting a function
/// evaluated at its nodes with `Pce.project`.
#[pyclass(name = "TensorRule", module = "gpcsim", frozen)]
pub(crate) struct PyTensorRule {
    pub(crate) rule: TensorRule,
    pub(crate) families: Vec<Family>,
    pub(crate) description: String,
}

/// Nodes of a rule above this many are refused (memory: nodes × dims × 8 bytes).
const RULE_NODE_LIMIT: usize = 20_000_000;

#[pymethods]
impl PyTensorRule {
    /// `TensorRule(families, points)`: the tensor product of Gauss rules of `points` points per
    /// family (an int, or one int per family).
    #[new]
    fn new(
        py: Python<'_>,
        families: &Bound<'_, PyAny>,
        points: &Bound<'_, PyAny>,
    ) -> PyResult<Self> {
        guarded(|| {
            let families = extract_families(families)?;
            if families.is_empty() {
                return Err(value_error("a tensor rule needs at least one family"));
            }
            let points: Vec<i64> = match points.extract::<i64>() {
                Ok(p) => vec![p; families.len()],
                Err(_) => points.extract::<Vec<i64>>()?,
            };
            if points.len() != families.len() {
                return Err(value_error(format!(
                    "{} point counts given for {} families",
                    points.len(),
                    families.len()
                )));
            }
            let points = points
                .iter()
                .map(|&p| count("points", p, 1))
                .collect::<PyResult<Vec<_>>>()?;
            let rule = py
                .detach(|| {
                    let rules = families
                        .iter()
                        .zip(&points)
                        .map(|(&f, &p)| GaussRule::new(f, p))
                        .collect::<Result<Vec<_>, _>>()?;
                    TensorRule::with_limit(&rules, RULE_NODE_LIMIT)
                })
                .map_err(invalid)?;
            let description = format!("tensor Gauss rule of {points:?} points");
            Ok(Self {
                rule,
                families,
                description,
            })
        })
    }
    /// `TensorRule.smolyak(families, level)`: the Smolyak rule of `level` (exact for total
    /// degree 2·level + 1).
    #[staticmethod]
    fn smolyak(py: Python<'_>, families: &Bound<'_, PyAny>, level: i64) -> PyResult<Self> {
        guarded(|| {
            let families = extract_families(families)?;
            if families.is_empty() {
                return Err(value_error("a Smolyak rule needs at least one family"));
            }
            let level = count("level", level, 0)?;
            let rule = py
                .detach(|| smolyak_rule(&families, level, RULE_NODE_LIMIT))
                .map_err(invalid)?;
            Ok(Self {
                rule,
                families,
                description: format!("Smolyak rule of level {level}"),
            })
        })
    }
    /// The nodes, an (N, dims) array of standard-variable values.
    #[getter]
    fn nodes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        shaped(
            py,
            self.rule.nodes.clone(),
            (self.rule.len(), self.rule.dims),
        )
    }
    /// The weights, (N,), summing to 1.
    #[getter]
    fn weights<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.rule.weights)
    }
    /// The families, one per dimension.
    #[getter]
    fn families(&self) -> Vec<PyFamily> {
        self.families
            .iter()
            .map(|&family| PyFamily { family })
            .collect()
    }
    /// Number of dimensions.
    #[getter]
    fn dims(&self) -> usize {
        self.rule.dims
    }
    fn __len__(&self) -> usize {
        self.rule.len()
    }
    fn __repr__(&self) -> String {
        let names: Vec<&str> = self.families.iter().map(|f| f.name()).collect();
        format!(
            "TensorRule({} over {:?}: {} nodes)",
            self.description,
            names,
            self.rule.len()
        )
    }
}
