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

use std::any::{Any, TypeId};
use std::sync::{Arc, Mutex, OnceLock};

use super::{EmptySpace, MacroGrid};
use crate::classify::{Classification, Classifier, OpticalTable, PreIntegral, PreTable};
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
    /// The last few DVR classifications, the most recent first (see [`KEPT`]).
    classified: Mutex<Vec<(Kept, Arc<Classified>)>>,
}

/// What a DVR classification was made from: the transfer functions, pre- or
/// post-classification, the step (its opacities are corrected for it), the grid's stencil
/// (`None`: no grid, no skipping) and the sample range the tables span.
///
/// The classifier is borrowed: a frame compares it with the kept one's and copies it only
/// when that differs (a 2D transfer function's table is about a megabyte).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClassifiedKey<'a> {
    pub classifier: &'a Classifier,
    pub classification: Classification,
    pub step: f32,
    pub filter: Option<Filter>,
    pub range: Option<(f32, f32)>,
}

/// A [`ClassifiedKey`] kept beside its classification: the classifier copied.
#[derive(Debug)]
struct Kept {
    classifier: Classifier,
    classification: Classification,
    step: f32,
    filter: Option<Filter>,
    range: Option<(f32, f32)>,
}

impl Kept {
    fn of(k: &ClassifiedKey<'_>) -> Self {
        let ClassifiedKey { classifier, classification, step, filter, range } = *k;
        Kept { classifier: classifier.clone(), classification, step, filter, range }
    }

    fn matches(&self, k: &ClassifiedKey<'_>) -> bool {
        // (the classifier last: a 2D transfer function's table is about a megabyte, and the
        // kept classifications of a progressive render differ in their steps)
        self.step == k.step
            && self.classification == k.classification
            && self.filter == k.filter
            && self.range == k.range
            && self.classifier == *k.classifier
    }
}

/// A transfer function applied to one volume for one step: the tabulated optics (for post-
/// or pre-classification), one "nothing to see" flag per macrocell and the leap distances
/// made from them.
///
/// An orbit or a zoom renders frame after frame with the same transfer function, and making
/// these (4096 evaluations of the transfer functions, a range test per macrocell, and the
/// one-sided distances that the first rays of an octant wait for) is a noticeable part of a
/// frame. So the last few are kept ([`KEPT`]), and one is made
/// only when the transfer function, the step or the filter is new: dragging a
/// transfer-function point still reclassifies every frame, in milliseconds, but a progressive
/// render's levels (each its own step) no longer make theirs anew every frame.
#[derive(Debug)]
pub struct Classified {
    pub table: Option<OpticalTable>,
    pub pre_table: Option<PreTable>,
    pub integral: Option<PreIntegral>,
    pub flags: Option<Vec<bool>>,
    pub empty: Option<EmptySpace>,
    /// What integrators derive from this classification and more, kept with it (single
    /// scattering's light volumes, by the light's direction and the cuts).
    pub derived: Derived,
}

/// Structures made from a classification and a key, at most [`DERIVED`] of them, the least
/// recently used dropped first. Typed by the integrator that makes them (`Any`, the type part
/// of the key), so that this cache does not depend on the integrators.
#[derive(Default)]
pub struct Derived {
    kept: Mutex<Vec<DerivedEntry>>,
}

type DerivedEntry = ((TypeId, Vec<u64>), Arc<dyn Any + Send + Sync>);

/// How many derived structures a classification keeps (a light volume is at most 1 MiB).
pub const DERIVED: usize = 4;

impl Derived {
    /// The structure kept for `key`, else `make`'s.
    pub fn get_or<V: Any + Send + Sync>(&self, key: Vec<u64>, make: impl FnOnce() -> V) -> Arc<V> {
        let key = (TypeId::of::<V>(), key);
        let make = || Arc::new(make()) as Arc<dyn Any + Send + Sync>;
        let v = most_recent(&self.kept, |k| *k == key, || key.clone(), make, DERIVED);
        v.downcast::<V>().expect("keyed by its type")
    }
}

impl std::fmt::Debug for Derived {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Derived({} kept)", self.kept.lock().expect("not poisoned").len())
    }
}

/// The entry of a most-recently-used `list` whose key `matches` (it moves first), else one
/// made by `make` and kept first under `key()`, the least recently used beyond `cap` dropped.
/// Made without the lock held: `make` runs parallel loops, and a rayon worker that took up
/// another render of this volume while waiting in them must not find the lock taken by
/// itself; two renders that miss at once each make one, the last kept.
fn most_recent<K, V: ?Sized>(
    list: &Mutex<Vec<(K, Arc<V>)>>,
    matches: impl Fn(&K) -> bool,
    key: impl FnOnce() -> K,
    make: impl FnOnce() -> Arc<V>,
    cap: usize,
) -> Arc<V> {
    {
        let mut kept = list.lock().expect("not poisoned");
        if let Some(i) = kept.iter().position(|(k, _)| matches(k)) {
            let e = kept.remove(i);
            let v = e.1.clone();
            kept.insert(0, e);
            return v;
        }
    }
    let v = make();
    let mut kept = list.lock().expect("not poisoned");
    kept.retain(|(k, _)| !matches(k));
    kept.insert(0, (key(), v.clone()));
    kept.truncate(cap);
    v
}

impl Classified {
    /// Bytes of the per-macrocell structures: the flags and the leap distances made so far
    /// (a few bytes per 8³ voxels).
    pub fn cell_nbytes(&self) -> usize {
        self.flags.as_ref().map_or(0, |f| f.len()) + self.empty.as_ref().map_or(0, |e| e.nbytes())
    }
}

/// How many DVR classifications a volume keeps, the least recently used dropped first:
/// enough for `render_progressive`'s three levels (each its own step) and one more. Each
/// holds a 144 KiB table and a few bytes per macrocell.
pub const KEPT: usize = 4;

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
        // (in u64 unless that could overflow: a 128-bit division is a library call)
        let at = match (i as u64).checked_mul(n as u64) {
            Some(p) => (p / samples as u64) as usize,
            None => (i as u128 * n as u128 / samples as u128) as usize,
        };
        let x = d[at].to_f64().to_bits();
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

    /// This volume's structures with its fingerprint checked once, for a caller that asks for
    /// several (a render asks for three to five: each of the methods below checks it again,
    /// and the check's 4096 reads spread over the volume miss the caches and the TLB).
    pub fn of<'v, 'a, T: Voxel>(&self, v: &'v Volume<'a, T>) -> PreparedVolume<'v, 'a, T> {
        PreparedVolume { built: self.built(v), v }
    }

    /// The min–max macrocell grid for `filter`.
    pub fn grid<T: Voxel>(&self, v: &Volume<'_, T>, filter: Filter) -> Arc<MacroGrid> {
        self.of(v).grid(filter)
    }

    /// The finite value range and the number of NaN voxels (see [`Volume::value_range`]).
    pub fn value_range<T: Voxel>(&self, v: &Volume<'_, T>) -> (Option<(f64, f64)>, usize) {
        self.of(v).value_range()
    }

    /// The precomputed gradient for `scheme`.
    pub fn gradient<T: Voxel>(&self, v: &Volume<'_, T>, scheme: GradientScheme) -> Arc<GradientCache> {
        self.of(v).gradient(scheme)
    }

    /// The DVR classification for `key`: the one kept if it was made for the same key, else
    /// `make`'s, which is kept in its place.
    pub fn classified<T: Voxel>(
        &self,
        v: &Volume<'_, T>,
        key: ClassifiedKey<'_>,
        make: impl FnOnce() -> Classified,
    ) -> Arc<Classified> {
        self.of(v).classified(key, make)
    }

    /// Bytes of the kept transfer-function tables (each 144 KiB whatever the volume, 80 KiB for
    /// pre-classification; 0 where none is kept). Not counted by [`nbytes`](Self::nbytes):
    /// they are the transfer functions', not the volume's, and do not grow with the voxels.
    pub fn table_nbytes(&self) -> usize {
        let b = self.built.lock().expect("not poisoned").clone();
        let kept = b.classified.lock().expect("not poisoned");
        kept.iter()
            .map(|(_, c)| {
                c.table.as_ref().map_or(0, |t| t.nbytes())
                    + c.pre_table.as_ref().map_or(0, |t| t.nbytes())
                    + c.integral.as_ref().map_or(0, |t| t.nbytes())
            })
            .sum()
    }

    /// Bytes held now: `(acceleration structures, gradient caches)`; the acceleration
    /// structures are the min–max grids, the projection ladders and the kept classifications'
    /// flags and leap distances.
    pub fn nbytes(&self) -> (usize, usize) {
        let b = self.built.lock().expect("not poisoned").clone();
        let grids = b.grids.iter().filter_map(|g| g.get()).map(|g| g.nbytes()).sum::<usize>()
            + b.classified.lock().expect("not poisoned").iter().map(|(_, c)| c.cell_nbytes()).sum::<usize>();
        let grads = b.gradients.lock().expect("not poisoned").iter().map(|(_, c)| c.nbytes()).sum();
        (grids, grads)
    }
}

/// One volume's structures in a [`Prepared`], its fingerprint checked when this was made
/// ([`Prepared::of`]); the volume is borrowed, so it cannot change meanwhile.
pub struct PreparedVolume<'v, 'a, T: Voxel> {
    built: Arc<Built>,
    v: &'v Volume<'a, T>,
}

impl<T: Voxel> PreparedVolume<'_, '_, T> {
    /// The min–max macrocell grid for `filter`.
    pub fn grid(&self, filter: Filter) -> Arc<MacroGrid> {
        let v = self.v;
        self.built.grids[filter_slot(filter)].get_or_init(|| Arc::new(MacroGrid::build(v, filter))).clone()
    }

    /// The finite value range and the number of NaN voxels (see [`Volume::value_range`]).
    pub fn value_range(&self) -> (Option<(f64, f64)>, usize) {
        *self.built.range.get_or_init(|| self.v.value_range())
    }

    /// The precomputed gradient for `scheme`.
    pub fn gradient(&self, scheme: GradientScheme) -> Arc<GradientCache> {
        let b = &self.built;
        let kept = |g: &[(GradientScheme, Arc<GradientCache>)]| {
            g.iter().find(|(s, _)| *s == scheme).map(|(_, c)| c.clone())
        };
        if let Some(c) = kept(&b.gradients.lock().expect("not poisoned")) {
            return c;
        }
        // (built without the lock held, as `classified` makes its classification)
        let c = Arc::new(GradientCache::build(self.v, scheme));
        let mut g = b.gradients.lock().expect("not poisoned");
        if let Some(first) = kept(&g) {
            return first; // (another render built it meanwhile: keep one)
        }
        g.push((scheme, c.clone()));
        c
    }

    /// The DVR classification for `key`: one kept if it was made for the same key (it becomes
    /// the most recent), else `make`'s, which is kept first, the least recently used of
    /// [`KEPT`] dropped.
    pub fn classified(&self, key: ClassifiedKey<'_>, make: impl FnOnce() -> Classified) -> Arc<Classified> {
        let make = || Arc::new(make());
        most_recent(&self.built.classified, |k| k.matches(&key), || Kept::of(&key), make, KEPT)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::classify::TransferFunction;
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

    #[test]
    fn the_last_few_classifications_are_kept_the_least_recently_used_dropped() {
        // a progressive render's levels (one step each) alternate; each level's classification
        // must be found again, and the one used longest ago make way for a new one
        fn key(classifier: &Classifier, step: f32) -> ClassifiedKey<'_> {
            ClassifiedKey {
                classifier,
                classification: Classification::Post,
                step,
                filter: Some(Filter::Trilinear),
                range: Some((0.0, 11.0)),
            }
        }
        let v = Volume::from_fn(Geometry::unit([12, 10, 9]), |x, _, _| x as u8);
        let p = Prepared::new();
        let cls = |lo: f32| {
            let tf = TransferFunction::new(vec![(0.0, [1.0; 3])], vec![(lo, 0.0), (9.0, 0.5)]).unwrap();
            Classifier::new(vec![tf], 1.0).unwrap()
        };
        let (one, other) = (cls(2.0), cls(0.0));
        let made = std::cell::Cell::new(0);
        let get = |k: ClassifiedKey<'_>| {
            p.classified(&v, k, || {
                made.set(made.get() + 1);
                Classified {
                    table: None,
                    pre_table: None,
                    integral: None,
                    flags: None,
                    empty: None,
                    derived: Default::default(),
                }
            })
        };
        let (a, b, c) = (get(key(&one, 4.0)), get(key(&one, 2.0)), get(key(&one, 1.0)));
        for _ in 0..3 {
            assert!(Arc::ptr_eq(&a, &get(key(&one, 4.0))));
            assert!(Arc::ptr_eq(&b, &get(key(&one, 2.0))));
            assert!(Arc::ptr_eq(&c, &get(key(&one, 1.0))));
        }
        assert_eq!(made.get(), 3);
        // two new steps: the fourth fits, the fifth drops the least recently used (4.0)
        get(key(&one, 0.5));
        get(key(&one, 0.25));
        assert_eq!(made.get(), 5);
        assert!(Arc::ptr_eq(&b, &get(key(&one, 2.0))) && Arc::ptr_eq(&c, &get(key(&one, 1.0))));
        assert_eq!(made.get(), 5);
        assert!(!Arc::ptr_eq(&a, &get(key(&one, 4.0))));
        assert_eq!(made.get(), 6);
        // another transfer function is another classification
        assert!(!Arc::ptr_eq(&c, &get(key(&other, 1.0))));
        assert_eq!(made.get(), 7);
        assert_eq!(p.built.lock().unwrap().classified.lock().unwrap().len(), KEPT);
    }
}
