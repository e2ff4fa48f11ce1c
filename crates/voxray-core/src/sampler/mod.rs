//! Reconstruction: the continuous field between voxel centres.
//!
//! A [`Sampler`] reads a [`Volume`] through a [`Filter`] at a continuous index position
//! `q = (x, y, z)` where integer `q` is a voxel centre. Indices outside the grid are clamped to
//! the border voxel (clamp-to-edge), so the filters stay well defined up to the box faces.
//! The volume is never converted: each tap is read in its native type and widened to f32.
//!
//! NaN voxels propagate: a sample whose stencil touches a NaN voxel is NaN, and the integrators
//! treat NaN samples as empty space.

use crate::volume::{Volume, Voxel};

mod kernels;
mod reads;
mod simd;
#[cfg(feature = "bench")]
mod throughput;
pub use kernels::{fast_floor, Filter};
#[cfg(target_arch = "x86_64")]
pub use reads::Reads;
#[cfg(feature = "bench")]
pub use throughput::{core_clock_ghz, raw_trilinear_rate, Layout};

/// The batch kernel trilinear sampling runs on this machine, in words (for benchmarks):
/// "avx2 loads", "avx2 gathers" or "scalar".
pub fn batch_kernel() -> &'static str {
    #[cfg(target_arch = "x86_64")]
    match reads::chosen() {
        Some(Reads::Loads) => return "avx2 loads",
        Some(Reads::Gathers) => return "avx2 gathers",
        None => {}
    }
    "scalar"
}

/// The eight trilinear taps of eight positions: `(values, weights)`, each `[tap][lane]`.
pub type Taps8 = ([[f32; 8]; 8], [[f32; 8]; 8]);

/// The AVX2 kernels' way of reading voxels, where a sampler may use them.
#[cfg(target_arch = "x86_64")]
type Simd = Option<Reads>;
#[cfg(not(target_arch = "x86_64"))]
type Simd = Option<()>;

/// Reads one volume through one filter.
#[derive(Clone, Copy)]
pub struct Sampler<'a, T: Voxel> {
    data: &'a [T],
    n: [usize; 3],
    /// Elements between neighbours along x, y, z.
    stride: [usize; 3],
    filter: Filter,
    /// How batches read voxels in the AVX2 kernel of this filter (`simd::nearest8`,
    /// `trilinear8` or `cubic8`), where they may use it: the CPU has it, the voxel type is one
    /// it reads, the i32 indices fit, and no axis is a single voxel.
    simd: Simd,
    /// What the AVX2 kernels read, made once: handed to them by reference, not built and
    /// copied onto the stack for every batch.
    #[cfg(target_arch = "x86_64")]
    grid: simd::Grid<'a, T>,
}

/// `simd::$kernel` for the way of reading `$reads` (a const generic of every kernel).
#[cfg(target_arch = "x86_64")]
macro_rules! by_reads {
    ($reads:expr, $kernel:ident($($arg:expr),* $(,)?)) => {
        match $reads {
            Reads::Loads => simd::$kernel::<T, false>($($arg),*),
            Reads::Gathers => simd::$kernel::<T, true>($($arg),*),
        }
    };
}

impl<'a, T: Voxel> Sampler<'a, T> {
    pub fn new(volume: &'a Volume<'_, T>, filter: Filter) -> Self {
        let n = volume.dims();
        let data = volume.data();
        #[cfg(target_arch = "x86_64")]
        let simd = (!n.contains(&1) && data.len() < (i32::MAX as usize) / 4 && simd::supported::<T>())
            .then(reads::chosen)
            .flatten();
        #[cfg(not(target_arch = "x86_64"))]
        let simd = None;
        let stride = [1, n[0], n[0] * n[1]];
        #[cfg(target_arch = "x86_64")]
        let grid = simd::Grid { data, n, sy: stride[1], sz: stride[2] };
        Sampler {
            data,
            n,
            stride,
            filter,
            simd,
            #[cfg(target_arch = "x86_64")]
            grid,
        }
    }

    /// This sampler with its AVX2 kernels reading by `reads` (tests: both ways must give
    /// the same samples); unchanged where it does not use them.
    #[cfg(all(test, target_arch = "x86_64"))]
    pub(crate) fn reading(mut self, reads: Reads) -> Self {
        self.simd = self.simd.map(|_| reads);
        self
    }

    /// What the AVX2 kernels read.
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    fn grid(&self) -> &simd::Grid<'a, T> {
        &self.grid
    }

    pub fn filter(&self) -> Filter {
        self.filter
    }

    pub fn dims(&self) -> [usize; 3] {
        self.n
    }

    /// The value of the voxel at flat index `i` (x fastest).
    #[inline(always)]
    pub fn voxel(&self, i: usize) -> f32 {
        self.data[i].to_f32()
    }

    /// The value at voxel index `(x, y, z)`, clamped into the grid.
    #[inline(always)]
    fn at(&self, x: isize, y: isize, z: isize) -> f32 {
        let cx = x.clamp(0, self.n[0] as isize - 1) as usize;
        let cy = y.clamp(0, self.n[1] as isize - 1) as usize;
        let cz = z.clamp(0, self.n[2] as isize - 1) as usize;
        // SAFETY-free: the clamp keeps the flat index inside the slice.
        self.data[cx + cy * self.stride[1] + cz * self.stride[2]].to_f32()
    }

    /// The reconstructed value at continuous index `q`.
    #[inline(always)]
    pub fn sample(&self, q: [f32; 3]) -> f32 {
        match self.filter {
            Filter::Nearest => self.nearest(q),
            Filter::Trilinear => self.trilinear(q),
            Filter::CatmullRom | Filter::BSpline => {
                let mut acc = 0.0f32;
                self.for_each_tap(q, |v, w| acc += v * w);
                acc
            }
        }
    }

    #[inline(always)]
    fn nearest(&self, q: [f32; 3]) -> f32 {
        // Inside the box q ≥ −½, so truncation is floor; clamping keeps the rest at the edge.
        let i = |t: f32, k: usize| ((t + 0.5).max(0.0) as usize).min(self.n[k] - 1);
        let (x, y, z) = (i(q[0], 0), i(q[1], 1), i(q[2], 2));
        self.data[x + y * self.stride[1] + z * self.stride[2]].to_f32()
    }

    /// Cell origin and blend along one axis: the cell is clamped into the grid once, so the
    /// eight corner reads need no clamping of their own (clamp-to-edge is kept: outside the
    /// grid the blend saturates at 0 or 1, which reads the border voxel).
    #[inline(always)]
    fn cell(&self, t: f32, axis: usize) -> (usize, usize, f32) {
        let n = self.n[axis];
        if n == 1 {
            return (0, 0, 0.0);
        }
        // clamp first, then truncate: for t ≥ 0 truncation is floor (no libm call)
        // (the conversions through i64: unsigned ones take several instructions on the baseline
        // x86-64 target; c is ≥ 0 or NaN, which converts to 0 either way)
        let c = t.clamp(0.0, (n - 1) as i64 as f32);
        let i = (c as i64 as usize).min(n - 2);
        let u = c - i as i64 as f32;
        (i * self.stride[axis], self.stride[axis], u)
    }

    #[inline(always)]
    fn trilinear(&self, q: [f32; 3]) -> f32 {
        let (ox, sx, tx) = self.cell(q[0], 0);
        let (oy, sy, ty) = self.cell(q[1], 1);
        let (oz, sz, tz) = self.cell(q[2], 2);
        let d = self.data;
        let b = ox + oy + oz;
        let r = |i: usize| d[i].to_f32();
        let c000 = r(b);
        let c100 = r(b + sx);
        let c010 = r(b + sy);
        let c110 = r(b + sx + sy);
        let c001 = r(b + sz);
        let c101 = r(b + sx + sz);
        let c011 = r(b + sy + sz);
        let c111 = r(b + sx + sy + sz);
        let c00 = c000 + tx * (c100 - c000);
        let c10 = c010 + tx * (c110 - c010);
        let c01 = c001 + tx * (c101 - c001);
        let c11 = c011 + tx * (c111 - c011);
        let c0 = c00 + ty * (c10 - c00);
        let c1 = c01 + ty * (c11 - c01);
        c0 + tz * (c1 - c0)
    }

    /// `out[i] = self.sample(qs[i])`, bit for bit, for a batch of positions. Trilinear
    /// batches take eight samples at a time with AVX2 where the CPU has them (chosen
    /// at run time, see `simd.rs`); elsewhere, and for the other filters, one at a time.
    #[inline]
    pub fn sample_batch(&self, qs: &[[f32; 3]], out: &mut [f32]) {
        let n = qs.len().min(out.len());
        let mut i = 0;
        if self.simd.is_some() {
            while i + 8 <= n {
                let mut c = [[0.0f32; 8]; 3];
                for l in 0..8 {
                    for k in 0..3 {
                        c[k][l] = qs[i + l][k];
                    }
                }
                let mut o = [0.0f32; 8];
                self.sample8(&c, &mut o);
                out[i..i + 8].copy_from_slice(&o);
                i += 8;
            }
        }
        for j in i..n {
            out[j] = self.sample(qs[j]);
        }
    }

    /// `out[l] = self.sample([q[0][l], q[1][l], q[2][l]])`, bit for bit: eight positions laid
    /// out by axis (what a ray's batch of samples computes directly), with the filter's AVX2
    /// kernel where the CPU has it.
    #[inline(always)]
    pub fn sample8(&self, q: &[[f32; 8]; 3], out: &mut [f32; 8]) {
        #[cfg(target_arch = "x86_64")]
        if let Some(reads) = self.simd {
            let g = self.grid();
            // SAFETY: AVX2 is present, T is supported and the indices fit in i32. Every read
            // lies inside the data: trilinear cells and nearest voxels are clamped into the
            // grid (a byte type's last row, or a narrow type's last voxel, read from the data's
            // last four bytes where a read would pass the end); the cubic kernel reads only
            // where every lane's stencil lies inside the grid, and gives None elsewhere.
            unsafe {
                match self.filter {
                    Filter::Trilinear => return by_reads!(reads, trilinear8(g, q, out)),
                    Filter::Nearest => return by_reads!(reads, nearest8(g, q, out)),
                    Filter::CatmullRom | Filter::BSpline => {
                        let bspline = self.filter == Filter::BSpline;
                        if let Some(v) = by_reads!(reads, cubic8(g, q, bspline)) {
                            *out = v;
                            return;
                        }
                    }
                }
            }
        }
        for l in 0..8 {
            out[l] = self.sample([q[0][l], q[1][l], q[2][l]]);
        }
    }

    /// The taps [`for_each_tap`](Self::for_each_tap) gives at eight positions laid out by
    /// axis, bit for bit, as `(values, weights)` indexed `[tap][lane]`: where this is a
    /// trilinear sampler with the AVX2 kernels; else `None`.
    #[inline]
    pub fn trilinear_taps8(&self, q: &[[f32; 8]; 3]) -> Option<Taps8> {
        #[cfg(target_arch = "x86_64")]
        if let Some(reads) = self.simd.filter(|_| self.filter == Filter::Trilinear) {
            // SAFETY: AVX2 is present, T is supported and the indices fit in i32; every tap is
            // clamped into the grid
            return Some(unsafe { by_reads!(reads, taps8(self.grid(), q)) });
        }
        let _ = q;
        None
    }

    /// [`for_each_tap`](Self::for_each_tap) at eight positions laid out by axis: calls
    /// `f(values, weights)` for each tap of the stencil, in its order, each lane's values and
    /// weights bit for bit those of `for_each_tap` at that lane's position. Trilinear taps
    /// come from the AVX2 kernel where there is one; the others are read lane by lane (what
    /// a batch gains is looking them up eight at a time).
    #[inline]
    pub fn for_each_tap8(&self, q: &[[f32; 8]; 3], mut f: impl FnMut(&[f32; 8], &[f32; 8])) {
        if let Some((vals, ws)) = self.trilinear_taps8(q) {
            for (v, w) in vals.iter().zip(&ws) {
                f(v, w);
            }
            return;
        }
        let axis = |k: usize| -> [([isize; 4], [f32; 4], usize); 8] {
            std::array::from_fn(|l| self.filter.taps(q[k][l]))
        };
        let (tx, ty, tz) = (axis(0), axis(1), axis(2));
        // (a filter's tap count is the same at every position)
        let (nx, ny, nz) = (tx[0].2, ty[0].2, tz[0].2);
        for c in 0..nz {
            for b in 0..ny {
                let wyz: [f32; 8] = std::array::from_fn(|l| ty[l].1[b] * tz[l].1[c]);
                for a in 0..nx {
                    let v = std::array::from_fn(|l| self.at(tx[l].0[a], ty[l].0[b], tz[l].0[c]));
                    let w = std::array::from_fn(|l| tx[l].1[a] * wyz[l]);
                    f(&v, &w);
                }
            }
        }
    }

    /// Calls `f(value, weight)` for every voxel in the filter's stencil at `q`. The weights sum
    /// to one. Pre-classification uses this to classify the voxels before interpolating.
    #[inline]
    pub fn for_each_tap(&self, q: [f32; 3], mut f: impl FnMut(f32, f32)) {
        let (ix, wx, nx) = self.filter.taps(q[0]);
        let (iy, wy, ny) = self.filter.taps(q[1]);
        let (iz, wz, nz) = self.filter.taps(q[2]);
        for c in 0..nz {
            for b in 0..ny {
                let wyz = wy[b] * wz[c];
                for a in 0..nx {
                    f(self.at(ix[a], iy[b], iz[c]), wx[a] * wyz);
                }
            }
        }
    }

    /// [`central_difference`](Self::central_difference) at eight positions laid out by axis,
    /// bit for bit: six calls of [`sample8`](Self::sample8), one per shifted position, instead
    /// of one call per position (worth it when most of a batch's lanes need a gradient).
    #[inline]
    pub fn central_difference8(&self, q: &[[f32; 8]; 3]) -> [[f32; 8]; 3] {
        #[cfg(target_arch = "x86_64")]
        if let Some(reads) =
            self.simd.filter(|_| self.filter == Filter::Trilinear && std::mem::size_of::<T>() <= 2)
        {
            // SAFETY: AVX2 is present, T is an 8- or 16-bit type and the indices fit in i32;
            // the kernel reads only where every lane is well inside the grid
            let g = unsafe { by_reads!(reads, central_difference8(self.grid(), q)) };
            if let Some(g) = g {
                return g;
            }
        }
        let mut g = [[0.0f32; 8]; 3];
        for k in 0..3 {
            let (mut plus, mut minus) = (*q, *q);
            for l in 0..8 {
                plus[k][l] += 1.0;
                minus[k][l] -= 1.0;
            }
            let (mut a, mut b) = ([0.0f32; 8], [0.0f32; 8]);
            self.sample8(&plus, &mut a);
            self.sample8(&minus, &mut b);
            for l in 0..8 {
                g[k][l] = 0.5 * (a[l] - b[l]);
            }
        }
        g
    }

    /// Central differences of the reconstructed field, one voxel apart, per unit index: the
    /// caller divides by the spacing to get a local-frame gradient in value per mm.
    #[inline]
    pub fn central_difference(&self, q: [f32; 3]) -> [f32; 3] {
        // the six samples as one batch of eight (one AVX2 kernel call for trilinear; the
        // last two are spare), each exactly `sample`
        let mut qs = [[q[0]; 8], [q[1]; 8], [q[2]; 8]];
        for (k, qk) in qs.iter_mut().enumerate() {
            qk[2 * k] += 1.0;
            qk[2 * k + 1] -= 1.0;
        }
        let mut v = [0.0f32; 8];
        self.sample8(&qs, &mut v);
        [0.5 * (v[0] - v[1]), 0.5 * (v[2] - v[3]), 0.5 * (v[4] - v[5])]
    }
}

#[cfg(test)]
mod tests;
