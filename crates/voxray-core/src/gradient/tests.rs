use super::*;
use crate::math;
use crate::sampler::Filter;
use crate::volume::Geometry;

const SCHEMES: [GradientScheme; 4] =
    [GradientScheme::Forward, GradientScheme::Backward, GradientScheme::Central, GradientScheme::Sobel];

fn ramp_volume(a: [f64; 3]) -> (Volume<'static, f32>, Geometry) {
    let d = math::rotation([0.4, -0.2, 1.0], 0.9);
    let g = Geometry::new([9, 8, 7], [0.6, 1.3, 2.2], [5.0, -3.0, 1.0], d).unwrap();
    let gg = g.clone();
    let v = Volume::from_fn(g, move |x, y, z| {
        let w = gg.index_to_world([x as f64, y as f64, z as f64]);
        (a[0] * w[0] + a[1] * w[1] + a[2] * w[2]) as f32
    });
    let geom = v.geometry().clone();
    (v, geom)
}

#[test]
fn every_scheme_is_exact_on_a_linear_ramp_under_rotation_and_anisotropy() {
    let a = [0.7, -1.5, 2.0];
    let (v, g) = ramp_volume(a);
    let frame = GradientFrame::new(g.spacing, &g.direction);
    let s = Sampler::new(&v, Filter::Trilinear);
    for scheme in SCHEMES {
        // on the fly, at interior points between voxels
        for q in [[3.3f32, 4.1, 3.0], [2.5, 2.5, 2.5], [4.0, 3.9, 2.2]] {
            let w = frame.to_world(index_gradient(&s, q, scheme));
            for k in 0..3 {
                assert!((w[k] as f64 - a[k]).abs() < 2e-3, "{scheme:?} {q:?}: {w:?}");
            }
        }
        // on the grid, interior voxels
        let grid = grid_gradient(&v, scheme);
        let n = 9 * 8 * 7;
        let i = (3 * 8 + 4) * 9 + 4;
        for k in 0..3 {
            assert!((grid[k * n + i] as f64 - a[k]).abs() < 2e-3, "{scheme:?} grid: {}", grid[k * n + i]);
        }
    }
}

#[test]
fn central_grid_gradient_is_exact_at_the_border_too() {
    let a = [1.0, 2.0, -3.0];
    let (v, _) = ramp_volume(a);
    let grid = grid_gradient(&v, GradientScheme::Central);
    let n = 9 * 8 * 7;
    for i in [0usize, n - 1, 9 * 8 * 3] {
        for k in 0..3 {
            assert!((grid[k * n + i] as f64 - a[k]).abs() < 2e-3);
        }
    }
}

fn sampled(f: impl Fn(f64, f64, f64) -> f64, n: usize, h: f64) -> Volume<'static, f32> {
    let g = Geometry::new([n, n, n], [h; 3], [0.0; 3], math::IDENTITY).unwrap();
    Volume::from_fn(g, move |x, y, z| f(x as f64 * h, y as f64 * h, z as f64 * h) as f32)
}

/// Max gradient error over interior voxels, on a grid of step `h`.
fn max_error(scheme: GradientScheme, h: f64) -> f64 {
    let n = (8.0 / h) as usize + 1;
    let c = 4.0;
    let f =
        move |x: f64, y: f64, z: f64| (-((x - c).powi(2) + (y - c).powi(2) + (z - c).powi(2)) / 4.0).exp();
    let df = move |x: f64, y: f64, z: f64, k: usize| {
        let p = [x, y, z];
        -(p[k] - c) / 2.0 * f(x, y, z)
    };
    let v = sampled(f, n, h);
    let grid = grid_gradient(&v, scheme);
    let m = n * n * n;
    let mut e: f64 = 0.0;
    for z in 2..n - 2 {
        for y in 2..n - 2 {
            for x in 2..n - 2 {
                let i = (z * n + y) * n + x;
                for k in 0..3 {
                    let want = df(x as f64 * h, y as f64 * h, z as f64 * h, k);
                    e = e.max((grid[k * m + i] as f64 - want).abs());
                }
            }
        }
    }
    e
}

#[test]
fn error_orders_on_a_gaussian() {
    // halving h divides a first-order error by ~2 and a second-order one by ~4
    for (scheme, order) in
        [(GradientScheme::Forward, 1.0), (GradientScheme::Central, 2.0), (GradientScheme::Sobel, 2.0)]
    {
        let (e1, e2) = (max_error(scheme, 0.5), max_error(scheme, 0.25));
        let observed = (e1 / e2).log2();
        assert!((observed - order).abs() < 0.35, "{scheme:?}: order {observed:.2} ({e1:.2e} → {e2:.2e})");
    }
}

#[test]
fn sphere_distance_field_gradient_points_outward_with_unit_length() {
    let n = 33;
    let c = 16.0;
    let v = sampled(|x, y, z| ((x - c).powi(2) + (y - c).powi(2) + (z - c).powi(2)).sqrt(), n, 1.0);
    let s = Sampler::new(&v, Filter::Trilinear);
    let frame = GradientFrame::new([1.0; 3], &math::IDENTITY);
    for scheme in [GradientScheme::Central, GradientScheme::Sobel] {
        let q = [26.0f32, 16.0, 16.0];
        let g = frame.to_world(index_gradient(&s, q, scheme));
        assert!((g[0] - 1.0).abs() < 0.02 && g[1].abs() < 0.02 && g[2].abs() < 0.02, "{scheme:?} {g:?}");
    }
}

#[test]
fn to_world8_is_bit_for_bit_to_world() {
    let f = GradientFrame::new([0.7, 1.3, 2.1], &math::rotation([0.3, -1.0, 0.8], 0.9));
    let mut g = [[0.0f32; 8]; 3];
    for (k, gk) in g.iter_mut().enumerate() {
        for (i, x) in gk.iter_mut().enumerate() {
            *x = ((k * 8 + i) as f32 * 1.37).sin() * 50.0;
        }
    }
    let w = f.to_world8(&g);
    for i in 0..8 {
        let one = f.to_world([g[0][i], g[1][i], g[2][i]]);
        for k in 0..3 {
            assert_eq!(w[k][i].to_bits(), one[k].to_bits());
        }
    }
}

#[test]
fn eight_gradients_at_once_equal_eight_one_at_a_time_bit_for_bit() {
    // every scheme and filter, positions inside, on the faces and outside (clamped), over
    // voxel types the batch kernels read differently
    fn check<T: Voxel>(v: &Volume<'_, T>) {
        let n = v.dims();
        let mut seed = 41u32;
        let mut r = || crate::testutil::lcg(&mut seed);
        for filter in [Filter::Trilinear, Filter::Nearest, Filter::CatmullRom] {
            let s = Sampler::new(v, filter);
            for _ in 0..300 {
                let q: [[f32; 8]; 3] =
                    [0, 1, 2].map(|k| std::array::from_fn(|_| r() * (n[k] + 2) as f32 - 1.0));
                for scheme in SCHEMES {
                    let g8 = index_gradient8(&s, &q, scheme);
                    for l in 0..8 {
                        let g = index_gradient(&s, [q[0][l], q[1][l], q[2][l]], scheme);
                        for k in 0..3 {
                            assert_eq!(g8[k][l].to_bits(), g[k].to_bits(), "{scheme:?} {filter:?} lane {l}");
                        }
                    }
                }
            }
        }
    }
    let g = Geometry::unit([11, 9, 7]);
    let f = |x: usize, y: usize, z: usize| ((x * 37 + y * 101 + z * 13 + x * y) % 251) as f32;
    check(&Volume::from_fn(g.clone(), |x, y, z| f(x, y, z) as u8));
    check(&Volume::from_fn(g.clone(), |x, y, z| (f(x, y, z) * 120.0 - 15000.0) as i16));
    check(&Volume::from_fn(g, |x, y, z| f(x, y, z) * 0.37 - 20.0));
}
