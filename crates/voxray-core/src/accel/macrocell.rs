//! The min–max macrocell grid.

use std::sync::OnceLock;

use rayon::prelude::*;

use super::{EmptySpace, Ladder};

use crate::classify::Classifier;
use crate::sampler::Filter;
use crate::volume::{Volume, Voxel};

/// Voxels per macrocell side. 8³ voxels per cell costs 8 bytes of min/max per 512 voxels
/// (0.016 bytes per voxel) and still skips the air around most scans.
pub const MACROCELL: usize = 8;

/// What a walk does after visiting a cell.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Visit {
    /// On to the next cell.
    Next,
    /// Jump out of the cube of cells within this Chebyshev distance (see
    /// [`MacroGrid::walk_leaping`]).
    Leap(usize),
    Stop,
}

/// Value range of the voxels each macrocell's samples can read.
///
/// Cell `c` along an axis holds the samples whose cell origin `floor(q)` lies in
/// `[8c, 8c + 7]`; their stencils read voxels `8c − r … 8c + 8 + r`, with `r` = 0 for nearest
/// and trilinear and 1 for the cubic filters, so those voxels' min and max bound every sample.
#[derive(Debug, Clone)]
pub struct MacroGrid {
    cells: [usize; 3],
    /// Per cell, the least and greatest value its samples can take: its voxels' min and max
    /// widened by the filter's overshoot (`Filter::overshoot`), once at build rather than on
    /// every visit of a walk (a MIP frame visits 3.5 M cells).
    min: Vec<f32>,
    max: Vec<f32>,
    /// Per cell, true where every voxel its samples read holds one value (min = max, no
    /// NaN), so that every sample in it *is* that value, to the bit: a nearest sample reads
    /// one of those voxels, and a trilinear blend of equal corners `a + t·(a − a)` is `a`.
    /// Kept for those two filters only (`Filter::keeps_constants`: a cubic filter's weighted
    /// sum of equal taps can round off it); empty for the others.
    constant: Vec<bool>,
    /// The projections' leap ladders (MIP, MinIP), built on first use.
    ladders: [OnceLock<Ladder>; 2],
    /// The average projection's leaps through its most common constant value, built on
    /// first use.
    uniform: OnceLock<Option<Uniform>>,
}

/// The cells whose samples are all one value `value` (the value most constant cells hold:
/// the air or the padding around a scan), with leap distances into and out of them, so that
/// an average projection crosses them in closed form (see `integrate::average`).
#[derive(Debug, Clone)]
pub struct Uniform {
    pub value: f32,
    /// Per cell: the distance to the nearest cell *not* of `value` (0 for such a cell).
    pub within: EmptySpace,
    /// Per cell: the distance to the nearest cell of `value` (0 for such a cell).
    pub outside: EmptySpace,
}

impl MacroGrid {
    pub fn build<T: Voxel>(volume: &Volume<'_, T>, filter: Filter) -> Self {
        let n = volume.dims();
        let cells = [n[0].div_ceil(MACROCELL), n[1].div_ceil(MACROCELL), n[2].div_ceil(MACROCELL)];
        let r = match filter {
            Filter::Nearest | Filter::Trilinear => 0usize,
            Filter::CatmullRom | Filter::BSpline => 1,
        };
        let overshoot = filter.overshoot();
        let span = |c: usize, axis: usize| {
            let lo = (c * MACROCELL).saturating_sub(r);
            let hi = (c * MACROCELL + MACROCELL + r).min(n[axis] - 1);
            (lo, hi)
        };
        let exact = filter.keeps_constants();
        let per_slab: Vec<(Vec<f32>, Vec<f32>, Vec<bool>)> = (0..cells[2])
            .into_par_iter()
            .map(|cz| {
                let mut mn = vec![f32::INFINITY; cells[0] * cells[1]];
                let mut mx = vec![f32::NEG_INFINITY; cells[0] * cells[1]];
                let mut one = vec![false; if exact { cells[0] * cells[1] } else { 0 }];
                let (z0, z1) = span(cz, 2);
                for cy in 0..cells[1] {
                    let (y0, y1) = span(cy, 1);
                    for cx in 0..cells[0] {
                        let (x0, x1) = span(cx, 0);
                        let (mut a, mut b) = (f32::INFINITY, f32::NEG_INFINITY);
                        let mut nan = false;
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
                                    // (never true for the integer types, whose test the
                                    // compiler drops)
                                    nan |= v.is_nan();
                                }
                            }
                        }
                        mn[cy * cells[0] + cx] = a;
                        mx[cy * cells[0] + cx] = b;
                        if exact {
                            one[cy * cells[0] + cx] = a == b && !nan;
                        }
                    }
                }
                (mn, mx, one)
            })
            .collect();
        let mut min = Vec::with_capacity(cells[0] * cells[1] * cells[2]);
        let mut max = Vec::with_capacity(min.capacity());
        let mut constant = Vec::with_capacity(if exact { min.capacity() } else { 0 });
        for (a, b, one) in per_slab {
            constant.extend(one);
            for (a, b) in a.into_iter().zip(b) {
                // (a cell of NaN only keeps ∞ and −∞, a > b, which every test reads as
                // "nothing here": widened, 0 · ∞ would have made them NaN)
                let o = if a > b { 0.0 } else { overshoot * (b - a) };
                min.push(a - o);
                max.push(b + o);
            }
        }
        MacroGrid { cells, min, max, constant, ladders: Default::default(), uniform: OnceLock::new() }
    }

    pub fn cells(&self) -> [usize; 3] {
        self.cells
    }

    /// Bytes this structure holds (with the ladders built so far).
    pub fn nbytes(&self) -> usize {
        let ladders: usize = self.ladders.iter().filter_map(|l| l.get()).map(|l| l.nbytes()).sum();
        let uniform = match self.uniform.get() {
            Some(Some(u)) => u.within.nbytes() + u.outside.nbytes(),
            _ => 0,
        };
        (self.min.len() + self.max.len()) * std::mem::size_of::<f32>()
            + self.constant.len()
            + ladders
            + uniform
    }

    /// Macrocells in all.
    pub fn cell_count(&self) -> usize {
        self.min.len()
    }

    /// The cells of the most common constant value, with their leap distances, built on
    /// first use; `None` where no cell is constant, or the grid is for a cubic filter.
    pub fn uniform(&self) -> Option<&Uniform> {
        self.uniform
            .get_or_init(|| {
                // the most common value among the constant cells (ties: the one whose bits
                // sort first, so that the choice is the same on every run)
                let mut values: Vec<u32> = (self.constant.iter().enumerate())
                    .filter(|&(_, &c)| c)
                    .map(|(i, _)| self.min[i].to_bits())
                    .collect();
                values.sort_unstable();
                let (mut best, mut best_n, mut i) = (None, 0usize, 0usize);
                while i < values.len() {
                    let j = i + values[i..].iter().take_while(|&&v| v == values[i]).count();
                    if j - i > best_n {
                        (best, best_n) = (Some(values[i]), j - i);
                    }
                    i = j;
                }
                let value = f32::from_bits(best?);
                let is: Vec<bool> = (0..self.min.len())
                    .map(|i| self.constant[i] && self.min[i].to_bits() == value.to_bits())
                    .collect();
                let not: Vec<bool> = is.iter().map(|&b| !b).collect();
                Some(Uniform {
                    value,
                    within: EmptySpace::symmetric_only(self.cells, &is),
                    outside: EmptySpace::symmetric_only(self.cells, &not),
                })
            })
            .as_ref()
    }

    /// Cell `i`'s coordinates in the grid.
    #[inline]
    pub fn coords(&self, i: usize) -> [usize; 3] {
        // (in 32 bits, which a grid's cells fit many times over: a 64-bit division takes
        // about three times as long, and this sits on the average projection's walk)
        debug_assert!(self.min.len() <= u32::MAX as usize);
        let [nx, ny, _] = self.cells.map(|c| c as u32);
        let (i, row) = (i as u32, (i as u32) / nx);
        [(i - row * nx) as usize, (row % ny) as usize, (row / ny) as usize]
    }

    /// The leap ladder for MIP (`max`) or MinIP, built on first use.
    pub fn ladder(&self, max: bool) -> &Ladder {
        self.ladders[usize::from(!max)].get_or_init(|| Ladder::new(self, max))
    }

    /// The flat index of the macrocell holding sample position `q` (continuous voxel index).
    #[inline(always)]
    pub fn cell_of(&self, q: [f32; 3]) -> usize {
        let c = |k: usize| self.axis_cell(q[k], k);
        (c(2) * self.cells[1] + c(1)) * self.cells[0] + c(0)
    }

    /// The macrocell along axis `k` holding index coordinate `q`, clamped into the grid (border
    /// cells reach to infinity; NaN counts as 0).
    #[inline(always)]
    fn axis_cell(&self, q: f32, k: usize) -> usize {
        // clamped as a float first, so the conversion needs no checks; scaling by 1/8 is
        // exact, so this is floor(q) / MACROCELL
        // (plain comparisons, and the bound through i64: on the baseline x86-64 target NaN-aware
        // `max`/`min` and unsigned conversions take several instructions each; a NaN gives 0
        // either way)
        let x = q * (1.0 / MACROCELL as f32);
        let x = if x > 0.0 { x } else { 0.0 };
        let hi = (self.cells[k] - 1) as i64 as f32;
        let x = if x < hi { x } else { hi };
        // SAFETY: x is finite and in [0, cells[k] − 1], which fits an i64
        unsafe { x.to_int_unchecked::<i64>() as usize }
    }

    /// The flat index of the macrocell holding voxel (or voxel cell) `c`, clamped into the
    /// grid: [`cell_of`](Self::cell_of) of an integer position, without float conversions.
    #[inline(always)]
    pub fn cell_index(&self, c: [usize; 3]) -> usize {
        let m = |k: usize| (c[k] / MACROCELL).min(self.cells[k] - 1);
        (m(2) * self.cells[1] + m(1)) * self.cells[0] + m(0)
    }

    /// Walks the macrocells that the ray `q0 + t·dq` (index space) crosses for `t` in
    /// `[t0, t1]`, front to back, by a 3D DDA (Amanatides & Woo 1987): calls
    /// `visit(t_enter, t_exit, cell)` for each, and stops early when `visit` returns false.
    /// Cell borders match [`cell_of`](Self::cell_of) (border cells reach to infinity). Each
    /// crossing is computed from its plane directly, never accumulated, so the times are
    /// exact to an ulp or so; callers widen them (by a segment or two: `Segments::span`).
    #[inline]
    pub fn walk(
        &self,
        q0: [f32; 3],
        dq: [f32; 3],
        t0: f32,
        t1: f32,
        mut visit: impl FnMut(f32, f32, usize) -> bool,
    ) {
        self.walk_leaping(
            q0,
            dq,
            t0,
            t1,
            |a, b, cell| if visit(a, b, cell) { Visit::Next } else { Visit::Stop },
        );
    }

    /// [`walk`](Self::walk), where `visit` may also answer [`Visit::Leap`]`(r)`: every cell
    /// within Chebyshev distance `r` of this one is of no interest, and the walk jumps to
    /// where the ray leaves that cube of cells (one slab test instead of up to `r` steps per
    /// axis), visiting none of them.
    #[inline(always)]
    pub fn walk_leaping(
        &self,
        q0: [f32; 3],
        dq: [f32; 3],
        t0: f32,
        t1: f32,
        mut visit: impl FnMut(f32, f32, usize) -> Visit,
    ) {
        let cells = self.cells;
        // (a product with the reciprocal is within an ulp of the quotient; callers' margins
        // are far wider)
        let inv = [1.0 / dq[0], 1.0 / dq[1], 1.0 / dq[2]];
        let up = [dq[0] > 0.0, dq[1] > 0.0, dq[2] > 0.0];
        // the flat index's change for a step along each axis, in the ray's direction
        let stride = [1usize, cells[0], cells[0] * cells[1]];
        let delta = [0, 1, 2].map(|k| if up[k] { stride[k] } else { stride[k].wrapping_neg() });
        // the time the ray crosses plane `i · MACROCELL` of axis k
        let plane = |k: usize, i: usize| ((i * MACROCELL) as i64 as f32 - q0[k]) * inv[k];
        // From the cell holding the ray at time t: the cell, its flat index, each axis's next
        // crossing and how many crossings are left along it before the grid's face (whose
        // cells reach to infinity). (A function rather than a closure, so that it can be
        // inlined at both of its calls: it runs again after every leap.)
        #[inline(always)]
        fn enter(
            g: &MacroGrid,
            q0: [f32; 3],
            dq: [f32; 3],
            inv: [f32; 3],
            up: [bool; 3],
            t: f32,
        ) -> ([usize; 3], usize, [f32; 3], [usize; 3]) {
            let cells = g.cells;
            let plane = |k: usize, i: usize| ((i * MACROCELL) as i64 as f32 - q0[k]) * inv[k];
            let mut c = [0usize; 3];
            let mut tn = [f32::INFINITY; 3];
            let mut left = [0usize; 3];
            for k in 0..3 {
                c[k] = g.axis_cell(q0[k] + t * dq[k], k);
                if up[k] {
                    left[k] = cells[k] - 1 - c[k];
                    if left[k] > 0 {
                        tn[k] = plane(k, c[k] + 1);
                    }
                } else if dq[k] < 0.0 {
                    left[k] = c[k];
                    if left[k] > 0 {
                        tn[k] = plane(k, c[k]);
                    }
                }
            }
            let idx = c[0] + c[1] * cells[0] + c[2] * (cells[0] * cells[1]);
            (c, idx, tn, left)
        }
        let enter = |t: f32| enter(self, q0, dq, inv, up, t);
        let (mut c, mut idx, mut tn, mut left) = enter(t0);
        let mut t = t0;
        // Every index into the per-axis state below is a constant (the step is written out
        // once per axis), so the compiler keeps that state in registers instead of on the
        // stack, where a store and a reload would sit on every step's critical path.
        macro_rules! step {
            ($k:expr) => {{
                idx = idx.wrapping_add(delta[$k]);
                left[$k] -= 1;
                if up[$k] {
                    c[$k] += 1;
                    tn[$k] = if left[$k] > 0 { plane($k, c[$k] + 1) } else { f32::INFINITY };
                } else {
                    c[$k] -= 1;
                    tn[$k] = if left[$k] > 0 { plane($k, c[$k]) } else { f32::INFINITY };
                }
            }};
        }
        loop {
            let (axis, tnext) = if tn[0] <= tn[1] && tn[0] <= tn[2] {
                (0, tn[0])
            } else if tn[1] <= tn[2] {
                (1, tn[1])
            } else {
                (2, tn[2])
            };
            // (plain comparisons: nothing here is NaN, and on the baseline x86-64 target the
            // NaN-aware `max`/`min` take four instructions each)
            let texit = if tnext > t { tnext } else { t };
            match visit(t, if texit < t1 { texit } else { t1 }, idx) {
                Visit::Stop => return,
                Visit::Leap(r) if r > 0 => {
                    // leave the cube of cells within r of this one (open where it meets the
                    // grid's faces)
                    let mut out = f32::INFINITY;
                    for k in 0..3 {
                        let tk = if up[k] && c[k] + r + 1 < cells[k] {
                            plane(k, c[k] + r + 1)
                        } else if dq[k] < 0.0 && c[k] > r {
                            plane(k, c[k] - r)
                        } else {
                            f32::INFINITY
                        };
                        out = if tk < out { tk } else { out };
                    }
                    if out >= t1 {
                        return;
                    }
                    if out > texit {
                        // land on the cube's face: in its last cell or the first one past it
                        t = out;
                        (c, idx, tn, left) = enter(t);
                        continue;
                    }
                }
                _ => {}
            }
            if texit >= t1 {
                return;
            }
            t = texit;
            match axis {
                0 => step!(0),
                1 => step!(1),
                _ => step!(2),
            }
        }
    }

    /// The bound on the samples of cell `i`: `(lo, hi)`, with the filter's overshoot.
    #[inline(always)]
    pub fn range(&self, i: usize) -> (f32, f32) {
        (self.min[i], self.max[i])
    }

    /// One flag per macrocell: true where the classifier makes every sample transparent.
    /// Cheap enough (one range test per cell) to redo on every transfer-function change.
    pub fn classify(&self, classifier: &Classifier) -> Vec<bool> {
        self.classify_with(|a, b| classifier.is_transparent(a, b))
    }

    /// One flag per macrocell: `transparent(lo, hi)` of its sample bound.
    pub fn classify_with(&self, transparent: impl Fn(f32, f32) -> bool + Sync) -> Vec<bool> {
        (0..self.min.len())
            .into_par_iter()
            .map(|i| {
                let (a, b) = self.range(i);
                // a cell of NaN only (a > b) holds nothing to see
                a > b || transparent(a, b)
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
                let mut r = || crate::testutil::lcg(&mut seed);
                let q = [r() * 18.0, r() * 12.0, r() * 9.0];
                let (lo, hi) = m.range(m.cell_of(q));
                let x = s.sample(q);
                assert!(x >= lo - 1e-4 && x <= hi + 1e-4, "{f:?} {q:?}: {x} outside {lo}..{hi}");
            }
        }
    }

    /// A cell whose voxels are all NaN has the empty range (∞, −∞) whatever the filter, and
    /// every transfer function calls it transparent; a cell with a number keeps its range.
    #[test]
    fn a_cell_of_nan_only_is_empty_for_every_filter() {
        let g = Geometry::unit([24, 8, 8]);
        // x < 12: NaN (cell 0 holds only NaN for every stencil), beyond: 5
        let v = Volume::from_fn(g, |x, _, _| if x < 12 { f32::NAN } else { 5.0 });
        let tf = TransferFunction::new(vec![(0.0, [1.0; 3])], vec![(0.0, 0.5)]).unwrap();
        let cls = Classifier::new(vec![tf], 1.0).unwrap();
        for f in [Filter::Nearest, Filter::Trilinear, Filter::CatmullRom, Filter::BSpline] {
            let m = MacroGrid::build(&v, f);
            assert_eq!(m.range(0), (f32::INFINITY, f32::NEG_INFINITY), "{f:?}");
            let (lo, hi) = m.range(2);
            assert!(lo <= 5.0 && 5.0 <= hi, "{f:?}: {lo}..{hi}");
            assert_eq!(m.classify(&cls)[..3], [true, false, false], "{f:?}");
        }
    }

    #[test]
    fn cell_index_is_cell_of_an_integer_position() {
        let v = Volume::from_fn(Geometry::unit([37, 21, 30]), |x, _, _| x as f32);
        let m = MacroGrid::build(&v, Filter::Trilinear);
        for z in 0..30 {
            for y in 0..21 {
                for x in 0..37 {
                    assert_eq!(m.cell_index([x, y, z]), m.cell_of([x as f32, y as f32, z as f32]));
                }
            }
        }
    }

    #[test]
    fn the_walk_visits_the_cells_of_every_sample_in_order() {
        let g = Geometry::unit([37, 21, 30]);
        let v = Volume::from_fn(g, |x, _, _| x as f32);
        let m = MacroGrid::build(&v, Filter::Trilinear);
        let mut seed = 7u32;
        let mut r = || crate::testutil::lcg(&mut seed);
        for _ in 0..2000 {
            let q0 = [r() * 36.0, r() * 20.0, r() * 29.0];
            let mut dq = [r() - 0.5, r() - 0.5, r() - 0.5];
            if r() < 0.2 {
                dq[(r() * 3.0) as usize % 3] = 0.0; // axis-parallel rays too
            }
            let (t0, t1) = (0.0f32, 60.0f32);
            let mut cells = Vec::new();
            m.walk(q0, dq, t0, t1, |a, b, c| {
                assert!(a <= b);
                cells.push((a, b, c));
                true
            });
            assert_eq!(cells[0].0, t0);
            assert!(cells.last().unwrap().1 >= t1 || cells.len() > 1);
            for w in cells.windows(2) {
                assert_eq!(w[0].1, w[1].0, "cells touch");
            }
            // every point along the ray (away from a crossing) lies in the cell visited then
            for i in 0..600 {
                let t = t1 * (i as f32 + 0.5) / 600.0;
                let q = [q0[0] + t * dq[0], q0[1] + t * dq[1], q0[2] + t * dq[2]];
                let &(a, b, c) = cells.iter().find(|&&(a, b, _)| a <= t && t <= b).unwrap();
                if t - a > 1e-3 && b - t > 1e-3 {
                    assert_eq!(c, m.cell_of(q), "t {t} in [{a}, {b}]");
                }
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
        // (min and max, and a flag for cells of one value)
        assert_eq!(m.nbytes(), 3 * 8 + 3);
        assert_eq!(m.constant, vec![true, false, true]);
        // two cells of one value each: the tie goes to the one whose bits sort first
        assert_eq!(m.uniform().map(|u| u.value), Some(0.0));
        assert_eq!(MacroGrid::build(&v, Filter::CatmullRom).uniform().map(|u| u.value), None);
    }
}
