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

#[test]
fn random_grids_always_give_closed_manifolds() {
    // seeded random grids from 3³ to 8³ cover every face-ambiguous configuration many times
    let mut s = 0x1234_5678u32;
    let mut rnd = || {
        s ^= s << 13;
        s ^= s >> 17;
        s ^= s << 5;
        s
    };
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
