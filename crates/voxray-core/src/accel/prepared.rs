//! What a volume's renders share: built once on first use, kept across frames.
//!
//! An interactive viewer renders the same volume many times with a new camera or transfer
//! function; the min–max grids, the value range and the gradient cache depend on the voxels
//! only, so rebuilding them per frame would cost more than the frame (the ankle CT's grid
//! scans 39 M voxels). Reclassifying a grid for a new transfer function is one range test per
//! macrocell: milliseconds.
//!
//! `Prepared` holds no reference to the voxels. It remembers a fingerprint of the volume it
//! was built from (shape, voxel type and a hash of 4096 voxels spread over the grid) and
//! starts afresh when handed a volume that does not match, so a stale structure is never used
//! for a changed shape and rarely survives an edit in place; callers that edit voxels in place
//! should still call [`Prepared::clear`] (VTK's `Modified()`), since the hash is a sample.

use std::sync::{Arc, Mutex, OnceLock};

use super::MacroGrid;
use crate::gradient::{GradientCache, GradientScheme};
use crate::sampler::Filter;
use crate::volume::{Volume, Voxel};

#[derive(Default)]
struct Built {
    fingerprint: Option<(Vec<usize>, &'static str, u64)>,
    /// One grid per stencil (nearest and trilinear read the same voxels; the cubic filters
    /// one more on each side, and Catmull–Rom overshoots).
    grids: [OnceLock<Arc<MacroGrid>>; 3],
    range: OnceLock<(Option<(f64, f64)>, usize)>,
    gradients: Mutex<Vec<(GradientScheme, Arc<GradientCache>)>>,
}

/// Per-volume acceleration structures, built lazily and shared by every render of it.
#[derive(Default)]
pub struct Prepared {
    built: Mutex<Arc<Built>>,
}

fn filter_slot(f: Filter) -> usize {
    match f {
        Filter::Nearest | Filter::Trilinear => 0,
        Filter::CatmullRom => 1,
        Filter::BSpline => 2,
    }
}

fn fingerprint<T: Voxel>(v: &Volume<'_, T>) -> (Vec<usize>, &'static str, u64) {
    let d = v.data();
    let mut h = 0xcbf2_9ce4_8422_2325u64; // FNV-1a over a spread of voxels
    let n = d.len();
    let samples = n.min(4096);
    for i in 0..samples {
        let x = d[(i as u128 * n as u128 / samples as u128) as usize].to_f64().to_bits();
        h = (h ^ x).wrapping_mul(0x0100_0000_01b3);
    }
    (v.dims().to_vec(), T::NAME, h)
}

impl Prepared {
    pub fn new() -> Self {
        Self::default()
    }

    /// Forgets everything built (after the voxels changed in place).
    pub fn clear(&self) {
        *self.built.lock().expect("not poisoned") = Arc::new(Built::default());
    }

    /// The structures for this volume, started afresh if it is not the one they were built for.
    fn built<T: Voxel>(&self, v: &Volume<'_, T>) -> Arc<Built> {
        let fp = fingerprint(v);
        let mut b = self.built.lock().expect("not poisoned");
        if b.fingerprint.as_ref() != Some(&fp) {
            *b = Arc::new(Built { fingerprint: Some(fp), ..Built::default() });
        }
        b.clone()
    }

    /// The min–max macrocell grid for `filter`.
    pub fn grid<T: Voxel>(&self, v: &Volume<'_, T>, filter: Filter) -> Arc<MacroGrid> {
        let b = self.built(v);
        b.grids[filter_slot(filter)].get_or_init(|| Arc::new(MacroGrid::build(v, filter))).clone()
    }

    /// The finite value range and the number of NaN voxels (see [`Volume::value_range`]).
    pub fn value_range<T: Voxel>(&self, v: &Volume<'_, T>) -> (Option<(f64, f64)>, usize) {
        *self.built(v).range.get_or_init(|| v.value_range())
    }

    /// The precomputed gradient for `scheme`.
    pub fn gradient<T: Voxel>(&self, v: &Volume<'_, T>, scheme: GradientScheme) -> Arc<GradientCache> {
        let b = self.built(v);
        let mut g = b.gradients.lock().expect("not poisoned");
        if let Some((_, c)) = g.iter().find(|(s, _)| *s == scheme) {
            return c.clone();
        }
        let c = Arc::new(GradientCache::build(v, scheme));
        g.push((scheme, c.clone()));
        c
    }

    /// Bytes held now: `(acceleration structures, gradient caches)`.
    pub fn nbytes(&self) -> (usize, usize) {
        let b = self.built.lock().expect("not poisoned").clone();
        let grids = b.grids.iter().filter_map(|g| g.get()).map(|g| g.nbytes()).sum();
        let grads = b.gradients.lock().expect("not poisoned").iter().map(|(_, c)| c.nbytes()).sum();
        (grids, grads)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::volume::Geometry;

    #[test]
    fn structures_are_kept_for_the_same_volume_and_rebuilt_for_another() {
        let g = Geometry::unit([20, 10, 10]);
        let a = Volume::from_fn(g.clone(), |x, _, _| x as u8);
        let p = Prepared::new();
        let g1 = p.grid(&a, Filter::Trilinear);
        assert!(Arc::ptr_eq(&g1, &p.grid(&a, Filter::Trilinear)));
        assert_eq!(p.value_range(&a).0, Some((0.0, 19.0)));
        let b = Volume::from_fn(g, |x, _, _| 2 * x as u8);
        assert_eq!(p.value_range(&b).0, Some((0.0, 38.0)));
        assert!(!Arc::ptr_eq(&g1, &p.grid(&b, Filter::Trilinear)));
        let c = p.grid(&b, Filter::Trilinear);
        p.clear();
        assert!(!Arc::ptr_eq(&c, &p.grid(&b, Filter::Trilinear)));
        assert!(p.nbytes().0 > 0);
    }
}
