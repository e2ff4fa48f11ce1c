//! Benchmark probes (the `bench` feature): what `voxray bench` compares frames with. Not part
//! of the product's interface.

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use voxray_core::sampler::{batch_kernel, core_clock_ghz, raw_trilinear_rate, Layout};

use crate::volume::{with_volume, PyVolume};

/// Raw trilinear samples per second of this volume on this machine, all threads, eight along
/// one ray at a time (`layout="ray"`) or one on each of eight neighbouring rays
/// (`layout="packet"`).
#[pyfunction]
#[pyo3(signature = (volume, min_seconds, layout = "ray"))]
fn raw_sampling_rate(
    py: Python<'_>,
    volume: &Bound<'_, PyAny>,
    min_seconds: f64,
    layout: &str,
) -> PyResult<f64> {
    let pv = PyVolume::of(volume)?;
    if !(min_seconds.is_finite() && min_seconds >= 0.0) {
        return Err(PyValueError::new_err(format!("min_seconds must be ≥ 0, got {min_seconds}")));
    }
    let layout = match layout {
        "ray" => Layout::AlongRay,
        "packet" => Layout::Packet,
        _ => return Err(PyValueError::new_err(format!("layout must be 'ray' or 'packet', got {layout:?}"))),
    };
    Ok(with_volume!(py, pv, |vol| Ok(raw_trilinear_rate(&vol, min_seconds, layout))))
}

/// This core's clock now in GHz, by a loop of dependent adds over `min_seconds`.
#[pyfunction]
fn clock_ghz(py: Python<'_>, min_seconds: f64) -> PyResult<f64> {
    if !(min_seconds.is_finite() && (0.0..=10.0).contains(&min_seconds)) {
        return Err(PyValueError::new_err(format!("min_seconds must be in [0, 10], got {min_seconds}")));
    }
    Ok(py.detach(|| core_clock_ghz(min_seconds)))
}

/// The kernel trilinear batches run on here: "avx2 loads", "avx2 gathers" or "scalar".
#[pyfunction]
fn sampling_kernel() -> &'static str {
    batch_kernel()
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let b = PyModule::new(m.py(), "bench")?;
    b.add_function(wrap_pyfunction!(raw_sampling_rate, &b)?)?;
    b.add_function(wrap_pyfunction!(clock_ghz, &b)?)?;
    b.add_function(wrap_pyfunction!(sampling_kernel, &b)?)?;
    m.add_submodule(&b)?;
    m.add("bench", b)?;
    Ok(())
}
