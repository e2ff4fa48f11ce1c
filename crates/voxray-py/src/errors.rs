//! The one mapping of engine errors and panics to Python exceptions.

use std::panic::{catch_unwind, AssertUnwindSafe};

use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use voxray_core::Error;

/// An engine error as Python sees it: a bad argument is a `ValueError`, a cancelled render a
/// `RuntimeError`.
pub fn to_py(e: Error) -> PyErr {
    match e {
        Error::InvalidArgument(m) => PyValueError::new_err(m),
        Error::Cancelled => PyRuntimeError::new_err("render cancelled"),
    }
}

/// A result the bindings built (an array of the wrong shape would be a bug of theirs).
pub fn internal(e: impl std::fmt::Display) -> PyErr {
    PyRuntimeError::new_err(format!("internal error in voxray's bindings: {e}"))
}

/// Runs `f` without the GIL, on voxray's thread pool when one was set, turning a panic into
/// a `RuntimeError`.
pub fn run_detached<R: Send>(py: Python<'_>, f: impl FnOnce() -> Result<R, Error> + Send) -> PyResult<R> {
    let pool = crate::threads::pool()?;
    let out = py.detach(move || {
        catch_unwind(AssertUnwindSafe(|| match pool {
            Some(p) => p.install(f),
            None => f(),
        }))
    });
    match out {
        Ok(r) => r.map_err(to_py),
        Err(panic) => {
            let msg = panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "unknown panic".into());
            Err(PyRuntimeError::new_err(format!("internal error in voxray-core: {msg}")))
        }
    }
}
