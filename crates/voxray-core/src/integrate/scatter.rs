//! Single scattering with shadows: at each sample along the camera ray, the light of each
//! source that reaches it through the volume, times the Henyey–Greenstein phase function and
//! the single-scattering albedo (the transfer function's colour). The medium has no emission;
//! its extinction is the DVR's κ = −ln(1 − α)/Δs₀, so a transfer function means the same
//! density in every optical model.
//!
//! The light's transmittance to a sample is marched exactly (`Shadows::Exact`: the midpoint
//! rule along the shadow ray, the camera ray's step), or read from a light volume
//! (`Shadows::LightVolume`: transmittance toward each directional light at every cell of a
//! coarser grid, built by one sweep through the classified volume, looked up trilinearly).
//! Rays that leave the volume see the environment where there is one.

use std::sync::Arc;

use rayon::prelude::*;

use crate::accel::{Classified, RayIntervals};
use crate::classify::{Classifier, OpticalTable};
use crate::math::{self, V3};
use crate::sampler::Sampler;
use crate::scene::Scene;
use crate::volume::{Geometry, Voxel};

use super::{IndexRay, IsoParams, Segments, LANES};

/// Where a directional light's direction is given: the world, or the camera's frame
/// (x right, y up, z toward the viewer).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LightSpace {
    World,
    Camera,
}

/// A light of the scattering models. Radiometric units: a directional light's `radiance` is
/// the irradiance it gives a surface facing it; a point light's, its radiant intensity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SceneLight {
    /// `toward` points to the light.
    Directional { toward: V3, space: LightSpace, radiance: [f32; 3] },
    /// At `position`, world mm.
    Point { position: V3, radiance: [f32; 3] },
    /// Radiance from every direction, `bottom` (looking down world −z) to `top` (+z).
    Environment { top: [f32; 3], bottom: [f32; 3] },
}

/// How the light's transmittance to a sample is found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shadows {
    Exact,
    LightVolume,
}

/// The Henyey–Greenstein phase function of the angle θ between the light's direction of travel
/// and the scattered one (`cos` = cos θ); it integrates to 1 over the sphere.
#[inline]
pub fn henyey_greenstein(g: f32, cos: f32) -> f32 {
    let d = 1.0 + g * g - 2.0 * g * cos;
    (1.0 - g * g) / (4.0 * std::f32::consts::PI * d * d.sqrt())
}

pub(super) struct Directional {
    /// toward the light: world (unit) and index units per mm
    pub(super) world: [f32; 3],
    pub(super) index: [f32; 3],
    pub(super) radiance: [f32; 3],
    grid: Option<Arc<LightVolume>>,
}

pub(super) struct Point {
    pub(super) world: V3,
    pub(super) radiance: [f32; 3],
}

impl Point {
    /// The unit direction from world point `w` to the light and the squared distance (None
    /// at the light itself).
    pub(super) fn toward(&self, w: V3) -> Option<(V3, f64)> {
        let to = math::sub(self.world, w);
        let r2 = math::dot(to, to);
        (r2 > 0.0).then(|| (math::scale(to, 1.0 / r2.sqrt()), r2))
    }
}

/// One frame's lights in the volume's index frame, and what the integral needs besides.
pub struct Scatter<'a> {
    /// the medium's transfer functions (none: iso-surfaces alone, in clear space)
    pub(super) cls: Option<&'a Classifier>,
    /// the frame's tabulated classification, where given (κ and colour by a look-up; multiple
    /// scattering's majorants then bound the table's entries)
    classified: Option<Arc<Classified>>,
    pub(super) geom: Geometry,
    pub(super) directional: Vec<Directional>,
    pub(super) points: Vec<Point>,
    environment: Option<([f32; 3], [f32; 3])>,
    pub(super) g: f32,
    step: f32,
    stop: f32,
    clip_planes: Vec<(V3, V3)>,
    crop: Option<[f64; 6]>,
    /// opaque meshes and planes, lit and shadowing as the iso-surfaces are
    pub(super) scene: Option<&'a Scene>,
}

impl<'a> Scatter<'a> {
    /// `camera` is `(right, up, forward)` (unit, world) for lights given in camera space.
    #[allow(clippy::too_many_arguments)]
    pub fn new<T: Voxel>(
        s: &Sampler<'_, T>,
        geom: &Geometry,
        cls: Option<&'a Classifier>,
        classified: Option<Arc<Classified>>,
        lights: &[SceneLight],
        camera: (V3, V3, V3),
        g: f32,
        step: f32,
        early_termination: f32,
        shadows: Shadows,
        clip_planes: &[(V3, V3)],
        crop: Option<[f64; 6]>,
    ) -> Self {
        let geom = geom.clone();
        let mut sc = Scatter {
            cls,
            classified,
            geom,
            directional: Vec::new(),
            points: Vec::new(),
            environment: None,
            g,
            step,
            stop: 1.0 - early_termination,
            clip_planes: clip_planes.to_vec(),
            crop,
            scene: None,
        };
        for l in lights {
            match *l {
                SceneLight::Directional { toward, space, radiance } => {
                    let (r, u, f) = camera;
                    let w = match space {
                        LightSpace::World => toward,
                        LightSpace::Camera => math::add(
                            math::add(math::scale(r, toward[0]), math::scale(u, toward[1])),
                            math::scale(f, -toward[2]),
                        ),
                    };
                    let w = math::normalize(w);
                    let index = sc.index_dir(w);
                    let mut d = Directional { world: f32x3(w), index, radiance, grid: None };
                    if shadows == Shadows::LightVolume {
                        d.grid = Some(sc.light_volume(s, index));
                    }
                    sc.directional.push(d);
                }
                SceneLight::Point { position, radiance } => {
                    sc.points.push(Point { world: position, radiance });
                }
                SceneLight::Environment { top, bottom } => sc.environment = Some((top, bottom)),
            }
        }
        sc
    }

    /// The same lights with `scene`'s meshes and planes in the medium.
    pub fn with_scene(self, scene: Option<&'a Scene>) -> Self {
        Scatter { scene: scene.filter(|s| !s.is_empty()), ..self }
    }

    /// The light volume toward a directional light (`dq`: index units per mm), kept with the
    /// frame's classification, so that a view that moves under a fixed light does not build it
    /// again (keyed by the direction, the filter and the cuts; made anew without a
    /// classification).
    fn light_volume<T: Voxel>(&self, s: &Sampler<'_, T>, dq: [f32; 3]) -> Arc<LightVolume> {
        let Some(c) = &self.classified else {
            return Arc::new(LightVolume::build(s, self, dq));
        };
        let mut key: Vec<u64> = dq.iter().map(|x| x.to_bits() as u64).collect();
        key.push(s.filter() as u64); // (the classification's key holds it only where skipping is on)
        for (p, n) in &self.clip_planes {
            key.extend(p.iter().chain(n).map(|x| x.to_bits()));
        }
        if let Some(b) = self.crop {
            key.push(u64::MAX); // (a crop box apart from a seventh plane's numbers)
            key.extend(b.iter().map(|x| x.to_bits()));
        }
        c.derived.get_or(key, || LightVolume::build(s, self, dq))
    }

    pub(super) fn index_dir(&self, w: V3) -> [f32; 3] {
        f32x3(self.geom.world_dir_to_index(w))
    }

    /// What a ray leaving the volume along `dir` (world) sees: the environment, if any.
    pub fn environment(&self, dir: V3) -> Option<[f32; 3]> {
        self.environment.map(|(top, bottom)| {
            let t = (0.5 * (dir[2] + 1.0)) as f32;
            [0, 1, 2].map(|i| bottom[i] + t * (top[i] - bottom[i]))
        })
    }

    /// Extinction κ (per mm) and albedo at index point `q`; nothing where a cut removed it.
    #[inline]
    pub(super) fn medium<T: Voxel>(
        &self,
        s: &Sampler<'_, T>,
        q: [f32; 3],
        check_cuts: bool,
    ) -> (f32, [f32; 3]) {
        if check_cuts && self.cut_away(q) {
            return (0.0, [0.0; 3]);
        }
        if self.cls.is_none() {
            return (0.0, [0.0; 3]);
        }
        self.optical_of(s.sample(q))
    }

    /// The tabulated classification the medium is looked up in, where there is one.
    pub(super) fn table(&self) -> Option<&OpticalTable> {
        self.classified.as_ref().and_then(|c| c.table.as_ref())
    }

    /// Extinction κ and albedo of a sampled value (nothing for NaN, or without a medium).
    #[inline]
    pub(super) fn optical_of(&self, v: f32) -> (f32, [f32; 3]) {
        let Some(cls) = self.cls else { return (0.0, [0.0; 3]) };
        if v.is_nan() {
            return (0.0, [0.0; 3]); // (NaN voxels are empty space)
        }
        let o = match self.table() {
            Some(t) => t.optical(v),
            None => cls.optical(v, 0.0),
        };
        (o.kappa, o.color)
    }

    pub(super) fn cut_away(&self, q: [f32; 3]) -> bool {
        let w = self.geom.index_to_world([q[0] as f64, q[1] as f64, q[2] as f64]);
        if self.clip_planes.iter().any(|(p, n)| math::dot(math::sub(w, *p), *n) < 0.0) {
            return true;
        }
        self.crop.is_some_and(|b| (0..3).any(|k| w[k] < b[2 * k] || w[k] > b[2 * k + 1]))
    }

    pub(super) fn has_cuts(&self) -> bool {
        !self.clip_planes.is_empty() || self.crop.is_some()
    }

    /// Transmittance from index point `q` along `dq` (index units per mm) for `tmax` mm or to
    /// the box's edge, by the midpoint rule at the camera ray's step.
    /// (From where it enters, for a point outside: a mesh's.)
    pub(super) fn transmittance<T: Voxel>(
        &self,
        s: &Sampler<'_, T>,
        q: [f32; 3],
        dq: [f32; 3],
        tmax: f32,
    ) -> f32 {
        let (tin, tout) = box_span(q, dq, self.geom.dims);
        let q = [q[0] + tin * dq[0], q[1] + tin * dq[1], q[2] + tin * dq[2]];
        self.march(s, q, dq, tout.min(tmax) - tin, self.step)
    }

    /// Transmittance over `[0, end]` mm from `q` along `dq` by the midpoint rule, `step` mm a
    /// piece (the last one shortened).
    fn march<T: Voxel>(&self, s: &Sampler<'_, T>, q: [f32; 3], dq: [f32; 3], end: f32, step: f32) -> f32 {
        if !(end > 0.0 && step > 0.0) {
            return 1.0; // (no length: a step of half a subnormal length is 0)
        }
        let n = (end / step).ceil() as usize;
        let cuts = self.has_cuts();
        let mut tau = 0.0f32;
        for k in 0..n {
            let a = k as f32 * step;
            let b = (a + step).min(end);
            let m = 0.5 * (a + b);
            let p = [q[0] + m * dq[0], q[1] + m * dq[1], q[2] + m * dq[2]];
            tau += self.medium(s, p, cuts).0 * (b - a);
            if tau > 30.0 {
                return 0.0; // (e^−30: nothing arrives)
            }
        }
        (-tau).exp()
    }

    /// The light arriving at `q` (index) scattered toward the eye (the camera ray's direction
    /// `dir`, world), per unit albedo: Σ radiance · transmittance · phase.
    /// `phases`: the directional lights' phase function for this ray (constant along it).
    fn inscatter<T: Voxel>(
        &self,
        s: &Sampler<'_, T>,
        q: [f32; 3],
        w: V3,
        dir: [f32; 3],
        phases: &[f32],
        iso: Option<&IsoParams<'_>>,
    ) -> [f32; 3] {
        // (a light an opaque surface hides gives nothing)
        let hidden = |dq: [f32; 3], dist: f32| self.occluded(s, iso, q, dq, dist);
        let mut out = [0.0f32; 3];
        for (l, &p) in self.directional.iter().zip(phases) {
            let t = match &l.grid {
                // (read one slice toward the light, the first stretch marched: a coarse grid
                // read at the sample itself would blur the sample's own surface into its shadow;
                // that stretch by two midpoints: marched at the camera's step it made the frame
                // 10–20 % slower and no closer to exact shadows, the ankle, 2026-12-18)
                Some(g) => {
                    let h = g.r / l.index.iter().fold(0.0f32, |m, x| m.max(x.abs()));
                    let edge = box_exit(q, l.index, self.geom.dims);
                    let near = self.march(s, q, l.index, edge.min(h), 0.5 * edge.min(h));
                    if edge <= h {
                        near
                    } else {
                        let q2 = [q[0] + h * l.index[0], q[1] + h * l.index[1], q[2] + h * l.index[2]];
                        near * g.lookup(q2)
                    }
                }
                None if hidden(l.index, f32::INFINITY) => 0.0,
                None => self.transmittance(s, q, l.index, f32::INFINITY),
            };
            for (o, r) in out.iter_mut().zip(l.radiance) {
                *o += r * t * p;
            }
        }
        for l in &self.points {
            let Some((wi, r2)) = l.toward(w) else { continue };
            let (dq, dist) = (self.index_dir(wi), r2.sqrt() as f32);
            let t = if hidden(dq, dist) { 0.0 } else { self.transmittance(s, q, dq, dist) };
            let p = henyey_greenstein(self.g, dot3(f32x3(wi), dir));
            for (o, r) in out.iter_mut().zip(l.radiance) {
                *o += r * t * p / r2 as f32;
            }
        }
        out
    }

    /// Single scattering along `ray`: `[radiance · (1 − …), 1 − transmittance]`, premultiplied as
    /// the DVR's (the caller composites what lies behind), and the number of samples. With
    /// `iso` (and the scene's meshes and planes), opaque surfaces in the medium: the ray ends at
    /// the first, which reflects the light that reaches it through the medium, and they hide the
    /// lights from the medium behind them.
    pub fn integrate<T: Voxel>(
        &self,
        s: &Sampler<'_, T>,
        ray: &IndexRay,
        world: (V3, V3),
        jitter: f32,
        intervals: RayIntervals<'_>,
        iso: Option<&IsoParams<'_>>,
    ) -> ([f32; 4], f32, u64) {
        let surface = self.first_hit(s, iso, ray, world);
        // (the depth, as the DVR's: of the first sample that scatters, or the surface)
        let mut depth = f32::INFINITY;
        let end = surface.as_ref().map_or(f32::INFINITY, |(_, t)| *t);
        let (o, d) = world;
        let dir = f32x3(d);
        let mut tr = 1.0f32;
        let mut rad = [0.0f32; 3];
        let mut n = 0u64;
        // (θ between the light's travel, −toward, and the scattered light's, −dir)
        let phases: Vec<f32> =
            self.directional.iter().map(|l| henyey_greenstein(self.g, dot3(l.world, dir))).collect();
        let mut ended = false;
        intervals.each(|a, b| {
            let b = if b < end { b } else { end };
            if !(a < b) {
                return false;
            }
            let segs = Segments::new(a, b, self.step, jitter);
            // (eight samples at a time, as the DVR takes them: most see nothing, and need no more)
            // (a lane the table's full step gives no opacity has κ = 0: passed without a look-up)
            let table = self.table();
            let mut batch = ([(0.0f32, 0.0f32); LANES], [[0.0f32; LANES]; 3], [0.0f32; LANES], [true; LANES]);
            for k in 0..segs.count() {
                let i = k % LANES;
                if i == 0 {
                    let m = (segs.count() - k).min(LANES);
                    let (seg, q) = segs.place8(k, m, ray.q0, ray.dq);
                    batch = (seg, q, [0.0; LANES], [true; LANES]);
                    s.sample8(&batch.1, &mut batch.2);
                    if let Some(t) = table {
                        let alpha = t.step8(&batch.2)[0];
                        batch.3 = alpha.map(|a| a > 0.0);
                    }
                }
                let (tm, len) = batch.0[i];
                if !(len > 0.0) {
                    continue;
                }
                n += 1;
                if !batch.3[i] {
                    continue;
                }
                let q = [batch.1[0][i], batch.1[1][i], batch.1[2][i]];
                let (kappa, albedo) = self.optical_of(batch.2[i]);
                if !(kappa > 0.0) {
                    continue;
                }
                let seg = (-kappa * len).exp();
                depth = if tm < depth { tm } else { depth };
                // (the world point only for point lights)
                let w = if self.points.is_empty() { o } else { math::add(o, math::scale(d, tm as f64)) };
                let li = self.inscatter(s, q, w, dir, &phases, iso);
                let f = tr * (1.0 - seg);
                for i in 0..3 {
                    rad[i] += f * albedo[i] * li[i];
                }
                tr *= seg;
                if tr <= self.stop {
                    ended = true;
                    return false;
                }
            }
            true
        });
        if let Some((hit, t)) = &surface {
            if !ended {
                depth = if *t < depth { *t } else { depth };
                let e = self.direct(s, iso, hit, |q0, dq, dist| self.transmittance(s, q0, dq, dist));
                for i in 0..3 {
                    rad[i] += tr * hit.albedo[i] * e[i];
                }
            }
            tr = 0.0;
        }
        ([rad[0], rad[1], rad[2], 1.0 - tr], depth, n)
    }
}

/// The optical depth toward one directional light at the corners of a grid of cells `r` voxels
/// apart (4 bytes a cell; at most about 2¹⁸ cells whatever the volume). Built by one sweep from
/// the slice nearest the light: each cell's depth is that of the point one slice toward the
/// light (bilinear in the slice before) plus the extinction between them (trapezoid rule).
/// Why depth and not transmittance: depth is linear through a homogeneous medium, so its
/// interpolation is exact there, where interpolated transmittance overestimates by about
/// (κh)²/12 (2 % in a slab of κ = 0.36 per mm).
pub struct LightVolume {
    dims: [usize; 3],
    r: f32,
    depth: Vec<f32>,
}

/// The light volume's most cells (1 MiB of depths): r voxels a cell where the volume has more
/// than 2¹⁸ r³ voxels. On the ankle (512² × 150, r = 6) the frame is 38 dB from exact shadows
/// at 2¹⁸, 40 at 2²³ (r = 2), whose build took 400 ms: the whole frame 85 and 500 ms.
const LIGHT_VOLUME_CELLS: f64 = (1u64 << 18) as f64;

impl LightVolume {
    fn build<T: Voxel>(s: &Sampler<'_, T>, sc: &Scatter<'_>, dq: [f32; 3]) -> Self {
        let vd = sc.geom.dims;
        let voxels = (vd[0] * vd[1] * vd[2]) as f64;
        let r = (voxels / LIGHT_VOLUME_CELLS).cbrt().ceil().max(1.0) as usize;
        let dims = vd.map(|n| (n - 1) / r + 1 + usize::from((n - 1) % r != 0));
        let rf = r as f32;
        // the sweep's axis: the one the light's direction leans along most
        let a = (0..3).max_by(|&i, &j| dq[i].abs().total_cmp(&dq[j].abs())).unwrap_or(2);
        let (b, c) = ((a + 1) % 3, (a + 2) % 3);
        let h = rf / dq[a].abs(); // mm between slices, along the light
        let step = [dq[0] * h, dq[1] * h, dq[2] * h]; // index units, one slice toward the light
        let hi = vd.map(|n| (n - 1) as f32);
        let cuts = sc.has_cuts();
        let kappa = |q: [f32; 3]| -> f32 {
            if (0..3).any(|k| q[k] < 0.0 || q[k] > hi[k]) {
                0.0
            } else {
                sc.medium(s, q, cuts).0
            }
        };
        let plane = dims[b] * dims[c];
        let mut t = vec![0.0f32; dims[0] * dims[1] * dims[2]];
        let at = |i: [usize; 3]| i[0] + dims[0] * (i[1] + dims[1] * i[2]);
        let order: Vec<usize> =
            if dq[a] > 0.0 { (0..dims[a]).rev().collect() } else { (0..dims[a]).collect() };
        let mut prev: Option<Vec<f32>> = None;
        for &k in &order {
            let cur: Vec<f32> = (0..plane)
                .into_par_iter()
                .map(|m| {
                    let (ib, ic) = (m % dims[b], m / dims[b]);
                    let mut g = [0usize; 3];
                    g[a] = k;
                    g[b] = ib;
                    g[c] = ic;
                    let q = g.map(|x| x as f32 * rf);
                    let q = [q[0].min(hi[0]), q[1].min(hi[1]), q[2].min(hi[2])];
                    let Some(prev) = &prev else { return 0.0 };
                    let qn = [q[0] + step[0], q[1] + step[1], q[2] + step[2]];
                    // the previous slice's depth at qn (bilinear; 0 beyond the box)
                    let (u, v) = (qn[b] / rf, qn[c] / rf);
                    let before = if u < 0.0 || v < 0.0 || u > (dims[b] - 1) as f32 || v > (dims[c] - 1) as f32
                    {
                        0.0
                    } else {
                        bilinear(prev, dims[b], dims[c], u, v)
                    };
                    before + 0.5 * (kappa(q) + kappa(qn)) * h
                })
                .collect();
            for (m, &x) in cur.iter().enumerate() {
                let mut g = [0usize; 3];
                g[a] = k;
                g[b] = m % dims[b];
                g[c] = m / dims[b];
                t[at(g)] = x;
            }
            prev = Some(cur);
        }
        LightVolume { dims, r: rf, depth: t }
    }

    /// Bytes the grid holds.
    pub fn nbytes(&self) -> usize {
        self.depth.len() * 4
    }

    fn lookup(&self, q: [f32; 3]) -> f32 {
        let d = self.dims;
        let mut i0 = [0usize; 3];
        let mut f = [0f32; 3];
        for k in 0..3 {
            let x = (q[k] / self.r).clamp(0.0, (d[k] - 1) as f32);
            let i = (x as usize).min(d[k].saturating_sub(2));
            i0[k] = i;
            f[k] = if d[k] > 1 { x - i as f32 } else { 0.0 };
        }
        let at = |x: usize, y: usize, z: usize| {
            self.depth[x.min(d[0] - 1) + d[0] * (y.min(d[1] - 1) + d[1] * z.min(d[2] - 1))]
        };
        let mut out = 0.0;
        for (dz, wz) in [(0, 1.0 - f[2]), (1, f[2])] {
            for (dy, wy) in [(0, 1.0 - f[1]), (1, f[1])] {
                for (dx, wx) in [(0, 1.0 - f[0]), (1, f[0])] {
                    out += wx * wy * wz * at(i0[0] + dx, i0[1] + dy, i0[2] + dz);
                }
            }
        }
        (-out).exp()
    }
}

fn bilinear(p: &[f32], nb: usize, nc: usize, u: f32, v: f32) -> f32 {
    let (i, j) = ((u as usize).min(nb.saturating_sub(2)), (v as usize).min(nc.saturating_sub(2)));
    let (fu, fv) = (if nb > 1 { u - i as f32 } else { 0.0 }, if nc > 1 { v - j as f32 } else { 0.0 });
    let at = |x: usize, y: usize| p[x.min(nb - 1) + nb * y.min(nc - 1)];
    (1.0 - fv) * ((1.0 - fu) * at(i, j) + fu * at(i + 1, j))
        + fv * ((1.0 - fu) * at(i, j + 1) + fu * at(i + 1, j + 1))
}

/// The times (mm, from 0 on) at which `q + t·dq` enters and leaves the voxel centres' box
/// `[0, n − 1]`: entry 0 for a point inside, and the exit as [`box_exit`] finds it; empty
/// (entry ≥ exit) where the ray misses it.
pub(super) fn box_span(q: [f32; 3], dq: [f32; 3], dims: [usize; 3]) -> (f32, f32) {
    let (mut tin, mut tout) = (0.0f32, f32::INFINITY);
    for k in 0..3 {
        let hi = (dims[k] - 1) as f32;
        if dq[k] > 0.0 {
            tout = tout.min((hi - q[k]) / dq[k]);
            if q[k] < 0.0 {
                tin = tin.max(-q[k] / dq[k]);
            }
        } else if dq[k] < 0.0 {
            tout = tout.min(-q[k] / dq[k]);
            if q[k] > hi {
                tin = tin.max((hi - q[k]) / dq[k]);
            }
        } else if q[k] < 0.0 || q[k] > hi {
            return (0.0, 0.0);
        }
    }
    (tin, tout.max(0.0))
}

/// The time (mm) at which `q + t·dq` leaves the voxel centres' box `[0, n − 1]`.
pub(super) fn box_exit(q: [f32; 3], dq: [f32; 3], dims: [usize; 3]) -> f32 {
    let mut t = f32::INFINITY;
    for k in 0..3 {
        let hi = (dims[k] - 1) as f32;
        if dq[k] > 0.0 {
            t = t.min((hi - q[k]) / dq[k]);
        } else if dq[k] < 0.0 {
            t = t.min(-q[k] / dq[k]);
        }
    }
    t.max(0.0)
}

pub(super) use crate::math::{dot3, f32x3};
