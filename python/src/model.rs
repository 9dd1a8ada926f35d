//! Models: `load_model(path_or_text, **overrides)`, `embedded_model(name, **overrides)` and
//! the `Model` they return (a TOML model file compiled into the engine's polynomial ODE system;
//! the format is the `gpcsim-model` crate's).
//!
//! Overrides are keyword arguments, as in a `--params` file: a constant by its name
//! (`I_e=0.32`; constants derived from it are recomputed), a `[time]` value (`dt`, `t_end`,
//! `record_every`), or an input's parameters as a dict (`u1={"std": 30.0}`). A name the model
//! does not have is a `ValueError` with the library's message.

use gpcsim_model::{Model, Overrides, TIME_OVERRIDES};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};

use crate::errors::{model_error, value_error};
use crate::guard::guarded;
use crate::solution::json_to_python;

/// A compiled model: states, uncertain inputs, time grid and integrator settings.
#[pyclass(name = "Model", module = "gpcsim", frozen)]
pub(crate) struct PyModel {
    pub(crate) model: Model,
}

/// Overrides from keyword arguments (`None`: none).
pub(crate) fn overrides_from(kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<Overrides> {
    let mut overrides = Overrides::new().with_origin("keyword arguments");
    let Some(kwargs) = kwargs else {
        return Ok(overrides);
    };
    for (key, value) in kwargs.iter() {
        let name: String = key.extract()?;
        if let Ok(table) = value.cast::<PyDict>() {
            for (k, v) in table.iter() {
                let k: String = k.extract()?;
                let v: f64 = v
                    .extract()
                    .map_err(|_| value_error(format!("{name}.{k} must be a number, got {v}")))?;
                overrides = overrides.input(name.clone(), k, v);
            }
        } else {
            let v: f64 = value.extract().map_err(|_| {
                value_error(format!(
                    "{name} must be a number (a constant or a [time] value) or a dict of an input's parameters, got {value}"
                ))
            })?;
            overrides = if TIME_OVERRIDES.contains(&name.as_str()) {
                overrides.time(name, v)
            } else {
                overrides.constant(name, v)
            };
        }
    }
    Ok(overrides)
}

/// `load_model(path_or_text, **overrides)`: a model from a file path (str or os.PathLike) or
/// from the TOML text itself (a str with a newline in it).
#[pyfunction]
#[pyo3(signature = (path_or_text, **overrides))]
pub(crate) fn load_model(
    py: Python<'_>,
    path_or_text: &Bound<'_, PyAny>,
    overrides: Option<&Bound<'_, PyDict>>,
) -> PyResult<PyModel> {
    guarded(|| {
        let overrides = overrides_from(overrides)?;
        let text = path_or_text
            .cast::<PyString>()
            .ok()
            .map(|s| s.to_string())
            .filter(|s| s.contains('\n'));
        let model = match text {
            Some(text) => py.detach(|| gpcsim_model::parse_with(&text, "<text>", &overrides)),
            None => {
                let path: std::path::PathBuf = path_or_text.extract()?;
                py.detach(|| gpcsim_model::load_with(&path, &overrides))
            }
        }
        .map_err(model_error)?;
        Ok(PyModel { model })
    })
}

/// `embedded_model(name, **overrides)`: one of the models built into gpcsim (see
/// `embedded_names()`), e.g. `"truck-launch"`, `"ishigami"`.
#[pyfunction]
#[pyo3(signature = (name, **overrides))]
pub(crate) fn embedded_model(
    py: Python<'_>,
    name: &str,
    overrides: Option<&Bound<'_, PyDict>>,
) -> PyResult<PyModel> {
    guarded(|| {
        let overrides = overrides_from(overrides)?;
        let model = py
            .detach(|| gpcsim_model::embedded_with(name, &overrides))
            .map_err(model_error)?;
        Ok(PyModel { model })
    })
}

/// The names of the embedded models.
#[pyfunction]
pub(crate) fn embedded_names() -> Vec<&'static str> {
    gpcsim_model::embedded_names().to_vec()
}

#[pymethods]
impl PyModel {
    /// The model's name.
    #[getter]
    fn name(&self) -> &str {
        &self.model.name
    }
    /// The state names, in order.
    #[getter]
    fn states(&self) -> Vec<String> {
        self.model
            .system
            .states
            .iter()
            .map(|s| s.name.clone())
            .collect()
    }
    /// The uncertain inputs as (name, distribution) pairs, e.g. ("k", "uniform(low=0, high=1)").
    #[getter]
    fn inputs(&self) -> Vec<(String, String)> {
        self.model
            .system
            .inputs
            .iter()
            .map(|i| (i.name.clone(), i.distribution.describe()))
            .collect()
    }
    /// The time step.
    #[getter]
    fn dt(&self) -> f64 {
        self.model.system.grid.dt()
    }
    /// The end time.
    #[getter]
    fn t_end(&self) -> f64 {
        self.model.system.grid.t_end()
    }
    /// The number of time steps.
    #[getter]
    fn steps(&self) -> usize {
        self.model.system.grid.steps()
    }
    /// The model file's integrator: `euler`, `heun` or `rk4`.
    #[getter]
    fn integrator(&self) -> &'static str {
        self.model.settings.integrator.name()
    }
    /// The constants (after overrides), by name.
    #[getter]
    fn constants(&self) -> Vec<(String, f64)> {
        self.model.constants.clone()
    }
    /// The overrides applied, as dicts (kind, name, old, new).
    #[getter]
    fn overrides<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_to_python(py, &self.model.overrides)
    }
    fn __repr__(&self) -> String {
        let inputs: Vec<String> = self
            .inputs()
            .iter()
            .map(|(n, d)| format!("{n} ~ {d}"))
            .collect();
        format!(
            "Model({:?}: states {:?}, inputs [{}], {} steps of dt = {} ({}))",
            self.model.name,
            self.states(),
            inputs.join(", "),
            self.steps(),
            self.dt(),
            self.integrator()
        )
    }
}
