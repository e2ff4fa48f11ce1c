//! Closed-form checks of the filters: each reproduces the polynomials its order promises.

use super::*;
use crate::volume::{Geometry, Volume};

fn field(dims: [usize; 3], f: impl Fn(f64, f64, f64) -> f64) -> Volume<'static, f32> {
    Volume::from_fn(Geometry::unit(dims), |x, y, z| f(x as f64, y as f64, z as f64) as f32)
}

/// Deterministic pseudo-random points strictly inside the region where the stencil does not
/// reach the clamped border.
fn interior_points(n: usize, margin: f32, count: usize) -> Vec<[f32; 3]> {
    let mut s = 0x9E37_79B9u32;
    let mut next = || {
        s ^= s << 13;
        s ^= s >> 17;
        s ^= s << 5;
        (s as f32) / (u32::MAX as f32)
    };
    let span = n as f32 - 1.0 - 2.0 * margin;
    (0..count).map(|_| [margin + span * next(), margin + span * next(), margin + span * next()]).collect()
}

#[test]
fn nearest_picks_the_closest_voxel() {
    let v = field([4, 4, 4], |x, y, z| x + 10.0 * y + 100.0 * z);
    let s = Sampler::new(&v, Filter::Nearest);
    assert_eq!(s.sample([1.4, 2.6, 0.2]), 1.0 + 30.0);
    assert_eq!(s.sample([-3.0, 9.0, 3.49]), 0.0 + 30.0 + 300.0); // clamped
}

#[test]
fn trilinear_reproduces_linear_functions() {
    let lin = |x: f64, y: f64, z: f64| 3.0 * x - 2.0 * y + 0.5 * z + 7.0;
    let v = field([8, 8, 8], lin);
    let s = Sampler::new(&v, Filter::Trilinear);
    for q in interior_points(8, 0.0, 500) {
        let want = lin(q[0] as f64, q[1] as f64, q[2] as f64) as f32;
        assert!((s.sample(q) - want).abs() < 1e-4, "{q:?}");
    }
}

#[test]
fn trilinear_does_not_reproduce_quadratics() {
    // The test above must be able to fail: a quadratic shows trilinear's error.
    let v = field([8, 8, 8], |x, _, _| x * x);
    let s = Sampler::new(&v, Filter::Trilinear);
    assert!((s.sample([3.5, 3.0, 3.0]) - 12.25).abs() > 0.2);
}

#[test]
fn catmull_rom_reproduces_quadratics_and_interpolates() {
    let quad = |x: f64, y: f64, z: f64| 0.3 * x * x - 0.2 * y * y + 0.1 * x * z + y - 2.0;
    let v = field([9, 9, 9], quad);
    let s = Sampler::new(&v, Filter::CatmullRom);
    for q in interior_points(9, 1.0, 500) {
        let want = quad(q[0] as f64, q[1] as f64, q[2] as f64) as f32;
        assert!((s.sample(q) - want).abs() < 2e-4, "{q:?}: {} vs {want}", s.sample(q));
    }
    // interpolating: passes through the samples
    assert!((s.sample([4.0, 5.0, 3.0]) - quad(4.0, 5.0, 3.0) as f32).abs() < 1e-5);
}

#[test]
fn catmull_rom_is_not_exact_for_cubics() {
    let v = field([9, 9, 9], |x, _, _| x * x * x);
    let s = Sampler::new(&v, Filter::CatmullRom);
    // (at the midpoint the error vanishes by symmetry, so look a quarter of the way)
    assert!((s.sample([4.25, 4.0, 4.0]) - 4.25f32.powi(3)).abs() > 0.05);
}

#[test]
fn bspline_reproduces_linear_functions_and_smooths() {
    let lin = |x: f64, y: f64, z: f64| -x + 4.0 * y + 2.0 * z;
    let v = field([9, 9, 9], lin);
    let s = Sampler::new(&v, Filter::BSpline);
    for q in interior_points(9, 1.0, 500) {
        let want = lin(q[0] as f64, q[1] as f64, q[2] as f64) as f32;
        assert!((s.sample(q) - want).abs() < 2e-4);
    }
    // A spike is smoothed: the B-spline does not pass through the samples (weights 1/6 2/3 1/6).
    let spike = Volume::from_fn(
        Geometry::unit([5, 5, 5]),
        |x, y, z| {
            if (x, y, z) == (2, 2, 2) {
                1.0f32
            } else {
                0.0
            }
        },
    );
    let b = Sampler::new(&spike, Filter::BSpline);
    assert!((b.sample([2.0, 2.0, 2.0]) - (2.0f32 / 3.0).powi(3)).abs() < 1e-6);
}

#[test]
fn weights_sum_to_one() {
    for f in [Filter::Nearest, Filter::Trilinear, Filter::CatmullRom, Filter::BSpline] {
        for t in [0.0f32, 0.25, 0.5, 0.99, 3.7] {
            let (_, w, n) = f.taps(t);
            let s: f32 = w[..n].iter().sum();
            assert!((s - 1.0).abs() < 1e-6, "{f:?} at {t}");
        }
    }
}

#[test]
fn nan_propagates() {
    let mut data = vec![1.0f32; 64];
    data[63] = f32::NAN; // voxel (3, 3, 3)
    let v = Volume::new(data, Geometry::unit([4, 4, 4])).unwrap();
    let s = Sampler::new(&v, Filter::Trilinear);
    assert!(s.sample([2.5, 2.5, 2.5]).is_nan());
    // the stencil of a voxel centre includes zero-weight neighbours: it touches the NaN too
    assert!(s.sample([2.0, 2.0, 2.0]).is_nan());
    assert_eq!(s.sample([0.5, 0.5, 0.5]), 1.0);
    assert_eq!(Sampler::new(&v, Filter::Nearest).sample([2.6, 2.6, 2.4]), 1.0);
}

#[test]
fn integer_types_read_natively() {
    let v = Volume::new(vec![-1000i16, 1000], Geometry::unit([2, 1, 1])).unwrap();
    let s = Sampler::new(&v, Filter::Trilinear);
    assert_eq!(s.sample([0.25, 0.0, 0.0]), -500.0);
}

/// The Marschner–Lobb test signal (1994) with its usual parameters, on [−1, 1]³.
fn marschner_lobb(x: f64, y: f64, z: f64) -> f64 {
    let (fm, alpha) = (6.0, 0.25);
    let r = (x * x + y * y).sqrt();
    let rho = (2.0 * std::f64::consts::PI * fm * (std::f64::consts::PI * r / 2.0).cos()).cos();
    (1.0 - (std::f64::consts::PI * z / 2.0).sin() + alpha * (1.0 + rho)) / (2.0 * (1.0 + alpha))
}

#[test]
fn catmull_rom_beats_trilinear_on_marschner_lobb() {
    let n = 41;
    let h = 2.0 / (n - 1) as f64;
    let c = |i: usize| -1.0 + i as f64 * h;
    let v = Volume::from_fn(Geometry::unit([n, n, n]), |x, y, z| marschner_lobb(c(x), c(y), c(z)) as f32);
    let rms = |f: Filter| {
        let s = Sampler::new(&v, f);
        let pts = interior_points(n, 2.0, 20_000);
        let e: f64 = pts
            .iter()
            .map(|q| {
                let want =
                    marschner_lobb(-1.0 + q[0] as f64 * h, -1.0 + q[1] as f64 * h, -1.0 + q[2] as f64 * h);
                (s.sample(*q) as f64 - want).powi(2)
            })
            .sum();
        (e / pts.len() as f64).sqrt()
    };
    let (lin, cr, bs) = (rms(Filter::Trilinear), rms(Filter::CatmullRom), rms(Filter::BSpline));
    assert!(cr < 0.8 * lin, "catmull-rom {cr} vs trilinear {lin}");
    // the B-spline smooths the near-Nyquist ripples away: its error is the largest
    assert!(bs > lin, "bspline {bs} vs trilinear {lin}");
}

/// `$check` on a volume of each type the AVX2 kernels take (`narrow`: the 8- and 16-bit ones;
/// `all`: float32 too), of geometry `$g` with voxels `$f` scaled into each type's range.
macro_rules! each_kernel_type {
    ($check:ident, $g:expr, $f:expr, narrow) => {{
        let (g, f) = ($g, $f);
        $check(&Volume::from_fn(g.clone(), |x, y, z| f(x, y, z) as u8));
        $check(&Volume::from_fn(g.clone(), |x, y, z| (f(x, y, z) - 125.0) as i8));
        $check(&Volume::from_fn(g.clone(), |x, y, z| (f(x, y, z) * 250.0) as u16));
        $check(&Volume::from_fn(g, |x, y, z| (f(x, y, z) * 120.0 - 15000.0) as i16));
    }};
    ($check:ident, $g:expr, $f:expr, all) => {{
        let (g, f) = ($g, $f);
        each_kernel_type!($check, g.clone(), f, narrow);
        $check(&Volume::from_fn(g, |x, y, z| f(x, y, z) * 0.37 - 20.0));
    }};
}

/// The sampler reading by gathers and by loads (where it runs the AVX2 kernels), or itself.
fn both_reads<T: Voxel>(s: Sampler<'_, T>) -> Vec<Sampler<'_, T>> {
    #[cfg(target_arch = "x86_64")]
    return vec![s.reading(super::Reads::Gathers), s.reading(super::Reads::Loads)];
    #[cfg(not(target_arch = "x86_64"))]
    vec![s]
}

#[test]
fn batches_equal_single_samples_bit_for_bit() {
    fn check<T: Voxel>(v: &Volume<'_, T>) {
        for s in both_reads(Sampler::new(v, Filter::Trilinear)) {
            check_with(v, &s);
        }
    }
    fn check_with<T: Voxel>(v: &Volume<'_, T>, s: &Sampler<'_, T>) {
        let n = v.dims();
        let mut seed = 99u32;
        let mut r = || crate::testutil::lcg(&mut seed);
        // inside, on the border, outside (clamped), and the very last cells
        let mut qs: Vec<[f32; 3]> = (0..997)
            .map(|_| {
                [r() * (n[0] + 2) as f32 - 1.0, r() * (n[1] + 2) as f32 - 1.0, r() * (n[2] + 2) as f32 - 1.0]
            })
            .collect();
        qs.extend(
            (0..40).map(|i| [(n[0] - 1) as f32 - i as f32 * 0.01, (n[1] - 1) as f32, (n[2] - 1) as f32]),
        );
        let mut out = vec![0.0f32; qs.len()];
        s.sample_batch(&qs, &mut out);
        for (q, o) in qs.iter().zip(&out) {
            assert_eq!(o.to_bits(), s.sample(*q).to_bits(), "{} at {q:?}", T::NAME);
        }
        // and eight central differences at once equal eight one at a time
        for c in qs.chunks_exact(8) {
            let soa = [0, 1, 2].map(|k| [0, 1, 2, 3, 4, 5, 6, 7].map(|l| c[l][k]));
            let g8 = s.central_difference8(&soa);
            for (l, q) in c.iter().enumerate() {
                let g = s.central_difference(*q);
                for k in 0..3 {
                    assert_eq!(g8[k][l].to_bits(), g[k].to_bits(), "{} at {q:?}", T::NAME);
                }
            }
        }
    }
    let g = Geometry::unit([13, 7, 5]);
    let f = |x: usize, y: usize, z: usize| ((x * 37 + y * 101 + z * 13) % 251) as f32;
    each_kernel_type!(check, g.clone(), f, all);
    check(&Volume::from_fn(g, |x, y, z| f(x, y, z) as f64));
}

#[test]
fn central_differences_eight_at_a_time_inside_the_grid_too() {
    // whole batches well inside the grid (where the shared-row kernel runs), some lanes on
    // or a hair off voxel centres (where a shifted coordinate may round into another cell),
    // and batches with one lane near a face (where it must not run)
    fn check<T: Voxel>(v: &Volume<'_, T>) {
        for s in both_reads(Sampler::new(v, Filter::Trilinear)) {
            check_with(v, &s);
        }
    }
    fn check_with<T: Voxel>(v: &Volume<'_, T>, s: &Sampler<'_, T>) {
        let n = v.dims();
        let mut seed = 17u32;
        let mut r = || crate::testutil::lcg(&mut seed);
        for b in 0..3000 {
            let mut q = [[0.0f32; 8]; 3];
            for (k, qk) in q.iter_mut().enumerate() {
                for (l, x) in qk.iter_mut().enumerate() {
                    let inner = 1.0 + r() * (n[k] as f32 - 4.0);
                    *x = match (b + l) % 5 {
                        0 => inner.floor(),
                        1 => inner.floor() - f32::EPSILON * inner,
                        2 => inner.floor() + 0.99999994,
                        _ => inner,
                    };
                }
            }
            if b % 7 == 0 {
                q[b % 3][b % 8] = if b % 2 == 0 { 0.4 } else { n[b % 3] as f32 - 1.6 };
            }
            let g8 = s.central_difference8(&q);
            for l in 0..8 {
                let g = s.central_difference([q[0][l], q[1][l], q[2][l]]);
                for k in 0..3 {
                    assert_eq!(g8[k][l].to_bits(), g[k].to_bits(), "{} lane {l} of {q:?}", T::NAME);
                }
            }
        }
    }
    let g = Geometry::unit([23, 19, 17]);
    let f = |x: usize, y: usize, z: usize| ((x * 37 + y * 101 + z * 13 + x * y * 7) % 251) as f32;
    each_kernel_type!(check, g, f, narrow);
}

#[test]
fn cubic_and_nearest_batches_equal_single_samples_bit_for_bit() {
    // whole batches inside the grid (where the cubic AVX2 kernel runs), some with a lane on
    // or past a face (where the scalar path, which clamps, must take them), on and off voxel
    // centres, for both cubic filters and nearest, both ways of reading and every voxel type
    fn check<T: Voxel>(v: &Volume<'_, T>) {
        let n = v.dims();
        for filter in [Filter::CatmullRom, Filter::BSpline, Filter::Nearest] {
            for s in both_reads(Sampler::new(v, filter)) {
                // (the grid's last voxel and its neighbours, where a wide read would pass the
                // data's end)
                let corner: [[f32; 8]; 3] = [0, 1, 2].map(|k| {
                    std::array::from_fn(|l| n[k] as f32 - 1.0 - 0.3 * (l % 3) as f32 + 0.4 * (l / 7) as f32)
                });
                let mut out = [0.0f32; 8];
                s.sample8(&corner, &mut out);
                for l in 0..8 {
                    let want = s.sample([corner[0][l], corner[1][l], corner[2][l]]);
                    assert_eq!(out[l].to_bits(), want.to_bits(), "{} {filter:?} corner lane {l}", T::NAME);
                }
                let mut seed = 23u32;
                let mut r = || crate::testutil::lcg(&mut seed);
                let mut inside = 0;
                for b in 0..2000 {
                    let mut q = [[0.0f32; 8]; 3];
                    for (k, qk) in q.iter_mut().enumerate() {
                        for (l, x) in qk.iter_mut().enumerate() {
                            let inner = 1.0 + r() * (n[k] as f32 - 5.0);
                            *x = match (b + l) % 4 {
                                0 => inner.floor(),
                                1 => inner.floor() - f32::EPSILON * inner,
                                _ => inner,
                            };
                        }
                    }
                    if b % 5 == 0 {
                        q[b % 3][b % 8] = [-0.7, 0.5, n[b % 3] as f32 - 2.5, n[b % 3] as f32 + 0.3][b % 4];
                    } else {
                        inside += 1;
                    }
                    let mut out = [0.0f32; 8];
                    s.sample8(&q, &mut out);
                    for l in 0..8 {
                        let want = s.sample([q[0][l], q[1][l], q[2][l]]);
                        assert_eq!(
                            out[l].to_bits(),
                            want.to_bits(),
                            "{} {filter:?} lane {l} of {q:?}",
                            T::NAME
                        );
                    }
                }
                assert!(inside > 1000);
            }
        }
    }
    let g = Geometry::unit([23, 19, 17]);
    let f = |x: usize, y: usize, z: usize| ((x * 37 + y * 101 + z * 13 + x * y * 7) % 251) as f32;
    each_kernel_type!(check, g, f, all);
}

#[test]
fn trilinear_taps_eight_at_a_time_are_for_each_tap_bit_for_bit() {
    // batches wholly inside the grid (where the kernel reads the corners at fixed offsets),
    // batches with one lane past a face or in the last cells (where taps are clamped, or the
    // last tap's read would pass the data's end), for every type and both ways of reading
    fn check<T: Voxel>(v: &Volume<'_, T>) {
        for s in both_reads(Sampler::new(v, Filter::Trilinear)) {
            check_with(v, &s);
        }
    }
    fn check_with<T: Voxel>(v: &Volume<'_, T>, s: &Sampler<'_, T>) {
        let n = v.dims();
        let mut seed = 23u32;
        let mut r = || crate::testutil::lcg(&mut seed);
        let mut fixed = 0;
        for b in 0..2000 {
            let mut q = [[0.0f32; 8]; 3];
            for (k, qk) in q.iter_mut().enumerate() {
                for x in qk.iter_mut() {
                    *x = r() * (n[k] as f32 - 1.0);
                }
            }
            match b % 4 {
                0 => q[b % 3][b % 8] = if b % 8 < 4 { -0.7 } else { n[b % 3] as f32 + 0.2 },
                1 => {
                    for (k, qk) in q.iter_mut().enumerate() {
                        qk[b % 8] = (n[k] - 1) as f32 - r() * 0.9;
                    }
                }
                _ => fixed += 1,
            }
            let Some((vals, ws)) = s.trilinear_taps8(&q) else { return };
            for l in 0..8 {
                let mut t = 0;
                s.for_each_tap([q[0][l], q[1][l], q[2][l]], |val, w| {
                    assert_eq!(vals[t][l].to_bits(), val.to_bits(), "{} tap {t} lane {l}", T::NAME);
                    assert_eq!(ws[t][l].to_bits(), w.to_bits(), "{} tap {t} lane {l}", T::NAME);
                    t += 1;
                });
                assert_eq!(t, 8);
            }
        }
        assert!(fixed > 500);
    }
    let g = Geometry::unit([13, 7, 5]);
    let f = |x: usize, y: usize, z: usize| ((x * 37 + y * 101 + z * 13) % 251) as f32;
    each_kernel_type!(check, g, f, all);
}
