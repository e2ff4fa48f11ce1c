//! What happens along one ray.
//!
//! Every integrator walks the same sample pattern ([`Segments`]): the ray's span inside the box
//! is cut into segments of one world-space step, the first one shortened by the per-pixel
//! jitter, the last one by the exit. Each segment is represented by the sample at its midpoint
//! and weighted by its exact length, so the partial first and last segments count correctly
//! and a constant medium integrates exactly whatever the step and the jitter.

mod average;
mod dvr;
mod iso;
mod paths;
mod preint;
mod projection;
mod scatter;
mod segments;
mod surface;

pub use dvr::{integrate_dvr, Compositing, DvrParams, OpticalModel};
pub use iso::{integrate_iso, iso_span, misses_span, IsoParams, IsoSurface};
pub use paths::{MajorantGrid, Majorants};
pub use projection::{integrate_projection, ProjectionKind};
pub use scatter::{henyey_greenstein, LightSpace, LightVolume, Scatter, SceneLight, Shadows};
pub use segments::Segments;

use crate::sampler::Sampler;
use crate::volume::Voxel;

/// A ray expressed in continuous index space: the sample at world distance `t` is
/// `q0 + t · dq`, for `t` in `[t0, t1]` (the part inside the volume's box).
#[derive(Debug, Clone, Copy)]
pub struct IndexRay {
    pub q0: [f32; 3],
    pub dq: [f32; 3],
    pub t0: f32,
    pub t1: f32,
}

impl IndexRay {
    #[inline(always)]
    pub fn at(&self, t: f32) -> [f32; 3] {
        [self.q0[0] + t * self.dq[0], self.q0[1] + t * self.dq[1], self.q0[2] + t * self.dq[2]]
    }
}

/// Lanes in a batch of samples: one AVX2 register of f32.
pub const LANES: usize = 8;

/// The lengths of lanes `i … i + 3` of a batch's segments (`(midpoint, length)` pairs): the odd
/// floats of two 16-byte loads.
///
/// # Safety
/// `i` ≤ 4 (SSE itself is part of the x86-64 baseline).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub(crate) unsafe fn lengths4(seg: &[(f32, f32); LANES], i: usize) -> std::arch::x86_64::__m128 {
    use std::arch::x86_64::*;
    let s = seg.as_ptr() as *const f32;
    _mm_shuffle_ps::<0xDD>(_mm_loadu_ps(s.add(2 * i)), _mm_loadu_ps(s.add(2 * i + 4)))
}

/// Segments `ka..kb` of `ray`, [`LANES`] at a time: calls `f(m, seg, q, vs)` with each batch's
/// `m` segments as `(midpoint, length)`, their midpoints' positions laid out by axis (what
/// [`Sampler::sample8`](crate::sampler::Sampler::sample8) reads) and what `sample(q, vs)` made
/// of them; lanes past `m` repeat the last segment and are to be ignored. Stops when `f`
/// returns false, and returns whether it ran to the end.
///
/// Each batch is sampled before `f` sees the one in front of it, so that the next batch's
/// gathers wait for memory while this one is composited (a batch past early termination may
/// be sampled and never handed over).
#[inline(always)]
pub(crate) fn for_each_batch(
    segs: &Segments,
    ray: &IndexRay,
    ka: usize,
    kb: usize,
    mut sample: impl FnMut(&[[f32; LANES]; 3], &mut [f32; LANES]),
    mut f: impl FnMut(usize, &[(f32, f32); LANES], &[[f32; LANES]; 3], &[f32; LANES]) -> bool,
) -> bool {
    if ka >= kb {
        return true;
    }
    let place = |k0: usize, seg: &mut [(f32, f32); LANES], q: &mut [[f32; LANES]; 3]| -> usize {
        let m = (kb - k0).min(LANES);
        // (exactly `segs.get(k)` and `ray.at(t)`, lane by lane)
        (*seg, *q) = segs.place8(k0, m, ray.q0, ray.dq);
        m
    };
    // two slots: the batch handed over and the one sampled ahead of it
    let mut seg = [[(0.0f32, 0.0f32); LANES]; 2];
    let mut q = [[[0.0f32; LANES]; 3]; 2];
    let mut vs = [[0.0f32; LANES]; 2];
    let mut m = [place(ka, &mut seg[0], &mut q[0]), 0];
    sample(&q[0], &mut vs[0]);
    let mut k0 = ka + m[0];
    let mut cur = 0;
    loop {
        let next = 1 - cur;
        let more = k0 < kb;
        if more {
            m[next] = place(k0, &mut seg[next], &mut q[next]);
            sample(&q[next], &mut vs[next]);
            k0 += m[next];
        }
        if !f(m[cur], &seg[cur], &q[cur], &vs[cur]) {
            return false;
        }
        if !more {
            return true;
        }
        cur = next;
    }
}

/// [`for_each_batch`] of the sampler's own samples, for integrators that need nothing of a
/// batch but its segments and values (the projections): `f(m, seg, vs)`, and with `COUNT`
/// each batch's `m` added to `taken`.
#[inline(always)]
pub(crate) fn for_each_sampled<T: Voxel, const COUNT: bool>(
    s: &Sampler<'_, T>,
    segs: &Segments,
    ray: &IndexRay,
    (ka, kb): (usize, usize),
    taken: &std::cell::Cell<u64>,
    mut f: impl FnMut(usize, &[(f32, f32); LANES], &[f32; LANES]),
) {
    for_each_batch(
        segs,
        ray,
        ka,
        kb,
        |q, vs| s.sample8(q, vs),
        |m, seg, _, vs| {
            if COUNT {
                taken.set(taken.get() + m as u64);
            }
            f(m, seg, vs);
            true
        },
    );
}

/// A batch's segments, positions and sampled values, and how many of its lanes count.
#[derive(Clone, Copy)]
struct Slot {
    m: usize,
    seg: [(f32, f32); LANES],
    q: [[f32; LANES]; 3],
    vs: [f32; LANES],
}

/// [`for_each_batch`] over all the runs of one ray: the segments of run after run (given
/// front to back by [`push`](Self::push)) fill batch after batch, so that a batch may hold
/// the end of one run and the start of the next, and only the ray's last batch is partial.
///
/// A DVR ray crosses about two runs of visible macrocells on the bench's scenes, each about
/// 14 samples long: one batch per run each was partial, and batches averaged 5.2 lanes of 8.
/// Every batch costs the same (its positions, its gathers, its table lookups, its lane
/// tests), so filling them takes the same samples in about a quarter fewer batches. The
/// samples, their order and the compositing are those of run-by-run batching, so the image
/// is the same to the bit; only a batch that early termination cuts short may now hold
/// samples of a run the walk would otherwise not have reached (sampled, never composited).
pub(crate) struct Batcher {
    /// The indices gathered for the next batch (`n` of them).
    ks: [i32; LANES],
    n: usize,
    /// Two batches: `slots[cur]`, where `ahead`, is the one sampled ahead, waiting for the
    /// one in front of it to be handed over.
    slots: [Slot; 2],
    cur: usize,
    ahead: bool,
    /// `f` said stop.
    stopped: bool,
}

impl Batcher {
    pub(crate) fn new() -> Self {
        let slot = Slot { m: 0, seg: [(0.0, 0.0); LANES], q: [[0.0; LANES]; 3], vs: [0.0; LANES] };
        Batcher { ks: [0; LANES], n: 0, slots: [slot; 2], cur: 0, ahead: false, stopped: false }
    }

    /// Places and samples a batch (`ks` or, with `k0`, the contiguous `k0 .. k0 + 8`) and
    /// hands the one sampled before it to `f`; false once `f` says stop.
    #[inline(always)]
    fn advance(
        &mut self,
        segs: &Segments,
        ray: &IndexRay,
        k0: Option<usize>,
        m: usize,
        sample: &mut impl FnMut(&[[f32; LANES]; 3], &mut [f32; LANES]),
        f: &mut impl FnMut(usize, &[(f32, f32); LANES], &[[f32; LANES]; 3], &[f32; LANES]) -> bool,
    ) -> bool {
        let next = if self.ahead { 1 - self.cur } else { self.cur };
        let slot = &mut self.slots[next];
        slot.m = m;
        (slot.seg, slot.q) = match k0 {
            Some(k0) => segs.place8(k0, m, ray.q0, ray.dq),
            None => segs.place_lanes(&self.ks, ray.q0, ray.dq),
        };
        sample(&slot.q, &mut slot.vs);
        if self.ahead {
            let cur = &self.slots[self.cur];
            if !f(cur.m, &cur.seg, &cur.q, &cur.vs) {
                self.stopped = true;
                return false;
            }
        }
        (self.cur, self.ahead) = (next, true);
        true
    }

    /// Adds segments `ka..kb` (after every segment pushed before), handing `f` each batch
    /// that fills; false once `f` says stop.
    #[inline(always)]
    pub(crate) fn push(
        &mut self,
        segs: &Segments,
        ray: &IndexRay,
        mut ka: usize,
        kb: usize,
        sample: &mut impl FnMut(&[[f32; LANES]; 3], &mut [f32; LANES]),
        f: &mut impl FnMut(usize, &[(f32, f32); LANES], &[[f32; LANES]; 3], &[f32; LANES]) -> bool,
    ) -> bool {
        if self.stopped {
            return false;
        }
        // the batch begun by the runs before
        if self.n > 0 && ka < kb {
            let take = (kb - ka).min(LANES - self.n);
            for i in 0..take {
                self.ks[self.n + i] = (ka + i) as i32;
            }
            self.n += take;
            ka += take;
            if self.n == LANES {
                self.n = 0;
                if !self.advance(segs, ray, None, LANES, sample, f) {
                    return false;
                }
            }
        }
        // whole batches of this run
        while kb - ka >= LANES {
            if !self.advance(segs, ray, Some(ka), LANES, sample, f) {
                return false;
            }
            ka += LANES;
        }
        // the rest begins the next batch
        for i in 0..kb - ka {
            self.ks[self.n + i] = (ka + i) as i32;
        }
        self.n += kb - ka;
        true
    }

    /// The ray's last (partial) batch, and the one sampled ahead: hands them to `f` unless
    /// it said stop before. The batcher takes nothing after this.
    #[inline(always)]
    pub(crate) fn finish(
        &mut self,
        segs: &Segments,
        ray: &IndexRay,
        sample: &mut impl FnMut(&[[f32; LANES]; 3], &mut [f32; LANES]),
        f: &mut impl FnMut(usize, &[(f32, f32); LANES], &[[f32; LANES]; 3], &[f32; LANES]) -> bool,
    ) {
        if self.stopped {
            return;
        }
        if self.n > 0 {
            // (lanes past n repeat lane n − 1, as in `place8`)
            let (n, last) = (self.n, self.ks[self.n - 1]);
            self.ks[n..].fill(last);
            self.n = 0;
            if !self.advance(segs, ray, None, n, sample, f) {
                return;
            }
        }
        if self.ahead {
            let cur = &self.slots[self.cur];
            f(cur.m, &cur.seg, &cur.q, &cur.vs);
        }
        // (the ray is done: nothing more is taken)
        (self.ahead, self.stopped) = (false, true);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::lcg;

    /// Runs pushed into a `Batcher` reach `f` as the runs' segments in order, each once, with
    /// the positions `place8` gives them, in batches that are full but for the last; and
    /// nothing reaches `f` after it says stop.
    #[test]
    fn batches_across_runs_hand_over_each_runs_segments_once_in_order() {
        let mut seed = 5u32;
        let mut r = || lcg(&mut seed);
        for case in 0..400 {
            let (t0, step, j) = (r() * 50.0, 0.1 + r(), 0.01 + r() * 0.99);
            let ray = IndexRay {
                q0: [r() * 9.0, r() * 9.0, r() * 9.0],
                dq: [r() - 0.5, r() - 0.5, 0.3],
                t0,
                t1: t0 + r() * 80.0,
            };
            let segs = Segments::new(ray.t0, ray.t1, step, j);
            // runs: increasing, disjoint, some empty, some shorter than a batch
            let mut runs = Vec::new();
            let mut k = 0;
            while k < segs.count() {
                let gap = (r() * 12.0) as usize;
                let len = [(r() * 3.0) as usize, (r() * 30.0) as usize][usize::from(r() < 0.5)];
                let ka = (k + gap).min(segs.count());
                let kb = (ka + len).min(segs.count());
                runs.push((ka, kb));
                k = kb + usize::from(len == 0);
            }
            let want: Vec<usize> = runs.iter().flat_map(|&(a, b)| a..b).collect();
            // stop somewhere, or never
            let stop_after = if case % 3 == 0 { usize::MAX } else { (r() * want.len() as f32) as usize };
            let (mut got, mut sampled, mut batches) = (Vec::<usize>::new(), 0usize, Vec::<usize>::new());
            let mut sample = |q: &[[f32; LANES]; 3], vs: &mut [f32; LANES]| {
                sampled += 1;
                *vs = q[0];
            };
            let mut f = |m: usize, seg: &[(f32, f32); LANES], q: &[[f32; LANES]; 3], vs: &[f32; LANES]| {
                assert!((1..=LANES).contains(&m));
                batches.push(m);
                for i in 0..LANES {
                    // (lanes past m repeat lane m − 1)
                    let k = want[got.len() + i.min(m - 1)];
                    let s = segs.get(k);
                    assert_eq!((seg[i].0.to_bits(), seg[i].1.to_bits()), (s.0.to_bits(), s.1.to_bits()));
                    let p = ray.at(s.0);
                    assert_eq!([q[0][i], q[1][i], q[2][i]].map(f32::to_bits), p.map(f32::to_bits));
                    assert_eq!(vs[i].to_bits(), p[0].to_bits(), "the batch's own samples");
                }
                got.extend(&want[got.len()..got.len() + m]);
                got.len() <= stop_after
            };
            let mut b = Batcher::new();
            let mut going = true;
            for &(ka, kb) in &runs {
                going = b.push(&segs, &ray, ka, kb, &mut sample, &mut f);
                if !going {
                    break;
                }
            }
            b.finish(&segs, &ray, &mut sample, &mut f);
            // (once stopped, a batcher takes nothing more)
            let after = b.push(&segs, &ray, segs.count(), segs.count(), &mut sample, &mut f);
            if stop_after >= want.len() {
                assert!(going);
                assert_eq!(got, want, "case {case}: every segment, once, in order");
            } else {
                // (the batch that went past `stop_after` was the last one handed over)
                assert!(got.len() > stop_after && got.len() <= stop_after + LANES, "case {case}");
                assert!(!after);
            }
            let last = batches.pop();
            assert!(batches.iter().all(|&m| m == LANES), "case {case}: only the last batch is partial");
            assert_eq!(last.is_some(), !want.is_empty());
            assert!(sampled <= batches.len() + 3, "case {case}: at most one batch sampled ahead");
        }
    }
}
