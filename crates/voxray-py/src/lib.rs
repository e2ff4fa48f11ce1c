//! `voxray._core`: thin PyO3 bindings of voxray-core.
//!
//! Numpy in, numpy out. Volumes arrive as C-contiguous `[z, y, x]` arrays of their native type
//! and are borrowed, never copied. The GIL is released while rendering; engine errors become
//! `ValueError`, and a panic is caught here and raised as `RuntimeError`, so none crosses into
//! Python. Everything a user touches (defaults, presets, validation messages about files) lives
//! in the Python package; this layer only converts.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::{Arc, Mutex};

use numpy::ndarray::{Array2, Array3, Array4};
use numpy::{IntoPyArray, PyArray2, PyArray3, PyArray4, PyArrayMethods, PyReadonlyArray2, PyReadonlyArray3};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;

use voxray_core::accel::Prepared as CorePrepared;
use voxray_core::camera::{Camera, Projection};
use voxray_core::classify::{Classification, Classifier, TransferFunction, TransferFunction2D};
use voxray_core::gradient::{grid_gradient, GradientScheme};
use voxray_core::integrate::{Compositing, IsoSurface, OpticalModel, ProjectionKind};
use voxray_core::math::M3;
use voxray_core::mesh::{dividing_cubes, marching_cubes, Mesh};
use voxray_core::progress::Progress as CoreProgress;
use voxray_core::raster::{rasterize, RasterStyle};
use voxray_core::render::{render_prepared, GeometryLayer, Mode, RenderSettings};
use voxray_core::sampler::{batch_kernel, core_clock_ghz, raw_trilinear_rate, Filter};
use voxray_core::shade::{Light, Shading, ShadingModel};
use voxray_core::slice::{sample_points, slice, SliceGrid};
use voxray_core::volume::{Geometry, Volume};
use voxray_core::Error;

/// A camera as Python passes it: ((position, focal point, up), perspective?, angle or scale).
type CameraArgs = (([f64; 3], [f64; 3], [f64; 3]), bool, f64);
/// A 2D transfer function: (RGBA table (n_gradient, n_value, 4), value range, gradient range).
type Tf2dArgs<'py> = (PyReadonlyArray3<'py, f64>, (f64, f64), (f64, f64));
/// `Camera.orbit`'s result: (position, focal point, view up, view angle or parallel scale).
type OrbitResult = ([f64; 3], [f64; 3], [f64; 3], f64);
/// Shading as Python passes it: (model, (ambient, diffuse, specular, shininess), light kind,
/// light vector, gradient scheme, gradient threshold, precomputed gradient cache?).
type ShadingArgs<'a> = (&'a str, (f64, f64, f64, f64), &'a str, [f64; 3], &'a str, Option<f64>, bool);
/// A rasteriser's result: the (h, w, 4) RGBA image and the (h, w) depth.
type RenderResult<'py> = (Bound<'py, PyArray3<f32>>, Bound<'py, PyArray2<f32>>);
/// `render_volume`'s result: the image, the depth, and where asked to count them, the samples
/// reconstructed and the rays cast.
type VolumeRenderResult<'py> =
    (Bound<'py, PyArray3<f32>>, Bound<'py, PyArray2<f32>>, Option<u64>, Option<u64>);
/// Scene parts besides the volume: clip planes (point, normal), crop box, and a geometry layer
/// ((h, w, 4) premultiplied RGBA, (h, w) depth).
type SceneArgs<'py> = (
    Vec<([f64; 3], [f64; 3])>,
    Option<[f64; 6]>,
    Option<(PyReadonlyArray3<'py, f32>, PyReadonlyArray2<'py, f32>)>,
);
/// `camera_rays`' result: ray origins and unit directions, (h, w, 3) each.
type RaysResult<'py> = (Bound<'py, PyArray3<f64>>, Bound<'py, PyArray3<f64>>);
/// One iso-surface: (value, (r, g, b), alpha).
type SurfaceArgs = (f64, [f64; 3], f64);

/// Borrows a `[z, y, x]` numpy array as a `Volume` of its own voxel type (no copy) and runs
/// `$body` on it without the GIL; one arm per supported dtype.
macro_rules! with_volume {
    ($py:expr, $array:expr, $g:expr, |$vol:ident| $body:expr) => {{
        let mut out = None;
        with_volume!(@each $py, $array, $g, out, |$vol| $body; u8, i8, u16, i16, u32, i32, f32, f64);
        out.ok_or_else(|| {
            let dt = $array.getattr("dtype").map(|d| d.to_string()).unwrap_or_default();
            PyValueError::new_err(format!(
                "unsupported voxel type {dt}: use uint8, int8, uint16, int16, uint32, int32, float32 or float64 in native byte order"
            ))
        })?
    }};
    (@each $py:expr, $array:expr, $g:expr, $out:ident, |$vol:ident| $body:expr; $($t:ty),*) => {
        $( if $out.is_none() {
            if let Ok(arr) = $array.cast::<PyArray3<$t>>() {
                let ro = arr.readonly();
                let data = ro.as_slice().map_err(|_| PyValueError::new_err("the volume array must be C-contiguous"))?;
                let $vol = Volume::new(data, $g.clone()).map_err(to_py)?;
                $out = Some(run_detached($py, || $body)?);
            }
        } )*
    };
}

fn to_py(e: Error) -> PyErr {
    match e {
        Error::InvalidArgument(m) => PyValueError::new_err(m),
        Error::Cancelled => PyRuntimeError::new_err("render cancelled"),
    }
}

/// Runs `f` without the GIL, on voxray's thread pool when one was set, turning a panic into
/// an error value.
fn run_detached<R: Send>(py: Python<'_>, f: impl FnOnce() -> Result<R, Error> + Send) -> PyResult<R> {
    let pool = POOL.lock().map_err(|_| PyRuntimeError::new_err("thread pool lock poisoned"))?.clone();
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

static POOL: Mutex<Option<Arc<rayon::ThreadPool>>> = Mutex::new(None);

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
    let pool = POOL.lock().map_err(|_| PyRuntimeError::new_err("thread pool lock poisoned"))?;
    Ok(pool.as_ref().map_or_else(rayon::current_num_threads, |p| p.current_num_threads()))
}

/// A volume's acceleration structures (macrocell grids, value range, gradient caches), built
/// on the first render that needs them and kept for the next. `voxray.Volume` holds one.
#[pyclass(frozen)]
struct Prepared {
    inner: CorePrepared,
}

#[pymethods]
impl Prepared {
    #[new]
    fn new() -> Self {
        Prepared { inner: CorePrepared::new() }
    }
    /// Forget everything built (the voxels changed in place).
    fn clear(&self) {
        self.inner.clear()
    }
    /// Bytes held: `(acceleration structures, gradient caches)`.
    fn nbytes(&self) -> (usize, usize) {
        self.inner.nbytes()
    }
    /// Bytes of the kept transfer-function table (fixed, not per voxel; not in `nbytes`).
    fn table_nbytes(&self) -> usize {
        self.inner.table_nbytes()
    }
}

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

fn geometry(
    dims: [usize; 3],
    spacing: [f64; 3],
    origin: [f64; 3],
    direction: [[f64; 3]; 3],
) -> PyResult<Geometry> {
    Geometry::new(dims, spacing, origin, direction as M3).map_err(to_py)
}

/// The array's `[z, y, x]` shape and the checked geometry of the volume it holds.
fn array_geometry(
    array: &Bound<'_, PyAny>,
    spacing: [f64; 3],
    origin: [f64; 3],
    direction: [[f64; 3]; 3],
) -> PyResult<(Vec<usize>, Geometry)> {
    let shape = array.getattr("shape")?.extract::<Vec<usize>>()?;
    let g = geometry(dims_of(&shape)?, spacing, origin, direction)?;
    Ok((shape, g))
}

/// `(x, y, z)` dims of a `[z, y, x]` array.
fn dims_of(shape: &[usize]) -> PyResult<[usize; 3]> {
    if shape.len() != 3 {
        return Err(PyValueError::new_err(format!("a volume array must be 3D, got shape {shape:?}")));
    }
    Ok([shape[2], shape[1], shape[0]])
}

/// The camera of `Camera.orbit`: `(position, focal_point, view_up, angle_or_scale)`.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
#[pyo3(signature = (dims, spacing, origin, direction, azimuth, elevation, roll, zoom, perspective))]
fn orbit_camera(
    dims: [usize; 3],
    spacing: [f64; 3],
    origin: [f64; 3],
    direction: [[f64; 3]; 3],
    azimuth: f64,
    elevation: f64,
    roll: f64,
    zoom: f64,
    perspective: bool,
) -> PyResult<OrbitResult> {
    let g = geometry(dims, spacing, origin, direction)?;
    let c = Camera::orbit(&g, azimuth, elevation, roll, zoom, perspective).map_err(to_py)?;
    let p = match c.projection {
        Projection::Perspective { view_angle } => view_angle,
        Projection::Orthographic { parallel_scale } => parallel_scale,
    };
    Ok((c.position, c.focal_point, c.view_up, p))
}

/// Checks a camera the way the renderer will, and returns its orthogonalised view up.
#[pyfunction]
fn check_camera(
    position: [f64; 3],
    focal_point: [f64; 3],
    up: [f64; 3],
    perspective: bool,
    angle_or_scale: f64,
) -> PyResult<[f64; 3]> {
    Ok(make_camera(position, focal_point, up, perspective, angle_or_scale)?.view_up)
}

fn make_camera(
    position: [f64; 3],
    focal_point: [f64; 3],
    up: [f64; 3],
    perspective: bool,
    p: f64,
) -> PyResult<Camera> {
    let projection = if perspective {
        Projection::Perspective { view_angle: p }
    } else {
        Projection::Orthographic { parallel_scale: p }
    };
    Camera::look_at(position, focal_point, up, projection).map_err(to_py)
}

fn tf_from_arrays(
    color: PyReadonlyArray2<'_, f64>,
    opacity: PyReadonlyArray2<'_, f64>,
) -> PyResult<TransferFunction> {
    let c = color.as_array();
    let o = opacity.as_array();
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

/// A shading model by name, its material (ambient, diffuse, specular, shininess) and the light
/// ("headlight", or "camera"/"world" with a vector toward the light).
fn parse_shading(
    model: &str,
    material: (f64, f64, f64, f64),
    light_kind: &str,
    light_vec: [f64; 3],
) -> PyResult<Shading> {
    let model = match model {
        "none" => ShadingModel::None,
        "lambert" => ShadingModel::Lambert,
        "phong" => ShadingModel::Phong,
        m => {
            return Err(PyValueError::new_err(format!(
                "unknown shading {m:?}; choose one of none, lambert, phong"
            )))
        }
    };
    let light = match light_kind {
        "headlight" => Light::Headlight,
        "camera" => Light::Camera(light_vec),
        "world" => Light::World(light_vec),
        l => {
            return Err(PyValueError::new_err(format!(
                "unknown light {l:?}; choose one of headlight, camera, world"
            )))
        }
    };
    let (ambient, diffuse, specular, shininess) = material;
    Ok(Shading {
        model,
        ambient: ambient as f32,
        diffuse: diffuse as f32,
        specular: specular as f32,
        shininess: shininess as f32,
        light,
    })
}

/// Parsed keyword options of `render`, checked before the GIL is released.
struct Options {
    settings: RenderSettings,
    camera: Camera,
    classifier: Option<Classifier>,
}

#[allow(clippy::too_many_arguments)]
fn options(
    dims: [usize; 3],
    camera: CameraArgs,
    mode: &str,
    size: (usize, usize),
    tfs: Vec<(PyReadonlyArray2<'_, f64>, PyReadonlyArray2<'_, f64>)>,
    tf2d: Option<Tf2dArgs<'_>>,
    opacity_unit_distance: f64,
    step: Option<f64>,
    interpolation: &str,
    classification: &str,
    optical_model: &str,
    compositing: &str,
    early_termination: f64,
    jitter: bool,
    seed: u64,
    background: [f64; 3],
    window_level: Option<(f64, f64)>,
    empty_space_skipping: bool,
    surfaces: Vec<SurfaceArgs>,
    shading: ShadingArgs<'_>,
    scene: SceneArgs<'_>,
) -> PyResult<Options> {
    let (clip_planes, crop, layer) = scene;
    let geometry = match layer {
        None => None,
        Some((rgba, depth)) => {
            let (r, d) = (rgba.as_array(), depth.as_array());
            if r.dim() != (size.1, size.0, 4) || d.dim() != (size.1, size.0) {
                return Err(PyValueError::new_err(
                    "the geometry layer must be (h, w, 4) RGBA and (h, w) depth",
                ));
            }
            let rgba = r
                .as_standard_layout()
                .as_slice()
                .expect("standard")
                .chunks(4)
                .map(|c| [c[0], c[1], c[2], c[3]])
                .collect();
            Some(GeometryLayer { rgba, depth: d.iter().cloned().collect() })
        }
    };
    let _ = dims;
    let ((pos, fp, up), perspective, p) = camera;
    let camera = make_camera(pos, fp, up, perspective, p)?;
    let bad = |what: &str, v: &str, choices: &str| {
        PyValueError::new_err(format!("unknown {what} {v:?}; choose one of {choices}"))
    };
    let mode = match mode {
        "dvr" => Mode::Dvr,
        "mip" => Mode::Projection(ProjectionKind::Max),
        "minip" => Mode::Projection(ProjectionKind::Min),
        "average" => Mode::Projection(ProjectionKind::Average),
        "iso" => Mode::Iso,
        m => return Err(bad("mode", m, "dvr, mip, minip, average, iso")),
    };
    let (
        model,
        (ambient, diffuse, specular, shininess),
        light_kind,
        light_vec,
        scheme,
        gradient_threshold,
        cache,
    ) = shading;
    let gradient = GradientScheme::from_name(scheme)
        .ok_or_else(|| bad("gradient", scheme, "central, forward, backward, sobel"))?;
    let shading = parse_shading(model, (ambient, diffuse, specular, shininess), light_kind, light_vec)?;
    let surfaces = surfaces
        .into_iter()
        .map(|(value, c, a)| IsoSurface {
            value: value as f32,
            color: [c[0] as f32, c[1] as f32, c[2] as f32],
            alpha: a as f32,
        })
        .collect();
    let filter = Filter::from_name(interpolation)
        .ok_or_else(|| bad("interpolation", interpolation, "nearest, trilinear, catmull-rom, bspline"))?;
    let classification = match classification {
        "post" => Classification::Post,
        "pre" => Classification::Pre,
        c => return Err(bad("classification", c, "post, pre")),
    };
    let optical = match optical_model {
        "emission-absorption" => OpticalModel::EmissionAbsorption,
        "absorption" => OpticalModel::Absorption,
        "emission" => OpticalModel::Emission,
        m => return Err(bad("optical_model", m, "emission-absorption, absorption, emission")),
    };
    let compositing = match compositing {
        "front-to-back" => Compositing::FrontToBack,
        "back-to-front" => Compositing::BackToFront,
        c => return Err(bad("compositing", c, "front-to-back, back-to-front")),
    };
    let classifier = if let Some((table, vr, gr)) = tf2d {
        let t = table.as_array();
        let (ng, nv, nc) = t.dim();
        if nc != 4 {
            return Err(PyValueError::new_err(
                "a 2D transfer function table must have shape (n_gradient, n_value, 4)",
            ));
        }
        let entries = t
            .as_standard_layout()
            .as_slice()
            .expect("standard layout")
            .chunks(4)
            .map(|e| [e[0] as f32, e[1] as f32, e[2] as f32, e[3] as f32])
            .collect();
        let tf =
            TransferFunction2D::new(entries, nv, ng, (vr.0 as f32, vr.1 as f32), (gr.0 as f32, gr.1 as f32))
                .map_err(to_py)?;
        Some(Classifier::new_2d(tf, opacity_unit_distance).map_err(to_py)?)
    } else if tfs.is_empty() {
        None
    } else {
        let tfs = tfs.into_iter().map(|(c, o)| tf_from_arrays(c, o)).collect::<PyResult<Vec<_>>>()?;
        Some(Classifier::new(tfs, opacity_unit_distance).map_err(to_py)?)
    };
    let settings = RenderSettings {
        width: size.0,
        height: size.1,
        mode,
        filter,
        step,
        jitter,
        seed,
        background: [background[0] as f32, background[1] as f32, background[2] as f32],
        optical,
        compositing,
        early_termination: early_termination as f32,
        classification,
        window_level,
        empty_space_skipping,
        surfaces,
        shading,
        gradient,
        gradient_threshold,
        gradient_cache: cache,
        clip_planes,
        crop,
        geometry,
        count_samples: false,
    };
    Ok(Options { settings, camera, classifier })
}

/// Renders a `[z, y, x]` array; returns float32 `(h, w, 4)` premultiplied linear RGBA.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
#[pyo3(signature = (array, spacing, origin, direction, camera, *, mode, size, tfs, tf2d, opacity_unit_distance,
    step, interpolation, classification, optical_model, compositing, early_termination, jitter, seed,
    background, window_level, empty_space_skipping=true, surfaces=Vec::new(),
    shading=("none", (0.0, 1.0, 0.0, 1.0), "headlight", [0.0, 0.0, 1.0], "central", None, false),
    scene=(Vec::new(), None, None), progress=None, prepared=None, count_samples=false))]
fn render_volume<'py>(
    py: Python<'py>,
    array: &Bound<'py, PyAny>,
    spacing: [f64; 3],
    origin: [f64; 3],
    direction: [[f64; 3]; 3],
    camera: CameraArgs,
    mode: &str,
    size: (usize, usize),
    tfs: Vec<(PyReadonlyArray2<'py, f64>, PyReadonlyArray2<'py, f64>)>,
    tf2d: Option<Tf2dArgs<'py>>,
    opacity_unit_distance: f64,
    step: Option<f64>,
    interpolation: &str,
    classification: &str,
    optical_model: &str,
    compositing: &str,
    early_termination: f64,
    jitter: bool,
    seed: u64,
    background: [f64; 3],
    window_level: Option<(f64, f64)>,
    empty_space_skipping: bool,
    surfaces: Vec<SurfaceArgs>,
    shading: ShadingArgs<'_>,
    scene: SceneArgs<'py>,
    progress: Option<PyRef<'py, Progress>>,
    prepared: Option<PyRef<'py, Prepared>>,
    count_samples: bool,
) -> PyResult<VolumeRenderResult<'py>> {
    let (_, g) = array_geometry(array, spacing, origin, direction)?;
    let mut o = options(
        g.dims,
        camera,
        mode,
        size,
        tfs,
        tf2d,
        opacity_unit_distance,
        step,
        interpolation,
        classification,
        optical_model,
        compositing,
        early_termination,
        jitter,
        seed,
        background,
        window_level,
        empty_space_skipping,
        surfaces,
        shading,
        scene,
    )?;
    o.settings.count_samples = count_samples;
    let prog = progress.as_deref().map(|p| p.inner.clone());
    let once = CorePrepared::new();
    let prep = prepared.as_deref().map_or(&once, |p| &p.inner);
    let img = with_volume!(py, array, g, |vol| render_prepared(
        &vol,
        &o.camera,
        o.classifier.as_ref(),
        &o.settings,
        prog.as_deref(),
        prep
    ));
    let (rgba, depth, samples, rays) = (img.rgba, img.depth, img.samples, img.rays);
    let (w, h) = size;
    let img = Array3::from_shape_vec((h, w, 4), rgba).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    let depth = Array2::from_shape_vec((h, w), depth).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    Ok((img.into_pyarray(py), depth.into_pyarray(py), samples, rays))
}

/// World-space gradient at every voxel: float32 `(3, nz, ny, nx)`, components (x, y, z).
#[pyfunction]
fn gradient<'py>(
    py: Python<'py>,
    array: &Bound<'py, PyAny>,
    spacing: [f64; 3],
    origin: [f64; 3],
    direction: [[f64; 3]; 3],
    scheme: &str,
) -> PyResult<Bound<'py, PyArray4<f32>>> {
    let (shape, g) = array_geometry(array, spacing, origin, direction)?;
    let scheme = GradientScheme::from_name(scheme).ok_or_else(|| {
        PyValueError::new_err(format!(
            "unknown gradient scheme {scheme:?}; choose one of central, forward, backward, sobel"
        ))
    })?;
    let v: Vec<f32> = with_volume!(py, array, g, |vol| Ok(grid_gradient(&vol, scheme)));
    let a = Array4::from_shape_vec((3, shape[0], shape[1], shape[2]), v)
        .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    Ok(a.into_pyarray(py))
}

/// Resamples a volume on a plane: `(height, width)` float32, NaN outside.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
fn slice_volume<'py>(
    py: Python<'py>,
    array: &Bound<'py, PyAny>,
    spacing: [f64; 3],
    origin: [f64; 3],
    direction: [[f64; 3]; 3],
    centre: [f64; 3],
    u: [f64; 3],
    v: [f64; 3],
    size: (usize, usize),
    pixel: (f64, f64),
    interpolation: &str,
    thickness: f64,
    mode: &str,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let (_, g) = array_geometry(array, spacing, origin, direction)?;
    let filter = Filter::from_name(interpolation).ok_or_else(|| {
        PyValueError::new_err(format!(
            "unknown interpolation {interpolation:?}; choose one of nearest, trilinear, catmull-rom, bspline"
        ))
    })?;
    let kind = match mode {
        "mip" => ProjectionKind::Max,
        "minip" => ProjectionKind::Min,
        "average" => ProjectionKind::Average,
        m => {
            return Err(PyValueError::new_err(format!(
                "unknown slab mode {m:?}; choose one of mip, minip, average"
            )))
        }
    };
    let grid = SliceGrid { centre, u, v, width: size.0, height: size.1, du: pixel.0, dv: pixel.1 };
    let vals: Vec<f32> = with_volume!(py, array, g, |vol| slice(&vol, &grid, filter, thickness, kind));
    let a =
        Array2::from_shape_vec((size.1, size.0), vals).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    Ok(a.into_pyarray(py))
}

/// Samples a volume at world points `(N, 3)`: `(N,)` float32, NaN outside the box.
#[pyfunction]
fn sample<'py>(
    py: Python<'py>,
    array: &Bound<'py, PyAny>,
    spacing: [f64; 3],
    origin: [f64; 3],
    direction: [[f64; 3]; 3],
    points: PyReadonlyArray2<'py, f64>,
    interpolation: &str,
) -> PyResult<Bound<'py, numpy::PyArray1<f32>>> {
    let (_, g) = array_geometry(array, spacing, origin, direction)?;
    let filter = Filter::from_name(interpolation)
        .ok_or_else(|| PyValueError::new_err(format!("unknown interpolation {interpolation:?}")))?;
    let p = points.as_array();
    if p.ncols() != 3 {
        return Err(PyValueError::new_err("points must be an (N, 3) array of world coordinates"));
    }
    let pts: Vec<[f64; 3]> = p.rows().into_iter().map(|r| [r[0], r[1], r[2]]).collect();
    let vals: Vec<f32> = with_volume!(py, array, g, |vol| Ok(sample_points(&vol, &pts, filter)));
    Ok(numpy::PyArray1::from_vec(py, vals))
}

/// Raw trilinear samples per second of this volume on this machine, all threads: the floor
/// `voxray bench` compares the renderers' sample rates with (see `raw_trilinear_rate`).
#[pyfunction]
fn raw_sampling_rate<'py>(
    py: Python<'py>,
    array: &Bound<'py, PyAny>,
    spacing: [f64; 3],
    origin: [f64; 3],
    direction: [[f64; 3]; 3],
    min_seconds: f64,
) -> PyResult<f64> {
    let (_, g) = array_geometry(array, spacing, origin, direction)?;
    if !(min_seconds.is_finite() && min_seconds >= 0.0) {
        return Err(PyValueError::new_err(format!("min_seconds must be ≥ 0, got {min_seconds}")));
    }
    Ok(with_volume!(py, array, g, |vol| Ok(raw_trilinear_rate(&vol, min_seconds))))
}

/// This core's clock now in GHz, by a loop of dependent adds over `min_seconds` (see
/// `voxray_core::sampler::core_clock_ghz`), the GIL released meanwhile.
#[pyfunction]
fn clock_ghz(py: Python<'_>, min_seconds: f64) -> PyResult<f64> {
    if !(min_seconds.is_finite() && (0.0..=10.0).contains(&min_seconds)) {
        return Err(PyValueError::new_err(format!("min_seconds must be in [0, 10], got {min_seconds}")));
    }
    Ok(py.detach(|| core_clock_ghz(min_seconds)))
}

/// The kernel trilinear batches run on here: "avx2 loads", "avx2 gathers" or "scalar" (see
/// `voxray_core::sampler::batch_kernel`).
#[pyfunction]
fn sampling_kernel() -> &'static str {
    batch_kernel()
}

/// The camera's rays for an image: `(origins (h, w, 3), directions (h, w, 3))`, pixel centres.
#[pyfunction]
fn camera_rays<'py>(py: Python<'py>, camera: CameraArgs, size: (usize, usize)) -> PyResult<RaysResult<'py>> {
    let ((pos, fp, up), perspective, p) = camera;
    let cam = make_camera(pos, fp, up, perspective, p)?;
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
    let o = Array3::from_shape_vec((h, w, 3), o).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    let d = Array3::from_shape_vec((h, w, 3), d).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    Ok((o.into_pyarray(py), d.into_pyarray(py)))
}

/// A mesh as numpy arrays: vertices (N, 3) float32, faces (M, 3) uint32, normals (N, 3).
type MeshArrays<'py> = (Bound<'py, PyArray2<f32>>, Bound<'py, PyArray2<u32>>, Bound<'py, PyArray2<f32>>);

fn mesh_to_py<'py>(py: Python<'py>, m: Mesh) -> PyResult<MeshArrays<'py>> {
    let err = |e: numpy::ndarray::ShapeError| PyRuntimeError::new_err(e.to_string());
    let nv = m.vertices.len();
    let v = Array2::from_shape_vec((nv, 3), m.vertices.into_iter().flatten().collect()).map_err(err)?;
    let nf = m.faces.len();
    let f = Array2::from_shape_vec((nf, 3), m.faces.into_iter().flatten().collect()).map_err(err)?;
    let n = Array2::from_shape_vec((nv, 3), m.normals.into_iter().flatten().collect()).map_err(err)?;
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
    Ok(Mesh {
        vertices: v.rows().into_iter().map(|r| [r[0], r[1], r[2]]).collect(),
        faces: f.rows().into_iter().map(|r| [r[0], r[1], r[2]]).collect(),
        normals: n.rows().into_iter().map(|r| [r[0], r[1], r[2]]).collect(),
    })
}

/// Marching cubes of a `[z, y, x]` array at `iso`.
#[pyfunction]
fn marching_cubes_volume<'py>(
    py: Python<'py>,
    array: &Bound<'py, PyAny>,
    spacing: [f64; 3],
    origin: [f64; 3],
    direction: [[f64; 3]; 3],
    iso: f64,
    closed: bool,
) -> PyResult<MeshArrays<'py>> {
    let (_, g) = array_geometry(array, spacing, origin, direction)?;
    let m: Mesh = with_volume!(py, array, g, |vol| marching_cubes(&vol, iso as f32, closed));
    mesh_to_py(py, m)
}

/// Dividing cubes: surface points of `iso`, about `point_spacing` mm apart.
#[pyfunction]
fn dividing_cubes_volume<'py>(
    py: Python<'py>,
    array: &Bound<'py, PyAny>,
    spacing: [f64; 3],
    origin: [f64; 3],
    direction: [[f64; 3]; 3],
    iso: f64,
    point_spacing: f64,
) -> PyResult<MeshArrays<'py>> {
    let (_, g) = array_geometry(array, spacing, origin, direction)?;
    let m: Mesh = with_volume!(py, array, g, |vol| dividing_cubes(&vol, iso as f32, point_spacing));
    mesh_to_py(py, m)
}

/// Connected component of every face: `(labels (M,), count)`.
#[pyfunction]
fn mesh_components<'py>(
    py: Python<'py>,
    vertices: PyReadonlyArray2<'py, f32>,
    faces: PyReadonlyArray2<'py, u32>,
    normals: PyReadonlyArray2<'py, f32>,
) -> PyResult<(Bound<'py, numpy::PyArray1<u32>>, usize)> {
    let m = mesh_from_py(vertices, faces, normals)?;
    if m.faces.iter().flatten().any(|&i| i as usize >= m.vertices.len()) {
        return Err(PyValueError::new_err("a face refers to a vertex that does not exist"));
    }
    let (labels, n) = py.detach(|| m.components());
    Ok((numpy::PyArray1::from_vec(py, labels), n))
}

/// Rasterises a mesh (or its vertices as splats): `(rgba (h, w, 4), depth (h, w))`.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
fn rasterize_mesh<'py>(
    py: Python<'py>,
    vertices: PyReadonlyArray2<'py, f32>,
    faces: PyReadonlyArray2<'py, u32>,
    normals: PyReadonlyArray2<'py, f32>,
    points: bool,
    camera: CameraArgs,
    size: (usize, usize),
    color: [f64; 3],
    shading: (&str, (f64, f64, f64, f64), &str, [f64; 3]),
    point_size: f64,
) -> PyResult<RenderResult<'py>> {
    let m = mesh_from_py(vertices, faces, normals)?;
    let ((pos, fp, up), perspective, p) = camera;
    let cam = make_camera(pos, fp, up, perspective, p)?;
    let (model, material, light_kind, light_vec) = shading;
    let style = RasterStyle {
        color: [color[0] as f32, color[1] as f32, color[2] as f32],
        shading: parse_shading(model, material, light_kind, light_vec)?,
        point_size: point_size as f32,
    };
    let layer = run_detached(py, || rasterize(&m, points, &cam, size.0, size.1, &style))?;
    let (w, h) = size;
    let err = |e: numpy::ndarray::ShapeError| PyRuntimeError::new_err(e.to_string());
    let rgba = Array3::from_shape_vec((h, w, 4), layer.rgba.into_iter().flatten().collect()).map_err(err)?;
    let depth = Array2::from_shape_vec((h, w), layer.depth).map_err(err)?;
    Ok((rgba.into_pyarray(py), depth.into_pyarray(py)))
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<Progress>()?;
    m.add_class::<Prepared>()?;
    m.add_function(wrap_pyfunction!(set_num_threads, m)?)?;
    m.add_function(wrap_pyfunction!(get_num_threads, m)?)?;
    m.add_function(wrap_pyfunction!(sampling_kernel, m)?)?;
    m.add_function(wrap_pyfunction!(clock_ghz, m)?)?;
    m.add_function(wrap_pyfunction!(orbit_camera, m)?)?;
    m.add_function(wrap_pyfunction!(check_camera, m)?)?;
    m.add_function(wrap_pyfunction!(render_volume, m)?)?;
    m.add_function(wrap_pyfunction!(gradient, m)?)?;
    m.add_function(wrap_pyfunction!(slice_volume, m)?)?;
    m.add_function(wrap_pyfunction!(sample, m)?)?;
    m.add_function(wrap_pyfunction!(camera_rays, m)?)?;
    m.add_function(wrap_pyfunction!(raw_sampling_rate, m)?)?;
    m.add_function(wrap_pyfunction!(marching_cubes_volume, m)?)?;
    m.add_function(wrap_pyfunction!(dividing_cubes_volume, m)?)?;
    m.add_function(wrap_pyfunction!(mesh_components, m)?)?;
    m.add_function(wrap_pyfunction!(rasterize_mesh, m)?)?;
    Ok(())
}
