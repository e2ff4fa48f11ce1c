//! Intensity projections: maximum (MIP), minimum (MinIP) and average along the ray.

use super::{IndexRay, Segments};
use crate::accel::MacroGrid;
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
        const BATCH: usize = 16;
        let mut qs = [[0.0f32; 3]; BATCH];
        let mut lens = [0.0f32; BATCH];
        let mut vs = [0.0f32; BATCH];
        let mut k0 = ka;
        while k0 < kb {
            let m = (kb - k0).min(BATCH);
            for i in 0..m {
                let (t, len) = segs.get(k0 + i);
                qs[i] = ray.at(t);
                lens[i] = len;
            }
            s.sample_batch(&qs[..m], &mut vs[..m]);
            for i in 0..m {
                let (v, len) = (vs[i], lens[i]);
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
            k0 += m;
        }
    };
    match grid {
        Some(g) if kind != ProjectionKind::Average => {
            // A macrocell whose bound cannot beat the running extreme changes nothing: the
            // DDA walks the cells and only the others' samples are taken (widened by a hair
            // so that rounding never drops one).
            let margin = |t: f32| 1e-3f32.max(4e-6 * t.abs());
            let mut next_k = 0usize;
            g.walk(ray.q0, ray.dq, ray.t0, ray.t1, |ta, tb, cell| {
                let (lo, hi) = g.range(cell);
                let useless = weight > 0.0
                    && ((kind == ProjectionKind::Max && hi <= best)
                        || (kind == ProjectionKind::Min && lo >= best));
                if !useless {
                    let ka = segs.lower(ta - margin(ta)).max(next_k);
                    let kb = segs.upper(tb + margin(tb)).max(ka);
                    next_k = kb;
                    take(ka, kb, &mut best, &mut weight);
                }
                true
            });
        }
        _ => take(0, segs.count(), &mut best, &mut weight),
    }
    if weight <= 0.0 {
        return None;
    }
    Some(if kind == ProjectionKind::Average { best / weight } else { best })
}
