//! The image's footprint of the visible macrocells: which pixels' rays can meet one.
//!
//! With skipping, a DVR ray takes samples only inside the runs of macrocells that are not
//! empty for the transfer function; a ray that crosses none of them adds nothing and returns
//! the background. About half the rays of a typical view are such rays: they hit the
//! volume's box but only its air, and each would still pay for its camera ray, its clipping,
//! its jitter and a leaping walk out of the box.
//! So once per frame the visible cells are projected onto the image, and the pixels outside
//! every projection are given the background without a ray. Iso-surfaces use it the same
//! way, with the cells whose value range holds an iso-value (the only ones a surface can
//! cross) as the visible ones.
//!
//! Exact, not approximate: a cell's projection is bounded by its eight projected corners (a
//! box is convex, and so is its perspective image in front of the eye), and each cell is
//! first grown by a voxel on every side and its image by a pixel, far beyond any rounding in
//! the walk's crossing times, so a ray the footprint leaves out is one whose walk meets no
//! visible cell. In perspective a visible cell reaching to or behind the eye's plane has no
//! bounded image, and then there is no footprint: every ray is cast.
//!
//! Each block also keeps the depth range (along the view direction) that those cells span,
//! so a ray that is cast starts its walk where the nearest of them begins and ends it where
//! the farthest ends, instead of leaping through the air in front of and behind them. The
//! walk starts later, but the samples are still placed from the ray's own start, so the
//! image is the same.
//!
//! Only the border of the visible region is projected ([`border`]), so a transfer function
//! that shows everything costs no more than one that shows a surface.
//!
//! Eight bytes per 4×4 pixels (128 KiB at 512²), made in under a millisecond.

use rayon::prelude::*;

use super::MACROCELL;
use crate::camera::CameraFrame;
use crate::math::{self, V3};

/// Pixels per footprint block side.
pub const BLOCK: usize = 4;

/// The blocks of the image that some visible macrocell's projection touches, and the depths
/// those cells span there.
#[derive(Debug, Clone)]
pub struct Footprint {
    bw: usize,
    /// Per block, the least and greatest depth of the (border) visible cells whose images
    /// touch it (`[∞, −∞]` where none does). Depth is the distance in front of the eye
    /// (perspective) or of the camera plane (orthographic), along the view direction.
    depth: Vec<[f32; 2]>,
}

impl Footprint {
    /// The footprint of the cells not `empty` (one flag per macrocell of a grid with `cells`
    /// cells, over a volume of voxel `spacing` whose local frame `frame` is given in) on a
    /// `width`×`height` image; `None` where no bounded footprint exists (see the module).
    pub fn new(
        frame: &CameraFrame,
        spacing: V3,
        cells: [usize; 3],
        empty: &[bool],
        width: usize,
        height: usize,
    ) -> Option<Footprint> {
        assert_eq!(empty.len(), cells[0] * cells[1] * cells[2]);
        let (bw, bh) = (width.div_ceil(BLOCK), height.div_ceil(BLOCK));
        // a cell's corners along axis k, in local mm: the cell grown by a voxel each side
        let m = MACROCELL as f64;
        let corner =
            |k: usize, c: usize, side: usize| (c as f64 * m - 1.0 + side as f64 * (m + 2.0)) * spacing[k];
        // only the visible cells on the visible region's border are projected (see `border`)
        let border = border(cells, empty);
        // each such cell's block rectangle, or `None` for one with no bounded image
        let (nx, ny) = (cells[0], cells[1]);
        let rects: Option<Vec<([usize; 4], [f64; 2])>> = (0..cells[2])
            .into_par_iter()
            .map(|cz| {
                let mut out = Vec::new();
                for cy in 0..ny {
                    for cx in 0..nx {
                        if !border[(cz * ny + cy) * nx + cx] {
                            continue;
                        }
                        let (mut x0, mut x1) = (f64::INFINITY, f64::NEG_INFINITY);
                        let (mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY);
                        let (mut z0, mut z1) = (f64::INFINITY, f64::NEG_INFINITY);
                        for i in 0..8 {
                            let p =
                                [corner(0, cx, i & 1), corner(1, cy, (i >> 1) & 1), corner(2, cz, i >> 2)];
                            let (x, y) = frame.project(p)?;
                            let z = frame.depth(p);
                            x0 = x0.min(x);
                            x1 = x1.max(x);
                            y0 = y0.min(y);
                            y1 = y1.max(y);
                            z0 = z0.min(z);
                            z1 = z1.max(z);
                        }
                        let bounds = [x0, x1, y0, y1, z0, z1];
                        if !bounds.iter().all(|v| v.is_finite()) {
                            return None;
                        }
                        // pixel p's ray passes through image point p + ½; grown by a pixel
                        let lo = |v: f64| ((v - 1.5) / BLOCK as f64).floor();
                        let hi = |v: f64| ((v + 0.5) / BLOCK as f64).floor();
                        let (bx0, bx1, by0, by1) = (lo(x0), hi(x1), lo(y0), hi(y1));
                        if bx1 < 0.0 || by1 < 0.0 || bx0 >= bw as f64 || by0 >= bh as f64 {
                            continue; // off the image
                        }
                        let clamp = |v: f64, n: usize| v.max(0.0).min((n - 1) as f64) as usize;
                        out.push((
                            [clamp(bx0, bw), clamp(bx1, bw), clamp(by0, bh), clamp(by1, bh)],
                            [z0, z1],
                        ));
                    }
                }
                Some(out)
            })
            .collect::<Option<Vec<Vec<_>>>>()
            .map(|v| v.concat());
        let mut depth = vec![[f32::INFINITY, f32::NEG_INFINITY]; bw * bh];
        for ([x0, x1, y0, y1], [z0, z1]) in rects? {
            // (rounded outward to f32)
            let (z0, z1) = (math::next_down(z0 as f32), math::next_up(z1 as f32));
            for by in y0..=y1 {
                for d in &mut depth[by * bw + x0..=by * bw + x1] {
                    d[0] = d[0].min(z0);
                    d[1] = d[1].max(z1);
                }
            }
        }
        Some(Footprint { bw, depth })
    }

    /// The depths (as [`CameraFrame::depth`] measures them) within which the ray of pixel
    /// `(px, py)` may meet a visible macrocell, or `None` where it can meet none and so adds
    /// nothing to the image.
    #[inline]
    pub fn depths(&self, px: usize, py: usize) -> Option<[f32; 2]> {
        let d = self.depth[(py / BLOCK) * self.bw + px / BLOCK];
        (d[0] <= d[1]).then_some(d)
    }

    /// The fraction of the image's blocks that rays are cast in.
    pub fn coverage(&self) -> f64 {
        self.depth.iter().filter(|d| d[0] <= d[1]).count() as f64 / self.depth.len() as f64
    }

    /// Bytes this structure holds.
    pub fn nbytes(&self) -> usize {
        std::mem::size_of_val(&self.depth[..])
    }
}

/// The visible cells with an empty cell among their 26 neighbours, or on the grid's faces.
///
/// Projecting these alone gives the same footprint as projecting every visible cell: the
/// visible cells form a bounded region, so a line through any of them enters and leaves that
/// region, each time through a cell next to an empty one (a line passes from cell to cell
/// through a face, an edge or a corner, so through one of the 26 neighbours) or through a
/// face of the grid. Forward along a ray, then, the first visible cell it meets and the last
/// are border cells, and so the depths a block keeps still bound its rays' visible stretch;
/// and where the ray starts inside the region (an eye within it, an orthographic camera's
/// plane cutting it) the region's border surrounds the start, so in perspective some border
/// cell reaches behind the eye (no footprint) and orthographically the border behind the
/// plane, in the same pixels, lowers the depth bound below the start. A transfer function
/// that shows everything leaves only the grid's faces to project: a 1024³ volume's 97 k cells
/// instead of its 2.1 M. Three separable passes of a 3-wide dilation of the empty flags.
fn border(cells: [usize; 3], empty: &[bool]) -> Vec<bool> {
    let [nx, ny, nz] = cells;
    // near: some cell within one step along the axes dilated so far is empty or off the grid
    // (x within each row, then y within each slab, then z; no division per cell)
    let mut near = vec![false; empty.len()];
    for (row, e) in near.chunks_mut(nx).zip(empty.chunks(nx)) {
        for x in 0..nx {
            row[x] = x == 0 || x + 1 == nx || e[x - 1] || e[x] || e[x + 1];
        }
    }
    let dilate = |src: &[bool], dst: &mut [bool], step: usize, n: usize, outer: usize| {
        // lines of `n` cells `step` apart, `outer` consecutive ones per block of n·step
        for block in 0..src.len() / (n * step) {
            let base = block * n * step;
            for c in 0..n {
                let at = base + c * step;
                for i in at..at + outer {
                    dst[i] = c == 0 || c + 1 == n || src[i - step] || src[i] || src[i + step];
                }
            }
        }
    };
    let mut y = vec![false; empty.len()];
    dilate(&near, &mut y, nx, ny, nx);
    dilate(&y, &mut near, nx * ny, nz, nx * ny);
    near.iter().zip(empty).map(|(&n, &e)| n && !e).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::accel::MacroGrid;
    use crate::camera::{Camera, Projection};
    use crate::render::index_ray;
    use crate::sampler::Filter;
    use crate::testutil::lcg;
    use crate::volume::{Geometry, Volume};

    /// Walks every pixel's ray through `grid` and checks that each visible cell it meets lies
    /// within the footprint's depths for that pixel (`what` names the case in a failure);
    /// returns how many visible cells the rays met and how many pixels the footprint leaves out.
    fn check_against_walks(
        g: &Geometry,
        grid: &MacroGrid,
        frame: &CameraFrame,
        fp: &Footprint,
        empty: &[bool],
        (w, h): (usize, usize),
        what: &str,
    ) -> (usize, usize) {
        let (mut met, mut left_out) = (0, 0);
        for py in 0..h {
            for px in 0..w {
                let (x, y) = (px as f64 + 0.5, py as f64 + 0.5);
                let Some(ray) = index_ray(g, frame, x, y) else { continue };
                let world = frame.ray(x, y);
                let depths = fp.depths(px, py);
                left_out += usize::from(depths.is_none());
                grid.walk(ray.q0, ray.dq, ray.t0, ray.t1, |ta, tb, cell| {
                    if !empty[cell] {
                        met += 1;
                        let [z0, z1] = depths.unwrap_or_else(|| {
                            panic!("{what}: pixel {px} {py} meets cell {cell} but is left out")
                        });
                        let (t0, t1) = (frame.ray_time(&world, z0 as f64), frame.ray_time(&world, z1 as f64));
                        assert!(
                            t0 as f32 <= ta && tb <= t1 as f32,
                            "{what}: pixel {px} {py}, cell {cell} at {ta}..{tb} outside {t0}..{t1}"
                        );
                    }
                    true
                });
            }
        }
        (met, left_out)
    }

    /// Every visible cell that a pixel's ray walks through lies within the footprint's depths
    /// for that pixel, whatever the camera; and the footprint leaves some rays out.
    #[test]
    fn no_ray_that_meets_a_visible_cell_is_left_out() {
        let g = Geometry::new([37, 30, 44], [0.9, 1.3, 0.7], [0.0; 3], crate::math::IDENTITY).unwrap();
        let v = Volume::from_fn(g.clone(), |_, _, _| 0u8);
        let grid = MacroGrid::build(&v, Filter::Trilinear);
        let cells = grid.cells();
        let mut seed = 11u32;
        let (w, h) = (45usize, 38usize);
        let mut culled_somewhere = false;
        for p in [0.01f32, 0.05, 0.3] {
            let mut empty: Vec<bool> = (0..grid.cell_count()).map(|_| lcg(&mut seed) >= p).collect();
            empty[grid.cell_index([18, 15, 22])] = false; // (one in the middle, at least)
            for (az, el, zoom, perspective) in [
                (20.0, -60.0, 1.3, true),
                (0.0, 0.0, 1.0, false),
                (137.0, 33.0, 2.5, true),
                (-90.0, 89.0, 0.7, false),
            ] {
                let cam = Camera::orbit(&g, az, el, 0.0, zoom, perspective).unwrap();
                let frame = cam.frame(w, h).unwrap();
                // (the volume's local frame is the world frame here)
                let fp = Footprint::new(&frame, g.spacing, cells, &empty, w, h).expect("all in front");
                let what = format!("{p} {az} {el}");
                let (met, left_out) = check_against_walks(&g, &grid, &frame, &fp, &empty, (w, h), &what);
                culled_somewhere |= left_out > 0;
                assert!(met > 0, "{p} {az} {el}: no ray meets a visible cell");
            }
        }
        assert!(culled_somewhere, "some ray is left out");
        // nothing visible: no ray is cast; everything visible: every block is
        let cam = Camera::orbit(&g, 20.0, -60.0, 0.0, 1.3, true).unwrap();
        let frame = cam.frame(w, h).unwrap();
        let none = Footprint::new(&frame, g.spacing, cells, &vec![true; grid.cell_count()], w, h).unwrap();
        assert_eq!(none.coverage(), 0.0);
        assert_eq!(none.nbytes(), w.div_ceil(BLOCK) * h.div_ceil(BLOCK) * 8);
        let zoomed = Camera::orbit(&g, 20.0, -60.0, 0.0, 4.0, false).unwrap().frame(w, h).unwrap();
        let all = Footprint::new(&zoomed, g.spacing, cells, &vec![false; grid.cell_count()], w, h).unwrap();
        assert_eq!(all.coverage(), 1.0);
    }

    /// In perspective, a visible cell at or behind the eye has no bounded image: no
    /// footprint, every ray cast. An empty cell there does not matter.
    #[test]
    fn a_visible_cell_behind_the_eye_means_no_footprint() {
        let g = Geometry::new([40, 40, 40], [1.0; 3], [0.0; 3], crate::math::IDENTITY).unwrap();
        let cells = [5, 5, 5];
        // the eye inside the volume, looking along +z from the middle
        let cam = Camera::look_at(
            [20.0, 20.0, 20.0],
            [20.0, 20.0, 60.0],
            [0.0, 1.0, 0.0],
            Projection::Perspective { view_angle: 60.0 },
        )
        .unwrap();
        let frame = cam.frame(16, 16).unwrap();
        let mut empty = vec![true; 125];
        empty[4 * 25 + 2 * 5 + 2] = false; // ahead: z cell 4
        assert!(Footprint::new(&frame, g.spacing, cells, &empty, 16, 16).is_some());
        empty[2 * 25 + 2 * 5 + 2] = false; // the cell holding the eye
        assert!(Footprint::new(&frame, g.spacing, cells, &empty, 16, 16).is_none());
        // the eye deep inside a solid visible region: only its border is projected, and that
        // surrounds the eye, so again no footprint
        let mut empty = vec![true; 125];
        for z in 1..4 {
            for y in 1..4 {
                for x in 1..4 {
                    empty[z * 25 + y * 5 + x] = false;
                }
            }
        }
        assert!(!border(cells, &empty)[2 * 25 + 2 * 5 + 2], "the eye's cell is inside the region");
        assert!(Footprint::new(&frame, g.spacing, cells, &empty, 16, 16).is_none());
    }

    #[test]
    fn the_border_is_the_visible_cells_next_to_empty_ones_or_the_grid_faces() {
        let mut seed = 7u32;
        let cells = [6usize, 5, 7];
        for p in [0.0f32, 0.2, 0.6, 0.9, 1.0] {
            let empty: Vec<bool> = (0..210).map(|_| lcg(&mut seed) >= p).collect();
            let b = border(cells, &empty);
            for (i, &bi) in b.iter().enumerate() {
                let c = [i % 6, (i / 6) % 5, i / 30];
                let mut next_to_empty = false;
                for d in 0..27 {
                    let o = [d % 3, (d / 3) % 3, d / 9];
                    let q: Vec<isize> = (0..3).map(|k| c[k] as isize + o[k] as isize - 1).collect();
                    let off = (0..3).any(|k| q[k] < 0 || q[k] >= cells[k] as isize);
                    next_to_empty |= off || empty[(q[2] * 30 + q[1] * 6 + q[0]) as usize];
                }
                assert_eq!(bi, !empty[i] && next_to_empty, "{p}: cell {c:?}");
            }
        }
    }

    /// A solid visible block, seen from outside and by orthographic cameras whose plane cuts
    /// it (rays that start inside the visible region): every ray that meets it is cast, within
    /// its depths, though only the block's border is projected.
    #[test]
    fn rays_that_start_inside_a_solid_region_are_kept() {
        let g = Geometry::new([49, 41, 57], [1.0, 0.8, 1.2], [0.0; 3], crate::math::IDENTITY).unwrap();
        let v = Volume::from_fn(g.clone(), |_, _, _| 0u8);
        let grid = MacroGrid::build(&v, Filter::Trilinear);
        let cells = grid.cells();
        let mut empty = vec![true; grid.cell_count()];
        for z in 1..6 {
            for y in 1..4 {
                for x in 1..5 {
                    empty[(z * cells[1] + y) * cells[0] + x] = false;
                }
            }
        }
        let (w, h) = (40usize, 36usize);
        let inside = [24.0, 16.0, 30.0];
        let cams = [
            Camera::orbit(&g, 40.0, 30.0, 0.0, 1.2, true).unwrap(),
            Camera::look_at(
                inside,
                [30.0, 20.0, 60.0],
                [0.0, 1.0, 0.0],
                Projection::Orthographic { parallel_scale: 30.0 },
            )
            .unwrap(),
            Camera::look_at(
                inside,
                [0.0, 40.0, 10.0],
                [0.0, 0.0, 1.0],
                Projection::Orthographic { parallel_scale: 12.0 },
            )
            .unwrap(),
        ];
        for (c, cam) in cams.iter().enumerate() {
            let frame = cam.frame(w, h).unwrap();
            let fp = Footprint::new(&frame, g.spacing, cells, &empty, w, h).expect("bounded");
            let (met, _) =
                check_against_walks(&g, &grid, &frame, &fp, &empty, (w, h), &format!("camera {c}"));
            assert!(met > 100, "camera {c}: {met} visible cells met");
        }
    }
}
