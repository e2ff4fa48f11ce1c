//! Slices: planar resampling of the volume, axis-aligned or oblique, thin or as thick slabs.
//!
//! A slice is a grid of `width × height` points `centre + (i − (w−1)/2)·du·u + (j − (h−1)/2)·dv·v`
//! in world mm, with `u` the image's rightward and `v` its downward direction, so the given
//! centre lands on the image's centre. Points outside the volume's box give NaN. A thick slab
//! reduces samples along the normal (every half smallest spacing, both faces included) by
//! maximum, minimum or mean.

use rayon::prelude::*;

use crate::error::{invalid, Result};
use crate::integrate::ProjectionKind;
use crate::math::{self, V3};
use crate::sampler::{Filter, Sampler};
use crate::volume::{Volume, Voxel};

/// Where a slice lies and how finely it is sampled.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SliceGrid {
    pub centre: V3,
    /// Unit vector along image columns (rightward).
    pub u: V3,
    /// Unit vector along image rows (downward), orthogonal to `u`.
    pub v: V3,
    pub width: usize,
    pub height: usize,
    /// Pixel size along `u` and `v`, mm.
    pub du: f64,
    pub dv: f64,
}

impl SliceGrid {
    pub fn normal(&self) -> V3 {
        math::normalize(math::cross(self.u, self.v))
    }

    /// World position of pixel (i, j) (column, row).
    #[inline]
    pub fn point(&self, i: usize, j: usize) -> V3 {
        let a = (i as f64 - (self.width as f64 - 1.0) / 2.0) * self.du;
        let b = (j as f64 - (self.height as f64 - 1.0) / 2.0) * self.dv;
        math::add(self.centre, math::add(math::scale(self.u, a), math::scale(self.v, b)))
    }

    fn validate(&self) -> Result<()> {
        if self.width == 0 || self.height == 0 || self.width.saturating_mul(self.height) > 1 << 28 {
            return invalid(format!(
                "slice size must be between 1×1 and 2²⁸ pixels, got {}×{}",
                self.width, self.height
            ));
        }
        if !(self.du > 0.0 && self.dv > 0.0 && self.du.is_finite() && self.dv.is_finite()) {
            return invalid(format!("slice pixel spacing must be positive, got {} × {}", self.du, self.dv));
        }
        let (nu, nv) = (math::norm(self.u), math::norm(self.v));
        if (nu - 1.0).abs() > 1e-6 || (nv - 1.0).abs() > 1e-6 || math::dot(self.u, self.v).abs() > 1e-6 {
            return invalid("slice axes u and v must be orthonormal");
        }
        if self.centre.iter().any(|x| !x.is_finite()) {
            return invalid(format!("slice centre must be finite, got {:?}", self.centre));
        }
        Ok(())
    }
}

/// True when continuous index `q` lies in the box spanned by the voxel centres (with a
/// rounding allowance), or within half a voxel of a single-voxel axis.
#[inline]
fn inside(q: V3, n: [usize; 3]) -> bool {
    (0..3).all(|k| {
        let (lo, hi) = if n[k] == 1 { (-0.5, 0.5) } else { (0.0, (n[k] - 1) as f64) };
        q[k] >= lo - 1e-6 && q[k] <= hi + 1e-6
    })
}

/// The most samples a slab takes per pixel (a mistaken thickness fails fast, not for hours).
pub const MAX_SLAB_LAYERS: f64 = 1e6;

/// Resamples `volume` on `grid`. `thickness` (mm, 0 for a thin slice) with `kind` makes a slab.
/// Returns row-major values (`height × width`, NaN outside the volume).
pub fn slice<T: Voxel>(
    volume: &Volume<'_, T>,
    grid: &SliceGrid,
    filter: Filter,
    thickness: f64,
    kind: ProjectionKind,
) -> Result<Vec<f32>> {
    grid.validate()?;
    if !(thickness >= 0.0 && thickness.is_finite()) {
        return invalid(format!("slab thickness must be ≥ 0 mm, got {thickness}"));
    }
    let g = volume.geometry();
    let n = g.dims;
    let s = Sampler::new(volume, filter);
    let normal = grid.normal();
    let step = 0.5 * g.min_spacing();
    // (a slab thicker than the volume's diagonal holds nothing more: its layers outside the
    // box sample nothing; and the layers are counted before anything is allocated)
    let b = g.world_bounds();
    let diag = ((b[1] - b[0]).powi(2) + (b[3] - b[2]).powi(2) + (b[5] - b[4]).powi(2)).sqrt();
    let thickness = thickness.min(2.0 * diag + 2.0 * step);
    let n_layers = if thickness > 0.0 { (thickness / step).ceil() + 1.0 } else { 1.0 };
    if !(n_layers <= MAX_SLAB_LAYERS) {
        return invalid(format!(
            "a slab {thickness} mm thick would take {n_layers:.0} samples per pixel at this volume's \
             spacing (limit {MAX_SLAB_LAYERS:.0}); pass a thinner slab"
        ));
    }
    let layers = n_layers as usize;
    let offsets: Vec<f64> = (0..layers)
        .map(
            |k| if layers == 1 { 0.0 } else { -thickness / 2.0 + thickness * k as f64 / (layers - 1) as f64 },
        )
        .collect();
    let mut out = vec![f32::NAN; grid.width * grid.height];
    out.par_chunks_mut(grid.width).enumerate().for_each(|(j, row)| {
        for (i, px) in row.iter_mut().enumerate() {
            let p = grid.point(i, j);
            let (mut acc, mut count) = (
                match kind {
                    ProjectionKind::Max => f32::NEG_INFINITY,
                    ProjectionKind::Min => f32::INFINITY,
                    ProjectionKind::Average => 0.0,
                },
                0usize,
            );
            for &o in &offsets {
                let q = g.world_to_index(math::add(p, math::scale(normal, o)));
                if !inside(q, n) {
                    continue;
                }
                let x = s.sample([q[0] as f32, q[1] as f32, q[2] as f32]);
                if x.is_nan() {
                    continue;
                }
                count += 1;
                match kind {
                    ProjectionKind::Max => acc = acc.max(x),
                    ProjectionKind::Min => acc = acc.min(x),
                    ProjectionKind::Average => acc += x,
                }
            }
            if count > 0 {
                *px = if kind == ProjectionKind::Average { acc / count as f32 } else { acc };
            }
        }
    });
    Ok(out)
}

/// Samples the volume at world points (NaN outside the box).
pub fn sample_points<T: Voxel>(volume: &Volume<'_, T>, points: &[V3], filter: Filter) -> Vec<f32> {
    let g = volume.geometry();
    let s = Sampler::new(volume, filter);
    points
        .par_iter()
        .map(|&p| {
            let q = g.world_to_index(p);
            if inside(q, g.dims) {
                s.sample([q[0] as f32, q[1] as f32, q[2] as f32])
            } else {
                f32::NAN
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::volume::Geometry;

    #[test]
    fn a_slab_thicker_than_the_volume_is_the_whole_volume_and_never_a_huge_allocation() {
        let g = Geometry::new([6, 5, 4], [1.0, 1.0, 2.0], [0.0; 3], math::IDENTITY).unwrap();
        let v = Volume::from_fn(g.clone(), |x, y, z| (x * y + 3 * z) as u8);
        let grid = SliceGrid {
            centre: g.index_to_world([2.5, 2.0, 1.5]),
            u: [1.0, 0.0, 0.0],
            v: [0.0, 1.0, 0.0],
            width: 6,
            height: 5,
            du: 1.0,
            dv: 1.0,
        };
        let whole = slice(&v, &grid, Filter::Nearest, 40.0, ProjectionKind::Max).unwrap();
        // (the MIP through every voxel of the column: x·y + 3·3)
        for j in 0..5 {
            for i in 0..6 {
                assert_eq!(whole[j * 6 + i], (i * j + 9) as f32);
            }
        }
        for t in [1e9, 1e300] {
            assert_eq!(slice(&v, &grid, Filter::Nearest, t, ProjectionKind::Max).unwrap(), whole);
        }
        // a spacing so fine that even the volume's depth takes too many samples: refused
        let tiny = Geometry::new([6, 5, 4], [1e-9, 1.0, 1.0], [0.0; 3], math::IDENTITY).unwrap();
        let v = Volume::from_fn(tiny, |x, _, _| x as u8);
        let e = slice(&v, &grid, Filter::Nearest, 1e9, ProjectionKind::Max).unwrap_err().to_string();
        assert!(e.contains("samples per pixel") && e.contains("thinner slab"), "{e}");
    }

    #[test]
    fn axis_aligned_nearest_slice_is_the_array_slice() {
        let g = Geometry::new([5, 4, 3], [0.5, 2.0, 1.5], [1.0, 2.0, 3.0], math::IDENTITY).unwrap();
        let v = Volume::from_fn(g.clone(), |x, y, z| (x + 10 * y + 100 * z) as u16);
        let centre = g.index_to_world([2.0, 1.5, 2.0]);
        let grid = SliceGrid {
            centre,
            u: [1.0, 0.0, 0.0],
            v: [0.0, 1.0, 0.0],
            width: 5,
            height: 4,
            du: 0.5,
            dv: 2.0,
        };
        let out = slice(&v, &grid, Filter::Nearest, 0.0, ProjectionKind::Max).unwrap();
        for j in 0..4 {
            for i in 0..5 {
                assert_eq!(out[j * 5 + i], (i + 10 * j + 200) as f32);
            }
        }
    }

    #[test]
    fn oblique_slice_of_a_ramp_and_nan_outside() {
        let d = math::rotation([0.2, 1.0, 0.4], 0.6);
        let g = Geometry::new([20, 18, 16], [1.0, 0.8, 1.2], [0.0; 3], d).unwrap();
        let gg = g.clone();
        let a = [0.3, -0.7, 1.1];
        let v = Volume::from_fn(g.clone(), move |x, y, z| {
            math::dot(a, gg.index_to_world([x as f64, y as f64, z as f64])) as f32
        });
        let centre = g.index_to_world([9.5, 8.5, 7.5]);
        let u = math::normalize([1.0, 1.0, 0.0]);
        let w = math::normalize(math::cross([0.0, 0.3, 1.0], u));
        let grid = SliceGrid { centre, u, v: w, width: 31, height: 29, du: 0.7, dv: 0.9 };
        let out = slice(&v, &grid, Filter::Trilinear, 0.0, ProjectionKind::Max).unwrap();
        let (mut inside_n, mut outside_n) = (0, 0);
        for j in 0..29 {
            for i in 0..31 {
                let x = out[j * 31 + i];
                if x.is_nan() {
                    outside_n += 1;
                    assert!(!inside(g.world_to_index(grid.point(i, j)), g.dims));
                } else {
                    inside_n += 1;
                    assert!((x as f64 - math::dot(a, grid.point(i, j))).abs() < 1e-4);
                }
            }
        }
        assert!(inside_n > 100 && outside_n > 0);
    }

    #[test]
    fn thick_slabs() {
        let g = Geometry::unit([6, 6, 21]);
        let v = Volume::from_fn(g.clone(), |_, _, z| z as f32);
        let grid = SliceGrid {
            centre: [2.5, 2.5, 10.0],
            u: [1.0, 0.0, 0.0],
            v: [0.0, 1.0, 0.0],
            width: 2,
            height: 2,
            du: 1.0,
            dv: 1.0,
        };
        let mx = slice(&v, &grid, Filter::Trilinear, 4.0, ProjectionKind::Max).unwrap();
        let mn = slice(&v, &grid, Filter::Trilinear, 4.0, ProjectionKind::Min).unwrap();
        let av = slice(&v, &grid, Filter::Trilinear, 4.0, ProjectionKind::Average).unwrap();
        assert!((mx[0] - 12.0).abs() < 1e-5 && (mn[0] - 8.0).abs() < 1e-5 && (av[0] - 10.0).abs() < 1e-5);
        assert!(slice(&v, &grid, Filter::Trilinear, -1.0, ProjectionKind::Max).is_err());
    }
}
