//! # voxray-core
//!
//! The engine of voxray in pure Rust: no file formats and no Python live here.
//!
//! The modules follow the path of a ray, and each keeps a small interface apart from its
//! implementations (as pbrt-v4 and Open VKL do):
//!
//! * [`volume`]: a regular grid of scalars in its native type plus its world geometry.
//! * [`sampler`]: reconstruction of the continuous field from the grid (nearest, trilinear,
//!   Catmull–Rom, cubic B-spline).
//! * [`gradient`]: forward, backward, central and Sobel gradients in world space.
//! * [`classify`]: transfer functions that turn a value (and gradient magnitude) into an
//!   extinction coefficient and a colour.
//! * [`camera`]: perspective and orthographic cameras that make one ray per pixel.
//! * [`integrate`]: what happens along a ray: the volume rendering integral (DVR) and the
//!   intensity projections (MIP, MinIP, average).
//! * [`accel`]: acceleration structures (the min–max macrocell grid for empty-space
//!   skipping); they change the speed, never the image.
//! * [`shade`]: Lambert and Blinn–Phong shading with a directional light.
//! * [`slice`]: axis-aligned and oblique slices and thick slabs.
//! * [`mesh`]: marching cubes and triangle meshes (area, volume, components).
//! * [`scene`]: opaque meshes and textured planes that the scattering models light (a BVH).
//! * [`raster`]: a z-buffer rasteriser for meshes and point splats, with the same cameras.
//! * [`settings`]: one description of a render's options (keys, types, defaults, checks),
//!   which every interface hands over as plain values.
//! * [`image`]: the float image, geometry layers and the tile size.
//! * [`render`]: the image driver: tiles spread over rayon threads, deterministic jitter,
//!   progress and cancellation.
//!
//! Conventions (see ARCHITECTURE.md for the why): indices and points are `(x, y, z)`;
//! world = origin + direction · (index ⊙ spacing), in millimetres; the volume's box spans the
//! voxel centres.

// Checks are written `!(x > 0.0)` on purpose: that form also rejects NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod accel;
pub mod camera;
pub mod classify;
pub mod error;
pub mod gradient;
pub mod image;
pub mod integrate;
pub mod math;
pub mod mesh;
pub mod progress;
pub mod raster;
pub mod render;
pub mod rng;
pub mod sampler;
pub mod scene;
pub mod settings;
pub mod shade;
pub mod slice;
pub mod srgb;
pub mod volume;

pub use error::{Error, Result};

/// What the unit tests share.
#[cfg(test)]
pub(crate) mod testutil {
    /// A linear congruential generator: uniform numbers in [0, 1), the same for the same
    /// seed on every machine (the tests' random positions, rays and grids).
    pub fn lcg(seed: &mut u32) -> f32 {
        *seed = seed.wrapping_mul(1664525).wrapping_add(1013904223);
        (*seed >> 8) as f32 / (1u32 << 24) as f32
    }
}
