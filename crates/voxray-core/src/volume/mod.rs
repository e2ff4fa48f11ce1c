//! The volume model: a regular grid of scalars kept in its native type, and its geometry.
//!
//! The grid is stored x fastest, then y, then z (numpy `[z, y, x]`, as on disk). Geometry
//! follows DICOM/ITK: `world = origin + direction · (index ⊙ spacing)` in millimetres, in the
//! LPS patient frame. The direction matrix holds the world direction of each index axis in its
//! columns and must be orthonormal, so lengths measured in the volume's local frame
//! (`directionᵀ · (world − origin)`) are world lengths.

use std::borrow::Cow;

use crate::error::{invalid, Result};
use crate::math::{self, M3, V3};

mod voxel;
pub use voxel::Voxel;

/// Where a grid sits in the world.
#[derive(Debug, Clone, PartialEq)]
pub struct Geometry {
    /// Number of voxels along x, y, z.
    pub dims: [usize; 3],
    /// Voxel spacing along x, y, z in millimetres (all > 0).
    pub spacing: V3,
    /// World position of voxel (0, 0, 0)'s centre.
    pub origin: V3,
    /// Row-major 3×3; column k is the world direction of index axis k.
    pub direction: M3,
}

impl Geometry {
    /// Checks the invariants that every integrator relies on.
    pub fn new(dims: [usize; 3], spacing: V3, origin: V3, direction: M3) -> Result<Self> {
        if dims.contains(&0) {
            return invalid(format!("volume dims must all be at least 1, got {dims:?}"));
        }
        if spacing.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
            return invalid(format!("spacing must be finite and positive, got {spacing:?}"));
        }
        if origin.iter().any(|o| !o.is_finite()) {
            return invalid(format!("origin must be finite, got {origin:?}"));
        }
        let err = math::orthonormality_error(&direction);
        if !(err < 1e-4) {
            return invalid(format!(
                "direction matrix must be orthonormal (|DᵀD − I| = {err:.3e}), got {direction:?}"
            ));
        }
        Ok(Geometry { dims, spacing, origin, direction })
    }

    /// An axis-aligned geometry with unit spacing at the origin.
    pub fn unit(dims: [usize; 3]) -> Self {
        Geometry { dims, spacing: [1.0; 3], origin: [0.0; 3], direction: math::IDENTITY }
    }

    pub fn voxel_count(&self) -> usize {
        self.dims.iter().product()
    }

    /// Continuous index → world.
    pub fn index_to_world(&self, i: V3) -> V3 {
        let l = [i[0] * self.spacing[0], i[1] * self.spacing[1], i[2] * self.spacing[2]];
        math::add(self.origin, math::mat_vec(&self.direction, l))
    }

    /// World → continuous index.
    pub fn world_to_index(&self, w: V3) -> V3 {
        let l = self.world_to_local(w);
        [l[0] / self.spacing[0], l[1] / self.spacing[1], l[2] / self.spacing[2]]
    }

    /// World → local millimetres along the volume's own axes (index ⊙ spacing).
    pub fn world_to_local(&self, w: V3) -> V3 {
        math::mat_t_vec(&self.direction, math::sub(w, self.origin))
    }

    /// World direction → local direction (lengths are kept: the direction is orthonormal).
    pub fn world_dir_to_local(&self, d: V3) -> V3 {
        math::mat_t_vec(&self.direction, d)
    }

    /// World direction → index units (per mm of the world direction).
    pub fn world_dir_to_index(&self, d: V3) -> V3 {
        let l = self.world_dir_to_local(d);
        [l[0] / self.spacing[0], l[1] / self.spacing[1], l[2] / self.spacing[2]]
    }

    /// The box the volume occupies in its local frame: `[lo, hi]` per axis.
    ///
    /// It spans the voxel centres, `0 … (n − 1)·spacing`, as VTK's image bounds do: outside it
    /// there is no data to interpolate between. An axis with a single voxel gets half a voxel
    /// on each side, so that a single slice still has a thickness.
    pub fn local_box(&self) -> (V3, V3) {
        let mut lo = [0.0; 3];
        let mut hi = [0.0; 3];
        for k in 0..3 {
            if self.dims[k] == 1 {
                lo[k] = -0.5 * self.spacing[k];
                hi[k] = 0.5 * self.spacing[k];
            } else {
                hi[k] = (self.dims[k] - 1) as f64 * self.spacing[k];
            }
        }
        (lo, hi)
    }

    /// The eight world-space corners of the local box.
    pub fn world_corners(&self) -> [V3; 8] {
        let (lo, hi) = self.local_box();
        let mut out = [[0.0; 3]; 8];
        for (c, corner) in out.iter_mut().enumerate() {
            let l = [
                if c & 1 == 0 { lo[0] } else { hi[0] },
                if c & 2 == 0 { lo[1] } else { hi[1] },
                if c & 4 == 0 { lo[2] } else { hi[2] },
            ];
            *corner = math::add(self.origin, math::mat_vec(&self.direction, l));
        }
        out
    }

    /// Axis-aligned world bounds `[xmin, xmax, ymin, ymax, zmin, zmax]` (as VTK's GetBounds).
    pub fn world_bounds(&self) -> [f64; 6] {
        let mut b = [
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        for c in self.world_corners() {
            for k in 0..3 {
                b[2 * k] = b[2 * k].min(c[k]);
                b[2 * k + 1] = b[2 * k + 1].max(c[k]);
            }
        }
        b
    }

    pub fn min_spacing(&self) -> f64 {
        self.spacing.iter().cloned().fold(f64::INFINITY, f64::min)
    }
}

/// What the values mean: the data unit (HU, say), the modality and a description. The engine
/// never interprets these; they travel with the data.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Metadata {
    pub unit: String,
    pub modality: String,
    pub description: String,
}

/// A grid of voxels of type `T` and its geometry. The data is borrowed when it comes from
/// numpy (no copy) and owned when the engine makes it.
#[derive(Debug, Clone)]
pub struct Volume<'a, T: Voxel> {
    data: Cow<'a, [T]>,
    geometry: Geometry,
    metadata: Metadata,
}

impl<'a, T: Voxel> Volume<'a, T> {
    /// Wraps `data` (x fastest) without copying. Fails when its length is not the voxel count.
    pub fn new(data: impl Into<Cow<'a, [T]>>, geometry: Geometry) -> Result<Self> {
        let data = data.into();
        if data.len() != geometry.voxel_count() {
            return invalid(format!(
                "volume data has {} voxels but dims {:?} need {}",
                data.len(),
                geometry.dims,
                geometry.voxel_count()
            ));
        }
        Ok(Volume { data, geometry, metadata: Metadata::default() })
    }

    /// The same volume with its unit, modality and description set.
    pub fn with_metadata(mut self, metadata: Metadata) -> Self {
        self.metadata = metadata;
        self
    }

    pub fn metadata(&self) -> &Metadata {
        &self.metadata
    }

    /// Builds a volume by evaluating `f(x, y, z)` at every voxel index.
    pub fn from_fn(geometry: Geometry, mut f: impl FnMut(usize, usize, usize) -> T) -> Self {
        let [nx, ny, nz] = geometry.dims;
        let mut data = Vec::with_capacity(nx * ny * nz);
        for z in 0..nz {
            for y in 0..ny {
                for x in 0..nx {
                    data.push(f(x, y, z));
                }
            }
        }
        Volume { data: Cow::Owned(data), geometry, metadata: Metadata::default() }
    }

    #[inline]
    pub fn geometry(&self) -> &Geometry {
        &self.geometry
    }

    #[inline]
    pub fn data(&self) -> &[T] {
        &self.data
    }

    #[inline]
    pub fn dims(&self) -> [usize; 3] {
        self.geometry.dims
    }

    /// The voxel at integer index `(x, y, z)`; panics when out of bounds.
    #[inline]
    pub fn get(&self, x: usize, y: usize, z: usize) -> T {
        let [nx, ny, _] = self.geometry.dims;
        self.data[(z * ny + y) * nx + x]
    }

    /// Bytes of voxel storage (the native type, no copies).
    pub fn nbytes(&self) -> usize {
        std::mem::size_of_val(self.data.as_ref())
    }

    /// Smallest and largest finite value; `None` when there is none. Also counts NaN voxels.
    pub fn value_range(&self) -> (Option<(f64, f64)>, usize) {
        let mut lo = f64::INFINITY;
        let mut hi = f64::NEG_INFINITY;
        let mut nans = 0usize;
        for &v in self.data.iter() {
            let x = v.to_f64();
            if x.is_nan() {
                nans += 1;
            } else if x.is_finite() {
                lo = lo.min(x);
                hi = hi.max(x);
            }
        }
        let r = if lo <= hi { Some((lo, hi)) } else { None };
        (r, nans)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn index_world_round_trip_with_rotation_and_anisotropy() {
        let d = math::rotation([1.0, 1.0, 0.3], 0.8);
        let g = Geometry::new([4, 5, 6], [0.5, 1.0, 3.0], [10.0, -4.0, 2.0], d).unwrap();
        let i = [1.5, 2.25, 4.0];
        let w = g.index_to_world(i);
        let back = g.world_to_index(w);
        for k in 0..3 {
            assert!((back[k] - i[k]).abs() < 1e-12);
        }
        // origin is the centre of voxel 0
        assert_eq!(g.index_to_world([0.0; 3]), [10.0, -4.0, 2.0]);
    }

    #[test]
    fn geometry_rejects_bad_input() {
        assert!(Geometry::new([0, 1, 1], [1.0; 3], [0.0; 3], math::IDENTITY).is_err());
        assert!(Geometry::new([1, 1, 1], [1.0, -1.0, 1.0], [0.0; 3], math::IDENTITY).is_err());
        let shear = [[1.0, 0.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        assert!(Geometry::new([1, 1, 1], [1.0; 3], [0.0; 3], shear).is_err());
    }

    #[test]
    fn volume_layout_is_x_fastest() {
        let g = Geometry::unit([3, 2, 2]);
        let v = Volume::from_fn(g, |x, y, z| (x + 10 * y + 100 * z) as u16);
        assert_eq!(v.data()[1], 1);
        assert_eq!(v.data()[3], 10);
        assert_eq!(v.data()[6], 100);
        assert_eq!(v.get(2, 1, 1), 112);
        assert_eq!(v.nbytes(), 12 * 2);
    }

    #[test]
    fn metadata_travels_with_the_data() {
        let m = Metadata { unit: "HU".into(), modality: "CT".into(), description: "ankle".into() };
        let v = Volume::new(vec![0i16; 8], Geometry::unit([2, 2, 2])).unwrap().with_metadata(m.clone());
        assert_eq!(v.metadata(), &m);
    }

    #[test]
    fn wrong_length_is_an_error() {
        let g = Geometry::unit([2, 2, 2]);
        assert!(Volume::<u8>::new(vec![0u8; 7], g).is_err());
    }

    #[test]
    fn range_skips_nan() {
        let g = Geometry::unit([2, 1, 1]);
        let v = Volume::new(vec![f32::NAN, 3.0], g).unwrap();
        assert_eq!(v.value_range(), (Some((3.0, 3.0)), 1));
    }
}
