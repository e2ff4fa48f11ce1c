//! A precomputed gradient stored compactly: 6 bytes per voxel.
//!
//! The direction is octahedrally encoded in two i16 (Meyer et al. 2010; worst-case angular
//! error about 0.005°) and the magnitude is a bfloat16 (8 bits of mantissa: 0.4 % relative
//! error), so a 512² × 150 int16 CT (75 MiB) gets a 225 MiB gradient cache instead of the
//! 450 MiB a float32 vector field would take. Between voxels the decoded vectors are
//! interpolated trilinearly.

use rayon::prelude::*;

use super::{voxel_gradient, GradientFrame, GradientScheme};
use crate::volume::{Volume, Voxel};

/// Bytes the cache takes per voxel.
pub const GRADIENT_CACHE_BYTES_PER_VOXEL: usize = 6;

#[derive(Debug, Clone)]
pub struct GradientCache {
    n: [usize; 3],
    dir: Vec<[i16; 2]>,
    mag: Vec<u16>,
}

#[inline]
fn sign(x: f32) -> f32 {
    if x < 0.0 {
        -1.0
    } else {
        1.0
    }
}

/// Unit vector → octahedral coordinates in [−1, 1]², quantised to i16.
pub(crate) fn encode_dir(v: [f32; 3]) -> [i16; 2] {
    let l1 = v[0].abs() + v[1].abs() + v[2].abs();
    if !(l1 > 0.0) {
        return [0, 0];
    }
    let (mut u, mut w) = (v[0] / l1, v[1] / l1);
    if v[2] < 0.0 {
        let (a, b) = ((1.0 - w.abs()) * sign(u), (1.0 - u.abs()) * sign(w));
        u = a;
        w = b;
    }
    [(u * 32767.0).round() as i16, (w * 32767.0).round() as i16]
}

pub(crate) fn decode_dir(e: [i16; 2]) -> [f32; 3] {
    let (mut u, mut w) = (e[0] as f32 / 32767.0, e[1] as f32 / 32767.0);
    let z = 1.0 - u.abs() - w.abs();
    if z < 0.0 {
        let (a, b) = ((1.0 - w.abs()) * sign(u), (1.0 - u.abs()) * sign(w));
        u = a;
        w = b;
    }
    let l = (u * u + w * w + z * z).sqrt();
    [u / l, w / l, z / l]
}

/// f32 → bfloat16, rounding to nearest.
pub(crate) fn encode_mag(m: f32) -> u16 {
    let b = m.max(0.0).to_bits();
    ((b + 0x7FFF + ((b >> 16) & 1)) >> 16) as u16
}

pub(crate) fn decode_mag(h: u16) -> f32 {
    f32::from_bits((h as u32) << 16)
}

impl GradientCache {
    pub fn build<T: Voxel>(volume: &Volume<'_, T>, scheme: GradientScheme) -> Self {
        let n = volume.dims();
        let g = volume.geometry();
        let frame = GradientFrame::new(g.spacing, &g.direction);
        let slab = n[0] * n[1];
        let mut dir = vec![[0i16; 2]; slab * n[2]];
        let mut mag = vec![0u16; slab * n[2]];
        dir.par_chunks_mut(slab).zip(mag.par_chunks_mut(slab)).enumerate().for_each(|(z, (d, m))| {
            for y in 0..n[1] {
                for x in 0..n[0] {
                    let gw = voxel_gradient(volume, &frame, x, y, z, scheme);
                    let l = (gw[0] * gw[0] + gw[1] * gw[1] + gw[2] * gw[2]).sqrt();
                    let i = y * n[0] + x;
                    m[i] = encode_mag(l);
                    d[i] = if l > 0.0 { encode_dir([gw[0] / l, gw[1] / l, gw[2] / l]) } else { [0, 0] };
                }
            }
        });
        GradientCache { n, dir, mag }
    }

    pub fn nbytes(&self) -> usize {
        self.dir.len() * 4 + self.mag.len() * 2
    }

    #[inline(always)]
    fn decoded(&self, i: usize) -> [f32; 3] {
        let m = decode_mag(self.mag[i]);
        let d = decode_dir(self.dir[i]);
        [d[0] * m, d[1] * m, d[2] * m]
    }

    /// The world-space gradient at continuous index `q`, trilinear between voxels.
    #[inline]
    pub fn sample(&self, q: [f32; 3]) -> [f32; 3] {
        let mut base = [0usize; 3];
        let mut t = [0.0f32; 3];
        let mut step = [0usize; 3];
        let stride = [1, self.n[0], self.n[0] * self.n[1]];
        for k in 0..3 {
            if self.n[k] > 1 {
                let c = q[k].clamp(0.0, (self.n[k] - 1) as f32);
                let i = (c as usize).min(self.n[k] - 2);
                base[k] = i;
                t[k] = c - i as f32;
                step[k] = stride[k];
            }
        }
        let b = base[0] + base[1] * stride[1] + base[2] * stride[2];
        let mut out = [0.0f32; 3];
        for corner in 0..8usize {
            let mut w = 1.0f32;
            let mut i = b;
            for k in 0..3 {
                if (corner >> k) & 1 == 1 {
                    w *= t[k];
                    i += step[k];
                } else {
                    w *= 1.0 - t[k];
                }
            }
            if w != 0.0 {
                let g = self.decoded(i);
                out[0] += w * g[0];
                out[1] += w * g[1];
                out[2] += w * g[2];
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math;
    use crate::volume::Geometry;

    #[test]
    fn octahedral_directions_round_trip_within_a_hundredth_of_a_degree() {
        let mut s = 12345u32;
        let mut worst: f32 = 0.0;
        for _ in 0..20000 {
            let mut r = || {
                s ^= s << 13;
                s ^= s >> 17;
                s ^= s << 5;
                s as f32 / u32::MAX as f32 * 2.0 - 1.0
            };
            let v = [r(), r(), r()];
            let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            if l < 1e-3 {
                continue;
            }
            let v = [v[0] / l, v[1] / l, v[2] / l];
            let d = decode_dir(encode_dir(v)).map(|x| x as f64);
            let v = v.map(|x| x as f64);
            // atan2(|v × d|, v · d): well conditioned for tiny angles, unlike acos
            let angle = math::norm(math::cross(v, d)).atan2(math::dot(v, d));
            worst = worst.max(angle.to_degrees() as f32);
        }
        assert!(worst < 0.01, "{worst}°");
        for v in [[0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0]] {
            let d = decode_dir(encode_dir(v));
            assert!((0..3).all(|k| (d[k] - v[k]).abs() < 1e-4), "{v:?} → {d:?}");
        }
    }

    #[test]
    fn magnitudes_keep_three_significant_digits() {
        for m in [0.0f32, 1e-6, 0.37, 1.0, 123.456, 9.9e4] {
            let back = decode_mag(encode_mag(m));
            assert!((back - m).abs() <= 0.004 * m, "{m} → {back}");
        }
    }

    #[test]
    fn cache_matches_the_exact_gradient_of_a_ramp() {
        let d = math::rotation([1.0, 0.2, -0.5], 0.7);
        let g = Geometry::new([8, 9, 7], [0.5, 1.0, 2.0], [1.0, 2.0, 3.0], d).unwrap();
        let gg = g.clone();
        let a = [1.5f64, -0.5, 2.0];
        let v = Volume::from_fn(g, move |x, y, z| {
            let w = gg.index_to_world([x as f64, y as f64, z as f64]);
            (a[0] * w[0] + a[1] * w[1] + a[2] * w[2]) as f32
        });
        let c = GradientCache::build(&v, GradientScheme::Central);
        assert_eq!(c.nbytes(), 8 * 9 * 7 * GRADIENT_CACHE_BYTES_PER_VOXEL);
        let s = c.sample([3.3, 4.7, 2.5]);
        for k in 0..3 {
            assert!((s[k] as f64 - a[k]).abs() < 0.01 * 2.6, "{s:?}");
        }
    }
}
