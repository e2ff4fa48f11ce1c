//! Opaque iso-surfaces lit by the scattering models' lights (mode iso with
//! `optical_model` single- or multiple-scattering). The surfaces are Lambertian, their colour
//! the albedo, two-sided, and they cast shadows: a shadow ray walks the cells exactly as the
//! camera ray does ([`integrate_iso`]), so a surface is in shadow wherever another surface, or
//! itself, lies between it and the light.
//!
//! Single scattering is direct light: at the first surface a camera ray meets, the radiance
//! (albedo/π) Σ E·cos θ over the lights it sees. Multiple scattering's paths (`paths.rs`)
//! bounce off the surfaces (cosine-weighted, so the throughput takes the albedo alone), with
//! next-event estimation to the directional and point lights at every hit, until they leave
//! the box and see the environment; so the surfaces light each other.

use super::paths::about;
use super::scatter::{box_span, f32x3};
use super::{integrate_iso, IndexRay, IsoParams, Scatter};
use crate::math::{self, V3};
use crate::sampler::Sampler;
use crate::shade::Shading;
use crate::volume::Voxel;

/// Where a ray meets a surface: the world point, the unit world normal facing
/// where the ray came from, and the surface's albedo.
pub(super) struct Hit {
    pub(super) w: V3,
    pub(super) n: V3,
    pub(super) albedo: [f32; 3],
}

/// How far off a surface a ray leaving it starts, in voxels (the hits are found to 1e-4).
pub(super) const OFFSET: f64 = 2e-3;

impl Scatter<'_> {
    /// The first opaque surface along `q0 + t·dq`: an iso-surface of `iso` for `t` in
    /// `[t0, t1]` (mm), or the scene's nearer mesh or plane (anywhere ahead); `world` is the
    /// ray's world origin and unit direction. The hit and its time.
    pub(super) fn first_hit<T: Voxel>(
        &self,
        s: &Sampler<'_, T>,
        iso: Option<&IsoParams<'_>>,
        ray: &IndexRay,
        (wo, wd): (V3, V3),
    ) -> Option<(Hit, f32)> {
        let mut best = None;
        if let Some(iso) = iso.filter(|_| ray.t0 < ray.t1) {
            let unlit = IsoParams { shading: Shading::NONE, early_termination: 1.0, ..*iso };
            let view = f32x3(math::scale(wd, -1.0));
            let (c, t) = integrate_iso(s, ray, &unlit, view);
            if t.is_finite() && c[3] > 0.0 {
                let g = iso.gradient.world(s, ray.at(t));
                let g = [g[0] as f64, g[1] as f64, g[2] as f64];
                let len = math::norm(g);
                // (out of brighter values)
                let n = if len > 0.0 { math::scale(g, -1.0 / len) } else { math::scale(wd, -1.0) };
                best = Some((n, [c[0] / c[3], c[1] / c[3], c[2] / c[3]], t));
            }
        }
        if let Some(scene) = self.scene {
            let tmax = best.map_or(f32::INFINITY, |b| b.2);
            if let Some(h) = scene.closest(ray.q0, ray.dq, tmax) {
                best = Some((h.normal, h.albedo, h.t));
            }
        }
        let (mut n, albedo, t) = best?;
        // (turned toward the ray's origin: two-sided)
        if math::dot(n, wd) > 0.0 {
            n = math::scale(n, -1.0);
        }
        let w = math::add(wo, math::scale(wd, t as f64));
        Some((Hit { w, n, albedo }, t))
    }

    /// Whether a surface (of `iso`, or the scene's) lies within `dist` mm of index point `q0`
    /// along `dq` (index units per mm): the light that way is blocked.
    pub(super) fn occluded<T: Voxel>(
        &self,
        s: &Sampler<'_, T>,
        iso: Option<&IsoParams<'_>>,
        q0: [f32; 3],
        dq: [f32; 3],
        dist: f32,
    ) -> bool {
        if let Some(iso) = iso {
            let (t0, t1) = box_span(q0, dq, self.geom.dims);
            let t1 = t1.min(dist);
            if t1 > t0 {
                let unlit = IsoParams { shading: Shading::NONE, early_termination: 1.0, ..*iso };
                let ray = IndexRay { q0, dq, t0, t1 };
                if integrate_iso(s, &ray, &unlit, [0.0, 0.0, 1.0]).1.is_finite() {
                    return true;
                }
            }
        }
        self.scene.is_some_and(|sc| sc.blocked(q0, dq, dist))
    }

    /// A ray leaving `hit` toward `to` (world unit): its start off the surface, index units,
    /// and its direction in index units per mm.
    pub(super) fn leaving(&self, hit: &Hit, to: V3) -> ([f32; 3], [f32; 3]) {
        let sp = self.geom.spacing;
        let off = OFFSET * sp[0].min(sp[1]).min(sp[2]);
        let w = math::add(hit.w, math::scale(hit.n, off));
        let local = self.geom.world_to_local(w);
        let q0 = [(local[0] / sp[0]) as f32, (local[1] / sp[1]) as f32, (local[2] / sp[2]) as f32];
        (q0, self.index_dir(to))
    }

    /// The direct light a surface point reflects, per unit albedo: (1/π) Σ E·cos θ·T over the
    /// directional and point lights no surface hides, T the medium's transmittance toward
    /// each (`through(q0, dq, dist)`; 1 without a medium).
    pub(super) fn direct<T: Voxel>(
        &self,
        s: &Sampler<'_, T>,
        iso: Option<&IsoParams<'_>>,
        hit: &Hit,
        mut through: impl FnMut([f32; 3], [f32; 3], f32) -> f32,
    ) -> [f32; 3] {
        let mut out = [0.0f32; 3];
        let inv_pi = std::f32::consts::FRAC_1_PI;
        let mut add = |to: V3, dist: f32, radiance: [f32; 3], falloff: f32| {
            let cos = math::dot(hit.n, to) as f32;
            if !(cos > 0.0) {
                return;
            }
            let (q0, dq) = self.leaving(hit, to);
            if self.occluded(s, iso, q0, dq, dist) {
                return;
            }
            let t = through(q0, dq, dist);
            for (o, r) in out.iter_mut().zip(radiance) {
                *o += r * cos * inv_pi * t * falloff;
            }
        };
        for l in &self.directional {
            add([l.world[0] as f64, l.world[1] as f64, l.world[2] as f64], f32::INFINITY, l.radiance, 1.0);
        }
        for l in &self.points {
            let Some((to, r2)) = l.toward(hit.w) else { continue };
            add(to, r2.sqrt() as f32, l.radiance, 1.0 / r2 as f32);
        }
        out
    }

    /// Single scattering off the surfaces: the first surface `ray` meets, lit directly, as
    /// premultiplied RGBA (opaque), and its time; None where the ray meets none.
    pub fn lit_surface<T: Voxel>(
        &self,
        s: &Sampler<'_, T>,
        iso: Option<&IsoParams<'_>>,
        ray: &IndexRay,
        world: (V3, V3),
    ) -> Option<([f32; 4], f32)> {
        let (hit, t) = self.first_hit(s, iso, ray, world)?;
        let e = self.direct(s, iso, &hit, |_, _, _| 1.0);
        let a = hit.albedo;
        Some(([a[0] * e[0], a[1] * e[1], a[2] * e[2], 1.0], t))
    }
}

/// A direction about the unit normal `n` with density cos θ / π (Malley's method: a uniform
/// point of the unit disc, lifted to the hemisphere).
pub(super) fn cosine_about(n: V3, u1: f32, u2: f32) -> V3 {
    let sin = (u1 as f64).sqrt();
    let cos = (1.0 - u1 as f64).max(0.0).sqrt();
    about(n, cos, sin, 2.0 * std::f64::consts::PI * u2 as f64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::PathRng;

    /// Cosine-weighted directions: E[cos θ] = 2/3 and every one in the hemisphere.
    #[test]
    fn cosine_directions_have_the_cosine_density() {
        let n = math::normalize([0.3, -0.5, 0.8]);
        let mut rng = PathRng::new(7, 0);
        let m = 20000;
        let mut sum = 0.0;
        for _ in 0..m {
            let d = cosine_about(n, rng.uniform(), rng.uniform());
            let c = math::dot(d, n);
            assert!(c >= 0.0 && (math::norm(d) - 1.0).abs() < 1e-9);
            sum += c;
        }
        let mean = sum / m as f64;
        // (σ of cos θ under this density: √(1/2 − 4/9) ≈ 0.236)
        assert!((mean - 2.0 / 3.0).abs() < 4.0 * 0.236 / (m as f64).sqrt(), "{mean}");
    }
}
