//! The image driver: one ray per pixel, tiles spread over rayon threads.
//!
//! A frame is set up once ([`frame::Frame::new`]: tables, grids, footprint, camera rays) and
//! then traced tile by tile. Each pixel is computed from its own inputs only (camera, volume,
//! seed and pixel index), so the image is bit-identical whatever the number of threads and the
//! order of the tiles.

use rayon::prelude::*;
use std::sync::atomic::{AtomicU64, Ordering};

use crate::accel::Prepared;
use crate::camera::Camera;
use crate::classify::Classifier;
use crate::error::{Error, Result};
use crate::image::{assemble, TILE};
use crate::progress::Progress;
use crate::volume::{Volume, Voxel};

mod frame;
mod ray;
mod refine;

/// How a frame's pixels are traced.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refinement {
    /// Every pixel's ray.
    None,
    /// The pixels of even column and row first; each other pixel is the mean of those around
    /// it (two or four) where they agree to within `refinement_tolerance` in every channel,
    /// colour and opacity, and have depths alike (all or none finite), else traced. Where an
    /// image is smooth (most of a frame) a quarter of the rays and a little more; edges and
    /// fine detail as traced. Never the default: the image is no longer each pixel's own ray.
    Adaptive,
}

pub use crate::image::{GeometryLayer, Image};
pub use crate::settings::{Mode, RenderSettings};
pub use ray::{clipped_index_ray, index_ray};

/// Renders `volume` through `camera`. `classifier` is needed for DVR and optional for the
/// projections (where it supplies a colour map instead of the grey window/level ramp).
/// Builds the acceleration structures for this one image; see [`render_prepared`] to keep them.
pub fn render<T: Voxel>(
    volume: &Volume<'_, T>,
    camera: &Camera,
    classifier: Option<&Classifier>,
    st: &RenderSettings,
    progress: Option<&Progress>,
) -> Result<Image> {
    render_prepared(volume, camera, classifier, st, progress, &Prepared::new())
}

/// [`render`] with the volume's acceleration structures (grids, value range, gradient cache)
/// taken from `prepared`, built there on first use and kept for the next frame.
pub fn render_prepared<T: Voxel>(
    volume: &Volume<'_, T>,
    camera: &Camera,
    classifier: Option<&Classifier>,
    st: &RenderSettings,
    progress: Option<&Progress>,
    prepared: &Prepared,
) -> Result<Image> {
    let step = st.validate(volume.geometry(), classifier)?;
    let scaled = match classifier {
        Some(c) if st.density_scale != 1.0 => Some(c.scaled(st.density_scale)?),
        _ => None,
    };
    let classifier = scaled.as_ref().or(classifier);
    // (the volume's fingerprint checked once for the whole frame)
    let prepared = prepared.of(volume);
    let frame = frame::Frame::new(volume, camera, classifier, st, step, &prepared)?;
    let (w, h) = (st.width, st.height);
    let n_tiles = w.div_ceil(TILE) * h.div_ceil(TILE);
    if let Some(p) = progress {
        p.start(n_tiles);
    }
    let (samples, rays) = (AtomicU64::new(0), AtomicU64::new(0));
    let tiles: Vec<Vec<([f32; 4], f32)>> = (0..n_tiles)
        .into_par_iter()
        .map(|ti| {
            if progress.is_some_and(|p| p.is_cancelled()) {
                return Err(Error::Cancelled);
            }
            let (out, taken, cast) = match st.refinement {
                Refinement::None => frame.trace_tile(ti),
                Refinement::Adaptive => frame.trace_tile_refined(ti),
            };
            if st.count_samples {
                samples.fetch_add(taken, Ordering::Relaxed);
                rays.fetch_add(cast, Ordering::Relaxed);
            }
            if let Some(p) = progress {
                p.advance();
            }
            Ok(out)
        })
        .collect::<Result<_>>()?;
    let (rgba, depth) = assemble(w, h, &tiles);
    let counted = st.count_samples && matches!(st.mode, Mode::Dvr | Mode::Projection(_));
    let samples = counted.then(|| samples.into_inner());
    let rays = st.count_samples.then(|| rays.into_inner());
    Ok(Image { width: w, height: h, rgba, depth, samples, rays })
}

#[cfg(test)]
mod tests;

#[cfg(test)]
mod iso_tests;

#[cfg(test)]
mod surface_tests;

#[cfg(test)]
mod scene_tests;
