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
    let n = segs.count();
    let mut k = 0;
    while k < n {
        let (t, len) = segs.get(k);
        k += 1;
        if len <= 0.0 {
            continue;
        }
        let q = ray.at(t);
        if let (Some(g), true) = (grid, weight > 0.0) {
            // A block whose bound cannot beat the running extreme changes nothing, and the
            // extreme stays put while we cross it: jump to the first sample past the block
            // (a hair short of its exit, so no sample outside it is ever skipped).
            let (lo, hi) = g.range(g.cell_of(q));
            if (kind == ProjectionKind::Max && hi <= best) || (kind == ProjectionKind::Min && lo >= best) {
                k = segs.first_after(k - 1, g.leave_t(q, ray.q0, ray.dq, true) - 1e-3);
                continue;
            }
        }
        let v = s.sample(q);
        if v.is_nan() {
            continue;
        }
        weight += len;
        match kind {
            ProjectionKind::Max => best = best.max(v),
            ProjectionKind::Min => best = best.min(v),
            ProjectionKind::Average => best += v * len,
        }
    }
    if weight <= 0.0 {
        return None;
    }
    Some(if kind == ProjectionKind::Average { best / weight } else { best })
}
