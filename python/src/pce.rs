//! `Pce`: a polynomial chaos expansion of K outputs over one basis, its statistics and Sobol'
//! indices straight from the coefficients, and its evaluation on an (N, dims) array.
//!
//! ```text
//! y_o(ξ) = Σ_α c_{o,α} Φ_α(ξ)         E[y_o] = c_{o,0}      Var[y_o] = Σ_{α≠0} c_{o,α}²
//! S_u (partial) = Σ_{supp α = u} c_α² / Var      S_u^T (total) = Σ_{supp α ∩ u ≠ ∅} c_α² / Var
//! projection    c_{o,α} = Σ_q w_q y_o(ξ_q) Φ_α(ξ_q)   (a quadrature rule's nodes and weights)
//! ```
//!
//! ## Reference
//! B. Sudret, *Global sensitivity analysis using polynomial chaos expansions*, Reliab. Eng. Syst.
//! Saf. 93 (2008) 964–979.

use gpcsim::family::Family;
use gpcsim::pce::{BasisEvaluator, Pce};
use numpy::{PyArray1, PyArray2, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::prelude::*;

use crate::arrays::{rows_and_columns, shaped};
use crate::basis::PyBasis;
use crate::errors::{invalid, value_error};
use crate::guard::guarded;
use crate::quadrature::{PyFamily, PyTensorRule, extract_families};

/// Which Sobol' index of a set of inputs.
#[derive(Debug, Clone, Copy)]
enum SobolKind {
    Partial,
    Closed,
    Total,
}

impl SobolKind {
    fn parse(name: &str) -> PyResult<Self> {
        match name {
            "partial" => Ok(Self::Partial),
            "closed" => Ok(Self::Closed),
            "total" => Ok(Self::Total),
            _ => Err(value_error(format!(
                "unknown Sobol' index kind {name:?}: use partial, closed or total"
            ))),
        }
    }
}

/// A polynomial chaos expansion of one or more outputs.
#[pyclass(name = "Pce", module = "gpcsim", frozen)]
pub(crate) struct PyPce {
    pub(crate) pce: Pce,
}

/// A (K, M) or (M,) coefficient array as (K, output-major values).
fn coefficient_rows(
    array: &PyReadonlyArrayDyn<'_, f64>,
    terms: usize,
) -> PyResult<(usize, Vec<f64>)> {
    let shape = array.shape().to_vec();
    let outputs = match shape.as_slice() {
        [m] if *m == terms => 1,
        [k, m] if *m == terms => *k,
        _ => {
            return Err(value_error(format!(
                "coefficients must have shape (outputs, {terms}) or ({terms},) for a basis of {terms} terms, got {shape:?}"
            )));
        }
    };
    let values = array
        .as_slice()
        .map(<[f64]>::to_vec)
        .unwrap_or_else(|_| array.as_array().iter().copied().collect());
    Ok((outputs, values))
}

impl PyPce {
    fn check_input(&self, j: usize) -> PyResult<()> {
        let dims = self.pce.basis().dims();
        if j >= dims {
            return Err(value_error(format!(
                "input {j} is out of range (there are {dims} inputs)"
            )));
        }
        Ok(())
    }
    fn per_output_per_input<'py>(
        &self,
        py: Python<'py>,
        index: impl Fn(&gpcsim::pce::Sobol<'_>) -> Vec<f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let k = self.pce.outputs();
        let dims = self.pce.basis().dims();
        let values: Vec<f64> = (0..k).flat_map(|o| index(&self.pce.sobol(o))).collect();
        shaped(py, values, (k, dims))
    }
}

#[pymethods]
impl PyPce {
    /// `Pce(basis, families, coefficients)`: coefficients of shape (outputs, M) or (M,), over
    /// `basis` with one family (or family name) per input.
    #[new]
    fn new(
        basis: &PyBasis,
        families: &Bound<'_, PyAny>,
        coefficients: PyReadonlyArrayDyn<'_, f64>,
    ) -> PyResult<Self> {
        guarded(|| {
            let families = extract_families(families)?;
            let (outputs, values) = coefficient_rows(&coefficients, basis.basis.len())?;
            let pce = Pce::new(basis.basis.clone(), families, outputs, values).map_err(invalid)?;
            Ok(Self { pce })
        })
    }

    /// `Pce.project(basis, rule, values)`: pseudo-spectral projection of `values` at the nodes
    /// of `rule` (shape (N,) for one output or (N, outputs)), `c_α = Σ_q w_q y(ξ_q) Φ_α(ξ_q)`.
    #[staticmethod]
    fn project(
        py: Python<'_>,
        basis: &PyBasis,
        rule: &PyTensorRule,
        values: PyReadonlyArrayDyn<'_, f64>,
    ) -> PyResult<Self> {
        guarded(|| {
            if rule.rule.dims != basis.basis.dims() {
                return Err(value_error(format!(
                    "the rule has {} dimensions, the basis {}",
                    rule.rule.dims,
                    basis.basis.dims()
                )));
            }
            let n = rule.rule.len();
            let shape = values.shape().to_vec();
            let outputs = match shape.as_slice() {
                [r] if *r == n => 1,
                [r, k] if *r == n => *k,
                _ => {
                    return Err(value_error(format!(
                        "values must have shape ({n},) or ({n}, outputs) for a rule of {n} nodes, got {shape:?}"
                    )));
                }
            };
            let values = values.as_array();
            if let Some(bad) = values.iter().position(|v| !v.is_finite()) {
                return Err(value_error(format!(
                    "values are not finite at node {} (output {}): {}",
                    bad / outputs,
                    bad % outputs,
                    values.iter().nth(bad).copied().unwrap_or(f64::NAN)
                )));
            }
            let flat: Vec<f64> = values.iter().copied().collect();
            let families = rule.families.clone();
            let basis = basis.basis.clone();
            let pce = py
                .detach(|| Pce::project(basis, families, &rule.rule, outputs, &flat))
                .map_err(invalid)?;
            Ok(Self { pce })
        })
    }

    /// The coefficients, an (outputs, M) array.
    #[getter]
    fn coefficients<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        shaped(
            py,
            self.pce.all_coefficients().to_vec(),
            (self.pce.outputs(), self.pce.basis().len()),
        )
    }
    /// The basis.
    #[getter]
    fn basis(&self) -> PyBasis {
        PyBasis {
            basis: self.pce.basis().clone(),
        }
    }
    /// The family of each input.
    #[getter]
    fn families(&self) -> Vec<PyFamily> {
        self.pce
            .families()
            .iter()
            .map(|&family| PyFamily { family })
            .collect()
    }
    /// Number of outputs K.
    #[getter]
    fn outputs(&self) -> usize {
        self.pce.outputs()
    }
    /// The mean of each output, (K,): `c_{o,0}`, exact for the expansion.
    #[getter]
    fn mean<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let v: Vec<f64> = (0..self.pce.outputs()).map(|o| self.pce.mean(o)).collect();
        PyArray1::from_vec(py, v)
    }
    /// The variance of each output, (K,).
    #[getter]
    fn variance<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let v: Vec<f64> = (0..self.pce.outputs())
            .map(|o| self.pce.variance(o))
            .collect();
        PyArray1::from_vec(py, v)
    }
    /// The standard deviation of each output, (K,).
    #[getter]
    fn std<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let v: Vec<f64> = (0..self.pce.outputs()).map(|o| self.pce.std(o)).collect();
        PyArray1::from_vec(py, v)
    }
    /// First-order Sobol' indices, (K, dims).
    fn sobol_first<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        self.per_output_per_input(py, |s| s.first_and_total().iter().map(|p| p.0).collect())
    }
    /// Total-effect Sobol' indices, (K, dims).
    fn sobol_total<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        self.per_output_per_input(py, |s| s.first_and_total().iter().map(|p| p.1).collect())
    }
    /// `sobol(subset, kind="partial")`: the Sobol' index of a set of inputs for each output,
    /// (K,): `partial` (terms in exactly these inputs), `closed` (terms in these inputs only)
    /// or `total` (terms in any of them).
    #[pyo3(signature = (subset, kind="partial"))]
    fn sobol<'py>(
        &self,
        py: Python<'py>,
        subset: Vec<usize>,
        kind: &str,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        guarded(|| {
            let kind = SobolKind::parse(kind)?;
            if subset.is_empty() {
                return Err(value_error("the subset of inputs is empty"));
            }
            for &j in &subset {
                self.check_input(j)?;
            }
            let v: Vec<f64> = (0..self.pce.outputs())
                .map(|o| {
                    let s = self.pce.sobol(o);
                    match kind {
                        SobolKind::Partial => s.partial(&subset),
                        SobolKind::Closed => s.closed(&subset),
                        SobolKind::Total => s.total_of(&subset),
                    }
                })
                .collect();
            Ok(PyArray1::from_vec(py, v))
        })
    }
    /// `evaluate(xi)`: the expansion at standard-variable points, an (N, dims) array (or one
    /// point of shape (dims,)); returns (N, K) (or (K,)).
    fn evaluate<'py>(
        &self,
        py: Python<'py>,
        xi: PyReadonlyArrayDyn<'py, f64>,
    ) -> PyResult<Bound<'py, PyAny>> {
        guarded(|| {
            let dims = self.pce.basis().dims();
            let rows = rows_and_columns(&xi, "xi", dims)?;
            let one = xi.ndim() == 1;
            let points: Vec<f64> = xi.as_array().iter().copied().collect();
            let (k, m) = (self.pce.outputs(), self.pce.basis().len());
            let pce = &self.pce;
            let out = py.detach(|| evaluate_many(pce, &points, rows, dims, k, m));
            if one {
                Ok(PyArray1::from_vec(py, out).into_any())
            } else {
                Ok(shaped(py, out, (rows, k))?.into_any())
            }
        })
    }
    /// Same as `evaluate`.
    fn __call__<'py>(
        &self,
        py: Python<'py>,
        xi: PyReadonlyArrayDyn<'py, f64>,
    ) -> PyResult<Bound<'py, PyAny>> {
        self.evaluate(py, xi)
    }
    fn __repr__(&self) -> String {
        let names: Vec<&str> = self.pce.families().iter().map(Family::name).collect();
        let means: Vec<String> = (0..self.pce.outputs().min(4))
            .map(|o| format!("{:.6} ± {:.6}", self.pce.mean(o), self.pce.std(o)))
            .collect();
        format!(
            "Pce({} output{}, {} terms over {:?}; mean ± std: {}{})",
            self.pce.outputs(),
            if self.pce.outputs() == 1 { "" } else { "s" },
            self.pce.basis().len(),
            names,
            means.join(", "),
            if self.pce.outputs() > 4 { ", ..." } else { "" }
        )
    }
}

/// `rows` points (row-major, `dims` each) through the expansion: (rows, k) values.
fn evaluate_many(
    pce: &Pce,
    points: &[f64],
    rows: usize,
    dims: usize,
    k: usize,
    m: usize,
) -> Vec<f64> {
    let evaluator = BasisEvaluator::new(pce.basis(), pce.families());
    let mut scratch = evaluator.scratch();
    let mut phi = vec![0.0; m];
    let mut out = Vec::with_capacity(rows * k);
    for r in 0..rows {
        evaluator.eval_into(&points[r * dims..(r + 1) * dims], &mut scratch, &mut phi);
        for o in 0..k {
            let c = pce.coefficients(o);
            out.push(c.iter().zip(&phi).map(|(c, p)| c * p).sum());
        }
    }
    out
}

impl PyPce {
    /// Wraps a library expansion (one recorded step of a trajectory).
    pub(crate) fn from_pce(pce: Pce) -> Self {
        Self { pce }
    }
}
