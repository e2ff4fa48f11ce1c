//! How the AVX2 kernels read eight lanes' voxels: by a hardware gather, or by eight scalar
//! loads put together in a register. Both read the same bytes, so the kernels' results are
//! the same to the bit either way; only the time differs, and which is faster depends on the
//! CPU, so it is measured once per process ([`chosen`]).
//!
//! Why not always gather: `vpgatherdd` is microcoded on AMD's Zen 1–3, and Intel's microcode
//! against Gather Data Sampling (2023) slows it on Skylake to Ice Lake; where gathers are fast
//! (Zen 4, unpatched Intel) the measurement keeps them (docs/performance-notes.md has the
//! figures).

#![cfg(target_arch = "x86_64")]

use std::arch::x86_64::*;
use std::sync::OnceLock;
use std::time::Instant;

/// A register of the eight 32-bit values `$r(0)` … `$r(7)`, each inserted into its lane (a
/// macro, so that the reads are always inlined into the kernel; through memory, eight 4-byte
/// stores would not be forwarded to the 32-byte load that read them back).
macro_rules! lanes8 {
    ($r:expr) => {{
        let lo = _mm_insert_epi32::<3>(
            _mm_insert_epi32::<2>(_mm_insert_epi32::<1>(_mm_cvtsi32_si128($r(0)), $r(1)), $r(2)),
            $r(3),
        );
        let hi = _mm_insert_epi32::<3>(
            _mm_insert_epi32::<2>(_mm_insert_epi32::<1>(_mm_cvtsi32_si128($r(4)), $r(5)), $r(6)),
            $r(7),
        );
        _mm256_inserti128_si256::<1>(_mm256_castsi128_si256(lo), hi)
    }};
}

/// How eight lanes' voxels are read (see the module's notes).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reads {
    /// One `vpgatherdd` / `vgatherdps` per eight reads.
    Gathers,
    /// Eight scalar loads, inserted into the register's lanes.
    Loads,
}

impl Reads {
    pub fn name(self) -> &'static str {
        match self {
            Reads::Gathers => "gathers",
            Reads::Loads => "loads",
        }
    }
}

/// Eight 32-bit reads from `base + SCALE · idx[l]` (bytes), lane by lane.
///
/// # Safety
/// The CPU must have AVX2; every 4-byte read must lie inside one allocation.
#[target_feature(enable = "avx2")]
#[inline]
pub(super) unsafe fn read32<const GATHER: bool, const SCALE: i32>(base: *const u8, idx: __m256i) -> __m256i {
    if GATHER {
        return _mm256_i32gather_epi32::<SCALE>(base as *const i32, idx);
    }
    read32_rows::<SCALE, 1>(base, idx, [0])[0]
}

/// Rows of a stencil by scalar loads: per lane `l` and offset `o` of `offs`, the 32-bit read
/// at `base + SCALE · (idx[l] + o)` — the bytes [`read32`] reads at each row's index vector
/// `idx + o`, but each lane's index leaves the register once, not once per row, and each row
/// is reached by its own base pointer (no vector add per row, no 32-bit add and sign
/// extension per read): for a trilinear cell's four rows, 8 index moves a batch instead of 32.
///
/// # Safety
/// The CPU must have AVX2; every 4-byte read must lie inside one allocation.
#[target_feature(enable = "avx2")]
#[inline]
pub(super) unsafe fn read32_rows<const SCALE: i32, const N: usize>(
    base: *const u8,
    idx: __m256i,
    offs: [i32; N],
) -> [__m256i; N] {
    let mut i = [0i32; 8];
    _mm256_storeu_si256(i.as_mut_ptr() as *mut __m256i, idx);
    let s = SCALE as isize;
    let mut out = [_mm256_setzero_si256(); N];
    for (row, &o) in out.iter_mut().zip(&offs) {
        let p = base.offset(o as isize * s);
        let r = |l: usize| (p.offset(i[l] as isize * s) as *const i32).read_unaligned();
        *row = lanes8!(r);
    }
    out
}

/// The floats at `p[idx[l]]` and `p[idx[l] + 1]` for each lane: two gathers, or eight 8-byte
/// loads split into the two registers.
///
/// # Safety
/// The CPU must have AVX2; both floats of every lane must lie inside one allocation.
#[target_feature(enable = "avx2")]
#[inline]
pub(super) unsafe fn read_f32_pairs<const GATHER: bool>(p: *const f32, idx: __m256i) -> (__m256, __m256) {
    if GATHER {
        let lo = _mm256_i32gather_ps::<4>(p, idx);
        let hi = _mm256_i32gather_ps::<4>(p, _mm256_add_epi32(idx, _mm256_set1_epi32(1)));
        return (lo, hi);
    }
    read_f32_pair_rows::<1>(p, idx, [0])[0]
}

/// [`read_f32_pairs`] by loads at `idx + o` for every offset `o` of `offs` (in floats), each
/// lane's index taken out of its register once for all the rows (as [`read32_rows`]).
///
/// # Safety
/// The CPU must have AVX2; both floats of every lane of every row must lie inside one
/// allocation.
#[target_feature(enable = "avx2")]
#[inline]
pub(super) unsafe fn read_f32_pair_rows<const N: usize>(
    p: *const f32,
    idx: __m256i,
    offs: [i32; N],
) -> [(__m256, __m256); N] {
    let mut i = [0i32; 8];
    _mm256_storeu_si256(i.as_mut_ptr() as *mut __m256i, idx);
    let mut out = [(_mm256_setzero_ps(), _mm256_setzero_ps()); N];
    for (row, &o) in out.iter_mut().zip(&offs) {
        let base = p.offset(o as isize);
        // (unaligned 8-byte reads: a float is only 4-byte aligned)
        let r = |l: usize| (base.offset(i[l] as isize) as *const i64).read_unaligned();
        let pairs =
            |a: usize, b: usize| _mm_castsi128_ps(_mm_insert_epi64::<1>(_mm_cvtsi64_si128(r(a)), r(b)));
        // a = (l0, l0+1, l1, l1+1 | l4, l4+1, l5, l5+1), b the same of lanes 2, 3, 6, 7
        let a = _mm256_insertf128_ps::<1>(_mm256_castps128_ps256(pairs(0, 1)), pairs(4, 5));
        let b = _mm256_insertf128_ps::<1>(_mm256_castps128_ps256(pairs(2, 3)), pairs(6, 7));
        *row = (_mm256_shuffle_ps::<0b10_00_10_00>(a, b), _mm256_shuffle_ps::<0b11_01_11_01>(a, b));
    }
    out
}

/// The faster way on this CPU, measured on first use (about a millisecond), unless
/// `VOXRAY_READS` is `gathers` or `loads`. `None` without AVX2.
pub fn chosen() -> Option<Reads> {
    static CHOSEN: OnceLock<Option<Reads>> = OnceLock::new();
    *CHOSEN.get_or_init(|| {
        if !std::arch::is_x86_feature_detected!("avx2") {
            return None;
        }
        match std::env::var("VOXRAY_READS").as_deref() {
            Ok("gathers") => return Some(Reads::Gathers),
            Ok("loads") => return Some(Reads::Loads),
            _ => {}
        }
        // SAFETY: AVX2 is present (checked above)
        let (g, l) = unsafe { (time_reads::<true>(), time_reads::<false>()) };
        Some(if g <= l { Reads::Gathers } else { Reads::Loads })
    })
}

/// The least time of five passes of 32 768 reads, eight at a time, from scattered indices
/// into 16 KiB (in L1: what a ray's neighbouring samples mostly meet).
///
/// # Safety
/// The CPU must have AVX2.
#[target_feature(enable = "avx2")]
unsafe fn time_reads<const GATHER: bool>() -> f64 {
    const SIZE: u32 = 16 << 10;
    let data = vec![1u8; SIZE as usize + 4];
    let mut s = 0x2545_f491u32;
    let idx: Vec<__m256i> = (0..4096)
        .map(|_| {
            let mut l = [0i32; 8];
            for x in &mut l {
                s ^= s << 13;
                s ^= s >> 17;
                s ^= s << 5;
                *x = (s % SIZE) as i32;
            }
            _mm256_loadu_si256(l.as_ptr() as *const __m256i)
        })
        .collect();
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let t = Instant::now();
        let mut acc = _mm256_setzero_si256();
        for &i in &idx {
            acc = _mm256_add_epi32(acc, read32::<GATHER, 1>(data.as_ptr(), i));
        }
        std::hint::black_box(acc);
        best = best.min(t.elapsed().as_secs_f64());
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gathers_and_loads_read_the_same_values() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            eprintln!("skipped: this CPU has no AVX2");
            return;
        }
        let bytes: Vec<u8> = (0..300u32).map(|i| (i * 37 % 251) as u8).collect();
        let floats: Vec<f32> = (0..300u32).map(|i| i as f32 * 0.5 - 7.0).collect();
        let lanes = [0i32, 5, 17, 99, 3, 140, 141, 7];
        let expect32 = |scale: usize| {
            lanes.map(|l| {
                let at = l as usize * scale;
                i32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]])
            })
        };
        // SAFETY: AVX2 is present; every read lies inside the vectors
        unsafe {
            let idx = _mm256_loadu_si256(lanes.as_ptr() as *const __m256i);
            let as_i32 = |v: __m256i| std::mem::transmute::<__m256i, [i32; 8]>(v);
            let as_f32 = |v: __m256| std::mem::transmute::<__m256, [f32; 8]>(v);
            assert_eq!(as_i32(read32::<true, 1>(bytes.as_ptr(), idx)), expect32(1));
            assert_eq!(as_i32(read32::<false, 1>(bytes.as_ptr(), idx)), expect32(1));
            assert_eq!(as_i32(read32::<true, 2>(bytes.as_ptr(), idx)), expect32(2));
            assert_eq!(as_i32(read32::<false, 2>(bytes.as_ptr(), idx)), expect32(2));
            let lo = lanes.map(|l| floats[l as usize]);
            let hi = lanes.map(|l| floats[l as usize + 1]);
            for (a, b) in
                [read_f32_pairs::<true>(floats.as_ptr(), idx), read_f32_pairs::<false>(floats.as_ptr(), idx)]
            {
                assert_eq!((as_f32(a), as_f32(b)), (lo, hi));
            }
        }
        assert!(chosen().is_some());
    }
}
