//! Piecewise-linear colour and opacity curves over data values.

use crate::error::{invalid, Result};

/// A 1D transfer function. Control points sit at data values (HU, say), anywhere; between them
/// colour and opacity are linear, beyond the ends they are constant.
#[derive(Debug, Clone, PartialEq)]
pub struct TransferFunction {
    color: Vec<(f32, [f32; 3])>,
    opacity: Vec<(f32, f32)>,
}

fn check_sorted(name: &str, xs: impl Iterator<Item = f32>) -> Result<()> {
    let mut prev = f32::NEG_INFINITY;
    for (i, x) in xs.enumerate() {
        if !x.is_finite() {
            return invalid(format!("{name} control point {i} has a non-finite value {x}"));
        }
        if x < prev {
            return invalid(format!(
                "{name} control points must be in increasing order of value: point {i} ({x}) \
                 comes after {prev}"
            ));
        }
        prev = x;
    }
    Ok(())
}

fn check_unit_range(name: &str, i: usize, x: f32) -> Result<()> {
    if !(0.0..=1.0).contains(&x) {
        return invalid(format!("{name} control point {i} has {x}, outside [0, 1]"));
    }
    Ok(())
}

impl TransferFunction {
    pub fn new(color: Vec<(f32, [f32; 3])>, opacity: Vec<(f32, f32)>) -> Result<Self> {
        if color.is_empty() {
            return invalid("a transfer function needs at least one colour control point");
        }
        if opacity.is_empty() {
            return invalid("a transfer function needs at least one opacity control point");
        }
        check_sorted("colour", color.iter().map(|c| c.0))?;
        check_sorted("opacity", opacity.iter().map(|o| o.0))?;
        for (i, (_, rgb)) in color.iter().enumerate() {
            for &x in rgb {
                check_unit_range("colour", i, x)?;
            }
        }
        for (i, &(_, a)) in opacity.iter().enumerate() {
            check_unit_range("opacity", i, a)?;
        }
        Ok(TransferFunction { color, opacity })
    }

    /// Grey ramp with opacity from 0 to `max_alpha` over `[lo, hi]`.
    pub fn ramp(lo: f32, hi: f32, max_alpha: f32) -> Result<Self> {
        Self::new(vec![(lo, [0.0; 3]), (hi, [1.0; 3])], vec![(lo, 0.0), (hi, max_alpha)])
    }

    pub fn color_points(&self) -> &[(f32, [f32; 3])] {
        &self.color
    }

    pub fn opacity_points(&self) -> &[(f32, f32)] {
        &self.opacity
    }

    #[inline]
    pub fn opacity(&self, v: f32) -> f32 {
        let p = &self.opacity;
        if v.is_nan() {
            return 0.0;
        }
        if v < p[0].0 {
            return p[0].1;
        }
        let last = p[p.len() - 1];
        if v >= last.0 {
            return last.1;
        }
        // Search on the values only.
        let hi = p.partition_point(|&(x, _)| x <= v);
        let (x0, a0) = p[hi - 1];
        let (x1, a1) = p[hi];
        let span = x1 - x0;
        let t = if span > 0.0 { (v - x0) / span } else { 1.0 };
        a0 + t * (a1 - a0)
    }

    #[inline]
    pub fn color(&self, v: f32) -> [f32; 3] {
        let p = &self.color;
        if v.is_nan() || v < p[0].0 {
            return p[0].1;
        }
        let last = p[p.len() - 1];
        if v >= last.0 {
            return last.1;
        }
        let xs_hi = p.partition_point(|&(x, _)| x <= v);
        let (x0, c0) = p[xs_hi - 1];
        let (x1, c1) = p[xs_hi];
        let span = x1 - x0;
        let t = if span > 0.0 { (v - x0) / span } else { 1.0 };
        [c0[0] + t * (c1[0] - c0[0]), c0[1] + t * (c1[1] - c0[1]), c0[2] + t * (c1[2] - c0[2])]
    }

    /// The largest opacity over `[lo, hi]`: the opacity curve is piecewise linear, so it is
    /// the larger end value or a control point in between.
    pub fn max_opacity(&self, lo: f32, hi: f32) -> f32 {
        let mut m = self.opacity(lo).max(self.opacity(hi));
        for &(x, a) in &self.opacity {
            if x > lo && x < hi {
                m = m.max(a);
            }
        }
        m
    }
}
