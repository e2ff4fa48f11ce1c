//! Deterministic per-pixel random numbers: a hash of (seed, pixel) and, for a path tracer,
//! (path, draw), never a shared generator, so the image does not depend on which thread
//! rendered which pixel.

/// SplitMix64's finaliser: a strong 64-bit mix.
#[inline]
pub fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Pixel (x, y)'s hash under `seed`: the key of its random numbers.
#[inline]
pub fn pixel_key(seed: u64, x: usize, y: usize) -> u64 {
    mix64(seed ^ mix64(((y as u64) << 32) | x as u64))
}

/// A number in (0, 1] for pixel (x, y) under `seed`.
#[inline]
pub fn pixel_jitter(seed: u64, x: usize, y: usize) -> f32 {
    let h = pixel_key(seed, x, y);
    // 24 random bits → (0, 1]
    (((h >> 40) as u32 + 1) as f32) * (1.0 / 16_777_216.0)
}

/// Uniform numbers in [0, 1) from a hash of a key and a counter: path `i` of a pixel draws
/// from its own stream, so a render of paths `a..b` and one of `b..c` average to the render
/// of `a..c`.
pub struct PathRng {
    key: u64,
    n: u64,
}

impl PathRng {
    /// The stream of path `i` of the pixel whose key is `pixel`.
    pub fn new(pixel: u64, i: u64) -> Self {
        PathRng { key: mix64(pixel ^ mix64(0x5bd1_e995 ^ i)), n: 0 }
    }

    #[inline]
    pub fn uniform(&mut self) -> f32 {
        self.n += 1;
        let h = mix64(self.key ^ mix64(self.n));
        ((h >> 40) as f32) * (1.0 / 16_777_216.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jitter_is_in_range_and_uniform_enough() {
        let mut sum = 0.0f64;
        let n = 10_000;
        for i in 0..n {
            let j = pixel_jitter(7, i % 100, i / 100);
            assert!(j > 0.0 && j <= 1.0);
            sum += j as f64;
        }
        assert!((sum / n as f64 - 0.5).abs() < 0.02);
        // each pixel and each seed its own value: neighbours and seeds decorrelated
        assert_ne!(pixel_jitter(1, 3, 4), pixel_jitter(2, 3, 4));
        assert_ne!(pixel_jitter(1, 3, 4), pixel_jitter(1, 4, 4));
        assert_ne!(pixel_jitter(1, 3, 4), pixel_jitter(1, 3, 5));
        // ten bins of 1000 expected each: a hash that clumped would leave some far off
        let mut bins = [0usize; 10];
        for i in 0..n {
            let j = pixel_jitter(3, i % 100, i / 100);
            bins[((j * 10.0) as usize).min(9)] += 1;
        }
        assert!(bins.iter().all(|&b| (850..=1150).contains(&b)), "{bins:?}");
    }
}
