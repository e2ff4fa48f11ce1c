//! The interior ambiguity of Marching Cubes 33 (Chernyaev 1995; Lewiner et al. 2003): is the
//! region above (or below) the iso-value connected through the cell where it is not connected
//! on the cell's faces? Then the surface inside the cell is a tube joining two contour loops
//! (a tunnel), not two separate caps.
//!
//! The test here is exact for the trilinear interpolant and needs no case table. Sweep a plane
//! z = t through the cell: the interpolant restricted to it is bilinear in (x, y), so the
//! connectivity of a region within the slice is fixed by the signs of its four corners and, on
//! an ambiguous slice, by the sign of its saddle value (the asymptotic decider). That picture
//! changes only at finitely many heights: where a vertical edge crosses the iso-value and where
//! the saddle value does (a quadratic in t). One slice per interval between those events, plus
//! the two faces, describes the region completely; a bilinear region's every component holds a
//! corner, so slice components are sets of corners, and two consecutive slices' components are
//! one piece of the 3D region exactly when they share a corner (its vertical edge stays inside
//! the region between them).

/// Union–find over a few dozen nodes (a cell's corners, or its slices' corners); the root is
/// always the smallest node of a set.
pub(super) struct Dsu<const N: usize>([u8; N]);

impl<const N: usize> Dsu<N> {
    pub(super) fn new() -> Self {
        Dsu(std::array::from_fn(|i| i as u8))
    }
    pub(super) fn find(&mut self, mut i: usize) -> usize {
        while self.0[i] as usize != i {
            self.0[i] = self.0[self.0[i] as usize];
            i = self.0[i] as usize;
        }
        i
    }
    pub(super) fn union(&mut self, a: usize, b: usize) {
        let (a, b) = (self.find(a), self.find(b));
        if a != b {
            self.0[a.max(b)] = a.min(b) as u8;
        }
    }
}

/// Whether the positive corners of a bilinear square with corner values `s` (corner i at
/// (i & 1, i >> 1)), which sit on one diagonal, are joined across it: the asymptotic decider,
/// the same formula the face test of marching cubes uses, so the faces (t = 0 and t = 1) agree.
#[inline]
pub(super) fn diagonal_joined(s: [f32; 4]) -> bool {
    let (a, b, p, q) = (s[0], s[3], s[1], s[2]);
    let den = a + b - p - q;
    den != 0.0 && (a * b - p * q) / den > 0.0
}

/// Boundary regions of one sign that the cell's interior joins: `Some((a, b))` names a corner
/// of each. `v` holds the corner values minus the iso-value (corner i at (i & 1, (i >> 1) & 1,
/// i >> 2)); `above` picks the region above the iso-value (v > 0), else the one below; the
/// boundary regions are given by `region`, a representative corner per corner of that sign.
pub(super) fn interior_join(v: &[f32; 8], above: bool, region: &[usize; 8]) -> Option<(usize, usize)> {
    let inside = |x: f32| (x > 0.0) == above;
    // event heights in (0, 1)
    let mut ev = [0.0f32; 8];
    let mut ne = 0;
    let d: [f32; 4] = std::array::from_fn(|i| v[i + 4] - v[i]);
    for i in 0..4 {
        if inside(v[i]) != inside(v[i + 4]) {
            let t = v[i] / (v[i] - v[i + 4]);
            if t > 0.0 && t < 1.0 {
                ev[ne] = t;
                ne += 1;
            }
        }
    }
    // saddle value zero: s0·s3 − s1·s2 = 0 with s_i = v_i + t·d_i
    let qa = d[0] * d[3] - d[1] * d[2];
    let qb = v[0] * d[3] + v[3] * d[0] - v[1] * d[2] - v[2] * d[1];
    let qc = v[0] * v[3] - v[1] * v[2];
    let mut push = |t: f32| {
        if t > 0.0 && t < 1.0 {
            ev[ne] = t;
            ne += 1;
        }
    };
    if qa.abs() > 1e-12 * (qb.abs() + qc.abs()) {
        let disc = qb * qb - 4.0 * qa * qc;
        if disc >= 0.0 {
            let r = disc.sqrt();
            push((-qb - r) / (2.0 * qa));
            push((-qb + r) / (2.0 * qa));
        }
    } else if qb != 0.0 {
        push(-qc / qb);
    }
    let ev = &mut ev[..ne];
    ev.sort_by(f32::total_cmp);
    // slice heights: the bottom face, one inside each interval, the top face
    let mut ts = [0.0f32; 10];
    let mut nt = 1;
    let mut prev = 0.0f32;
    for &e in ev.iter().chain(std::iter::once(&1.0)) {
        if e > prev {
            ts[nt] = 0.5 * (prev + e);
            nt += 1;
            prev = e;
        }
    }
    ts[nt] = 1.0;
    nt += 1;

    // nodes: (slice j, slice corner i) → 4j + i
    let mut dsu = Dsu::<40>::new();
    let mut prev_in = [false; 4];
    for (j, &t) in ts[..nt].iter().enumerate() {
        // the faces use the corner values themselves, bit for bit as the face test does
        let s: [f32; 4] = std::array::from_fn(|i| {
            if j == 0 {
                v[i]
            } else if j == nt - 1 {
                v[i + 4]
            } else {
                v[i] + t * d[i]
            }
        });
        let is_in: [bool; 4] = std::array::from_fn(|i| inside(s[i]));
        for (a, b) in [(0, 1), (1, 3), (3, 2), (2, 0)] {
            if is_in[a] && is_in[b] {
                dsu.union(4 * j + a, 4 * j + b);
            }
        }
        // one diagonal in the region, the other out: the saddle decides
        if is_in[0] == is_in[3] && is_in[1] == is_in[2] && is_in[0] != is_in[1] {
            let pos_joined = diagonal_joined(s);
            let joined = if above { pos_joined } else { !pos_joined };
            if joined {
                let (a, b) = if is_in[0] { (0, 3) } else { (1, 2) };
                dsu.union(4 * j + a, 4 * j + b);
            }
        }
        if j > 0 {
            for i in 0..4 {
                if is_in[i] && prev_in[i] {
                    dsu.union(4 * (j - 1) + i, 4 * j + i);
                }
            }
        }
        prev_in = is_in;
    }
    let node = |c: usize| if c < 4 { c } else { 4 * (nt - 1) + (c - 4) };
    // distinct boundary regions of this sign that share a 3D component
    let mut reps = [usize::MAX; 8];
    let mut comp = [usize::MAX; 8];
    let mut n = 0;
    for c in 0..8 {
        if !inside(v[c]) || reps[..n].contains(&region[c]) {
            continue;
        }
        let k = dsu.find(node(c));
        if let Some(i) = comp[..n].iter().position(|&x| x == k) {
            return Some((reps[i], region[c]));
        }
        reps[n] = region[c];
        comp[n] = k;
        n += 1;
    }
    None
}
