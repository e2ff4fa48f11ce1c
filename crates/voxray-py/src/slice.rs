//! Planar resampling: slices and slabs on a plane, and samples at world points.

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use voxray_core::integrate::ProjectionKind;
use voxray_core::sampler::Filter;
use voxray_core::slice::{sample_points, slice, SliceGrid};

use crate::errors::{internal, to_py};
use crate::volume::{with_volume, PyVolume};

/// Resamples a volume on a plane: `(height, width)` float32, NaN outside.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
fn slice_volume<'py>(
    py: Python<'py>,
    volume: &Bound<'py, PyAny>,
    centre: [f64; 3],
    u: [f64; 3],
    v: [f64; 3],
    size: (usize, usize),
    pixel: (f64, f64),
    interpolation: &str,
    thickness: f64,
    mode: &str,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let pv = PyVolume::of(volume)?;
    let filter: Filter = interpolation.parse().map_err(to_py)?;
    let kind: ProjectionKind = mode.parse().map_err(to_py)?;
    let grid = SliceGrid { centre, u, v, width: size.0, height: size.1, du: pixel.0, dv: pixel.1 };
    let vals: Vec<f32> = with_volume!(py, pv, |vol| slice(&vol, &grid, filter, thickness, kind));
    Ok(Array2::from_shape_vec((size.1, size.0), vals).map_err(internal)?.into_pyarray(py))
}

/// Samples a volume at world points `(N, 3)`: `(N,)` float32, NaN outside the box.
#[pyfunction]
fn sample<'py>(
    py: Python<'py>,
    volume: &Bound<'py, PyAny>,
    points: PyReadonlyArray2<'py, f64>,
    interpolation: &str,
) -> PyResult<Bound<'py, PyArray1<f32>>> {
    let pv = PyVolume::of(volume)?;
    let filter: Filter = interpolation.parse().map_err(to_py)?;
    let p = points.as_array();
    if p.ncols() != 3 {
        return Err(PyValueError::new_err("points must be an (N, 3) array of world coordinates"));
    }
    let pts: Vec<[f64; 3]> = p.rows().into_iter().map(|r| [r[0], r[1], r[2]]).collect();
    let vals: Vec<f32> = with_volume!(py, pv, |vol| Ok(sample_points(&vol, &pts, filter)));
    Ok(PyArray1::from_vec(py, vals))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(slice_volume, m)?)?;
    m.add_function(wrap_pyfunction!(sample, m)?)?;
    Ok(())
}
