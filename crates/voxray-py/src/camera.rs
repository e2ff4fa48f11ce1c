//! Cameras cross as the mapping `voxray.Camera.to_dict()` writes, read by the engine's own
//! description (`FromValue for Camera`).

use numpy::ndarray::Array3;
use numpy::{IntoPyArray, PyArray3};
use pyo3::prelude::*;
use voxray_core::camera::{Camera, Projection};

use crate::errors::{internal, to_py};
use crate::value::extract;
use crate::volume::PyVolume;

/// `Camera.orbit`'s result: (position, focal point, view up, view angle or parallel scale).
type OrbitResult = ([f64; 3], [f64; 3], [f64; 3], f64);
/// `camera_rays`' result: ray origins and unit directions, (h, w, 3) each.
type RaysResult<'py> = (Bound<'py, PyArray3<f64>>, Bound<'py, PyArray3<f64>>);

pub fn camera_of(obj: &Bound<'_, PyAny>) -> PyResult<Camera> {
    extract(obj, "camera")
}

/// The camera of `Camera.orbit`: `(position, focal_point, view_up, angle_or_scale)`, about
/// the view from the side `toward` with `up` (world directions).
#[pyfunction]
#[allow(clippy::too_many_arguments)]
#[pyo3(signature = (volume, azimuth, elevation, roll, zoom, perspective, toward=[0.0, 0.0, 1.0], up=[0.0, 1.0, 0.0]))]
fn orbit_camera(
    volume: &Bound<'_, PyAny>,
    azimuth: f64,
    elevation: f64,
    roll: f64,
    zoom: f64,
    perspective: bool,
    toward: [f64; 3],
    up: [f64; 3],
) -> PyResult<OrbitResult> {
    let g = PyVolume::of(volume)?.geometry;
    let c = Camera::orbit_from(&g, toward, up, azimuth, elevation, roll, zoom, perspective).map_err(to_py)?;
    let p = match c.projection {
        Projection::Perspective { view_angle } => view_angle,
        Projection::Orthographic { parallel_scale } => parallel_scale,
    };
    Ok((c.position, c.focal_point, c.view_up, p))
}

/// Checks a camera mapping the way the renderer will, and returns its orthogonalised view up.
#[pyfunction]
fn check_camera(camera: &Bound<'_, PyAny>) -> PyResult<[f64; 3]> {
    Ok(camera_of(camera)?.view_up)
}

/// The camera's rays for an image: `(origins (h, w, 3), directions (h, w, 3))`, pixel centres.
#[pyfunction]
fn camera_rays<'py>(
    py: Python<'py>,
    camera: &Bound<'py, PyAny>,
    size: (usize, usize),
) -> PyResult<RaysResult<'py>> {
    let cam = camera_of(camera)?;
    let frame = cam.frame(size.0, size.1).map_err(to_py)?;
    let (w, h) = size;
    let mut o = Vec::with_capacity(w * h * 3);
    let mut d = Vec::with_capacity(w * h * 3);
    for y in 0..h {
        for x in 0..w {
            let r = frame.ray(x as f64 + 0.5, y as f64 + 0.5);
            o.extend(r.origin);
            d.extend(r.dir);
        }
    }
    let o = Array3::from_shape_vec((h, w, 3), o).map_err(internal)?;
    let d = Array3::from_shape_vec((h, w, 3), d).map_err(internal)?;
    Ok((o.into_pyarray(py), d.into_pyarray(py)))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(orbit_camera, m)?)?;
    m.add_function(wrap_pyfunction!(check_camera, m)?)?;
    m.add_function(wrap_pyfunction!(camera_rays, m)?)?;
    Ok(())
}
