//! Direct volume rendering: the emission–absorption integral, absorption-only and emission-only.

use super::{IndexRay, Segments};
use crate::accel::MacroGrid;
use crate::classify::{Classification, Classifier, Optical};
use crate::gradient::GradientSource;
use crate::sampler::Sampler;
use crate::shade::{shade, Shading};
use crate::volume::Voxel;

/// Which optical model the volume rendering integral uses (Max 1995).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OpticalModel {
    /// Particles that glow and absorb: RGB = c·(1 − e^(−κL)), A = 1 − e^(−κL) for a slab.
    EmissionAbsorption,
    /// Black particles that only dim the background: RGB = 0, A = 1 − e^(−κL).
    Absorption,
    /// Glow without absorption: RGB = c·κ·L (not clamped), A = 0.
    Emission,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Compositing {
    /// Front to back with early ray termination.
    FrontToBack,
    /// Back to front (the painter's order); gives the same image up to the termination threshold.
    BackToFront,
}

/// Per-render parameters of the DVR integrator.
#[derive(Debug, Clone, Copy)]
pub struct DvrParams<'a> {
    /// World-space step Δs in mm.
    pub step: f32,
    pub optical: OpticalModel,
    pub compositing: Compositing,
    /// Front-to-back stops once the accumulated opacity reaches this; 1 disables it.
    pub early_termination: f32,
    pub classification: Classification,
    /// Shading of each sample; fades out below `grad_threshold` (value per mm), where a
    /// homogeneous region has no reliable normal.
    pub shading: Shading,
    pub gradient: GradientSource<'a>,
    /// Unit vector toward the light, world space.
    pub light: [f32; 3],
    pub grad_threshold: f32,
}

/// Optical properties of the sample at `q`, or `None` where it is empty (NaN or no opacity).
#[inline(always)]
fn classify_at<T: Voxel>(
    s: &Sampler<'_, T>,
    cls: &Classifier,
    p: &DvrParams<'_>,
    q: [f32; 3],
) -> Option<Optical> {
    let o = match p.classification {
        Classification::Post => {
            let v = s.sample(q);
            if v.is_nan() {
                return None;
            }
            let g = if cls.needs_gradient() {
                let g = p.gradient.world(s, q);
                (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt()
            } else {
                0.0
            };
            cls.optical(v, g)
        }
        Classification::Pre => {
            // Classify each voxel of the stencil, then interpolate opacity and opacity-weighted
            // colour. A NaN voxel classifies as fully transparent.
            let mut a = 0.0f32;
            let mut ac = [0.0f32; 3];
            s.for_each_tap(q, |v, w| {
                if !v.is_nan() {
                    let (al, c) = cls.alpha_color(v, 0.0);
                    let wa = w * al;
                    a += wa;
                    ac[0] += wa * c[0];
                    ac[1] += wa * c[1];
                    ac[2] += wa * c[2];
                }
            });
            // Cubic weights can be negative: keep the interpolated opacity a valid one.
            let a = a.clamp(0.0, 1.0);
            if a <= 0.0 {
                return None;
            }
            let color =
                [(ac[0] / a).clamp(0.0, 1.0), (ac[1] / a).clamp(0.0, 1.0), (ac[2] / a).clamp(0.0, 1.0)];
            Optical { kappa: cls.kappa_of(a), color }
        }
    };
    if o.kappa > 0.0 {
        Some(o)
    } else {
        None
    }
}

/// The sample's colour under the shading model, blended toward the unshaded colour where the
/// gradient is too weak to give a normal.
#[inline(always)]
fn shaded<T: Voxel>(
    s: &Sampler<'_, T>,
    p: &DvrParams<'_>,
    q: [f32; 3],
    color: [f32; 3],
    view: [f32; 3],
) -> [f32; 3] {
    let g = p.gradient.world(s, q);
    let m = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
    if !(m > 0.0) {
        return color;
    }
    let w = (m / p.grad_threshold).min(1.0);
    let c = shade(&p.shading, color, [-g[0] / m, -g[1] / m, -g[2] / m], view, p.light);
    [color[0] + w * (c[0] - color[0]), color[1] + w * (c[1] - color[1]), color[2] + w * (c[2] - color[2])]
}

/// Empty-space skipping: a macrocell grid and its transparency flags for the current TF.
pub type Skip<'a> = Option<(&'a MacroGrid, &'a [bool])>;

/// Integrates one ray; returns premultiplied RGB and the accumulated opacity A (no
/// background), and the depth (world mm) of the first sample that contributes (`inf` if none).
/// `view` is the unit vector toward the viewer.
pub fn integrate_dvr<T: Voxel>(
    s: &Sampler<'_, T>,
    cls: &Classifier,
    ray: &IndexRay,
    jitter: f32,
    p: &DvrParams<'_>,
    skip: Skip<'_>,
    view: [f32; 3],
) -> ([f32; 4], f32) {
    let shading = p.shading.is_on();
    let segs = Segments::new(ray.t0, ray.t1, p.step, jitter);
    // Segment k's sample, classified and shaded, with its length and position; `None` where
    // it contributes nothing. Both compositing orders read the same samples through this.
    // `Err(next)` tells the caller that segment k lies in an empty macrocell and names the
    // next segment outside it (in the walking direction), so whole empty cells are jumped.
    const MARGIN: f32 = 1e-3; // mm: jump targets stay a hair inside the empty cell
    let sample = |k: usize, forward: bool| -> Result<Option<(Optical, f32, f32)>, Option<usize>> {
        let (t, len) = segs.get(k);
        if len <= 0.0 {
            return Ok(None);
        }
        let q = ray.at(t);
        if let Some((g, empty)) = skip {
            if empty[g.cell_of(q)] {
                let te = g.leave_t(q, ray.q0, ray.dq, forward);
                return Err(if forward {
                    Some(segs.first_after(k, te - MARGIN))
                } else {
                    segs.last_before(k, te + MARGIN)
                });
            }
        }
        let Some(mut o) = classify_at(s, cls, p, q) else { return Ok(None) };
        if shading {
            o.color = shaded(s, p, q, o.color, view);
        }
        Ok(Some((o, len, t)))
    };
    let mut depth = f32::INFINITY;
    let mut c = [0.0f32; 3];
    let mut a = 0.0f32;
    let n = segs.count();
    match p.compositing {
        Compositing::FrontToBack => {
            let mut k = 0;
            while k < n {
                let (o, len, t) = match sample(k, true) {
                    Ok(Some(x)) => x,
                    Ok(None) => {
                        k += 1;
                        continue;
                    }
                    Err(next) => {
                        k = next.unwrap_or(n);
                        continue;
                    }
                };
                k += 1;
                depth = depth.min(t);
                if p.optical == OpticalModel::Emission {
                    let e = o.kappa * len;
                    for (ci, oc) in c.iter_mut().zip(o.color) {
                        *ci += oc * e;
                    }
                    continue;
                }
                // α' = 1 − e^(−κΔs), computed without cancellation for thin segments.
                let alpha = -(-o.kappa * len).exp_m1();
                let w = (1.0 - a) * alpha;
                if p.optical == OpticalModel::EmissionAbsorption {
                    for (ci, oc) in c.iter_mut().zip(o.color) {
                        *ci += w * oc;
                    }
                }
                a += w;
                if a >= p.early_termination {
                    break;
                }
            }
        }
        Compositing::BackToFront => {
            let mut next = n.checked_sub(1);
            while let Some(k) = next {
                next = k.checked_sub(1);
                let (o, len, t) = match sample(k, false) {
                    Ok(Some(x)) => x,
                    Ok(None) => continue,
                    Err(prev) => {
                        next = prev;
                        continue;
                    }
                };
                depth = depth.min(t);
                if p.optical == OpticalModel::Emission {
                    let e = o.kappa * len;
                    for (ci, oc) in c.iter_mut().zip(o.color) {
                        *ci += oc * e;
                    }
                    continue;
                }
                let alpha = -(-o.kappa * len).exp_m1();
                if p.optical == OpticalModel::EmissionAbsorption {
                    for (ci, oc) in c.iter_mut().zip(o.color) {
                        *ci = alpha * oc + (1.0 - alpha) * *ci;
                    }
                }
                a = alpha + (1.0 - alpha) * a;
            }
        }
    }
    ([c[0], c[1], c[2], a], depth)
}
