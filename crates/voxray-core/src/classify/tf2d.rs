//! A 2D transfer function over data value × gradient magnitude (Kniss et al. 2002), which
//! separates boundaries (high gradient) from homogeneous material of the same value.

use crate::error::{invalid, Result};

/// An RGBA table of `nv` values × `ng` gradient magnitudes, looked up bilinearly and clamped
/// at the edges. Row `g` (gradient) and column `v` (value): `table[(g * nv + v) * 4 + c]`.
#[derive(Debug, Clone, PartialEq)]
pub struct TransferFunction2D {
    table: Vec<[f32; 4]>,
    nv: usize,
    ng: usize,
    value_range: (f32, f32),
    grad_range: (f32, f32),
    /// Per value column: whether any gradient row has an opacity above zero.
    seen: Vec<bool>,
}

impl TransferFunction2D {
    pub fn new(
        table: Vec<[f32; 4]>,
        nv: usize,
        ng: usize,
        value_range: (f32, f32),
        grad_range: (f32, f32),
    ) -> Result<Self> {
        if nv < 1 || ng < 1 || table.len() != nv * ng {
            return invalid(format!(
                "a 2D transfer function table of {nv}×{ng} needs {} entries, got {}",
                nv * ng,
                table.len()
            ));
        }
        for (name, (lo, hi)) in [("value_range", value_range), ("gradient_range", grad_range)] {
            if !(lo.is_finite() && hi.is_finite() && hi > lo) {
                return invalid(format!("{name} must be finite and increasing, got ({lo}, {hi})"));
            }
        }
        if let Some(i) = table.iter().position(|e| e.iter().any(|x| !(0.0..=1.0).contains(x))) {
            return invalid(format!("2D transfer function entry {i} has a value outside [0, 1]"));
        }
        let seen = (0..nv).map(|v| (0..ng).any(|g| table[g * nv + v][3] > 0.0)).collect();
        Ok(TransferFunction2D { table, nv, ng, value_range, grad_range, seen })
    }

    #[inline]
    fn coord(x: f32, (lo, hi): (f32, f32), n: usize) -> (usize, usize, f32) {
        if n == 1 {
            return (0, 0, 0.0);
        }
        let t = ((x - lo) / (hi - lo)).clamp(0.0, 1.0) * (n - 1) as f32;
        let i = (t as usize).min(n - 2); // t ≥ 0: truncation is floor
        (i, i + 1, t - i as f32)
    }

    #[inline]
    pub fn lookup(&self, value: f32, grad: f32) -> [f32; 4] {
        if value.is_nan() {
            return [0.0; 4];
        }
        let (v0, v1, tv) = Self::coord(value, self.value_range, self.nv);
        let (g0, g1, tg) = Self::coord(if grad.is_nan() { 0.0 } else { grad }, self.grad_range, self.ng);
        let e = |g: usize, v: usize| self.table[g * self.nv + v];
        let mut out = [0.0f32; 4];
        for (c, o) in out.iter_mut().enumerate() {
            let a = e(g0, v0)[c] + tv * (e(g0, v1)[c] - e(g0, v0)[c]);
            let b = e(g1, v0)[c] + tv * (e(g1, v1)[c] - e(g1, v0)[c]);
            *o = a + tg * (b - a);
        }
        out
    }

    /// Whether some gradient magnitude gives `value` an opacity above zero: false where both
    /// columns its lookup reads are transparent in every row (then every lookup of it gives
    /// exactly 0), or for NaN. A table lookup, not a search: what DVR asks of each sample
    /// before it takes the sample's gradient.
    #[inline]
    pub fn may_see(&self, value: f32) -> bool {
        if value.is_nan() {
            return false;
        }
        let (v0, v1, _) = Self::coord(value, self.value_range, self.nv);
        self.seen[v0] || self.seen[v1]
    }

    /// Whether every gradient magnitude gives zero opacity for values in `[lo, hi]`.
    pub fn is_transparent(&self, lo: f32, hi: f32) -> bool {
        let (a, _, _) = Self::coord(lo, self.value_range, self.nv);
        let (_, b, _) = Self::coord(hi, self.value_range, self.nv);
        (0..self.ng).all(|g| (a..=b.max(a)).all(|v| self.table[g * self.nv + v][3] <= 0.0))
    }
}
