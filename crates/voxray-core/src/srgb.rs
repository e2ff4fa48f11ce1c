//! Linear light to 8-bit sRGB (IEC 61966-2-1), exactly as the curve computed in f64 and
//! rounded half to even, at the cost of one table look-up and one comparison a value.
//!
//! Why a table: the curve's `powf` costs about 20 ns, a third of a 512² frame's time when
//! every pixel pays it. The f32 inputs in [0, 1) fall into buckets by their top 16 bits
//! (exponent and 7 mantissa bits); within a bucket the curve rises by less than one output
//! level (at most 0.88, near 1), so a bucket holds its first output and the first input whose
//! output is one higher.

use std::sync::OnceLock;

use rayon::prelude::*;

const SHIFT: u32 = 16;
const ONE: u32 = 0x3f80_0000; // 1.0f32

/// The curve itself, in f64: the reference the table reproduces.
pub fn srgb8_exact(x: f32) -> u8 {
    if !(x > 0.0) {
        return 0; // (negative, zero and NaN)
    }
    let x = (x as f64).min(1.0);
    let v = if x <= 0.003_130_8 { 12.92 * x } else { 1.055 * x.powf(1.0 / 2.4) - 0.055 };
    (v * 255.0).round_ties_even().clamp(0.0, 255.0) as u8
}

struct Bucket {
    base: u8,
    /// the bits of the first input of the bucket whose output is `base + 1` (u32::MAX: none)
    step: u32,
}

fn table() -> &'static [Bucket] {
    static TABLE: OnceLock<Vec<Bucket>> = OnceLock::new();
    TABLE.get_or_init(|| {
        (0..(ONE >> SHIFT))
            .map(|b| {
                let lo = b << SHIFT;
                let hi = lo + (1 << SHIFT) - 1;
                let base = srgb8_exact(f32::from_bits(lo));
                let top = srgb8_exact(f32::from_bits(hi));
                debug_assert!(top - base <= 1, "a bucket spans two steps");
                let step = if top == base {
                    u32::MAX
                } else {
                    let (mut a, mut z) = (lo, hi); // output(a) = base, output(z) = base + 1
                    while z - a > 1 {
                        let m = a + (z - a) / 2;
                        if srgb8_exact(f32::from_bits(m)) > base {
                            z = m
                        } else {
                            a = m
                        }
                    }
                    z
                };
                Bucket { base, step }
            })
            .collect()
    })
}

/// One value: 0 for NaN and below 0, 255 from 1 up.
#[inline]
pub fn srgb8(x: f32) -> u8 {
    if !(x > 0.0) {
        return 0;
    }
    let bits = x.to_bits();
    if bits >= ONE {
        return 255;
    }
    let b = &table()[(bits >> SHIFT) as usize];
    b.base + (bits >= b.step) as u8
}

/// `channels`-interleaved linear pixels (3 or 4; a fourth is dropped: the renders' RGB is
/// already composited over the background) → packed sRGB RGB, in parallel by rows of `width`.
pub fn to_srgb8(pixels: &[f32], channels: usize, width: usize, out: &mut [u8]) {
    assert!(channels == 3 || channels == 4, "3 or 4 channels");
    assert_eq!(pixels.len() / channels * 3, out.len(), "one RGB triple per pixel");
    table(); // (built once, before the threads read it)
    let row = |(o, p): (&mut [u8], &[f32])| {
        for (o, p) in o.chunks_exact_mut(3).zip(p.chunks_exact(channels)) {
            o[0] = srgb8(p[0]);
            o[1] = srgb8(p[1]);
            o[2] = srgb8(p[2]);
        }
    };
    let (row_out, row_in) = ((width * 3).max(1), (width * channels).max(1));
    // (a small image on this thread: a viewer converts its coarse frames while the pool
    // renders the next one, and would wait for it)
    if out.len() < 3 << 18 {
        out.chunks_mut(row_out).zip(pixels.chunks(row_in)).for_each(row);
    } else {
        out.par_chunks_mut(row_out).zip(pixels.par_chunks(row_in)).for_each(row);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_is_the_curve() {
        // every bucket's edges and steps, a ulp either side, and a spread of other values
        let mut xs: Vec<u32> = Vec::new();
        for (b, bucket) in table().iter().enumerate() {
            let lo = (b as u32) << SHIFT;
            xs.extend([lo, lo + 1, lo + (1 << SHIFT) - 1]);
            if bucket.step != u32::MAX {
                xs.extend([bucket.step - 1, bucket.step, bucket.step + 1]);
            }
        }
        let mut h = 0x9e37_79b9u32;
        for _ in 0..200_000 {
            h ^= h << 13;
            h ^= h >> 17;
            h ^= h << 5;
            xs.push(h % ONE);
        }
        for bits in xs {
            let x = f32::from_bits(bits);
            assert_eq!(srgb8(x), srgb8_exact(x), "x = {x:e}");
        }
    }

    #[test]
    fn the_ends_and_the_odd_values() {
        for (x, want) in
            [(0.0, 0), (-0.0, 0), (-1.0, 0), (f32::NAN, 0), (1.0, 255), (7.5, 255), (f32::INFINITY, 255)]
        {
            assert_eq!(srgb8(x), want, "{x}");
        }
        // the curve's own value at 0.5: 0.7354 of 255 = 187.5… → 188
        assert_eq!(srgb8(0.5), 188);
        assert_eq!(srgb8(0.0031308), (12.92f64 * 0.0031308f32 as f64 * 255.0).round_ties_even() as u8);
    }

    #[test]
    fn images_convert_row_by_row() {
        let px = [0.0f32, 0.5, 1.0, 0.3, 0.2, 0.1, 0.0, 1.0];
        let mut out = [0u8; 6];
        to_srgb8(&px, 4, 2, &mut out);
        assert_eq!(out, [0, 188, 255, srgb8(0.2), srgb8(0.1), 0]);
    }
}
