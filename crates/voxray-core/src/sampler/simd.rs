//! Trilinear reconstruction of eight samples at once with AVX2 gathers, picked at run time
//! (`is_x86_feature_detected!`); everywhere else the scalar loop runs. Same arithmetic as
//! [`Sampler::trilinear`](super::Sampler): clamp, truncate, the same seven lerps in the same
//! order, no fused multiply-adds, so the results are bit-identical to the scalar filter.
//!
//! Narrow voxel types need only four gathers for eight corners: one 32-bit read at a voxel
//! also holds its +x neighbour (two int16, or the first two of four bytes).

#![cfg(target_arch = "x86_64")]

use std::arch::x86_64::*;

use crate::volume::Voxel;

/// Whether the kernel handles this voxel type.
pub(super) fn supported<T: Voxel>() -> bool {
    matches!(T::NAME, "uint8" | "int8" | "uint16" | "int16" | "float32")
}

/// Eight trilinear samples at `(q[0][i], q[1][i], q[2][i])` (finite, in voxel index units) of the grid
/// `data` with dims `n` (all ≥ 2) and y/z strides `sy`, `sz`. `data.len()` must fit in an i32
/// index with room for a 4-byte read past the last cell's corner (the caller checks).
///
/// # Safety
/// The CPU must have AVX2; `T` must be one of the [`supported`] types.
#[target_feature(enable = "avx2")]
pub(super) unsafe fn trilinear8<T: Voxel>(
    data: &[T],
    n: [usize; 3],
    sy: usize,
    sz: usize,
    q: &[[f32; 8]; 3],
    out: &mut [f32; 8],
) {
    let axis = |v: &[f32; 8], k: usize| {
        let m = _mm256_set1_ps((n[k] - 1) as f32);
        let c = _mm256_min_ps(_mm256_max_ps(_mm256_loadu_ps(v.as_ptr()), _mm256_setzero_ps()), m);
        let i = _mm256_min_epi32(_mm256_cvttps_epi32(c), _mm256_set1_epi32(n[k] as i32 - 2));
        (i, _mm256_sub_ps(c, _mm256_cvtepi32_ps(i)))
    };
    let (ix, tx) = axis(&q[0], 0);
    let (iy, ty) = axis(&q[1], 1);
    let (iz, tz) = axis(&q[2], 2);
    let b = _mm256_add_epi32(
        ix,
        _mm256_add_epi32(
            _mm256_mullo_epi32(iy, _mm256_set1_epi32(sy as i32)),
            _mm256_mullo_epi32(iz, _mm256_set1_epi32(sz as i32)),
        ),
    );
    let (vy, vz) = (_mm256_set1_epi32(sy as i32), _mm256_set1_epi32(sz as i32));
    let rows =
        [b, _mm256_add_epi32(b, vy), _mm256_add_epi32(b, vz), _mm256_add_epi32(b, _mm256_add_epi32(vy, vz))];
    // (value at the row's voxel, value at its +x neighbour) for each of the four rows
    let pair = |idx: __m256i| -> (__m256, __m256) {
        let p = data.as_ptr() as *const i32;
        match T::NAME {
            "int16" => {
                let v = _mm256_i32gather_epi32::<2>(p, idx);
                let lo = _mm256_srai_epi32::<16>(_mm256_slli_epi32::<16>(v));
                (_mm256_cvtepi32_ps(lo), _mm256_cvtepi32_ps(_mm256_srai_epi32::<16>(v)))
            }
            "uint16" => {
                let v = _mm256_i32gather_epi32::<2>(p, idx);
                let lo = _mm256_and_si256(v, _mm256_set1_epi32(0xffff));
                (_mm256_cvtepi32_ps(lo), _mm256_cvtepi32_ps(_mm256_srli_epi32::<16>(v)))
            }
            "uint8" => {
                let v = _mm256_i32gather_epi32::<1>(p, idx);
                let m = _mm256_set1_epi32(0xff);
                let lo = _mm256_and_si256(v, m);
                let hi = _mm256_and_si256(_mm256_srli_epi32::<8>(v), m);
                (_mm256_cvtepi32_ps(lo), _mm256_cvtepi32_ps(hi))
            }
            "int8" => {
                let v = _mm256_i32gather_epi32::<1>(p, idx);
                let lo = _mm256_srai_epi32::<24>(_mm256_slli_epi32::<24>(v));
                let hi = _mm256_srai_epi32::<24>(_mm256_slli_epi32::<16>(v));
                (_mm256_cvtepi32_ps(lo), _mm256_cvtepi32_ps(hi))
            }
            _ => {
                // float32: two gathers per row
                let f = data.as_ptr() as *const f32;
                let lo = _mm256_i32gather_ps::<4>(f, idx);
                let hi = _mm256_i32gather_ps::<4>(f, _mm256_add_epi32(idx, _mm256_set1_epi32(1)));
                (lo, hi)
            }
        }
    };
    let lerp = |a: __m256, b: __m256, t: __m256| _mm256_add_ps(a, _mm256_mul_ps(t, _mm256_sub_ps(b, a)));
    let (c000, c100) = pair(rows[0]);
    let (c010, c110) = pair(rows[1]);
    let (c001, c101) = pair(rows[2]);
    let (c011, c111) = pair(rows[3]);
    let c00 = lerp(c000, c100, tx);
    let c10 = lerp(c010, c110, tx);
    let c01 = lerp(c001, c101, tx);
    let c11 = lerp(c011, c111, tx);
    let c0 = lerp(c00, c10, ty);
    let c1 = lerp(c01, c11, ty);
    _mm256_storeu_ps(out.as_mut_ptr(), lerp(c0, c1, tz));
}
