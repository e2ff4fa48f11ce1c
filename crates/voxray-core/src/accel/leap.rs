//! Empty-space leaping: how far each empty macrocell is from anything visible.
//!
//! A DDA visits every macrocell a ray crosses, and in the air around a scan that is most of
//! them: the profile of a bone+skin frame spent more time stepping through empty cells than
//! sampling. So after classifying the grid for a transfer function, each cell gets its
//! Chebyshev (L∞) distance, in cells, to the nearest cell that is not empty. A ray inside an
//! empty cell at distance `d` is inside a cube of `(2d − 1)³` empty cells centred on it, and
//! jumps straight to where it leaves that cube: one slab test instead of up to `d − 1` DDA
//! steps per axis. Only the empty cells are jumped, so the runs of visible cells, and with
//! them the image, are those of the plain walk.
//!
//! One byte per macrocell, so 1/512 byte per voxel; recomputed on every transfer-function
//! change with three separable passes. Distances saturate at [`MAX_LEAP`] cells: a pass's
//! search stops there, so its cost is the cells times at most 2·`MAX_LEAP` whatever the
//! volume (milliseconds for the ankle CT's 78 000 cells, tens of them for a 1024³ volume's
//! two million), and a longer stretch of air simply takes a few leaps.

use std::sync::OnceLock;

use rayon::prelude::*;

use super::{MacroGrid, Visit};

/// Rungs of a projection's [`Ladder`].
const RUNGS: usize = 16;

/// Per macrocell, 0 where a sample may be visible, else the L∞ distance in cells to the
/// nearest such cell (saturating at [`MAX_LEAP`]; cells past the grid's faces count as empty).
#[derive(Debug, Clone)]
pub struct EmptySpace {
    cells: [usize; 3],
    /// One flag per cell: true where nothing can be seen.
    empty: Vec<bool>,
    /// The symmetric distances ([`dist`](Self::dist)), made on first use.
    dist: OnceLock<Vec<u8>>,
    /// One-sided distances per octant of ray directions, made on first use
    /// ([`toward`](Self::toward)).
    toward: [OnceLock<Vec<u8>>; 8],
}

/// Leap distances saturate here (cells): 128 voxels per leap at most.
pub const MAX_LEAP: u16 = 16;

impl EmptySpace {
    /// From one flag per cell (true: empty), laid out as the grid's cells. The distances
    /// are made when first asked for (the DVR only ever asks for one-sided ones).
    pub fn new(cells: [usize; 3], empty: &[bool]) -> Self {
        assert_eq!(empty.len(), cells[0] * cells[1] * cells[2]);
        EmptySpace { cells, empty: empty.to_vec(), dist: OnceLock::new(), toward: Default::default() }
    }

    /// With the symmetric distances made at once and the flags not kept (they are the cells
    /// at distance 0): what a projection ladder's rung, built once per volume, holds.
    pub fn symmetric_only(cells: [usize; 3], empty: &[bool]) -> Self {
        let dist = EmptySpace::new(cells, empty).symmetric();
        EmptySpace { cells, empty: Vec::new(), dist: OnceLock::from(dist), toward: Default::default() }
    }

    /// Whether cell `i` is empty (from the flags, or where they are not kept, the distances).
    #[inline]
    fn is_empty(&self, i: usize) -> bool {
        if self.empty.is_empty() {
            self.dist()[i] > 0
        } else {
            self.empty[i]
        }
    }

    fn symmetric(&self) -> Vec<u8> {
        let (cells, empty) = (self.cells, &self.empty[..]);
        let nx = cells[0];
        // x: the 1D distance along each row, by a forward and a backward sweep
        let mut d: Vec<u16> = vec![MAX_LEAP; empty.len()];
        d.par_chunks_mut(nx).zip(empty.par_chunks(nx)).for_each(|(row, e)| {
            let mut last = MAX_LEAP;
            for (x, v) in row.iter_mut().enumerate() {
                last = if e[x] { (last + 1).min(MAX_LEAP) } else { 0 };
                *v = last;
            }
            last = MAX_LEAP;
            for v in row.iter_mut().rev() {
                last = if *v == 0 { 0 } else { (last + 1).min(*v) };
                *v = last;
            }
        });
        // y, then z: g(p) = min over q on the line through p of max(|p − q|, f(q))
        let g = line_pass(&d, cells, 1, [true, true]);
        let h = line_pass(&g, cells, 2, [true, true]);
        h.into_iter().map(|v| v as u8).collect()
    }

    /// The distances that a ray going up (`up[k]`: `dq[k] > 0`) or down each axis can use:
    /// per cell, 0 where visible, else the L∞ distance to the nearest visible cell *ahead*,
    /// among the cells whose offset from this one has the ray's sign (or 0) on every axis,
    /// which are the only cells such a ray can reach from here. Never less than
    /// [`dist`](Self::dist), and far more behind a surface, where the symmetric distance
    /// sees the surface just passed: the walk leaves the box of offsets `[0, d − 1]` toward
    /// the ray through the same faces as the symmetric cube. (A ray with `dq[k] = 0` may
    /// use either sign of axis k: it keeps offset 0 there.) Made on first use per octant, in
    /// the same three separable passes, one-sided.
    pub fn toward(&self, up: [bool; 3]) -> &[u8] {
        let octant = usize::from(up[0]) | usize::from(up[1]) << 1 | usize::from(up[2]) << 2;
        self.toward[octant].get_or_init(|| self.one_sided(up))
    }

    fn one_sided(&self, up: [bool; 3]) -> Vec<u8> {
        let nx = self.cells[0];
        // x: along each row, toward the ray's side (past the grid's face nothing is visible)
        let n = self.cells[0] * self.cells[1] * self.cells[2];
        let mut d: Vec<u16> = vec![MAX_LEAP; n];
        d.par_chunks_mut(nx).enumerate().for_each(|(r, row)| {
            let mut last = MAX_LEAP;
            let mut sweep = |x: usize| {
                last = if self.is_empty(r * nx + x) { (last + 1).min(MAX_LEAP) } else { 0 };
                row[x] = last;
            };
            if up[0] {
                (0..nx).rev().for_each(&mut sweep);
            } else {
                (0..nx).for_each(&mut sweep);
            }
        });
        // y, then z: g(p) = min over q ahead of p on the line of max(|p − q|, f(q))
        let g = line_pass(&d, self.cells, 1, [!up[1], up[1]]);
        line_pass(&g, self.cells, 2, [!up[2], up[2]]).into_iter().map(|v| v as u8).collect()
    }

    /// The distances, one per macrocell in the grid's order.
    pub fn dist(&self) -> &[u8] {
        self.dist.get_or_init(|| self.symmetric())
    }

    /// Bytes this structure holds (with the octants made so far).
    pub fn nbytes(&self) -> usize {
        let made = self.dist.get().into_iter().chain(self.toward.iter().filter_map(|t| t.get()));
        self.empty.len() + made.map(|t| t.len()).sum::<usize>()
    }
}

/// One pass of the separable distance transform along axis 1 (y) or 2 (z):
/// `g(p) = min over q = p ± r·e_axis of max(r, f(q))`, looking `[down, up]` the axis, for `r`
/// up to [`MAX_LEAP`]. Whole rows along x at a time (contiguous, so the inner loop
/// vectorises), each row stopping at the first `r` that no distance in it exceeds: any
/// farther `q` gives `max(r, f(q)) ≥ r`, which changes nothing.
fn line_pass(f: &[u16], cells: [usize; 3], axis: usize, look: [bool; 2]) -> Vec<u16> {
    let [nx, ny, _] = cells;
    let (stride, len) = if axis == 1 { (nx, cells[1]) } else { (nx * ny, cells[2]) };
    let mut out = f.to_vec();
    out.par_chunks_mut(nx).enumerate().for_each(|(row, g)| {
        let along = if axis == 1 { row % ny } else { row / ny };
        let p = row * nx;
        for r in 1..MAX_LEAP as usize {
            if g.iter().all(|&v| v as usize <= r) {
                break;
            }
            let mut take = |q: usize| {
                for (v, &w) in g.iter_mut().zip(&f[q..q + nx]) {
                    *v = (*v).min(w.max(r as u16));
                }
            };
            if look[0] && along >= r {
                take(p - r * stride);
            }
            if look[1] && along + r < len {
                take(p + r * stride);
            }
        }
    });
    out
}

/// Leap distances for the intensity projections, at a ladder of thresholds.
///
/// For MIP a cell is of no interest once the ray's running maximum reaches the cell's upper
/// bound, which changes along every ray; so distances are kept for 16 thresholds (quantiles
/// of the cells' bounds), and a ray whose running maximum has passed threshold θ leaps with
/// the distances to the nearest cell whose bound exceeds θ: every cell it jumps has a bound
/// ≤ θ ≤ the running maximum. MinIP mirrors it with the lower bounds. Built once per volume
/// (it depends on the voxels only): 16 bytes per macrocell, 1/32 byte per voxel.
#[derive(Debug, Clone)]
pub struct Ladder {
    /// Ascending.
    thresholds: Vec<f32>,
    rungs: Vec<EmptySpace>,
    max: bool,
}

impl Ladder {
    /// For MIP (`max`) or MinIP.
    pub fn new(grid: &MacroGrid, max: bool) -> Self {
        let n = grid.cell_count();
        let bound = |i: usize| if max { grid.range(i).1 } else { grid.range(i).0 };
        let mut v: Vec<f32> = (0..n).map(bound).filter(|x| x.is_finite()).collect();
        v.sort_unstable_by(f32::total_cmp);
        let mut thresholds: Vec<f32> =
            (1..=RUNGS).filter_map(|l| v.get(l * v.len() / (RUNGS + 1)).copied()).collect();
        thresholds.dedup();
        let rungs = thresholds
            .iter()
            .map(|&th| {
                // of no interest: every sample ≤ θ (MIP) or ≥ θ (MinIP); NaN-only cells too
                let empty: Vec<bool> =
                    (0..n).map(|i| if max { !(bound(i) > th) } else { !(bound(i) < th) }).collect();
                EmptySpace::symmetric_only(grid.cells(), &empty)
            })
            .collect();
        Ladder { thresholds, rungs, max }
    }

    /// The distances for a running extreme `best`: the highest threshold `best` has reached
    /// (MIP) or the lowest (MinIP); `None` before the first.
    #[inline]
    pub fn at(&self, best: f32) -> Option<&EmptySpace> {
        if self.max {
            let i = self.thresholds.partition_point(|&th| th <= best);
            i.checked_sub(1).map(|i| &self.rungs[i])
        } else {
            let i = self.thresholds.partition_point(|&th| th < best);
            self.rungs.get(i)
        }
    }

    /// Bytes this structure holds.
    pub fn nbytes(&self) -> usize {
        self.rungs.iter().map(|r| r.nbytes()).sum::<usize>() + 4 * self.thresholds.len()
    }
}

impl MacroGrid {
    /// The runs of consecutive non-empty macrocells that the ray `q0 + t·dq` crosses for `t`
    /// in `[t0, t1]`, front to back, as `visit(t_enter, t_exit)`; stops early when `visit`
    /// returns false. The same runs as [`walk`](Self::walk) gives, with empty stretches
    /// jumped by their leap distance.
    #[inline]
    pub fn runs(
        &self,
        q0: [f32; 3],
        dq: [f32; 3],
        t0: f32,
        t1: f32,
        space: &EmptySpace,
        mut visit: impl FnMut(f32, f32) -> bool,
    ) {
        debug_assert_eq!(space.cells, self.cells());
        let mut start: Option<f32> = None;
        let mut going = true;
        // (distances to what lies ahead of this ray: see `EmptySpace::toward`)
        let dist = space.toward([dq[0] > 0.0, dq[1] > 0.0, dq[2] > 0.0]);
        self.walk_leaping(q0, dq, t0, t1, |ta, _, cell| {
            let d = dist[cell] as usize;
            if d == 0 {
                start.get_or_insert(ta);
                return Visit::Next;
            }
            if let Some(s) = start.take() {
                if !visit(s, ta) {
                    going = false;
                    return Visit::Stop;
                }
            }
            Visit::Leap(d - 1)
        });
        if let (true, Some(s)) = (going, start) {
            visit(s, t1);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampler::Filter;
    use crate::volume::{Geometry, Volume};

    use crate::testutil::lcg;

    #[test]
    fn distances_are_the_chebyshev_distance_to_the_nearest_visible_cell() {
        let mut seed = 3u32;
        // (the 41-long grids reach past MAX_LEAP, where distances saturate)
        for &(cells, p) in &[
            ([7usize, 5, 6], 0.05f32),
            ([13, 4, 9], 0.01),
            ([9, 9, 9], 0.0),
            ([6, 7, 3], 0.5),
            ([41, 3, 4], 0.0),
            ([3, 41, 5], 0.002),
            ([4, 3, 41], 0.0),
        ] {
            let mut empty: Vec<bool> =
                (0..cells[0] * cells[1] * cells[2]).map(|_| lcg(&mut seed) >= p).collect();
            if cells.contains(&41) {
                empty[0] = false; // one visible corner, far from most cells
            }
            let s = EmptySpace::new(cells, &empty);
            if cells.contains(&41) {
                assert!(s.dist().iter().any(|&d| d as u16 == MAX_LEAP), "{cells:?}: the cap is reached");
            }
            // (a ladder's rung keeps no flags: the same distances)
            let rung = EmptySpace::symmetric_only(cells, &empty);
            assert_eq!(rung.dist(), s.dist());
            assert_eq!(rung.nbytes(), s.dist().len(), "one byte per cell");
            // the one-sided distances of every octant, by brute force too
            for octant in 0..8 {
                let up = [octant & 1 != 0, octant & 2 != 0, octant & 4 != 0];
                let toward = s.toward(up);
                assert_eq!(rung.toward(up), toward);
                for (p, &d) in toward.iter().enumerate() {
                    let pc = [p % cells[0], (p / cells[0]) % cells[1], p / (cells[0] * cells[1])];
                    let mut best = MAX_LEAP as usize;
                    for (i, &e) in empty.iter().enumerate() {
                        let qc = [i % cells[0], (i / cells[0]) % cells[1], i / (cells[0] * cells[1])];
                        let ahead = (0..3).all(|k| if up[k] { qc[k] >= pc[k] } else { qc[k] <= pc[k] });
                        if !e && ahead {
                            best = best.min((0..3).map(|k| pc[k].abs_diff(qc[k])).max().unwrap());
                        }
                    }
                    assert_eq!(d as usize, best, "{cells:?} p {p} octant {up:?} at {pc:?}");
                    assert!(d >= s.dist()[p], "one-sided is never nearer");
                }
            }
            let idx = |x: usize, y: usize, z: usize| (z * cells[1] + y) * cells[0] + x;
            for z in 0..cells[2] {
                for y in 0..cells[1] {
                    for x in 0..cells[0] {
                        let mut best = MAX_LEAP as usize;
                        for (i, &e) in empty.iter().enumerate() {
                            if !e {
                                let (qx, qy, qz) =
                                    (i % cells[0], (i / cells[0]) % cells[1], i / (cells[0] * cells[1]));
                                let d = x.abs_diff(qx).max(y.abs_diff(qy)).max(z.abs_diff(qz));
                                best = best.min(d);
                            }
                        }
                        assert_eq!(s.dist()[idx(x, y, z)] as usize, best, "{cells:?} p {p} at {x} {y} {z}");
                    }
                }
            }
        }
    }

    #[test]
    fn leaping_gives_the_runs_of_the_plain_walk() {
        let g = Geometry::unit([61, 47, 53]);
        let v = Volume::from_fn(g, |x, _, _| x as f32);
        let grid = MacroGrid::build(&v, Filter::Trilinear);
        let cells = grid.cells();
        let n = cells[0] * cells[1] * cells[2];
        let mut seed = 11u32;
        for trial in 0..60 {
            // a few blobs of visible cells, or scattered ones, or none
            let p = [0.0f32, 0.02, 0.1, 0.4][trial % 4];
            let empty: Vec<bool> = (0..n).map(|_| lcg(&mut seed) >= p).collect();
            let space = EmptySpace::new(cells, &empty);
            for _ in 0..300 {
                let q0 = [lcg(&mut seed) * 60.0, lcg(&mut seed) * 46.0, lcg(&mut seed) * 52.0];
                let mut dq = [lcg(&mut seed) - 0.5, lcg(&mut seed) - 0.5, lcg(&mut seed) - 0.5];
                if lcg(&mut seed) < 0.2 {
                    dq[(lcg(&mut seed) * 3.0) as usize % 3] = 0.0;
                }
                let (t0, t1) = (lcg(&mut seed) * 5.0, 40.0 + lcg(&mut seed) * 100.0);
                let mut plain: Vec<(f32, f32)> = Vec::new();
                let mut start = None;
                grid.walk(q0, dq, t0, t1, |a, _, c| {
                    if empty[c] {
                        if let Some(s) = start.take() {
                            plain.push((s, a));
                        }
                    } else {
                        start.get_or_insert(a);
                    }
                    true
                });
                if let Some(s) = start {
                    plain.push((s, t1));
                }
                let mut leapt = Vec::new();
                grid.runs(q0, dq, t0, t1, &space, |a, b| {
                    leapt.push((a, b));
                    true
                });
                assert_eq!(plain.len(), leapt.len(), "{q0:?} {dq:?}: {plain:?} vs {leapt:?}");
                for (a, b) in plain.iter().zip(&leapt) {
                    let tol = 1e-4 * (1.0 + a.0.abs().max(a.1.abs()));
                    assert!((a.0 - b.0).abs() <= tol && (a.1 - b.1).abs() <= tol, "{a:?} vs {b:?}");
                }
            }
        }
    }
}
