//! Direct volume rendering: the emission–absorption integral, absorption-only and emission-only.

use std::cell::Cell;

use super::{Batcher, IndexRay, Segments, LANES};
use crate::accel::RayIntervals;
use crate::classify::{Classification, Classifier, Optical};
use crate::classify::{OpticalTable, PreIntegral, PreTable};
use crate::gradient::{index_gradient8, GradientScheme, GradientSource};
use crate::sampler::Sampler;
use crate::shade::{shade_terms, shade_terms8, Shading};
use crate::volume::Voxel;

/// Which optical model the volume rendering integral uses (Max 1995).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OpticalModel {
    /// Particles that glow and absorb: RGB = c·(1 − e^(−κL)), A = 1 − e^(−κL) for a slab.
    EmissionAbsorption,
    /// Black particles that only dim the background: RGB = 0, A = 1 − e^(−κL).
    Absorption,
    /// Glow without absorption: RGB = c·κ·L (not clamped), A = 0.
    Emission,
    /// No emission: the lights' radiance scattered once toward the eye, attenuated on both
    /// legs (see [`crate::integrate::Scatter`]); the colour is the albedo.
    SingleScattering,
    /// No emission: the lights' and the environment's radiance scattered any number of times,
    /// by path tracing ([`crate::integrate::Majorants`]); the colour is the albedo.
    MultipleScattering,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Compositing {
    /// Front to back with early ray termination.
    FrontToBack,
    /// Back to front (the painter's order); gives the same image up to the termination threshold.
    BackToFront,
}

/// Per-render parameters of the DVR integrator.
#[derive(Debug, Clone, Copy)]
pub struct DvrParams<'a> {
    /// World-space step Δs in mm.
    pub step: f32,
    pub optical: OpticalModel,
    pub compositing: Compositing,
    /// Front-to-back stops once the accumulated opacity reaches this; 1 disables it.
    pub early_termination: f32,
    pub classification: Classification,
    /// Shading of each sample; fades out below `grad_threshold` (value per mm), where a
    /// homogeneous region has no reliable normal.
    pub shading: Shading,
    pub gradient: GradientSource<'a>,
    /// Unit vector toward the light, world space.
    pub light: [f32; 3],
    pub grad_threshold: f32,
    /// The transfer functions tabulated for this step (1D transfer functions only): the
    /// post-classification path reads this instead of evaluating them.
    pub table: Option<&'a OpticalTable>,
    /// The transfer functions' opacity and colour tabulated for pre-classification (1D
    /// transfer functions only): its taps read this instead of evaluating them.
    pub pre_table: Option<&'a PreTable>,
    /// The transfer functions' integral functions for pre-integration (1D only).
    pub integral: Option<&'a PreIntegral>,
}

/// Optical properties of the sample at `q`, or `None` where it is empty (NaN or no opacity).
#[inline(always)]
fn classify_at<T: Voxel>(
    s: &Sampler<'_, T>,
    cls: &Classifier,
    p: &DvrParams<'_>,
    q: [f32; 3],
) -> Option<Optical> {
    let o = match p.classification {
        // (pre-integrated segments are classified whole, in `preint`: never one sample)
        Classification::Post | Classification::PreIntegrated => {
            let v = s.sample(q);
            if v.is_nan() {
                return None;
            }
            let g = if cls.needs_gradient() {
                let g = p.gradient.world(s, q);
                (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt()
            } else {
                0.0
            };
            cls.optical(v, g)
        }
        Classification::Pre => {
            // Classify each voxel of the stencil, then interpolate opacity and opacity-weighted
            // colour. A NaN voxel classifies as fully transparent.
            let mut a = 0.0f32;
            let mut ac = [0.0f32; 3];
            s.for_each_tap(q, |v, w| {
                if !v.is_nan() {
                    let (al, c) = match p.pre_table {
                        Some(t) => t.alpha_color(v),
                        None => cls.alpha_color(v, 0.0),
                    };
                    let wa = w * al;
                    a += wa;
                    ac[0] += wa * c[0];
                    ac[1] += wa * c[1];
                    ac[2] += wa * c[2];
                }
            });
            // Cubic weights can be negative: keep the interpolated opacity a valid one.
            let a = a.clamp(0.0, 1.0);
            if a <= 0.0 {
                return None;
            }
            let color =
                [(ac[0] / a).clamp(0.0, 1.0), (ac[1] / a).clamp(0.0, 1.0), (ac[2] / a).clamp(0.0, 1.0)];
            Optical { kappa: cls.kappa_of(a), color }
        }
    };
    if o.kappa > 0.0 {
        Some(o)
    } else {
        None
    }
}

/// The shading of the sample at `q` as `(mul, add)`: the shaded colour is `c · mul + add`,
/// blended toward the unshaded colour where the gradient is too weak to give a normal.
/// Affine in the colour, so it applies to premultiplied colours as `αc · mul + α · add`.
#[inline(always)]
pub(super) fn shading_terms<T: Voxel>(
    s: &Sampler<'_, T>,
    p: &DvrParams<'_>,
    q: [f32; 3],
    view: [f32; 3],
) -> (f32, f32) {
    shading_terms_of(p, p.gradient.world(s, q), view)
}

/// [`shading_terms`] of a world gradient `g` computed already.
#[inline(always)]
fn shading_terms_of(p: &DvrParams<'_>, g: [f32; 3], view: [f32; 3]) -> (f32, f32) {
    let m = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
    if !(m > 0.0) {
        return (1.0, 0.0);
    }
    let w = m / p.grad_threshold;
    let w = if w < 1.0 { w } else { 1.0 };
    let (diff, spec) = shade_terms(&p.shading, [-g[0] / m, -g[1] / m, -g[2] / m], view, p.light);
    (1.0 + w * (diff - 1.0), w * spec)
}

/// [`shading_terms_of`] of eight world gradients laid out by axis, bit for bit (lane by lane
/// the same operations; a gradient too weak for a normal selects `(1, 0)`).
#[inline(always)]
fn shading_terms8(p: &DvrParams<'_>, g: &[[f32; LANES]; 3], view: [f32; 3]) -> [(f32, f32); LANES] {
    let mut m = [0.0f32; LANES];
    let mut n = [[0.0f32; LANES]; 3];
    for i in 0..LANES {
        m[i] = (g[0][i] * g[0][i] + g[1][i] * g[1][i] + g[2][i] * g[2][i]).sqrt();
        for k in 0..3 {
            n[k][i] = -g[k][i] / m[i];
        }
    }
    let (diff, spec) = shade_terms8(&p.shading, &n, view, p.light);
    std::array::from_fn(|i| {
        // (plain comparisons here and for the depth: the NaN-aware `min` takes four
        // instructions on the baseline target; a NaN gives 1, as before, and is replaced below)
        let w = m[i] / p.grad_threshold;
        let w = if w < 1.0 { w } else { 1.0 };
        let t = (1.0 + w * (diff[i] - 1.0), w * spec[i]);
        if m[i] > 0.0 {
            t
        } else {
            (1.0, 0.0)
        }
    })
}

/// Integrates one ray; returns premultiplied RGB and the accumulated opacity A (no
/// background), and the depth (world mm) of the first sample that contributes (`inf` if none).
/// `view` is the unit vector toward the viewer.
///
/// Only the samples inside `intervals` (widened by a segment or two, `Segments::span`, so
/// rounding never drops one) are taken; everything outside them is known to be transparent,
/// so the image does not depend on them. The samples keep their places along the whole ray.
///
/// With `COUNT` it also returns how many samples it reconstructed (those the skipping left, up
/// to early termination and the rest of the batch it ended in; the gradients' reads and the
/// batch sampled ahead of that one, never used, not included), what `voxray bench` divides by
/// the time; without, 0. Two instances, so that
/// the renderer's own loop carries no counter.
pub fn integrate_dvr<T: Voxel, const COUNT: bool>(
    s: &Sampler<'_, T>,
    cls: &Classifier,
    ray: &IndexRay,
    jitter: f32,
    p: &DvrParams<'_>,
    intervals: RayIntervals<'_>,
    view: [f32; 3],
) -> ([f32; 4], f32, u64) {
    if p.classification == Classification::PreIntegrated {
        return super::preint::integrate_preintegrated::<T, COUNT>(s, ray, jitter, p, intervals, view);
    }
    // One instance for each of the two common cases, where every test of the optical model,
    // the shading and the table below is a constant: the batch closure is not inlined, so it
    // tested the captured flags at run time for every batch and every composited lane.
    let common = p.compositing == Compositing::FrontToBack
        && p.optical == OpticalModel::EmissionAbsorption
        && p.classification == Classification::Post
        && p.table.is_some();
    match (common, p.shading.is_on()) {
        (true, false) => dvr::<T, COUNT, UNLIT>(s, cls, ray, jitter, p, intervals, view),
        (true, true) => dvr::<T, COUNT, SHADED>(s, cls, ray, jitter, p, intervals, view),
        _ => dvr::<T, COUNT, ANY>(s, cls, ray, jitter, p, intervals, view),
    }
}

/// [`dvr`]'s cases: front to back, emission–absorption, a post-classification table, unshaded
/// (`UNLIT`) or shaded (`SHADED`); or anything (`ANY`, every test made at run time).
const UNLIT: u8 = 0;
const SHADED: u8 = 1;
const ANY: u8 = 2;

/// [`integrate_dvr`] for the case `PATH`.
#[inline(always)]
fn dvr<T: Voxel, const COUNT: bool, const PATH: u8>(
    s: &Sampler<'_, T>,
    cls: &Classifier,
    ray: &IndexRay,
    jitter: f32,
    p: &DvrParams<'_>,
    intervals: RayIntervals<'_>,
    view: [f32; 3],
) -> ([f32; 4], f32, u64) {
    let taken = Cell::new(0u64);
    // (in the two common cases each of these is a constant, also inside the closures, which
    // test `PATH` rather than a captured value)
    let shading = PATH == SHADED || (PATH == ANY && p.shading.is_on());
    let segs = Segments::new(ray.t0, ray.t1, p.step, jitter);
    let emission = PATH == ANY && p.optical == OpticalModel::Emission;
    let full = p.step;
    // Segment k's contribution: opacity α and colour (premultiplied by α for the absorbing
    // models; κ·len·c for emission only), and its midpoint; `None` where it adds nothing.
    // `value` is the reconstructed value at the midpoint when the caller sampled it already
    // (a batch), which the tabulated path uses.
    let tabulated = p.table.filter(|_| p.classification == Classification::Post);
    // The colour of a contributing sample at `q` as the light sees it: none for absorption
    // only, shaded (affine in the colour, so premultiplied by `weight`) where shading is on.
    let light = |q: [f32; 3], rgb: [f32; 3], weight: f32| -> [f32; 3] {
        let shading = PATH == SHADED || (PATH == ANY && shading);
        if PATH == ANY && p.optical == OpticalModel::Absorption {
            [0.0; 3]
        } else if shading {
            let (mul, add) = shading_terms(s, p, q, view);
            let add = add * weight;
            [rgb[0] * mul + add, rgb[1] * mul + add, rgb[2] * mul + add]
        } else {
            rgb
        }
    };
    // (the colour unlit: `light(q, rgb, weight)` gives what the ray sees)
    #[allow(clippy::type_complexity)]
    let sample = |(t, len): (f32, f32), value: Option<f32>| -> Option<(f32, [f32; 3], f32, f32, [f32; 3])> {
        if !(len > 0.0) {
            return None;
        }
        let emission = PATH == ANY && emission;
        let q = ray.at(t);
        let (alpha, rgb, weight) = match tabulated {
            Some(tab) => {
                let v = value.unwrap_or_else(|| s.sample(q));
                if v.is_nan() {
                    return None;
                }
                if emission || len != full {
                    let o = tab.optical(v);
                    if !(o.kappa > 0.0) {
                        return None;
                    }
                    optical_terms(o, len, emission)
                } else {
                    let [a, r, g, b] = tab.step(v);
                    if !(a > 0.0) {
                        return None;
                    }
                    (a, [r, g, b], a)
                }
            }
            None => optical_terms(classify_at(s, cls, p, q)?, len, emission),
        };
        Some((alpha, rgb, weight, t, q))
    };
    // Lane `i` of a batch, in both compositing orders: a full segment's optics looked up
    // with the batch (`e`, where `batched`; a full lane is composited only where its α > 0),
    // anything else classified from its sample.
    #[allow(clippy::type_complexity)]
    let lane = |i: usize,
                seg: &[(f32, f32); LANES],
                q: &[[f32; LANES]; 3],
                vs: &[f32; LANES],
                e: &[[f32; LANES]; 4],
                batched: bool|
     -> Option<(f32, [f32; 3], f32, f32, [f32; 3])> {
        if batched && !emission && seg[i].1 == full {
            let alpha = e[0][i];
            Some((alpha, [e[1][i], e[2][i], e[3][i]], alpha, seg[i].0, [q[0][i], q[1][i], q[2][i]]))
        } else {
            sample(seg[i], batched.then_some(vs[i]))
        }
    };
    let mut depth = f32::INFINITY;
    let mut c = [0.0f32; 3];
    let mut a = 0.0f32;
    // the runs of samples to take, as half-open index ranges, front to back
    let mut range_of = segs.runs();
    match p.compositing {
        Compositing::FrontToBack => {
            // Samples are reconstructed a batch at a time (vectorised), then composited in
            // order; a batch may run a few samples past early termination, unused.
            // Tabulated, a full segment's opacity and colour are looked up eight at a time
            // too (`step8`, bit for bit `step`).
            let batched = PATH != ANY || tabulated.is_some();
            // A 2D transfer function (post-classification, no table) takes a batch's values
            // at once too, passes the lanes whose value no gradient makes visible
            // (`Classifier::may_see`), and takes the others' gradients together (the scalar
            // path took each lane's value and gradient alone, for every sample of a visible
            // cell): the same values, gradients and optics, bit for bit.
            let grad2d = PATH == ANY
                && tabulated.is_none()
                && p.classification == Classification::Post
                && cls.needs_gradient();
            // Pre-classification through its table likewise: a batch's taps per lane read
            // together (`Sampler::for_each_tap8`: the trilinear kernel's eight, or any
            // filter's stencil lane by lane), looked up eight at a time
            // (`PreTable::alpha_color8`) and summed per lane in `classify_at`'s order.
            let pre8 = p.pre_table.filter(|_| PATH == ANY && p.classification == Classification::Pre);
            // (a pre-classified batch's interpolated opacity and opacity-weighted colour, or
            // None where there is no table)
            let pre_lanes = |q: &[[f32; LANES]; 3]| -> Option<([f32; LANES], [[f32; LANES]; 3])> {
                let t = pre8?;
                let (mut a, mut ac) = ([0.0f32; LANES], [[0.0f32; LANES]; 3]);
                s.for_each_tap8(q, |v, w| {
                    // (a NaN tap looks up all zero, which adds exactly nothing, as skipping it)
                    let e = t.alpha_color8(v);
                    for l in 0..LANES {
                        let wa = w[l] * e[0][l];
                        a[l] += wa;
                        for k in 0..3 {
                            ac[k][l] += wa * e[1 + k][l];
                        }
                    }
                });
                Some((a, ac))
            };
            // Shaded, the contributing samples wait in `lit` until eight have gathered: then
            // their gradients are taken together (`Sampler::central_difference8`, from the
            // voxel rows the eight share) and their shading is worked out side by side. The opacity, and so
            // early termination, does not depend on shading, and the colours are added in
            // the same order, so the image is the same to the bit.
            let deferred =
                PATH == SHADED || (PATH == ANY && shading && p.optical != OpticalModel::Absorption);
            let unlit = PATH == UNLIT || (PATH == ANY && !shading && p.optical != OpticalModel::Absorption);
            // (made on the first shaded sample: zeroing it for every ray cost more than the
            // walk through empty space)
            let mut lit: Option<Deferred> = None;
            let shade8 = |q: &[[f32; LANES]; 3], n: usize| -> [(f32, f32); LANES] {
                // (lanes past n: whatever they hold, unused)
                shading_terms8(p, &world_gradients8(s, p, q, (1u32 << n) - 1), view)
            };
            let mut sample8 = |q: &[[f32; LANES]; 3], vs: &mut [f32; LANES]| {
                if PATH != ANY || tabulated.is_some() || grad2d {
                    s.sample8(q, vs);
                }
            };
            // (a 2D transfer function's lanes to composite and their gradient magnitudes)
            let grad_lanes =
                |m: usize, seg: &[(f32, f32); LANES], q: &[[f32; LANES]; 3], vs: &[f32; LANES]| {
                    let mut lanes = 0u32;
                    for i in 0..m {
                        lanes |= u32::from(seg[i].1 > 0.0 && cls.may_see(vs[i])) << i;
                    }
                    let g = world_gradients8(s, p, q, lanes);
                    let gm: [f32; LANES] = std::array::from_fn(|l| {
                        (g[0][l] * g[0][l] + g[1][l] * g[1][l] + g[2][l] * g[2][l]).sqrt()
                    });
                    (lanes, gm)
                };
            let mut composite =
                |m: usize, seg: &[(f32, f32); LANES], q: &[[f32; LANES]; 3], vs: &[f32; LANES]| {
                    // (constants in the common cases, not captured values: see `integrate_dvr`)
                    let emission = PATH == ANY && emission;
                    let batched = PATH != ANY || batched;
                    let deferred = PATH == SHADED || (PATH == ANY && deferred);
                    let unlit = PATH == UNLIT || (PATH == ANY && unlit);
                    if COUNT {
                        taken.set(taken.get() + m as u64);
                    }
                    // the lanes to composite, front to back
                    let (e, mut todo) = batch_optics(tabulated, vs, seg, m, full);
                    let grad2d = PATH == ANY && grad2d;
                    let mut gm = [0.0f32; LANES];
                    if grad2d {
                        (todo, gm) = grad_lanes(m, seg, q, vs);
                    }
                    let pre = if PATH == ANY && pre8.is_some() { pre_lanes(q) } else { None };
                    while todo != 0 {
                        let i = todo.trailing_zeros() as usize;
                        todo &= todo - 1;
                        let (alpha, rgb, weight, t, qi) = if let Some((pa, pc)) = &pre {
                            // (`classify_at`'s pre-classification tail, with this lane's sums)
                            if !(seg[i].1 > 0.0) {
                                continue;
                            }
                            let a = pa[i].clamp(0.0, 1.0);
                            if a <= 0.0 {
                                continue;
                            }
                            let color = [0, 1, 2].map(|k| (pc[k][i] / a).clamp(0.0, 1.0));
                            let o = Optical { kappa: cls.kappa_of(a), color };
                            if !(o.kappa > 0.0) {
                                continue;
                            }
                            let (alpha, rgb, weight) = optical_terms(o, seg[i].1, emission);
                            (alpha, rgb, weight, seg[i].0, [q[0][i], q[1][i], q[2][i]])
                        } else if grad2d {
                            // (`classify_at` with this lane's value and gradient magnitude)
                            let o = cls.optical(vs[i], gm[i]);
                            if !(o.kappa > 0.0) {
                                continue;
                            }
                            let (alpha, rgb, weight) = optical_terms(o, seg[i].1, emission);
                            (alpha, rgb, weight, seg[i].0, [q[0][i], q[1][i], q[2][i]])
                        } else {
                            let Some(x) = lane(i, seg, q, vs, &e, batched) else { continue };
                            x
                        };
                        depth = if t < depth { t } else { depth };
                        if emission {
                            for (ci, x) in c.iter_mut().zip(light(qi, rgb, weight)) {
                                *ci += x;
                            }
                            continue;
                        }
                        let w = 1.0 - a;
                        if deferred {
                            // shaded later, eight at a time; added to the colour in this order
                            let lit = lit.get_or_insert_with(Deferred::default);
                            let n = lit.n;
                            lit.q[0][n] = qi[0];
                            lit.q[1][n] = qi[1];
                            lit.q[2][n] = qi[2];
                            lit.w[n] = w;
                            lit.rgb[n] = rgb;
                            lit.weight[n] = weight;
                            lit.n += 1;
                            if lit.n == LANES {
                                lit.flush(&mut c, &shade8);
                            }
                        } else {
                            // (unshaded emission–absorption, the common case, sees the colour
                            // as it is: no call)
                            let x = if unlit { rgb } else { light(qi, rgb, weight) };
                            for (ci, x) in c.iter_mut().zip(x) {
                                *ci += w * x;
                            }
                        }
                        a += w * alpha;
                        if a >= p.early_termination {
                            return false;
                        }
                    }
                    true
                };
            // (batches filled across the runs: see `Batcher`)
            let mut batches = Batcher::new();
            intervals.each(|ta, tb| {
                let (ka, kb) = range_of(ta, tb);
                batches.push(&segs, ray, ka, kb, &mut sample8, &mut composite)
            });
            batches.finish(&segs, ray, &mut sample8, &mut composite);
            if let Some(lit) = lit.as_mut().filter(|l| l.n > 0) {
                lit.flush(&mut c, &shade8);
            }
        }
        Compositing::BackToFront => {
            let mut ranges: Vec<(usize, usize)> = Vec::new();
            intervals.each(|ta, tb| {
                ranges.push(range_of(ta, tb));
                true
            });
            // Tabulated, each range is sampled and looked up a batch at a time from its far
            // end (the batch's lanes then composited last first), as front to back does: the
            // same values, bit for bit, as one sample at a time
            let batched = tabulated.is_some();
            for &(ka, kb) in ranges.iter().rev() {
                let mut k1 = kb;
                while k1 > ka {
                    let k0 = k1.saturating_sub(LANES).max(ka);
                    let m = k1 - k0;
                    if COUNT {
                        taken.set(taken.get() + m as u64);
                    }
                    let (seg, q) = segs.place8(k0, m, ray.q0, ray.dq);
                    let mut vs = [0.0f32; LANES];
                    if batched {
                        s.sample8(&q, &mut vs);
                    }
                    // (the lanes to composite, as front to back does)
                    let (e, mut todo) = batch_optics(tabulated, &vs, &seg, m, full);
                    k1 = k0;
                    while todo != 0 {
                        let i = 31 - todo.leading_zeros() as usize;
                        todo &= !(1u32 << i);
                        let Some((alpha, rgb, weight, t, q)) = lane(i, &seg, &q, &vs, &e, batched) else {
                            continue;
                        };
                        let rgb = light(q, rgb, weight);
                        depth = if t < depth { t } else { depth };
                        if emission {
                            for (ci, x) in c.iter_mut().zip(rgb) {
                                *ci += x;
                            }
                            continue;
                        }
                        for (ci, x) in c.iter_mut().zip(rgb) {
                            *ci = x + (1.0 - alpha) * *ci;
                        }
                        a = alpha + (1.0 - alpha) * a;
                    }
                }
            }
        }
    }
    ([c[0], c[1], c[2], a], depth, taken.get())
}

/// A batch's full-step opacities and premultiplied colours (`step8`, all zero without a table)
/// and a bit for each of its `m` lanes to composite: with the table only the lanes that see
/// something or are a partial segment, since the others add exactly nothing (emission only
/// too: a full step's α is above zero exactly where κ is, so the lanes it adds nothing at
/// are passed without their scalar lookup); without it, all `m`.
#[inline(always)]
fn batch_optics(
    tabulated: Option<&OpticalTable>,
    vs: &[f32; LANES],
    seg: &[(f32, f32); LANES],
    m: usize,
    full: f32,
) -> ([[f32; LANES]; 4], u32) {
    let all = (1u32 << m) - 1;
    match tabulated {
        Some(tab) => {
            let e = tab.step8(vs);
            let todo = all & lanes_to_composite(&e[0], seg, full);
            (e, todo)
        }
        None => ([[0.0; LANES]; 4], all),
    }
}

/// A bit per lane: its opacity `alpha[l]` is above zero or its segment is not a full step
/// (NaN compares as neither). Four lanes per SSE compare: the compiler left the lane-by-lane
/// loop scalar, about 60 instructions a batch.
#[inline(always)]
fn lanes_to_composite(alpha: &[f32; LANES], seg: &[(f32, f32); LANES], full: f32) -> u32 {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::*;
        // SAFETY: SSE is part of the x86-64 baseline; every load lies inside its array
        unsafe {
            let a = alpha.as_ptr();
            let f = _mm_set1_ps(full);
            let half = |i: usize| {
                let len = super::lengths4(seg, i);
                let k =
                    _mm_or_ps(_mm_cmpgt_ps(_mm_loadu_ps(a.add(i)), _mm_setzero_ps()), _mm_cmpneq_ps(len, f));
                _mm_movemask_ps(k) as u32
            };
            half(0) | (half(4) << 4)
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let mut keep = 0u32;
        for i in 0..LANES {
            keep |= (u32::from(alpha[i] > 0.0) | u32::from(seg[i].1 != full)) << i;
        }
        keep
    }
}

/// The world gradients at a batch's positions for the lanes in `lanes` (the others: whatever
/// they come out as, unused), bit for bit `p.gradient.world` lane by lane: on the fly, from
/// batches of the scheme's shifted samples (`index_gradient8`) where enough lanes want one —
/// three for central differences, whose shared-row kernel costs about three single gradients
/// (fastest of 3 and 6 on both bench scenes), two for the others (Sobel: 27 batches against
/// 27 single samples per lane) — else one lane at a time.
#[inline(always)]
fn world_gradients8<T: Voxel>(
    s: &Sampler<'_, T>,
    p: &DvrParams<'_>,
    q: &[[f32; LANES]; 3],
    lanes: u32,
) -> [[f32; LANES]; 3] {
    match p.gradient {
        GradientSource::OnTheFly(scheme, frame)
            if lanes.count_ones() >= if scheme == GradientScheme::Central { 3 } else { 2 } =>
        {
            frame.to_world8(&index_gradient8(s, q, scheme))
        }
        _ => {
            let mut g = [[0.0f32; LANES]; 3];
            let mut b = lanes;
            while b != 0 {
                let l = b.trailing_zeros() as usize;
                b &= b - 1;
                let gl = p.gradient.world(s, [q[0][l], q[1][l], q[2][l]]);
                for k in 0..3 {
                    g[k][l] = gl[k];
                }
            }
            g
        }
    }
}

/// Contributing samples waiting for their shading: position (by axis), the transmittance
/// `w` in front of each, its colour premultiplied by `weight` (α, or κ·len), and `weight`.
#[derive(Default)]
struct Deferred {
    n: usize,
    q: [[f32; LANES]; 3],
    w: [f32; LANES],
    rgb: [[f32; 3]; LANES],
    weight: [f32; LANES],
}

impl Deferred {
    /// Shades the waiting samples (`shade8(q, n)` gives each one's `(mul, add)`) and adds
    /// them to `c` in order, exactly as they would have been added one by one.
    #[inline(always)]
    fn flush(
        &mut self,
        c: &mut [f32; 3],
        shade8: &impl Fn(&[[f32; LANES]; 3], usize) -> [(f32, f32); LANES],
    ) {
        let n = self.n;
        // (lanes past n repeat the last position, so the batch reads nothing new)
        for k in 0..3 {
            for l in n..LANES {
                self.q[k][l] = self.q[k][n - 1];
            }
        }
        let terms = shade8(&self.q, n);
        for (l, &(mul, add)) in terms.iter().enumerate().take(n) {
            let add = add * self.weight[l];
            let rgb = self.rgb[l];
            let x = [rgb[0] * mul + add, rgb[1] * mul + add, rgb[2] * mul + add];
            for (ci, xi) in c.iter_mut().zip(x) {
                *ci += self.w[l] * xi;
            }
        }
        self.n = 0;
    }
}

/// Opacity and colour of a segment of length `len` through a medium `o`: α = 1 − e^(−κ·len)
/// (without cancellation for thin segments) and α·c, or for emission only α = 0 and κ·len·c;
/// and the factor that premultiplies the colour (α, or κ·len).
#[inline(always)]
pub(super) fn optical_terms(o: Optical, len: f32, emission: bool) -> (f32, [f32; 3], f32) {
    let (alpha, w) = if emission {
        (0.0, o.kappa * len)
    } else {
        let a = -(-o.kappa * len).exp_m1();
        (a, a)
    };
    (alpha, [o.color[0] * w, o.color[1] * w, o.color[2] * w], w)
}

/// The whole ray, for tests that integrate without skipping.
#[cfg(test)]
fn whole(ray: &IndexRay) -> RayIntervals<'static> {
    RayIntervals::Whole { t0: ray.t0, t1: ray.t1 }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_lanes_to_composite_are_those_that_see_something_or_are_partial() {
        let mut seed = 5u32;
        let full = 0.5f32;
        let pick = |seed: &mut u32, xs: &[f32]| {
            xs[(crate::testutil::lcg(seed) * xs.len() as f32) as usize % xs.len()]
        };
        for _ in 0..2000 {
            let alpha: [f32; LANES] =
                std::array::from_fn(|_| pick(&mut seed, &[0.0, -0.0, 1e-30, 0.3, f32::NAN, 1.0]));
            let seg: [(f32, f32); LANES] = std::array::from_fn(|i| {
                (i as f32 + 0.25, pick(&mut seed, &[full, 0.0, 0.2, f32::NAN, full, full]))
            });
            let want =
                (0..LANES).map(|i| u32::from(alpha[i] > 0.0 || seg[i].1 != full) << i).fold(0, |a, b| a | b);
            assert_eq!(lanes_to_composite(&alpha, &seg, full), want, "{alpha:?} {seg:?}");
        }
    }
}

#[cfg(test)]
mod tf2d_tests {
    use super::*;
    use crate::classify::TransferFunction2D;
    use crate::gradient::GradientFrame;
    use crate::sampler::Filter;
    use crate::testutil::lcg;
    use crate::volume::{Geometry, Volume};

    /// Unshaded front-to-back emission–absorption along `ray`, one sample at a time through
    /// `classify_at`: what the batched paths must give, bit for bit (colour and opacity, and
    /// the depth of the first contributing sample).
    pub(super) fn sample_by_sample<T: Voxel>(
        s: &Sampler<'_, T>,
        cls: &Classifier,
        p: &DvrParams<'_>,
        ray: &IndexRay,
        j: f32,
    ) -> ([f32; 4], f32) {
        let segs = Segments::new(ray.t0, ray.t1, p.step, j);
        let (mut c, mut a, mut d) = ([0.0f32; 3], 0.0f32, f32::INFINITY);
        for k in 0..segs.count() {
            let (t, len) = segs.get(k);
            if !(len > 0.0) {
                continue;
            }
            let Some(o) = classify_at(s, cls, p, ray.at(t)) else { continue };
            let (alpha, rgb, _) = optical_terms(o, len, false);
            d = if t < d { t } else { d };
            let w = 1.0 - a;
            for (ci, x) in c.iter_mut().zip(rgb) {
                *ci += w * x;
            }
            a += w * alpha;
            if a >= p.early_termination {
                break;
            }
        }
        ([c[0], c[1], c[2], a], d)
    }

    /// A 2D transfer function's batches (values together, the lanes no gradient makes visible
    /// passed, the others' gradients together) give what one sample at a time through
    /// `classify_at` gives, bit for bit: colour, opacity and depth, with early termination,
    /// under every gradient scheme, through NaN voxels and partial segments.
    #[test]
    fn a_2d_transfer_function_composites_as_sample_by_sample() {
        let mut seed = 9u32;
        let g = Geometry::new(
            [21, 17, 15],
            [0.8, 1.1, 1.6],
            [0.0; 3],
            crate::math::rotation([0.2, 1.0, 0.3], 0.4),
        )
        .unwrap();
        let v = Volume::from_fn(g.clone(), |x, y, z| {
            let r = lcg(&mut seed);
            if r < 0.003 {
                f32::NAN
            } else {
                let d =
                    ((x as f32 - 10.0).powi(2) + (y as f32 - 8.0).powi(2) + (z as f32 - 7.0).powi(2)).sqrt();
                100.0 - 9.0 * d + 4.0 * r
            }
        });
        // visible in a band of values, more so at high gradients; nothing elsewhere
        let (nv, ng) = (32, 8);
        let table: Vec<[f32; 4]> = (0..ng * nv)
            .map(|i| {
                let (gi, vi) = (i / nv, i % nv);
                let a = if (12..18).contains(&vi) { 0.1 + 0.1 * gi as f32 } else { 0.0 };
                [0.9, 0.6 - 0.01 * vi as f32, 0.3, a]
            })
            .collect();
        let cls = Classifier::new_2d(
            TransferFunction2D::new(table, nv, ng, (0.0, 100.0), (0.0, 12.0)).unwrap(),
            1.0,
        )
        .unwrap();
        let s = Sampler::new(&v, Filter::Trilinear);
        let frame = GradientFrame::new(g.spacing, &g.direction);
        let mut lit = 0;
        for scheme in [GradientScheme::Central, GradientScheme::Sobel, GradientScheme::Forward] {
            let p = DvrParams {
                step: 0.37,
                optical: OpticalModel::EmissionAbsorption,
                compositing: Compositing::FrontToBack,
                early_termination: 0.95,
                classification: Classification::Post,
                shading: Shading::NONE,
                gradient: GradientSource::OnTheFly(scheme, frame),
                light: [0.0, 0.0, 1.0],
                grad_threshold: 0.0,
                table: None,
                pre_table: None,
                integral: None,
            };
            for _ in 0..60 {
                let q0 = [lcg(&mut seed) * 20.0, lcg(&mut seed) * 16.0, -2.0];
                let dq = [lcg(&mut seed) - 0.5, lcg(&mut seed) - 0.5, 0.4 + lcg(&mut seed)];
                let ray = IndexRay { q0, dq, t0: 1.0 + lcg(&mut seed), t1: 19.0 + 5.0 * lcg(&mut seed) };
                let j = lcg(&mut seed).max(0.01);
                let (got, depth, _) =
                    integrate_dvr::<_, false>(&s, &cls, &ray, j, &p, whole(&ray), [0.0, 0.0, 1.0]);
                let (want, d) = sample_by_sample(&s, &cls, &p, &ray, j);
                assert_eq!(got.map(f32::to_bits), want.map(f32::to_bits), "{scheme:?}: {got:?} vs {want:?}");
                assert_eq!(depth.to_bits(), d.to_bits());
                lit += usize::from(want[3] > 0.05);
            }
        }
        assert!(lit > 60, "the rays see something: {lit} of 180");
    }
}

#[cfg(test)]
mod pre_tests {
    use super::*;
    use crate::classify::{PreTable, TransferFunction};
    use crate::gradient::GradientFrame;
    use crate::sampler::Filter;
    use crate::testutil::lcg;
    use crate::volume::{Geometry, Volume};

    /// Pre-classified batches (the taps of eight lanes read and looked up together) give what
    /// one sample at a time through `classify_at` gives, bit for bit, NaN voxels and faces
    /// included.
    #[test]
    fn pre_classification_composites_as_sample_by_sample() {
        let mut seed = 13u32;
        let g = Geometry::unit([19, 16, 14]);
        let v = Volume::from_fn(g.clone(), |x, y, z| {
            let r = lcg(&mut seed);
            if r < 0.004 {
                f32::NAN
            } else {
                ((x * 7 + y * 3 + z * 5) % 40) as f32 * 2.5 + 10.0 * r
            }
        });
        let tf = TransferFunction::new(
            vec![(0.0, [0.1, 0.2, 0.9]), (60.0, [0.9, 0.7, 0.2]), (110.0, [1.0, 1.0, 1.0])],
            vec![(0.0, 0.0), (30.0, 0.0), (50.0, 0.4), (70.0, 0.0), (90.0, 0.2), (110.0, 0.9)],
        )
        .unwrap();
        let cls = Classifier::new(vec![tf], 1.0).unwrap();
        let pre = PreTable::new(&cls, 0.0, 110.0).unwrap();
        // (every filter: the trilinear kernel's taps, and the others' read lane by lane)
        for filter in [Filter::Trilinear, Filter::Nearest, Filter::CatmullRom, Filter::BSpline] {
            composites_as_sample_by_sample(&v, &cls, &pre, filter, &mut seed);
        }
    }

    fn composites_as_sample_by_sample(
        v: &Volume<'_, f32>,
        cls: &Classifier,
        pre: &PreTable,
        filter: Filter,
        seed: &mut u32,
    ) {
        let g = v.geometry();
        let s = Sampler::new(v, filter);
        let p = DvrParams {
            step: 0.41,
            optical: OpticalModel::EmissionAbsorption,
            compositing: Compositing::FrontToBack,
            early_termination: 0.97,
            classification: Classification::Pre,
            shading: Shading::NONE,
            gradient: GradientSource::OnTheFly(
                GradientScheme::Central,
                GradientFrame::new(g.spacing, &g.direction),
            ),
            light: [0.0, 0.0, 1.0],
            grad_threshold: 0.0,
            table: None,
            pre_table: Some(pre),
            integral: None,
        };
        let mut lit = 0;
        for _ in 0..120 {
            let q0 = [lcg(seed) * 20.0 - 1.0, lcg(seed) * 17.0 - 1.0, -1.0];
            let dq = [lcg(seed) - 0.5, lcg(seed) - 0.5, 0.3 + lcg(seed)];
            let ray = IndexRay { q0, dq, t0: 0.5 + lcg(seed), t1: 14.0 + 6.0 * lcg(seed) };
            let j = lcg(seed).max(0.01);
            let (got, depth, _) =
                integrate_dvr::<_, false>(&s, cls, &ray, j, &p, whole(&ray), [0.0, 0.0, 1.0]);
            let (want, d) = super::tf2d_tests::sample_by_sample(&s, cls, &p, &ray, j);
            assert_eq!(got.map(f32::to_bits), want.map(f32::to_bits), "{filter:?}: {got:?} vs {want:?}");
            assert_eq!(depth.to_bits(), d.to_bits());
            lit += usize::from(want[3] > 0.05);
        }
        assert!(lit > 40, "{filter:?}: the rays see something: {lit} of 120");
    }
}
