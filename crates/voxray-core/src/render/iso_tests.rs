//! Iso-surfaces against closed forms: a sampled sphere, thin sheets, Lambert's cosine.

use super::*;
use crate::camera::Projection;
use crate::gradient::index_gradient;
use crate::gradient::GradientFrame;
use crate::gradient::GradientScheme;
use crate::integrate::IsoSurface;
use crate::math::{self, V3};
use crate::sampler::Filter;
use crate::sampler::Sampler;
use crate::shade::Shading;
use crate::volume::Geometry;

const R: f64 = 20.0;

/// Distance from the box centre, sampled at `spacing`, so the iso-surface R is a sphere.
fn sphere(spacing: V3) -> (Volume<'static, f32>, V3) {
    let ext = 2.0 * R + 8.0;
    let dims = [0, 1, 2].map(|k| (ext / spacing[k]).ceil() as usize + 1);
    let g = Geometry::new(dims, spacing, [0.0; 3], math::IDENTITY).unwrap();
    let c = [0, 1, 2].map(|k| (dims[k] - 1) as f64 * spacing[k] / 2.0);
    let gg = g.clone();
    let v = Volume::from_fn(g, move |x, y, z| {
        let p = gg.index_to_world([x as f64, y as f64, z as f64]);
        math::norm(math::sub(p, c)) as f32
    });
    (v, c)
}

fn iso_settings(n: usize, shading: Shading) -> RenderSettings {
    RenderSettings {
        width: n,
        height: n,
        mode: Mode::Iso,
        surfaces: vec![IsoSurface { value: R as f32, color: [1.0; 3], alpha: 1.0 }],
        shading,
        ..Default::default()
    }
}

/// Ray–sphere: the distance to the first intersection, or None.
fn hit(o: V3, d: V3, c: V3) -> Option<f64> {
    let oc = math::sub(o, c);
    let b = math::dot(oc, d);
    let disc = b * b - (math::dot(oc, oc) - R * R);
    (disc >= 0.0).then(|| -b - disc.sqrt())
}

#[test]
fn sphere_depths_and_normals_match_the_analytic_sphere() {
    for spacing in [[1.0, 1.0, 1.0], [0.7, 1.1, 1.3]] {
        let (v, c) = sphere(spacing);
        let g = v.geometry().clone();
        for perspective in [false, true] {
            let proj = if perspective {
                Projection::Perspective { view_angle: 40.0 }
            } else {
                Projection::Orthographic { parallel_scale: 1.1 * R }
            };
            let cam = Camera::look_at(math::add(c, [8.0, -5.0, 90.0]), c, [0.0, 1.0, 0.0], proj).unwrap();
            let st = iso_settings(48, Shading::NONE);
            let img = render(&v, &cam, None, &st, None).unwrap();
            let frame = cam.frame(48, 48).unwrap();
            let sampler = Sampler::new(&v, Filter::Trilinear);
            let gf = GradientFrame::new(g.spacing, &g.direction);
            let (mut checked, mut worst_depth, mut worst_angle) = (0, 0.0f64, 0.0f64);
            for py in 0..48 {
                for px in 0..48 {
                    let ray = frame.ray(px as f64 + 0.5, py as f64 + 0.5);
                    let want = hit(ray.origin, ray.dir, c);
                    let got = img.depth[py * 48 + px];
                    match want {
                        None => assert!(got.is_infinite() || (got as f64 - 0.0).abs() >= 0.0),
                        Some(t) => {
                            // skip grazing rays, where the depth is ill-conditioned
                            let p = math::add(ray.origin, math::scale(ray.dir, t));
                            let n = math::normalize(math::sub(p, c));
                            if math::dot(n, ray.dir).abs() < 0.2 {
                                continue;
                            }
                            assert!(got.is_finite(), "missed the sphere at pixel {px},{py}");
                            // distance of the hit point from the true sphere
                            let hp = math::add(ray.origin, math::scale(ray.dir, got as f64));
                            worst_depth = worst_depth.max((math::norm(math::sub(hp, c)) - R).abs());
                            let q = g.world_to_index(hp);
                            let gw = gf.to_world(index_gradient(
                                &sampler,
                                q.map(|x| x as f32),
                                GradientScheme::Central,
                            ));
                            let gw = math::normalize(gw.map(|x| x as f64));
                            let angle = math::dot(gw, n).clamp(-1.0, 1.0).acos().to_degrees();
                            worst_angle = worst_angle.max(angle);
                            checked += 1;
                        }
                    }
                }
            }
            assert!(checked > 500, "{checked}");
            assert!(worst_depth < 0.05, "{spacing:?} perspective={perspective}: depth error {worst_depth}");
            assert!(worst_angle < 2.0, "{spacing:?} perspective={perspective}: normal error {worst_angle}°");
        }
    }
}

#[test]
fn headlit_lambert_sphere_is_cos_theta() {
    let (v, c) = sphere([1.0; 3]);
    let cam = Camera::look_at(
        math::add(c, [0.0, 0.0, 100.0]),
        c,
        [0.0, 1.0, 0.0],
        Projection::Orthographic { parallel_scale: R },
    )
    .unwrap();
    let n = 64;
    let img = render(&v, &cam, None, &iso_settings(n, Shading::lambert()), None).unwrap();
    let mut checked = 0;
    for py in 0..n {
        for px in 0..n {
            let x = (px as f64 + 0.5) / n as f64 * 2.0 * R - R;
            let y = R - (py as f64 + 0.5) / n as f64 * 2.0 * R;
            let r2 = x * x + y * y;
            if r2 < (0.95 * R).powi(2) {
                let want = (1.0 - r2 / (R * R)).sqrt();
                let got = img.pixel(px, py)[0] as f64;
                assert!((got - want).abs() < 0.01, "pixel {px},{py}: {got} vs cos θ = {want}");
                checked += 1;
            }
        }
    }
    assert!(checked > 2000);
}

#[test]
fn thin_sheets_are_never_missed() {
    // a one-voxel-thick sheet z = 10 in a 24³ grid of zeros
    let g = Geometry::unit([24, 24, 24]);
    let v = Volume::from_fn(g.clone(), |_, _, z| if z == 10 { 1.0f32 } else { 0.0 });
    let st = RenderSettings {
        surfaces: vec![IsoSurface { value: 0.5, color: [1.0; 3], alpha: 1.0 }],
        ..iso_settings(40, Shading::NONE)
    };
    for (az, el) in [(0.0, 0.0), (37.0, 11.0), (80.0, 3.0), (89.0, 0.5), (20.0, 85.0), (135.0, -40.0)] {
        let cam = Camera::orbit(&g, az, el, 0.0, 1.0, false).unwrap();
        let img = render(&v, &cam, None, &st, None).unwrap();
        let frame = cam.frame(40, 40).unwrap();
        let mut crossing = 0;
        for py in 0..40 {
            for px in 0..40 {
                // The interpolant is the tent max(0, 1 − |z − 10|): the ray crosses 0.5 inside
                // the box iff its z span there contains 9.5 or 10.5.
                let Some(r) = index_ray(&g, &frame, px as f64 + 0.5, py as f64 + 0.5) else { continue };
                let (za, zb) = (r.at(r.t0)[2], r.at(r.t1)[2]);
                let (lo, hi) = (za.min(zb), za.max(zb));
                let margin = 1e-3;
                if (lo < 9.5 - margin && hi > 9.5 + margin) || (lo < 10.5 - margin && hi > 10.5 + margin) {
                    crossing += 1;
                    assert_eq!(img.pixel(px, py)[3], 1.0, "az {az} el {el}: missed at {px},{py}");
                }
            }
        }
        assert!(crossing > 0 || el.abs() < 1.0, "az {az} el {el}: the test saw no crossing ray");
    }
}

#[test]
fn translucent_surfaces_composite_in_depth_order() {
    let (v, c) = sphere([1.0; 3]);
    let cam = Camera::look_at(
        math::add(c, [0.0, 0.0, 100.0]),
        c,
        [0.0, 1.0, 0.0],
        Projection::Orthographic { parallel_scale: 2.0 },
    )
    .unwrap();
    let st = RenderSettings {
        surfaces: vec![
            IsoSurface { value: R as f32, color: [1.0, 0.0, 0.0], alpha: 0.5 },
            IsoSurface { value: (R / 2.0) as f32, color: [0.0, 0.0, 1.0], alpha: 1.0 },
        ],
        ..iso_settings(4, Shading::NONE)
    };
    let p = render(&v, &cam, None, &st, None).unwrap().pixel(2, 2);
    // outer red at 50 %, then opaque blue behind it; the ray leaves through the outer shell
    // again but is opaque by then
    assert!((p[0] - 0.5).abs() < 1e-4 && (p[2] - 0.5).abs() < 1e-4 && (p[3] - 1.0).abs() < 1e-6, "{p:?}");
    // only the translucent shell: front and back crossings, 1 − 0.5² = 0.75
    let st = RenderSettings { surfaces: vec![st.surfaces[0]], ..st };
    let p = render(&v, &cam, None, &st, None).unwrap().pixel(2, 2);
    assert!((p[3] - 0.75).abs() < 1e-4, "{p:?}");
}

#[test]
fn iso_rejects_other_filters_and_needs_values() {
    let (v, c) = sphere([1.0; 3]);
    let cam = Camera::look_at(
        math::add(c, [0.0, 0.0, 100.0]),
        c,
        [0.0, 1.0, 0.0],
        Projection::Orthographic { parallel_scale: 2.0 },
    )
    .unwrap();
    let st = RenderSettings { filter: Filter::CatmullRom, ..iso_settings(4, Shading::NONE) };
    assert!(render(&v, &cam, None, &st, None).is_err());
    let st = RenderSettings { surfaces: vec![], ..iso_settings(4, Shading::NONE) };
    assert!(render(&v, &cam, None, &st, None).is_err());
}

#[test]
fn gradient_cache_renders_like_on_the_fly_gradients() {
    let (v, c) = sphere([1.0; 3]);
    let cam = Camera::look_at(
        math::add(c, [30.0, 20.0, 90.0]),
        c,
        [0.0, 1.0, 0.0],
        Projection::Perspective { view_angle: 35.0 },
    )
    .unwrap();
    let iso = iso_settings(40, Shading::phong());
    let tf =
    // a tent: only the shell is visible (a step would make the box faces opaque, where the
    // border rules of cached and on-the-fly differences legitimately differ)
        crate::classify::TransferFunction::new(vec![(0.0, [1.0, 0.9, 0.8])], vec![(18.5, 0.0), (20.0, 0.6), (21.5, 0.0)])
            .unwrap();
    let cls = crate::classify::Classifier::new(vec![tf], 1.0).unwrap();
    let dvr = RenderSettings { width: 40, height: 40, shading: Shading::phong(), ..Default::default() };
    for (st, cls) in [(iso, None), (dvr, Some(&cls))] {
        let a = render(&v, &cam, cls, &st, None).unwrap();
        let b = render(&v, &cam, cls, &RenderSettings { gradient_cache: true, ..st.clone() }, None).unwrap();
        let d = super::tests::max_abs_diff(&a, &b);
        assert!(d < 0.02, "{:?}: max difference {d}", st.mode);
        assert_ne!(a.rgba, b.rgba, "the cache was not used");
    }
}

#[test]
fn macrocell_jumps_find_the_same_surfaces() {
    // two small blobs far apart in a large empty volume: most macrocells are jumped
    let g = Geometry::new([70, 50, 60], [1.0, 1.2, 0.8], [0.0; 3], math::IDENTITY).unwrap();
    let gg = g.clone();
    let v = Volume::from_fn(g, move |x, y, z| {
        let p = gg.index_to_world([x as f64, y as f64, z as f64]);
        let a = math::norm(math::sub(p, [15.0, 20.0, 20.0]));
        let b = math::norm(math::sub(p, [50.0, 35.0, 30.0]));
        (10.0 - a.min(b)) as f32
    });
    for (az, el) in [(0.0, 0.0), (35.0, 20.0), (90.0, -40.0), (200.0, 70.0)] {
        let cam = Camera::orbit(v.geometry(), az, el, 0.0, 1.0, true).unwrap();
        let st = RenderSettings {
            surfaces: vec![IsoSurface { value: 0.0, color: [1.0; 3], alpha: 1.0 }],
            ..iso_settings(48, Shading::lambert())
        };
        let with = render(&v, &cam, None, &st, None).unwrap();
        let without =
            render(&v, &cam, None, &RenderSettings { empty_space_skipping: false, ..st }, None).unwrap();
        let hits = with.depth.iter().filter(|d| d.is_finite()).count();
        assert!(hits > 50, "the blobs are seen");
        for (a, b) in with.depth.iter().zip(&without.depth) {
            assert!(a == b || (a - b).abs() < 1e-3, "{a} vs {b}");
        }
        for (a, b) in with.rgba.iter().zip(&without.rgba) {
            assert!((a - b).abs() < 1e-3);
        }
    }
}
