//! A pixel's ray in the volume's index space: clipped by the clip planes and the crop box,
//! then to the volume's box.

use crate::camera::{CameraFrame, Ray};
use crate::integrate::IndexRay;
use crate::math::{self, V3};
use crate::volume::Geometry;

/// The ray through a pixel, clipped to the volume's box and expressed in index space.
pub fn index_ray(geometry: &Geometry, frame: &CameraFrame, px: f64, py: f64) -> Option<IndexRay> {
    clipped_index_ray(geometry, frame.ray(px, py), 0.0, f64::INFINITY)
}

/// `[t0, t1]` of a world ray kept by the clip planes and the crop box (empty: t0 ≥ t1).
pub(crate) fn clip_interval(ray: &Ray, planes: &[(V3, V3)], crop: Option<[f64; 6]>) -> (f64, f64) {
    let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
    for (point, normal) in planes {
        // keep (o + t d − point)·n ≥ 0
        let dn = math::dot(ray.dir, *normal);
        let s = math::dot(math::sub(ray.origin, *point), *normal);
        if dn.abs() < 1e-300 {
            if s < 0.0 {
                return (1.0, 0.0);
            }
        } else if dn > 0.0 {
            t0 = t0.max(-s / dn);
        } else {
            t1 = t1.min(-s / dn);
        }
    }
    if let Some(b) = crop {
        for k in 0..3 {
            let (lo, hi) = (b[2 * k], b[2 * k + 1]);
            if ray.dir[k].abs() < 1e-300 {
                if ray.origin[k] < lo || ray.origin[k] > hi {
                    return (1.0, 0.0);
                }
            } else {
                let a = (lo - ray.origin[k]) / ray.dir[k];
                let c = (hi - ray.origin[k]) / ray.dir[k];
                t0 = t0.max(a.min(c));
                t1 = t1.min(a.max(c));
            }
        }
    }
    (t0, t1)
}

/// A world ray restricted to `[tmin, tmax]` and to the volume's box, in index space.
pub fn clipped_index_ray(geometry: &Geometry, ray: Ray, tmin: f64, tmax: f64) -> Option<IndexRay> {
    let local =
        Ray { origin: geometry.world_to_local(ray.origin), dir: geometry.world_dir_to_local(ray.dir) };
    clipped_local_ray(&BoxFrame::new(geometry), local, tmin, tmax)
}

/// What clipping a local-frame ray to the box needs, computed once per image: the box and
/// the reciprocal spacing (index = local mm × 1/spacing).
#[derive(Debug, Clone, Copy)]
pub(crate) struct BoxFrame {
    lo: V3,
    hi: V3,
    inv_spacing: V3,
}

impl BoxFrame {
    pub(crate) fn new(geometry: &Geometry) -> Self {
        let (lo, hi) = geometry.local_box();
        let s = geometry.spacing;
        BoxFrame { lo, hi, inv_spacing: [1.0 / s[0], 1.0 / s[1], 1.0 / s[2]] }
    }
}

/// [`clipped_index_ray`] for a ray already in the volume's local frame (mm, axis-aligned).
#[inline]
pub(crate) fn clipped_local_ray(b: &BoxFrame, local: Ray, tmin: f64, tmax: f64) -> Option<IndexRay> {
    let (o, d) = (local.origin, local.dir);
    let (lo, hi) = (b.lo, b.hi);
    let mut t0 = tmin.max(0.0); // nothing behind the eye (or the orthographic camera plane)
    let mut t1 = tmax;
    for k in 0..3 {
        if d[k].abs() < 1e-300 {
            if o[k] < lo[k] || o[k] > hi[k] {
                return None;
            }
        } else {
            let inv = 1.0 / d[k];
            let a = (lo[k] - o[k]) * inv;
            let c = (hi[k] - o[k]) * inv;
            // (plain comparisons: a camera ray is finite, and NaN-aware `min`/`max` take
            // several instructions each on the baseline target)
            let (near, far) = if a < c { (a, c) } else { (c, a) };
            t0 = if near > t0 { near } else { t0 };
            t1 = if far < t1 { far } else { t1 };
        }
    }
    if !(t1 > t0) {
        return None;
    }
    Some(in_index(b, local, t0 as f32, t1 as f32))
}

/// A local-frame ray in index space, none of the box on it (`t0 = t1 = 0`): what a ray that
/// misses the box carries to the scene's meshes and planes.
#[inline]
pub(crate) fn index_line(b: &BoxFrame, local: Ray) -> IndexRay {
    in_index(b, local, 0.0, 0.0)
}

#[inline(always)]
fn in_index(b: &BoxFrame, Ray { origin: o, dir: d }: Ray, t0: f32, t1: f32) -> IndexRay {
    let r = b.inv_spacing;
    IndexRay {
        q0: [(o[0] * r[0]) as f32, (o[1] * r[1]) as f32, (o[2] * r[2]) as f32],
        dq: [(d[0] * r[0]) as f32, (d[1] * r[1]) as f32, (d[2] * r[2]) as f32],
        t0,
        t1,
    }
}
