//! `voxray._core`: thin PyO3 bindings of voxray-core, a file per concept.
//!
//! Numpy in, numpy out. A volume crosses as one extracted [`volume::PyVolume`] (its native
//! voxels borrowed, never copied); settings and cameras cross as plain mappings that the
//! engine's own description parses (`voxray_core::settings`). The GIL is released while the
//! engine runs, and every engine error or panic becomes a Python exception
//! ([`errors`]); none crosses into Python as a panic.

use pyo3::prelude::*;
use pyo3::types::PyDict;

#[cfg(feature = "bench")]
mod bench;
mod camera;
mod errors;
mod image;
mod mesh;
mod render;
mod scene;
mod slice;
mod threads;
mod value;
mod volume;

use voxray_core::classify::Classification;
use voxray_core::gradient::GradientScheme;
use voxray_core::integrate::{Compositing, MajorantGrid, OpticalModel, ProjectionKind, Shadows};
use voxray_core::render::Refinement;
use voxray_core::sampler::Filter;
use voxray_core::settings::Mode;
use voxray_core::shade::ShadingModel;

/// The engine's named choices, one spelling each: what Python checks against and lists.
fn choices<'py>(py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("mode", Mode::CHOICES)?;
    d.set_item("interpolation", Filter::CHOICES)?;
    d.set_item("classification", Classification::CHOICES)?;
    d.set_item("optical_model", OpticalModel::CHOICES)?;
    d.set_item("compositing", Compositing::CHOICES)?;
    d.set_item("gradient", GradientScheme::CHOICES)?;
    d.set_item("shading", ShadingModel::CHOICES)?;
    d.set_item("slab_mode", ProjectionKind::CHOICES)?;
    d.set_item("shadows", Shadows::CHOICES)?;
    d.set_item("refinement", Refinement::CHOICES)?;
    d.set_item("majorants", MajorantGrid::CHOICES)?;
    Ok(d)
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("CHOICES", choices(m.py())?)?;
    m.add("SETTINGS", voxray_core::settings::RenderSettings::KEYS)?;
    threads::register(m)?;
    volume::register(m)?;
    camera::register(m)?;
    render::register(m)?;
    slice::register(m)?;
    mesh::register(m)?;
    image::register(m)?;
    #[cfg(feature = "bench")]
    bench::register(m)?;
    Ok(())
}
