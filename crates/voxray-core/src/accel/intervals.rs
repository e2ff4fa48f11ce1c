//! The interval iterator: the stretches of a ray that an integrator must sample, front to
//! back, as Open VKL's interval iterators and pbrt-v4's majorant iterators hand them over.
//!
//! The DVR integrator (and the light-transport integrators after it) sees only this, never
//! the grids and leap tables behind it, so a new way of finding the stretches (another grid,
//! per-pixel entry and exit depths) changes no integrator. Each interval may be widened by
//! the caller (`Segments::span` takes a segment or two more on each side), so its ends need
//! not be exact to the ulp. (MIP and MinIP walk the grid themselves: which cells they need
//! depends on the extreme found so far, a feedback a fixed list of intervals cannot carry;
//! the average's walk sums stretches of one value in closed form, and iso walks every cell.)

use super::{EmptySpace, MacroGrid};

/// The intervals of one ray in its time `t` (world mm), `q(t) = q0 + t·dq` in index space.
#[derive(Clone, Copy)]
pub enum RayIntervals<'a> {
    /// The whole ray `[t0, t1]`: nothing is known to be empty.
    Whole { t0: f32, t1: f32 },
    /// The runs of consecutive macrocells that are not empty for this classification, within
    /// `[from, to]` (where the image's footprint says the ray can meet a visible cell).
    Visible { grid: &'a MacroGrid, space: &'a EmptySpace, q0: [f32; 3], dq: [f32; 3], from: f32, to: f32 },
}

impl RayIntervals<'_> {
    /// Calls `visit(t_enter, t_exit)` for each interval, front to back, until it returns
    /// false. (Internal iteration, so that the walk's state stays in registers.)
    #[inline(always)]
    pub fn each(&self, mut visit: impl FnMut(f32, f32) -> bool) {
        match *self {
            RayIntervals::Whole { t0, t1 } => {
                visit(t0, t1);
            }
            RayIntervals::Visible { grid, space, q0, dq, from, to } => {
                if from < to {
                    grid.runs(q0, dq, from, to, space, visit);
                }
            }
        }
    }
}
