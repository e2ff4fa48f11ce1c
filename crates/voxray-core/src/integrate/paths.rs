//! Multiple scattering by volumetric path tracing: free flights by delta tracking against a
//! majorant of the extinction (per macrocell, the largest κ its value range can take, or one
//! for the whole volume), next-event estimation to the directional and point lights with
//! ratio-tracked transmittance, the environment met by paths that leave, phase sampling of
//! Henyey–Greenstein, Russian roulette on the throughput. Each sample's random numbers are a
//! hash of (seed, pixel, sample, draw), never a shared generator, so the image is the same for
//! any thread count. The medium is the transfer function's: κ and albedo, no emission.

use crate::accel::{MacroGrid, MACROCELL};
use crate::math::{self, V3};
use crate::rng::PathRng;
use crate::sampler::Sampler;
use crate::volume::Voxel;

use super::scatter::{box_span, dot3, f32x3, henyey_greenstein, Scatter};
use super::surface::{cosine_about, OFFSET};
use super::{IndexRay, IsoParams};

/// What the free flights are sampled against.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MajorantGrid {
    /// Per macrocell: tight bounds, short flights through dense cells, long leaps through
    /// clear ones.
    Local,
    /// One bound for the whole volume (the textbook's delta tracking).
    Global,
}

/// Majorants of κ per macrocell (the grid's value range through the transfer functions), and
/// their maximum.
pub struct Majorants {
    cells: [usize; 3],
    kmax: Vec<f32>,
    global: f32,
    kind: MajorantGrid,
}

impl Majorants {
    /// No medium at all: every flight leaves (paths that meet only surfaces).
    pub fn none() -> Self {
        Majorants { cells: [1; 3], kmax: vec![0.0], global: 0.0, kind: MajorantGrid::Global }
    }

    pub fn new(grid: &MacroGrid, s: &Scatter<'_>, kind: MajorantGrid) -> Self {
        let kmax: Vec<f32> = (0..grid.cell_count())
            .map(|i| {
                let (lo, hi) = grid.range(i);
                if lo <= hi {
                    // (of the table the medium is looked up in, where it is; else of the
                    // transfer functions themselves)
                    match s.table() {
                        Some(t) => t.max_kappa(lo, hi),
                        None => s.cls.map_or(0.0, |c| c.max_kappa(lo, hi)),
                    }
                } else {
                    0.0
                }
            })
            .collect();
        let global = kmax.iter().copied().fold(0.0, f32::max);
        Majorants { cells: grid.cells(), kmax, global, kind }
    }
}

impl Scatter<'_> {
    /// Delta tracking along `q0 + t·dq`, `t` in `[t0, t1]`: the time of the first real
    /// collision, or None where the ray leaves.
    fn free_flight<T: Voxel>(
        &self,
        s: &Sampler<'_, T>,
        maj: &Majorants,
        ray: ([f32; 3], [f32; 3]),
        (t0, t1): (f32, f32),
        rng: &mut PathRng,
    ) -> Option<(f32, [f32; 3])> {
        let cuts = self.has_cuts();
        let mut t = t0;
        while let Some((tn, q, mu)) = tentative(maj, ray, t, t1, rng) {
            t = tn;
            let (k, albedo) = self.medium(s, q, cuts);
            if rng.uniform() * mu < k {
                return Some((t, albedo));
            }
        }
        None
    }

    /// Ratio tracking: an unbiased estimate of the transmittance along `q0 + t·dq` for
    /// `t` in `[0, tmax]` (the box's edge at most), with Russian roulette once it is small.
    fn transmittance_estimate<T: Voxel>(
        &self,
        s: &Sampler<'_, T>,
        maj: &Majorants,
        q0: [f32; 3],
        dq: [f32; 3],
        tmax: f32,
        rng: &mut PathRng,
    ) -> f32 {
        let cuts = self.has_cuts();
        // (from where it enters the box, for a point outside: a mesh's)
        let (t0, t1) = box_span(q0, dq, self.geom.dims);
        let t1 = t1.min(tmax);
        let (mut t, mut tr) = (t0, 1.0f32);
        while let Some((tn, q, mu)) = tentative(maj, (q0, dq), t, t1, rng) {
            t = tn;
            tr *= 1.0 - (self.medium(s, q, cuts).0 / mu).min(1.0);
            if tr < 0.1 {
                if rng.uniform() > 0.5 {
                    return 0.0;
                }
                tr *= 2.0;
            }
        }
        tr
    }

    /// One path from the camera along `ray` (`world`: its origin and unit direction): the
    /// radiance it carries back (what lies behind the volume is the caller's), where its first
    /// flight met the medium or a surface (its time; `None` if it met neither), and the
    /// collisions it had. With `iso`,
    /// opaque Lambertian surfaces in the medium: a flight that reaches one before a collision
    /// reflects off it (cosine-weighted: the throughput takes the albedo alone), and they hide
    /// the lights from what lies behind them. With [`Majorants::none`], surfaces alone.
    #[allow(clippy::too_many_arguments)]
    pub fn trace_path<T: Voxel>(
        &self,
        s: &Sampler<'_, T>,
        maj: &Majorants,
        ray: &IndexRay,
        world: (V3, V3),
        rng: &mut PathRng,
        max_bounces: u32,
        iso: Option<&IsoParams<'_>>,
    ) -> ([f32; 3], Option<f32>, u64) {
        let mut sum = [0.0f32; 3];
        // (the time of the first flight's collision or surface: where the path met something)
        let mut met = None;
        let mut events = 0u64;
        let (mut q0, mut dq, mut t0, mut t1) = (ray.q0, ray.dq, ray.t0, ray.t1);
        let (mut wo, mut wd) = world;
        let mut beta = [1.0f32; 3];
        for bounce in 0..=max_bounces {
            let surface = self.first_hit(s, iso, &IndexRay { q0, dq, t0, t1 }, (wo, wd));
            // (a mesh may lie beyond the box: the medium ends at its edge)
            let end = surface.as_ref().map_or(t1, |(_, t)| t.min(t1));
            let flight = self.free_flight(s, maj, (q0, dq), (t0, end), rng);
            if let (None, Some((hit, th))) = (&flight, &surface) {
                // the flight reached a surface: it reflects there
                events += 1;
                if bounce == 0 {
                    met = Some(*th);
                }
                beta = [0, 1, 2].map(|k| beta[k] * hit.albedo[k]);
                let e = self
                    .direct(s, iso, hit, |q, d, dist| self.transmittance_estimate(s, maj, q, d, dist, rng));
                for k in 0..3 {
                    sum[k] += beta[k] * e[k];
                }
                if bounce == max_bounces || !self.roulette(&mut beta, bounce, rng) {
                    break;
                }
                wd = cosine_about(hit.n, rng.uniform(), rng.uniform());
                (q0, dq) = self.leaving(hit, wd);
                wo = math::add(hit.w, math::scale(hit.n, OFFSET * self.geom.min_spacing()));
                (t0, t1) = box_span(q0, dq, self.geom.dims);
                continue;
            }
            let Some((t, albedo)) = flight else {
                if bounce > 0 {
                    if let Some(env) = self.environment(wd) {
                        for k in 0..3 {
                            sum[k] += beta[k] * env[k];
                        }
                    }
                }
                break;
            };
            events += 1;
            if bounce == 0 {
                met = Some(t);
            }
            let q = [q0[0] + t * dq[0], q0[1] + t * dq[1], q0[2] + t * dq[2]];
            let w = math::add(wo, math::scale(wd, t as f64));
            beta = [beta[0] * albedo[0], beta[1] * albedo[1], beta[2] * albedo[2]];
            let dir = f32x3(wd);
            // next-event estimation to the lights that paths cannot hit
            // (a light an opaque surface hides gives nothing)
            let hidden = |dq: [f32; 3], dist: f32| self.occluded(s, iso, q, dq, dist);
            for l in &self.directional {
                let tr = if hidden(l.index, f32::INFINITY) {
                    0.0
                } else {
                    self.transmittance_estimate(s, maj, q, l.index, f32::INFINITY, rng)
                };
                let p = henyey_greenstein(self.g, dot3(l.world, dir)) * tr;
                for k in 0..3 {
                    sum[k] += beta[k] * l.radiance[k] * p;
                }
            }
            for l in &self.points {
                let Some((wi, r2)) = l.toward(w) else { continue };
                let (r, d) = (r2.sqrt() as f32, self.index_dir(wi));
                let tr = if hidden(d, r) { 0.0 } else { self.transmittance_estimate(s, maj, q, d, r, rng) };
                let p = henyey_greenstein(self.g, dot3(f32x3(wi), dir)) * tr / r2 as f32;
                for k in 0..3 {
                    sum[k] += beta[k] * l.radiance[k] * p;
                }
            }
            if bounce == max_bounces {
                break;
            }
            if !self.roulette(&mut beta, bounce, rng) {
                break;
            }
            wd = sample_hg(self.g, wd, rng.uniform(), rng.uniform());
            wo = w;
            q0 = q;
            dq = self.index_dir(wd);
            (t0, t1) = box_span(q, dq, self.geom.dims);
        }
        (sum, met, events)
    }

    /// Russian roulette on the throughput from the fourth event (never on a path that keeps
    /// all of it): false where the path ends, else the survivor's throughput scaled up.
    pub(super) fn roulette(&self, beta: &mut [f32; 3], bounce: u32, rng: &mut PathRng) -> bool {
        let m = beta[0].max(beta[1]).max(beta[2]);
        if bounce >= 3 && m < 1.0 {
            if !(m > 0.0) || rng.uniform() >= m {
                return false;
            }
            *beta = beta.map(|b| b / m);
        }
        true
    }
}

/// The next tentative collision after `t` on `q0 + t·dq` before `t1`, sampled against the
/// majorants cell by cell: one exponential optical depth, spent cell by cell (the majorant
/// times the length through it) until a cell holds the rest, so one logarithm a collision
/// rather than one a cell; the cells walked in order (Amanatides & Woo), each exit time from
/// its plane, never accumulated. Its time, point and majorant.
fn tentative(
    maj: &Majorants,
    (q0, dq): ([f32; 3], [f32; 3]),
    mut t: f32,
    t1: f32,
    rng: &mut PathRng,
) -> Option<(f32, [f32; 3], f32)> {
    let mut tau = -(1.0 - rng.uniform()).ln();
    let at = |tn: f32, mu: f32| Some((tn, [q0[0] + tn * dq[0], q0[1] + tn * dq[1], q0[2] + tn * dq[2]], mu));
    if maj.kind == MajorantGrid::Global {
        let mu = maj.global;
        return if mu > 0.0 && t + tau / mu < t1 { at(t + tau / mu, mu) } else { None };
    }
    if !(t < t1) {
        return None;
    }
    let m = MACROCELL as f32;
    let n = maj.cells;
    let stride = [1isize, n[0] as isize, (n[0] * n[1]) as isize];
    let mut c = [0isize; 3];
    let mut next = [f32::INFINITY; 3];
    let mut step = [0isize; 3];
    let inv = dq.map(|d| 1.0 / d);
    // the time the ray reaches cell `ck`'s far plane along axis k
    let plane = |k: usize, ck: isize, up: bool| ((ck + isize::from(up)) as f32 * m - q0[k]) * inv[k];
    for k in 0..3 {
        let q = q0[k] + t * dq[k];
        c[k] = ((q.max(0.0) * (1.0 / m)) as isize).min(n[k] as isize - 1);
        if dq[k] != 0.0 {
            step[k] = if dq[k] > 0.0 { 1 } else { -1 };
            next[k] = plane(k, c[k], dq[k] > 0.0);
        }
    }
    let mut idx = c[0] + stride[1] * c[1] + stride[2] * c[2];
    loop {
        let k = if next[0] <= next[1] && next[0] <= next[2] {
            0
        } else if next[1] <= next[2] {
            1
        } else {
            2
        };
        let end = next[k].min(t1).max(t);
        let mu = maj.kmax[idx as usize];
        let depth = mu * (end - t);
        if tau < depth {
            return at(t + tau / mu, mu);
        }
        tau -= depth;
        t = end;
        if t >= t1 {
            return None;
        }
        c[k] += step[k];
        if c[k] < 0 || c[k] >= n[k] as isize {
            return None;
        }
        idx += step[k] * stride[k];
        next[k] = plane(k, c[k], step[k] > 0);
    }
}

/// A direction scattered from `d` (unit, world) with Henyey–Greenstein's distribution of the
/// angle to it (pbrt's inversion).
fn sample_hg(g: f32, d: V3, u1: f32, u2: f32) -> V3 {
    let cos = if g.abs() < 1e-3 {
        1.0 - 2.0 * u1
    } else {
        let s = (1.0 - g * g) / (1.0 - g + 2.0 * g * u1);
        (1.0 + g * g - s * s) / (2.0 * g)
    }
    .clamp(-1.0, 1.0) as f64;
    let sin = (1.0 - cos * cos).max(0.0).sqrt();
    about(d, cos, sin, 2.0 * std::f64::consts::PI * u2 as f64)
}

/// The unit direction at angle θ (`cos`, `sin`) from the unit `axis` and azimuth `phi` about
/// it, in an orthonormal frame made from the axis alone.
pub(super) fn about(axis: V3, cos: f64, sin: f64, phi: f64) -> V3 {
    let a = if axis[0].abs() > 0.9 { [0.0, 1.0, 0.0] } else { [1.0, 0.0, 0.0] };
    let u = math::normalize(math::cross(axis, a));
    let v = math::cross(axis, u);
    math::normalize(math::add(
        math::add(math::scale(u, sin * phi.cos()), math::scale(v, sin * phi.sin())),
        math::scale(axis, cos),
    ))
}
