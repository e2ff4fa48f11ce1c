//! The scattering models' scene: meshes and textured planes from Python mappings, placed in
//! the rendered volume's index space once per render.
//!
//! `{"kind": "mesh", "vertices": (N, 3) float32, "faces": (M, 3) uint32, "normals": (N, 3)
//! float32 or None, "albedo": (r, g, b)}` and `{"kind": "plane", "origin", "u", "v": world
//! mm, "texture": (nv, nu) float32 albedo, NaN where the plane is not}`.

use numpy::{PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use voxray_core::math::V3;
use voxray_core::scene::Scene;
use voxray_core::volume::Geometry;

use crate::errors::to_py;

fn item<'py>(d: &Bound<'py, PyDict>, key: &str, what: &str) -> PyResult<Bound<'py, PyAny>> {
    d.get_item(key)?.ok_or_else(|| PyValueError::new_err(format!("a scene {what} needs {key:?}")))
}

fn rows(a: &PyReadonlyArray2<'_, f32>, what: &str) -> PyResult<Vec<V3>> {
    let a = a.as_array();
    if a.ncols() != 3 {
        return Err(PyValueError::new_err(format!("a scene mesh's {what} must be (N, 3)")));
    }
    Ok(a.rows().into_iter().map(|r| [r[0] as f64, r[1] as f64, r[2] as f64]).collect())
}

fn add_mesh(s: &mut Scene, geom: &Geometry, d: &Bound<'_, PyDict>) -> PyResult<()> {
    let v: PyReadonlyArray2<'_, f32> = item(d, "vertices", "mesh")?.extract()?;
    let f: PyReadonlyArray2<'_, u32> = item(d, "faces", "mesh")?.extract()?;
    let n: Option<PyReadonlyArray2<'_, f32>> = d.get_item("normals")?.map(|x| x.extract()).transpose()?;
    let albedo: [f32; 3] = item(d, "albedo", "mesh")?.extract()?;
    if f.shape()[1] != 3 {
        return Err(PyValueError::new_err("a scene mesh's faces must be (M, 3)"));
    }
    let faces: Vec<[u32; 3]> = f.as_array().rows().into_iter().map(|r| [r[0], r[1], r[2]]).collect();
    let normals = n.as_ref().map(|n| rows(n, "normals")).transpose()?;
    s.add_mesh(geom, &rows(&v, "vertices")?, &faces, normals.as_deref(), albedo).map_err(to_py)
}

fn add_plane(s: &mut Scene, geom: &Geometry, d: &Bound<'_, PyDict>) -> PyResult<()> {
    let axis = |k: &str| -> PyResult<V3> { item(d, k, "plane")?.extract() };
    let tex: PyReadonlyArray2<'_, f32> = item(d, "texture", "plane")?.extract()?;
    let t = tex.as_array();
    let (nv, nu) = t.dim();
    s.add_plane(geom, axis("origin")?, axis("u")?, axis("v")?, [nu, nv], t.iter().copied().collect())
        .map_err(to_py)
}

/// The scene of `items` in `geom`'s volume.
pub fn scene_of(items: &Bound<'_, PyAny>, geom: &Geometry) -> PyResult<Scene> {
    let mut s = Scene::new();
    for it in items.try_iter()? {
        let it = it?;
        let d = it.cast::<PyDict>().map_err(|_| PyTypeError::new_err("scene items must be mappings"))?;
        let kind: String = item(d, "kind", "item")?.extract()?;
        match kind.as_str() {
            "mesh" => add_mesh(&mut s, geom, d)?,
            "plane" => add_plane(&mut s, geom, d)?,
            k => return Err(PyValueError::new_err(format!("a scene item is a mesh or a plane, not {k:?}"))),
        }
    }
    Ok(s)
}
