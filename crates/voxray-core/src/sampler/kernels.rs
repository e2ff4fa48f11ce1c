//! One-dimensional reconstruction kernels; 3D filters are their tensor products.

/// `floor` without a libm call: the x86-64 baseline has no SSE4.1 `roundss`, and `f32::floor`
/// compiles to a function call there, in the ray loop's innermost path. Exact for |t| < 2³¹.
#[inline(always)]
pub fn fast_floor(t: f32) -> f32 {
    let i = t as i32 as f32;
    if i > t {
        i - 1.0
    } else {
        i
    }
}

/// How the field is reconstructed between voxel centres.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Filter {
    /// The voxel model: the value of the nearest voxel centre (1 tap per axis).
    Nearest,
    /// The cell model: trilinear interpolation of the 8 corners (2 taps per axis). Reproduces
    /// linear functions exactly.
    Trilinear,
    /// Interpolating cubic convolution (Catmull–Rom, Keys a = −½), C¹, 4 taps per axis.
    /// Reproduces polynomials up to degree 2 exactly (approximation order 3).
    CatmullRom,
    /// The smoothing (approximating) uniform cubic B-spline, C², 4 taps per axis. Reproduces
    /// linear functions exactly; it blurs, so it does not pass through the samples.
    BSpline,
}

impl Filter {
    /// Half the stencil width in voxels: how far outside a point the filter reads.
    pub fn support(self) -> f32 {
        match self {
            Filter::Nearest => 0.5,
            Filter::Trilinear => 1.0,
            Filter::CatmullRom | Filter::BSpline => 2.0,
        }
    }

    /// Whether every sample among voxels of one value is that value, to the bit: a nearest
    /// sample reads one of them, and a trilinear blend of equal corners `a + t·(a − a)` is `a`;
    /// a cubic filter's weighted sum of equal taps can round off it. (What lets the average
    /// sum a stretch of one value in closed form.)
    pub fn keeps_constants(self) -> bool {
        matches!(self, Filter::Nearest | Filter::Trilinear)
    }

    /// How far a sample can leave the range of the voxels it reads, as a fraction of that
    /// range: Catmull–Rom's negative lobes overshoot by up to (1.25³ − 1)/2; the other filters
    /// have non-negative weights and never leave it.
    pub fn overshoot(self) -> f32 {
        match self {
            Filter::CatmullRom => (1.25f32.powi(3) - 1.0) / 2.0,
            _ => 0.0,
        }
    }

    /// Taps along one axis at continuous index `t`: (indices, weights, count). Indices may lie
    /// outside the grid; the sampler clamps them.
    #[inline(always)]
    pub fn taps(self, t: f32) -> ([isize; 4], [f32; 4], usize) {
        match self {
            Filter::Nearest => ([fast_floor(t + 0.5) as isize, 0, 0, 0], [1.0, 0.0, 0.0, 0.0], 1),
            Filter::Trilinear => {
                let f = fast_floor(t);
                let u = t - f;
                let i = f as isize;
                ([i, i + 1, 0, 0], [1.0 - u, u, 0.0, 0.0], 2)
            }
            Filter::CatmullRom => {
                let f = fast_floor(t);
                let u = t - f;
                let i = f as isize;
                let (u2, u3) = (u * u, u * u * u);
                let w = [
                    0.5 * (-u3 + 2.0 * u2 - u),
                    0.5 * (3.0 * u3 - 5.0 * u2 + 2.0),
                    0.5 * (-3.0 * u3 + 4.0 * u2 + u),
                    0.5 * (u3 - u2),
                ];
                ([i - 1, i, i + 1, i + 2], w, 4)
            }
            Filter::BSpline => {
                let f = fast_floor(t);
                let u = t - f;
                let i = f as isize;
                let (u2, u3) = (u * u, u * u * u);
                let v = 1.0 - u;
                let w = [
                    v * v * v / 6.0,
                    (3.0 * u3 - 6.0 * u2 + 4.0) / 6.0,
                    (-3.0 * u3 + 3.0 * u2 + 3.0 * u + 1.0) / 6.0,
                    u3 / 6.0,
                ];
                ([i - 1, i, i + 1, i + 2], w, 4)
            }
        }
    }
}
