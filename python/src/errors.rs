//! The library's errors as Python exceptions, with the library's one-line messages (the same
//! text the CLI prints after `error:`).
//!
//! | library error | Python exception |
//! |---|---|
//! | a model file that cannot be read (`ModelErrorKind::Io`) | `OSError` |
//! | any other model error, a refused setting, size or parameter | `ValueError` |
//! | a simulation that diverged, a domain error, a statistic that overflowed | `RuntimeError` |

use gpcsim::method::MethodError;
use gpcsim_model::{ModelError, ModelErrorKind};
use pyo3::PyErr;
use pyo3::exceptions::{PyOSError, PyRuntimeError, PyValueError};

/// A `ValueError` with `message`.
pub(crate) fn value_error(message: impl Into<String>) -> PyErr {
    PyValueError::new_err(message.into())
}

/// Any library error that is a refusal of its input.
pub(crate) fn invalid(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// A model error: `OSError` for a file that cannot be read, `ValueError` otherwise.
pub(crate) fn model_error(e: ModelError) -> PyErr {
    match e.kind {
        ModelErrorKind::Io { .. } => PyOSError::new_err(e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

/// A method error: `RuntimeError` when the computation itself failed (divergence, a domain
/// error, an overflowing statistic), `ValueError` when its settings were refused.
pub(crate) fn method_error(e: MethodError) -> PyErr {
    let failed = e.diverged().is_some()
        || matches!(
            e,
            MethodError::Domain(_) | MethodError::NonFiniteStatistic { .. }
        );
    if failed {
        PyRuntimeError::new_err(e.to_string())
    } else {
        PyValueError::new_err(e.to_string())
    }
}

/// A non-negative integer argument as `usize`, or a `ValueError` naming it.
pub(crate) fn count(name: &str, value: i64, at_least: i64) -> Result<usize, PyErr> {
    if value < at_least {
        return Err(value_error(format!(
            "{name} must be at least {at_least}, got {value}"
        )));
    }
    usize::try_from(value).map_err(|_| value_error(format!("{name} is too large: {value}")))
}
