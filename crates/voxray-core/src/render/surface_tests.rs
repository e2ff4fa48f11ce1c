//! Iso-surfaces lit by the scattering models: Lambert's law, cast shadows, and paths that
//! bounce off the surfaces (closed forms; with albedo 1 under a uniform sky every path brings
//! back exactly 1).

use super::*;
use crate::camera::Projection;
use crate::classify::Classifier;
use crate::integrate::{IsoSurface, LightSpace, OpticalModel, SceneLight};
use crate::math;
use crate::volume::Geometry;

/// Values rising along z (v = z, 1 mm voxels), so that the iso-surface 10.5 is the plane
/// z = 10.5, with a block of low values (x 8…14, z 15…19, every y) standing above it: its
/// surface casts a shadow on the plane.
fn plane_and_block(block: bool) -> Volume<'static, f32> {
    let g = Geometry::new([32, 8, 24], [1.0; 3], [0.0; 3], math::IDENTITY).unwrap();
    Volume::from_fn(g, move |x, _, z| {
        let inside = block && (8..=14).contains(&x) && (15..=19).contains(&z);
        if inside {
            0.0
        } else {
            z as f32
        }
    })
}

/// Looking straight down −z, 1 mm a pixel across x (64 × 8 pixels over x 0…32, y 2…6).
pub(super) fn down() -> Camera {
    Camera::look_at(
        [16.0, 4.0, 100.0],
        [16.0, 4.0, 0.0],
        [0.0, 1.0, 0.0],
        Projection::Orthographic { parallel_scale: 2.0 },
    )
    .unwrap()
}

fn lit(optical: OpticalModel, albedo: [f32; 3], lights: Vec<SceneLight>) -> RenderSettings {
    RenderSettings {
        width: 64,
        height: 8,
        mode: Mode::Iso,
        optical,
        surfaces: vec![IsoSurface { value: 10.5, color: albedo, alpha: 1.0 }],
        lights: Some(lights),
        samples_per_pixel: 4,
        ..Default::default()
    }
}

/// The world x of pixel column `px`'s centre.
pub(super) fn column_x(cam: &Camera, px: usize) -> f64 {
    cam.frame(64, 8).unwrap().ray(px as f64 + 0.5, 4.0).origin[0]
}

const E: f32 = 3.0;

fn sun() -> SceneLight {
    // from 45° toward +x
    let s = std::f64::consts::FRAC_1_SQRT_2;
    SceneLight::Directional { toward: [s, 0.0, s], space: LightSpace::World, radiance: [E; 3] }
}

/// Single scattering: an open stretch of the plane reflects (albedo/π)·E·cos 45°; where the
/// block stands between it and the light (x 3…6 on the plane), nothing.
#[test]
fn a_lit_plane_follows_lambert_and_the_block_shadows_it() {
    let v = plane_and_block(true);
    let cam = down();
    let albedo = [0.8f32, 0.6, 0.4];
    let img =
        render(&v, &cam, None, &lit(OpticalModel::SingleScattering, albedo, vec![sun()]), None).unwrap();
    let want = E * std::f32::consts::FRAC_1_SQRT_2 / std::f32::consts::PI;
    let (mut open, mut shadowed) = (0, 0);
    for px in 0..64 {
        let x = column_x(&cam, px);
        let p = img.pixel(px, 4);
        if (20.0..28.0).contains(&x) {
            open += 1;
            for k in 0..3 {
                assert!((p[k] - albedo[k] * want).abs() < 1e-4 * want, "x {x}: {p:?}");
            }
            assert_eq!(p[3], 1.0);
            assert!((img.depth[4 * 64 + px] - (100.0 - 10.5)).abs() < 1e-3);
        }
        if (3.0..6.0).contains(&x) {
            shadowed += 1;
            assert_eq!(&p[..3], &[0.0; 3], "x {x}: in the block's shadow");
            assert_eq!(p[3], 1.0);
        }
    }
    assert!(open >= 14 && shadowed >= 5, "{open} {shadowed}");
    // the light from straight above: no shadow there, the full E/π
    let above =
        SceneLight::Directional { toward: [0.0, 0.0, 1.0], space: LightSpace::World, radiance: [E; 3] };
    let img =
        render(&v, &cam, None, &lit(OpticalModel::SingleScattering, albedo, vec![above]), None).unwrap();
    let px = (0..64).find(|&px| (4.0..5.0).contains(&column_x(&cam, px))).unwrap();
    assert!((img.pixel(px, 4)[0] - albedo[0] * E / std::f32::consts::PI).abs() < 1e-4);
}

/// Multiple scattering on the plane alone: a path reflects once and leaves upward, so its
/// pixel is single scattering's exactly; with albedo 1 under a uniform sky of radiance 1 every
/// path brings back exactly 1, however often it bounces between the block and the plane.
#[test]
fn paths_off_the_surfaces_meet_their_closed_forms() {
    let cam = down();
    let albedo = [0.8f32, 0.6, 0.4];
    let plane = plane_and_block(false);
    let ss =
        render(&plane, &cam, None, &lit(OpticalModel::SingleScattering, albedo, vec![sun()]), None).unwrap();
    let ms = render(&plane, &cam, None, &lit(OpticalModel::MultipleScattering, albedo, vec![sun()]), None)
        .unwrap();
    for (a, b) in ms.rgba.iter().zip(&ss.rgba) {
        assert!((a - b).abs() < 1e-5, "{a} vs {b}");
    }
    let sky = SceneLight::Environment { top: [1.0; 3], bottom: [1.0; 3] };
    let block = plane_and_block(true);
    let st = RenderSettings {
        samples_per_pixel: 16,
        ..lit(OpticalModel::MultipleScattering, [1.0; 3], vec![sky])
    };
    let pool = |n: usize| rayon::ThreadPoolBuilder::new().num_threads(n).build().unwrap();
    let img = pool(1).install(|| render(&block, &cam, None, &st, None).unwrap());
    // (the columns past the box see the sky itself: 1 too, with no opacity)
    for p in img.rgba.chunks(4) {
        for &c in &p[..3] {
            assert!((c - 1.0).abs() < 1e-5, "{p:?}");
        }
    }
    assert!(img.rgba.chunks(4).filter(|p| p[3] == 1.0).count() >= 8 * 60);
    // (and the same for two threads, and with a coloured sky and albedo the product)
    assert_eq!(img.rgba, pool(2).install(|| render(&block, &cam, None, &st, None).unwrap()).rgba);
    let warm = SceneLight::Environment { top: [1.0, 0.5, 0.25], bottom: [1.0, 0.5, 0.25] };
    let st = RenderSettings {
        lights: Some(vec![warm]),
        ..lit(OpticalModel::MultipleScattering, [0.5; 3], vec![])
    };
    let img = render(&plane, &cam, None, &st, None).unwrap();
    let p = img.pixel(10, 4);
    assert!((p[0] - 0.5).abs() < 1e-5 && (p[1] - 0.25).abs() < 1e-5 && (p[2] - 0.125).abs() < 1e-5, "{p:?}");
}

/// What iso-surfaces cannot take in the scattering models is refused, naming the option.
#[test]
fn iso_surfaces_in_the_scattering_models_refuse_what_they_cannot_use() {
    let v = plane_and_block(false);
    let cam = down();
    let base = lit(OpticalModel::SingleScattering, [1.0; 3], vec![sun()]);
    let refused = |st: RenderSettings, what: &str| {
        let e = render(&v, &cam, None, &st, None).unwrap_err().to_string();
        assert!(e.contains(what), "{e}");
    };
    refused(
        RenderSettings { shading: crate::shade::Shading::lambert(), ..base.clone() },
        "shading must be none",
    );
    refused(RenderSettings { shadows: crate::integrate::Shadows::LightVolume, ..base.clone() }, "shadows");
    let glass = vec![IsoSurface { value: 10.5, color: [1.0; 3], alpha: 0.5 }];
    refused(RenderSettings { surfaces: glass, ..base.clone() }, "opaque");
    refused(RenderSettings { optical: OpticalModel::Absorption, ..base }, "optical_model absorption");
}

/// The plane (v = z, iso-surface 10.5) under a slab of medium (values 13…20) with opacity α
/// per mm and albedo `medium_albedo`, in DVR mode with the plane as an opaque surface.
fn under_a_slab(
    optical: OpticalModel,
    alpha: f32,
    medium_albedo: f32,
    lights: Vec<SceneLight>,
) -> (Classifier, RenderSettings) {
    use crate::classify::TransferFunction;
    let tf = TransferFunction::new(
        vec![(0.0, [medium_albedo; 3])],
        vec![(12.999, 0.0), (13.0, alpha), (20.0, alpha), (20.001, 0.0)],
    )
    .unwrap();
    let st = RenderSettings {
        mode: Mode::Dvr,
        step: Some(0.05),
        early_termination: 1.0,
        samples_per_pixel: 64,
        ..lit(optical, [0.8, 0.6, 0.4], lights)
    };
    (Classifier::new(vec![tf], 1.0).unwrap(), st)
}

/// A black (albedo 0) slab only absorbs: light from straight above reaches the plane dimmed
/// by e^(−κL) and its reflection reaches the eye dimmed again, (albedo/π)·E·e^(−2κL) with
/// L = 7 mm; single scattering marches it exactly, multiple scattering's paths (delta and
/// ratio tracking) agree in the mean.
#[test]
fn a_surface_in_a_medium_sees_the_light_through_it() {
    let v = plane_and_block(false);
    let cam = down();
    let above =
        SceneLight::Directional { toward: [0.0, 0.0, 1.0], space: LightSpace::World, radiance: [E; 3] };
    let alpha = 0.1f32;
    let kappa = -(1.0 - alpha).ln();
    let want = |a: f32| a * E / std::f32::consts::PI * (-2.0 * kappa * 7.0).exp();
    let (cls, st) = under_a_slab(OpticalModel::SingleScattering, alpha, 0.0, vec![above]);
    let img = render(&v, &cam, Some(&cls), &st, None).unwrap();
    let inside: Vec<usize> = (0..64).filter(|&px| (2.0..30.0).contains(&column_x(&cam, px))).collect();
    for &px in &inside {
        let p = img.pixel(px, 4);
        assert!((p[0] - want(0.8)).abs() < 2e-3 * want(0.8), "{p:?} vs {}", want(0.8));
        assert_eq!(p[3], 1.0, "opaque: the surface ends the ray");
    }
    let (cls, st) = under_a_slab(OpticalModel::MultipleScattering, alpha, 0.0, vec![above]);
    let img = render(&v, &cam, Some(&cls), &st, None).unwrap();
    let (mean, z) = red_z_score(&img, &inside, want(0.8) as f64);
    assert!(z.abs() < 4.0, "mean {mean} vs {} (z {z})", want(0.8));
}

/// The mean red of the pixels in `columns` over every row of a 64 × 8 image, and its
/// z-score against `want` (the pixels' own spread as the standard error's).
pub(super) fn red_z_score(img: &Image, columns: &[usize], want: f64) -> (f64, f64) {
    let reds: Vec<f64> = (0..img.height)
        .flat_map(|y| columns.iter().map(move |&px| (px, y)))
        .map(|(px, y)| img.pixel(px, y)[0] as f64)
        .collect();
    let n = reds.len() as f64;
    let mean = reds.iter().sum::<f64>() / n;
    let sd = (reds.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    (mean, (mean - want) / (sd / n.sqrt()))
}

/// Light from below: the plane stands between it and the slab above, so neither the slab
/// (albedo 1) nor the plane's top face gets any: black, in both models.
#[test]
fn a_surface_hides_the_light_from_the_medium_behind_it() {
    let v = plane_and_block(false);
    let cam = down();
    let below =
        SceneLight::Directional { toward: [0.0, 0.0, -1.0], space: LightSpace::World, radiance: [E; 3] };
    for optical in [OpticalModel::SingleScattering, OpticalModel::MultipleScattering] {
        let (cls, st) = under_a_slab(optical, 0.1, 1.0, vec![below]);
        let img = render(&v, &cam, Some(&cls), &st, None).unwrap();
        let px = 32;
        assert_eq!(&img.pixel(px, 4)[..3], &[0.0; 3], "{optical:?}");
        // (and without the plane the slab glows)
        let st = RenderSettings { surfaces: vec![], ..st };
        let img = render(&v, &cam, Some(&cls), &st, None).unwrap();
        assert!(img.pixel(px, 4)[0] > 0.01, "{optical:?}");
    }
}
