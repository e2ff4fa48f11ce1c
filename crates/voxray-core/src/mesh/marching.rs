//! Marching cubes without a case table, consistent across cells (Nielson & Hamann 1991).
//!
//! Every grid edge whose ends lie on different sides of the iso-value gets one vertex, shared
//! by the four cells around it. On each cell face the contour segments join those vertices;
//! a face with four crossings is ambiguous, and the asymptotic decider (the value of the
//! face's bilinear interpolant at its saddle) picks the pairing. Both cells sharing a face
//! compute that decision from the same four numbers in the same order, so the surface has no
//! cracks. Segments are oriented with the region above the iso-value on their left, which
//! makes them close into loops around each cell and gives every triangle the same outward
//! winding. The loops are fanned into triangles.
//!
//! The interior ambiguity of Marching Cubes 33 (a tunnel through the cell that joins two loops)
//! is resolved exactly by [`interior_join`]: such loops get one tube instead of two caps.

// The face loop indexes the crossing list and the corners by the same counter.
#![allow(clippy::needless_range_loop)]

use rayon::prelude::*;

/// Per z-slab of cells: triangles and the centre vertices (index space) they add.
type SlabTriangles = (Vec<[u32; 3]>, Vec<[f32; 3]>);

use super::interior::{diagonal_joined, interior_join, Dsu};
use super::Mesh;
use crate::error::{invalid, Result};
use crate::gradient::{GradientFrame, GradientScheme, GradientSource};
use crate::sampler::{Filter, Sampler};
use crate::volume::{Volume, Voxel};

/// Corner `i` of a cell sits at offset `(i & 1, (i >> 1) & 1, (i >> 2) & 1)`.
const CORNER: [[usize; 3]; 8] =
    [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [0, 0, 1], [1, 0, 1], [0, 1, 1], [1, 1, 1]];

/// The 12 cell edges as (corner, corner) with the second corner one step along an axis.
const EDGES: [(usize, usize); 12] =
    [(0, 1), (2, 3), (4, 5), (6, 7), (0, 2), (1, 3), (4, 6), (5, 7), (0, 4), (1, 5), (2, 6), (3, 7)];

/// The six faces, corners counter-clockwise seen from outside the cell.
const FACES: [[usize; 4]; 6] =
    [[0, 4, 6, 2], [1, 3, 7, 5], [0, 1, 5, 4], [2, 6, 7, 3], [0, 2, 3, 1], [4, 5, 7, 6]];

/// Whether two cell edges lie on a common face: a fan chord between two such vertices could
/// coincide with the neighbouring cell's chord and make the edge non-manifold.
fn share_face(e: usize, f: usize) -> bool {
    FACES.iter().any(|face| {
        let on = |x: usize| {
            let (a, b) = EDGES[x];
            (0..4).any(|k| {
                let (p, q) = (face[k], face[(k + 1) % 4]);
                (p, q) == (a, b) || (p, q) == (b, a)
            })
        };
        on(e) && on(f)
    })
}

/// Tags a centre vertex by its index among the slab's extra vertices until the vertex count of
/// earlier slabs is known.
const EXTRA: u32 = 1 << 31;

/// One closed contour in a cell: its vertices in order (the region above on their left), the
/// cell edges they sit on, and the boundary regions (a representative corner each) on its two
/// sides.
#[derive(Clone, Copy, Default)]
struct Loop {
    ids: [u32; 12],
    edges: [usize; 12],
    len: usize,
    above: usize,
    below: usize,
}

/// The two loops a tunnel joins: one beside each of the joined regions `ra` and `rb` (of the
/// region above when `above`). A tube's two rims face the same region of the other sign where
/// there is a choice.
fn pick_tube(loops: &[Loop], above: bool, ra: usize, rb: usize) -> Option<(usize, usize)> {
    let side = |l: &Loop| if above { l.above } else { l.below };
    let other = |l: &Loop| if above { l.below } else { l.above };
    let mut best = None;
    for (i, a) in loops.iter().enumerate().filter(|(_, l)| side(l) == ra) {
        for (j, b) in loops.iter().enumerate().filter(|(_, l)| side(l) == rb) {
            if other(a) == other(b) {
                return Some((i, j));
            }
            best = best.or(Some((i, j)));
        }
    }
    best
}

fn dist2(a: [f32; 3], b: [f32; 3]) -> f32 {
    (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)
}

/// Closes a loop with a fan, from a vertex whose chords all cross the cell's interior, or
/// from a new centre vertex where there is none (a chord along a face could coincide with the
/// neighbouring cell's and make that edge non-manifold).
fn cap(
    lp: &Loop,
    shares: &[[bool; 12]; 12],
    qs: &[[f32; 3]],
    tris: &mut Vec<[u32; 3]>,
    extra: &mut Vec<[f32; 3]>,
) {
    let (ids, le, len) = (&lp.ids, &lp.edges, lp.len);
    match (0..len).find(|&a| (2..len - 1).all(|d| !shares[le[a]][le[(a + d) % len]])) {
        Some(a) => {
            for k in 1..len - 1 {
                tris.push([ids[a], ids[(a + k + 1) % len], ids[(a + k) % len]]);
            }
        }
        None => {
            let mut c = [0.0f32; 3];
            for &id in &ids[..len] {
                let q = qs[id as usize];
                for k in 0..3 {
                    c[k] += q[k] / len as f32;
                }
            }
            let cid = EXTRA | extra.len() as u32;
            extra.push(c);
            for k in 0..len {
                tris.push([cid, ids[(k + 1) % len], ids[k]]);
            }
        }
    }
}

/// Joins two loops by a tube through the cell. Its waist is a ring of private vertices (a
/// copy of loop `a` shrunk toward the middle of the two loops): every rung then ends at a
/// private vertex, so no tube edge can coincide with an edge of a neighbouring cell, even one
/// that has a tunnel of its own beside this one.
fn tube(a: &Loop, b: &Loop, qs: &[[f32; 3]], tris: &mut Vec<[u32; 3]>, extra: &mut Vec<[f32; 3]>) {
    let centroid = |l: &Loop| {
        let mut c = [0.0f32; 3];
        for &id in &l.ids[..l.len] {
            for k in 0..3 {
                c[k] += qs[id as usize][k] / l.len as f32;
            }
        }
        c
    };
    let (ca, cb) = (centroid(a), centroid(b));
    let mid: [f32; 3] = std::array::from_fn(|k| 0.5 * (ca[k] + cb[k]));
    let mut ring = Loop { len: a.len, ..*a };
    for i in 0..a.len {
        let q = qs[a.ids[i] as usize];
        ring.ids[i] = EXTRA | extra.len() as u32;
        extra.push(std::array::from_fn(|k| 0.5 * (q[k] + mid[k])));
    }
    let mut ring_rev = ring;
    for i in 0..a.len {
        ring_rev.ids[i] = ring.ids[a.len - 1 - i];
    }
    let pos = |id: u32| if id & EXTRA != 0 { extra[(id & !EXTRA) as usize] } else { qs[id as usize] };
    // the band from `a` to the ring is an annulus: its inner rim runs the other way
    stitch(a, &ring_rev, &pos, tris);
    stitch(&ring, b, &pos, tris);
}

/// A band of `len_a + len_b` triangles between two rims. Each rim's edges keep the direction
/// a cap would give them (`ids[i + 1] → ids[i]`), so the neighbours still match; that makes the
/// band walk one rim forward and the other backward, and the shorter rung goes next.
fn stitch(a: &Loop, b: &Loop, p: &impl Fn(u32) -> [f32; 3], tris: &mut Vec<[u32; 3]>) {
    let (na, nb) = (a.len, b.len);
    // the reversed loops carry their edges as av(i) → av(i + 1)
    let av = |i: usize| a.ids[(na - i % na) % na];
    let bv = |k: usize| b.ids[(nb - k % nb) % nb];
    // start at the closest pair
    let d0 = |k: usize| dist2(p(av(0)), p(bv(k)));
    let k0 = (0..nb).min_by(|&x, &y| d0(x).total_cmp(&d0(y))).expect("a loop has vertices");
    // rung (av(i), bk(k)): A walks forward, B backward from k0
    let bk = |k: usize| bv(k0 + 2 * nb - k);
    let (mut i, mut k) = (0usize, 0usize);
    // where each rim first moved: a rim must not go full circle around one vertex of the
    // other, which would visit a rung twice (the band would pinch into a fan)
    let (mut k_first, mut i_first) = (None, None);
    while i < na || k < nb {
        let a_ok = i < na && !(i + 1 == na && k_first == Some(k));
        let b_ok = k < nb && !(k + 1 == nb && i_first == Some(i));
        let advance_a =
            if a_ok && b_ok { dist2(p(av(i + 1)), p(bk(k))) <= dist2(p(av(i)), p(bk(k + 1))) } else { a_ok };
        if advance_a {
            k_first.get_or_insert(k);
        } else {
            i_first.get_or_insert(i);
        }
        if advance_a {
            tris.push([av(i), av(i + 1), bk(k)]);
            i += 1;
        } else {
            tris.push([bk(k + 1), bk(k), av(i)]);
            k += 1;
        }
    }
}

fn edge_index(a: usize, b: usize) -> usize {
    EDGES.iter().position(|&(p, q)| (p, q) == (a, b) || (p, q) == (b, a)).expect("cell edge")
}

/// The axis (0, 1, 2) of cell edge `e`.
fn edge_axis(e: usize) -> usize {
    let (a, b) = EDGES[e];
    (a ^ b).trailing_zeros() as usize
}

/// Extracts the iso-surface `iso` of the trilinear interpolant as a mesh in world mm.
///
/// With `closed`, the grid is surrounded by a layer of values below the iso-value, so surfaces
/// that leave the volume are capped on its boundary (a hair outside it) and the mesh is
/// watertight for any input; without it they stay open there, as in classic marching cubes.
pub fn marching_cubes<T: Voxel>(volume: &Volume<'_, T>, iso: f32, closed: bool) -> Result<Mesh> {
    if !iso.is_finite() {
        return invalid(format!("iso-value must be finite, got {iso}"));
    }
    let dims = volume.dims();
    if dims.contains(&1) && !closed {
        return invalid(format!("marching cubes needs at least two voxels along every axis, got {dims:?}"));
    }
    let geom = volume.geometry();
    let pad = usize::from(closed);
    // the (possibly padded) grid the algorithm walks
    let n = dims.map(|d| d + 2 * pad);
    let stride = [1usize, n[0], n[0] * n[1]];
    // value at a point of the walked grid; the padding layer is below everything
    let data = volume.data();
    let (nx0, nxy0) = (dims[0], dims[0] * dims[1]);
    let at = |x: usize, y: usize, z: usize| -> f32 {
        if closed {
            if x == 0 || y == 0 || z == 0 || x == n[0] - 1 || y == n[1] - 1 || z == n[2] - 1 {
                return f32::NEG_INFINITY;
            }
            data[(x - 1) + (y - 1) * nx0 + (z - 1) * nxy0].to_f32()
        } else {
            data[x + y * nx0 + z * nxy0].to_f32()
        }
    };
    let above = |x: f32| x > iso; // NaN is below: it never makes a surface of its own

    // Pass 0: one bit per grid point, set above the iso-value. The later passes find crossing
    // edges and non-empty cells 64 points at a time from these words (as Flying Edges
    // classifies whole rows first) and read values only where the surface is.
    let wpr = n[0].div_ceil(64); // words per row
    let mut bits = vec![0u64; wpr * n[1] * n[2]];
    bits.par_chunks_mut(wpr).enumerate().for_each(|(r, words)| {
        let (y, z) = (r % n[1], r / n[1]);
        for x in 0..n[0] {
            if above(at(x, y, z)) {
                words[x / 64] |= 1 << (x % 64);
            }
        }
    });
    let row = |y: usize, z: usize| &bits[(z * n[1] + y) * wpr..][..wpr];
    // bit x of the result is bit x + 1 of the row (0 past its end)
    let shr1 = |w: &[u64], i: usize| (w[i] >> 1) | w.get(i + 1).map_or(0, |&v| v << 63);
    // the points of a row that have a right-hand neighbour
    let inner = |i: usize| -> u64 {
        let last = n[0] - 1; // x < last
        let lo = i * 64;
        if last <= lo {
            0
        } else if last - lo >= 64 {
            u64::MAX
        } else {
            (1u64 << (last - lo)) - 1
        }
    };

    // Pass 1: one vertex per crossing grid edge, keyed (point index · 3 + axis): generated in
    // increasing key order, so a binary search finds them.
    let slabs: Vec<Vec<(u64, [f32; 3])>> = (0..n[2])
        .into_par_iter()
        .map(|z| {
            let mut out = Vec::new();
            for y in 0..n[1] {
                let r = row(y, z);
                let ry = (y + 1 < n[1]).then(|| row(y + 1, z));
                let rz = (z + 1 < n[2]).then(|| row(y, z + 1));
                for i in 0..wpr {
                    let masks = [
                        (r[i] ^ shr1(r, i)) & inner(i),
                        ry.map_or(0, |ry| r[i] ^ ry[i]),
                        rz.map_or(0, |rz| r[i] ^ rz[i]),
                    ];
                    let mut any = masks[0] | masks[1] | masks[2];
                    while any != 0 {
                        let b = any.trailing_zeros() as usize;
                        any &= any - 1;
                        let x = i * 64 + b;
                        let p = [x, y, z];
                        let idx = x + y * stride[1] + z * stride[2];
                        let a = at(x, y, z);
                        for axis in 0..3 {
                            if masks[axis] >> b & 1 == 0 {
                                continue;
                            }
                            let mut q = p;
                            q[axis] += 1;
                            let bv = at(q[0], q[1], q[2]);
                            // a cap against the padding sits a hair outside the data
                            let t = if a == f32::NEG_INFINITY {
                                1.0 - 1e-3
                            } else if bv == f32::NEG_INFINITY {
                                1e-3
                            } else {
                                ((iso - a) / (bv - a)).clamp(0.0, 1.0)
                            };
                            let o = pad as f32;
                            let mut q = [x as f32 - o, y as f32 - o, z as f32 - o];
                            q[axis] += if t.is_finite() { t } else { 0.5 };
                            out.push(((idx as u64) * 3 + axis as u64, q));
                        }
                    }
                }
            }
            out
        })
        .collect();
    let mut keys = Vec::new();
    let mut qs: Vec<[f32; 3]> = Vec::new();
    for s in slabs {
        for (k, q) in s {
            keys.push(k);
            qs.push(q);
        }
    }
    // where each grid row's vertices start, so a lookup searches one row, not the whole list
    let rows = n[1] * n[2];
    let mut row_start = vec![0u32; rows + 1];
    {
        let mut i = 0usize;
        for (r, start) in row_start.iter_mut().enumerate() {
            while i < keys.len() && keys[i] / 3 < (r * n[0]) as u64 {
                i += 1;
            }
            *start = i as u32;
        }
    }
    let id_of = |k: u64| {
        let r = (k / 3) as usize / n[0];
        let (a, b) = (row_start[r] as usize, row_start[r + 1] as usize);
        (a + keys[a..b].binary_search(&k).expect("every crossing edge has a vertex")) as u32
    };

    // Pass 2: loops on each cell's faces → triangles. A loop whose fan would need a chord
    // between two vertices of one face gets a private centre vertex instead (tagged with the
    // top bit until the vertex count of earlier slabs is known).
    let shares: [[bool; 12]; 12] = std::array::from_fn(|e| std::array::from_fn(|f| share_face(e, f)));
    let tri_slabs: Vec<SlabTriangles> = (0..n[2] - 1)
        .into_par_iter()
        .map(|z| {
            let mut tris = Vec::new();
            let mut extra: Vec<[f32; 3]> = Vec::new();
            let mut next = [usize::MAX; 12];
            let mut active = Vec::new();
            for y in 0..n[1] - 1 {
                // the cells of this row whose corners are not all on one side
                let (r00, r10, r01, r11) = (row(y, z), row(y + 1, z), row(y, z + 1), row(y + 1, z + 1));
                active.clear();
                for i in 0..wpr {
                    let or = r00[i] | r10[i] | r01[i] | r11[i];
                    let and = r00[i] & r10[i] & r01[i] & r11[i];
                    let or1 = shr1(r00, i) | shr1(r10, i) | shr1(r01, i) | shr1(r11, i);
                    let and1 = shr1(r00, i) & shr1(r10, i) & shr1(r01, i) & shr1(r11, i);
                    let mut m = (or | or1) & !(and & and1) & inner(i);
                    while m != 0 {
                        active.push(i * 64 + m.trailing_zeros() as usize);
                        m &= m - 1;
                    }
                }
                for &x in &active {
                    let base = x + y * stride[1] + z * stride[2];
                    let corner_index = |c: usize| {
                        base + CORNER[c][0] * stride[0] + CORNER[c][1] * stride[1] + CORNER[c][2] * stride[2]
                    };
                    let v: [f32; 8] = std::array::from_fn(|c| {
                        at(x + CORNER[c][0], y + CORNER[c][1], z + CORNER[c][2]) - iso
                    });
                    let pos: [bool; 8] = std::array::from_fn(|c| v[c] > 0.0);
                    if pos.iter().all(|&p| p) || pos.iter().all(|&p| !p) {
                        continue;
                    }
                    next.fill(usize::MAX);
                    // corners joined on the cell's boundary: along edges, and across an
                    // ambiguous face as its decider says
                    let mut region = Dsu::<8>::new();
                    for (a, b) in EDGES {
                        if pos[a] == pos[b] {
                            region.union(a, b);
                        }
                    }
                    for face in FACES {
                        // crossings in counter-clockwise order: (cell edge, is exit)
                        let mut cross = [(0usize, false); 4];
                        let mut m = 0;
                        for k in 0..4 {
                            let (a, b) = (face[k], face[(k + 1) % 4]);
                            if pos[a] != pos[b] {
                                cross[m] = (edge_index(a, b), pos[a]);
                                m += 1;
                            }
                        }
                        let link = |next: &mut [usize; 12], from: usize, to: usize| {
                            next[cross[from].0] = cross[to].0
                        };
                        match m {
                            0 => {}
                            2 => {
                                let (xi, ei) = if cross[0].1 { (0, 1) } else { (1, 0) };
                                link(&mut next, xi, ei);
                            }
                            4 => {
                                // asymptotic decider on the canonical corner order (global
                                // index order), identical in both cells that share the face
                                let mut c = face;
                                c.sort_by_key(|&k| corner_index(k));
                                let connected = diagonal_joined([v[c[0]], v[c[1]], v[c[2]], v[c[3]]]);
                                for k in 0..4 {
                                    if cross[k].1 {
                                        // exit → the following entry if the region above is
                                        // connected across the face, else the preceding one
                                        let to = if connected { (k + 1) % 4 } else { (k + 3) % 4 };
                                        link(&mut next, k, to);
                                    }
                                }
                                // the diagonal whose sign the decider joins
                                let (a, b) = if pos[face[0]] == connected {
                                    (face[0], face[2])
                                } else {
                                    (face[1], face[3])
                                };
                                region.union(a, b);
                            }
                            _ => unreachable!("a face has 0, 2 or 4 crossings"),
                        }
                    }
                    let region: [usize; 8] = std::array::from_fn(|c| region.find(c));
                    // follow the loops (at most four: each has three edges or more)
                    let mut loops = [Loop::default(); 4];
                    let mut nl = 0;
                    let mut seen = [false; 12];
                    for start in 0..12 {
                        if next[start] == usize::MAX || seen[start] {
                            continue;
                        }
                        let lp = &mut loops[nl];
                        nl += 1;
                        let mut e = start;
                        while !seen[e] {
                            seen[e] = true;
                            let (ca, _) = EDGES[e];
                            let key = (corner_index(ca) as u64) * 3 + edge_axis(e) as u64;
                            lp.ids[lp.len] = id_of(key);
                            lp.edges[lp.len] = e;
                            lp.len += 1;
                            e = next[e];
                        }
                        let (a, b) = EDGES[start];
                        let (p, q) = if pos[a] { (a, b) } else { (b, a) };
                        lp.above = region[p];
                        lp.below = region[q];
                    }
                    // Marching Cubes 33's interior test: a tunnel of either region turns the
                    // caps of the two loops it joins into one tube.
                    let mut tunnel = None;
                    // (not in the caps against the padding or at NaN voxels: their corner
                    // values are no trilinear function)
                    let finite = v.iter().all(|x| x.is_finite());
                    for above in [true, false].into_iter().filter(|_| finite) {
                        let mut reps = region.iter().zip(pos).filter(|&(_, p)| p == above).map(|(r, _)| *r);
                        let first = reps.next();
                        if !reps.any(|r| Some(r) != first) {
                            continue; // one region of this sign: nothing to join
                        }
                        if let Some((ra, rb)) = interior_join(&v, above, &region) {
                            tunnel = pick_tube(&loops[..nl], above, ra, rb);
                            break;
                        }
                    }
                    for (i, lp) in loops[..nl].iter().enumerate() {
                        match tunnel {
                            Some((a, b)) if i == a => tube(lp, &loops[b], &qs, &mut tris, &mut extra),
                            Some((_, b)) if i == b => {}
                            _ => cap(lp, &shares, &qs, &mut tris, &mut extra),
                        }
                    }
                }
            }
            (tris, extra)
        })
        .collect();
    let mut faces: Vec<[u32; 3]> = Vec::new();
    for (tris, extra) in tri_slabs {
        let offset = qs.len() as u32;
        faces.extend(
            tris.into_iter().map(|t| t.map(|i| if i & EXTRA != 0 { offset + (i & !EXTRA) } else { i })),
        );
        qs.extend(extra);
    }

    // World positions and normals (−∇f through trilinear central differences).
    let sampler = Sampler::new(volume, Filter::Trilinear);
    let grad =
        GradientSource::OnTheFly(GradientScheme::Central, GradientFrame::new(geom.spacing, &geom.direction));
    let (vertices, normals): (Vec<[f32; 3]>, Vec<[f32; 3]>) = qs
        .par_iter()
        .map(|q| {
            let w = geom.index_to_world([q[0] as f64, q[1] as f64, q[2] as f64]);
            let g = grad.world(&sampler, *q);
            let l = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
            let nrm = if l > 0.0 { [-g[0] / l, -g[1] / l, -g[2] / l] } else { [0.0; 3] };
            ([w[0] as f32, w[1] as f32, w[2] as f32], nrm)
        })
        .unzip();
    Ok(Mesh { vertices, faces, normals })
}
