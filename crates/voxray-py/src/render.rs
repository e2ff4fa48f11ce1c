//! `render_volume`: a volume, a camera, the settings mapping and the transfer functions in;
//! the image, its depth and (where counted) the samples and rays out.

use std::sync::Arc;

use numpy::ndarray::{Array2, Array3};
use numpy::{IntoPyArray, PyArray2, PyArray3, PyReadonlyArray2, PyReadonlyArray3};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use voxray_core::accel::Prepared as CorePrepared;
use voxray_core::classify::{Classifier, TransferFunction, TransferFunction2D};
use voxray_core::image::GeometryLayer;
use voxray_core::progress::Progress as CoreProgress;
use voxray_core::render::render_prepared;
use voxray_core::settings::RenderSettings;

use crate::camera::camera_of;
use crate::errors::{internal, to_py};
use crate::scene::scene_of;
use crate::value::to_value;
use crate::volume::{with_volume, Prepared, PyVolume};

/// A 1D transfer function: (colour points (N, 4), opacity points (M, 2)).
type TfArgs<'py> = (PyReadonlyArray2<'py, f64>, PyReadonlyArray2<'py, f64>);
/// A 2D transfer function: (RGBA table (n_gradient, n_value, 4), value range, gradient range).
type Tf2dArgs<'py> = (PyReadonlyArray3<'py, f64>, (f64, f64), (f64, f64));
/// Geometry drawn for the camera: ((h, w, 4) premultiplied RGBA, (h, w) depth).
type LayerArgs<'py> = (PyReadonlyArray3<'py, f32>, PyReadonlyArray2<'py, f32>);
/// The image, the depth, and where counted, the samples reconstructed and the rays cast.
type RenderResult<'py> = (Bound<'py, PyArray3<f32>>, Bound<'py, PyArray2<f32>>, Option<u64>, Option<u64>);

/// Progress of a render, polled from Python while the render runs without the GIL.
#[pyclass(frozen)]
struct Progress {
    inner: Arc<CoreProgress>,
}

#[pymethods]
impl Progress {
    #[new]
    fn new() -> Self {
        Progress { inner: Arc::new(CoreProgress::new()) }
    }
    /// `(done, total)` tiles.
    fn get(&self) -> (usize, usize) {
        self.inner.get()
    }
    fn cancel(&self) {
        self.inner.cancel()
    }
}

/// The engine's settings from a mapping of its keys (`RenderSettings::KEYS`), over the defaults.
pub fn settings_of(d: &Bound<'_, PyDict>) -> PyResult<RenderSettings> {
    let mut pairs = Vec::with_capacity(d.len());
    for (k, v) in d.iter() {
        let k: String = k.extract()?;
        let v = to_value(&v, &k)?;
        pairs.push((k, v));
    }
    RenderSettings::from_values(pairs.iter().map(|(k, v)| (k.as_str(), v))).map_err(to_py)
}

fn tf_of((color, opacity): TfArgs<'_>) -> PyResult<TransferFunction> {
    let (c, o) = (color.as_array(), opacity.as_array());
    if c.ncols() != 4 || o.ncols() != 2 {
        return Err(PyValueError::new_err(
            "transfer function arrays must be (N, 4) colour and (M, 2) opacity",
        ));
    }
    let color =
        c.rows().into_iter().map(|r| (r[0] as f32, [r[1] as f32, r[2] as f32, r[3] as f32])).collect();
    let opacity = o.rows().into_iter().map(|r| (r[0] as f32, r[1] as f32)).collect();
    TransferFunction::new(color, opacity).map_err(to_py)
}

fn tf2d_of((table, vr, gr): Tf2dArgs<'_>) -> PyResult<TransferFunction2D> {
    let t = table.as_array();
    let (ng, nv, nc) = t.dim();
    if nc != 4 {
        return Err(PyValueError::new_err(
            "a 2D transfer function table must have shape (n_gradient, n_value, 4)",
        ));
    }
    let entries = t.iter().copied().collect::<Vec<f64>>();
    let entries = entries.chunks(4).map(|e| [e[0] as f32, e[1] as f32, e[2] as f32, e[3] as f32]).collect();
    TransferFunction2D::new(entries, nv, ng, (vr.0 as f32, vr.1 as f32), (gr.0 as f32, gr.1 as f32))
        .map_err(to_py)
}

/// The transfer functions of a render: a 2D one, or 1D ones combined, or none.
fn classifier(tfs: Vec<TfArgs<'_>>, tf2d: Option<Tf2dArgs<'_>>, unit: f64) -> PyResult<Option<Classifier>> {
    if let Some(t) = tf2d {
        return Ok(Some(Classifier::new_2d(tf2d_of(t)?, unit).map_err(to_py)?));
    }
    if tfs.is_empty() {
        return Ok(None);
    }
    let tfs = tfs.into_iter().map(tf_of).collect::<PyResult<Vec<_>>>()?;
    Ok(Some(Classifier::new(tfs, unit).map_err(to_py)?))
}

fn layer_of((rgba, depth): LayerArgs<'_>, st: &RenderSettings) -> PyResult<GeometryLayer> {
    let (r, d) = (rgba.as_array(), depth.as_array());
    if r.dim() != (st.height, st.width, 4) || d.dim() != (st.height, st.width) {
        return Err(PyValueError::new_err("the geometry layer must be (h, w, 4) RGBA and (h, w) depth"));
    }
    let flat: Vec<f32> = r.iter().copied().collect();
    Ok(GeometryLayer {
        rgba: flat.chunks(4).map(|c| [c[0], c[1], c[2], c[3]]).collect(),
        depth: d.iter().copied().collect(),
    })
}

/// Renders a volume; returns float32 `(h, w, 4)` premultiplied linear RGBA and the depth.
/// `layer` is geometry drawn for the camera, `scene` the scattering models' meshes and planes.
#[pyfunction]
#[pyo3(signature = (volume, camera, settings, *, tfs, tf2d=None, opacity_unit_distance, layer=None, scene=None, progress=None, prepared=None))]
#[allow(clippy::too_many_arguments)]
fn render_volume<'py>(
    py: Python<'py>,
    volume: &Bound<'py, PyAny>,
    camera: &Bound<'py, PyAny>,
    settings: &Bound<'py, PyDict>,
    tfs: Vec<TfArgs<'py>>,
    tf2d: Option<Tf2dArgs<'py>>,
    opacity_unit_distance: f64,
    layer: Option<LayerArgs<'py>>,
    scene: Option<Bound<'py, PyAny>>,
    progress: Option<PyRef<'py, Progress>>,
    prepared: Option<PyRef<'py, Prepared>>,
) -> PyResult<RenderResult<'py>> {
    let pv = PyVolume::of(volume)?;
    let cam = camera_of(camera)?;
    let mut st = settings_of(settings)?;
    if let Some(l) = layer {
        st.geometry = Some(layer_of(l, &st)?);
    }
    if let Some(items) = scene {
        st.scene = Some(Arc::new(scene_of(&items, &pv.geometry)?));
    }
    let cls = classifier(tfs, tf2d, opacity_unit_distance)?;
    let prog = progress.as_deref().map(|p| p.inner.clone());
    let once = CorePrepared::new();
    let prep = prepared.as_deref().map_or(&once, |p| &p.inner);
    let img =
        with_volume!(py, pv, |vol| render_prepared(&vol, &cam, cls.as_ref(), &st, prog.as_deref(), prep));
    let (w, h) = (img.width, img.height);
    let rgba = Array3::from_shape_vec((h, w, 4), img.rgba).map_err(internal)?;
    let depth = Array2::from_shape_vec((h, w), img.depth).map_err(internal)?;
    Ok((rgba.into_pyarray(py), depth.into_pyarray(py), img.samples, img.rays))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Progress>()?;
    m.add_function(wrap_pyfunction!(render_volume, m)?)?;
    Ok(())
}
