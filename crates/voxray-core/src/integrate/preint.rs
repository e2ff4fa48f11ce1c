//! DVR with pre-integrated classification: each segment between two samples is one medium
//! whose value runs linearly from the sample at its front to the sample at its back
//! ([`PreIntegral::segment`]), so a thin feature between two samples still counts.
//!
//! The samples sit at the segments' ends instead of their midpoints: a ray of `n` segments
//! takes `n + 1` per run of visible cells, each end shared by the two segments it separates.

use super::dvr::{optical_terms, shading_terms, Compositing, DvrParams, OpticalModel};
use super::{IndexRay, Segments, LANES};
use crate::accel::RayIntervals;
use crate::sampler::Sampler;
use crate::volume::Voxel;

/// [`integrate_dvr`](super::integrate_dvr) for `classification = pre-integrated`: the same
/// models, compositing orders, shading (at each segment's midpoint), early termination and
/// skipping, and the same return values (with `COUNT`, the ends sampled).
pub(super) fn integrate_preintegrated<T: Voxel, const COUNT: bool>(
    s: &Sampler<'_, T>,
    ray: &IndexRay,
    jitter: f32,
    p: &DvrParams<'_>,
    intervals: RayIntervals<'_>,
    view: [f32; 3],
) -> ([f32; 4], f32, u64) {
    let mut c = [0.0f32; 3];
    let mut a = 0.0f32;
    let mut depth = f32::INFINITY;
    let mut taken = 0u64;
    // (no table: the volume has no finite value, so nothing to see)
    let Some(table) = p.integral else { return ([0.0; 4], depth, 0) };
    let segs = Segments::new(ray.t0, ray.t1, p.step, jitter);
    let emission = p.optical == OpticalModel::Emission;
    let value = |t: f32| s.sample(ray.at(t));
    // segment k from the values at its ends: opacity, colour as the ray sees it, midpoint
    let optics = |k: usize, vf: f32, vb: f32| -> Option<(f32, [f32; 3], f32)> {
        let (t, len) = segs.get(k);
        if !(len > 0.0) {
            return None;
        }
        // (a NaN end: the segment is the other end's value; both: nothing)
        let (vf, vb) = match (vf.is_nan(), vb.is_nan()) {
            (false, false) => (vf, vb),
            (true, false) => (vb, vb),
            (false, true) => (vf, vf),
            (true, true) => return None,
        };
        let o = table.segment(vf, vb);
        if !(o.kappa > 0.0) {
            return None;
        }
        let (alpha, rgb, weight) = optical_terms(o, len, emission);
        let rgb = if p.optical == OpticalModel::Absorption {
            [0.0; 3]
        } else if p.shading.is_on() {
            let (mul, add) = shading_terms(s, p, ray.at(t), view);
            let add = add * weight;
            [rgb[0] * mul + add, rgb[1] * mul + add, rgb[2] * mul + add]
        } else {
            rgb
        };
        Some((alpha, rgb, t))
    };
    let mut range_of = segs.runs();
    match p.compositing {
        Compositing::FrontToBack => {
            intervals.each(|ta, tb| {
                let (ka, kb) = range_of(ta, tb);
                if ka >= kb {
                    return true;
                }
                let mut front = value(segs.front(ka));
                if COUNT {
                    taken += 1;
                }
                // the backs eight at a time, each the next segment's front; each batch
                // sampled before the one in front of it is composited, so that its reads
                // wait for memory meanwhile (as `for_each_batch` does for midpoints)
                let place = |k0: usize| -> (usize, [f32; LANES]) {
                    let m = (kb - k0).min(LANES);
                    let mut q = [[0.0f32; LANES]; 3];
                    for i in 0..LANES {
                        let at = ray.at(segs.back(k0 + i.min(m - 1)));
                        for (axis, x) in q.iter_mut().zip(at) {
                            axis[i] = x;
                        }
                    }
                    let mut vs = [0.0f32; LANES];
                    s.sample8(&q, &mut vs);
                    (m, vs)
                };
                let (mut k0, mut batch) = (ka, place(ka));
                loop {
                    let (m, vs) = batch;
                    let next = k0 + m;
                    if next < kb {
                        batch = place(next);
                    }
                    if COUNT {
                        taken += m as u64;
                    }
                    for (i, &back) in vs.iter().enumerate().take(m) {
                        if table.clear(front, back) {
                            front = back;
                            continue;
                        }
                        let seen = optics(k0 + i, front, back);
                        front = back;
                        let Some((alpha, rgb, t)) = seen else { continue };
                        depth = if t < depth { t } else { depth };
                        let w = if emission { 1.0 } else { 1.0 - a };
                        for (ci, x) in c.iter_mut().zip(rgb) {
                            *ci += w * x;
                        }
                        a += w * alpha;
                        if a >= p.early_termination {
                            return false;
                        }
                    }
                    if next >= kb {
                        break;
                    }
                    k0 = next;
                }
                true
            });
        }
        Compositing::BackToFront => {
            let mut ranges: Vec<(usize, usize)> = Vec::new();
            intervals.each(|ta, tb| {
                ranges.push(range_of(ta, tb));
                true
            });
            for &(ka, kb) in ranges.iter().rev().filter(|(ka, kb)| ka < kb) {
                let mut back = value(segs.back(kb - 1));
                for k in (ka..kb).rev() {
                    let front = value(segs.front(k));
                    let seen = optics(k, front, back);
                    back = front;
                    let Some((alpha, rgb, t)) = seen else { continue };
                    depth = if t < depth { t } else { depth };
                    let keep = if emission { 1.0 } else { 1.0 - alpha };
                    for (ci, x) in c.iter_mut().zip(rgb) {
                        *ci = x + keep * *ci;
                    }
                    a = alpha + (1.0 - alpha) * a;
                }
                if COUNT {
                    taken += (kb - ka) as u64 + 1;
                }
            }
        }
    }
    ([c[0], c[1], c[2], a], depth, taken)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::classify::{Classification, Classifier, PreIntegral, TransferFunction};
    use crate::gradient::{GradientFrame, GradientScheme, GradientSource};
    use crate::sampler::Filter;
    use crate::shade::Shading;
    use crate::volume::{Geometry, Volume};

    /// Opacity α₁ per mm above value `at`, none below; white.
    fn step_tf(at: f32, alpha: f32) -> Classifier {
        let tf = TransferFunction::new(
            vec![(0.0, [1.0; 3])],
            vec![(0.0, 0.0), (at, 0.0), (at, alpha), (1000.0, alpha)],
        )
        .unwrap();
        Classifier::new(vec![tf], 1.0).unwrap()
    }

    fn params<'a>(
        step: f32,
        classification: Classification,
        integral: Option<&'a PreIntegral>,
        frame: GradientFrame,
    ) -> DvrParams<'a> {
        DvrParams {
            step,
            optical: OpticalModel::EmissionAbsorption,
            compositing: Compositing::FrontToBack,
            early_termination: 1.0,
            classification,
            shading: Shading::NONE,
            gradient: GradientSource::OnTheFly(GradientScheme::Central, frame),
            light: [0.0, 0.0, 1.0],
            grad_threshold: 1.0,
            table: None,
            pre_table: None,
            integral,
        }
    }

    /// A ray along a linear ramp of values (v = 10·x per mm) through a transfer function that
    /// steps from clear to α₁ at v = 437: the closed form is α = 1 − e^(−κ₁·L), L the length
    /// past the step. Pre-integrated, every step and jitter gives it (to the table's ramp over
    /// one entry); post-classified, a coarse step misses by up to a step's worth of L.
    #[test]
    fn a_linear_ramp_through_a_step_matches_its_closed_form_at_any_step() {
        let n = 101;
        let g = Geometry::unit([n, 2, 2]);
        let v = Volume::from_fn(g.clone(), |x, _, _| 10.0 * x as f32);
        let s = Sampler::new(&v, Filter::Trilinear);
        let (at, alpha1) = (437.0f32, 0.01f32);
        let cls = step_tf(at, alpha1);
        let table = PreIntegral::new(&cls, 0.0, 1000.0).unwrap();
        let k1 = -(1.0 - alpha1 as f64).ln();
        let frame = GradientFrame::new(g.spacing, &g.direction);
        let (mut worst_pre, mut worst_post) = (0.0f64, 0.0f64);
        for (i, step) in [0.5f32, 1.0, 1.7, 3.3, 7.9].into_iter().enumerate() {
            for j in 1..=10 {
                let jitter = j as f32 / 10.0;
                let (t0, t1) = (2.25f32 + 0.1 * i as f32, 96.6f32);
                let ray = IndexRay { q0: [0.0, 0.5, 0.5], dq: [1.0, 0.0, 0.0], t0, t1 };
                let whole = RayIntervals::Whole { t0, t1 };
                let want = 1.0 - (-k1 * (t1 as f64 - at as f64 / 10.0)).exp();
                let pre = params(step, Classification::PreIntegrated, Some(&table), frame);
                let (got, _, _) =
                    integrate_preintegrated::<_, false>(&s, &ray, jitter, &pre, whole, [0.0; 3]);
                worst_pre = worst_pre.max((got[3] as f64 - want).abs());
                assert!((got[0] - got[3]).abs() < 1e-6, "white: {got:?}");
                let post = params(step, Classification::Post, None, frame);
                let (got, _, _) =
                    super::super::integrate_dvr::<_, false>(&s, &cls, &ray, jitter, &post, whole, [0.0; 3]);
                worst_post = worst_post.max((got[3] as f64 - want).abs());
            }
        }
        // (the table's step is a ramp 1000/4095 wide in value: 0.012 mm of L here)
        assert!(worst_pre < 1e-3, "pre-integrated: off by {worst_pre}");
        assert!(worst_post > 0.01, "post-classified misses at coarse steps: {worst_post}");
    }
}
