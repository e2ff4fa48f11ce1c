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
//! Known limitation: the interior ambiguity of Marching Cubes 33 (a tunnel through the cell
//! that joins two loops) is not resolved; such cells get two caps instead of a tube. The mesh
//! is still closed and manifold.

// The face loop indexes the crossing list and the corners by the same counter.
#![allow(clippy::needless_range_loop)]

use rayon::prelude::*;

/// Per z-slab of cells: triangles and the centre vertices (index space) they add.
type SlabTriangles = (Vec<[u32; 3]>, Vec<[f32; 3]>);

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

    // Pass 1: one vertex per crossing grid edge, keyed (point index · 3 + axis): generated in
    // increasing key order, so a binary search finds them.
    let slabs: Vec<Vec<(u64, [f32; 3])>> = (0..n[2])
        .into_par_iter()
        .map(|z| {
            let mut out = Vec::new();
            for y in 0..n[1] {
                for x in 0..n[0] {
                    let p = [x, y, z];
                    let i = x + y * stride[1] + z * stride[2];
                    let a = at(x, y, z);
                    for axis in 0..3 {
                        if p[axis] + 1 >= n[axis] {
                            continue;
                        }
                        let mut q = p;
                        q[axis] += 1;
                        let b = at(q[0], q[1], q[2]);
                        if above(a) != above(b) {
                            // a cap against the padding sits a hair outside the data
                            let t = if a == f32::NEG_INFINITY {
                                1.0 - 1e-3
                            } else if b == f32::NEG_INFINITY {
                                1e-3
                            } else {
                                ((iso - a) / (b - a)).clamp(0.0, 1.0)
                            };
                            let o = pad as f32;
                            let mut q = [x as f32 - o, y as f32 - o, z as f32 - o];
                            q[axis] += if t.is_finite() { t } else { 0.5 };
                            out.push(((i as u64) * 3 + axis as u64, q));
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
    let id_of = |k: u64| keys.binary_search(&k).expect("every crossing edge has a vertex") as u32;

    // Pass 2: loops on each cell's faces → triangles. A loop whose fan would need a chord
    // between two vertices of one face gets a private centre vertex instead (tagged with the
    // top bit until the vertex count of earlier slabs is known).
    const EXTRA: u32 = 1 << 31;
    let shares: [[bool; 12]; 12] = std::array::from_fn(|e| std::array::from_fn(|f| share_face(e, f)));
    let tri_slabs: Vec<SlabTriangles> = (0..n[2] - 1)
        .into_par_iter()
        .map(|z| {
            let mut tris = Vec::new();
            let mut extra: Vec<[f32; 3]> = Vec::new();
            let mut next = [usize::MAX; 12];
            for y in 0..n[1] - 1 {
                for x in 0..n[0] - 1 {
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
                                let (a, b, p, q) = (v[c[0]], v[c[3]], v[c[1]], v[c[2]]);
                                let den = a + b - p - q;
                                let connected = den != 0.0 && (a * b - p * q) / den > 0.0;
                                for k in 0..4 {
                                    if cross[k].1 {
                                        // exit → the following entry if the region above is
                                        // connected across the face, else the preceding one
                                        let to = if connected { (k + 1) % 4 } else { (k + 3) % 4 };
                                        link(&mut next, k, to);
                                    }
                                }
                            }
                            _ => unreachable!("a face has 0, 2 or 4 crossings"),
                        }
                    }
                    // follow the loops
                    let mut seen = [false; 12];
                    for start in 0..12 {
                        if next[start] == usize::MAX || seen[start] {
                            continue;
                        }
                        let mut lp = [0u32; 12];
                        let mut le = [0usize; 12];
                        let mut len = 0;
                        let mut e = start;
                        while !seen[e] {
                            seen[e] = true;
                            let (ca, _) = EDGES[e];
                            let key = (corner_index(ca) as u64) * 3 + edge_axis(e) as u64;
                            lp[len] = id_of(key);
                            le[len] = e;
                            len += 1;
                            e = next[e];
                        }
                        // a fan apex whose chords all cross the cell's interior
                        let apex =
                            (0..len).find(|&a| (2..len - 1).all(|d| !shares[le[a]][le[(a + d) % len]]));
                        match apex {
                            Some(a) => {
                                for k in 1..len - 1 {
                                    tris.push([lp[a], lp[(a + k + 1) % len], lp[(a + k) % len]]);
                                }
                            }
                            None => {
                                let mut c = [0.0f32; 3];
                                for &id in &lp[..len] {
                                    let q = qs[id as usize];
                                    for k in 0..3 {
                                        c[k] += q[k] / len as f32;
                                    }
                                }
                                let cid = EXTRA | extra.len() as u32;
                                extra.push(c);
                                for k in 0..len {
                                    tris.push([cid, lp[(k + 1) % len], lp[k]]);
                                }
                            }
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
