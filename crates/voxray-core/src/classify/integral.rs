//! Pre-integrated classification: the optics of a whole segment whose value runs linearly from
//! `vf` at its front to `vb` at its back.
//!
//! Engel et al. (2001) tabulate a segment's opacity and colour over `(vf, vb)` in a 2D table
//! for one step. Here the 2D table's entries are read from integral functions instead: with
//! K(v) = ∫ κ and Kc(v) = ∫ κ·c over the value axis, a segment of length `len` has the mean
//! extinction κ̄ = (K(vb) − K(vf)) / (vb − vf), so α = 1 − e^(−κ̄·len) is exact for every
//! length (the partial first and last segments too, which a table for one step cannot give),
//! at the 1D table's resolution (4096 entries, not a 256² grid), in 272 KiB for every step
//! (a 256² table of one step's RGBA is 1 MiB). The colour is the κ-weighted mean (Kc(vb) − Kc(vf)) / (K(vb) − K(vf)): exact where the
//! colour is constant along the segment; what it leaves out is the attenuation of the
//! segment's far part by its near part, second order in the segment's opacity.

use super::table::{counts, none_between, seen_intervals, tabulate};
use super::{Classifier, Optical};

/// The integral functions of one classifier's κ and κ·c over `[lo, hi]`.
#[derive(Debug, Clone)]
pub struct PreIntegral {
    lo: f32,
    scale: f32,
    /// κ, κ·r, κ·g, κ·b at each entry (lerped between entries, as the post-classified table).
    density: Vec<[f64; 4]>,
    /// Their integrals from entry 0 to each entry, in units of the entry spacing.
    integral: Vec<[f64; 4]>,
    /// `opaque[i]`: how many of the entries before `i` have κ > 0.
    opaque: Vec<u32>,
    /// Open intervals of table position outside which κ is exactly 0, where there are at
    /// most a few (`None`: more).
    seen: Option<Vec<(f32, f32)>>,
}

/// Below this many entries between a segment's values, the segment is one value (the one
/// midway): the difference of the integrals would only add rounding.
const POINT: f64 = 1e-4;

impl PreIntegral {
    /// `None` for a 2D transfer function or a range that is not finite.
    pub fn new(cls: &Classifier, lo: f32, hi: f32) -> Option<Self> {
        let (scale, entries) = tabulate(cls, lo, hi, |v| {
            let o = cls.optical(v, 0.0);
            [o.kappa, o.color[0], o.color[1], o.color[2]]
        })?;
        let opaque = counts(&entries);
        let seen = seen_intervals(&entries);
        let density: Vec<[f64; 4]> = entries
            .iter()
            .map(|&[k, r, g, b]| {
                let k = f64::from(k);
                [k, k * f64::from(r), k * f64::from(g), k * f64::from(b)]
            })
            .collect();
        // (the trapezoid of each lerped interval: exact for κ, and for κ·c as lerped)
        let mut integral = Vec::with_capacity(density.len());
        let mut sum = [0.0f64; 4];
        integral.push(sum);
        for w in density.windows(2) {
            for ch in 0..4 {
                sum[ch] += 0.5 * (w[0][ch] + w[1][ch]);
            }
            integral.push(sum);
        }
        // (the entry past the last, for the lerp there: a copy, so constant beyond)
        let mut density = density;
        density.push(density[density.len() - 1]);
        integral.push(sum);
        Some(PreIntegral { lo, scale, density, integral, opaque, seen })
    }

    /// Whether every value in `[lo, hi]` has κ = 0 in the table, so that every segment
    /// between two of them is transparent: what skipping asks.
    pub fn is_transparent(&self, lo: f32, hi: f32) -> bool {
        none_between(&self.opaque, self.lo, self.scale, lo, hi)
    }

    /// Whether the segment from `vf` to `vb` (neither NaN) surely sees nothing, by a few
    /// comparisons: no value between them lies where κ can be above 0. False where it cannot
    /// tell cheaply; [`segment`](Self::segment) then says.
    #[inline(always)]
    pub fn clear(&self, vf: f32, vb: f32) -> bool {
        let Some(seen) = &self.seen else { return false };
        let (lo, hi) = if vf < vb { (vf, vb) } else { (vb, vf) };
        let (lo, hi) = ((lo - self.lo) * self.scale, (hi - self.lo) * self.scale);
        seen.iter().all(|&(a, b)| hi <= a || lo >= b)
    }

    /// Bytes the table holds.
    pub fn nbytes(&self) -> usize {
        (self.density.len() + self.integral.len()) * 32 + self.opaque.len() * 4
    }

    /// Table position of `v`, clamped to the table, as the entry at or below it and the
    /// fraction of the way to the next.
    #[inline(always)]
    fn split(&self, v: f32) -> (usize, f64) {
        // (the arrays carry one entry past the last, its copy: no bound to test for i + 1)
        let last = (self.density.len() - 2) as f64;
        let x = ((f64::from(v) - f64::from(self.lo)) * f64::from(self.scale)).clamp(0.0, last);
        let i = x as usize;
        (i, x - i as f64)
    }

    /// Channel `ch`'s density at entry `i` and fraction `u` (lerped).
    #[inline(always)]
    fn density_at(&self, (i, u): (usize, f64), ch: usize) -> f64 {
        let (a, b) = (self.density[i][ch], self.density[i + 1][ch]);
        a + u * (b - a)
    }

    /// Channel `ch`'s integral from entry 0 to entry `i` and fraction `u`: the entry's, plus
    /// the lerp's area.
    #[inline(always)]
    fn integral_at(&self, (i, u): (usize, f64), ch: usize) -> f64 {
        let (a, b) = (self.density[i][ch], self.density[i + 1][ch]);
        self.integral[i][ch] + u * (a + 0.5 * u * (b - a))
    }

    /// The segment from value `vf` to `vb` (neither NaN) as one medium: its mean κ and the
    /// κ-weighted mean colour (κ = 0 where it holds nothing to see).
    #[inline(always)]
    pub fn segment(&self, vf: f32, vb: f32) -> Optical {
        let (f, b) = (self.split(vf), self.split(vb));
        let dx = (b.0 as f64 - f.0 as f64) + (b.1 - f.1);
        if dx.abs() < POINT {
            let mid = self.split(0.5 * (vf + vb));
            return self.optical(std::array::from_fn(|ch| self.density_at(mid, ch)));
        }
        // (κ first: a segment that sees nothing needs no colour)
        let r = 1.0 / dx;
        let k = (self.integral_at(b, 0) - self.integral_at(f, 0)) * r;
        if !(k > 0.0) {
            return Optical::default();
        }
        let mut d = [k; 4];
        for (ch, x) in d.iter_mut().enumerate().skip(1) {
            *x = (self.integral_at(b, ch) - self.integral_at(f, ch)) * r;
        }
        self.optical(d)
    }

    /// κ and colour from the mean densities of κ and κ·c.
    #[inline(always)]
    fn optical(&self, d: [f64; 4]) -> Optical {
        if !(d[0] > 0.0) {
            return Optical::default();
        }
        let r = 1.0 / d[0];
        let c = |ch: usize| ((d[ch] * r) as f32).clamp(0.0, 1.0);
        Optical { kappa: d[0] as f32, color: [c(1), c(2), c(3)] }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::classify::TransferFunction;

    fn step_tf(at: f32, alpha: f32) -> Classifier {
        let tf = TransferFunction::new(
            vec![(0.0, [1.0, 0.5, 0.25]), (100.0, [1.0, 0.5, 0.25])],
            vec![(0.0, 0.0), (at, 0.0), (at, alpha), (100.0, alpha)],
        )
        .unwrap();
        Classifier::new(vec![tf], 1.0).unwrap()
    }

    /// A segment across a step of the transfer function has the mean κ of its part above the
    /// step, in either direction, and one value gives that value's κ.
    #[test]
    fn a_segment_across_a_step_has_the_mean_extinction() {
        let cls = step_tf(40.0, 0.5);
        let k1 = -(0.5f64).ln();
        let t = PreIntegral::new(&cls, 0.0, 100.0).unwrap();
        // (the step is a ramp over one entry, 100/4095 wide: the integral is off by half of it)
        let tol = 0.6 * 100.0 / 4095.0 * k1;
        for (vf, vb) in [(20.0f32, 60.0f32), (60.0, 20.0), (39.0, 41.0), (10.0, 90.0)] {
            let above = (vf.max(vb) - 40.0).max(0.0) as f64;
            let want = k1 * above / (vf - vb).abs() as f64;
            let got = t.segment(vf, vb);
            assert!(
                (got.kappa as f64 - want).abs() < tol / (vf - vb).abs() as f64 + 1e-6,
                "{vf}→{vb}: {got:?} vs {want}"
            );
            assert_eq!(got.color, [1.0, 0.5, 0.25]);
        }
        assert!((t.segment(70.0, 70.0).kappa as f64 - k1).abs() < 1e-6);
        assert_eq!(t.segment(10.0, 30.0).kappa, 0.0);
        assert!(t.is_transparent(0.0, 39.9) && !t.is_transparent(0.0, 40.1));
        assert!(t.clear(10.0, 39.9) && t.clear(39.9, 10.0) && !t.clear(39.9, 40.1) && !t.clear(80.0, 90.0));
    }

    /// The colour is the κ-weighted mean of the colours the segment passes.
    #[test]
    fn the_colour_is_the_extinction_weighted_mean() {
        let tf = TransferFunction::new(
            vec![
                (0.0, [1.0, 0.0, 0.0]),
                (50.0, [1.0, 0.0, 0.0]),
                (50.0, [0.0, 0.0, 1.0]),
                (100.0, [0.0, 0.0, 1.0]),
            ],
            vec![(0.0, 0.3), (50.0, 0.3), (50.0, 0.6), (100.0, 0.6)],
        )
        .unwrap();
        let cls = Classifier::new(vec![tf], 1.0).unwrap();
        let t = PreIntegral::new(&cls, 0.0, 100.0).unwrap();
        let (k1, k2) = (-(0.7f64).ln(), -(0.4f64).ln());
        let o = t.segment(25.0, 75.0);
        let red = k1 / (k1 + k2);
        assert!(
            (o.color[0] as f64 - red).abs() < 2e-3 && (o.color[2] as f64 - (1.0 - red)).abs() < 2e-3,
            "{o:?}"
        );
        assert!((o.kappa as f64 - 0.5 * (k1 + k2)).abs() < 2e-3, "{o:?}");
    }
}
