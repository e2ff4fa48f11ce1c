//! Acceleration structures: they change how fast an image is made, never what it shows.
//!
//! [`MacroGrid`] is a min–max grid over blocks of voxels. Classified against the current
//! transfer function it marks blocks where every reconstructed sample is transparent, and the
//! integrators skip the samples that fall there; the same grid serves MIP (skip blocks whose
//! maximum cannot raise the running maximum) and, later, iso-surfaces (blocks whose range
//! misses the iso-value). Skipped samples are exactly those that would have contributed
//! nothing, so an image with skipping is bit-identical to one without.
//!
//! [`EmptySpace`] turns that classification into leap distances, so that a ray crosses a
//! stretch of empty cells in one step instead of one DDA step per cell.
//!
//! [`Footprint`] projects the cells that are not empty onto the image, so that the rays of
//! pixels outside that footprint, which can meet none of them, are never cast.
//!
//! [`Prepared`] keeps a volume's structures across renders (built on first use).

mod bvh;
mod footprint;
mod intervals;
mod leap;
mod macrocell;
mod prepared;

pub use bvh::{Aabb, Bvh};
pub use footprint::{Footprint, BLOCK as FOOTPRINT_BLOCK};
pub use intervals::RayIntervals;
pub use leap::{EmptySpace, Ladder};
pub use macrocell::{MacroGrid, Uniform, Visit, MACROCELL};
pub use prepared::{Classified, ClassifiedKey, Derived, Prepared, PreparedVolume};
