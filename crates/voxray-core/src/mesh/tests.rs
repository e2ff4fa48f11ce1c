use std::collections::HashMap;

use super::*;
use crate::math;
use crate::volume::{Geometry, Volume};

fn field(dims: [usize; 3], spacing: [f64; 3], f: impl Fn([f64; 3]) -> f64 + Sync) -> Volume<'static, f32> {
    let g = Geometry::new(dims, spacing, [0.0; 3], math::IDENTITY).unwrap();
    let gg = g.clone();
    Volume::from_fn(g, move |x, y, z| f(gg.index_to_world([x as f64, y as f64, z as f64])) as f32)
}

#[test]
fn sphere_is_a_closed_genus_0_surface_with_the_right_area_and_volume() {
    let r = 24.0;
    let c = [31.5; 3];
    let v = field([64; 3], [1.0; 3], |p| r - math::norm(math::sub(p, c)));
    let m = marching_cubes(&v, 0.0, false).unwrap();
    m.check_closed_manifold().unwrap();
    assert_eq!(m.euler_characteristic(), 2);
    assert_eq!(m.components().1, 1);
    let area = 4.0 * std::f64::consts::PI * r * r;
    let vol = 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
    assert!((m.area() / area - 1.0).abs() < 0.01, "area {} vs {area}", m.area());
    assert!((m.volume() / vol - 1.0).abs() < 0.01, "volume {} vs {vol}", m.volume());
    // normals point outward (values above the iso-value are inside)
    for (p, nrm) in m.vertices.iter().zip(&m.normals).step_by(97) {
        let radial = math::normalize(math::sub(p.map(|x| x as f64), c));
        assert!(math::dot(radial, nrm.map(|x| x as f64)) > 0.99);
    }
}

#[test]
fn torus_has_euler_characteristic_0() {
    let (big, small) = (18.0, 7.0);
    let c = [31.5; 3];
    let v = field([64; 3], [1.0; 3], |p| {
        let d = math::sub(p, c);
        let ring = (d[0] * d[0] + d[1] * d[1]).sqrt() - big;
        small - (ring * ring + d[2] * d[2]).sqrt()
    });
    let m = marching_cubes(&v, 0.0, false).unwrap();
    m.check_closed_manifold().unwrap();
    assert_eq!(m.euler_characteristic(), 0);
    let area = 4.0 * std::f64::consts::PI.powi(2) * big * small;
    let vol = 2.0 * std::f64::consts::PI.powi(2) * big * small * small;
    assert!((m.area() / area - 1.0).abs() < 0.01, "area {} vs {area}", m.area());
    assert!((m.volume() / vol - 1.0).abs() < 0.01, "volume {} vs {vol}", m.volume());
}

/// A seeded xorshift32 generator.
fn xorshift(mut s: u32) -> impl FnMut() -> u32 {
    move || {
        s ^= s << 13;
        s ^= s >> 17;
        s ^= s << 5;
        s
    }
}

#[test]
fn random_grids_always_give_closed_manifolds() {
    // seeded random grids from 3³ to 8³ cover every face-ambiguous configuration many times
    let mut rnd = xorshift(0x1234_5678);
    for trial in 0..3000 {
        let dims = [3 + rnd() as usize % 6, 3 + rnd() as usize % 6, 3 + rnd() as usize % 6];
        let g = Geometry::unit(dims);
        let data: Vec<f32> =
            (0..dims.iter().product::<usize>()).map(|_| (rnd() % 1000) as f32 / 1000.0).collect();
        // pad the border below the iso-value so every surface is closed inside the grid
        let v0 = Volume::new(data, g.clone()).unwrap();
        let v = Volume::from_fn(g, |x, y, z| {
            if x == 0 || y == 0 || z == 0 || x == dims[0] - 1 || y == dims[1] - 1 || z == dims[2] - 1 {
                0.0
            } else {
                v0.get(x, y, z)
            }
        });
        let m = marching_cubes(&v, 0.5, false).unwrap();
        if let Err(e) = m.check_closed_manifold() {
            panic!("trial {trial} dims {dims:?}: {e}");
        }
        // the same grid unpadded but closed by marching cubes itself
        let m = marching_cubes(&v0, 0.5, true).unwrap();
        if let Err(e) = m.check_closed_manifold() {
            panic!("closed trial {trial} dims {dims:?}: {e}");
        }
    }
}

#[test]
fn shared_vertices_and_world_coordinates() {
    let d = math::rotation([0.3, 0.2, 1.0], 0.5);
    // the box (14.5 × 19 × 19.5 mm) holds the whole sphere, so its surface is closed
    let g = Geometry::new([30, 20, 14], [0.5, 1.0, 1.5], [10.0, 20.0, 30.0], d).unwrap();
    let gg = g.clone();
    let c = g.index_to_world([14.5, 9.5, 6.5]);
    let v = Volume::from_fn(g, move |x, y, z| {
        (6.0 - math::norm(math::sub(gg.index_to_world([x as f64, y as f64, z as f64]), c))) as f32
    });
    let m = marching_cubes(&v, 0.0, false).unwrap();
    m.check_closed_manifold().unwrap();
    let mut uniq = std::collections::HashSet::new();
    for p in &m.vertices {
        uniq.insert(p.map(|x| x.to_bits()));
    }
    assert_eq!(uniq.len(), m.vertices.len(), "no duplicated vertices");
    for p in m.vertices.iter().step_by(31) {
        let r = math::norm(math::sub(p.map(|x| x as f64), c));
        assert!((r - 6.0).abs() < 0.15, "{r}");
    }
}

#[test]
fn deterministic_for_any_thread_count() {
    let v = field([30, 28, 26], [1.0; 3], |p| (p[0] * 0.3).sin() + (p[1] * 0.2).cos() + p[2] * 0.01);
    let run = |k: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(k)
            .build()
            .unwrap()
            .install(|| marching_cubes(&v, 0.3, false).unwrap())
    };
    assert_eq!(run(1), run(2));
}

#[test]
fn components_and_filtering() {
    let v = field([40, 20, 20], [1.0; 3], |p| {
        let a = 5.0 - math::norm(math::sub(p, [10.0, 10.0, 10.0]));
        let b = 7.0 - math::norm(math::sub(p, [28.0, 10.0, 10.0]));
        a.max(b)
    });
    let m = marching_cubes(&v, 0.0, false).unwrap();
    assert_eq!(m.components().1, 2);
    let parts: Vec<Mesh> = (0..2).map(|k| m.keep_components(|c| c == k)).collect();
    for p in &parts {
        p.check_closed_manifold().unwrap();
    }
    let vols: Vec<f64> = parts.iter().map(|p| p.volume()).collect();
    let want = |r: f64| 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    let (small, big) = (vols[0].min(vols[1]), vols[0].max(vols[1]));
    assert!((small / want(5.0) - 1.0).abs() < 0.03 && (big / want(7.0) - 1.0).abs() < 0.03, "{vols:?}");
    assert!((vols[0] + vols[1] - m.volume()).abs() < 1e-6 * m.volume());
}

#[test]
fn closed_mode_caps_surfaces_at_the_volume_boundary() {
    // a half-space: everything above the iso-value touches four faces of the box
    let v = field([10, 12, 14], [1.0, 2.0, 0.5], |p| 5.0 - p[0]);
    let open = marching_cubes(&v, 0.0, false).unwrap();
    assert!(open.check_closed_manifold().is_err());
    let closed = marching_cubes(&v, 0.0, true).unwrap();
    closed.check_closed_manifold().unwrap();
    assert_eq!(closed.euler_characteristic(), 2);
    // the slab x ≤ 5 of the 9 × 22 × 6.5 mm box
    let want = 5.0 * 22.0 * 6.5;
    assert!((closed.volume() / want - 1.0).abs() < 0.01, "{} vs {want}", closed.volume());
    // a single slice is fine when closed
    let one = field([6, 6, 1], [1.0; 3], |p| 2.0 - math::norm(math::sub(p, [2.5, 2.5, 0.0])));
    marching_cubes(&one, 0.0, true).unwrap().check_closed_manifold().unwrap();
}

/// Corner `i` of a cell at `(i & 1, (i >> 1) & 1, i >> 2)`.
fn corner(i: usize) -> [usize; 3] {
    [i & 1, (i >> 1) & 1, i >> 2]
}

/// The Lorensen case (1–14) of a sign configuration, from invariants of the minority sign's
/// corners (their count and the cell edges between them); 0 for an empty cell.
fn mc_case(pos: [bool; 8]) -> u32 {
    let np = pos.iter().filter(|&&p| p).count();
    let set: Vec<usize> = (0..8).filter(|&c| pos[c] == (np <= 4)).collect();
    let adjacent = |a: usize, b: usize| (a ^ b).count_ones() == 1;
    let edges = |s: &[usize]| {
        s.iter()
            .flat_map(|&a| s.iter().map(move |&b| (a, b)))
            .filter(|&(a, b)| a < b && adjacent(a, b))
            .count()
    };
    let deg = |c: usize| set.iter().filter(|&&d| adjacent(c, d)).count();
    match (set.len(), edges(&set)) {
        (0, _) => 0,
        (1, _) => 1,
        (2, 1) => 2,
        (2, _) => {
            if (set[0] ^ set[1]).count_ones() == 2 {
                3
            } else {
                4
            }
        }
        (3, 2) => 5,
        (3, 1) => 6,
        (3, _) => 7,
        (4, 4) => 8,
        (4, 3) => {
            if set.iter().any(|&c| deg(c) == 3) {
                9
            } else {
                11
            }
        } // 11 and 14 are mirror twins
        (4, 2) => {
            if set.iter().all(|&c| deg(c) == 1) {
                10
            } else {
                12
            }
        }
        (4, 0) => 13,
        other => panic!("no such configuration {other:?}"),
    }
}

/// The iso-surface of the trilinear interpolant of one cell, resolved on an `r`³ grid of its
/// exact values: the reference the one-cell mesh must agree with.
fn fine_topology(v: &[f32; 8], iso: f32, r: usize) -> Vec<(usize, i64)> {
    let g = Geometry::new([r + 1; 3], [1.0 / r as f64; 3], [0.0; 3], math::IDENTITY).unwrap();
    let fine = Volume::from_fn(g, |x, y, z| {
        let t = [x as f32 / r as f32, y as f32 / r as f32, z as f32 / r as f32];
        (0..8)
            .map(|c| {
                let w: f32 = (0..3).map(|k| if corner(c)[k] == 1 { t[k] } else { 1.0 - t[k] }).product();
                w * v[c]
            })
            .sum::<f32>()
    });
    marching_cubes(&fine, iso, false).unwrap().component_topology()
}

#[test]
fn every_mc33_subcase_has_the_topology_of_the_trilinear_interpolant() {
    // Random cells, grouped by Lorensen case and subcase signature: how many ambiguous faces
    // join the minority sign and whether the cell's mesh has a tube (a tunnel). Per group,
    // a few cells are checked against the interpolant resolved on a 24³ grid, keeping only
    // cells whose reference topology is stable under a small change of the iso-value (so none
    // sits on a degenerate saddle).
    let mut bits = xorshift(0x9e37_79b9);
    let mut rnd = || (bits() >> 8) as f32 / (1u32 << 24) as f32;
    let faces: [[usize; 4]; 6] =
        [[0, 2, 6, 4], [1, 3, 7, 5], [0, 1, 5, 4], [2, 3, 7, 6], [0, 1, 3, 2], [4, 5, 7, 6]];
    let mut checked: HashMap<(u32, usize, bool), usize> = HashMap::new();
    let mut compared = 0;
    for trial in 0..60_000 {
        let shape = 1.0 + 3.0 * (trial % 4) as f32; // magnitudes from uniform to strongly skewed
                                                    // random signs, or the signs of an ambiguous case (either way round), whose rarer
                                                    // subcases need many tries
        let ambiguous: [&[usize]; 7] =
            [&[0, 3], &[0, 7], &[0, 1, 7], &[1, 2, 4], &[0, 1, 6, 7], &[0, 1, 3, 6], &[0, 3, 5, 6]];
        let pick = (rnd() * 10.0) as usize;
        let flip = rnd() < 0.5;
        let v: [f32; 8] = std::array::from_fn(|c| {
            let m = 0.02 + rnd().powf(shape);
            let up = match ambiguous.get(pick) {
                Some(set) => set.contains(&c) != flip,
                None => rnd() < 0.5,
            };
            if up {
                m
            } else {
                -m
            }
        });
        let pos = v.map(|x| x > 0.0);
        let case = mc_case(pos);
        if case == 0 {
            continue;
        }
        let minority = pos.iter().filter(|&&p| p).count() <= 4;
        let joined = faces
            .iter()
            .filter(|f| pos[f[0]] == pos[f[2]] && pos[f[1]] == pos[f[3]] && pos[f[0]] != pos[f[1]])
            .filter(|f| {
                // corners in index order, as marching cubes orders them
                let mut c = **f;
                c.sort();
                let pos_joined = super::interior::diagonal_joined([v[c[0]], v[c[1]], v[c[2]], v[c[3]]]);
                pos_joined == minority
            })
            .count();
        let cell = Volume::new(v.to_vec(), Geometry::unit([2, 2, 2])).unwrap();
        let mesh = marching_cubes(&cell, 0.0, false).unwrap();
        let topo = mesh.component_topology();
        let tube = topo.iter().any(|&(b, _)| b == 2);
        if checked.get(&(case, joined, tube)).is_some_and(|&n| n >= 4) {
            continue;
        }
        let reference = fine_topology(&v, 0.0, 24);
        if fine_topology(&v, 2e-3, 24) != reference || fine_topology(&v, -2e-3, 24) != reference {
            continue; // too close to a degenerate configuration to call
        }
        let n = checked.entry((case, joined, tube)).or_insert(0);
        assert_eq!(topo, reference, "case {case}, {joined} joined faces, values {v:?}");
        *n += 1;
        compared += 1;
    }
    // every subcase of Marching Cubes 33 came up: per case, distinct (joined faces, tunnel)
    let mut per_case: HashMap<u32, Vec<(usize, bool)>> = HashMap::new();
    for &(case, j, t) in checked.keys() {
        per_case.entry(case).or_default().push((j, t));
    }
    let mut report: Vec<_> = per_case
        .iter()
        .map(|(c, v)| {
            (*c, {
                let mut v = v.clone();
                v.sort();
                v
            })
        })
        .collect();
    report.sort();
    eprintln!("compared {compared} cells; signatures per case: {report:?}");
    // MC33's subcases: 3.1–3.2, 4.1.1–4.1.2, 6.1.1, 6.1.2, 6.2, 7.1–7.4.2, 10.1.1–10.2,
    // 12.1.1–12.3, 13.1–13.5.2
    for (case, subcases) in [(3u32, 2usize), (4, 2), (6, 3), (7, 5), (10, 3), (12, 4), (13, 6)] {
        let found = per_case.get(&case).map_or(0, |v| v.len());
        assert!(found >= subcases, "case {case}: {found} signatures, MC33 has {subcases} subcases");
        assert!(
            case == 3 || per_case[&case].iter().any(|&(_, t)| t),
            "case {case}: no cell with a tunnel came up"
        );
    }
    for case in 1..=14 {
        assert!(case == 14 || per_case.contains_key(&case), "case {case} never came up");
    }
}
