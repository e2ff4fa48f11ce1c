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
pub use iso::{integrate_iso, IsoParams, IsoSurface};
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
