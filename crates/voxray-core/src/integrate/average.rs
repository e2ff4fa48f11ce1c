//! The average projection: the length-weighted mean of a ray's samples inside the box.
//!
//! Unlike a maximum, a mean needs every sample, so a min–max grid cannot skip any. What it
//! can skip is *reconstructing* them where the answer is known: in a macrocell whose voxels
//! all hold one value (the air or the padding around a scan: 57 % of the ankle CT's cells,
//! 73 % of the bench phantom's, 71 % of the MNI template's), every nearest or trilinear
//! sample is that value, to the bit, so such a stretch adds `n × value × step`.
//!
//! For that to give the image of sampling everything, to the bit, the sum must not depend
//! on how its terms are grouped, and a float sum does. So the sums are kept in fixed point
//! ([`ExactSum`]): each term `v · len` is exact in f64 (two f32 factors), scaled by a power
//! of two chosen per ray so that no sum can overflow, and truncated to an integer; integer
//! sums are exact in any order. That is also more accurate than the f32 running sum it
//! replaced (resolution 2⁻⁴⁹ of the ray's largest possible sum, against an ulp of f32 per
//! term).
//!
//! The walk crosses the cells of the common value (`MacroGrid::uniform`) by leaps, each
//! leap's cube of cells summed in closed form, and the other cells by leaps through them,
//! their samples reconstructed as usual. Which segments a cube holds is decided from the
//! very positions the sampler would be given: positions along a ray are monotone in the
//! segment index per axis, so the segments inside the cube's voxel box are one range,
//! found from its two ends.

use super::{for_each_sampled, IndexRay, Segments, LANES};
use crate::accel::{MacroGrid, Visit, MACROCELL};
use crate::sampler::Sampler;
use crate::volume::Voxel;

/// The average along `ray`, and with `COUNT` how many samples were reconstructed (not
/// those summed in closed form). `bound`: the greatest magnitude a finite sample can have
/// (the volume's finite value range, widened by the filter's overshoot), which sets the
/// fixed point's scale; a sample beyond it would be a caller's error.
pub(super) fn integrate_average<T: Voxel, const COUNT: bool>(
    s: &Sampler<'_, T>,
    ray: &IndexRay,
    jitter: f32,
    step: f32,
    grid: Option<&MacroGrid>,
    bound: f32,
) -> (Option<f32>, u64) {
    let segs = Segments::new(ray.t0, ray.t1, step, jitter);
    let mut sum = ExactSum::new(bound, ray.t1 - ray.t0);
    let taken = std::cell::Cell::new(0u64);
    let take = |ka: usize, kb: usize, sum: &mut ExactSum| {
        for_each_sampled::<T, COUNT>(s, &segs, ray, (ka, kb), &taken, |m, seg, vs| sum.add8(vs, seg, m));
    };
    // (a grid for a cubic filter keeps no constant cells; a trilinear one given with a cubic
    // sampler would be a caller's mistake, and is not trusted)
    let exact = s.filter().keeps_constants();
    let n = s.dims();
    let uniform = grid.filter(|_| exact && n.iter().all(|&k| k >= 2)).and_then(|g| Some((g, g.uniform()?)));
    let Some((g, u)) = uniform else {
        take(0, segs.count(), &mut sum);
        return (sum.result(), taken.get());
    };
    let (within, outside) = (u.within.dist(), u.outside.dist());
    let (f0, f1) = segs.full_range();
    let mut next = 0usize; // segments before it are summed
    g.walk_leaping(ray.q0, ray.dq, ray.t0, ray.t1, |ta, _, cell| {
        let d = within[cell] as usize;
        if d == 0 {
            // a cell of another value: leap over its like, whose samples are taken with the
            // next stretch of the common value's (or at the end)
            let d = outside[cell] as usize;
            return if d >= 2 { Visit::Leap(d - 1) } else { Visit::Next };
        }
        // Every cell within r of this one holds the value, and so does every voxel that a
        // sample whose cell origin floor(q) lies in [lo, hi) reads, axis by axis (hi ≤ n − 1,
        // where the sampler's clamping begins).
        let r = d - 1;
        let c = g.coords(cell);
        let (mut lo, mut hi, mut texit) = ([0.0f32; 3], [0.0f32; 3], ray.t1);
        for k in 0..3 {
            lo[k] = (c[k].saturating_sub(r) * MACROCELL) as f32;
            hi[k] = ((c[k] + r + 1) * MACROCELL).min(n[k] - 1) as f32;
            let tk = if ray.dq[k] > 0.0 {
                (hi[k] - ray.q0[k]) / ray.dq[k]
            } else if ray.dq[k] < 0.0 {
                (lo[k] - ray.q0[k]) / ray.dq[k]
            } else {
                f32::INFINITY
            };
            texit = texit.min(tk);
        }
        let inside = |k: usize| {
            let q = ray.at(segs.get(k).0);
            (0..3).all(|a| q[a] >= lo[a] && q[a] < hi[a])
        };
        // (the spans are wider than the box's times by a segment or two: the ends are then
        // moved in until their samples lie inside, positions being what decides)
        let mut ka = segs.span(ta, ta).0.max(next);
        let mut kb = segs.span(ta, texit.max(ta)).1;
        while ka < kb && !inside(ka) {
            ka += 1;
        }
        while kb > ka && !inside(kb - 1) {
            kb -= 1;
        }
        if ka < kb {
            take(next, ka, &mut sum);
            let (a, b) = (ka.max(f0), kb.min(f1));
            if a < b {
                sum.add_n(u.value, segs.step(), b - a);
            }
            for k in (ka..kb.min(f0)).chain(ka.max(f1)..kb) {
                sum.add(u.value, segs.get(k).1);
            }
            next = kb;
        }
        if r > 0 {
            Visit::Leap(r)
        } else {
            Visit::Next
        }
    });
    take(next, segs.count(), &mut sum);
    (sum.result(), taken.get())
}

/// Σ v·len and Σ len over a ray's valid samples (length > 0, not NaN), in fixed point: the
/// same to the bit whatever the order and grouping of the terms.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ExactSum {
    sum: i64,
    weight: i64,
    /// Powers of two: every term of `sum` is below 2⁵⁰, and so is the whole sum (the
    /// lengths add up to the ray's, each term is at most `bound` × its length), leaving
    /// the i64 thirteen bits to spare; below 2⁵¹, adding 1.5·2⁵² rounds a term to an
    /// integer in its bits, which SSE2 can do for two at a time.
    scale: f64,
    wscale: f64,
    /// +∞ and −∞ samples seen (their lengths still count).
    inf: [bool; 2],
    /// The first valid sample: the answer if every valid length is below the weight's
    /// resolution (2⁻⁵⁰ of the ray), where the quotient would be 0/0.
    first: Option<f32>,
}

/// 2^e, for e clamped to the normal exponents of f64.
fn pow2(e: i32) -> f64 {
    f64::from_bits(((e.clamp(-1022, 1023) + 1023) as u64) << 52)
}

/// A scale putting `x` (≥ 0) below 2⁵⁰: 2^(49 − e) for x in [2^e, 2^(e + 1)).
fn scale_below_2_50(x: f64) -> f64 {
    if x > 0.0 && x.is_finite() {
        let e = ((x.to_bits() >> 52) & 0x7ff) as i32 - 1023;
        pow2(49 - e)
    } else {
        1.0
    }
}

/// Added to an f64 below 2⁵¹ in magnitude, leaves its nearest integer (ties to even) in the
/// low bits: `bits(x + ROUND) − bits(ROUND)`.
const ROUND: f64 = 6755399441055744.0; // 1.5 · 2⁵²

/// `x` (|x| < 2⁵¹) rounded to the nearest integer, as the SSE2 batches round it.
#[inline(always)]
fn to_fixed(x: f64) -> i64 {
    ((x + ROUND).to_bits() as i64).wrapping_sub(ROUND.to_bits() as i64)
}

impl ExactSum {
    pub(crate) fn new(bound: f32, length: f32) -> Self {
        let length = f64::from(length.max(0.0));
        ExactSum {
            sum: 0,
            weight: 0,
            scale: scale_below_2_50(f64::from(bound.abs()) * length),
            wscale: scale_below_2_50(length),
            inf: [false; 2],
            first: None,
        }
    }

    #[inline(always)]
    fn term(&self, v: f32, len: f32) -> i64 {
        // (the product of two f32 is exact in f64, and scaling by a power of two exact too:
        // only the rounding to an integer rounds, the same way every time)
        to_fixed(f64::from(v) * f64::from(len) * self.scale)
    }

    #[inline(always)]
    fn wterm(&self, len: f32) -> i64 {
        to_fixed(f64::from(len) * self.wscale)
    }

    /// Adds the first `m` lanes of a batch: [`add`](Self::add) of each, exactly, two lanes
    /// per SSE2 instruction (a batch with an infinite sample goes lane by lane).
    #[inline(always)]
    pub(crate) fn add8(&mut self, vs: &[f32; LANES], seg: &[(f32, f32); LANES], m: usize) {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: SSE2 is part of the x86-64 baseline; every load lies inside its array
        unsafe {
            use std::arch::x86_64::*;
            let last = _mm_set1_epi32(m as i32);
            let (mut sum, mut weight) = (_mm_setzero_si128(), _mm_setzero_si128());
            let (scale, wscale, round) =
                (_mm_set1_pd(self.scale), _mm_set1_pd(self.wscale), _mm_set1_pd(ROUND));
            let mut infinite = 0;
            let mut valid = 0;
            for h in 0..2 {
                let v = _mm_loadu_ps(vs.as_ptr().add(4 * h));
                let len = super::lengths4(seg, 4 * h);
                let lane = _mm_setr_epi32(4 * h as i32, 4 * h as i32 + 1, 4 * h as i32 + 2, 4 * h as i32 + 3);
                let ok = _mm_and_ps(
                    _mm_and_ps(_mm_cmpgt_ps(len, _mm_setzero_ps()), _mm_cmpord_ps(v, v)),
                    _mm_castsi128_ps(_mm_cmplt_epi32(lane, last)),
                );
                let abs = _mm_andnot_ps(_mm_set1_ps(-0.0), v);
                infinite |= _mm_movemask_ps(_mm_and_ps(ok, _mm_cmpeq_ps(abs, _mm_set1_ps(f32::INFINITY))));
                valid |= _mm_movemask_ps(ok) << (4 * h);
                let (v, len) = (_mm_and_ps(ok, v), _mm_and_ps(ok, len));
                for (v, len) in [(v, len), (_mm_movehl_ps(v, v), _mm_movehl_ps(len, len))] {
                    let (v, len) = (_mm_cvtps_pd(v), _mm_cvtps_pd(len));
                    let t = _mm_add_pd(_mm_mul_pd(_mm_mul_pd(v, len), scale), round);
                    let w = _mm_add_pd(_mm_mul_pd(len, wscale), round);
                    sum = _mm_add_epi64(sum, _mm_sub_epi64(_mm_castpd_si128(t), _mm_castpd_si128(round)));
                    weight =
                        _mm_add_epi64(weight, _mm_sub_epi64(_mm_castpd_si128(w), _mm_castpd_si128(round)));
                }
            }
            if infinite != 0 {
                for i in 0..m {
                    self.add(vs[i], seg[i].1);
                }
                return;
            }
            if valid == 0 {
                return;
            }
            if self.first.is_none() {
                self.first = Some(vs[valid.trailing_zeros() as usize]);
            }
            let lanes = |x: __m128i| {
                let mut a = [0i64; 2];
                _mm_storeu_si128(a.as_mut_ptr() as *mut __m128i, x);
                a[0].wrapping_add(a[1])
            };
            self.sum += lanes(sum);
            self.weight += lanes(weight);
        }
        #[cfg(not(target_arch = "x86_64"))]
        for i in 0..m {
            self.add(vs[i], seg[i].1);
        }
    }

    /// Adds sample `v` of a segment of length `len`.
    #[inline(always)]
    pub(crate) fn add(&mut self, v: f32, len: f32) {
        if !(len > 0.0) || v.is_nan() {
            return;
        }
        if self.first.is_none() {
            self.first = Some(v);
        }
        self.weight += self.wterm(len);
        if v.is_infinite() {
            self.inf[usize::from(v < 0.0)] = true;
        } else {
            self.sum += self.term(v, len);
        }
    }

    /// Adds `n` samples `v` (finite) of segments of length `len`: `n` calls of
    /// [`add`](Self::add), exactly.
    #[inline]
    pub(crate) fn add_n(&mut self, v: f32, len: f32, n: usize) {
        if n == 0 || !(len > 0.0) || v.is_nan() || v.is_infinite() {
            for _ in 0..n {
                self.add(v, len);
            }
            return;
        }
        if self.first.is_none() {
            self.first = Some(v);
        }
        self.weight += n as i64 * self.wterm(len);
        self.sum += n as i64 * self.term(v, len);
    }

    /// The mean, `None` where no sample was valid.
    pub(crate) fn result(&self) -> Option<f32> {
        let first = self.first?;
        Some(match self.inf {
            [true, true] => f32::NAN,
            [true, false] => f32::INFINITY,
            [false, true] => f32::NEG_INFINITY,
            _ if self.weight == 0 => first,
            _ => ((self.sum as f64 / self.scale) / (self.weight as f64 / self.wscale)) as f32,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::integrate::{integrate_projection, ProjectionKind};
    use crate::sampler::Filter;
    use crate::testutil::lcg;
    use crate::volume::{Geometry, Volume};

    fn average(
        s: &Sampler<'_, f32>,
        ray: &IndexRay,
        j: f32,
        step: f32,
        g: Option<&MacroGrid>,
    ) -> (Option<f32>, u64) {
        integrate_projection::<_, true>(s, ray, j, step, ProjectionKind::Average, g, None, 200.0)
    }

    #[test]
    fn one_valued_cells_sum_in_closed_form_as_their_samples_do_bit_for_bit() {
        // blocks of a common value (0), of a second value (7) and of noise, some NaN voxels
        // in otherwise common blocks, and infinities in one volume: with the grid, every ray's
        // average equals the one of sampling everything, to the bit, while the closed form
        // takes most of the samples
        let mut seed = 9u32;
        for (round, dims) in
            [[61usize, 45, 50], [40, 70, 33], [33, 33, 90], [9, 17, 130]].into_iter().enumerate()
        {
            let v = Volume::from_fn(Geometry::unit(dims), |x, y, z| {
                let block = (x / 16 + 2 * (y / 24) + 3 * (z / 16)) % 7;
                let r = lcg(&mut seed);
                match block {
                    0 | 2 | 4 => 0.0,
                    1 => 7.0,
                    3 if r < 0.01 => f32::NAN,
                    3 => 0.0,
                    5 if round == 2 && r < 0.001 => f32::INFINITY,
                    _ => 100.0 * r,
                }
            });
            for filter in [Filter::Trilinear, Filter::Nearest] {
                let s = Sampler::new(&v, filter);
                let grid = MacroGrid::build(&v, filter);
                assert_eq!(grid.uniform().map(|u| u.value), Some(0.0));
                let (mut summed, mut all) = (0u64, 0u64);
                for i in 0..300 {
                    let n = dims.map(|d| d as f32);
                    // rays from outside through the box, a few along an axis (parallel to
                    // cells' faces) and a few from inside
                    let q0 = if i % 10 == 0 {
                        [n[0] * lcg(&mut seed), n[1] * lcg(&mut seed), n[2] * lcg(&mut seed)]
                    } else {
                        [n[0] * lcg(&mut seed), n[1] * lcg(&mut seed), -3.0]
                    };
                    let mut dq = [lcg(&mut seed) - 0.5, lcg(&mut seed) - 0.5, 0.2 + lcg(&mut seed)];
                    let mut q0 = q0;
                    if i % 7 == 0 {
                        dq = [0.0, 0.0, 1.0];
                    }
                    if i % 11 == 0 {
                        // along the cells' faces: on planes x = 8a, y = 8b exactly
                        let face = |x: f32| (x / 8.0).floor() * 8.0;
                        (q0[0], q0[1]) = (face(q0[0]), face(q0[1]));
                        dq = [0.0, if i % 2 == 0 { 0.0 } else { 0.3 }, 1.0];
                    }
                    let t1 = if i % 3 == 0 { 1e3 } else { 60.0 };
                    let world = crate::camera::Ray { origin: q0.map(f64::from), dir: dq.map(f64::from) };
                    let Some(ray) = crate::render::clipped_index_ray(v.geometry(), world, 0.0, t1) else {
                        continue;
                    };
                    let j = lcg(&mut seed).max(0.01);
                    let step = [0.7, 0.31, 1.3][i % 3];
                    let (plain, n_plain) = average(&s, &ray, j, step, None);
                    let (fast, n_fast) = average(&s, &ray, j, step, Some(&grid));
                    assert_eq!(
                        plain.map(f32::to_bits),
                        fast.map(f32::to_bits),
                        "{dims:?} {filter:?} ray {i}: {plain:?} vs {fast:?}"
                    );
                    (all, summed) = (all + n_plain, summed + n_plain - n_fast);
                }
                assert!(summed * 8 > all, "{dims:?} {filter:?}: {summed} of {all} samples in closed form");
            }
        }
    }

    #[test]
    fn exact_sums_are_the_same_in_any_order_and_grouping() {
        let mut seed = 4u32;
        for _ in 0..200 {
            let terms: Vec<(f32, f32)> = (0..37)
                .map(|_| {
                    let v = match (lcg(&mut seed) * 10.0) as u32 {
                        0 => f32::NAN,
                        1 => -3.0,
                        _ => 400.0 * lcg(&mut seed) - 200.0,
                    };
                    let len = if lcg(&mut seed) < 0.1 { 0.0 } else { 0.5 * lcg(&mut seed) };
                    (v, len)
                })
                .collect();
            let one = |order: &[usize]| {
                let mut s = ExactSum::new(200.0, 20.0);
                for &i in order {
                    s.add(terms[i].0, terms[i].1);
                }
                s
            };
            let forward: Vec<usize> = (0..terms.len()).collect();
            let backward: Vec<usize> = forward.iter().rev().copied().collect();
            let mut batched = ExactSum::new(200.0, 20.0);
            for chunk in terms.chunks(LANES) {
                let m = chunk.len();
                let vs = std::array::from_fn(|i| chunk[i.min(m - 1)].0);
                let seg = std::array::from_fn(|i| (0.0, chunk[i.min(m - 1)].1));
                batched.add8(&vs, &seg, m);
            }
            let (a, b) = (one(&forward), one(&backward));
            assert_eq!((a.sum, a.weight), (b.sum, b.weight));
            assert_eq!((a.sum, a.weight), (batched.sum, batched.weight));
            assert_eq!(a.result().map(f32::to_bits), batched.result().map(f32::to_bits));
            // n equal terms at once, as n one by one
            let mut n1 = ExactSum::new(200.0, 20.0);
            let mut n2 = n1;
            for _ in 0..13 {
                n1.add(-3.0, 0.25);
            }
            n2.add_n(-3.0, 0.25, 13);
            assert_eq!((n1.sum, n1.weight, n1.result()), (n2.sum, n2.weight, n2.result()));
            // and the mean is the float mean, to well within an f32
            let (mut s, mut w) = (0.0f64, 0.0f64);
            for &(v, len) in terms.iter().filter(|t| t.1 > 0.0 && !t.0.is_nan()) {
                (s, w) = (s + f64::from(v) * f64::from(len), w + f64::from(len));
            }
            if w > 0.0 {
                let want = s / w;
                let got = f64::from(a.result().unwrap());
                assert!((got - want).abs() <= 1e-6 * want.abs().max(1.0), "{got} vs {want}");
            }
        }
    }

    #[test]
    fn infinities_and_empty_rays_average_as_floats_do() {
        let mut s = ExactSum::new(10.0, 4.0);
        assert_eq!(s.result(), None);
        s.add(f32::NAN, 1.0);
        s.add(5.0, 0.0);
        assert_eq!(s.result(), None, "nothing valid");
        s.add(2.0, 1.0);
        assert_eq!(s.result(), Some(2.0));
        s.add(f32::INFINITY, 0.5);
        assert_eq!(s.result(), Some(f32::INFINITY));
        s.add(f32::NEG_INFINITY, 0.5);
        assert!(s.result().unwrap().is_nan());
    }
}
