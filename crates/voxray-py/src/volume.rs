//! A `voxray.Volume` as the engine sees it: its native voxels borrowed and its geometry
//! checked, extracted once per call ([`PyVolume`]); the structures kept across renders
//! ([`Prepared`]); and the volume's gradient field.

use numpy::ndarray::Array4;
use numpy::{IntoPyArray, PyArray4};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use voxray_core::accel::Prepared as CorePrepared;
use voxray_core::gradient::{grid_gradient, GradientScheme};
use voxray_core::math::M3;
use voxray_core::volume::Geometry;

use crate::errors::{internal, to_py};

/// A volume's array (C-contiguous, `[z, y, x]`) and its checked geometry.
pub struct PyVolume<'py> {
    pub array: Bound<'py, PyAny>,
    /// `[z, y, x]`
    pub shape: [usize; 3],
    pub geometry: Geometry,
}

impl<'py> PyVolume<'py> {
    /// Reads `array`, `spacing`, `origin` and `direction` of a `voxray.Volume` (or any object
    /// that has them). A non-contiguous view is copied once, in its own voxel type.
    pub fn of(obj: &Bound<'py, PyAny>) -> PyResult<Self> {
        let mut array = obj.getattr("array")?;
        if !array.getattr("flags")?.getattr("c_contiguous")?.extract::<bool>()? {
            array = obj.py().import("numpy")?.call_method1("ascontiguousarray", (array,))?;
        }
        let shape: Vec<usize> = array.getattr("shape")?.extract()?;
        let [nz, ny, nx] = shape[..] else {
            return Err(PyValueError::new_err(format!("a volume array must be 3D, got shape {shape:?}")));
        };
        let spacing: [f64; 3] = obj.getattr("spacing")?.extract()?;
        let origin: [f64; 3] = obj.getattr("origin")?.extract()?;
        let direction: [[f64; 3]; 3] = obj.getattr("direction")?.call_method0("tolist")?.extract()?;
        let geometry = Geometry::new([nx, ny, nz], spacing, origin, direction as M3).map_err(to_py)?;
        Ok(PyVolume { array, shape: [nz, ny, nx], geometry })
    }
}

/// Borrows a [`PyVolume`]'s array as a `Volume` of its own voxel type (no copy) and runs
/// `$body` on it without the GIL; one arm per supported dtype.
macro_rules! with_volume {
    ($py:expr, $pv:expr, |$vol:ident| $body:expr) => {{
        let mut out = None;
        with_volume!(@each $py, $pv, out, |$vol| $body; u8, i8, u16, i16, u32, i32, f32, f64);
        out.ok_or_else(|| {
            let dt = $pv.array.getattr("dtype").map(|d| d.to_string()).unwrap_or_default();
            pyo3::exceptions::PyValueError::new_err(format!(
                "unsupported voxel type {dt}: use uint8, int8, uint16, int16, uint32, int32, float32 or float64 in native byte order"
            ))
        })?
    }};
    (@each $py:expr, $pv:expr, $out:ident, |$vol:ident| $body:expr; $($t:ty),*) => {
        $( if $out.is_none() {
            if let Ok(arr) = $pv.array.cast::<numpy::PyArray3<$t>>() {
                use numpy::PyArrayMethods;
                let ro = arr.readonly();
                let data = ro.as_slice().map_err(|_| pyo3::exceptions::PyValueError::new_err("the volume array must be C-contiguous"))?;
                let $vol = voxray_core::volume::Volume::new(data, $pv.geometry.clone()).map_err($crate::errors::to_py)?;
                $out = Some($crate::errors::run_detached($py, || $body)?);
            }
        } )*
    };
}
pub(crate) use with_volume;

/// A volume's acceleration structures (macrocell grids, value range, gradient caches), built
/// on the first render that needs them and kept for the next. `voxray.Volume` holds one.
#[pyclass(frozen)]
pub struct Prepared {
    pub inner: CorePrepared,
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
    /// Bytes of the kept transfer-function tables (fixed, not per voxel; not in `nbytes`).
    fn table_nbytes(&self) -> usize {
        self.inner.table_nbytes()
    }
}

/// World-space gradient at every voxel: float32 `(3, nz, ny, nx)`, components (x, y, z).
#[pyfunction]
fn gradient<'py>(
    py: Python<'py>,
    volume: &Bound<'py, PyAny>,
    scheme: &str,
) -> PyResult<Bound<'py, PyArray4<f32>>> {
    let pv = PyVolume::of(volume)?;
    let scheme: GradientScheme = scheme.parse().map_err(to_py)?;
    let v: Vec<f32> = with_volume!(py, pv, |vol| Ok(grid_gradient(&vol, scheme)));
    let [nz, ny, nx] = pv.shape;
    Ok(Array4::from_shape_vec((3, nz, ny, nx), v).map_err(internal)?.into_pyarray(py))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Prepared>()?;
    m.add_function(wrap_pyfunction!(gradient, m)?)?;
    Ok(())
}
