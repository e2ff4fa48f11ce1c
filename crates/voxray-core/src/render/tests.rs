//! Closed-form tests of the whole ray caster: each compares a render with an answer known
//! without it, and each can fail.

use super::*;
use crate::camera::Projection;
use crate::classify::TransferFunction;
use crate::classify::{Classification, Classifier};
use crate::gradient::GradientScheme;
use crate::integrate::{Compositing, IsoSurface, OpticalModel, ProjectionKind};
use crate::math::{self, V3};
use crate::rng::pixel_jitter;
use crate::sampler::Filter;
use crate::shade::Shading;
use crate::volume::Geometry;

fn constant(dims: [usize; 3], spacing: V3, value: f32) -> Volume<'static, f32> {
    let g = Geometry::new(dims, spacing, [0.0; 3], math::IDENTITY).unwrap();
    Volume::from_fn(g, |_, _, _| value)
}

/// Orthographic camera looking through the box centre along `axis` (0, 1, 2), from the + side.
fn axis_camera(g: &Geometry, axis: usize) -> Camera {
    let b = g.world_bounds();
    let c = [(b[0] + b[1]) / 2.0, (b[2] + b[3]) / 2.0, (b[4] + b[5]) / 2.0];
    let mut pos = c;
    pos[axis] += 1000.0;
    let up = if axis == 1 { [0.0, 0.0, 1.0] } else { [0.0, 1.0, 0.0] };
    Camera::look_at(pos, c, up, Projection::Orthographic { parallel_scale: 0.5 }).unwrap()
}

fn flat_tf(rgb: [f32; 3], alpha: f32) -> TransferFunction {
    TransferFunction::new(vec![(0.0, rgb)], vec![(0.0, alpha)]).unwrap()
}

/// The largest difference between two images, over every channel of every pixel.
pub(super) fn max_abs_diff(a: &Image, b: &Image) -> f32 {
    a.rgba.iter().zip(&b.rgba).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max)
}

fn settings(step: f64) -> RenderSettings {
    RenderSettings { width: 4, height: 4, step: Some(step), ..Default::default() }
}

#[test]
fn constant_slab_matches_closed_form_for_any_step() {
    let (c, alpha) = ([0.9f32, 0.5, 0.2], 0.05f32);
    let v = constant([9, 9, 9], [1.0; 3], 1.0);
    let cls = Classifier::new(vec![flat_tf(c, alpha)], 1.0).unwrap();
    let cam = axis_camera(v.geometry(), 2);
    let l = 8.0f32; // voxel centres span 8 mm
    let want_a = 1.0 - (1.0 - alpha).powf(l / 1.0);
    for step in [0.1, 0.5, 1.0, 0.37, 1.7] {
        for seed in 0..3 {
            let st = RenderSettings { seed, early_termination: 1.0, ..settings(step) };
            let img = render(&v, &cam, Some(&cls), &st, None).unwrap();
            for y in 0..4 {
                for x in 0..4 {
                    let p = img.pixel(x, y);
                    assert!((p[3] - want_a).abs() < 1e-3, "step {step}: alpha {} vs {want_a}", p[3]);
                    for k in 0..3 {
                        assert!((p[k] - c[k] * want_a).abs() < 1e-3, "step {step}: rgb {p:?}");
                    }
                }
            }
        }
    }
}

#[test]
fn density_scale_multiplies_the_extinction() {
    // a slab of length L: A = 1 − e^(−s·κ·L) = 1 − (1 − α)^(s·L)
    let (c, alpha, l) = ([0.9f32, 0.5, 0.2], 0.05f32, 8.0f32);
    let v = constant([9, 9, 9], [1.0; 3], 1.0);
    let cls = Classifier::new(vec![flat_tf(c, alpha)], 1.0).unwrap();
    let cam = axis_camera(v.geometry(), 2);
    for density in [0.25, 1.0, 3.0] {
        let st = RenderSettings { density_scale: density, early_termination: 1.0, ..settings(0.37) };
        let p = render(&v, &cam, Some(&cls), &st, None).unwrap().pixel(1, 1);
        let want = 1.0 - (1.0 - alpha).powf(density as f32 * l);
        assert!((p[3] - want).abs() < 1e-3, "density {density}: alpha {} vs {want}", p[3]);
        assert!((p[0] - c[0] * want).abs() < 1e-3, "density {density}: {p:?}");
    }
}

#[test]
fn constant_slab_with_anisotropic_spacing_along_every_axis() {
    let alpha = 0.1f32;
    let v = constant([6, 7, 5], [1.0, 1.0, 3.0], 0.0);
    // opacity per unit distance: the smallest spacing, 1 mm
    let cls = Classifier::new(vec![flat_tf([1.0; 3], alpha)], 1.0).unwrap();
    for axis in 0..3 {
        let l = [5.0f32, 6.0, 12.0][axis];
        let want = 1.0 - (1.0 - alpha).powf(l);
        for step in [0.1, 0.37, 1.7] {
            for classification in [Classification::Post, Classification::PreIntegrated] {
                let st = RenderSettings { early_termination: 1.0, classification, ..settings(step) };
                let img = render(&v, &axis_camera(v.geometry(), axis), Some(&cls), &st, None).unwrap();
                let a = img.pixel(1, 2)[3];
                assert!((a - want).abs() < 1e-3, "axis {axis} step {step} {classification:?}: {a} vs {want}");
            }
        }
    }
}

#[test]
fn absorption_and_emission_only_slabs() {
    let (c, alpha) = ([0.2f32, 0.4, 0.8], 0.2f32);
    let v = constant([5, 5, 11], [1.0; 3], 0.0);
    let cls = Classifier::new(vec![flat_tf(c, alpha)], 1.0).unwrap();
    let cam = axis_camera(v.geometry(), 2);
    let l = 10.0f32;
    let kappa = -(1.0 - alpha).ln();
    let bg = [0.5f32, 0.25, 1.0];
    for step in [0.3, 1.0] {
        let st = RenderSettings {
            optical: OpticalModel::Absorption,
            background: bg,
            early_termination: 1.0,
            ..settings(step)
        };
        let p = render(&v, &cam, Some(&cls), &st, None).unwrap().pixel(2, 2);
        let a = 1.0 - (-kappa * l).exp();
        assert!((p[3] - a).abs() < 1e-4);
        for k in 0..3 {
            // black particles: only the dimmed background remains
            assert!((p[k] - (1.0 - a) * bg[k]).abs() < 1e-4);
        }
        let st = RenderSettings { optical: OpticalModel::Emission, ..settings(step) };
        let p = render(&v, &cam, Some(&cls), &st, None).unwrap().pixel(2, 2);
        assert_eq!(p[3], 0.0);
        for k in 0..3 {
            let want = c[k] * kappa * l; // may exceed 1: not clamped
            assert!((p[k] - want).abs() < 1e-3 * want.max(1.0), "{} vs {want}", p[k]);
        }
    }
}

#[test]
fn front_to_back_equals_back_to_front() {
    // A non-constant volume, a perspective view, several TFs.
    let g =
        Geometry::new([20, 18, 16], [1.0, 0.8, 1.3], [3.0, -2.0, 1.0], math::rotation([1.0, 2.0, 0.5], 0.4))
            .unwrap();
    let v = Volume::from_fn(g, |x, y, z| {
        ((x as f32 * 0.7).sin() + (y as f32 * 0.3).cos() + z as f32 * 0.05) * 100.0
    });
    let tf = TransferFunction::new(
        vec![(-100.0, [1.0, 0.0, 0.0]), (0.0, [0.0, 1.0, 0.0]), (150.0, [0.2, 0.3, 1.0])],
        vec![(-200.0, 0.0), (0.0, 0.3), (100.0, 0.05), (200.0, 0.6)],
    )
    .unwrap();
    let cls = Classifier::new(vec![tf], 1.0).unwrap();
    let cam = Camera::orbit(v.geometry(), 30.0, 20.0, 0.0, 1.0, true).unwrap();
    // the front-to-back image, and how far back to front differs from it
    let both_ways = |base: &RenderSettings| {
        let f2b = render(&v, &cam, Some(&cls), base, None).unwrap();
        let b2f = RenderSettings { compositing: Compositing::BackToFront, ..base.clone() };
        let b2f = render(&v, &cam, Some(&cls), &b2f, None).unwrap();
        let d = max_abs_diff(&f2b, &b2f);
        (f2b, d)
    };
    for filter in [Filter::Trilinear, Filter::CatmullRom] {
        let base =
            RenderSettings { width: 24, height: 20, filter, early_termination: 1.0, ..Default::default() };
        let (f2b, max_diff) = both_ways(&base);
        assert!(max_diff < 1e-4, "{max_diff}");
        assert!(f2b.rgba.iter().skip(3).step_by(4).any(|&a| a > 0.5), "the scene is not empty");
    }
    // Shaded too: front to back shades its samples eight at a time after compositing their
    // opacity, back to front one by one as it goes; every gradient source, with the table
    // (post-classification) and without it (pre-classification), larger images so that rays
    // gather many shaded samples.
    for (shading, gradient, cache, classification) in [
        (Shading::lambert(), GradientScheme::Central, false, Classification::Post),
        (Shading::phong(), GradientScheme::Central, false, Classification::Post),
        (Shading::phong(), GradientScheme::Central, true, Classification::Post),
        (Shading::phong(), GradientScheme::Sobel, false, Classification::Post),
        (Shading::phong(), GradientScheme::Central, false, Classification::Pre),
        (Shading::phong(), GradientScheme::Central, false, Classification::PreIntegrated),
    ] {
        let base = RenderSettings {
            width: 40,
            height: 36,
            early_termination: 1.0,
            shading,
            gradient,
            gradient_cache: cache,
            classification,
            step: Some(0.4),
            ..Default::default()
        };
        let (f2b, max_diff) = both_ways(&base);
        assert!(max_diff < 1e-4, "{shading:?} {gradient:?} cache {cache} {classification:?}: {max_diff}");
        let unshaded =
            render(&v, &cam, Some(&cls), &RenderSettings { shading: Shading::NONE, ..base.clone() }, None)
                .unwrap();
        let shade_diff = max_abs_diff(&f2b, &unshaded);
        assert!(shade_diff > 0.05, "shading shows: {shade_diff}");
    }
}

#[test]
fn early_termination_stops_at_the_threshold() {
    let v = constant([5, 5, 41], [1.0; 3], 0.0);
    let cls = Classifier::new(vec![flat_tf([1.0; 3], 0.5)], 1.0).unwrap();
    let cam = axis_camera(v.geometry(), 2);
    let full =
        render(&v, &cam, Some(&cls), &RenderSettings { early_termination: 1.0, ..settings(1.0) }, None)
            .unwrap();
    let et = render(&v, &cam, Some(&cls), &RenderSettings { early_termination: 0.9, ..settings(1.0) }, None)
        .unwrap();
    let (a_full, a_et) = (full.pixel(1, 1)[3], et.pixel(1, 1)[3]);
    assert!(a_full > 0.999);
    assert!((0.9..0.96).contains(&a_et), "{a_et}");
}

#[test]
fn mip_nearest_axis_aligned_equals_max_along_axis() {
    let (nx, ny, nz) = (7usize, 5usize, 9usize);
    let g = Geometry::unit([nx, ny, nz]);
    let v = Volume::from_fn(g.clone(), |x, y, z| ((x * 37 + y * 11 + z * 53) % 17) as u8 * 10);
    // Orthographic view down −z, pixel centres on voxel centres.
    let c = [(nx - 1) as f64 / 2.0, (ny - 1) as f64 / 2.0, (nz - 1) as f64 / 2.0];
    let cam = Camera::look_at(
        [c[0], c[1], 100.0],
        c,
        [0.0, 1.0, 0.0],
        Projection::Orthographic { parallel_scale: ny as f64 / 2.0 },
    )
    .unwrap();
    for kind in [ProjectionKind::Max, ProjectionKind::Min] {
        let st = RenderSettings {
            width: nx,
            height: ny,
            mode: Mode::Projection(kind),
            filter: Filter::Nearest,
            window_level: Some((1.0, 0.5)), // grey = v
            ..Default::default()
        };
        let img = render(&v, &cam, None, &st, None).unwrap();
        for py in 0..ny {
            for px in 0..nx {
                let y = ny - 1 - py; // image rows go down, +y goes up
                let col = (0..nz).map(|z| v.get(px, y, z) as f32);
                let want = if kind == ProjectionKind::Max {
                    col.fold(f32::MIN, f32::max)
                } else {
                    col.fold(f32::MAX, f32::min)
                };
                let grey = want.clamp(0.0, 1.0);
                assert_eq!(img.pixel(px, py), [grey, grey, grey, 1.0]);
            }
        }
        // with the raw value range, the exact values come through a wide window
        let st = RenderSettings { window_level: Some((256.0, 128.0)), ..st };
        let img = render(&v, &cam, None, &st, None).unwrap();
        for px in 0..nx {
            let col = (0..nz).map(|z| v.get(px, ny - 1, z) as f32);
            let want = if kind == ProjectionKind::Max {
                col.fold(f32::MIN, f32::max)
            } else {
                col.fold(f32::MAX, f32::min)
            };
            assert_eq!(img.pixel(px, 0)[0], want / 256.0);
        }
    }
}

#[test]
fn average_projection_of_a_linear_ramp() {
    let g = Geometry::unit([3, 3, 11]);
    let v = Volume::from_fn(g.clone(), |_, _, z| z as f32);
    let cam = axis_camera(&g, 2);
    let st = RenderSettings {
        mode: Mode::Projection(ProjectionKind::Average),
        window_level: Some((10.0, 5.0)),
        ..settings(0.37)
    };
    let p = render(&v, &cam, None, &st, None).unwrap().pixel(1, 1);
    assert!((p[0] - 0.5).abs() < 1e-4, "{p:?}"); // mean of z over [0, 10] is 5
}

#[test]
fn misses_have_zero_alpha_and_the_background() {
    let v = constant([4, 4, 4], [1.0; 3], 0.0);
    let cls = Classifier::new(vec![flat_tf([1.0; 3], 1.0)], 1.0).unwrap();
    let cam = Camera::look_at(
        [100.0, 100.0, 100.0],
        [200.0, 100.0, 100.0],
        [0.0, 1.0, 0.0],
        Projection::Perspective { view_angle: 10.0 },
    )
    .unwrap();
    let st = RenderSettings { background: [0.1, 0.2, 0.3], ..settings(0.5) };
    assert_eq!(render(&v, &cam, Some(&cls), &st, None).unwrap().pixel(0, 0), [0.1, 0.2, 0.3, 0.0]);
    let st = RenderSettings { mode: Mode::Projection(ProjectionKind::Max), ..st };
    assert_eq!(render(&v, &cam, None, &st, None).unwrap().pixel(3, 3)[3], 0.0);
}

#[test]
fn nan_voxels_are_empty() {
    let g = Geometry::unit([5, 5, 5]);
    let v = Volume::from_fn(g.clone(), |_, _, _| f32::NAN);
    let cls = Classifier::new(vec![flat_tf([1.0; 3], 0.5)], 1.0).unwrap();
    let img = render(&v, &axis_camera(&g, 2), Some(&cls), &settings(0.5), None).unwrap();
    assert!(img.rgba.iter().all(|x| *x == 0.0));
}

#[test]
fn identical_for_any_thread_count_and_run() {
    let g = Geometry::new([24, 20, 16], [1.0, 1.0, 2.0], [0.0; 3], math::IDENTITY).unwrap();
    let v = Volume::from_fn(g, |x, y, z| ((x * y + z * 7) % 50) as u16);
    let cls = Classifier::new(vec![TransferFunction::ramp(0.0, 50.0, 0.3).unwrap()], 1.0).unwrap();
    let cam = Camera::orbit(v.geometry(), 10.0, 30.0, 5.0, 1.2, true).unwrap();
    let st = RenderSettings { width: 37, height: 29, seed: 42, ..Default::default() };
    let run_with = |st: &RenderSettings, n: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap()
            .install(|| render(&v, &cam, Some(&cls), st, None).unwrap())
    };
    let run = |n: usize| run_with(&st, n);
    let one = run(1);
    assert_eq!(one.rgba, run(2).rgba);
    assert_eq!(one.rgba, run(1).rgba);
    assert_eq!(one.rgba, run(3).rgba);
    // (pre-integration samples the segments' ends: its own image, as deterministic)
    let pre = RenderSettings { classification: Classification::PreIntegrated, ..st.clone() };
    let pre1 = run_with(&pre, 1);
    assert_eq!(pre1.rgba, run_with(&pre, 2).rgba);
    assert_ne!(pre1.rgba, one.rgba);
    // a different seed jitters differently
    let other = render(&v, &cam, Some(&cls), &RenderSettings { seed: 43, ..st.clone() }, None).unwrap();
    assert_ne!(one.rgba, other.rgba);
}

#[test]
fn pre_and_post_classification_agree_on_a_linear_tf_of_a_smooth_field() {
    // For an opacity that is linear in the value and a constant colour, interpolating the
    // classified voxels equals classifying the interpolated value (trilinear weights ≥ 0).
    let g = Geometry::unit([12, 12, 12]);
    let v = Volume::from_fn(g.clone(), |x, y, z| (x + y + z) as f32);
    let tf = TransferFunction::new(vec![(0.0, [1.0, 0.5, 0.25])], vec![(0.0, 0.0), (33.0, 0.33)]).unwrap();
    let cls = Classifier::new(vec![tf], 1.0).unwrap();
    let cam = Camera::orbit(&g, 20.0, 10.0, 0.0, 1.0, false).unwrap();
    let post =
        render(&v, &cam, Some(&cls), &RenderSettings { width: 16, height: 16, ..Default::default() }, None)
            .unwrap();
    let pre = render(
        &v,
        &cam,
        Some(&cls),
        &RenderSettings { width: 16, height: 16, classification: Classification::Pre, ..Default::default() },
        None,
    )
    .unwrap();
    let d = max_abs_diff(&post, &pre);
    assert!(d < 1e-4, "{d}");
    // A step TF makes them differ: pre-classification smooths the step.
    let step = TransferFunction::new(vec![(0.0, [1.0; 3])], vec![(16.4, 0.0), (16.6, 0.8)]).unwrap();
    let cls = Classifier::new(vec![step], 1.0).unwrap();
    let post =
        render(&v, &cam, Some(&cls), &RenderSettings { width: 16, height: 16, ..Default::default() }, None)
            .unwrap();
    let pre = render(
        &v,
        &cam,
        Some(&cls),
        &RenderSettings { width: 16, height: 16, classification: Classification::Pre, ..Default::default() },
        None,
    )
    .unwrap();
    let d = max_abs_diff(&post, &pre);
    assert!(d > 1e-3);
}

#[test]
fn rotated_volume_renders_like_its_axis_aligned_twin() {
    // Rotating both the volume and the camera by the same rotation leaves the image unchanged.
    let r = math::rotation([0.3, -1.0, 0.7], 1.1);
    let g0 = Geometry::new([10, 12, 8], [1.0, 0.5, 2.0], [0.0; 3], math::IDENTITY).unwrap();
    let g1 = Geometry::new([10, 12, 8], [1.0, 0.5, 2.0], [5.0, 6.0, 7.0], r).unwrap();
    let f = |x: usize, y: usize, z: usize| ((x * 3 + y * 5 + z * 7) % 20) as f32;
    let v0 = Volume::from_fn(g0.clone(), f);
    let v1 = Volume::from_fn(g1.clone(), f);
    let cls = Classifier::new(vec![TransferFunction::ramp(0.0, 20.0, 0.2).unwrap()], 1.0).unwrap();
    let c0 = Camera::look_at(
        [30.0, 20.0, 40.0],
        [4.5, 2.75, 7.0],
        [0.0, 1.0, 0.0],
        Projection::Perspective { view_angle: 40.0 },
    )
    .unwrap();
    let to1 = |p: V3| math::add([5.0, 6.0, 7.0], math::mat_vec(&r, p));
    let c1 = Camera::look_at(
        to1(c0.position),
        to1(c0.focal_point),
        math::mat_vec(&r, [0.0, 1.0, 0.0]),
        c0.projection,
    )
    .unwrap();
    let st = RenderSettings { width: 20, height: 20, ..Default::default() };
    let i0 = render(&v0, &c0, Some(&cls), &st, None).unwrap();
    let i1 = render(&v1, &c1, Some(&cls), &st, None).unwrap();
    let d = max_abs_diff(&i0, &i1);
    assert!(d < 2e-3, "{d}");
}

#[test]
fn bad_settings_are_rejected() {
    let v = constant([4, 4, 4], [1.0; 3], 0.0);
    let cls = Classifier::new(vec![flat_tf([1.0; 3], 0.5)], 1.0).unwrap();
    let cam = axis_camera(v.geometry(), 2);
    for st in [
        RenderSettings { step: Some(-1.0), ..settings(1.0) },
        RenderSettings { step: Some(0.0), ..settings(1.0) },
        RenderSettings { width: 0, ..settings(1.0) },
        RenderSettings { step: Some(1e-9), ..settings(1.0) },
        RenderSettings { early_termination: 0.0, ..settings(1.0) },
    ] {
        assert!(matches!(render(&v, &cam, Some(&cls), &st, None), Err(Error::InvalidArgument(_))));
    }
    assert!(render(&v, &cam, None, &settings(1.0), None).is_err());
    // the default step of a volume whose spacings differ a millionfold: the error says so,
    // and which step would do (and that step does)
    let thin = constant([9, 9, 9], [1e-3, 1e3, 1e3], 0.0);
    let cam = axis_camera(thin.geometry(), 2);
    let st = RenderSettings { step: None, ..settings(1.0) };
    let Err(Error::InvalidArgument(msg)) = render(&thin, &cam, Some(&cls), &st, None) else {
        panic!("a default step of 0.5 µm across 11 m was accepted");
    };
    assert!(msg.contains("the default") && msg.contains("pass a step of at least"), "{msg}");
    let at_least: f64 = msg.rsplit("at least ").next().unwrap().trim_end_matches(" mm").parse().unwrap();
    let st = RenderSettings { step: Some(at_least * 1.01), ..st };
    assert!(render(&thin, &cam, Some(&cls), &st, None).is_ok());
}

#[test]
fn cancellation_is_honoured() {
    let v = constant([4, 4, 4], [1.0; 3], 0.0);
    let cls = Classifier::new(vec![flat_tf([1.0; 3], 0.5)], 1.0).unwrap();
    let p = Progress::new();
    p.cancel();
    let r = render(&v, &axis_camera(v.geometry(), 2), Some(&cls), &settings(1.0), Some(&p));
    assert_eq!(r.unwrap_err(), Error::Cancelled);
    let p = Progress::new();
    render(&v, &axis_camera(v.geometry(), 2), Some(&cls), &settings(1.0), Some(&p)).unwrap();
    assert_eq!(p.get(), (1, 1));
}

#[test]
fn empty_space_skipping_never_changes_the_image() {
    let g = Geometry::new([40, 36, 30], [1.0, 0.9, 1.4], [0.0; 3], math::IDENTITY).unwrap();
    // a blob in air: most macrocells are empty
    let v = Volume::from_fn(g, |x, y, z| {
        let d = ((x as f32 - 20.0).powi(2) + (y as f32 - 15.0).powi(2) + (z as f32 - 12.0).powi(2)).sqrt();
        (1000.0 - 60.0 * d).max(-1000.0) as i16
    });
    let tf = TransferFunction::new(vec![(0.0, [1.0, 0.8, 0.6])], vec![(100.0, 0.0), (500.0, 0.4)]).unwrap();
    let cls = Classifier::new(vec![tf], 1.0).unwrap();
    let cam = Camera::orbit(v.geometry(), 25.0, 15.0, 0.0, 1.0, true).unwrap();
    for filter in [Filter::Nearest, Filter::Trilinear, Filter::CatmullRom, Filter::BSpline] {
        // (the average skips nothing, but sums the air's stretches in closed form)
        for mode in [
            Mode::Dvr,
            Mode::Projection(ProjectionKind::Max),
            Mode::Projection(ProjectionKind::Min),
            Mode::Projection(ProjectionKind::Average),
        ] {
            for classification in [Classification::Post, Classification::Pre, Classification::PreIntegrated] {
                if classification == Classification::PreIntegrated && mode != Mode::Dvr {
                    continue;
                }
                let st = RenderSettings {
                    width: 32,
                    height: 28,
                    filter,
                    mode,
                    classification,
                    ..Default::default()
                };
                // (projections in grey: this TF's colour map is one colour, which would hide
                // a wrong projected value)
                let cls = (mode == Mode::Dvr).then_some(&cls);
                let with = render(&v, &cam, cls, &st, None).unwrap();
                let without =
                    render(&v, &cam, cls, &RenderSettings { empty_space_skipping: false, ..st }, None)
                        .unwrap();
                assert_eq!(with.rgba, without.rgba, "{filter:?} {mode:?} {classification:?}");
                assert!(with.rgba.iter().skip(3).step_by(4).any(|&a| a > 0.1));
            }
        }
    }
}

#[test]
fn casting_only_the_footprints_rays_never_changes_the_image() {
    // two blobs and a block in a wide box of air, seen from outside (most rays meet only empty cells and
    // are not cast), from close by and from inside (a visible cell behind the eye: every ray
    // cast), with clip planes, a crop box and a geometry layer: colour and depth as without
    // skipping, where every ray is cast and sampled everywhere
    let g = Geometry::new([70, 60, 50], [0.8, 1.0, 1.3], [-5.0, 3.0, 1.0], math::IDENTITY).unwrap();
    let v = Volume::from_fn(g.clone(), |x, y, z| {
        let (x, y, z) = (x as f32, y as f32, z as f32);
        let a = ((x - 20.0).powi(2) + (y - 30.0).powi(2) + (z - 25.0).powi(2)).sqrt();
        let b = ((x - 52.0).powi(2) + (y - 18.0).powi(2) + (z - 30.0).powi(2)).sqrt();
        // and a block of macrocells filled to their faces, seen right up to them
        let block = (40.0..56.0).contains(&x) && (40.0..56.0).contains(&y) && (8.0..16.0).contains(&z);
        if block {
            200
        } else {
            (220.0 * (1.0 - a.min(b) / 9.0).max(0.0)) as u8
        }
    });
    let tf = TransferFunction::new(vec![(0.0, [1.0, 0.8, 0.6])], vec![(60.0, 0.0), (200.0, 0.6)]).unwrap();
    let cls = Classifier::new(vec![tf], 1.0).unwrap();
    let (w, h) = (44, 36);
    let centre = [23.0, 32.5, 33.5];
    let cams = [
        Camera::orbit(&g, 30.0, -50.0, 0.0, 1.4, true).unwrap(),
        Camera::orbit(&g, -120.0, 20.0, 0.0, 0.8, false).unwrap(),
        Camera::orbit(&g, 75.0, 10.0, 0.0, 6.0, true).unwrap(),
        // inside the box, in the first blob
        Camera::look_at(
            [11.0, 33.0, 33.0],
            [60.0, 20.0, 40.0],
            [0.0, 0.0, 1.0],
            Projection::Perspective { view_angle: 70.0 },
        )
        .unwrap(),
    ];
    // a geometry layer: an opaque square in front of part of the image, at 60 mm
    let layer = GeometryLayer {
        rgba: (0..w * h)
            .map(|i| if i % w < 15 && i / w < 20 { [0.2, 0.4, 0.9, 1.0] } else { [0.0; 4] })
            .collect(),
        depth: (0..w * h).map(|i| if i % w < 15 && i / w < 20 { 60.0 } else { f32::INFINITY }).collect(),
    };
    for (c, cam) in cams.iter().enumerate() {
        for variant in 0..4 {
            for (compositing, shading) in [
                (Compositing::FrontToBack, Shading::NONE),
                (Compositing::BackToFront, Shading::NONE),
                (Compositing::FrontToBack, Shading::phong()),
            ] {
                let mut st =
                    RenderSettings { width: w, height: h, compositing, shading, ..Default::default() };
                match variant {
                    1 => st.clip_planes = vec![(centre, [0.3, -0.2, 1.0])],
                    2 => st.crop = Some([0.0, 40.0, 5.0, 50.0, 10.0, 55.0]),
                    3 => st.geometry = Some(layer.clone()),
                    _ => {}
                }
                let with = render(&v, cam, Some(&cls), &st, None).unwrap();
                let off = RenderSettings { empty_space_skipping: false, ..st.clone() };
                let without = render(&v, cam, Some(&cls), &off, None).unwrap();
                assert_eq!(with.rgba, without.rgba, "camera {c}, variant {variant}, {compositing:?}");
                assert_eq!(with.depth, without.depth, "camera {c}, variant {variant}, {compositing:?}");
                assert!(with.rgba.iter().skip(3).step_by(4).any(|&a| a > 0.1), "camera {c} sees something");
            }
            // iso-surfaces: the footprint of the cells whose range holds the iso-value (the
            // walk with skipping starts a hair differently in each cell it reenters, so the
            // hits agree to 1e-3, as in the iso tests; every pixel without one exactly)
            let st = RenderSettings {
                width: w,
                height: h,
                mode: Mode::Iso,
                shading: Shading::lambert(),
                surfaces: vec![IsoSurface { value: 100.0, color: [0.9, 0.8, 0.7], alpha: 1.0 }],
                geometry: (variant == 3).then(|| layer.clone()),
                crop: (variant == 2).then_some([0.0, 40.0, 5.0, 50.0, 10.0, 55.0]),
                clip_planes: if variant == 1 { vec![(centre, [0.3, -0.2, 1.0])] } else { vec![] },
                ..Default::default()
            };
            let with = render(&v, cam, None, &st, None).unwrap();
            let without =
                render(&v, cam, None, &RenderSettings { empty_space_skipping: false, ..st }, None).unwrap();
            assert!(with.depth.iter().any(|d| d.is_finite() && *d != 60.0), "camera {c}: a surface is seen");
            for (i, (a, b)) in with.depth.iter().zip(&without.depth).enumerate() {
                assert!(
                    a == b || (a - b).abs() < 1e-3,
                    "camera {c}, variant {variant}, iso depth {i}: {a} vs {b}"
                );
                let (pa, pb) = (&with.rgba[4 * i..4 * i + 4], &without.rgba[4 * i..4 * i + 4]);
                if b.is_infinite() {
                    assert_eq!(pa, pb, "camera {c}, variant {variant}, iso pixel {i}");
                }
                assert!(pa.iter().zip(pb).all(|(x, y)| (x - y).abs() < 1e-3), "camera {c}, iso pixel {i}");
            }
        }
    }
}

#[test]
fn leaping_over_wide_empty_space_never_changes_the_image() {
    // a few small blobs and a faint haze in a volume of many macrocells, so that rays leap
    // over long stretches (DVR) and over cells below the running extreme (MIP, MinIP)
    let g = Geometry::new([120, 100, 90], [0.8, 1.0, 1.3], [0.0; 3], math::IDENTITY).unwrap();
    // blobs brighter and brighter along x, so that a MIP ray along x keeps finding a higher
    // maximum behind stretches of haze it may leap over
    let blobs = [
        (20.0f32, 45.0f32, 40.0f32, 6.0f32, 140.0f32),
        (50.0, 50.0, 45.0, 5.0, 170.0),
        (80.0, 48.0, 42.0, 7.0, 200.0),
        (105.0, 52.0, 40.0, 4.0, 250.0),
        (60.0, 20.0, 75.0, 4.0, 230.0),
    ];
    let v = Volume::from_fn(g, |x, y, z| {
        let (x, y, z) = (x as f32, y as f32, z as f32);
        // (a uniform haze: its samples reach its macrocells' maximum, so MIP rays leap it)
        let mut v = 30.0f32;
        for &(cx, cy, cz, r, peak) in &blobs {
            let d = ((x - cx).powi(2) + (y - cy).powi(2) + (z - cz).powi(2)).sqrt();
            v = v.max(peak * (1.0 - d / r).max(0.0));
        }
        v as u8
    });
    let tf = TransferFunction::new(vec![(0.0, [1.0, 0.8, 0.6])], vec![(120.0, 0.0), (200.0, 0.5)]).unwrap();
    let cls = Classifier::new(vec![tf], 1.0).unwrap();
    for (az, el) in [(25.0, 15.0), (-70.0, 40.0), (180.0, -89.0), (90.0, 5.0), (-90.0, -5.0)] {
        let cam = Camera::orbit(v.geometry(), az, el, 0.0, 1.2, true).unwrap();
        let modes = [
            (Mode::Dvr, Compositing::FrontToBack, Shading::NONE),
            (Mode::Dvr, Compositing::BackToFront, Shading::NONE),
            (Mode::Dvr, Compositing::FrontToBack, Shading::phong()),
            (Mode::Projection(ProjectionKind::Max), Compositing::FrontToBack, Shading::NONE),
            (Mode::Projection(ProjectionKind::Min), Compositing::FrontToBack, Shading::NONE),
            (Mode::Projection(ProjectionKind::Average), Compositing::FrontToBack, Shading::NONE),
        ];
        for (mode, compositing, shading) in modes {
            let st =
                RenderSettings { width: 48, height: 40, mode, compositing, shading, ..Default::default() };
            // (projections in grey, so that every value shows)
            let cls = (mode == Mode::Dvr).then_some(&cls);
            let with = render(&v, &cam, cls, &st, None).unwrap();
            let off = RenderSettings { empty_space_skipping: false, ..st.clone() };
            let without = render(&v, &cam, cls, &off, None).unwrap();
            assert_eq!(with.rgba, without.rgba, "{az} {el} {mode:?} {compositing:?}");
            assert!(with.rgba.iter().skip(3).step_by(4).any(|&a| a > 0.1));
            // the counting instance: the same image, and far fewer samples with skipping
            let count = |st: &RenderSettings| {
                let st = RenderSettings { count_samples: true, ..st.clone() };
                let img = render(&v, &cam, cls, &st, None).unwrap();
                assert_eq!(img.rgba, with.rgba, "{az} {el} {mode:?} {compositing:?} counted");
                img.samples.unwrap()
            };
            let (skipping, all) = (count(&st), count(&off));
            assert!(skipping * 3 < all, "{az} {el} {mode:?}: {skipping} of {all} samples taken");
        }
    }
}

#[test]
fn a_volume_of_one_value_projects_mid_grey() {
    // no value range to span: the default window is centred on the one value (it drew NaN
    // when the window rounded to zero in f32)
    let v = constant([6, 5, 4], [1.0; 3], 7.0);
    let cam = axis_camera(v.geometry(), 2);
    for kind in [ProjectionKind::Max, ProjectionKind::Min, ProjectionKind::Average] {
        let st = RenderSettings { mode: Mode::Projection(kind), ..settings(0.5) };
        let img = render(&v, &cam, None, &st, None).unwrap();
        for y in 0..4 {
            for x in 0..4 {
                assert_eq!(img.pixel(x, y), [0.5, 0.5, 0.5, 1.0], "{kind:?} at {x},{y}");
            }
        }
    }
    // a window narrower than f32 resolves is a step at the level: black or white, never NaN
    for level in [6.0, 7.0, 8.0] {
        let st = RenderSettings {
            mode: Mode::Projection(ProjectionKind::Max),
            window_level: Some((1e-300, level)),
            ..settings(0.5)
        };
        let img = render(&v, &cam, None, &st, None).unwrap();
        let want = if level < 7.0 { 1.0 } else { 0.0 };
        assert!(img.rgba.chunks(4).all(|p| p[0] == want), "level {level}: {:?}", img.pixel(0, 0));
    }
}

#[test]
fn counted_renders_count_every_sample_they_take() {
    // without skipping or early termination a ray takes each of its segments once (the
    // projections also sample its two ends): the count is known from the rays alone
    let v = constant([9, 7, 11], [1.0, 1.2, 0.8], 1.0);
    let cls = Classifier::new(vec![flat_tf([0.5; 3], 0.01)], 1.0).unwrap();
    let cam = Camera::orbit(v.geometry(), 30.0, 20.0, 0.0, 1.8, true).unwrap();
    let (w, h, step) = (12, 10, 0.6);
    let frame = cam.frame(w, h).unwrap();
    let modes = [
        (Mode::Dvr, Compositing::FrontToBack),
        (Mode::Dvr, Compositing::BackToFront),
        (Mode::Projection(ProjectionKind::Max), Compositing::FrontToBack),
        (Mode::Projection(ProjectionKind::Average), Compositing::FrontToBack),
    ];
    for (mode, compositing) in modes {
        let st = RenderSettings {
            width: w,
            height: h,
            step: Some(step),
            mode,
            compositing,
            early_termination: 1.0,
            empty_space_skipping: false,
            ..Default::default()
        };
        let cls = (mode == Mode::Dvr).then_some(&cls);
        let plain = render(&v, &cam, cls, &st, None).unwrap();
        let counted = render(&v, &cam, cls, &RenderSettings { count_samples: true, ..st }, None).unwrap();
        assert_eq!(plain.samples, None);
        assert_eq!(plain.rgba, counted.rgba, "{mode:?} {compositing:?}");
        let mut want = 0u64;
        let mut rays = 0;
        for py in 0..h {
            for px in 0..w {
                let Some(r) = index_ray(v.geometry(), &frame, px as f64 + 0.5, py as f64 + 0.5) else {
                    continue;
                };
                let segs = crate::integrate::Segments::new(r.t0, r.t1, step as f32, pixel_jitter(0, px, py));
                let ends = if mode == Mode::Projection(ProjectionKind::Max) { 2 } else { 0 };
                want += segs.count() as u64 + ends;
                rays += 1;
            }
        }
        assert!(rays > w * h / 2, "{rays} rays hit the volume");
        assert_eq!(counted.samples, Some(want), "{mode:?} {compositing:?}");
        // every ray that meets the box is cast (nothing is invisible here)
        assert_eq!((plain.rays, counted.rays), (None, Some(rays as u64)), "{mode:?} {compositing:?}");
    }
    // iso surfaces are found by exact traversal, not by samples: nothing to count
    let st = RenderSettings {
        mode: Mode::Iso,
        surfaces: vec![IsoSurface { value: 0.5, color: [1.0; 3], alpha: 1.0 }],
        count_samples: true,
        ..settings(0.5)
    };
    assert_eq!(render(&v, &cam, None, &st, None).unwrap().samples, None);
}

#[test]
fn the_footprint_casts_fewer_rays_for_the_same_image() {
    // one small blob in a wide box: most of the box's rays meet only empty cells
    let g = Geometry::new([64, 56, 48], [1.0, 0.9, 1.1], [0.0; 3], math::IDENTITY).unwrap();
    let v = Volume::from_fn(g, |x, y, z| {
        let d = ((x as f32 - 40.0).powi(2) + (y as f32 - 20.0).powi(2) + (z as f32 - 30.0).powi(2)).sqrt();
        (250.0 * (1.0 - d / 7.0).max(0.0)) as u8
    });
    let tf = TransferFunction::new(vec![(0.0, [1.0, 0.8, 0.6])], vec![(60.0, 0.0), (200.0, 0.6)]).unwrap();
    let cls = Classifier::new(vec![tf], 1.0).unwrap();
    let cam = Camera::orbit(v.geometry(), 30.0, -40.0, 0.0, 1.2, true).unwrap();
    let iso = vec![IsoSurface { value: 120.0, color: [1.0; 3], alpha: 1.0 }];
    for (mode, surfaces) in [(Mode::Dvr, vec![]), (Mode::Iso, iso)] {
        let st = RenderSettings {
            width: 40,
            height: 36,
            mode,
            surfaces,
            count_samples: true,
            ..Default::default()
        };
        let cls = (mode == Mode::Dvr).then_some(&cls);
        let fast = render(&v, &cam, cls, &st, None).unwrap();
        let all = render(&v, &cam, cls, &RenderSettings { empty_space_skipping: false, ..st.clone() }, None)
            .unwrap();
        assert_eq!(fast.rgba, all.rgba, "{mode:?}");
        let (fast, all) = (fast.rays.unwrap(), all.rays.unwrap());
        assert!(all > 40 * 36 / 2, "{mode:?}: the box fills most of the view ({all} rays)");
        assert!(fast * 2 < all, "{mode:?}: {fast} of {all} rays cast");
        assert!(fast > 0, "{mode:?}: the blob's rays are cast");
    }
}

#[test]
fn clip_plane_through_a_sphere_gives_the_half_sphere_thickness() {
    let (n, r) = (41usize, 15.0f64);
    let g = Geometry::unit([n, n, n]);
    let c = [20.0f64, 20.0, 20.0];
    // signed distance, positive inside: the TF step at 0 puts the boundary on the sphere
    let v = Volume::from_fn(g.clone(), |x, y, z| {
        (r - ((x as f64 - c[0]).powi(2) + (y as f64 - c[1]).powi(2) + (z as f64 - c[2]).powi(2)).sqrt())
            as f32
    });
    let alpha = 0.05f32;
    let tf = TransferFunction::new(vec![(0.0, [1.0; 3])], vec![(-0.001, 0.0), (0.001, alpha)]).unwrap();
    let cls = Classifier::new(vec![tf], 1.0).unwrap();
    let cam = Camera::look_at(
        [20.0, 20.0, 200.0],
        c,
        [0.0, 1.0, 0.0],
        Projection::Orthographic { parallel_scale: r },
    )
    .unwrap();
    let size = 24;
    let st = RenderSettings {
        width: size,
        height: size,
        step: Some(0.05),
        early_termination: 1.0,
        clip_planes: vec![(c, [0.0, 0.0, -1.0])], // keep the far half, z ≤ 20
        ..Default::default()
    };
    let img = render(&v, &cam, Some(&cls), &st, None).unwrap();
    let full =
        render(&v, &cam, Some(&cls), &RenderSettings { clip_planes: vec![], ..st.clone() }, None).unwrap();
    let mut checked = 0;
    for py in 0..size {
        for px in 0..size {
            let x = (px as f64 + 0.5) / size as f64 * 2.0 * r - r;
            let y = r - (py as f64 + 0.5) / size as f64 * 2.0 * r;
            let rr = x * x + y * y;
            if rr < (0.9 * r).powi(2) {
                let half = (r * r - rr).sqrt() as f32;
                let want = 1.0 - (1.0 - alpha).powf(half);
                let want_full = 1.0 - (1.0 - alpha).powf(2.0 * half);
                assert!((img.pixel(px, py)[3] - want).abs() < 0.01, "{} vs {want}", img.pixel(px, py)[3]);
                assert!((full.pixel(px, py)[3] - want_full).abs() < 0.01);
                checked += 1;
            }
        }
    }
    assert!(checked > 200);
    // a crop box of the same half-space gives the same image
    let crop = RenderSettings {
        clip_planes: vec![],
        crop: Some([-1.0, 41.0, -1.0, 41.0, -1.0, 20.0]),
        ..st.clone()
    };
    let cropped = render(&v, &cam, Some(&cls), &crop, None).unwrap();
    let d = max_abs_diff(&cropped, &img);
    assert!(d < 1e-5, "{d}");
}

#[test]
fn geometry_hides_what_lies_behind_and_shows_through_what_lies_in_front() {
    let v = constant([5, 5, 21], [1.0; 3], 0.0);
    let (c, alpha) = ([0.2f32, 0.4, 1.0], 0.1f32);
    let cls = Classifier::new(vec![flat_tf(c, alpha)], 1.0).unwrap();
    let cam = axis_camera(v.geometry(), 2); // looks down −z from z = 1010; the box spans z 0 … 20
    let (w, h) = (4, 4);
    let entry = 1000.0f32 - 10.0; // camera at box centre + 1000
    let geo_depth = entry + 6.0; // an opaque red plane 6 mm inside the volume
    let layer = GeometryLayer { rgba: vec![[1.0, 0.0, 0.0, 1.0]; w * h], depth: vec![geo_depth; w * h] };
    let st = RenderSettings {
        early_termination: 1.0,
        geometry: Some(layer),
        background: [0.0, 1.0, 0.0],
        ..settings(0.3)
    };
    let img = render(&v, &cam, Some(&cls), &st, None).unwrap();
    let a = 1.0 - (1.0 - alpha).powf(6.0);
    let p = img.pixel(1, 2);
    let want = [c[0] * a + (1.0 - a), c[1] * a, c[2] * a, 1.0];
    for k in 0..4 {
        assert!((p[k] - want[k]).abs() < 1e-3, "{p:?} vs {want:?}");
    }
    assert!((img.depth[6] - entry).abs() < 0.5); // the first contributing sample
                                                 // geometry in front of the volume hides it completely
    let layer = GeometryLayer { rgba: vec![[0.0, 0.0, 0.5, 0.5]; w * h], depth: vec![100.0; w * h] };
    let st = RenderSettings { geometry: Some(layer), ..st };
    let p = render(&v, &cam, Some(&cls), &st, None).unwrap().pixel(0, 0);
    assert_eq!(p, [0.0, 0.5, 0.5, 0.5]); // half-transparent blue over the green background
}

#[test]
fn a_kept_classification_is_remade_when_the_transfer_function_or_step_changes() {
    // one `Prepared` across frames keeps the DVR classification (table, flags, leap
    // distances); a frame with another transfer function, opacity unit, step or filter must
    // be the frame a fresh render gives, and one with the same must reuse it
    let g = Geometry::new([30, 26, 22], [1.0, 0.9, 1.2], [0.0; 3], math::IDENTITY).unwrap();
    let v = Volume::from_fn(g, |x, y, z| {
        let d = ((x as f32 - 14.0).powi(2) + (y as f32 - 12.0).powi(2) + (z as f32 - 10.0).powi(2)).sqrt();
        (1000.0 - 80.0 * d).max(-1000.0) as i16
    });
    let tf = |lo: f32, hi: f32| {
        TransferFunction::new(vec![(0.0, [1.0, 0.8, 0.6])], vec![(lo, 0.0), (hi, 0.5)]).unwrap()
    };
    let cam = Camera::orbit(v.geometry(), 30.0, 20.0, 0.0, 1.2, true).unwrap();
    let prepared = Prepared::new();
    let base = RenderSettings { width: 24, height: 20, ..Default::default() };
    let (a, b) = (tf(100.0, 500.0), tf(-900.0, 0.0));
    let cases = [
        (Classifier::new(vec![a.clone()], 1.0).unwrap(), base.clone()),
        (Classifier::new(vec![b.clone()], 1.0).unwrap(), base.clone()),
        (Classifier::new(vec![b.clone()], 2.0).unwrap(), base.clone()),
        (Classifier::new(vec![b.clone()], 2.0).unwrap(), RenderSettings { step: Some(0.3), ..base.clone() }),
        (
            Classifier::new(vec![b], 2.0).unwrap(),
            RenderSettings { filter: Filter::CatmullRom, ..base.clone() },
        ),
        (Classifier::new(vec![a], 1.0).unwrap(), base.clone()),
    ];
    let mut images = Vec::new();
    for (cls, st) in &cases {
        let kept = render_prepared(&v, &cam, Some(cls), st, None, &prepared).unwrap();
        let fresh = render(&v, &cam, Some(cls), st, None).unwrap();
        assert_eq!(kept.rgba, fresh.rgba, "{st:?}");
        let again = render_prepared(&v, &cam, Some(cls), st, None, &prepared).unwrap();
        assert_eq!(again.rgba, fresh.rgba);
        images.push(fresh.rgba);
    }
    // (the cases differ, so a stale classification would have shown)
    for i in 1..images.len() {
        assert_ne!(images[i - 1], images[i], "case {i}");
    }
}

#[test]
fn renders_in_parallel_share_one_prepared_volume() {
    // renders of one volume with several transfer functions at once, from the workers of a
    // rayon loop (as a batch of views would be made): each equals its render alone, whichever
    // render's classification the shared `Prepared` holds when another looks. (A render makes
    // its classification without holding the lock, since its parallel loops may let the
    // worker take up another of these renders; this test did not catch the lock held, which
    // needs a steal at the wrong moment, in a dozen runs.)
    use rayon::prelude::*;
    let g = Geometry::new([26, 22, 20], [1.0, 1.1, 0.9], [0.0; 3], math::IDENTITY).unwrap();
    let v = Volume::from_fn(g, |x, y, z| ((x * 37 + y * 11 + z * 5) % 400) as i16 - 200);
    let cam = Camera::orbit(v.geometry(), 15.0, 25.0, 0.0, 1.1, true).unwrap();
    let st = RenderSettings { width: 20, height: 16, ..Default::default() };
    let cls: Vec<Classifier> = (0..12)
        .map(|i| {
            let lo = -200.0 + 25.0 * i as f32;
            let tf = TransferFunction::new(vec![(0.0, [1.0, 0.7, 0.5])], vec![(lo, 0.0), (lo + 60.0, 0.4)])
                .unwrap();
            Classifier::new(vec![tf], 1.0).unwrap()
        })
        .collect();
    let prepared = Prepared::new();
    let together: Vec<Vec<f32>> = (0..48)
        .into_par_iter()
        .map(|i| render_prepared(&v, &cam, Some(&cls[i % 12]), &st, None, &prepared).unwrap().rgba)
        .collect();
    for (i, img) in together.iter().enumerate() {
        assert_eq!(*img, render(&v, &cam, Some(&cls[i % 12]), &st, None).unwrap().rgba, "render {i}");
    }
}

/// Single scattering in a homogeneous slab lit by a directional light from above, seen by an
/// orthographic camera looking down: L = c·E·p(θ)·(1 − e^(−κL(1 + 1/μ)))/(1 + 1/μ), μ the cosine
/// of the light's angle to the slab's normal (the shadow ray leaves through the top).
fn slab_single_scattering(
    g: f32,
    albedo: [f32; 3],
    shadows: crate::integrate::Shadows,
) -> ([f32; 4], [f32; 4]) {
    use crate::integrate::{henyey_greenstein, LightSpace, SceneLight};
    let alpha = 0.3f32;
    let v = constant([65, 65, 9], [1.0; 3], 1.0);
    let cls = Classifier::new(vec![flat_tf(albedo, alpha)], 1.0).unwrap();
    let cam = axis_camera(v.geometry(), 2);
    let th = 40f64.to_radians();
    let (e, mu) = (2.0f32, th.cos() as f32);
    let st = RenderSettings {
        optical: OpticalModel::SingleScattering,
        lights: Some(vec![SceneLight::Directional {
            toward: [th.sin(), 0.0, th.cos()],
            space: LightSpace::World,
            radiance: [e; 3],
        }]),
        phase: g,
        shadows,
        early_termination: 1.0,
        ..settings(0.05)
    };
    let got = render(&v, &cam, Some(&cls), &st, None).unwrap().pixel(2, 2);
    let (kappa, l) = (-(1.0 - alpha).ln(), 8.0f32);
    let k = 1.0 + 1.0 / mu;
    let p = henyey_greenstein(g, -mu); // (cos θ between the light's travel and the view's)
    let f = e * p * (1.0 - (-kappa * l * k).exp()) / k;
    let want = [albedo[0] * f, albedo[1] * f, albedo[2] * f, 1.0 - (-kappa * l).exp()];
    (got, want)
}

#[test]
fn single_scattering_in_a_slab_is_its_closed_form() {
    for g in [-0.5, 0.0, 0.7] {
        let (got, want) = slab_single_scattering(g, [0.9, 0.6, 0.3], crate::integrate::Shadows::Exact);
        for k in 0..4 {
            assert!((got[k] - want[k]).abs() < 1e-3, "g {g}: {got:?} vs {want:?}");
        }
    }
}

#[test]
fn single_scattering_with_albedo_zero_is_the_absorption_image() {
    let (got, want) = slab_single_scattering(0.0, [0.0; 3], crate::integrate::Shadows::Exact);
    assert_eq!(&got[..3], &[0.0; 3]);
    assert!((got[3] - want[3]).abs() < 1e-5);
}

#[test]
fn the_light_volume_agrees_with_exact_shadows() {
    use crate::integrate::Shadows;
    for g in [0.0, 0.7] {
        let (exact, _) = slab_single_scattering(g, [0.9, 0.6, 0.3], Shadows::Exact);
        let (fast, want) = slab_single_scattering(g, [0.9, 0.6, 0.3], Shadows::LightVolume);
        for k in 0..4 {
            assert!((fast[k] - exact[k]).abs() < 0.01 * want[k].max(0.05), "{fast:?} vs {exact:?}");
        }
    }
}

#[test]
fn henyey_greenstein_integrates_to_one() {
    use crate::integrate::henyey_greenstein;
    for g in [-0.9f32, -0.5, 0.0, 0.3, 0.7, 0.95] {
        // ∫ p dω = 2π ∫ p(cos) dcos, by the midpoint rule on a fine grid
        let n = 200_000;
        let s: f64 = (0..n)
            .map(|i| henyey_greenstein(g, -1.0 + 2.0 * (i as f32 + 0.5) / n as f32) as f64)
            .sum::<f64>()
            * 2.0
            / n as f64
            * 2.0
            * std::f64::consts::PI;
        assert!((s - 1.0).abs() < 2e-3, "g {g}: {s}");
    }
}

/// A volume whose values vary (a ramp along x plus a bump), for the path tracer's statistics.
fn lumpy(dims: [usize; 3]) -> Volume<'static, f32> {
    let g = Geometry::new(dims, [1.0; 3], [0.0; 3], math::IDENTITY).unwrap();
    Volume::from_fn(g, |x, y, z| {
        let (dx, dy, dz) = (x as f32 - 12.0, y as f32 - 10.0, z as f32 - 6.0);
        0.2 + 0.05 * x as f32 + 2.0 * (-(dx * dx + dy * dy + dz * dz) / 20.0).exp()
    })
}

/// [`lumpy`] through a transfer function of albedo below 1, and the camera down its z axis.
fn lumpy_medium() -> (Volume<'static, f32>, Classifier, Camera) {
    let v = lumpy([25, 21, 13]);
    let tf = TransferFunction::new(vec![(0.0, [0.8, 0.7, 0.6])], vec![(0.0, 0.0), (2.5, 0.6)]).unwrap();
    let cls = Classifier::new(vec![tf], 1.0).unwrap();
    let cam = axis_camera(v.geometry(), 2);
    (v, cls, cam)
}

fn furnace_settings(spp: u32) -> RenderSettings {
    use crate::integrate::SceneLight;
    RenderSettings {
        optical: OpticalModel::MultipleScattering,
        lights: Some(vec![SceneLight::Environment { top: [1.0; 3], bottom: [1.0; 3] }]),
        samples_per_pixel: spp,
        max_bounces: 1 << 20,
        width: 6,
        height: 6,
        ..Default::default()
    }
}

#[test]
fn white_furnace_every_pixel_is_the_environment() {
    // albedo 1, a uniform environment of radiance 1, no emission: all light leaves again
    for alpha in [0.02f32, 0.3, 0.95] {
        let v = lumpy([25, 21, 13]);
        let tf = TransferFunction::new(vec![(0.0, [1.0; 3])], vec![(0.0, 0.0), (3.0, alpha)]).unwrap();
        let cls = Classifier::new(vec![tf], 1.0).unwrap();
        let cam = axis_camera(v.geometry(), 2);
        let cam = Camera { projection: Projection::Orthographic { parallel_scale: 8.0 }, ..cam };
        for majorants in [crate::integrate::MajorantGrid::Local, crate::integrate::MajorantGrid::Global] {
            let st = RenderSettings { majorants, ..furnace_settings(32) };
            let img = render(&v, &cam, Some(&cls), &st, None).unwrap();
            for p in img.rgba.chunks(4) {
                for k in 0..3 {
                    assert!((p[k] - 1.0).abs() < 1e-4, "alpha {alpha}: {p:?}");
                }
            }
            assert!(img.rgba.chunks(4).any(|p| p[3] > 0.0)); // (the medium was met)
        }
    }
}

/// Per-replicate means of an image region, `k` seeds apart.
fn region_means(
    v: &Volume<'_, f32>,
    cam: &Camera,
    cls: &Classifier,
    st: &RenderSettings,
    k: u64,
) -> Vec<[f64; 4]> {
    (0..k)
        .map(|seed| {
            let img = render(v, cam, Some(cls), &RenderSettings { seed, ..st.clone() }, None).unwrap();
            // four quadrants' mean red
            let (w, h) = (st.width, st.height);
            let mut m = [0.0f64; 4];
            for y in 0..h {
                for x in 0..w {
                    m[(y * 2 / h) * 2 + x * 2 / w] += img.pixel(x, y)[0] as f64;
                }
            }
            m.map(|s| s / (w * h / 4) as f64)
        })
        .collect()
}

#[test]
fn local_and_global_majorants_give_the_same_mean() {
    use crate::integrate::{LightSpace, MajorantGrid, SceneLight};
    let (v, cls, cam) = lumpy_medium();
    let cam = Camera { projection: Projection::Orthographic { parallel_scale: 8.0 }, ..cam };
    let st = RenderSettings {
        lights: Some(vec![
            SceneLight::Directional { toward: [0.4, 0.3, 1.0], space: LightSpace::World, radiance: [6.0; 3] },
            SceneLight::Environment { top: [0.3; 3], bottom: [0.1; 3] },
        ]),
        max_bounces: 64,
        width: 8,
        height: 8,
        ..furnace_settings(16)
    };
    let k = 12;
    let local =
        region_means(&v, &cam, &cls, &RenderSettings { majorants: MajorantGrid::Local, ..st.clone() }, k);
    let global = region_means(&v, &cam, &cls, &RenderSettings { majorants: MajorantGrid::Global, ..st }, k);
    for q in 0..4 {
        let stats = |r: &[[f64; 4]]| {
            let m = r.iter().map(|x| x[q]).sum::<f64>() / k as f64;
            let var = r.iter().map(|x| (x[q] - m).powi(2)).sum::<f64>() / (k - 1) as f64;
            (m, var / k as f64)
        };
        let ((ml, vl), (mg, vg)) = (stats(&local), stats(&global));
        let z = (ml - mg) / (vl + vg).sqrt().max(1e-12);
        assert!(ml > 0.01, "region {q}: lit ({ml})");
        assert!(z.abs() < 4.0, "region {q}: local {ml} vs global {mg}, z = {z}");
    }
}

#[test]
fn path_tracing_is_the_same_for_any_thread_count() {
    let (v, cls, cam) = lumpy_medium();
    let st = RenderSettings { max_bounces: 16, width: 8, height: 8, ..furnace_settings(4) };
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let two = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
    let a = one.install(|| render(&v, &cam, Some(&cls), &st, None).unwrap());
    let b = two.install(|| render(&v, &cam, Some(&cls), &st, None).unwrap());
    assert_eq!(a.rgba, b.rgba);
}

#[test]
fn consecutive_path_ranges_average_to_the_whole() {
    // paths 0..8 and 8..16 are the paths of a 16-path render: their mean is its image
    let (v, cls, cam) = lumpy_medium();
    let st = RenderSettings { max_bounces: 16, width: 8, height: 8, ..furnace_settings(16) };
    let whole = render(&v, &cam, Some(&cls), &st, None).unwrap();
    let half = |o| {
        let st = RenderSettings { samples_per_pixel: 8, sample_offset: o, ..st.clone() };
        render(&v, &cam, Some(&cls), &st, None).unwrap()
    };
    let (a, b) = (half(0), half(8));
    assert_ne!(a.rgba, b.rgba); // (different paths)
    for ((w, x), y) in whole.rgba.iter().zip(&a.rgba).zip(&b.rgba) {
        assert!((w - 0.5 * (x + y)).abs() < 1e-5, "{w} vs {x}, {y}");
    }
}
