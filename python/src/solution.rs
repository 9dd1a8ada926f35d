//! `Solution`: what every method returns — the statistics trajectory as (steps, states) arrays,
//! the PCE trajectory where there is one, Sobol' arrays, cost, exactness and the error
//! estimate — and `PceTrajectory`, the coefficients at every recorded step.
//!
//! Every statistic comes with how far to trust it: `error_estimate` is the spectral methods'
//! change from one degree lower (Xiu 2010 §6.4), or Monte Carlo's standard errors σ/√N and
//! σ/√(2(N − 1)); `exact` and `approximations` say what is exact about the numbers.
//!
//! ## Reference
//! D. Xiu, *Numerical Methods for Stochastic Computations*, Princeton University Press (2010).

use gpcsim::method::Solution;
use gpcsim::pce::PceTrajectory;
use numpy::{PyArray1, PyArray2, PyArray3};
use pyo3::prelude::*;
use std::sync::Arc;

use crate::arrays::shaped;
use crate::basis::PyBasis;
use crate::errors::value_error;
use crate::pce::PyPce;

/// A serde value as the Python object `json.loads` makes of it.
pub(crate) fn json_to_python<'py>(
    py: Python<'py>,
    value: &impl serde::Serialize,
) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(value)
        .map_err(|e| value_error(format!("cannot serialise the result: {e}")))?;
    py.import("json")?.call_method1("loads", (text,))
}

/// The result of a method.
#[pyclass(name = "Solution", module = "gpcsim", frozen)]
pub(crate) struct PySolution {
    pub(crate) solution: Arc<Solution>,
    pub(crate) states: Vec<String>,
    pub(crate) inputs: Vec<String>,
}

impl PySolution {
    fn stats_array<'py>(
        &self,
        py: Python<'py>,
        values: &[f64],
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let s = &self.solution.statistics;
        shaped(py, values.to_vec(), (s.len(), s.states))
    }
    fn sobol<'py>(
        &self,
        py: Python<'py>,
        total: bool,
    ) -> PyResult<Option<Bound<'py, PyArray3<f64>>>> {
        let Some(pce) = &self.solution.pce else {
            return Ok(None);
        };
        let t = py.detach(|| pce.sobol_trajectory());
        let values = if total { t.total } else { t.first };
        Ok(Some(shaped(
            py,
            values,
            (t.times.len(), t.states, t.inputs),
        )?))
    }
}

#[pymethods]
impl PySolution {
    /// The method's name: `galerkin`, `collocation` or `monte_carlo`.
    #[getter]
    fn method(&self) -> String {
        serde_json::to_value(&self.solution.method)
            .ok()
            .and_then(|v| v["name"].as_str().map(str::to_string))
            .unwrap_or_default()
    }
    /// The method and its settings, as a dict (as in `summary.json`).
    #[getter]
    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_to_python(py, &self.solution.method)
    }
    /// The state names.
    #[getter]
    fn states(&self) -> Vec<String> {
        self.states.clone()
    }
    /// The input names.
    #[getter]
    fn inputs(&self) -> Vec<String> {
        self.inputs.clone()
    }
    /// The recorded times, (steps,).
    #[getter]
    fn times<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.solution.statistics.times)
    }
    /// The mean of every state at every recorded step, (steps, states).
    #[getter]
    fn mean<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        self.stats_array(py, &self.solution.statistics.mean)
    }
    /// The standard deviation of every state at every recorded step, (steps, states).
    #[getter]
    fn std<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        self.stats_array(py, &self.solution.statistics.std)
    }
    /// The PCE trajectory (spectral methods), or None (Monte Carlo).
    #[getter]
    fn pce(&self) -> Option<PyPceTrajectory> {
        self.solution.pce.as_ref().map(|_| PyPceTrajectory {
            solution: self.solution.clone(),
        })
    }
    /// First-order Sobol' indices, (steps, states, inputs), or None without a PCE.
    #[getter]
    fn sobol_first<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray3<f64>>>> {
        self.sobol(py, false)
    }
    /// Total-effect Sobol' indices, (steps, states, inputs), or None without a PCE.
    #[getter]
    fn sobol_total<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray3<f64>>>> {
        self.sobol(py, true)
    }
    /// What the run cost, a dict: offline_seconds, online_seconds, flops_per_step,
    /// model_evaluations, estimate_seconds, ...
    #[getter]
    fn cost<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_to_python(py, &self.solution.cost)
    }
    /// Whether every step between the truncated expansion and the numbers is exact (always
    /// False for Monte Carlo, whose error is statistical).
    #[getter]
    fn exact(&self) -> bool {
        self.solution.exactness.exact
    }
    /// One line per approximation; empty when exact.
    #[getter]
    fn approximations(&self) -> Vec<String> {
        self.solution.exactness.approximations.clone()
    }
    /// The error estimate as a dict (estimator, mean_max, mean_at_end, std_max, std_at_end,
    /// scale, relative_max, tolerance, exceeds_tolerance; one entry per state), or None.
    #[getter]
    fn error_estimate<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_to_python(py, &self.solution.error_estimate)
    }
    /// The whole summary, as the CLI writes it into summary.json.
    #[getter]
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_to_python(py, &*self.solution)
    }
    /// `(mean, std)` of every state at the last recorded step, two (states,) arrays.
    fn at_end<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>) {
        let (mean, std): (Vec<f64>, Vec<f64>) = (0..self.states.len())
            .map(|s| self.solution.at_end(s))
            .unzip();
        (PyArray1::from_vec(py, mean), PyArray1::from_vec(py, std))
    }
    fn __len__(&self) -> usize {
        self.solution.statistics.len()
    }
    fn __repr__(&self) -> String {
        let error = match &self.solution.error_estimate {
            Some(e) => format!(
                ", estimated relative error <= {:.1e}{}",
                e.relative_max.iter().copied().fold(0.0, f64::max),
                if e.exceeds_tolerance {
                    " (exceeds the tolerance)"
                } else {
                    ""
                }
            ),
            None => String::new(),
        };
        format!(
            "Solution({}: {} recorded steps x {} states, {}{})",
            self.method(),
            self.solution.statistics.len(),
            self.states.len(),
            if self.solution.exactness.exact {
                "exact"
            } else {
                "approximate"
            },
            error
        )
    }
}

/// The PCE coefficients of every state at every recorded step.
#[pyclass(name = "PceTrajectory", module = "gpcsim", frozen)]
pub(crate) struct PyPceTrajectory {
    solution: Arc<Solution>,
}

impl PyPceTrajectory {
    fn trajectory(&self) -> &PceTrajectory {
        self.solution
            .pce
            .as_ref()
            .expect("built only for solutions with a PCE")
    }
}

#[pymethods]
impl PyPceTrajectory {
    /// The recorded times, (steps,).
    #[getter]
    fn times<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.trajectory().times)
    }
    /// The coefficients, (steps, states, M).
    #[getter]
    fn coefficients<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let t = self.trajectory();
        shaped(
            py,
            t.coefficients.clone(),
            (t.len(), t.states, t.basis.len()),
        )
    }
    /// The basis.
    #[getter]
    fn basis(&self) -> PyBasis {
        PyBasis {
            basis: self.trajectory().basis.clone(),
        }
    }
    /// `at(step)`: the expansion of every state (one output per state) at recorded step `step`
    /// (negative counts from the end).
    fn at(&self, step: i64) -> PyResult<PyPce> {
        let t = self.trajectory();
        let len = t.len() as i64;
        let r = if step < 0 { step + len } else { step };
        if !(0..len).contains(&r) {
            return Err(pyo3::exceptions::PyIndexError::new_err(format!(
                "step {step} is out of range ({len} recorded steps)"
            )));
        }
        Ok(PyPce::from_pce(t.at(r as usize)))
    }
    fn __len__(&self) -> usize {
        self.trajectory().len()
    }
    fn __repr__(&self) -> String {
        let t = self.trajectory();
        format!(
            "PceTrajectory({} recorded steps x {} states x {} terms)",
            t.len(),
            t.states,
            t.basis.len()
        )
    }
}
