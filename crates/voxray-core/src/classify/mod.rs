//! Classification: data value (and gradient magnitude) → optical properties.
//!
//! A transfer function gives a colour `c` and an opacity `α` per data value. The opacity means
//! "per `unit_distance` of world length" (the default unit distance is the smallest voxel
//! spacing, so α reads as "per voxel"). The integrators never use α directly: they use the
//! extinction coefficient κ = −ln(1 − α) / Δs₀ and the source term c·κ, so any segment length
//! Δs gets the corrected opacity α' = 1 − (1 − α)^(Δs/Δs₀) = 1 − e^(−κΔs). That is what makes
//! the image independent of the step size.
//!
//! Several transfer functions combine physically: their extinctions add and their sources add,
//! so the mixture's colour is the κ-weighted mean of the colours.

mod integral;
mod table;
mod tf1d;
mod tf2d;

pub use integral::PreIntegral;
pub use table::{OpticalTable, PreTable, TABLE_SIZE};
pub use tf1d::TransferFunction;
pub use tf2d::TransferFunction2D;

use crate::error::{invalid, Result};

/// Opacity is capped just below 1 so that κ stays finite (1 − 1e-7 per unit distance is
/// opaque for every practical purpose).
const MAX_ALPHA: f32 = 1.0 - 1e-7;

/// Optical properties of one sample: extinction per mm and colour (emission = colour · κ).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Optical {
    pub kappa: f32,
    pub color: [f32; 3],
}

/// Interpolate then classify (the default), classify the voxels then interpolate the
/// opacity-weighted colours (pre-classification, Wittenbrink et al. 1998), or classify each
/// segment between two samples as a whole (pre-integration, Engel et al. 2001: the value runs
/// linearly from one sample to the next, and its extinction is integrated along the way, so
/// the opacity is right for any step; see [`PreIntegral`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Classification {
    Post,
    Pre,
    PreIntegrated,
}

/// The transfer functions of one render and the unit distance their opacities refer to.
#[derive(Debug, Clone, PartialEq)]
pub struct Classifier {
    tfs: Vec<TransferFunction>,
    tf2d: Option<TransferFunction2D>,
    unit_distance: f32,
}

impl Classifier {
    /// One or more 1D transfer functions, combined.
    pub fn new(tfs: Vec<TransferFunction>, unit_distance: f64) -> Result<Self> {
        if tfs.is_empty() {
            return invalid("at least one transfer function is needed");
        }
        Self::check_unit(unit_distance)?;
        Ok(Classifier { tfs, tf2d: None, unit_distance: unit_distance as f32 })
    }

    /// A 2D transfer function over value × gradient magnitude.
    pub fn new_2d(tf: TransferFunction2D, unit_distance: f64) -> Result<Self> {
        Self::check_unit(unit_distance)?;
        Ok(Classifier { tfs: Vec::new(), tf2d: Some(tf), unit_distance: unit_distance as f32 })
    }

    fn check_unit(u: f64) -> Result<()> {
        // (held in f32, and every extinction −ln(1 − α)/u must stay finite there)
        if !(u.is_finite() && (1e-30..=1e30).contains(&u)) {
            return invalid(format!("opacity_unit_distance must lie in [1e-30, 1e30] mm, got {u:?}"));
        }
        Ok(())
    }

    pub fn needs_gradient(&self) -> bool {
        self.tf2d.is_some()
    }

    /// With a 2D transfer function, whether `value` can have an opacity above zero at some
    /// gradient magnitude (false: at none, so its gradient need not be taken); true for 1D
    /// transfer functions but NaN.
    #[inline]
    pub fn may_see(&self, value: f32) -> bool {
        match &self.tf2d {
            Some(t) => t.may_see(value),
            None => !value.is_nan(),
        }
    }

    pub fn transfer_functions(&self) -> &[TransferFunction] {
        &self.tfs
    }

    /// The same transfer functions with every extinction multiplied by `density` (their
    /// opacities referred to a unit distance `density` times shorter).
    pub fn scaled(&self, density: f64) -> Result<Self> {
        let unit = f64::from(self.unit_distance) / density;
        Self::check_unit(unit)?;
        Ok(Classifier { unit_distance: unit as f32, ..self.clone() })
    }

    pub fn unit_distance(&self) -> f32 {
        self.unit_distance
    }

    /// κ for an opacity per unit distance.
    #[inline]
    pub fn kappa_of(&self, alpha: f32) -> f32 {
        if alpha <= 0.0 {
            0.0
        } else {
            -(1.0 - alpha.min(MAX_ALPHA)).ln() / self.unit_distance
        }
    }

    /// Opacity per unit distance and colour at a value (and gradient magnitude), before the
    /// conversion to κ: the pre-classification path interpolates these.
    #[inline]
    pub fn alpha_color(&self, value: f32, grad_mag: f32) -> (f32, [f32; 3]) {
        if let Some(t) = &self.tf2d {
            let [r, g, b, a] = t.lookup(value, grad_mag);
            return (a, [r, g, b]);
        }
        if self.tfs.len() == 1 {
            let t = &self.tfs[0];
            return (t.opacity(value), t.color(value));
        }
        // Combine in κ space, then express the mixture as one opacity per unit distance.
        let o = self.optical(value, grad_mag);
        (1.0 - (-o.kappa * self.unit_distance).exp(), o.color)
    }

    /// κ and colour of a value: the post-classification path.
    #[inline]
    pub fn optical(&self, value: f32, grad_mag: f32) -> Optical {
        if self.tf2d.is_some() || self.tfs.len() == 1 {
            let (a, color) = self.alpha_color(value, grad_mag);
            return Optical { kappa: self.kappa_of(a), color };
        }
        let mut kappa = 0.0f32;
        let mut src = [0.0f32; 3];
        for t in &self.tfs {
            let k = self.kappa_of(t.opacity(value));
            if k > 0.0 {
                let c = t.color(value);
                kappa += k;
                for i in 0..3 {
                    src[i] += c[i] * k;
                }
            }
        }
        if kappa > 0.0 {
            Optical { kappa, color: [src[0] / kappa, src[1] / kappa, src[2] / kappa] }
        } else {
            Optical::default()
        }
    }

    /// The colour map of a projection (MIP etc.): the colour of the first transfer function.
    pub fn color_map(&self, value: f32) -> [f32; 3] {
        match (&self.tf2d, self.tfs.first()) {
            (_, Some(t)) => t.color(value),
            (Some(t), None) => {
                let [r, g, b, _] = t.lookup(value, 0.0);
                [r, g, b]
            }
            (None, None) => [value; 3],
        }
    }

    /// The greatest κ a value in `[lo, hi]` can have (1D transfer functions; their κ add):
    /// a majorant for delta tracking.
    pub fn max_kappa(&self, lo: f32, hi: f32) -> f32 {
        self.tfs.iter().map(|t| self.kappa_of(t.max_opacity(lo, hi))).sum()
    }

    /// Whether the combined transfer functions give zero opacity over all of `[lo, hi]`.
    /// Empty-space skipping asks this of each macrocell's value range.
    pub fn is_transparent(&self, lo: f32, hi: f32) -> bool {
        if let Some(t) = &self.tf2d {
            return t.is_transparent(lo, hi);
        }
        self.tfs.iter().all(|t| t.max_opacity(lo, hi) <= 0.0)
    }
}

#[cfg(test)]
mod tests;
