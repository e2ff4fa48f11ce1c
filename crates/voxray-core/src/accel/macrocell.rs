//! The min–max macrocell grid.

use rayon::prelude::*;

use crate::classify::Classifier;
use crate::sampler::Filter;
use crate::volume::{Volume, Voxel};

/// Voxels per macrocell side. 8³ voxels per cell costs 8 bytes of min/max per 512 voxels
/// (0.016 bytes per voxel) and still skips the air around most scans.
pub const MACROCELL: usize = 8;

/// Value range of the voxels each macrocell's samples can read.
///
/// Cell `c` along an axis holds the samples whose cell origin `floor(q)` lies in
/// `[8c, 8c + 7]`; their stencils read voxels `8c − r … 8c + 8 + r`, with `r` = 0 for nearest
/// and trilinear and 1 for the cubic filters, so those voxels' min and max bound every sample.
#[derive(Debug, Clone)]
pub struct MacroGrid {
    cells: [usize; 3],
    min: Vec<f32>,
    max: Vec<f32>,
    /// Catmull–Rom overshoots its taps by up to (1.25³ − 1)/2 of their range.
    overshoot: f32,
}

impl MacroGrid {
    pub fn build<T: Voxel>(volume: &Volume<'_, T>, filter: Filter) -> Self {
        let n = volume.dims();
        let cells = [n[0].div_ceil(MACROCELL), n[1].div_ceil(MACROCELL), n[2].div_ceil(MACROCELL)];
        let r = match filter {
            Filter::Nearest | Filter::Trilinear => 0usize,
            Filter::CatmullRom | Filter::BSpline => 1,
        };
        let overshoot = if filter == Filter::CatmullRom { (1.25f32.powi(3) - 1.0) / 2.0 } else { 0.0 };
        let span = |c: usize, axis: usize| {
            let lo = (c * MACROCELL).saturating_sub(r);
            let hi = (c * MACROCELL + MACROCELL + r).min(n[axis] - 1);
            (lo, hi)
        };
        let per_slab: Vec<(Vec<f32>, Vec<f32>)> = (0..cells[2])
            .into_par_iter()
            .map(|cz| {
                let mut mn = vec![f32::INFINITY; cells[0] * cells[1]];
                let mut mx = vec![f32::NEG_INFINITY; cells[0] * cells[1]];
                let (z0, z1) = span(cz, 2);
                for cy in 0..cells[1] {
                    let (y0, y1) = span(cy, 1);
                    for cx in 0..cells[0] {
                        let (x0, x1) = span(cx, 0);
                        let (mut a, mut b) = (f32::INFINITY, f32::NEG_INFINITY);
                        for z in z0..=z1 {
                            for y in y0..=y1 {
                                let row = &volume.data()[(z * n[1] + y) * n[0]..][..n[0]];
                                for &v in &row[x0..=x1] {
                                    let v = v.to_f32();
                                    // NaN fails both comparisons: it never widens the range
                                    if v < a {
                                        a = v;
                                    }
                                    if v > b {
                                        b = v;
                                    }
                                }
                            }
                        }
                        mn[cy * cells[0] + cx] = a;
                        mx[cy * cells[0] + cx] = b;
                    }
                }
                (mn, mx)
            })
            .collect();
        let mut min = Vec::with_capacity(cells[0] * cells[1] * cells[2]);
        let mut max = Vec::with_capacity(min.capacity());
        for (a, b) in per_slab {
            min.extend(a);
            max.extend(b);
        }
        MacroGrid { cells, min, max, overshoot }
    }

    pub fn cells(&self) -> [usize; 3] {
        self.cells
    }

    /// Bytes this structure holds.
    pub fn nbytes(&self) -> usize {
        (self.min.len() + self.max.len()) * std::mem::size_of::<f32>()
    }

    /// The flat index of the macrocell holding sample position `q` (continuous voxel index).
    #[inline(always)]
    pub fn cell_of(&self, q: [f32; 3]) -> usize {
        let c = |t: f32, k: usize| ((t.max(0.0) as usize) / MACROCELL).min(self.cells[k] - 1);
        (c(q[2], 2) * self.cells[1] + c(q[1], 1)) * self.cells[0] + c(q[0], 0)
    }

    /// Where the ray `q0 + t·dq` (index space) leaves the region of the macrocell holding `q`,
    /// moving forward (`forward`) or backward along the ray. The clamped border cells extend to
    /// infinity, as `cell_of` does. Every sample strictly between `q` and that point lies in the
    /// same macrocell, which is what lets an integrator jump over an empty one.
    #[inline]
    pub fn leave_t(&self, q: [f32; 3], q0: [f32; 3], dq: [f32; 3], forward: bool) -> f32 {
        let mut t = if forward { f32::INFINITY } else { f32::NEG_INFINITY };
        for k in 0..3 {
            let c = ((q[k].max(0.0) as usize) / MACROCELL).min(self.cells[k] - 1);
            let lo = if c == 0 { f32::NEG_INFINITY } else { (c * MACROCELL) as f32 };
            let hi = if c + 1 == self.cells[k] { f32::INFINITY } else { ((c + 1) * MACROCELL) as f32 };
            if dq[k] == 0.0 {
                continue;
            }
            let towards = if (dq[k] > 0.0) == forward { hi } else { lo };
            if towards.is_infinite() {
                continue;
            }
            let tk = (towards - q0[k]) / dq[k];
            t = if forward { t.min(tk) } else { t.max(tk) };
        }
        t
    }

    /// The bound on the samples of cell `i`: `(lo, hi)`, with the filter's overshoot.
    #[inline(always)]
    pub fn range(&self, i: usize) -> (f32, f32) {
        let (a, b) = (self.min[i], self.max[i]);
        let o = self.overshoot * (b - a);
        (a - o, b + o)
    }

    /// One flag per macrocell: true where the classifier makes every sample transparent.
    /// Cheap enough (one range test per cell) to redo on every transfer-function change.
    pub fn classify(&self, classifier: &Classifier) -> Vec<bool> {
        (0..self.min.len())
            .map(|i| {
                let (a, b) = self.range(i);
                // a cell of NaN only (a > b) holds nothing to see
                a > b || classifier.is_transparent(a, b)
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::classify::TransferFunction;
    use crate::sampler::Sampler;
    use crate::volume::Geometry;

    #[test]
    fn ranges_bound_every_sample() {
        let g = Geometry::unit([19, 13, 10]);
        let v = Volume::from_fn(g, |x, y, z| ((x * 7 + y * 13 + z * 29) % 31) as f32 - 15.0);
        for f in [Filter::Nearest, Filter::Trilinear, Filter::CatmullRom, Filter::BSpline] {
            let m = MacroGrid::build(&v, f);
            let s = Sampler::new(&v, f);
            let mut seed = 1u32;
            for _ in 0..5000 {
                let mut r = || {
                    seed = seed.wrapping_mul(1664525).wrapping_add(1013904223);
                    (seed >> 8) as f32 / (1u32 << 24) as f32
                };
                let q = [r() * 18.0, r() * 12.0, r() * 9.0];
                let (lo, hi) = m.range(m.cell_of(q));
                let x = s.sample(q);
                assert!(x >= lo - 1e-4 && x <= hi + 1e-4, "{f:?} {q:?}: {x} outside {lo}..{hi}");
            }
        }
    }

    #[test]
    fn classification_marks_transparent_cells() {
        let g = Geometry::unit([16, 8, 8]);
        // left half 0, right half 100
        let v = Volume::from_fn(g, |x, _, _| if x < 8 { 0u8 } else { 100 });
        let m = MacroGrid::build(&v, Filter::Trilinear);
        let tf = TransferFunction::new(vec![(0.0, [1.0; 3])], vec![(50.0, 0.0), (60.0, 1.0)]).unwrap();
        let c = Classifier::new(vec![tf], 1.0).unwrap();
        // cell 0 reads voxels 0..=8 (touching the 100s), cell 1 reads 8..=15
        assert_eq!(m.classify(&c), vec![false, false]);
        let v = Volume::from_fn(Geometry::unit([24, 8, 8]), |x, _, _| if x < 12 { 0u8 } else { 100 });
        let m = MacroGrid::build(&v, Filter::Trilinear);
        assert_eq!(m.classify(&c), vec![true, false, false]);
        assert_eq!(m.nbytes(), 3 * 8);
    }
}
