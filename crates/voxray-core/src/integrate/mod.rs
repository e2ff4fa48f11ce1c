//! What happens along one ray.
//!
//! Every integrator walks the same sample pattern ([`Segments`]): the ray's span inside the box
//! is cut into segments of one world-space step, the first one shortened by the per-pixel
//! jitter, the last one by the exit. Each segment is represented by the sample at its midpoint
//! and weighted by its exact length, so the partial first and last segments count correctly
//! and a constant medium integrates exactly whatever the step and the jitter.

mod dvr;
mod iso;
mod projection;
mod segments;

pub use dvr::{integrate_dvr, Compositing, DvrParams, OpticalModel, Skip};
pub use iso::{integrate_iso, iso_span, misses_span, IsoParams, IsoSurface};
pub use projection::{integrate_projection, ProjectionKind};
pub use segments::Segments;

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
