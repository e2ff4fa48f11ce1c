//! Intensity projections: maximum (MIP), minimum (MinIP) and average along the ray.

use std::cell::Cell;

use super::average::integrate_average;
use super::{for_each_sampled, IndexRay, Segments, LANES};
use crate::accel::{EmptySpace, MacroGrid, Visit};
use crate::sampler::Sampler;
use crate::volume::Voxel;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProjectionKind {
    Max,
    Min,
    /// Length-weighted mean of the samples: the mean value along the ray inside the box.
    Average,
}

/// The projected value along one ray, or `None` when no sample was valid (all NaN).
///
/// `guess` (MIP and MinIP with a macrocell grid; ignored otherwise) is a value the ray's
/// extreme is likely to reach, such as the neighbouring pixel's: it changes how fast the
/// answer is found, never the answer. See [`take_extreme`].
///
/// With `COUNT` it also returns how many samples it reconstructed (see
/// [`integrate_dvr`](super::integrate_dvr)).
///
/// `bound` (the average only) is the greatest magnitude a finite sample can take: the
/// volume's finite value range widened by the filter's overshoot. The average's sums are
/// exact in fixed point at a scale it sets (see `integrate/average.rs`).
#[allow(clippy::too_many_arguments)]
pub fn integrate_projection<T: Voxel, const COUNT: bool>(
    s: &Sampler<'_, T>,
    ray: &IndexRay,
    jitter: f32,
    step: f32,
    kind: ProjectionKind,
    grid: Option<&MacroGrid>,
    guess: Option<f32>,
    bound: f32,
) -> (Option<f32>, u64) {
    // (one instance per kind, so that every test of the kind, and of whether a value beats
    // the running extreme, is decided at compile time)
    match kind {
        ProjectionKind::Max => project::<T, COUNT, 0>(s, ray, jitter, step, grid, guess),
        ProjectionKind::Min => project::<T, COUNT, 1>(s, ray, jitter, step, grid, guess),
        ProjectionKind::Average => integrate_average::<T, COUNT>(s, ray, jitter, step, grid, bound),
    }
}

/// [`integrate_projection`] of the kind `K` (0 Max, 1 Min).
#[inline(always)]
fn project<T: Voxel, const COUNT: bool, const K: u8>(
    s: &Sampler<'_, T>,
    ray: &IndexRay,
    jitter: f32,
    step: f32,
    grid: Option<&MacroGrid>,
    guess: Option<f32>,
) -> (Option<f32>, u64) {
    let kind = if K == 0 { ProjectionKind::Max } else { ProjectionKind::Min };
    let taken = Cell::new(0u64);
    let segs = Segments::new(ray.t0, ray.t1, step, jitter);
    let mut best = if K == 0 { f32::NEG_INFINITY } else { f32::INFINITY };
    let mut weight = 0.0f32;
    if ray.t1 > ray.t0 {
        // The extremes of a ray often sit where it enters or leaves the box (a ramp, a cut
        // object), which segment midpoints never reach: look there too.
        for t in [ray.t0, ray.t1] {
            if COUNT {
                taken.set(taken.get() + 1);
            }
            let v = s.sample(ray.at(t));
            if !v.is_nan() {
                best = if kind == ProjectionKind::Max { best.max(v) } else { best.min(v) };
                weight = weight.max(f32::MIN_POSITIVE);
            }
        }
    }
    // (inside the closures the kind is tested as `K`, never as the captured `kind`: a closure
    // the compiler does not inline sees a captured value at run time, and tested it on every
    // batch; `K` is a constant in every instance)
    let max = K == 0;
    // `a` would raise the running extreme past `b` (a plain comparison: neither value is
    // ever NaN here, an extreme being ±∞ before the first)
    let beats = move |a: f32, b: f32| if max { a > b } else { a < b };
    let pick = move |a: f32, b: f32| if beats(a, b) { a } else { b };
    let take = |ka: usize, kb: usize, best: &mut f32, weight: &mut f32| {
        // reconstruct a batch of samples at a time (vectorised), then reduce in order
        for_each_sampled::<T, COUNT>(s, &segs, ray, (ka, kb), &taken, |_m, seg, vs| {
            #[cfg(target_arch = "x86_64")]
            {
                // (lanes past m repeat lane m − 1, so they change no extreme)
                let (x, w) = extreme8(vs, seg, K == 0);
                *weight += w;
                *best = pick(x, *best);
            }
            #[cfg(not(target_arch = "x86_64"))]
            for i in 0.._m {
                let (v, len) = (vs[i], seg[i].1);
                if len <= 0.0 || v.is_nan() {
                    continue;
                }
                *weight += len;
                *best = if K == 0 { best.max(v) } else { best.min(v) };
            }
        });
    };
    match grid {
        Some(g) => {
            // first only the cells that could beat the guess; if the extreme found does not
            // reach it, the cells between the two (and only those) too (one call site, so
            // that the walk's visit is inlined into it)
            let guess = guess.filter(|&x| beats(x, best));
            let (mut bar, mut taken) = (guess, None);
            loop {
                take_extreme::<K>(g, &segs, ray, bar, taken, &take, &mut best, &mut weight);
                match (guess, bar) {
                    (Some(x), Some(_)) if !(weight > 0.0) || beats(x, best) => (bar, taken) = (None, Some(x)),
                    _ => break,
                }
            }
        }
        _ => take(0, segs.count(), &mut best, &mut weight),
    }
    if weight <= 0.0 {
        return (None, taken.get());
    }
    (Some(best), taken.get())
}

/// The maximum (`max`) or minimum of a batch's values over its lanes with a segment of
/// positive length and a value that is not NaN (±∞ where there is none), and the sum of
/// those lanes' lengths (0 where there is none): four lanes per SSE instruction, instead of
/// a branch per lane.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn extreme8(vs: &[f32; LANES], seg: &[(f32, f32); LANES], max: bool) -> (f32, f32) {
    use std::arch::x86_64::*;
    // SAFETY: SSE is part of the x86-64 baseline; every load lies inside its array
    unsafe {
        let v = vs.as_ptr();
        let none = _mm_set1_ps(if max { f32::NEG_INFINITY } else { f32::INFINITY });
        let half = |i: usize| {
            let len = super::lengths4(seg, i);
            let x = _mm_loadu_ps(v.add(i));
            let ok = _mm_and_ps(_mm_cmpgt_ps(len, _mm_setzero_ps()), _mm_cmpord_ps(x, x));
            (_mm_or_ps(_mm_and_ps(ok, x), _mm_andnot_ps(ok, none)), _mm_and_ps(ok, len))
        };
        let ((x0, l0), (x1, l1)) = (half(0), half(4));
        let pick = |a: __m128, b: __m128| if max { _mm_max_ps(a, b) } else { _mm_min_ps(a, b) };
        let x = pick(x0, x1);
        let x = pick(x, _mm_movehl_ps(x, x));
        let x = pick(x, _mm_shuffle_ps::<0x55>(x, x));
        let l = _mm_add_ps(l0, l1);
        let l = _mm_add_ps(l, _mm_movehl_ps(l, l));
        let l = _mm_add_ss(l, _mm_shuffle_ps::<0x55>(l, l));
        (_mm_cvtss_f32(x), _mm_cvtss_f32(l))
    }
}

/// Takes the samples of every macrocell along the ray that could still change its maximum
/// (`K` = 0) or minimum, `best`: the DDA walks the cells, and a cell whose bound cannot beat
/// `best` changes nothing. Stretches of such cells are leapt over with the ladder's
/// distances for the running extreme.
///
/// With `bar`, only cells whose bound beats `bar` too are taken (a first pass at a guessed
/// extreme); with `taken`, cells whose bound beats `taken` are passed over (a second pass:
/// a first one at that bar took them). Either way the extreme comes out exact: a cell that
/// neither pass takes has a bound that the final extreme reaches, whatever the order in
/// which the others were taken, since an extreme does not depend on it.
///
/// Consecutive useful cells are taken together, up to four batches at a time: a later cell
/// of the pending run might have become useless meanwhile, but taking its samples anyway
/// only costs time (they are samples of the ray), while fewer, fuller batches save more
/// (measured: 1, 2, 4, 8 and 32 batches; 4 was fastest on both bench scenes).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn take_extreme<const K: u8>(
    g: &MacroGrid,
    segs: &Segments,
    ray: &IndexRay,
    bar: Option<f32>,
    taken: Option<f32>,
    take: &impl Fn(usize, usize, &mut f32, &mut f32),
    best: &mut f32,
    weight: &mut f32,
) {
    // (the kind as a constant: 0 is MIP, else MinIP)
    let max = K == 0;
    let beats = |a: f32, b: f32| if max { a > b } else { a < b };
    let ladder = g.ladder(max);
    let mut next_k = 0usize;
    let mut pending: Option<(usize, usize)> = None;
    // the last rung looked up, and (the bits of) the value it was looked up for
    let mut cached: Option<(u32, Option<&EmptySpace>)> = None;
    g.walk_leaping(ray.q0, ray.dq, ray.t0, ray.t1, |ta, tb, cell| {
        let (lo, hi) = g.range(cell);
        let bound = if max { hi } else { lo };
        // what a useful cell must beat: the running extreme (once there is one), and the bar
        let need = match bar {
            Some(b) if !(*weight > 0.0) || beats(b, *best) => Some(b),
            _ => (*weight > 0.0).then_some(*best),
        };
        let useless = need.is_some_and(|n| !beats(bound, n)) || taken.is_some_and(|x| beats(bound, x));
        if useless {
            if let Some((ka, kb)) = pending.take() {
                take(ka, kb, best, weight);
            }
            // (the rung for `need`, looked up again only when `need` changes: it changes
            // only when the running extreme or the bar does, and most cells are passed
            // with the same one)
            let rung = match (need, cached) {
                (Some(n), Some((b, r))) if n.to_bits() == b => r,
                (Some(n), _) => {
                    let r = ladder.at(n);
                    cached = Some((n.to_bits(), r));
                    r
                }
                (None, _) => None,
            };
            if let Some(space) = rung {
                let d = space.dist()[cell] as usize;
                if d >= 2 {
                    return Visit::Leap(d - 1);
                }
            }
        } else {
            let (ka, kb) = segs.span(ta, tb);
            let ka = ka.max(next_k);
            let kb = kb.max(ka);
            next_k = kb;
            let (pa, _) = *pending.get_or_insert((ka, kb));
            if kb - pa >= 4 * LANES {
                take(pa, kb, best, weight);
                pending = None;
            } else {
                pending = Some((pa, kb));
            }
        }
        Visit::Next
    });
    if let Some((ka, kb)) = pending {
        take(ka, kb, best, weight);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampler::Filter;
    use crate::volume::{Geometry, Volume};

    use crate::testutil::lcg;

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn a_batch_extreme_is_that_of_its_valid_lanes() {
        let mut seed = 21u32;
        let mut pick = |xs: &[f32]| xs[(lcg(&mut seed) * xs.len() as f32) as usize % xs.len()];
        for round in 0..4000 {
            let vs: [f32; LANES] =
                std::array::from_fn(|_| pick(&[-3.5, 0.25, 7.0, 1e9, -1e9, f32::NAN, 2.0]));
            let seg: [(f32, f32); LANES] =
                std::array::from_fn(|i| (i as f32, pick(&[0.5, 0.0, 0.125, -0.0, 0.5])));
            for max in [true, false] {
                let ok = |i: usize| seg[i].1 > 0.0 && !vs[i].is_nan();
                let mut want = if max { f32::NEG_INFINITY } else { f32::INFINITY };
                let mut len = 0.0f32;
                for i in (0..LANES).filter(|&i| ok(i)) {
                    want = if max { want.max(vs[i]) } else { want.min(vs[i]) };
                    len += seg[i].1;
                }
                let (x, l) = extreme8(&vs, &seg, max);
                assert_eq!(x, want, "round {round} max {max}: {vs:?} {seg:?}");
                // (the lengths' sum in another order: only whether it is positive matters)
                assert_eq!(l > 0.0, len > 0.0);
                assert!((l - len).abs() <= 1e-6 * len);
            }
        }
    }

    #[test]
    fn a_guess_never_changes_the_extreme() {
        // lumps of high and low values in noise, some NaN voxels: guesses far too high, too
        // low, right, and NaN give the same MIP and MinIP as no guess and as no grid at all
        let g = Geometry::unit([45, 38, 41]);
        let mut seed = 5u32;
        let v = Volume::from_fn(g, |x, y, z| {
            let r = lcg(&mut seed);
            if r < 0.002 {
                f32::NAN
            } else {
                let lump = ((x / 9 + y / 7 + z / 11) % 3) as f32 * 40.0;
                lump + 10.0 * r
            }
        });
        let s = Sampler::new(&v, Filter::Trilinear);
        let grid = MacroGrid::build(&v, Filter::Trilinear);
        for _ in 0..400 {
            let q0 = [lcg(&mut seed) * 44.0, lcg(&mut seed) * 37.0, -1.0];
            let dq = [lcg(&mut seed) - 0.5, lcg(&mut seed) - 0.5, 0.3 + lcg(&mut seed)];
            let ray = IndexRay { q0, dq, t0: 1.0, t1: 40.0 };
            let j = lcg(&mut seed).max(0.01);
            for kind in [ProjectionKind::Max, ProjectionKind::Min] {
                let plain = integrate_projection::<_, false>(&s, &ray, j, 0.7, kind, None, None, 0.0).0;
                let skipped =
                    integrate_projection::<_, false>(&s, &ray, j, 0.7, kind, Some(&grid), None, 0.0).0;
                assert_eq!(plain.map(f32::to_bits), skipped.map(f32::to_bits));
                // (and guesses just past the answer, either side, where a cell that holds it
                // has a bound the guess passes: the second pass must take it)
                let near = (-40..=80).filter_map(|i| plain.map(|p| p + i as f32 * 0.25));
                for guess in
                    [-1e9f32, -5.0, 0.0, 25.0, 45.0, 61.0, 85.0, 1e9, f32::NAN].into_iter().chain(near)
                {
                    let r = integrate_projection::<_, false>(
                        &s,
                        &ray,
                        j,
                        0.7,
                        kind,
                        Some(&grid),
                        Some(guess),
                        0.0,
                    )
                    .0;
                    assert_eq!(
                        plain.map(f32::to_bits),
                        r.map(f32::to_bits),
                        "{kind:?} guess {guess}: {plain:?} vs {r:?}"
                    );
                }
            }
        }
    }
}
