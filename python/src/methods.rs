//! The methods: `galerkin(model, degree)`, `collocation(model, degree, points=… | smolyak=…)`,
//! `monte_carlo(model, samples, seed=…, qmc=False)`, each a `Solution`; and `launch(...)`, the
//! truck launch study of `gpcsim launch` in-process.
//!
//! Each runs the library's `Method` on the model's validated problem with the GIL released;
//! Monte Carlo reports progress after every wave of samples, where Ctrl-C stops it
//! (`KeyboardInterrupt`). The keyword arguments common to all: `integrator` (`"euler"`,
//! `"heun"`, `"rk4"`; default the model file's), `record_every` (keep every n-th step),
//! `tolerance` (of the error estimate, relative to each state's scale), `estimate` (compute the
//! spectral methods' estimate), `stability` (check the integrator's stability first).

use gpcsim::collocation::Collocation;
use gpcsim::integrate::{Integrator, SolverSettings};
use gpcsim::method::{Checks, Method, Solution, StochasticGalerkin};
use gpcsim::montecarlo::{MonteCarlo, Sampling};
use gpcsim::system::Problem;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::sync::Arc;

use crate::errors::{count, invalid, method_error, model_error, value_error};
use crate::guard::{Interrupt, detached, guarded};
use crate::model::{PyModel, overrides_from};
use crate::solution::PySolution;

/// The solver settings: the model's, with the integrator and recording interval given.
fn settings(
    model: &gpcsim_model::Model,
    integrator: Option<&str>,
    record_every: Option<i64>,
) -> PyResult<SolverSettings> {
    let mut settings = model.settings;
    if let Some(name) = integrator {
        settings.integrator = Integrator::from_name(name).ok_or_else(|| {
            value_error(format!(
                "unknown integrator {name:?}: use euler, heun or rk4"
            ))
        })?;
    }
    if let Some(n) = record_every {
        settings = settings
            .with_record_every(count("record_every", n, 1)?)
            .map_err(invalid)?;
    }
    Ok(settings)
}

fn checks(tolerance: f64, estimate: bool, stability: bool, force: bool) -> PyResult<Checks> {
    if !(tolerance.is_finite() && tolerance > 0.0) {
        return Err(value_error(format!(
            "tolerance must be a positive number, got {tolerance}"
        )));
    }
    Ok(Checks {
        tolerance,
        estimate,
        force,
        stability,
    })
}

/// Solves `problem` by `method` with the GIL released, checking for Ctrl-C at each progress
/// report.
fn solve(py: Python<'_>, method: &(dyn Method + Sync), problem: &Problem) -> PyResult<Solution> {
    detached(py, |interrupt: &Interrupt| {
        method
            .solve(problem, &mut |_| interrupt.check())
            .map_err(method_error)
    })
}

fn wrap(model: &gpcsim_model::Model, solution: Solution) -> PySolution {
    let system = &model.system;
    PySolution {
        solution: Arc::new(solution),
        states: system.states.iter().map(|s| s.name.clone()).collect(),
        inputs: system.inputs.iter().map(|i| i.name.clone()).collect(),
    }
}

/// `galerkin(model, degree, *, integrator=None, record_every=None, tolerance=1e-3,
/// estimate=True, stability=True)`: intrusive stochastic Galerkin of total degree `degree`.
#[pyfunction]
#[pyo3(signature = (model, degree, *, integrator=None, record_every=None, tolerance=gpcsim::estimate::DEFAULT_TOLERANCE, estimate=true, stability=true))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn galerkin(
    py: Python<'_>,
    model: &PyModel,
    degree: i64,
    integrator: Option<&str>,
    record_every: Option<i64>,
    tolerance: f64,
    estimate: bool,
    stability: bool,
) -> PyResult<PySolution> {
    guarded(|| {
        let model = &model.model;
        let method = StochasticGalerkin::new(count("degree", degree, 0)?)
            .with_settings(settings(model, integrator, record_every)?)
            .with_checks(checks(tolerance, estimate, stability, false)?);
        let solution = solve(py, &method, &model.problem())?;
        Ok(wrap(model, solution))
    })
}

/// `collocation(model, degree, *, points=None, smolyak=None, force=False, ...)`:
/// pseudo-spectral projection on a tensor Gauss grid of `points` per input (default
/// degree + 1) or a Smolyak grid of level `smolyak`.
#[pyfunction]
#[pyo3(signature = (model, degree, *, points=None, smolyak=None, force=false, integrator=None, record_every=None, tolerance=gpcsim::estimate::DEFAULT_TOLERANCE, estimate=true, stability=true))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn collocation(
    py: Python<'_>,
    model: &PyModel,
    degree: i64,
    points: Option<i64>,
    smolyak: Option<i64>,
    force: bool,
    integrator: Option<&str>,
    record_every: Option<i64>,
    tolerance: f64,
    estimate: bool,
    stability: bool,
) -> PyResult<PySolution> {
    guarded(|| {
        let model = &model.model;
        let degree = count("degree", degree, 0)?;
        let method = match (points, smolyak) {
            (Some(_), Some(_)) => {
                return Err(value_error(
                    "give points (a tensor grid) or smolyak (a Smolyak level), not both",
                ));
            }
            (Some(p), None) => Collocation::tensor(degree, count("points", p, 1)?),
            (None, Some(l)) => Collocation::smolyak(degree, count("smolyak", l, 0)?),
            (None, None) => Collocation::new(degree),
        };
        let method = method
            .with_settings(settings(model, integrator, record_every)?)
            .with_checks(checks(tolerance, estimate, stability, force)?);
        let solution = solve(py, &method, &model.problem())?;
        Ok(wrap(model, solution))
    })
}

/// `monte_carlo(model, samples, *, seed=1, qmc=False, chunk=None, ...)`: seeded Monte Carlo
/// (the same seed gives the same numbers on any thread count), or scrambled Sobol' points.
#[pyfunction]
#[pyo3(signature = (model, samples, *, seed=1, qmc=false, chunk=None, integrator=None, record_every=None, tolerance=gpcsim::estimate::DEFAULT_TOLERANCE, stability=true))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn monte_carlo(
    py: Python<'_>,
    model: &PyModel,
    samples: i64,
    seed: i64,
    qmc: bool,
    chunk: Option<i64>,
    integrator: Option<&str>,
    record_every: Option<i64>,
    tolerance: f64,
    stability: bool,
) -> PyResult<PySolution> {
    guarded(|| {
        let model = &model.model;
        let samples = count("samples", samples, 2)? as u64;
        let seed = count("seed", seed, 0)? as u64;
        let mut method = MonteCarlo::new(samples, seed)
            .map_err(invalid)?
            .with_settings(settings(model, integrator, record_every)?)
            .with_checks(checks(tolerance, true, stability, false)?);
        if qmc {
            method = method.with_sampling(Sampling::Qmc);
        }
        if let Some(c) = chunk {
            method = method.with_chunk(count("chunk", c, 1)?).map_err(invalid)?;
        }
        let solution = solve(py, &method, &model.problem())?;
        Ok(wrap(model, solution))
    })
}

/// The truck launch study: the gPC solution, the Monte Carlo baseline where one was run, and
/// the model with its overrides.
#[pyclass(name = "Launch", module = "gpcsim", frozen)]
pub(crate) struct PyLaunch {
    #[pyo3(get)]
    gpc: Py<PySolution>,
    #[pyo3(get)]
    mc: Option<Py<PySolution>>,
    #[pyo3(get)]
    model: Py<PyModel>,
}

#[pymethods]
impl PyLaunch {
    /// The moments at t_end as in the CLI's summary.json: `{state: {"gpc": {"mean", "std"},
    /// "mc": {"mean", "std", "standard_error_of_mean"}}}`.
    #[getter]
    fn at_t_end<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let out = PyDict::new(py);
        let gpc = self.gpc.get();
        let mc = self.mc.as_ref().map(|m| m.get());
        for (s, name) in gpc.states.iter().enumerate() {
            let entry = PyDict::new(py);
            let (mean, std) = gpc.solution.at_end(s);
            let g = PyDict::new(py);
            g.set_item("mean", mean)?;
            g.set_item("std", std)?;
            entry.set_item("gpc", g)?;
            if let Some(mc) = mc {
                let (mean, std) = mc.solution.at_end(s);
                let m = PyDict::new(py);
                m.set_item("mean", mean)?;
                m.set_item("std", std)?;
                m.set_item(
                    "standard_error_of_mean",
                    mc.solution
                        .error_estimate
                        .as_ref()
                        .map(|e| e.mean_at_end[s]),
                )?;
                entry.set_item("mc", m)?;
            }
            out.set_item(name, entry)?;
        }
        Ok(out)
    }
    fn __repr__(&self) -> String {
        let gpc = self.gpc.get();
        let cost = gpc.solution.cost;
        format!(
            "Launch(gPC: offline {:.2} ms + online {:.2} ms{})",
            cost.offline_seconds * 1e3,
            cost.online_seconds * 1e3,
            self.mc.as_ref().map_or(String::new(), |m| format!(
                "; Monte Carlo: {} samples in {:.2} s",
                m.get().solution.cost.model_evaluations,
                m.get().solution.cost.online_seconds
            ))
        )
    }
}

/// `launch(degree=4, mc=0, *, seed=1, integrator="euler", tolerance=1e-3, estimate=True,
/// stability=True, **overrides)`: the truck launch study of `gpcsim launch`, in-process:
/// stochastic Galerkin of `degree` on the embedded truck with the overrides applied (as a
/// `--params` file would), and a Monte Carlo baseline of `mc` samples (0: none).
#[pyfunction]
#[pyo3(signature = (degree=4, mc=0, *, seed=1, integrator="euler", tolerance=gpcsim::estimate::DEFAULT_TOLERANCE, estimate=true, stability=true, **overrides))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn launch(
    py: Python<'_>,
    degree: i64,
    mc: i64,
    seed: i64,
    integrator: &str,
    tolerance: f64,
    estimate: bool,
    stability: bool,
    overrides: Option<&Bound<'_, PyDict>>,
) -> PyResult<PyLaunch> {
    guarded(|| {
        let degree = count("degree", degree, 1)?;
        let samples = if mc == 0 {
            0
        } else {
            count("mc", mc, 2)? as u64
        };
        let seed = count("seed", seed, 0)? as u64;
        let overrides = overrides_from(overrides)?;
        let model = py
            .detach(|| gpcsim_model::embedded_with("truck-launch", &overrides))
            .map_err(model_error)?;
        let settings = settings(&model, Some(integrator), None)?;
        let problem = model.problem();
        let gpc = StochasticGalerkin::new(degree)
            .with_settings(settings)
            .with_checks(checks(tolerance, estimate, stability, false)?);
        let gpc = solve(py, &gpc, &problem)?;
        let mc = if samples == 0 {
            None
        } else {
            // Same problem and settings as the gPC run, whose solve checked stability already.
            let method = MonteCarlo::new(samples, seed)
                .map_err(invalid)?
                .with_settings(settings)
                .with_checks(Checks {
                    stability: false,
                    ..checks(tolerance, true, false, false)?
                });
            Some(solve(py, &method, &problem)?)
        };
        let gpc = Py::new(py, wrap(&model, gpc))?;
        let mc = mc.map(|m| Py::new(py, wrap(&model, m))).transpose()?;
        Ok(PyLaunch {
            gpc,
            mc,
            model: Py::new(py, PyModel { model })?,
        })
    })
}
