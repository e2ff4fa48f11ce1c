//! The render threads: rayon's global pool, or one of a size the user set.

use std::sync::{Arc, Mutex};

use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;

static POOL: Mutex<Option<Arc<rayon::ThreadPool>>> = Mutex::new(None);

pub fn pool() -> PyResult<Option<Arc<rayon::ThreadPool>>> {
    Ok(POOL.lock().map_err(|_| PyRuntimeError::new_err("thread pool lock poisoned"))?.clone())
}

/// Sets the number of render threads; 0 goes back to rayon's default (RAYON_NUM_THREADS or
/// one per core).
#[pyfunction]
fn set_num_threads(n: usize) -> PyResult<()> {
    let pool = if n == 0 {
        None
    } else {
        let p = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        Some(Arc::new(p))
    };
    *POOL.lock().map_err(|_| PyRuntimeError::new_err("thread pool lock poisoned"))? = pool;
    Ok(())
}

#[pyfunction]
fn get_num_threads() -> PyResult<usize> {
    Ok(pool()?.as_ref().map_or_else(rayon::current_num_threads, |p| p.current_num_threads()))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(set_num_threads, m)?)?;
    m.add_function(wrap_pyfunction!(get_num_threads, m)?)?;
    Ok(())
}
