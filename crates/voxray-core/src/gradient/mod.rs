//! Gradients of the reconstructed field: forward, backward and central differences, and the
//! 3×3×3 Sobel operator.
//!
//! Differences are taken in index space (one voxel apart), divided by the per-axis spacing
//! (a gradient in the volume's local frame, value per mm) and rotated by the direction matrix
//! into the world. So a linear ramp f = a·x + b·y + c·z in world mm has gradient (a, b, c) under
//! any spacing and orientation. Normals are n = −∇f/|∇f|: they point out of objects brighter
//! than their surroundings.

// Stencil loops index the weights and the offsets with the same counter.
#![allow(clippy::needless_range_loop)]

use rayon::prelude::*;

use crate::math::M3;
use crate::sampler::Sampler;
use crate::volume::{Volume, Voxel};

mod cache;
pub use cache::{GradientCache, GRADIENT_CACHE_BYTES_PER_VOXEL};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GradientScheme {
    /// f(x + h) − f(x): first order.
    Forward,
    /// f(x) − f(x − h): first order.
    Backward,
    /// (f(x + h) − f(x − h)) / 2: second order.
    Central,
    /// Central differences smoothed by [1 2 1] across the other two axes (27 taps): second
    /// order, less sensitive to noise.
    Sobel,
}

/// Turns index-space partial derivatives into a world-space gradient.
#[derive(Debug, Clone, Copy)]
pub struct GradientFrame {
    inv_spacing: [f32; 3],
    /// Row-major direction matrix (columns: world directions of the index axes).
    direction: [[f32; 3]; 3],
}

impl GradientFrame {
    pub fn new(spacing: [f64; 3], direction: &M3) -> Self {
        let mut d = [[0.0f32; 3]; 3];
        for r in 0..3 {
            for c in 0..3 {
                d[r][c] = direction[r][c] as f32;
            }
        }
        GradientFrame {
            inv_spacing: [(1.0 / spacing[0]) as f32, (1.0 / spacing[1]) as f32, (1.0 / spacing[2]) as f32],
            direction: d,
        }
    }

    /// [`to_world`](Self::to_world) of eight gradients laid out by axis, bit for bit (the
    /// same products and sums, lane by lane, so that they vectorise).
    #[inline(always)]
    pub fn to_world8(&self, g: &[[f32; 8]; 3]) -> [[f32; 8]; 3] {
        let mut l = [[0.0f32; 8]; 3];
        for k in 0..3 {
            for i in 0..8 {
                l[k][i] = g[k][i] * self.inv_spacing[k];
            }
        }
        let d = &self.direction;
        let mut w = [[0.0f32; 8]; 3];
        for r in 0..3 {
            for i in 0..8 {
                w[r][i] = d[r][0] * l[0][i] + d[r][1] * l[1][i] + d[r][2] * l[2][i];
            }
        }
        w
    }

    /// World gradient from per-voxel index differences.
    #[inline(always)]
    pub fn to_world(&self, g: [f32; 3]) -> [f32; 3] {
        let l = [g[0] * self.inv_spacing[0], g[1] * self.inv_spacing[1], g[2] * self.inv_spacing[2]];
        let d = &self.direction;
        [
            d[0][0] * l[0] + d[0][1] * l[1] + d[0][2] * l[2],
            d[1][0] * l[0] + d[1][1] * l[1] + d[1][2] * l[2],
            d[2][0] * l[0] + d[2][1] * l[1] + d[2][2] * l[2],
        ]
    }

    /// Local-frame magnitude only (rotation keeps lengths): value per mm.
    #[inline(always)]
    pub fn magnitude(&self, g: [f32; 3]) -> f32 {
        let l = [g[0] * self.inv_spacing[0], g[1] * self.inv_spacing[1], g[2] * self.inv_spacing[2]];
        (l[0] * l[0] + l[1] * l[1] + l[2] * l[2]).sqrt()
    }
}

/// Where an integrator gets its world-space gradients: computed on the fly through the
/// reconstruction filter, or read from a precomputed [`GradientCache`].
#[derive(Debug, Clone, Copy)]
pub enum GradientSource<'a> {
    OnTheFly(GradientScheme, GradientFrame),
    Cached(&'a GradientCache),
}

impl GradientSource<'_> {
    /// The world-space gradient (value per mm) at continuous index `q`.
    #[inline(always)]
    pub fn world<T: Voxel>(&self, s: &Sampler<'_, T>, q: [f32; 3]) -> [f32; 3] {
        match self {
            GradientSource::OnTheFly(scheme, frame) => frame.to_world(index_gradient(s, q, *scheme)),
            GradientSource::Cached(c) => c.sample(q),
        }
    }
}

/// Index-space partial derivatives of the reconstructed field at continuous position `q`.
#[inline]
pub fn index_gradient<T: Voxel>(s: &Sampler<'_, T>, q: [f32; 3], scheme: GradientScheme) -> [f32; 3] {
    let at = |dx: f32, dy: f32, dz: f32| s.sample([q[0] + dx, q[1] + dy, q[2] + dz]);
    match scheme {
        GradientScheme::Central => s.central_difference(q),
        GradientScheme::Forward => {
            let c = s.sample(q);
            [at(1.0, 0.0, 0.0) - c, at(0.0, 1.0, 0.0) - c, at(0.0, 0.0, 1.0) - c]
        }
        GradientScheme::Backward => {
            let c = s.sample(q);
            [c - at(-1.0, 0.0, 0.0), c - at(0.0, -1.0, 0.0), c - at(0.0, 0.0, -1.0)]
        }
        GradientScheme::Sobel => {
            const W: [f32; 3] = [1.0, 2.0, 1.0];
            let mut g = [0.0f32; 3];
            for c in 0..3 {
                for b in 0..3 {
                    for a in 0..3 {
                        let v = at(a as f32 - 1.0, b as f32 - 1.0, c as f32 - 1.0);
                        g[0] += (a as f32 - 1.0) * W[b] * W[c] * v;
                        g[1] += (b as f32 - 1.0) * W[a] * W[c] * v;
                        g[2] += (c as f32 - 1.0) * W[a] * W[b] * v;
                    }
                }
            }
            [g[0] / 32.0, g[1] / 32.0, g[2] / 32.0]
        }
    }
}

/// [`index_gradient`] at eight positions laid out by axis, bit for bit: each shifted sample
/// of the scheme taken for the eight at once (`Sampler::sample8`; the shared-row kernel for
/// central differences), and summed lane by lane in the scalar order. Sobel's 27 samples per
/// position cost 27 batches for eight positions instead of 216 single samples.
pub fn index_gradient8<T: Voxel>(
    s: &Sampler<'_, T>,
    q: &[[f32; 8]; 3],
    scheme: GradientScheme,
) -> [[f32; 8]; 3] {
    let at = |dx: f32, dy: f32, dz: f32| -> [f32; 8] {
        let mut p = *q;
        for l in 0..8 {
            p[0][l] += dx;
            p[1][l] += dy;
            p[2][l] += dz;
        }
        let mut v = [0.0f32; 8];
        s.sample8(&p, &mut v);
        v
    };
    let lanes = |f: &dyn Fn(usize) -> [f32; 3]| -> [[f32; 8]; 3] {
        let mut g = [[0.0f32; 8]; 3];
        for l in 0..8 {
            let x = f(l);
            for k in 0..3 {
                g[k][l] = x[k];
            }
        }
        g
    };
    match scheme {
        GradientScheme::Central => s.central_difference8(q),
        GradientScheme::Forward => {
            let (c, x, y, z) = (at(0.0, 0.0, 0.0), at(1.0, 0.0, 0.0), at(0.0, 1.0, 0.0), at(0.0, 0.0, 1.0));
            lanes(&|l| [x[l] - c[l], y[l] - c[l], z[l] - c[l]])
        }
        GradientScheme::Backward => {
            let (c, x, y, z) =
                (at(0.0, 0.0, 0.0), at(-1.0, 0.0, 0.0), at(0.0, -1.0, 0.0), at(0.0, 0.0, -1.0));
            lanes(&|l| [c[l] - x[l], c[l] - y[l], c[l] - z[l]])
        }
        GradientScheme::Sobel => {
            const W: [f32; 3] = [1.0, 2.0, 1.0];
            let mut g = [[0.0f32; 8]; 3];
            for c in 0..3 {
                for b in 0..3 {
                    for a in 0..3 {
                        let v = at(a as f32 - 1.0, b as f32 - 1.0, c as f32 - 1.0);
                        for l in 0..8 {
                            g[0][l] += (a as f32 - 1.0) * W[b] * W[c] * v[l];
                            g[1][l] += (b as f32 - 1.0) * W[a] * W[c] * v[l];
                            g[2][l] += (c as f32 - 1.0) * W[a] * W[b] * v[l];
                        }
                    }
                }
            }
            for gk in &mut g {
                for x in gk.iter_mut() {
                    *x /= 32.0;
                }
            }
            g
        }
    }
}

/// The index-space difference of one voxel along `axis` under `scheme`, with the border rule
/// of [`grid_gradient`].
#[inline]
fn voxel_difference<T: Voxel>(
    volume: &Volume<'_, T>,
    p: [isize; 3],
    k: usize,
    scheme: GradientScheme,
) -> f32 {
    let dims = volume.dims();
    let val = |q: [isize; 3]| {
        let c = |i: isize, m: usize| i.clamp(0, m as isize - 1) as usize;
        volume.get(c(q[0], dims[0]), c(q[1], dims[1]), c(q[2], dims[2])).to_f32()
    };
    let step = |o: isize| {
        let mut q = p;
        q[k] += o;
        q
    };
    let n = dims[k] as isize;
    match scheme {
        GradientScheme::Forward => val(step(1)) - val(p),
        GradientScheme::Backward => val(p) - val(step(-1)),
        GradientScheme::Central => {
            if n == 1 {
                0.0
            } else if p[k] == 0 {
                val(step(1)) - val(p)
            } else if p[k] == n - 1 {
                val(p) - val(step(-1))
            } else {
                0.5 * (val(step(1)) - val(step(-1)))
            }
        }
        GradientScheme::Sobel => {
            const W: [f32; 3] = [1.0, 2.0, 1.0];
            let (a, b) = ((k + 1) % 3, (k + 2) % 3);
            let mut acc = 0.0;
            for i in 0..3 {
                for j in 0..3 {
                    let mut hi = p;
                    let mut lo = p;
                    hi[k] += 1;
                    lo[k] -= 1;
                    hi[a] += i as isize - 1;
                    lo[a] += i as isize - 1;
                    hi[b] += j as isize - 1;
                    lo[b] += j as isize - 1;
                    acc += W[i] * W[j] * (val(hi) - val(lo));
                }
            }
            acc / 32.0
        }
    }
}

/// The world-space gradient of voxel `(x, y, z)`.
#[inline]
pub fn voxel_gradient<T: Voxel>(
    volume: &Volume<'_, T>,
    frame: &GradientFrame,
    x: usize,
    y: usize,
    z: usize,
    scheme: GradientScheme,
) -> [f32; 3] {
    let p = [x as isize, y as isize, z as isize];
    frame.to_world([0, 1, 2].map(|k| voxel_difference(volume, p, k, scheme)))
}

/// The world-space gradient at every voxel centre: `3 × nz × ny × nx` floats, component-major
/// (all x components, then y, then z). Central differences become one-sided at the border
/// faces (as numpy.gradient does), so a linear ramp is exact everywhere; the other schemes
/// clamp to the edge voxel.
pub fn grid_gradient<T: Voxel>(volume: &Volume<'_, T>, scheme: GradientScheme) -> Vec<f32> {
    let [nx, ny, nz] = volume.dims();
    let g = volume.geometry();
    let frame = GradientFrame::new(g.spacing, &g.direction);
    let n = nx * ny * nz;
    let slab = nx * ny;
    let mut out = vec![0.0f32; 3 * n];
    let (gx, rest) = out.split_at_mut(n);
    let (gy, gz) = rest.split_at_mut(n);
    gx.par_chunks_mut(slab).zip(gy.par_chunks_mut(slab)).zip(gz.par_chunks_mut(slab)).enumerate().for_each(
        |(z, ((sx, sy), sz))| {
            for y in 0..ny {
                for x in 0..nx {
                    let w = voxel_gradient(volume, &frame, x, y, z, scheme);
                    let i = y * nx + x;
                    sx[i] = w[0];
                    sy[i] = w[1];
                    sz[i] = w[2];
                }
            }
        },
    );
    debug_assert_eq!(nz * slab, n);
    out
}

#[cfg(test)]
mod tests;
