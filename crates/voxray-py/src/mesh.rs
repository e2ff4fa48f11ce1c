//! Meshes: marching and dividing cubes of a volume, components, and the rasteriser.

use numpy::ndarray::{Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use voxray_core::mesh::{dividing_cubes, marching_cubes, Mesh};
use voxray_core::raster::{rasterize, RasterStyle};
use voxray_core::shade::Shading;

use crate::camera::camera_of;
use crate::errors::{internal, run_detached};
use crate::value::extract;
use crate::volume::{with_volume, PyVolume};

/// A mesh as numpy arrays: vertices (N, 3) float32, faces (M, 3) uint32, normals (N, 3).
type MeshArrays<'py> = (Bound<'py, PyArray2<f32>>, Bound<'py, PyArray2<u32>>, Bound<'py, PyArray2<f32>>);
/// A rasteriser's result: the (h, w, 4) RGBA image and the (h, w) depth.
type LayerResult<'py> = (Bound<'py, PyArray3<f32>>, Bound<'py, PyArray2<f32>>);

fn mesh_to_py(py: Python<'_>, m: Mesh) -> PyResult<MeshArrays<'_>> {
    let (nv, nf) = (m.vertices.len(), m.faces.len());
    let v = Array2::from_shape_vec((nv, 3), m.vertices.into_iter().flatten().collect()).map_err(internal)?;
    let f = Array2::from_shape_vec((nf, 3), m.faces.into_iter().flatten().collect()).map_err(internal)?;
    let n = Array2::from_shape_vec((nv, 3), m.normals.into_iter().flatten().collect()).map_err(internal)?;
    Ok((v.into_pyarray(py), f.into_pyarray(py), n.into_pyarray(py)))
}

fn mesh_from_py(
    vertices: PyReadonlyArray2<'_, f32>,
    faces: PyReadonlyArray2<'_, u32>,
    normals: PyReadonlyArray2<'_, f32>,
) -> PyResult<Mesh> {
    let (v, f, n) = (vertices.as_array(), faces.as_array(), normals.as_array());
    if v.ncols() != 3 || f.ncols() != 3 || n.dim() != v.dim() {
        return Err(PyValueError::new_err("a mesh is vertices (N, 3), faces (M, 3) and normals (N, 3)"));
    }
    let m = Mesh {
        vertices: v.rows().into_iter().map(|r| [r[0], r[1], r[2]]).collect(),
        faces: f.rows().into_iter().map(|r| [r[0], r[1], r[2]]).collect(),
        normals: n.rows().into_iter().map(|r| [r[0], r[1], r[2]]).collect(),
    };
    if m.faces.iter().flatten().any(|&i| i as usize >= m.vertices.len()) {
        return Err(PyValueError::new_err("a face refers to a vertex that does not exist"));
    }
    Ok(m)
}

/// Marching cubes of a volume at `iso`.
#[pyfunction]
fn marching_cubes_volume<'py>(
    py: Python<'py>,
    volume: &Bound<'py, PyAny>,
    iso: f64,
    closed: bool,
) -> PyResult<MeshArrays<'py>> {
    let pv = PyVolume::of(volume)?;
    let m: Mesh = with_volume!(py, pv, |vol| marching_cubes(&vol, iso as f32, closed));
    mesh_to_py(py, m)
}

/// Dividing cubes: surface points of `iso`, about `point_spacing` mm apart.
#[pyfunction]
fn dividing_cubes_volume<'py>(
    py: Python<'py>,
    volume: &Bound<'py, PyAny>,
    iso: f64,
    point_spacing: f64,
) -> PyResult<MeshArrays<'py>> {
    let pv = PyVolume::of(volume)?;
    let m: Mesh = with_volume!(py, pv, |vol| dividing_cubes(&vol, iso as f32, point_spacing));
    mesh_to_py(py, m)
}

/// Connected component of every face: `(labels (M,), count)`.
#[pyfunction]
fn mesh_components<'py>(
    py: Python<'py>,
    vertices: PyReadonlyArray2<'py, f32>,
    faces: PyReadonlyArray2<'py, u32>,
    normals: PyReadonlyArray2<'py, f32>,
) -> PyResult<(Bound<'py, PyArray1<u32>>, usize)> {
    let m = mesh_from_py(vertices, faces, normals)?;
    let (labels, n) = py.detach(|| m.components());
    Ok((PyArray1::from_vec(py, labels), n))
}

/// Rasterises a mesh (or its vertices as splats): `(rgba (h, w, 4), depth (h, w))`. `shading`
/// is the engine's shading mapping (model, material, light).
#[pyfunction]
#[allow(clippy::too_many_arguments)]
fn rasterize_mesh<'py>(
    py: Python<'py>,
    vertices: PyReadonlyArray2<'py, f32>,
    faces: PyReadonlyArray2<'py, u32>,
    normals: PyReadonlyArray2<'py, f32>,
    points: bool,
    camera: &Bound<'py, PyAny>,
    size: (usize, usize),
    color: [f64; 3],
    shading: &Bound<'py, PyAny>,
    point_size: f64,
) -> PyResult<LayerResult<'py>> {
    let m = mesh_from_py(vertices, faces, normals)?;
    let cam = camera_of(camera)?;
    let shading: Shading = extract(shading, "shading")?;
    let style = RasterStyle { color: color.map(|c| c as f32), shading, point_size: point_size as f32 };
    let layer = run_detached(py, || rasterize(&m, points, &cam, size.0, size.1, &style))?;
    let (w, h) = size;
    let rgba =
        Array3::from_shape_vec((h, w, 4), layer.rgba.into_iter().flatten().collect()).map_err(internal)?;
    let depth = Array2::from_shape_vec((h, w), layer.depth).map_err(internal)?;
    Ok((rgba.into_pyarray(py), depth.into_pyarray(py)))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(marching_cubes_volume, m)?)?;
    m.add_function(wrap_pyfunction!(dividing_cubes_volume, m)?)?;
    m.add_function(wrap_pyfunction!(mesh_components, m)?)?;
    m.add_function(wrap_pyfunction!(rasterize_mesh, m)?)?;
    Ok(())
}
