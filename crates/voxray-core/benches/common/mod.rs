//! The scene every benchmark shares: a CT-like phantom (air, a soft-tissue ellipsoid with a
//! skin layer, denser "bones" inside, a little deterministic noise), in HU.
#![allow(dead_code)]

use voxray_core::camera::Camera;
use voxray_core::classify::{Classifier, TransferFunction};
use voxray_core::volume::{Geometry, Volume};

pub fn phantom_hu(n: usize) -> Volume<'static, i16> {
    let c = (n as f32 - 1.0) / 2.0;
    Volume::from_fn(Geometry::unit([n, n, n]), move |x, y, z| {
        let p = [(x as f32 - c) / c, (y as f32 - c) / c, (z as f32 - c) / c];
        let body = (p[0] / 0.8).powi(2) + (p[1] / 0.6).powi(2) + (p[2] / 0.9).powi(2);
        let bone = ((p[0] - 0.25).powi(2) + p[1].powi(2)).sqrt() < 0.15
            || ((p[0] + 0.3).powi(2) + (p[2] - 0.2).powi(2)).sqrt() < 0.12;
        let noise = ((x * 7919 + y * 104_729 + z * 1_299_709) % 61) as f32 - 30.0;
        let hu = if body > 1.0 {
            -1000.0
        } else if bone {
            900.0
        } else {
            40.0
        };
        (hu + noise) as i16
    })
}

/// The phantom with its air set to one value, −1024 HU: what a scanner's padding outside
/// the field of view looks like (57 % of the ankle CT's macrocells hold one value).
pub fn padded(v: &Volume<'_, i16>) -> Volume<'static, i16> {
    let d = v.data().iter().map(|&h| if h < -900 { -1024 } else { h }).collect::<Vec<_>>();
    Volume::new(d, v.geometry().clone()).unwrap()
}

pub fn to_u8(v: &Volume<'_, i16>) -> Volume<'static, u8> {
    let d = v.data().iter().map(|&h| (h as f32 / 8.0 + 128.0).clamp(0.0, 255.0) as u8).collect::<Vec<_>>();
    Volume::new(d, v.geometry().clone()).unwrap()
}

pub fn to_f32(v: &Volume<'_, i16>) -> Volume<'static, f32> {
    Volume::new(v.data().iter().map(|&h| h as f32).collect::<Vec<_>>(), v.geometry().clone()).unwrap()
}

/// The bone + skin classification of the CT presets.
pub fn bone_skin() -> Classifier {
    let skin = TransferFunction::new(
        vec![(-1024.0, [0.0; 3]), (-500.0, [0.93, 0.72, 0.6]), (0.0, [0.96, 0.8, 0.7])],
        vec![(-1024.0, 0.0), (-650.0, 0.0), (-400.0, 0.06), (-200.0, 0.0)],
    )
    .unwrap();
    let bone = TransferFunction::new(
        vec![(-1024.0, [0.0; 3]), (150.0, [0.55, 0.25, 0.15]), (1200.0, [1.0, 0.98, 0.92])],
        vec![(-1024.0, 0.0), (150.0, 0.0), (350.0, 0.35), (800.0, 0.75), (3071.0, 0.9)],
    )
    .unwrap();
    Classifier::new(vec![skin, bone], 1.0).unwrap()
}

pub fn camera(v: &Volume<'_, i16>) -> Camera {
    Camera::orbit(v.geometry(), 20.0, -60.0, 0.0, 1.3, true).unwrap()
}

/// Positions along straight lines through the volume (what a ray caster asks for), seeded.
pub fn ray_positions(n: usize, count: usize) -> Vec<[f32; 3]> {
    let mut s = 0x2545_f491u32;
    let mut r = move || {
        s ^= s << 13;
        s ^= s >> 17;
        s ^= s << 5;
        (s >> 8) as f32 / (1u32 << 24) as f32
    };
    let m = (n - 1) as f32;
    let mut out = Vec::with_capacity(count);
    while out.len() < count {
        let (a, b) = ([r() * m, r() * m, r() * m], [r() * m, r() * m, r() * m]);
        for i in 0..256 {
            let t = i as f32 / 255.0;
            out.push([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]), a[2] + t * (b[2] - a[2])]);
        }
    }
    out.truncate(count);
    out
}
