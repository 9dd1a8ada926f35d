//! The on-board API: `Galerkin(model, degree)` prepares once (bases, tensors, compiled terms:
//! the offline phase), then `predict(start_step, steps, x)` advances a numpy coefficient array
//! `x` (states × M, C-contiguous float64) in place from any step over any horizon, with the GIL
//! released and nothing allocated per step (the online phase). Coefficient 0 of each state is
//! its mean; the standard deviation is the root sum of squares of the others.
//!
//! `x` is written through its own buffer: an array of another dtype, or not C-contiguous, is
//! refused (`TypeError`, `ValueError`) rather than copied, so the caller's array is always the
//! one that moves. Ctrl-C is checked every [`STEPS_PER_CHECK`] steps.

use gpcsim::galerkin::{Galerkin, Workspace};
use numpy::{PyArray2, PyReadwriteArrayDyn, PyUntypedArrayMethods};
use pyo3::prelude::*;

use crate::arrays::shaped;
use crate::basis::PyBasis;
use crate::errors::{count, invalid, value_error};
use crate::guard::{detached, guarded};
use crate::model::PyModel;

/// Steps between two checks for Ctrl-C in `predict` (the truck's step is ~4 µs at degree 4:
/// a check every few ms costs nothing measurable).
const STEPS_PER_CHECK: usize = 512;

/// The offline/online stochastic Galerkin object.
#[pyclass(name = "Galerkin", module = "gpcsim")]
pub(crate) struct PyGalerkin {
    gpc: Galerkin,
    workspace: Workspace,
}

/// A writable, C-contiguous float64 array of exactly `len` values, as a slice of its buffer.
fn buffer<'a>(
    array: &'a mut PyReadwriteArrayDyn<'_, f64>,
    what: &str,
    len: usize,
) -> PyResult<&'a mut [f64]> {
    let shape = array.shape().to_vec();
    let not_contiguous = || {
        value_error(format!(
            "{what} must be C-contiguous (it is written in place; use numpy.ascontiguousarray once and keep that array)"
        ))
    };
    // A Fortran-ordered array is contiguous too, but in the wrong order.
    if !array.is_c_contiguous() {
        return Err(not_contiguous());
    }
    let slice = array.as_slice_mut().map_err(|_| not_contiguous())?;
    if slice.len() != len {
        return Err(value_error(format!(
            "{what} has {} values (shape {shape:?}), expected {len}",
            slice.len()
        )));
    }
    Ok(slice)
}

#[pymethods]
impl PyGalerkin {
    /// `Galerkin(model, degree, *, integrator=None)`: the offline phase.
    #[new]
    #[pyo3(signature = (model, degree, *, integrator=None))]
    fn new(
        py: Python<'_>,
        model: &PyModel,
        degree: i64,
        integrator: Option<&str>,
    ) -> PyResult<Self> {
        guarded(|| {
            let degree = count("degree", degree, 0)?;
            let mut settings = model.model.settings;
            if let Some(name) = integrator {
                settings.integrator =
                    gpcsim::integrate::Integrator::from_name(name).ok_or_else(|| {
                        value_error(format!(
                            "unknown integrator {name:?}: use euler, heun or rk4"
                        ))
                    })?;
            }
            let problem = model.model.problem();
            let gpc = detached(py, |_| {
                Galerkin::new(&problem, degree, settings).map_err(invalid)
            })?;
            let workspace = gpc.workspace();
            Ok(Self { gpc, workspace })
        })
    }
    /// The initial coefficients, a new (states, M) array to advance with `predict`.
    fn initial<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        shaped(
            py,
            self.gpc.initial().to_vec(),
            (self.states(), self.gpc.terms()),
        )
    }
    /// `predict(start_step, steps, x, trajectory=None)`: advance `x` (states × M values) in
    /// place from step `start_step` by `steps` steps; when given, `trajectory` (steps × states
    /// × M values) receives the coefficients after each step. Returns None.
    #[pyo3(signature = (start_step, steps, x, trajectory=None))]
    fn predict(
        &mut self,
        py: Python<'_>,
        start_step: i64,
        steps: i64,
        mut x: PyReadwriteArrayDyn<'_, f64>,
        mut trajectory: Option<PyReadwriteArrayDyn<'_, f64>>,
    ) -> PyResult<()> {
        guarded(|| {
            let start = count("start_step", start_step, 0)?;
            let horizon = count("steps", steps, 0)?;
            let len = self.gpc.state_len();
            let last = self.gpc.system().grid.steps();
            if start.saturating_add(horizon) > last {
                return Err(value_error(format!(
                    "start_step {start} + steps {horizon} is past the last step {last}"
                )));
            }
            let x = buffer(&mut x, "x", len)?;
            let mut trajectory = match trajectory.as_mut() {
                Some(t) => Some(buffer(t, "trajectory", horizon * len)?),
                None => None,
            };
            let (gpc, ws) = (&self.gpc, &mut self.workspace);
            detached(py, |interrupt| {
                let mut done = 0;
                while done < horizon {
                    let n = STEPS_PER_CHECK.min(horizon - done);
                    let out = trajectory
                        .as_deref_mut()
                        .map(|t| &mut t[done * len..(done + n) * len]);
                    gpc.predict(start + done, n, x, ws, out).map_err(invalid)?;
                    done += n;
                    if done < horizon {
                        interrupt.check();
                    }
                }
                Ok(())
            })
        })
    }
    /// `set_deterministic(values, x)`: sets `x` to a state without uncertainty (coefficient 0
    /// of each state its value, every other coefficient 0), in place.
    fn set_deterministic(
        &self,
        values: Vec<f64>,
        mut x: PyReadwriteArrayDyn<'_, f64>,
    ) -> PyResult<()> {
        guarded(|| {
            if values.len() != self.states() {
                return Err(value_error(format!(
                    "{} values given for {} states",
                    values.len(),
                    self.states()
                )));
            }
            let x = buffer(&mut x, "x", self.gpc.state_len())?;
            self.gpc.set_deterministic(&values, x);
            Ok(())
        })
    }
    /// Number of basis terms M.
    #[getter]
    fn terms(&self) -> usize {
        self.gpc.terms()
    }
    /// Number of states.
    #[getter]
    fn states(&self) -> usize {
        self.gpc.state_len() / self.gpc.terms()
    }
    /// The state names.
    #[getter]
    fn state_names(&self) -> Vec<String> {
        self.gpc
            .system()
            .states
            .iter()
            .map(|s| s.name.clone())
            .collect()
    }
    /// Total degree.
    #[getter]
    fn degree(&self) -> usize {
        self.gpc.degree()
    }
    /// The basis.
    #[getter]
    fn basis(&self) -> PyBasis {
        PyBasis {
            basis: self.gpc.basis().clone(),
        }
    }
    /// Steps of the model's grid (the last step `predict` can reach).
    #[getter]
    fn steps(&self) -> usize {
        self.gpc.system().grid.steps()
    }
    /// The time step.
    #[getter]
    fn dt(&self) -> f64 {
        self.gpc.system().grid.dt()
    }
    /// Whether every term is projected exactly (only polynomial terms).
    #[getter]
    fn exact(&self) -> bool {
        self.gpc.is_exact()
    }
    /// Seconds the offline phase took.
    #[getter]
    fn offline_seconds(&self) -> f64 {
        self.gpc.offline_seconds()
    }
    /// Floating-point operations of one step.
    #[getter]
    fn flops_per_step(&self) -> u64 {
        self.gpc.flops_per_step()
    }
    fn __repr__(&self) -> String {
        format!(
            "Galerkin({:?}, degree {}: {} states x {} terms, {} steps of dt = {}, offline {:.2} ms)",
            self.gpc.system().name,
            self.gpc.degree(),
            self.states(),
            self.gpc.terms(),
            self.steps(),
            self.dt(),
            self.gpc.offline_seconds() * 1e3
        )
    }
}
