//! The sample pattern along a ray.

/// Segment `k` of a ray spans `[t0 + (j + k − 1)·Δs, t0 + (j + k)·Δs]` clipped to `[t0, t1]`,
/// with the jitter `j ∈ (0, 1]`: the first segment has length `j·Δs`, the middle ones `Δs`, the
/// last one whatever is left. Positions are computed from `k` directly (never accumulated), so
/// front-to-back and back-to-front visit identical segments.
#[derive(Debug, Clone, Copy)]
pub struct Segments {
    t0: f32,
    t1: f32,
    step: f32,
    jitter: f32,
    count: usize,
}

impl Segments {
    /// `jitter` in (0, 1]; 1 means no jitter (full first segment).
    pub fn new(t0: f32, t1: f32, step: f32, jitter: f32) -> Self {
        let len = (t1 - t0).max(0.0);
        // ceil without a libm call (the baseline x86-64 target has no rounding instruction,
        // and `fract` is one): x ≥ 0 here, so truncation is floor, and x has a fraction where
        // its floor is below it
        let x = (len / step) - jitter + 1.0;
        let whole = x as usize;
        let count = if len > 0.0 { (whole + ((whole as f32) < x) as usize).max(1) } else { 0 };
        Segments { t0, t1, step, jitter, count }
    }

    /// How many segments (some trailing ones may have zero length after rounding).
    #[inline]
    pub fn count(&self) -> usize {
        self.count
    }

    /// `(midpoint, length)` of segment `k`; the length is 0 for a segment rounding left empty.
    #[inline(always)]
    pub fn get(&self, k: usize) -> (f32, f32) {
        self.get_f(k as f32)
    }

    /// [`get`](Self::get) of segment `kf` given as a float (exact: a ray has fewer than 2²⁴
    /// segments). Free of branches, so that a batch's eight are computed side by side: the
    /// first segment starts at `t0` because `t0 + (j − 1)·Δs ≤ t0` for `j ≤ 1`, and every later
    /// one at `t0 + (j + k − 1)·Δs ≥ t0`, so one `max` gives each its start, bit for bit.
    #[inline(always)]
    pub fn get_f(&self, kf: f32) -> (f32, f32) {
        // (plain comparisons rather than `max`/`min`: nothing here is NaN, and on the
        // baseline x86-64 target those take four instructions each for NaN's sake)
        let larger = |x: f32, y: f32| if x > y { x } else { y };
        let smaller = |x: f32, y: f32| if x < y { x } else { y };
        let (a0, b0) = self.ends(kf);
        let a = larger(a0, self.t0);
        let b = smaller(b0, self.t1);
        let a = smaller(a, b);
        // a segment that neither end of the span cuts is one step long, exactly: `b − a`
        // rounds away from the step by an ulp or so for most steps (all but a few like 1 and
        // ½ at the times of a ray), and only a segment of exactly one step is looked up in
        // the table of full steps; the others take a logarithm and an exponential
        let len = if a0 >= self.t0 && b0 <= self.t1 { self.step } else { b - a };
        (0.5 * (a + b), len)
    }

    /// Segment `kf`'s ends before clipping to `[t0, t1]`.
    #[inline(always)]
    fn ends(&self, kf: f32) -> (f32, f32) {
        (self.t0 + (self.jitter + kf - 1.0) * self.step, self.t0 + (self.jitter + kf) * self.step)
    }

    /// Where segment `k` ends: its far end, clipped to the span (the next one starts there).
    #[inline(always)]
    pub fn back(&self, k: usize) -> f32 {
        let b = self.t0 + (self.jitter + k as f32) * self.step;
        if b < self.t1 {
            b
        } else {
            self.t1
        }
    }

    /// Where segment `k` starts: the span's start for the first, else the last one's [`back`](Self::back).
    #[inline(always)]
    pub fn front(&self, k: usize) -> f32 {
        if k == 0 {
            self.t0
        } else {
            self.back(k - 1)
        }
    }

    /// The step.
    #[inline(always)]
    pub fn step(&self) -> f32 {
        self.step
    }

    /// `[f0, f1)`: the segments that neither end of the span cuts, whose length
    /// [`get`](Self::get) gives as the step exactly. Both of the conditions (start ≥ `t0`, end
    /// ≤ `t1`) are monotone in `k`, so these form one range: at most the first segment and
    /// the last few lie outside it.
    pub fn full_range(&self) -> (usize, usize) {
        let full = |k: usize| {
            let (a0, b0) = self.ends(k as f32);
            a0 >= self.t0 && b0 <= self.t1
        };
        let f0 = usize::from(self.count > 0 && !full(0)).min(self.count);
        let mut f1 = self.count;
        while f1 > f0 && !full(f1 - 1) {
            f1 -= 1;
        }
        (f0, f1)
    }
}

impl Segments {
    /// Segments `k0 + min(i, m − 1)` for `i` in 0..8 (`m` ≥ 1), as [`get`](Self::get) gives
    /// them, bit for bit, with their rays' positions `q0 + t · dq` by axis: what a batch of
    /// samples needs.
    #[inline(always)]
    pub fn place8(
        &self,
        k0: usize,
        m: usize,
        q0: [f32; 3],
        dq: [f32; 3],
    ) -> ([(f32, f32); 8], [[f32; 8]; 3]) {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::x86_64::*;
            // SAFETY: SSE2 is part of the x86-64 baseline
            unsafe {
                let last = _mm_set1_epi32((m - 1) as i32);
                let base = _mm_set1_epi32(k0 as i32);
                let k = |h: i32| {
                    // lane min(i, m − 1) (SSE2 has no integer min: a compare and a select)
                    let lane = _mm_setr_epi32(4 * h, 4 * h + 1, 4 * h + 2, 4 * h + 3);
                    let over = _mm_cmpgt_epi32(lane, last);
                    _mm_add_epi32(base, _mm_or_si128(_mm_andnot_si128(over, lane), _mm_and_si128(over, last)))
                };
                self.place_sse([k(0), k(1)], q0, dq)
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            let ks: [i32; 8] = std::array::from_fn(|i| (k0 + i.min(m - 1)) as i32);
            self.place_lanes(&ks, q0, dq)
        }
    }

    /// Segments `ks[i]` for `i` in 0..8, as [`place8`](Self::place8) gives them: a batch
    /// whose lanes come from more than one run of a ray.
    #[inline(always)]
    pub fn place_lanes(&self, ks: &[i32; 8], q0: [f32; 3], dq: [f32; 3]) -> ([(f32, f32); 8], [[f32; 8]; 3]) {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::x86_64::*;
            // SAFETY: SSE2 is part of the x86-64 baseline; both loads lie inside `ks`
            unsafe {
                let p = ks.as_ptr() as *const __m128i;
                self.place_sse([_mm_loadu_si128(p), _mm_loadu_si128(p.add(1))], q0, dq)
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            let mut seg = [(0.0f32, 0.0f32); 8];
            let mut q = [[0.0f32; 8]; 3];
            for i in 0..8 {
                let sg = self.get_f(ks[i] as f32);
                seg[i] = sg;
                for k in 0..3 {
                    q[k][i] = q0[k] + sg.0 * dq[k];
                }
            }
            (seg, q)
        }
    }

    /// The segments whose indices are the two halves' lanes, and their positions. Four lanes
    /// per SSE instruction (the same operations as `get_f`: `max` and `min` there are the
    /// comparisons it makes, and no fused multiply-adds), rather than the lane-by-lane loop
    /// the compiler makes of it.
    ///
    /// # Safety
    /// None beyond SSE2, which is part of the x86-64 baseline.
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    unsafe fn place_sse(
        &self,
        ks: [std::arch::x86_64::__m128i; 2],
        q0: [f32; 3],
        dq: [f32; 3],
    ) -> ([(f32, f32); 8], [[f32; 8]; 3]) {
        use std::arch::x86_64::*;
        let mut seg = [(0.0f32, 0.0f32); 8];
        let mut q = [[0.0f32; 8]; 3];
        let (t0, t1) = (_mm_set1_ps(self.t0), _mm_set1_ps(self.t1));
        let (step, j) = (_mm_set1_ps(self.step), _mm_set1_ps(self.jitter));
        let (one, half) = (_mm_set1_ps(1.0), _mm_set1_ps(0.5));
        for (h, &k) in ks.iter().enumerate() {
            let kf = _mm_cvtepi32_ps(k);
            // exactly `get_f`: larger(x, y) is maxps(x, y), smaller(x, y) minps(x, y)
            let a0 = _mm_add_ps(t0, _mm_mul_ps(_mm_sub_ps(_mm_add_ps(j, kf), one), step));
            let b0 = _mm_add_ps(t0, _mm_mul_ps(_mm_add_ps(j, kf), step));
            let a = _mm_max_ps(a0, t0);
            let b = _mm_min_ps(b0, t1);
            let a = _mm_min_ps(a, b);
            let mid = _mm_mul_ps(half, _mm_add_ps(a, b));
            // (one step where neither end of the span cuts the segment)
            let whole = _mm_and_ps(_mm_cmpge_ps(a0, t0), _mm_cmple_ps(b0, t1));
            let len = _mm_or_ps(_mm_and_ps(whole, step), _mm_andnot_ps(whole, _mm_sub_ps(b, a)));
            let s = seg.as_mut_ptr().add(4 * h) as *mut f32;
            _mm_storeu_ps(s, _mm_unpacklo_ps(mid, len));
            _mm_storeu_ps(s.add(4), _mm_unpackhi_ps(mid, len));
            for k in 0..3 {
                let p = _mm_add_ps(_mm_set1_ps(q0[k]), _mm_mul_ps(mid, _mm_set1_ps(dq[k])));
                _mm_storeu_ps(q[k].as_mut_ptr().add(4 * h), p);
            }
        }
        (seg, q)
    }

    /// A range of segments holding every one whose midpoint lies in `[ta, tb]`, and a segment
    /// or two more on each side: no search, and wide enough that rounding in the times never
    /// drops one. The integrators take every sample of a range; an extra one lies in a cell
    /// known to add nothing (or is simply a sample of the ray, for MIP), so it changes nothing.
    #[inline(always)]
    pub fn span(&self, ta: f32, tb: f32) -> (usize, usize) {
        // midpoint k (0 < k < count − 1) is t0 + (j + k − ½)·Δs; the first one lies later
        // and the last one earlier than that, so ±1 covers them too
        let f = |t: f32| (t - self.t0) / self.step - self.jitter + 0.5;
        let a = f(ta);
        let b = f(tb);
        // (through i64: an unsigned conversion takes several instructions on the baseline
        // x86-64 target; these values are positive and far below 2⁶³, so it is the same)
        let n = self.count as i64 as f32;
        let ka = if a > 1.0 { (a as i64 as usize).saturating_sub(1).min(self.count) } else { 0 };
        let kb =
            if b > -2.0 { ((if b < n { b } else { n } + 2.0) as i64 as usize).min(self.count) } else { 0 };
        (ka, kb.max(ka))
    }

    /// The ranges [`span`](Self::span) gives runs `[ta, tb]` met front to back, trimmed so that
    /// each starts where the one before ended: every segment at most once.
    #[inline(always)]
    pub fn runs(&self) -> impl FnMut(f32, f32) -> (usize, usize) + '_ {
        let mut next_k = 0usize;
        move |ta, tb| {
            let (ka, kb) = self.span(ta, tb);
            let ka = ka.max(next_k);
            let kb = kb.max(ka);
            next_k = kb;
            (ka, kb)
        }
    }

    /// The first segment whose midpoint is ≥ `t` (`count()` if none): the exact bound that
    /// [`span`](Self::span) widens.
    pub fn lower(&self, t: f32) -> usize {
        self.search(t, |m, t| m >= t)
    }

    /// The first segment whose midpoint is > `t` (`count()` if none).
    pub fn upper(&self, t: f32) -> usize {
        self.search(t, |m, t| m > t)
    }

    /// The first segment whose midpoint passes `at(mid, t)` (midpoints never decrease), from
    /// a guess fixed up by a step or two.
    fn search(&self, t: f32, at: impl Fn(f32, f32) -> bool) -> usize {
        if self.count == 0 || at(self.get(0).0, t) {
            return 0;
        }
        if !(t < self.t1) && !at(self.get(self.count - 1).0, t) {
            return self.count;
        }
        let guess = ((t - self.t0) / self.step - self.jitter + 0.5).floor();
        let mut i = if guess.is_finite() { guess.clamp(1.0, self.count as f32) as usize } else { 1 };
        while i > 1 && at(self.get(i - 1).0, t) {
            i -= 1;
        }
        while i < self.count && !at(self.get(i).0, t) {
            i += 1;
        }
        i
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segments_partition_the_span() {
        for &(t0, t1, step, j) in &[
            (0.0f32, 10.0f32, 1.0f32, 1.0f32),
            (0.0, 10.0, 0.37, 0.5),
            (3.0, 4.0, 1.7, 0.2),
            (1.0, 63.0, 0.1, 0.999),
            (0.0, 1e-3, 0.5, 0.01),
        ] {
            let s = Segments::new(t0, t1, step, j);
            let total: f64 = (0..s.count()).map(|k| s.get(k).1 as f64).sum();
            assert!((total - (t1 - t0) as f64).abs() < 1e-4, "{t0} {t1} {step} {j}: {total}");
            // consecutive segments touch and stay inside the span
            for k in 0..s.count() {
                let (m, l) = s.get(k);
                assert!(m - l / 2.0 >= t0 - 1e-5 && m + l / 2.0 <= t1 + 1e-5);
                assert!(l <= step * 1.0001);
            }
            assert!(s.get(s.count() - 1).1 > 0.0, "last segment is not empty");
        }
    }

    /// Every segment that neither end of the span cuts is one step long to the bit, whatever
    /// the step (so that DVR looks it up in the table of full steps; see `get_f`), and the
    /// lengths still add up to the span.
    #[test]
    fn uncut_segments_are_exactly_one_step_long() {
        let mut seed = 3u32;
        let mut r = || crate::testutil::lcg(&mut seed);
        let mut inexact = 0;
        for _ in 0..300 {
            let (t0, step, j) = (r() * 900.0 - 100.0, 0.05 + r() * 2.0, 0.001 + r() * 0.999);
            let t1 = t0 + 1.0 + r() * 300.0;
            let s = Segments::new(t0, t1, step, j);
            let mut total = 0.0f64;
            for k in 0..s.count() {
                let (m, len) = s.get(k);
                total += len as f64;
                let (a, b) = (m - len / 2.0, m + len / 2.0);
                if k > 0 && k + 1 < s.count() {
                    assert_eq!(len.to_bits(), step.to_bits(), "segment {k} of {t0}..{t1} by {step}");
                    // (b − a, as rounded, is what the length was before)
                    inexact += usize::from(b - a != step);
                }
            }
            assert!((total - (t1 - t0) as f64).abs() < 1e-3 * (t1 - t0) as f64);
        }
        assert!(inexact > 1000, "the rounded lengths would have differed from the step: {inexact}");
    }

    #[test]
    fn a_batch_is_placed_as_its_segments_one_by_one() {
        let mut seed = 17u32;
        let mut r = || crate::testutil::lcg(&mut seed);
        for _ in 0..300 {
            // (a fifth without jitter: the first segment starts at t0 and is whole)
            let (t0, step) = (r() * 900.0 - 100.0, 0.05 + r() * 2.0);
            let j = if r() < 0.2 { 1.0 } else { 0.001 + r() * 0.999 };
            let t1 = t0 + r() * 300.0;
            let s = Segments::new(t0, t1, step, j);
            let q0 = [r() * 500.0 - 250.0, r() * 500.0 - 250.0, r() * 500.0 - 250.0];
            let dq = [r() * 4.0 - 2.0, r() * 4.0 - 2.0, r() * 4.0 - 2.0];
            let ray = super::super::IndexRay { q0, dq, t0, t1 };
            for k0 in (0..s.count()).step_by(5) {
                let m = (s.count() - k0).min(8);
                let (seg, q) = s.place8(k0, m, q0, dq);
                for i in 0..8 {
                    let want = s.get(k0 + i.min(m - 1));
                    assert_eq!(
                        (seg[i].0.to_bits(), seg[i].1.to_bits()),
                        (want.0.to_bits(), want.1.to_bits())
                    );
                    let p = ray.at(want.0);
                    for k in 0..3 {
                        assert_eq!(q[k][i].to_bits(), p[k].to_bits(), "lane {i} axis {k}");
                    }
                }
            }
        }
    }

    #[test]
    fn the_full_range_holds_the_segments_of_exactly_one_step() {
        // inside it every length is the step to the bit; outside it only the first segment
        // and the last few, each cut by an end of the span
        use crate::testutil::lcg;
        let mut seed = 17u32;
        for i in 0..3000 {
            let t0 = 3.0 * lcg(&mut seed) - 1.0;
            let t1 = t0 + [0.0, 0.2, 5.0, 300.0][i % 4] * lcg(&mut seed);
            let step = [1.0, 0.5, 0.45, 0.7, 1.3][i % 5] * (0.2 + lcg(&mut seed));
            let j = if i % 6 == 0 { 1.0 } else { lcg(&mut seed).max(1e-3) };
            let s = Segments::new(t0, t1, step, j);
            let (f0, f1) = s.full_range();
            assert!(f0 <= 1 && f0 <= s.count().max(f0) && f1 <= s.count(), "{f0}..{f1} of {}", s.count());
            for k in f0..f1 {
                assert_eq!(s.get(k).1.to_bits(), step.to_bits(), "segment {k} of {}", s.count());
            }
            if f1 > f0 {
                assert!(s.count() - f1 <= 3, "{f0}..{f1} of {}", s.count());
            }
        }
    }

    #[test]
    fn lower_and_upper_bound_the_midpoints() {
        let s = Segments::new(1.0, 50.0, 0.7, 0.3);
        for i in 0..2000 {
            let t = -1.0 + i as f32 * 0.0271;
            let (lo, up) = (s.lower(t), s.upper(t));
            assert!((0..lo).all(|k| s.get(k).0 < t) && (lo..s.count()).all(|k| s.get(k).0 >= t));
            assert!((0..up).all(|k| s.get(k).0 <= t) && (up..s.count()).all(|k| s.get(k).0 > t));
        }
        assert_eq!(s.lower(f32::INFINITY), s.count());
        assert_eq!(s.upper(f32::NEG_INFINITY), 0);
    }

    #[test]
    fn spans_cover_the_midpoints_they_bound() {
        for &(t0, t1, step, j) in
            &[(1.0f32, 50.0f32, 0.7f32, 0.3f32), (0.0, 3.0, 1.0, 1.0), (5.0, 400.0, 0.5, 0.01)]
        {
            let s = Segments::new(t0, t1, step, j);
            for i in 0..3000 {
                let ta = t0 - 2.0 + i as f32 * (t1 - t0 + 4.0) / 3000.0;
                for w in [0.0f32, 0.3, 4.0, 1e3] {
                    let tb = ta + w;
                    let (ka, kb) = s.span(ta, tb);
                    assert!(ka <= kb && kb <= s.count());
                    for k in 0..s.count() {
                        let m = s.get(k).0;
                        if m >= ta && m <= tb {
                            assert!(ka <= k && k < kb, "{ta} {tb}: {k} outside {ka}..{kb}");
                        }
                    }
                    // and at most three extra on each side (the last segment is short)
                    assert!(
                        ka + 3 >= s.lower(ta) && kb <= s.upper(tb) + 3,
                        "{ta} {tb}: {ka}..{kb} vs {}..{}",
                        s.lower(ta),
                        s.upper(tb)
                    );
                }
            }
        }
    }

    #[test]
    fn first_segment_is_jittered() {
        let s = Segments::new(0.0, 10.0, 1.0, 0.25);
        assert_eq!(s.get(0), (0.125, 0.25));
        assert_eq!(s.get(1), (0.75, 1.0));
        assert!(Segments::new(0.0, 0.0, 1.0, 0.5).count() == 0);
    }
}
