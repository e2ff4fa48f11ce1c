//! Intensity projections: maximum (MIP), minimum (MinIP) and average along the ray.

use super::{for_each_batch, IndexRay, Segments, LANES};
use crate::accel::{MacroGrid, Visit};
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
pub fn integrate_projection<T: Voxel>(
    s: &Sampler<'_, T>,
    ray: &IndexRay,
    jitter: f32,
    step: f32,
    kind: ProjectionKind,
    grid: Option<&MacroGrid>,
) -> Option<f32> {
    let segs = Segments::new(ray.t0, ray.t1, step, jitter);
    let mut best = match kind {
        ProjectionKind::Max => f32::NEG_INFINITY,
        ProjectionKind::Min => f32::INFINITY,
        ProjectionKind::Average => 0.0,
    };
    let mut weight = 0.0f32;
    if kind != ProjectionKind::Average && ray.t1 > ray.t0 {
        // The extremes of a ray often sit where it enters or leaves the box (a ramp, a cut
        // object), which segment midpoints never reach: look there too.
        for t in [ray.t0, ray.t1] {
            let v = s.sample(ray.at(t));
            if !v.is_nan() {
                best = if kind == ProjectionKind::Max { best.max(v) } else { best.min(v) };
                weight = weight.max(f32::MIN_POSITIVE);
            }
        }
    }
    let take = |ka: usize, kb: usize, best: &mut f32, weight: &mut f32| {
        // reconstruct a batch of samples at a time (vectorised), then reduce in order
        for_each_batch(&segs, ray, ka, kb, |m, seg, q| {
            let mut vs = [0.0f32; LANES];
            s.sample8(q, &mut vs);
            for i in 0..m {
                let (v, len) = (vs[i], seg[i].1);
                if len <= 0.0 || v.is_nan() {
                    continue;
                }
                *weight += len;
                match kind {
                    ProjectionKind::Max => *best = best.max(v),
                    ProjectionKind::Min => *best = best.min(v),
                    ProjectionKind::Average => *best += v * len,
                }
            }
            true
        });
    };
    match grid {
        Some(g) if kind != ProjectionKind::Average => {
            // A macrocell whose bound cannot beat the running extreme changes nothing: the
            // DDA walks the cells and only the others' samples are taken. Consecutive useful
            // cells are taken together, up to four batches at a time: a later cell of the
            // pending run might have become useless meanwhile, but taking its samples anyway
            // only costs time (they are samples of the ray), while fewer, fuller batches save
            // more (measured: 1, 2, 4, 8 and 32 batches; 4 was fastest on both bench scenes).
            // Stretches of such cells are leapt over with the ladder's distances for the
            // running extreme.
            let ladder = g.ladder(kind == ProjectionKind::Max);
            let mut next_k = 0usize;
            let mut pending: Option<(usize, usize)> = None;
            g.walk_leaping(ray.q0, ray.dq, ray.t0, ray.t1, |ta, tb, cell| {
                let (lo, hi) = g.range(cell);
                let useless = weight > 0.0
                    && ((kind == ProjectionKind::Max && hi <= best)
                        || (kind == ProjectionKind::Min && lo >= best));
                if useless {
                    if let Some((ka, kb)) = pending.take() {
                        take(ka, kb, &mut best, &mut weight);
                    }
                    if let Some(space) = ladder.at(best) {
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
                        take(pa, kb, &mut best, &mut weight);
                        pending = None;
                    } else {
                        pending = Some((pa, kb));
                    }
                }
                Visit::Next
            });
            if let Some((ka, kb)) = pending {
                take(ka, kb, &mut best, &mut weight);
            }
        }
        _ => take(0, segs.count(), &mut best, &mut weight),
    }
    if weight <= 0.0 {
        return None;
    }
    Some(if kind == ProjectionKind::Average { best / weight } else { best })
}
