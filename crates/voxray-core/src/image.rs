//! What a render makes: the float image, and the geometry layers drawn for its camera.

/// Pixels per tile side. 16×16 rays that start close together read nearby voxels.
pub const TILE: usize = 16;

/// Geometry rendered elsewhere (slice planes, rasterised meshes) for the same camera and size.
#[derive(Debug, Clone, PartialEq)]
pub struct GeometryLayer {
    pub rgba: Vec<[f32; 4]>,
    /// World mm along the ray, `inf` where there is no geometry.
    pub depth: Vec<f32>,
}

/// A float RGBA image, rows from the top, premultiplied, linear. With a background, RGB holds
/// the accumulated colour plus (1 − A) · background and A the accumulated opacity.
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    pub width: usize,
    pub height: usize,
    pub rgba: Vec<f32>,
    /// Per pixel, world mm along the ray from the eye (perspective) or the camera plane
    /// (orthographic) to the first surface (iso) or first contributing sample (DVR); `inf`
    /// where there is none. Projections give the entry into the volume.
    pub depth: Vec<f32>,
    /// With [`RenderSettings::count_samples`](crate::settings::RenderSettings) (DVR, projections): the samples reconstructed
    /// along all rays, the gradients' reads not included.
    pub samples: Option<u64>,
    /// With [`RenderSettings::count_samples`](crate::settings::RenderSettings) (every mode): the rays cast, the pixels whose ray
    /// met the volume's box and was integrated; the others (outside the box, clipped away, or
    /// left out by the image's footprint of the visible cells) cost next to nothing.
    pub rays: Option<u64>,
}

impl Image {
    pub fn pixel(&self, x: usize, y: usize) -> [f32; 4] {
        let i = (y * self.width + x) * 4;
        [self.rgba[i], self.rgba[i + 1], self.rgba[i + 2], self.rgba[i + 3]]
    }
}

/// Puts tiles (each row-major, [`TILE`]² pixels or fewer at the image's edges) together into
/// the image's RGBA and depth, a band of tile rows per task.
pub(crate) fn assemble(w: usize, h: usize, tiles: &[Vec<([f32; 4], f32)>]) -> (Vec<f32>, Vec<f32>) {
    use rayon::prelude::*;
    let tiles_x = w.div_ceil(TILE);
    let mut rgba = vec![0.0f32; w * h * 4];
    let mut depth = vec![f32::INFINITY; w * h];
    rgba.par_chunks_mut(w * TILE * 4).zip(depth.par_chunks_mut(w * TILE)).enumerate().for_each(
        |(ty, (rgba, depth))| {
            for tx in 0..tiles_x {
                let x0 = tx * TILE;
                let tw = (x0 + TILE).min(w) - x0;
                for (k, (px, d)) in tiles[ty * tiles_x + tx].iter().enumerate() {
                    let (x, y) = (x0 + k % tw, k / tw);
                    rgba[(y * w + x) * 4..(y * w + x) * 4 + 4].copy_from_slice(px);
                    depth[y * w + x] = *d;
                }
            }
        },
    );
    (rgba, depth)
}
