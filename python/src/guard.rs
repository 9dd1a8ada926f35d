//! Panics stop at the boundary, and Ctrl-C stops long calls.
//!
//! [`guarded`] runs an entry point under `catch_unwind`: a panic (a bug: the library refuses bad
//! input with errors) becomes a `RuntimeError` naming it, so no Rust panic reaches the
//! interpreter. [`detached`] runs engine work with the GIL released and an [`Interrupt`] whose
//! [`Interrupt::check`] the engine's progress callback calls: it takes the GIL for a moment,
//! runs Python's signal handlers, and on an exception (`KeyboardInterrupt` from Ctrl-C) unwinds
//! out of the engine with a private payload (`resume_unwind`, so no panic message is printed);
//! [`detached`] catches it and hands the exception back.

use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use std::panic::{AssertUnwindSafe, catch_unwind, resume_unwind};
use std::sync::Mutex;

/// Runs `f`, turning a panic into a `RuntimeError`.
pub(crate) fn guarded<T>(f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(result) => result,
        Err(payload) => Err(panic_error(payload)),
    }
}

fn panic_error(payload: Box<dyn std::any::Any + Send>) -> PyErr {
    let message = payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "a panic without a message".to_string());
    PyRuntimeError::new_err(format!(
        "internal error in gpcsim (please report it): {message}"
    ))
}

/// The unwind payload of an interrupted computation.
struct Interrupted;

/// The Python exception raised by a signal handler during a detached computation.
#[derive(Default)]
pub(crate) struct Interrupt {
    error: Mutex<Option<PyErr>>,
}

impl Interrupt {
    /// Runs Python's signal handlers (taking the GIL for a moment); on an exception, stops the
    /// computation by unwinding to [`detached`].
    pub(crate) fn check(&self) {
        if let Err(e) = Python::attach(|py| py.check_signals()) {
            *self.error.lock().unwrap_or_else(|p| p.into_inner()) = Some(e);
            resume_unwind(Box::new(Interrupted));
        }
    }
}

/// Runs `f` with the GIL released; `f` receives an [`Interrupt`] to check from its progress
/// reports. A panic becomes a `RuntimeError`, an interrupt the exception its handler raised.
pub(crate) fn detached<T, F>(py: Python<'_>, f: F) -> PyResult<T>
where
    F: FnOnce(&Interrupt) -> PyResult<T> + Send,
    T: Send,
{
    let interrupt = Interrupt::default();
    let outcome = py.detach(|| catch_unwind(AssertUnwindSafe(|| f(&interrupt))));
    match outcome {
        Ok(result) => result,
        Err(payload) if payload.is::<Interrupted>() => Err(interrupt
            .error
            .into_inner()
            .unwrap_or_else(|p| p.into_inner())
            .unwrap_or_else(|| PyRuntimeError::new_err("interrupted"))),
        Err(payload) => Err(panic_error(payload)),
    }
}
