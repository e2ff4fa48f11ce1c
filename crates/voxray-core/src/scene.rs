//! Geometry that the scattering models light: opaque Lambertian triangle meshes and textured
//! planes (slice planes), held in the volume's index space, so that a ray `q0 + t·dq` of the
//! integrators meets them at the same `t` (world mm) as it meets the medium, with no
//! conversion per ray. They cast shadows onto the medium, onto the iso-surfaces and onto each
//! other, and receive them, because every shadow ray and path flight asks [`Scene::blocked`]
//! and [`Scene::closest`] as it asks the iso-surfaces.
//!
//! Memory: 76 bytes a triangle (its vertex, two edges, three world normals and the albedo)
//! plus the BVH's ~20 bytes a triangle; a plane its texture, 4 bytes a texel.

use std::sync::OnceLock;

use crate::accel::{Aabb, Bvh};
use crate::error::{invalid, Result};
use crate::math::{self, add3, cross3, dot3, f32x3, sub3, V3};
use crate::volume::Geometry;

#[derive(Debug, Clone, Copy)]
struct Triangle {
    v0: [f32; 3],
    e1: [f32; 3],
    e2: [f32; 3],
    /// world unit normals at the three vertices (the face's, where the mesh has none)
    normals: [[f32; 3]; 3],
    albedo: [f32; 3],
}

/// A plane textured with an albedo per texel (a slice's display grey, linear): texel (i, j)
/// lies at `origin + i·u + j·v` (index space); NaN texels are not part of the surface.
#[derive(Debug, Clone)]
struct Plane {
    origin: [f32; 3],
    u: [f32; 3],
    v: [f32; 3],
    /// the index-space normal (u × v) and the inverse Gram matrix of (u, v)
    n: [f32; 3],
    inv_gram: [f32; 4],
    world_normal: [f32; 3],
    size: [usize; 2],
    texels: Vec<f32>,
}

/// Where a ray meets the scene: its time, the world normal (unit, not yet turned toward the
/// ray) and the albedo.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SceneHit {
    pub t: f32,
    pub normal: V3,
    pub albedo: [f32; 3],
}

#[derive(Debug, Clone, Default)]
pub struct Scene {
    tris: Vec<Triangle>,
    bvh: OnceLock<Bvh>,
    planes: Vec<Plane>,
}

impl Scene {
    /// An empty scene; add meshes and planes in world mm.
    pub fn new() -> Self {
        Scene::default()
    }

    pub fn is_empty(&self) -> bool {
        self.tris.is_empty() && self.planes.is_empty()
    }

    /// Adds a mesh: world vertices, triangles (vertex indices), optional world vertex
    /// normals, one albedo. Degenerate triangles are dropped (no ray can meet them).
    pub fn add_mesh(
        &mut self,
        geom: &Geometry,
        vertices: &[V3],
        faces: &[[u32; 3]],
        normals: Option<&[V3]>,
        albedo: [f32; 3],
    ) -> Result<()> {
        if albedo.iter().any(|a| !(0.0..=1.0).contains(a)) {
            return invalid(format!("a mesh's colour (its albedo) must lie in [0, 1], got {albedo:?}"));
        }
        if normals.is_some_and(|n| n.len() != vertices.len()) {
            return invalid("a mesh's normals must be one per vertex");
        }
        let nv = vertices.len();
        for f in faces {
            if f.iter().any(|&i| i as usize >= nv) {
                return invalid(format!("a mesh's face {f:?} names a vertex beyond its {nv} vertices"));
            }
            let [a, b, c] = f.map(|i| vertices[i as usize]);
            if a.iter().chain(&b).chain(&c).any(|x| !x.is_finite()) {
                return invalid("a mesh's vertices must be finite");
            }
            let face = math::cross(math::sub(b, a), math::sub(c, a));
            let len = math::norm(face);
            if !(len > 0.0) {
                continue;
            }
            let fnorm = f32x3(math::scale(face, 1.0 / len));
            let vn = |i: u32| match normals {
                Some(n) => {
                    let m = n[i as usize];
                    let l = math::norm(m);
                    if l > 0.0 && l.is_finite() {
                        f32x3(math::scale(m, 1.0 / l))
                    } else {
                        fnorm
                    }
                }
                None => fnorm,
            };
            let (qa, qb, qc) =
                (f32x3(geom.world_to_index(a)), f32x3(geom.world_to_index(b)), f32x3(geom.world_to_index(c)));
            self.tris.push(Triangle {
                v0: qa,
                e1: sub3(qb, qa),
                e2: sub3(qc, qa),
                normals: [vn(f[0]), vn(f[1]), vn(f[2])],
                albedo,
            });
        }
        self.bvh = OnceLock::new();
        Ok(())
    }

    /// Adds a textured plane: texel (i, j) of the row-major `size = [nu, nv]` texture (index
    /// `j·nu + i`) lies at world `origin + i·u + j·v`; `u` and `v` orthogonal, of one length.
    pub fn add_plane(
        &mut self,
        geom: &Geometry,
        origin: V3,
        u: V3,
        v: V3,
        size: [usize; 2],
        texels: Vec<f32>,
    ) -> Result<()> {
        if size[0] * size[1] != texels.len() || size.contains(&0) {
            return invalid(format!("a plane's texture must hold {}×{} texels", size[0], size[1]));
        }
        let wn = math::cross(u, v);
        let len = math::norm(wn);
        if !(len > 0.0) || ![origin, u, v].iter().flatten().all(|x| x.is_finite()) {
            return invalid("a plane's axes must be finite and not parallel");
        }
        if texels.iter().any(|t| t.is_finite() && !(0.0..=1.0).contains(t)) {
            return invalid("a plane's texels (albedo) must lie in [0, 1]");
        }
        let (qu, qv) = (f32x3(geom.world_dir_to_index(u)), f32x3(geom.world_dir_to_index(v)));
        let (uu, uv, vv) = (dot3(qu, qu), dot3(qu, qv), dot3(qv, qv));
        let det = uu * vv - uv * uv;
        self.planes.push(Plane {
            origin: f32x3(geom.world_to_index(origin)),
            u: qu,
            v: qv,
            n: cross3(qu, qv),
            inv_gram: [vv / det, -uv / det, -uv / det, uu / det],
            world_normal: f32x3(math::scale(wn, 1.0 / len)),
            size,
            texels,
        });
        Ok(())
    }

    /// The hierarchy over every mesh's triangles, made on the first query: once per scene,
    /// however many meshes were added.
    fn bvh(&self) -> &Bvh {
        self.bvh.get_or_init(|| {
            let boxes: Vec<Aabb> = self
                .tris
                .iter()
                .map(|t| {
                    let p = [t.v0, add3(t.v0, t.e1), add3(t.v0, t.e2)];
                    let lo = [0, 1, 2].map(|k| p[0][k].min(p[1][k]).min(p[2][k]));
                    let hi = [0, 1, 2].map(|k| p[0][k].max(p[1][k]).max(p[2][k]));
                    (lo, hi)
                })
                .collect();
            Bvh::new(&boxes)
        })
    }

    /// The nearest surface along `q0 + t·dq` for `t` in `(0, tmax)`.
    pub fn closest(&self, q0: [f32; 3], dq: [f32; 3], tmax: f32) -> Option<SceneHit> {
        let mut best: Option<(f32, u32, f32, f32)> = None;
        let mut tm = tmax;
        self.bvh().traverse(q0, dq, &mut tm, |i, tm| {
            if let Some((t, u, v)) = self.tris[i as usize].hit(q0, dq, *tm) {
                *tm = t;
                best = Some((t, i, u, v));
            }
            false
        });
        let mut out = best.map(|(t, i, u, v)| {
            let tri = &self.tris[i as usize];
            let n = tri.normals;
            let w = 1.0 - u - v;
            let m = [0, 1, 2].map(|k| (w * n[0][k] + u * n[1][k] + v * n[2][k]) as f64);
            let len = math::norm(m);
            let normal = if len > 0.0 { math::scale(m, 1.0 / len) } else { n[0].map(|x| x as f64) };
            SceneHit { t, normal, albedo: tri.albedo }
        });
        for p in &self.planes {
            if let Some((t, grey)) = p.hit(q0, dq, tm) {
                tm = t;
                let normal = p.world_normal.map(|x| x as f64);
                out = Some(SceneHit { t, normal, albedo: [grey; 3] });
            }
        }
        out
    }

    /// Whether any surface lies along `q0 + t·dq` for `t` in `(0, tmax)` (a shadow ray).
    pub fn blocked(&self, q0: [f32; 3], dq: [f32; 3], tmax: f32) -> bool {
        let mut found = false;
        let mut tm = tmax;
        self.bvh().traverse(q0, dq, &mut tm, |i, tm| {
            found = self.tris[i as usize].hit(q0, dq, *tm).is_some();
            found
        });
        found || self.planes.iter().any(|p| p.hit(q0, dq, tmax).is_some())
    }

    pub fn nbytes(&self) -> usize {
        self.tris.len() * std::mem::size_of::<Triangle>()
            + self.bvh().nbytes()
            + self.planes.iter().map(|p| p.texels.len() * 4).sum::<usize>()
    }
}

impl Triangle {
    /// Möller–Trumbore: the time and barycentrics (u, v) of the hit in `(0, tmax)`.
    #[inline]
    fn hit(&self, q0: [f32; 3], dq: [f32; 3], tmax: f32) -> Option<(f32, f32, f32)> {
        let p = cross3(dq, self.e2);
        let det = dot3(self.e1, p);
        if !(det.abs() > 1e-20) {
            return None;
        }
        let inv = 1.0 / det;
        let s = sub3(q0, self.v0);
        let u = dot3(s, p) * inv;
        if !(0.0..=1.0).contains(&u) {
            return None;
        }
        let q = cross3(s, self.e1);
        let v = dot3(dq, q) * inv;
        if !(v >= 0.0 && u + v <= 1.0) {
            return None;
        }
        let t = dot3(self.e2, q) * inv;
        (t > 0.0 && t < tmax).then_some((t, u, v))
    }
}

impl Plane {
    /// The time and albedo where the ray meets the textured part in `(0, tmax)`: bilinear
    /// between the texel centres around the point, over those that are part of it.
    fn hit(&self, q0: [f32; 3], dq: [f32; 3], tmax: f32) -> Option<(f32, f32)> {
        let den = dot3(dq, self.n);
        if !(den.abs() > 1e-20) {
            return None;
        }
        let t = dot3(sub3(self.origin, q0), self.n) / den;
        if !(t > 0.0 && t < tmax) {
            return None;
        }
        let r = sub3([q0[0] + t * dq[0], q0[1] + t * dq[1], q0[2] + t * dq[2]], self.origin);
        let (ru, rv) = (dot3(r, self.u), dot3(r, self.v));
        let g = self.inv_gram;
        let (a, b) = (g[0] * ru + g[1] * rv, g[2] * ru + g[3] * rv);
        let [nu, nv] = self.size;
        if !(a > -0.5 && b > -0.5 && a < nu as f32 - 0.5 && b < nv as f32 - 0.5) {
            return None;
        }
        // (the nearest texel decides whether the point is part of the plane)
        let (i, j) = ((a + 0.5) as usize, (b + 0.5) as usize);
        if !self.texels[j * nu + i].is_finite() {
            return None;
        }
        let (a, b) = (a.clamp(0.0, (nu - 1) as f32), b.clamp(0.0, (nv - 1) as f32));
        let (i0, j0) = (a.floor() as usize, b.floor() as usize);
        let (fa, fb) = (a - i0 as f32, b - j0 as f32);
        let (mut sum, mut wsum) = (0.0f32, 0.0f32);
        for (di, wi) in [(0, 1.0 - fa), (1, fa)] {
            for (dj, wj) in [(0, 1.0 - fb), (1, fb)] {
                let (ii, jj) = ((i0 + di).min(nu - 1), (j0 + dj).min(nv - 1));
                let x = self.texels[jj * nu + ii];
                if x.is_finite() && wi * wj > 0.0 {
                    sum += wi * wj * x;
                    wsum += wi * wj;
                }
            }
        }
        let grey = if wsum > 0.0 { sum / wsum } else { self.texels[j * nu + i] };
        Some((t, grey))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::PathRng;

    fn brute(s: &Scene, q0: [f32; 3], dq: [f32; 3]) -> Option<f32> {
        s.tris.iter().filter_map(|t| t.hit(q0, dq, f32::INFINITY).map(|h| h.0)).reduce(f32::min)
    }

    /// The BVH finds what testing every triangle finds: the same nearest time, and a shadow
    /// ray blocked exactly when some triangle lies before its end.
    #[test]
    fn the_bvh_agrees_with_testing_every_triangle() {
        let geom =
            Geometry::new([20, 20, 20], [1.0, 0.5, 2.0], [3.0, -1.0, 2.0], crate::math::IDENTITY).unwrap();
        let mut rng = PathRng::new(3, 0);
        let mut r = |lo: f64, hi: f64| lo + (hi - lo) * rng.uniform() as f64;
        let mut verts = Vec::new();
        let mut faces = Vec::new();
        for i in 0..300u32 {
            let c = [r(0.0, 20.0), r(-1.0, 9.0), r(2.0, 40.0)];
            for _ in 0..3 {
                verts.push([c[0] + r(-1.5, 1.5), c[1] + r(-1.5, 1.5), c[2] + r(-1.5, 1.5)]);
            }
            faces.push([3 * i, 3 * i + 1, 3 * i + 2]);
        }
        let mut s = Scene::new();
        s.add_mesh(&geom, &verts, &faces, None, [0.5; 3]).unwrap();
        let mut hits = 0;
        for _ in 0..2000 {
            let q0 = [r(-5.0, 25.0) as f32, r(-5.0, 25.0) as f32, r(-5.0, 25.0) as f32];
            let d = math::normalize([r(-1.0, 1.0), r(-1.0, 1.0), r(-1.0, 1.0)]);
            let dq = [d[0] as f32, d[1] as f32 * 2.0, d[2] as f32 * 0.5];
            let want = brute(&s, q0, dq);
            assert_eq!(s.closest(q0, dq, f32::INFINITY).map(|h| h.t), want);
            if let Some(t) = want {
                hits += 1;
                assert!(s.blocked(q0, dq, t * 1.001) && !s.blocked(q0, dq, t * 0.999));
            } else {
                assert!(!s.blocked(q0, dq, f32::INFINITY));
            }
        }
        assert!(hits > 100, "{hits}");
    }

    /// A textured plane: met at its time, with its texel's albedo, and only where its texels
    /// are part of it.
    #[test]
    fn a_plane_shows_its_texture() {
        let geom = Geometry::new([10, 10, 10], [2.0, 2.0, 2.0], [0.0; 3], crate::math::IDENTITY).unwrap();
        let mut s = Scene::new();
        // z = 4 mm, texels 1 mm apart from (0, 0): the left half 0.2, the right half 0.6,
        // the last column missing
        let tex: Vec<f32> = (0..8 * 6)
            .map(|k| {
                if k % 8 == 7 {
                    f32::NAN
                } else if k % 8 < 4 {
                    0.2
                } else {
                    0.6
                }
            })
            .collect();
        s.add_plane(&geom, [0.0, 0.0, 4.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [8, 6], tex).unwrap();
        let at = |x: f32, y: f32| s.closest([x / 2.0, y / 2.0, -1.0], [0.0, 0.0, 0.5], f32::INFINITY);
        let h = at(1.0, 2.0).unwrap();
        assert!((h.t - 6.0).abs() < 1e-5 && (h.albedo[0] - 0.2).abs() < 1e-6 && h.normal == [0.0, 0.0, 1.0]);
        assert!((at(5.2, 2.0).unwrap().albedo[0] - 0.6).abs() < 1e-6);
        assert!((at(3.5, 2.0).unwrap().albedo[0] - 0.4).abs() < 1e-6);
        assert!(at(7.2, 2.0).is_none() && at(1.0, 6.0).is_none());
        assert!(
            s.blocked([0.5, 1.0, -1.0], [0.0, 0.0, 0.5], 6.01)
                && !s.blocked([0.5, 1.0, -1.0], [0.0, 0.0, 0.5], 5.99)
        );
    }
}
