//! Meshes and textured planes lit by the scattering models: Lambert's law, the shadows they
//! cast on each other and on the medium, the medium's on them, inside the box and outside it
//! (closed forms; under a uniform sky of radiance 1 a white scene brings every path back 1).

use std::sync::Arc;

use super::*;
use crate::camera::Projection;
use crate::classify::{Classifier, TransferFunction};
use crate::integrate::{LightSpace, OpticalModel, SceneLight, Shadows};
use crate::math::{self, V3};
use crate::scene::Scene;
use crate::volume::Geometry;

use super::surface_tests::down;

/// Values rising along z (v = z, 1 mm voxels, x 0…31, y 0…7, z 0…23).
fn ramp() -> Volume<'static, f32> {
    let g = Geometry::new([32, 8, 24], [1.0; 3], [0.0; 3], math::IDENTITY).unwrap();
    Volume::from_fn(g, |_, _, z| z as f32)
}

fn column_x(px: usize) -> f64 {
    super::surface_tests::column_x(&down(), px)
}

/// Opacity `alpha` per mm and albedo `albedo` for values in 13…20 (the slab z 13…20), clear
/// elsewhere (`alpha` 0: no medium at all).
fn slab(alpha: f32, albedo: f32) -> Classifier {
    let tf = TransferFunction::new(
        vec![(0.0, [albedo; 3])],
        vec![(12.999, 0.0), (13.0, alpha), (20.0, alpha), (20.001, 0.0)],
    )
    .unwrap();
    Classifier::new(vec![tf], 1.0).unwrap()
}

/// A rectangle `[x0, x1] × [y0, y1]` at height z facing +z.
fn quad(s: &mut Scene, (x0, x1): (f64, f64), (y0, y1): (f64, f64), z: f64, albedo: f32) {
    let v = [[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]];
    s.add_mesh(ramp().geometry(), &v, &[[0, 1, 2], [0, 2, 3]], None, [albedo; 3]).unwrap();
}

/// A sphere of `n` rings, its vertex normals the sphere's.
fn sphere(s: &mut Scene, c: V3, r: f64, n: u32, albedo: f32) {
    let (mut v, mut nrm, mut f) = (Vec::new(), Vec::new(), Vec::new());
    let m = 2 * n;
    for i in 0..=n {
        let th = std::f64::consts::PI * i as f64 / n as f64;
        for j in 0..m {
            let ph = 2.0 * std::f64::consts::PI * j as f64 / m as f64;
            let d = [th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()];
            v.push(math::add(c, math::scale(d, r)));
            nrm.push(d);
        }
    }
    for i in 0..n {
        for j in 0..m {
            let (a, b) = (i * m + j, i * m + (j + 1) % m);
            f.push([a, a + m, b + m]);
            f.push([a, b + m, b]);
        }
    }
    s.add_mesh(ramp().geometry(), &v, &f, Some(&nrm), [albedo; 3]).unwrap();
}

fn lit(optical: OpticalModel, scene: Scene, lights: Vec<SceneLight>) -> RenderSettings {
    RenderSettings {
        width: 64,
        height: 8,
        optical,
        lights: Some(lights),
        samples_per_pixel: 4,
        step: Some(0.05),
        early_termination: 1.0,
        scene: Some(Arc::new(scene)),
        ..Default::default()
    }
}

const E: f32 = 3.0;
const PI: f32 = std::f32::consts::PI;

fn toward(d: V3) -> SceneLight {
    SceneLight::Directional { toward: math::normalize(d), space: LightSpace::World, radiance: [E; 3] }
}

/// A ground below the box (z = −3) and a white square inside it (x 10…16, z = 5), under a
/// light at 45° toward +x in clear space: the ground reflects (0.5/π)·E·cos 45° in the open,
/// nothing in the square's shadow (x 2…8), the square (1/π)·E·cos 45°; both models alike (the
/// paths' direct light only: bounced, the lit ground lights the shadow through the square's
/// underside), and a view from below sees the ground's unlit side black.
#[test]
fn meshes_follow_lambert_and_shadow_each_other() {
    let v = ramp();
    let cls = slab(0.0, 1.0);
    let mut s = Scene::new();
    quad(&mut s, (-20.0, 50.0), (-20.0, 30.0), -3.0, 0.5);
    quad(&mut s, (10.0, 16.0), (-20.0, 30.0), 5.0, 1.0);
    let cos = std::f32::consts::FRAC_1_SQRT_2;
    for optical in [OpticalModel::SingleScattering, OpticalModel::MultipleScattering] {
        let st = RenderSettings { max_bounces: 0, ..lit(optical, s.clone(), vec![toward([1.0, 0.0, 1.0])]) };
        let img = render(&v, &down(), Some(&cls), &st, None).unwrap();
        let (mut open, mut shadow, mut square) = (0, 0, 0);
        for px in 0..64 {
            let (x, p) = (column_x(px), img.pixel(px, 4));
            assert_eq!(p[3], 1.0, "x {x}: every ray meets the ground");
            let (want, depth) = if (20.0..30.0).contains(&x) {
                open += 1;
                (0.5 * E * cos / PI, 103.0)
            } else if (3.0..7.0).contains(&x) {
                shadow += 1;
                (0.0, 103.0)
            } else if (11.0..15.0).contains(&x) {
                square += 1;
                (E * cos / PI, 95.0)
            } else {
                continue;
            };
            // (the depth: where the ray meets the surface, from the camera plane)
            assert!(
                (img.depth[4 * 64 + px] - depth).abs() < 1e-3,
                "{optical:?} x {x}: depth {}",
                img.depth[4 * 64 + px]
            );
            for c in &p[..3] {
                assert!((c - want).abs() < 1e-5, "{optical:?} x {x}: {p:?} vs {want}");
            }
        }
        assert!(open >= 18 && shadow >= 6 && square >= 6, "{open} {shadow} {square}");
    }
    // (from below, the ground hides the light: its underside is black, opaque)
    let up = Camera::look_at(
        [16.0, 4.0, -50.0],
        [16.0, 4.0, 0.0],
        [0.0, 1.0, 0.0],
        Projection::Orthographic { parallel_scale: 2.0 },
    )
    .unwrap();
    let img = render(
        &v,
        &up,
        Some(&cls),
        &lit(OpticalModel::SingleScattering, s, vec![toward([1.0, 0.0, 1.0])]),
        None,
    )
    .unwrap();
    assert!(img.rgba.chunks(4).all(|p| p == [0.0, 0.0, 0.0, 1.0]));
}

/// A black slab (z 13…20, albedo 0, κ per mm) only absorbs: light from straight above reaches
/// a mesh below it dimmed by e^(−κL) and its reflection the eye dimmed again,
/// (albedo/π)·E·e^(−2κL), L = 7 mm; for a mesh inside the box and one below it (its shadow
/// rays start outside the box). Single scattering marches it exactly; multiple scattering's
/// delta and ratio tracking agree in the mean.
#[test]
fn a_mesh_sees_the_light_through_the_medium() {
    let v = ramp();
    let alpha = 0.1f32;
    let kappa = -(1.0 - alpha).ln();
    let want = 0.8 * E / PI * (-2.0 * kappa * 7.0).exp();
    let inside: Vec<usize> = (0..64).filter(|&px| (2.0..30.0).contains(&column_x(px))).collect();
    for z in [10.5, -3.0] {
        let mut s = Scene::new();
        quad(&mut s, (-20.0, 50.0), (-20.0, 30.0), z, 0.8);
        let st = lit(OpticalModel::SingleScattering, s.clone(), vec![toward([0.0, 0.0, 1.0])]);
        let img = render(&v, &down(), Some(&slab(alpha, 0.0)), &st, None).unwrap();
        for &px in &inside {
            let p = img.pixel(px, 4);
            assert!((p[0] - want).abs() < 2e-3 * want, "z {z}: {p:?} vs {want}");
            assert_eq!(p[3], 1.0);
            // (the depth: the black slab's first sample scatters nothing but is the first
            // that extinguishes, as the DVR's first contributing sample; z 20 is 80 mm away)
            let d = img.depth[4 * 64 + px];
            assert!((79.99..80.06).contains(&d), "z {z}: depth {d}");
        }
        let st = RenderSettings {
            samples_per_pixel: 64,
            ..lit(OpticalModel::MultipleScattering, s, vec![toward([0.0, 0.0, 1.0])])
        };
        let img = render(&v, &down(), Some(&slab(alpha, 0.0)), &st, None).unwrap();
        let (mean, z_score) = super::surface_tests::red_z_score(&img, &inside, want as f64);
        // (the paths' nearest first collision lies in the slab, near its top: 64 paths, each
        // colliding there with probability 1 − e^(−7κ) ≈ 0.52, κ ≈ 0.105 per mm)
        for &px in &inside {
            let d = img.depth[4 * 64 + px];
            assert!((79.99..87.0).contains(&d), "z {z}: depth {d}");
        }
        assert!(z_score.abs() < 4.0, "z {z}: mean {mean} vs {want} (z-score {z_score})");
    }
}

/// A square above the box (x 10…16, z = 30) shadows the medium: under a light toward
/// (1, 0, 2), every point of the slab with x in 5…7.5 lies in its shadow, so single scattering
/// there gives no light (and the medium's opacity as before); the columns the shadow misses are
/// the render without the square, to the bit.
#[test]
fn a_mesh_shadows_the_medium() {
    let v = ramp();
    let cls = slab(0.1, 1.0);
    let mut s = Scene::new();
    quad(&mut s, (10.0, 16.0), (-20.0, 30.0), 30.0, 1.0);
    let light = vec![toward([1.0, 0.0, 2.0])];
    let with = render(&v, &down(), Some(&cls), &lit(OpticalModel::SingleScattering, s, light.clone()), None)
        .unwrap();
    let bare = lit(OpticalModel::SingleScattering, Scene::new(), light);
    let without = render(&v, &down(), Some(&cls), &RenderSettings { scene: None, ..bare }, None).unwrap();
    let (mut dark, mut same) = (0, 0);
    for px in 0..64 {
        let x = column_x(px);
        let (a, b) = (with.pixel(px, 4), without.pixel(px, 4));
        if (5.2..7.3).contains(&x) {
            dark += 1;
            assert_eq!(&a[..3], &[0.0; 3], "x {x}: in the square's shadow");
            assert!(b[0] > 0.05 && a[3] == b[3] && a[3] > 0.5, "{a:?} {b:?}");
        }
        if (20.0..31.0).contains(&x) {
            same += 1;
            assert_eq!(a, b, "x {x}");
        }
    }
    assert!(dark >= 3 && same >= 20, "{dark} {same}");
}

/// The furnace: a white sphere (partly outside the box) on a white ground, in clear space
/// under a uniform sky of radiance 1: every path, however often it bounces between them,
/// brings back exactly 1, with one thread or two.
#[test]
fn a_white_scene_under_a_white_sky_is_white() {
    let v = ramp();
    let cls = slab(0.0, 1.0);
    let mut s = Scene::new();
    quad(&mut s, (-40.0, 70.0), (-40.0, 50.0), -6.0, 1.0);
    sphere(&mut s, [16.0, 4.0, -2.0], 4.0, 24, 1.0);
    let sky = SceneLight::Environment { top: [1.0; 3], bottom: [1.0; 3] };
    let st = RenderSettings { samples_per_pixel: 8, ..lit(OpticalModel::MultipleScattering, s, vec![sky]) };
    let pool = |n: usize| rayon::ThreadPoolBuilder::new().num_threads(n).build().unwrap();
    let img = pool(1).install(|| render(&v, &down(), Some(&cls), &st, None).unwrap());
    for p in img.rgba.chunks(4) {
        assert!(p.iter().all(|c| (c - 1.0).abs() < 1e-5), "{p:?}");
    }
    assert_eq!(img.rgba, pool(2).install(|| render(&v, &down(), Some(&cls), &st, None).unwrap()).rgba);
}

/// A textured plane (a slice) reflects its texel's albedo: (g/π)·E under a light from above,
/// the halves of its texture apart; in iso mode too, beside the iso-surface it meets first.
#[test]
fn a_textured_plane_reflects_its_texture() {
    let v = ramp();
    let g = v.geometry().clone();
    let mut s = Scene::new();
    // texels 1 mm apart over x −4…36: 0.2 up to x = 16, 0.6 from x = 17, interpolated between
    let tex: Vec<f32> = (0..41 * 21).map(|k| if k % 41 <= 20 { 0.2 } else { 0.6 }).collect();
    s.add_plane(&g, [-4.0, -6.0, 8.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [41, 21], tex).unwrap();
    let st = lit(OpticalModel::SingleScattering, s.clone(), vec![toward([0.0, 0.0, 1.0])]);
    let img = render(&v, &down(), Some(&slab(0.0, 1.0)), &st, None).unwrap();
    for px in 0..64 {
        let x = column_x(px);
        let want = if x < 16.0 {
            0.2
        } else if x > 17.0 {
            0.6
        } else {
            continue;
        } * E
            / PI;
        assert!((img.pixel(px, 4)[1] - want).abs() < 1e-5, "x {x}: {:?}", img.pixel(px, 4));
    }
    // iso mode: the iso-surface z = 10.5 lies above the plane and hides it; at 5.5 below it
    let iso = |value: f32| RenderSettings {
        mode: Mode::Iso,
        surfaces: vec![crate::integrate::IsoSurface { value, color: [1.0; 3], alpha: 1.0 }],
        step: None,
        ..st.clone()
    };
    let img = render(&v, &down(), None, &iso(10.5), None).unwrap();
    assert!((img.pixel(4, 4)[1] - E / PI).abs() < 1e-5 && (img.depth[4 * 64 + 4] - 89.5).abs() < 1e-3);
    let img = render(&v, &down(), None, &iso(5.5), None).unwrap();
    assert!((img.pixel(4, 4)[1] - 0.2 * E / PI).abs() < 1e-5 && (img.depth[4 * 64 + 4] - 92.0).abs() < 1e-3);
}

/// What the scene cannot take is refused, naming the option.
#[test]
fn the_scene_refuses_what_cannot_light_it() {
    let v = ramp();
    let mut s = Scene::new();
    quad(&mut s, (0.0, 1.0), (0.0, 1.0), 1.0, 1.0);
    let base = lit(OpticalModel::SingleScattering, s, vec![toward([0.0, 0.0, 1.0])]);
    let refused = |st: RenderSettings, what: &str| {
        let e = render(&v, &down(), Some(&slab(0.1, 1.0)), &st, None).unwrap_err().to_string();
        assert!(e.contains(what), "{e}");
    };
    refused(
        RenderSettings { optical: OpticalModel::EmissionAbsorption, ..base.clone() },
        "scattering models",
    );
    refused(RenderSettings { shadows: Shadows::LightVolume, ..base.clone() }, "shadows must be exact");
    let layer =
        crate::image::GeometryLayer { rgba: vec![[0.0; 4]; 64 * 8], depth: vec![f32::INFINITY; 64 * 8] };
    refused(RenderSettings { geometry: Some(layer), ..base }, "not both");
}
