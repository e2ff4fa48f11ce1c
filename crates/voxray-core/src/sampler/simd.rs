//! Trilinear reconstruction of eight samples at once with AVX2, picked at run time
//! (`is_x86_feature_detected!`); everywhere else the scalar loop runs. Same arithmetic as
//! [`Sampler::trilinear`](super::Sampler): clamp, truncate, the same seven lerps in the same
//! order, no fused multiply-adds, so the results are bit-identical to the scalar filter.
//! Each kernel reads its voxels by gathers or by scalar loads (`G`; `reads.rs` measures
//! which this CPU does faster): the same bytes, so the same results.
//!
//! Narrow voxel types need only four reads per lane for eight corners: one 32-bit read at a
//! voxel also holds its +x neighbour (two int16, or the first two of four bytes).

#![cfg(target_arch = "x86_64")]

use std::arch::x86_64::*;

use super::reads::{read32, read32_rows, read_f32_pair_rows, read_f32_pairs};
use crate::volume::Voxel;

/// Whether the kernel handles this voxel type.
pub(super) fn supported<T: Voxel>() -> bool {
    matches!(T::NAME, "uint8" | "int8" | "uint16" | "int16" | "float32")
}

/// The voxel at each lane's flat index `idx` and its +x neighbour, widened to f32: one 32-bit
/// read for the 8- and 16-bit types (a 32-bit read at a voxel also holds its neighbour), two
/// for float32.
///
/// # Safety
/// The CPU must have AVX2; `T` must be one of the [`supported`] types; every read (4 bytes
/// from each index, or both floats) must lie inside `data`.
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn pair<T: Voxel, const G: bool>(data: &[T], idx: __m256i) -> (__m256, __m256) {
    let p = data.as_ptr() as *const u8;
    match std::mem::size_of::<T>() {
        2 => widen::<T>(read32::<G, 2>(p, idx)),
        1 => widen::<T>(read32::<G, 1>(p, idx)),
        // float32: two floats per lane
        _ => read_f32_pairs::<G>(data.as_ptr() as *const f32, idx),
    }
}

/// The voxel and its +x neighbour in each lane's 32-bit read `v` (the low two 16-bit or
/// 8-bit values), widened to f32.
///
/// # Safety
/// The CPU must have AVX2; `T` must be one of the 8- or 16-bit [`supported`] types.
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn widen<T: Voxel>(v: __m256i) -> (__m256, __m256) {
    match T::NAME {
        "int16" => {
            let lo = _mm256_srai_epi32::<16>(_mm256_slli_epi32::<16>(v));
            (_mm256_cvtepi32_ps(lo), _mm256_cvtepi32_ps(_mm256_srai_epi32::<16>(v)))
        }
        "uint16" => {
            let lo = _mm256_and_si256(v, _mm256_set1_epi32(0xffff));
            (_mm256_cvtepi32_ps(lo), _mm256_cvtepi32_ps(_mm256_srli_epi32::<16>(v)))
        }
        "uint8" => {
            let m = _mm256_set1_epi32(0xff);
            let lo = _mm256_and_si256(v, m);
            let hi = _mm256_and_si256(_mm256_srli_epi32::<8>(v), m);
            (_mm256_cvtepi32_ps(lo), _mm256_cvtepi32_ps(hi))
        }
        _ => {
            // int8
            let lo = _mm256_srai_epi32::<24>(_mm256_slli_epi32::<24>(v));
            let hi = _mm256_srai_epi32::<24>(_mm256_slli_epi32::<16>(v));
            (_mm256_cvtepi32_ps(lo), _mm256_cvtepi32_ps(hi))
        }
    }
}

/// [`pair`] for a row that may be the grid's last: a byte type's 4-byte read at its last cell
/// would reach two bytes past the data, so such a lane reads the data's last four bytes and
/// shifts the two it needs down into place (the same voxels, so the same values). Other rows
/// and wider types never read past the end (their cells are clamped one short of the last
/// voxel).
///
/// # Safety
/// As [`pair`], except that a byte type's read may reach up to two bytes past the data's end.
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn pair_at_end<T: Voxel, const G: bool>(data: &[T], idx: __m256i) -> (__m256, __m256) {
    if std::mem::size_of::<T>() != 1 {
        return pair::<T, G>(data, idx);
    }
    // (a grid has at least 2 × 2 × 2 voxels, so four bytes)
    let at = _mm256_min_epi32(idx, _mm256_set1_epi32(data.len() as i32 - 4));
    let shift = _mm256_slli_epi32::<3>(_mm256_sub_epi32(idx, at));
    widen::<T>(_mm256_srlv_epi32(read32::<G, 1>(data.as_ptr() as *const u8, at), shift))
}

/// Eight lanes from memory the caller has just written, as two 16-byte halves.
///
/// The callers are compiled for the baseline target, so they write a batch's positions with
/// 16-byte stores (`integrate::for_each_batch`'s placement vectorises to them); a 32-byte load
/// of them cannot be forwarded from the store buffer and waits until those stores retire,
/// which serialises every batch behind the one before. Two 16-byte loads are forwarded.
/// (Positions written lane by lane, in 4-byte stores, are not forwarded to either: write
/// them a vector at a time.)
///
/// # Safety
/// The CPU must have AVX2.
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn load8(v: &[f32; 8]) -> __m256 {
    // (in assembly: the compiler would merge two intrinsic loads back into one)
    let r: __m256;
    std::arch::asm!(
        "vmovups {r:x}, xmmword ptr [{p}]",
        "vinsertf128 {r:y}, {r:y}, xmmword ptr [{p} + 16], 1",
        p = in(reg) v.as_ptr(),
        r = out(ymm_reg) r,
        options(pure, readonly, nostack, preserves_flags),
    );
    r
}

/// The cell and blend along one axis of `len` voxels (≥ 2) at positions `v`: clamped into
/// the grid, truncated (floor, for v ≥ 0), the cell kept one short of the last voxel; the
/// scalar filter's `cell`, lane by lane.
///
/// # Safety
/// The CPU must have AVX2.
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn axis(v: __m256, len: usize) -> (__m256i, __m256) {
    let c = _mm256_min_ps(_mm256_max_ps(v, _mm256_setzero_ps()), _mm256_set1_ps((len - 1) as i64 as f32));
    let i = _mm256_min_epi32(_mm256_cvttps_epi32(c), _mm256_set1_epi32(len as i32 - 2));
    (i, _mm256_sub_ps(c, _mm256_cvtepi32_ps(i)))
}

/// The flat index `x + y·sy + z·sz` of each lane's voxel.
///
/// # Safety
/// The CPU must have AVX2.
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn flat(x: __m256i, y: __m256i, z: __m256i, sy: usize, sz: usize) -> __m256i {
    _mm256_add_epi32(
        x,
        _mm256_add_epi32(
            _mm256_mullo_epi32(y, _mm256_set1_epi32(sy as i32)),
            _mm256_mullo_epi32(z, _mm256_set1_epi32(sz as i32)),
        ),
    )
}

/// The grid a kernel reads: the voxels, the dims (all ≥ 2) and the y and z strides.
#[derive(Clone, Copy)]
pub(super) struct Grid<'a, T> {
    pub data: &'a [T],
    pub n: [usize; 3],
    pub sy: usize,
    pub sz: usize,
}

/// Each lane's 32-bit read at `p + SCALE · (idx[l] + o)` for every offset `o` (`read32` of
/// `idx + o` for each): by gathers, or by loads that take each lane's index out of the
/// register once for all the rows (`read32_rows`).
///
/// # Safety
/// The CPU must have AVX2; every 4-byte read must lie inside one allocation.
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn rows32<const G: bool, const SCALE: i32, const N: usize>(
    p: *const u8,
    idx: __m256i,
    offs: [i32; N],
) -> [__m256i; N] {
    if !G {
        return read32_rows::<SCALE, N>(p, idx, offs);
    }
    let mut out = [_mm256_setzero_si256(); N];
    for (r, &o) in out.iter_mut().zip(&offs) {
        *r = read32::<true, SCALE>(p, _mm256_add_epi32(idx, _mm256_set1_epi32(o)));
    }
    out
}

/// Eight trilinear samples at `(q[0][i], q[1][i], q[2][i])` (finite, in voxel index units) of the grid
/// `data` with dims `n` (all ≥ 2) and y/z strides `sy`, `sz`. `data.len()` must fit in an i32
/// index with room for a 4-byte read past the last cell's corner (the caller checks).
///
/// # Safety
/// The CPU must have AVX2; `T` must be one of the [`supported`] types.
#[target_feature(enable = "avx2")]
pub(super) unsafe fn trilinear8<T: Voxel, const G: bool>(
    g: &Grid<'_, T>,
    q: &[[f32; 8]; 3],
    out: &mut [f32; 8],
) {
    let Grid { data, n, sy, sz } = *g;
    let (ix, tx) = axis(load8(&q[0]), n[0]);
    let (iy, ty) = axis(load8(&q[1]), n[1]);
    let (iz, tz) = axis(load8(&q[2]), n[2]);
    let b = flat(ix, iy, iz, sy, sz);
    let (vy, vz) = (_mm256_set1_epi32(sy as i32), _mm256_set1_epi32(sz as i32));
    let last = _mm256_add_epi32(b, _mm256_add_epi32(vy, vz));
    let size = std::mem::size_of::<T>();
    // (a byte type's 4-byte read at the grid's last cell passes the data's end by up to two
    // bytes: only then the last row goes through `pair_at_end`)
    let inside = G
        || size == 2
        || _mm256_movemask_ps(_mm256_castsi256_ps(_mm256_cmpgt_epi32(
            last,
            _mm256_set1_epi32(data.len() as i32 - 4),
        ))) == 0;
    // (the four rows' offsets from the cell's first voxel)
    let offs = [0, sy as i32, sz as i32, (sy + sz) as i32];
    let rows = if !G && size <= 2 && inside {
        // by loads, each lane's index taken out of its register once for the four rows
        let p = data.as_ptr() as *const u8;
        let r = if size == 1 { read32_rows::<1, 4>(p, b, offs) } else { read32_rows::<2, 4>(p, b, offs) };
        [widen::<T>(r[0]), widen::<T>(r[1]), widen::<T>(r[2]), widen::<T>(r[3])]
    } else if !G && size == 4 {
        // float32 by loads likewise (its reads never pass the end: cells stop one short)
        read_f32_pair_rows::<4>(data.as_ptr() as *const f32, b, offs)
    } else {
        // (each read written out: a closure mapped over the rows is not always inlined into
        // this function, and then every row returns its registers through the stack)
        [
            pair::<T, G>(data, b),
            pair::<T, G>(data, _mm256_add_epi32(b, vy)),
            pair::<T, G>(data, _mm256_add_epi32(b, vz)),
            pair_at_end::<T, G>(data, last),
        ]
    };
    _mm256_storeu_ps(out.as_mut_ptr(), blend(rows, tx, ty, tz));
}

/// Eight nearest-voxel samples at `q`: the scalar `nearest`, lane by lane (round half up by
/// truncating q + ½ after clamping it into the grid; NaN goes to voxel 0 as there).
///
/// # Safety
/// The CPU must have AVX2; `T` must be one of the [`supported`] types.
#[target_feature(enable = "avx2")]
pub(super) unsafe fn nearest8<T: Voxel, const G: bool>(
    g: &Grid<'_, T>,
    q: &[[f32; 8]; 3],
    out: &mut [f32; 8],
) {
    let Grid { data, n, sy, sz } = *g;
    let mut i = [_mm256_setzero_si256(); 3];
    for k in 0..3 {
        let x = _mm256_max_ps(_mm256_add_ps(load8(&q[k]), _mm256_set1_ps(0.5)), _mm256_setzero_ps());
        // (clamped as a float first: the truncation of a clamped value is the clamped truncation)
        i[k] = _mm256_cvttps_epi32(_mm256_min_ps(x, _mm256_set1_ps((n[k] - 1) as f32)));
    }
    let idx = flat(i[0], i[1], i[2], sy, sz);
    _mm256_storeu_ps(out.as_mut_ptr(), one::<T, G>(data, idx));
}

/// The voxel at each lane's flat index `idx` (inside the data), widened to f32.
///
/// # Safety
/// The CPU must have AVX2; `T` must be one of the [`supported`] types.
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn one<T: Voxel, const G: bool>(data: &[T], idx: __m256i) -> __m256 {
    match std::mem::size_of::<T>() {
        4 => _mm256_castsi256_ps(read32::<G, 4>(data.as_ptr() as *const u8, idx)),
        size => {
            // a 4-byte read from the voxel, or from the data's last four bytes where that would
            // pass the end, shifted down to the voxel
            let per = (4 / size) as i32;
            let at = _mm256_min_epi32(idx, _mm256_set1_epi32(data.len() as i32 - per));
            let raw = if size == 1 {
                read32::<G, 1>(data.as_ptr() as *const u8, at)
            } else {
                read32::<G, 2>(data.as_ptr() as *const u8, at)
            };
            let bytes = _mm256_mullo_epi32(_mm256_sub_epi32(idx, at), _mm256_set1_epi32(size as i32));
            widen::<T>(_mm256_srlv_epi32(raw, _mm256_slli_epi32::<3>(bytes))).0
        }
    }
}

/// The eight taps of `Sampler::for_each_tap` under the trilinear filter at each of eight
/// positions, in its order (z, then y, then x outermost to innermost): each tap's voxel
/// (clamped into the grid) and weight `wx · (wy · wz)`, operation for operation.
///
/// # Safety
/// The CPU must have AVX2; `T` must be one of the [`supported`] types.
#[target_feature(enable = "avx2")]
pub(super) unsafe fn taps8<T: Voxel, const G: bool>(
    g: &Grid<'_, T>,
    q: &[[f32; 8]; 3],
) -> ([[f32; 8]; 8], [[f32; 8]; 8]) {
    let Grid { data, n, sy, sz } = *g;
    let mut ix = [[_mm256_setzero_si256(); 2]; 3];
    let mut w = [[_mm256_setzero_ps(); 2]; 3];
    for k in 0..3 {
        // `Filter::taps`: floor, the fraction, weights 1 − u and u at i and i + 1
        let t = load8(&q[k]);
        let (i, f) = floor8(t);
        let u = _mm256_sub_ps(t, f);
        w[k] = [_mm256_sub_ps(_mm256_set1_ps(1.0), u), u];
        // (`Sampler::at`: each tap clamped into the grid)
        let hi = _mm256_set1_epi32(n[k] as i32 - 1);
        let clamp = |x: __m256i| _mm256_min_epi32(_mm256_max_epi32(x, _mm256_setzero_si256()), hi);
        ix[k] = [clamp(i), clamp(_mm256_add_epi32(i, _mm256_set1_epi32(1)))];
    }
    let (mut v, mut wt) = ([[0.0f32; 8]; 8], [[0.0f32; 8]; 8]);
    // Where no tap of any lane is clamped (the cell inside the grid) and the last tap's 4-byte
    // read stays inside the data, the taps are the cell's corners at fixed offsets: by loads,
    // each lane's index leaves its register once for all eight.
    let size = std::mem::size_of::<T>();
    let b0 = flat(ix[0][0], ix[1][0], ix[2][0], sy, sz);
    let mut fixed = !G && size <= 2;
    if fixed {
        let mut ok = _mm256_cmpgt_epi32(
            _mm256_set1_epi32((data.len() - 4 / size) as i32 + 1),
            _mm256_add_epi32(b0, _mm256_set1_epi32((1 + sy + sz) as i32)),
        );
        for [i, i1] in ix {
            ok = _mm256_and_si256(ok, _mm256_cmpeq_epi32(i1, _mm256_add_epi32(i, _mm256_set1_epi32(1))));
        }
        fixed = _mm256_movemask_epi8(ok) == -1;
    }
    let corners = fixed.then(|| {
        let (y, z) = (sy as i32, sz as i32);
        let offs = [0, 1, y, y + 1, z, z + 1, y + z, y + z + 1];
        let p = data.as_ptr() as *const u8;
        if size == 1 {
            read32_rows::<1, 8>(p, b0, offs)
        } else {
            read32_rows::<2, 8>(p, b0, offs)
        }
    });
    for c in 0..2 {
        for b in 0..2 {
            let wyz = _mm256_mul_ps(w[1][b], w[2][c]);
            for a in 0..2 {
                let t = (c * 2 + b) * 2 + a;
                let x = match corners {
                    Some(r) => widen::<T>(r[t]).0,
                    None => one::<T, G>(data, flat(ix[0][a], ix[1][b], ix[2][c], sy, sz)),
                };
                _mm256_storeu_ps(v[t].as_mut_ptr(), x);
                _mm256_storeu_ps(wt[t].as_mut_ptr(), _mm256_mul_ps(w[0][a], wyz));
            }
        }
    }
    (v, wt)
}

/// `fast_floor` of eight values, as an integer and as a float: truncate, one less where that
/// rounded up.
///
/// # Safety
/// The CPU must have AVX2.
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn floor8(t: __m256) -> (__m256i, __m256) {
    let i = _mm256_cvttps_epi32(t);
    let fi = _mm256_cvtepi32_ps(i);
    let up = _mm256_cmp_ps::<_CMP_GT_OQ>(fi, t);
    let f = _mm256_blendv_ps(fi, _mm256_sub_ps(fi, _mm256_set1_ps(1.0)), up);
    // (−1 where it rounded up)
    (_mm256_add_epi32(i, _mm256_castps_si256(up)), f)
}

/// The cubic filters' four weights along one axis for eight positions `t` (the scalar
/// `Filter::taps`, operation for operation), and each lane's floor as an integer.
///
/// # Safety
/// The CPU must have AVX2.
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn cubic_axis(t: __m256, bspline: bool) -> (__m256i, [__m256; 4]) {
    let (i, f) = floor8(t);
    let u = _mm256_sub_ps(t, f);
    let (mul, add, sub) = (_mm256_mul_ps, _mm256_add_ps, _mm256_sub_ps);
    let c = _mm256_set1_ps;
    let u2 = mul(u, u);
    let u3 = mul(mul(u, u), u);
    let w = if bspline {
        let v = sub(c(1.0), u);
        let six = c(6.0);
        [
            _mm256_div_ps(mul(mul(v, v), v), six),
            _mm256_div_ps(add(sub(mul(c(3.0), u3), mul(c(6.0), u2)), c(4.0)), six),
            _mm256_div_ps(add(add(add(mul(c(-3.0), u3), mul(c(3.0), u2)), mul(c(3.0), u)), c(1.0)), six),
            _mm256_div_ps(u3, six),
        ]
    } else {
        let h = c(0.5);
        [
            mul(h, sub(add(_mm256_xor_ps(u3, c(-0.0)), mul(c(2.0), u2)), u)),
            mul(h, add(sub(mul(c(3.0), u3), mul(c(5.0), u2)), c(2.0))),
            mul(h, add(add(mul(c(-3.0), u3), mul(c(4.0), u2)), u)),
            mul(h, sub(u3, u2)),
        ]
    };
    (i, w)
}

/// Eight Catmull–Rom or B-spline samples (`bspline`) at `q`, bit for bit the scalar filter's
/// sum over its 4 × 4 × 4 taps in its order, where every lane's stencil lies inside the grid
/// (each row's four voxels read as two pairs); `None` where one does not (the caller takes
/// the scalar path, which clamps the taps).
///
/// # Safety
/// The CPU must have AVX2; `T` must be one of the [`supported`] types.
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
pub(super) unsafe fn cubic8<T: Voxel, const G: bool>(
    g: &Grid<'_, T>,
    q: &[[f32; 8]; 3],
    bspline: bool,
) -> Option<[f32; 8]> {
    let Grid { data, n, sy, sz } = *g;
    let mut cell = [_mm256_setzero_si256(); 3];
    let mut w = [[_mm256_setzero_ps(); 4]; 3];
    let mut ok = _mm256_set1_epi32(-1);
    for k in 0..3 {
        let (i, wk) = cubic_axis(load8(&q[k]), bspline);
        // taps i − 1 … i + 2 inside the grid; along x a byte type's second pair (a 4-byte
        // read at i + 1) must also stay inside, so two more voxels
        let hi = n[k] as i32 - if k == 0 && std::mem::size_of::<T>() == 1 { 5 } else { 3 };
        let inside = _mm256_and_si256(
            _mm256_cmpgt_epi32(i, _mm256_setzero_si256()),
            _mm256_cmpgt_epi32(_mm256_set1_epi32(hi + 1), i),
        );
        ok = _mm256_and_si256(ok, inside);
        (cell[k], w[k]) = (i, wk);
    }
    if _mm256_movemask_epi8(ok) != -1 {
        return None;
    }
    let (vy, vz) = (_mm256_set1_epi32(sy as i32), _mm256_set1_epi32(sz as i32));
    // the flat index of voxel (i − 1, j − 1, k − 1) of each lane
    let base = _mm256_sub_epi32(
        flat(cell[0], cell[1], cell[2], sy, sz),
        _mm256_add_epi32(_mm256_set1_epi32(1), _mm256_add_epi32(vy, vz)),
    );
    let two = _mm256_set1_epi32(2);
    let mut acc = _mm256_setzero_ps();
    let (y, z) = (sy as i32, sz as i32);
    for c in 0..4 {
        // the four rows of this z, two 32-bit reads each (voxels i − 1, i and i + 1, i + 2),
        // for 8- and 16-bit types in one go (by loads: each lane's index taken out once)
        let narrow = (std::mem::size_of::<T>() <= 2).then(|| {
            let r = |b: i32| b * y + c as i32 * z;
            let offs = [r(0), r(0) + 2, r(1), r(1) + 2, r(2), r(2) + 2, r(3), r(3) + 2];
            let p = data.as_ptr() as *const u8;
            if std::mem::size_of::<T>() == 1 {
                rows32::<G, 1, 8>(p, base, offs)
            } else {
                rows32::<G, 2, 8>(p, base, offs)
            }
        });
        for b in 0..4 {
            let wyz = _mm256_mul_ps(w[1][b], w[2][c]);
            let ((v0, v1), (v2, v3)) = match narrow {
                Some(r) => (widen::<T>(r[2 * b]), widen::<T>(r[2 * b + 1])),
                None => {
                    let row = _mm256_add_epi32(
                        base,
                        _mm256_add_epi32(
                            _mm256_mullo_epi32(_mm256_set1_epi32(b as i32), vy),
                            _mm256_mullo_epi32(_mm256_set1_epi32(c as i32), vz),
                        ),
                    );
                    (pair::<T, G>(data, row), pair::<T, G>(data, _mm256_add_epi32(row, two)))
                }
            };
            for (a, v) in [v0, v1, v2, v3].into_iter().enumerate() {
                acc = _mm256_add_ps(acc, _mm256_mul_ps(v, _mm256_mul_ps(w[0][a], wyz)));
            }
        }
    }
    let mut out = [0.0f32; 8];
    _mm256_storeu_ps(out.as_mut_ptr(), acc);
    Some(out)
}

/// The trilinear blend of a cell's corners, given as rows (y, z), (y + 1, z), (y, z + 1),
/// (y + 1, z + 1), each (voxel x, voxel x + 1): the scalar filter's seven lerps in its order.
///
/// # Safety
/// The CPU must have AVX2.
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn blend(r: [(__m256, __m256); 4], tx: __m256, ty: __m256, tz: __m256) -> __m256 {
    let lerp = |a: __m256, b: __m256, t: __m256| _mm256_add_ps(a, _mm256_mul_ps(t, _mm256_sub_ps(b, a)));
    let c00 = lerp(r[0].0, r[0].1, tx);
    let c10 = lerp(r[1].0, r[1].1, tx);
    let c01 = lerp(r[2].0, r[2].1, tx);
    let c11 = lerp(r[3].0, r[3].1, tx);
    let c0 = lerp(c00, c10, ty);
    let c1 = lerp(c01, c11, ty);
    lerp(c0, c1, tz)
}

/// Central differences of the trilinear field at eight positions laid out by axis, bit for
/// bit what six [`trilinear8`] calls at `q ± e_k` give (`0.5 · (f(q + e_k) − f(q − e_k))`),
/// from the twelve rows of voxels those six samples share: the four rows around the cell are
/// read four voxels wide (x − 1 … x + 2, which serve the x-shifted samples and, in the middle,
/// the others), the eight rows beyond them two wide. Twelve reads per lane for byte types,
/// sixteen for 16-bit ones, instead of twenty-four.
///
/// `None` where some lane is not well inside the grid (within two voxels of a face, where
/// the shifted samples clamp) or where a shifted coordinate rounds into a cell other than the
/// neighbouring one: the caller takes the six samples then.
///
/// # Safety
/// As [`trilinear8`]; `T` must be one of the 8- or 16-bit types.
#[target_feature(enable = "avx2")]
pub(super) unsafe fn central_difference8<T: Voxel, const G: bool>(
    g: &Grid<'_, T>,
    q: &[[f32; 8]; 3],
) -> Option<[[f32; 8]; 3]> {
    let Grid { data, n, sy, sz } = *g;
    let one = _mm256_set1_ps(1.0);
    let ione = _mm256_set1_epi32(1);
    let mut cell = [_mm256_setzero_si256(); 3];
    let mut t = [_mm256_setzero_ps(); 3];
    let mut tp = [_mm256_setzero_ps(); 3];
    let mut tm = [_mm256_setzero_ps(); 3];
    let mut ok = _mm256_set1_epi32(-1);
    for k in 0..3 {
        let v = load8(&q[k]);
        let (i, u) = axis(v, n[k]);
        // (the shifts as `central_difference8` makes them: q + 1 and q − 1)
        let (ip, up) = axis(_mm256_add_ps(v, one), n[k]);
        let (im, um) = axis(_mm256_sub_ps(v, one), n[k]);
        // well inside: 1 ≤ i and i + 2 ≤ n − 1, and the shifted cells the neighbours
        let inside = _mm256_and_si256(
            _mm256_cmpgt_epi32(i, _mm256_setzero_si256()),
            _mm256_cmpgt_epi32(_mm256_set1_epi32(n[k] as i32 - 2), i),
        );
        let next = _mm256_and_si256(
            _mm256_cmpeq_epi32(ip, _mm256_add_epi32(i, ione)),
            _mm256_cmpeq_epi32(im, _mm256_sub_epi32(i, ione)),
        );
        ok = _mm256_and_si256(ok, _mm256_and_si256(inside, next));
        (cell[k], t[k], tp[k], tm[k]) = (i, u, up, um);
    }
    if _mm256_movemask_epi8(ok) != -1 {
        return None;
    }
    let base = flat(cell[0], cell[1], cell[2], sy, sz);
    let p = data.as_ptr() as *const u8;
    let (y, z) = (sy as i32, sz as i32);
    // the rows beyond the cell, two voxels wide: y − 1 and y + 2 (at z and z + 1), z − 1 and
    // z + 2 (at y and y + 1)
    let outer = [-y, z - y, 2 * y, 2 * y + z, -z, y - z, 2 * z, y + 2 * z];
    // (eight rows widened, written out: mapped by a closure, it was compiled out of line)
    macro_rules! widen8 {
        ($r:expr) => {{
            let r = $r;
            [
                widen::<T>(r[0]),
                widen::<T>(r[1]),
                widen::<T>(r[2]),
                widen::<T>(r[3]),
                widen::<T>(r[4]),
                widen::<T>(r[5]),
                widen::<T>(r[6]),
                widen::<T>(r[7]),
            ]
        }};
    }
    // (the four rows around the cell, four voxels wide; the eight beyond it, two wide)
    type Rows = ([[__m256; 4]; 4], [(__m256, __m256); 8]);
    let ([r00, r10, r01, r11], outer): Rows = if std::mem::size_of::<T>() == 2 {
        // the four rows around the cell, voxels x − 1, x and x + 1, x + 2 of each
        let c = rows32::<G, 2, 8>(p, base, [-1, y - 1, z - 1, y + z - 1, 1, y + 1, z + 1, y + z + 1]);
        let c = widen8!(c);
        let four = |k: usize| [c[k].0, c[k].1, c[k + 4].0, c[k + 4].1];
        ([four(0), four(1), four(2), four(3)], widen8!(rows32::<G, 2, 8>(p, base, outer)))
    } else {
        // one read of four bytes from x − 1 per row around the cell
        let c = rows32::<G, 1, 4>(p, _mm256_sub_epi32(base, ione), [0, y, z, y + z]);
        let byte = |v: __m256i, s: u32| -> __m256 {
            let b = match s {
                0 => v,
                1 => _mm256_srli_epi32::<8>(v),
                2 => _mm256_srli_epi32::<16>(v),
                _ => _mm256_srli_epi32::<24>(v),
            };
            if T::NAME == "int8" {
                _mm256_cvtepi32_ps(_mm256_srai_epi32::<24>(_mm256_slli_epi32::<24>(b)))
            } else {
                _mm256_cvtepi32_ps(_mm256_and_si256(b, _mm256_set1_epi32(0xff)))
            }
        };
        let four = |k: usize| [byte(c[k], 0), byte(c[k], 1), byte(c[k], 2), byte(c[k], 3)];
        ([four(0), four(1), four(2), four(3)], widen8!(rows32::<G, 1, 8>(p, base, outer)))
    };
    let [ym0, ym1, yp0, yp1, zm0, zm1, zp0, zp1] = outer;
    let mid = |r: &[__m256; 4]| (r[1], r[2]);
    let half = _mm256_set1_ps(0.5);
    let diff = |a: __m256, b: __m256| _mm256_mul_ps(half, _mm256_sub_ps(a, b));
    let mut g = [[0.0f32; 8]; 3];
    // x: the cell one voxel either side, the same rows
    let xp =
        blend([(r00[2], r00[3]), (r10[2], r10[3]), (r01[2], r01[3]), (r11[2], r11[3])], tp[0], t[1], t[2]);
    let xm =
        blend([(r00[0], r00[1]), (r10[0], r10[1]), (r01[0], r01[1]), (r11[0], r11[1])], tm[0], t[1], t[2]);
    _mm256_storeu_ps(g[0].as_mut_ptr(), diff(xp, xm));
    // y: rows y − 1 … y + 2
    let yp = blend([mid(&r10), yp0, mid(&r11), yp1], t[0], tp[1], t[2]);
    let ym = blend([ym0, mid(&r00), ym1, mid(&r01)], t[0], tm[1], t[2]);
    _mm256_storeu_ps(g[1].as_mut_ptr(), diff(yp, ym));
    // z: rows z − 1 … z + 2
    let zp = blend([mid(&r01), mid(&r11), zp0, zp1], t[0], t[1], tp[2]);
    let zm = blend([zm0, zm1, mid(&r00), mid(&r10)], t[0], t[1], tm[2]);
    _mm256_storeu_ps(g[2].as_mut_ptr(), diff(zp, zm));
    Some(g)
}
