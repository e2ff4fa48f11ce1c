//! Triangle meshes: the indirect route from a volume to a picture.
//!
//! [`marching_cubes`] extracts an iso-surface as an indexed mesh in world coordinates; the
//! rest of this module measures it (area, enclosed volume, connected components) and checks
//! that it is a closed, consistently oriented 2-manifold.

use std::collections::HashMap;

mod dividing;
mod interior;
mod marching;
pub use dividing::dividing_cubes;
pub use marching::marching_cubes;

/// An indexed triangle mesh. Triangles wind counter-clockwise seen from outside: their
/// normals point from values above the iso-value toward values below (−∇f), out of objects
/// brighter than their surroundings.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Mesh {
    pub vertices: Vec<[f32; 3]>,
    pub faces: Vec<[u32; 3]>,
    /// Unit per-vertex normals from the volume gradient (−∇f/|∇f|).
    pub normals: Vec<[f32; 3]>,
}

fn sub(a: [f32; 3], b: [f32; 3]) -> [f64; 3] {
    [(a[0] - b[0]) as f64, (a[1] - b[1]) as f64, (a[2] - b[2]) as f64]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

impl Mesh {
    /// Surface area in mm².
    pub fn area(&self) -> f64 {
        self.faces
            .iter()
            .map(|f| {
                let [a, b, c] = f.map(|i| self.vertices[i as usize]);
                let n = cross(sub(b, a), sub(c, a));
                0.5 * (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt()
            })
            .sum()
    }

    /// Enclosed volume in mm³ (divergence theorem; positive for outward winding). Meaningful
    /// for closed meshes.
    pub fn volume(&self) -> f64 {
        self.faces
            .iter()
            .map(|f| {
                let [a, b, c] = f.map(|i| self.vertices[i as usize].map(|x| x as f64));
                (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
                    + a[2] * (b[0] * c[1] - b[1] * c[0]))
                    / 6.0
            })
            .sum()
    }

    /// Connected component of every face (components numbered from 0 in order of their first
    /// face) and the number of components.
    pub fn components(&self) -> (Vec<u32>, usize) {
        let n = self.vertices.len();
        let mut parent: Vec<u32> = (0..n as u32).collect();
        fn find(p: &mut [u32], mut x: u32) -> u32 {
            while p[x as usize] != x {
                p[x as usize] = p[p[x as usize] as usize];
                x = p[x as usize];
            }
            x
        }
        for f in &self.faces {
            for k in 1..3 {
                let (a, b) = (find(&mut parent, f[0]), find(&mut parent, f[k]));
                if a != b {
                    parent[a.max(b) as usize] = a.min(b);
                }
            }
        }
        let mut label = HashMap::new();
        let ids = self
            .faces
            .iter()
            .map(|f| {
                let r = find(&mut parent, f[0]);
                let next = label.len() as u32;
                *label.entry(r).or_insert(next)
            })
            .collect();
        (ids, label.len())
    }

    /// The mesh restricted to the given components (faces kept in order, vertices renumbered).
    pub fn keep_components(&self, keep: impl Fn(u32) -> bool) -> Mesh {
        let (ids, _) = self.components();
        let mut map = vec![u32::MAX; self.vertices.len()];
        let mut out = Mesh::default();
        for (f, &c) in self.faces.iter().zip(&ids) {
            if !keep(c) {
                continue;
            }
            let g = f.map(|i| {
                if map[i as usize] == u32::MAX {
                    map[i as usize] = out.vertices.len() as u32;
                    out.vertices.push(self.vertices[i as usize]);
                    out.normals.push(self.normals.get(i as usize).copied().unwrap_or([0.0; 3]));
                }
                map[i as usize]
            });
            out.faces.push(g);
        }
        out
    }

    /// Checks that every edge lies in exactly two faces, traversed once in each direction
    /// (closed, manifold along edges, consistently oriented), and that no face is degenerate
    /// in its indices. Returns a description of the first problem.
    pub fn check_closed_manifold(&self) -> Result<(), String> {
        let mut directed: HashMap<(u32, u32), u32> = HashMap::new();
        for (fi, f) in self.faces.iter().enumerate() {
            if f[0] == f[1] || f[1] == f[2] || f[0] == f[2] {
                return Err(format!("face {fi} repeats a vertex: {f:?}"));
            }
            for k in 0..3 {
                let e = (f[k], f[(k + 1) % 3]);
                if directed.insert(e, fi as u32).is_some() {
                    return Err(format!(
                        "directed edge {e:?} is used twice (inconsistent orientation or non-manifold)"
                    ));
                }
            }
        }
        for &(a, b) in directed.keys() {
            if !directed.contains_key(&(b, a)) {
                return Err(format!("edge ({a}, {b}) has only one face: the mesh has a hole"));
            }
        }
        Ok(())
    }

    /// Per connected component: `(boundary loops, genus)`, sorted. A closed sphere is (0, 0), a
    /// disk (1, 0), an open tube (2, 0), a torus (0, 1). For an orientable surface,
    /// V − E + F = 2 − 2·genus − loops.
    pub fn component_topology(&self) -> Vec<(usize, i64)> {
        let (ids, n) = self.components();
        let mut edges: HashMap<(u32, u32), (u32, u32)> = HashMap::new(); // → (faces, component)
        let mut faces = vec![0i64; n];
        for (f, &c) in self.faces.iter().zip(&ids) {
            faces[c as usize] += 1;
            for k in 0..3 {
                let (a, b) = (f[k], f[(k + 1) % 3]);
                edges.entry((a.min(b), a.max(b))).or_insert((0, c)).0 += 1;
            }
        }
        let mut verts = vec![std::collections::HashSet::new(); n];
        for (f, &c) in self.faces.iter().zip(&ids) {
            verts[c as usize].extend(f.iter().copied());
        }
        let mut nedges = vec![0i64; n];
        // boundary loops: components of the graph of edges with one face
        let mut parent: HashMap<u32, u32> = HashMap::new();
        fn find(p: &mut HashMap<u32, u32>, x: u32) -> u32 {
            let mut r = x;
            while let Some(&q) = p.get(&r).filter(|&&q| q != r) {
                r = q;
            }
            p.insert(x, r);
            r
        }
        for (&(a, b), &(nf, c)) in &edges {
            nedges[c as usize] += 1;
            if nf == 1 {
                parent.entry(a).or_insert(a);
                parent.entry(b).or_insert(b);
                let (ra, rb) = (find(&mut parent, a), find(&mut parent, b));
                parent.insert(ra.max(rb), ra.min(rb));
            }
        }
        let mut loops = vec![std::collections::HashSet::new(); n];
        let bverts: Vec<u32> = parent.keys().copied().collect();
        let vcomp: HashMap<u32, u32> =
            self.faces.iter().zip(&ids).flat_map(|(f, &c)| f.iter().map(move |&v| (v, c))).collect();
        for v in bverts {
            let r = find(&mut parent, v);
            loops[vcomp[&v] as usize].insert(r);
        }
        let mut out: Vec<(usize, i64)> = (0..n)
            .map(|c| {
                let b = loops[c].len();
                let chi = verts[c].len() as i64 - nedges[c] + faces[c];
                (b, (2 - chi - b as i64) / 2)
            })
            .collect();
        out.sort();
        out
    }

    /// V − E + F.
    pub fn euler_characteristic(&self) -> i64 {
        let mut edges = std::collections::HashSet::new();
        for f in &self.faces {
            for k in 0..3 {
                let (a, b) = (f[k], f[(k + 1) % 3]);
                edges.insert((a.min(b), a.max(b)));
            }
        }
        let used: std::collections::HashSet<u32> = self.faces.iter().flatten().copied().collect();
        used.len() as i64 - edges.len() as i64 + self.faces.len() as i64
    }
}

#[cfg(test)]
mod tests;
