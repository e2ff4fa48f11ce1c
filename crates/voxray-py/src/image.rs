//! `to_srgb8`: a float image to 8-bit sRGB, in the engine (see `voxray_core::srgb`).

use numpy::ndarray::Array3;
use numpy::{IntoPyArray, PyArray3, PyReadonlyArray3};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::errors::internal;

/// (h, w, 3 or 4) float32 linear RGB(A) → (h, w, 3) uint8 sRGB (a fourth channel is dropped).
#[pyfunction]
fn to_srgb8<'py>(py: Python<'py>, image: PyReadonlyArray3<'py, f32>) -> PyResult<Bound<'py, PyArray3<u8>>> {
    let a = image.as_array();
    let (h, w, c) = a.dim();
    if c != 3 && c != 4 {
        return Err(PyValueError::new_err(format!("expected 3 or 4 channels, got {c}")));
    }
    let owned;
    let px: &[f32] = match a.as_slice() {
        Some(s) => s,
        None => {
            owned = a.iter().copied().collect::<Vec<f32>>();
            &owned
        }
    };
    let mut out = vec![0u8; h * w * 3];
    py.detach(|| voxray_core::srgb::to_srgb8(px, c, w, &mut out));
    let out = Array3::from_shape_vec((h, w, 3), out).map_err(internal)?;
    Ok(out.into_pyarray(py))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(to_srgb8, m)?)
}
