//! A transfer function tabulated for one render: the ray caster's inner loop reads two table
//! entries instead of searching control points and taking a logarithm and an exponential.

use rayon::prelude::*;

use super::{Classifier, Optical};

/// Entries across the volume's value range. 4096 entries put adjacent entries 0.7 HU apart on
/// a CT (range ≈ 2800 HU); linear interpolation between them differs from the exact curve by
/// at most a quarter of an entry's worth of slope at a control point, about 3·10⁻⁴ in opacity
/// for the CT presets.
pub const TABLE_SIZE: usize = 4096;

/// κ and colour, and the opacity and premultiplied colour of one full step, sampled at
/// `TABLE_SIZE` values evenly over `[lo, hi]` (constant beyond: a transfer function is
/// constant beyond its end points, and the volume has no values there anyway).
#[derive(Debug, Clone)]
pub struct OpticalTable {
    lo: f32,
    scale: f32,
    /// κ (per mm), r, g, b.
    optical: Vec<[f32; 4]>,
    /// α = 1 − e^(−κΔs) for the render's step Δs, and α·r, α·g, α·b.
    step: Vec<[f32; 4]>,
    /// `opaque[i]`: how many of the entries before `i` have κ > 0.
    opaque: Vec<u32>,
    /// The greatest κ of each block of [`BLOCK`] entries (majorants for delta tracking).
    block_max: Vec<f32>,
    /// Open intervals of table position `x = (v − lo)·scale` outside which a full step's
    /// opacity is exactly 0 (a lerp between two entries of α = 0), where there are at most
    /// [`SEEN`] of them (`None`: more; `step8` then always reads the table).
    seen: Option<Vec<(f32, f32)>>,
    /// Whether `step8` may use AVX2 (detected once, not per batch).
    avx2: bool,
}

/// Entries a block of [`OpticalTable::max_kappa`]'s maxima covers.
const BLOCK: usize = 64;

/// Most intervals of visible values that [`OpticalTable::step8`] tests before it reads the table.
const SEEN: usize = 4;

/// `f` at [`TABLE_SIZE`] values evenly over `[lo, hi]` (one value where `hi ≤ lo`), in
/// parallel (a frame waits for them), and the
/// reciprocal of their spacing; `None` for a 2D transfer function, which needs the gradient
/// magnitude too, or a range that is not finite.
pub(super) fn tabulate(
    cls: &Classifier,
    lo: f32,
    hi: f32,
    f: impl Fn(f32) -> [f32; 4] + Sync,
) -> Option<(f32, Vec<[f32; 4]>)> {
    if cls.needs_gradient() || !(lo.is_finite() && hi.is_finite()) {
        return None;
    }
    let n = if hi > lo { TABLE_SIZE } else { 1 };
    let h = if n > 1 { (hi as f64 - lo as f64) / (n - 1) as f64 } else { 1.0 };
    let entries =
        (0..n).into_par_iter().with_min_len(256).map(|i| f((lo as f64 + i as f64 * h) as f32)).collect();
    Some(((1.0 / h) as f32, entries))
}

/// Where a first channel (α) above zero can come out of `lerp`, in table positions: between
/// entries i and i + 1 for an entry i or i + 1 with α > 0, so within (i − 1, i + 1) of each
/// such entry, merged; `None` where there are more than `SEEN` such intervals.
pub(super) fn seen_intervals(entries: &[[f32; 4]]) -> Option<Vec<(f32, f32)>> {
    let mut seen: Vec<(f32, f32)> = Vec::new();
    for (i, e) in entries.iter().enumerate() {
        if e[0] > 0.0 {
            let (a, b) = (i as f32 - 1.0, i as f32 + 1.0);
            match seen.last_mut() {
                Some(last) if last.1 >= a => last.1 = b,
                _ => seen.push((a, b)),
            }
        }
    }
    (seen.len() <= SEEN).then_some(seen)
}

fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    return std::arch::is_x86_feature_detected!("avx2");
    #[cfg(not(target_arch = "x86_64"))]
    false
}

/// Per entry `i`, how many of the entries before it have a first channel (κ or α) above 0.
pub(super) fn counts(entries: &[[f32; 4]]) -> Vec<u32> {
    let mut opaque = Vec::with_capacity(entries.len() + 1);
    opaque.push(0);
    for e in entries {
        opaque.push(opaque[opaque.len() - 1] + u32::from(e[0] > 0.0));
    }
    opaque
}

/// Whether no entry that a lookup of a value in `[lo, hi]` reads (the two around each) has a
/// first channel above 0, from the table's [`counts`], its first value `lo0` and `scale`.
pub(super) fn none_between(opaque: &[u32], lo0: f32, scale: f32, lo: f32, hi: f32) -> bool {
    let last = opaque.len() - 2;
    let idx = |v: f32| ((v - lo0) * scale).clamp(0.0, last as f32);
    let i0 = (idx(lo) as usize).min(last);
    let i1 = (idx(hi).ceil() as usize).min(last);
    opaque[i1 + 1] == opaque[i0]
}

impl OpticalTable {
    /// Tabulates a classifier of 1D transfer functions over `[lo, hi]` for steps of `step` mm;
    /// `None` for a 2D transfer function, which needs the gradient magnitude too.
    pub fn new(cls: &Classifier, lo: f32, hi: f32, step: f32) -> Option<Self> {
        let (scale, optical) = tabulate(cls, lo, hi, |v| {
            let o = cls.optical(v, 0.0);
            [o.kappa, o.color[0], o.color[1], o.color[2]]
        })?;
        let step: Vec<[f32; 4]> = optical
            .par_iter()
            .with_min_len(256)
            .map(|&[k, r, g, b]| {
                let a = -(-k * step).exp_m1();
                [a, a * r, a * g, a * b]
            })
            .collect();
        let opaque = counts(&optical);
        let seen = seen_intervals(&step);
        let block_max = optical.chunks(BLOCK).map(|b| b.iter().fold(0.0f32, |m, e| m.max(e[0]))).collect();
        Some(OpticalTable { lo, scale, optical, step, opaque, block_max, seen, avx2: has_avx2() })
    }

    /// Whether every value in `[lo, hi]` looks up κ = 0: then so does every sample there.
    /// Empty-space skipping asks the table itself, so that skipping never changes a pixel.
    pub fn is_transparent(&self, lo: f32, hi: f32) -> bool {
        none_between(&self.opaque, self.lo, self.scale, lo, hi)
    }

    /// Bytes the table holds.
    pub fn nbytes(&self) -> usize {
        (self.optical.len() + self.step.len()) * 16 + (self.opaque.len() + self.block_max.len()) * 4
    }

    /// The greatest κ a look-up of any value in `[lo, hi]` can give: the largest of the entries
    /// those values lerp between (a majorant of the tabulated medium, for delta tracking).
    pub fn max_kappa(&self, lo: f32, hi: f32) -> f32 {
        let last = self.optical.len() - 1;
        let idx = |v: f32| ((v - self.lo) * self.scale).clamp(0.0, last as f32);
        let (i0, i1) = (idx(lo) as usize, (idx(hi).ceil() as usize).min(last));
        let mut m = 0.0f32;
        let mut i = i0;
        while i <= i1 {
            if i % BLOCK == 0 && i + BLOCK - 1 <= i1 {
                m = m.max(self.block_max[i / BLOCK]);
                i += BLOCK;
            } else {
                m = m.max(self.optical[i][0]);
                i += 1;
            }
        }
        m
    }

    #[inline(always)]
    fn lerp(t: &[[f32; 4]], x: f32) -> [f32; 4] {
        let last = t.len() - 1;
        let x = x.clamp(0.0, last as f32);
        let i = (x as usize).min(last.saturating_sub(1));
        let u = x - i as f32;
        let a = t[i];
        let b = t[(i + 1).min(last)];
        [
            a[0] + u * (b[0] - a[0]),
            a[1] + u * (b[1] - a[1]),
            a[2] + u * (b[2] - a[2]),
            a[3] + u * (b[3] - a[3]),
        ]
    }

    /// κ and colour at value `v` (not NaN).
    #[inline(always)]
    pub fn optical(&self, v: f32) -> Optical {
        let [kappa, r, g, b] = Self::lerp(&self.optical, (v - self.lo) * self.scale);
        Optical { kappa, color: [r, g, b] }
    }

    /// Opacity and premultiplied colour of one full step at value `v` (not NaN).
    #[inline(always)]
    pub fn step(&self, v: f32) -> [f32; 4] {
        Self::lerp(&self.step, (v - self.lo) * self.scale)
    }

    /// [`step`](Self::step) of eight values at once, laid out by channel: `[α, αr, αg, αb]`,
    /// each eight lanes; bit for bit `step(v[l])`, and all zero where `v[l]` is NaN. With AVX2
    /// where the CPU has it, and no table reads at all where no lane can see anything.
    #[inline]
    pub fn step8(&self, v: &[f32; 8]) -> [[f32; 8]; 4] {
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: AVX2 is present; every index is clamped into the table
            return unsafe { self.step8_avx2(v) };
        }
        by_lane(v, |x| self.step(x))
    }

    /// # Safety
    /// The CPU must have AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn step8_avx2(&self, v: &[f32; 8]) -> [[f32; 8]; 4] {
        lerp8_avx2(&self.step, self.lo, self.scale, self.seen.as_deref(), v)
    }
}

/// `lerp` of eight values at once (`(v − lo) · scale` into `entries`), laid out by channel;
/// bit for bit the scalar lerp, and all zero where a value is NaN, or for every lane where none
/// lies in one of the `seen` intervals (see [`seen_intervals`]).
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn lerp8_avx2(
    entries: &[[f32; 4]],
    lo: f32,
    scale: f32,
    seen: Option<&[(f32, f32)]>,
    v: &[f32; 8],
) -> [[f32; 8]; 4] {
    use std::arch::x86_64::*;
    let last = entries.len() - 1;
    let x = _mm256_loadu_ps(v.as_ptr());
    let valid = _mm256_cmp_ps::<_CMP_ORD_Q>(x, x);
    // exactly `lerp`: clamp, truncate, the same two products and sums (no fused ones)
    let x = _mm256_mul_ps(_mm256_sub_ps(x, _mm256_set1_ps(lo)), _mm256_set1_ps(scale));
    let x = _mm256_min_ps(_mm256_max_ps(x, _mm256_setzero_ps()), _mm256_set1_ps(last as f32));
    let i = _mm256_min_epi32(_mm256_cvttps_epi32(x), _mm256_set1_epi32(last.saturating_sub(1) as i32));
    let u = _mm256_sub_ps(x, _mm256_cvtepi32_ps(i));
    // Most batches see nothing: where no lane lies in an interval of values with
    // anything to see, both entries of every lane have α = 0, so every lerp gives +0
    // (and a NaN lane 0 anyway): skip all the table reads.
    if let Some(seen) = seen {
        let mut any = _mm256_setzero_ps();
        for &(a, b) in seen {
            let inside = _mm256_and_ps(
                _mm256_cmp_ps::<_CMP_GT_OQ>(x, _mm256_set1_ps(a)),
                _mm256_cmp_ps::<_CMP_LT_OQ>(x, _mm256_set1_ps(b)),
            );
            any = _mm256_or_ps(any, inside);
        }
        if _mm256_movemask_ps(_mm256_and_ps(any, valid)) == 0 {
            return [[0.0f32; 8]; 4];
        }
    }
    if last == 0 {
        // (one entry: both of a lerp's entries are that one)
        let e = entries[0];
        return std::array::from_fn(|c| std::array::from_fn(|l| if v[l].is_nan() { 0.0 } else { e[c] }));
    }
    // Each lane's two entries, i and i + 1 (i ≤ last − 1, so both are in the table),
    // lie side by side: eight plain 16-byte loads per entry and a 4 × 4 transpose in each
    // half of the registers give them by channel, instead of eight gathers (each a
    // microcoded load per lane on some CPUs).
    let mut ix = [0i32; 8];
    _mm256_storeu_si256(ix.as_mut_ptr() as *mut __m256i, i);
    let base = entries.as_ptr() as *const f32;
    // entry i + k of lanes l (low half) and l + 4 (high half)
    let row = |l: usize, k: usize| {
        _mm256_loadu2_m128(base.add((ix[l + 4] as usize + k) * 4), base.add((ix[l] as usize + k) * 4))
    };
    let by_channel = |k: usize| -> [__m256; 4] {
        let (r0, r1, r2, r3) = (row(0, k), row(1, k), row(2, k), row(3, k));
        let (t0, t1) = (_mm256_unpacklo_ps(r0, r1), _mm256_unpacklo_ps(r2, r3));
        let (t2, t3) = (_mm256_unpackhi_ps(r0, r1), _mm256_unpackhi_ps(r2, r3));
        [
            _mm256_shuffle_ps::<0x44>(t0, t1),
            _mm256_shuffle_ps::<0xEE>(t0, t1),
            _mm256_shuffle_ps::<0x44>(t2, t3),
            _mm256_shuffle_ps::<0xEE>(t2, t3),
        ]
    };
    let (ea, eb) = (by_channel(0), by_channel(1));
    let mut out = [[0.0f32; 8]; 4];
    for (c, o) in out.iter_mut().enumerate() {
        let (a, b) = (ea[c], eb[c]);
        let r = _mm256_and_ps(_mm256_add_ps(a, _mm256_mul_ps(u, _mm256_sub_ps(b, a))), valid);
        _mm256_storeu_ps(o.as_mut_ptr(), r);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::classify::TransferFunction;

    #[test]
    fn the_table_follows_the_exact_classification() {
        let skin = TransferFunction::new(
            vec![(-1024.0, [0.0; 3]), (-500.0, [0.93, 0.72, 0.6]), (0.0, [0.96, 0.8, 0.7])],
            vec![(-1024.0, 0.0), (-650.0, 0.0), (-400.0, 0.06), (-200.0, 0.0)],
        )
        .unwrap();
        let bone = TransferFunction::new(
            vec![(-1024.0, [0.0; 3]), (300.0, [0.88, 0.78, 0.6])],
            vec![(150.0, 0.0), (350.0, 0.35), (800.0, 0.75), (3071.0, 0.9)],
        )
        .unwrap();
        let cls = Classifier::new(vec![skin, bone], 1.0).unwrap();
        let t = OpticalTable::new(&cls, -1024.0, 1744.0, 0.5).unwrap();
        for i in 0..20000 {
            let v = -1100.0 + i as f32 * 0.15;
            let (a, b) = (cls.optical(v.clamp(-1024.0, 1744.0), 0.0), t.optical(v));
            // at a kink the chord between entries is off by up to a quarter entry of slope
            assert!((a.kappa - b.kappa).abs() < 2e-3 * a.kappa + 3e-4, "{v}: {a:?} {b:?}");
            let alpha = -(-a.kappa * 0.5).exp_m1();
            assert!((t.step(v)[0] - alpha).abs() < 5e-4, "{v}");
        }
        // transparency as the lookups see it
        assert!(t.is_transparent(-1024.0, -660.0) && t.is_transparent(-150.0, 140.0));
        assert!(!t.is_transparent(-1024.0, -600.0) && !t.is_transparent(140.0, 151.0));
        for i in 0..2000 {
            let (lo, hi) = (-1100.0 + i as f32 * 1.3, -1100.0 + i as f32 * 1.3 + 7.0);
            if t.is_transparent(lo, hi) {
                assert!((0..=70).all(|j| t.optical(lo + j as f32 * 0.1).kappa == 0.0), "{lo}..{hi}");
            }
        }
        // eight at a time, bit for bit (NaN lanes zero)
        for i in 0..3000 {
            let mut v = [0.0f32; 8];
            for (l, x) in v.iter_mut().enumerate() {
                *x = -1200.0 + (i * 8 + l) as f32 * 0.137;
            }
            if i % 7 == 0 {
                v[i % 8] = f32::NAN;
            }
            let e = t.step8(&v);
            for l in 0..8 {
                let want = if v[l].is_nan() { [0.0; 4] } else { t.step(v[l]) };
                for c in 0..4 {
                    assert_eq!(e[c][l].to_bits(), want[c].to_bits(), "{} lane {l} channel {c}", v[l]);
                }
            }
        }
        // a constant classification is exact
        let c = Classifier::new(vec![TransferFunction::ramp(0.0, 0.0, 0.3).unwrap()], 1.0).unwrap();
        let t = OpticalTable::new(&c, 5.0, 9.0, 0.25).unwrap();
        assert_eq!(t.step(7.3)[0], -(-c.optical(7.3, 0.0).kappa * 0.25).exp_m1());
        assert_eq!(t.step8(&[7.3; 8])[0], [t.step(7.3)[0]; 8]);
        // a one-entry table (a constant volume) too
        let t = OpticalTable::new(&c, 5.0, 5.0, 0.25).unwrap();
        assert_eq!(t.step8(&[5.0, 1.0, 9.0, 5.0, 5.0, 5.0, 5.0, 5.0])[1], [t.step(5.0)[1]; 8]);
        // tables with nothing to see, with as many visible intervals as `step8` tests before
        // its table reads, and with more: bit for bit too
        for spikes in [0usize, SEEN, SEEN + 3] {
            let mut o = vec![(0.0f32, 0.0f32)];
            for k in 0..spikes {
                let x = 10.0 + 20.0 * k as f32;
                o.extend([(x, 0.0), (x + 0.5, 0.4), (x + 1.0, 0.0)]);
            }
            o.push((200.0, 0.0));
            let tf = TransferFunction::new(vec![(0.0, [0.2, 0.5, 0.9])], o).unwrap();
            let t = OpticalTable::new(&Classifier::new(vec![tf], 1.0).unwrap(), 0.0, 200.0, 0.5).unwrap();
            assert_eq!(t.seen.as_ref().map(|s| s.len()), (spikes <= SEEN).then_some(spikes));
            for i in 0..4000 {
                let v: [f32; 8] = std::array::from_fn(|l| -3.0 + (i * 8 + l) as f32 * 0.0067);
                let e = t.step8(&v);
                for l in 0..8 {
                    let want = t.step(v[l]);
                    for c in 0..4 {
                        assert_eq!(e[c][l].to_bits(), want[c].to_bits(), "{spikes}: {} channel {c}", v[l]);
                    }
                }
            }
        }
    }
}

/// A classifier's opacity (per its unit distance) and colour, tabulated like
/// [`OpticalTable`] at `TABLE_SIZE` values over `[lo, hi]`: what pre-classification asks of
/// every tap of every sample's stencil (eight for trilinear), which evaluated the transfer
/// functions' control points, and for several of them a logarithm and an exponential, at
/// each. Linear between entries: within about
/// 3·10⁻⁴ in opacity of the exact curve for the CT presets, as the post-classification table.
#[derive(Debug, Clone)]
pub struct PreTable {
    lo: f32,
    scale: f32,
    /// α (per unit distance), r, g, b.
    entries: Vec<[f32; 4]>,
    /// `opaque[i]`: how many of the entries before `i` have α > 0.
    opaque: Vec<u32>,
    /// Where α > 0 can come out (see `seen_intervals`), and whether the CPU has AVX2.
    seen: Option<Vec<(f32, f32)>>,
    avx2: bool,
}

impl PreTable {
    /// `None` for a 2D transfer function or a range that is not finite.
    pub fn new(cls: &Classifier, lo: f32, hi: f32) -> Option<Self> {
        let (scale, entries) = tabulate(cls, lo, hi, |v| {
            let (a, c) = cls.alpha_color(v, 0.0);
            [a, c[0], c[1], c[2]]
        })?;
        let opaque = counts(&entries);
        let seen = seen_intervals(&entries);
        Some(PreTable { lo, scale, entries, opaque, seen, avx2: has_avx2() })
    }

    /// Whether every value in `[lo, hi]` looks up α = 0, so that every tap there, and every
    /// sample interpolated from such taps, is transparent: what skipping asks under
    /// pre-classification (of the table, not the transfer functions: a lerp next to an
    /// entry of α > 0 is above zero where the curve is not yet).
    pub fn is_transparent(&self, lo: f32, hi: f32) -> bool {
        none_between(&self.opaque, self.lo, self.scale, lo, hi)
    }

    /// Opacity and colour at value `v` (not NaN).
    #[inline(always)]
    pub fn alpha_color(&self, v: f32) -> (f32, [f32; 3]) {
        let [a, r, g, b] = OpticalTable::lerp(&self.entries, (v - self.lo) * self.scale);
        (a, [r, g, b])
    }

    /// [`alpha_color`](Self::alpha_color) of eight values, by channel `[α, r, g, b]`, bit for
    /// bit, and all zero where a value is NaN.
    #[inline]
    pub fn alpha_color8(&self, v: &[f32; 8]) -> [[f32; 8]; 4] {
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: AVX2 is present; every index is clamped into the table
            return unsafe { self.alpha_color8_avx2(v) };
        }
        by_lane(v, |x| {
            let (a, c) = self.alpha_color(x);
            [a, c[0], c[1], c[2]]
        })
    }

    /// # Safety
    /// The CPU must have AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn alpha_color8_avx2(&self, v: &[f32; 8]) -> [[f32; 8]; 4] {
        lerp8_avx2(&self.entries, self.lo, self.scale, self.seen.as_deref(), v)
    }

    /// Bytes the table holds.
    pub fn nbytes(&self) -> usize {
        self.entries.len() * 16 + self.opaque.len() * 4
    }
}

/// The eight-lane lookups without AVX2: `f` of each lane's value laid out by channel, all
/// zero where the value is NaN.
fn by_lane(v: &[f32; 8], f: impl Fn(f32) -> [f32; 4]) -> [[f32; 8]; 4] {
    let mut out = [[0.0f32; 8]; 4];
    for (l, &x) in v.iter().enumerate() {
        if !x.is_nan() {
            let e = f(x);
            for c in 0..4 {
                out[c][l] = e[c];
            }
        }
    }
    out
}
