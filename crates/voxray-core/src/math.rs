//! Small fixed-size linear algebra. Geometry is set up in f64 (cameras, transforms) and the
//! hot loops run in f32; both use plain arrays so that no external crate sets the layout.

pub type V3 = [f64; 3];

#[inline]
pub fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
#[inline]
pub fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
#[inline]
pub fn scale(a: V3, s: f64) -> V3 {
    [a[0] * s, a[1] * s, a[2] * s]
}
/// A point or direction in single precision (the integrators' index space).
#[inline]
pub fn f32x3(v: V3) -> [f32; 3] {
    [v[0] as f32, v[1] as f32, v[2] as f32]
}
// (the same operations in f32, for the hot loops)
#[inline(always)]
pub fn add3(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
#[inline(always)]
pub fn sub3(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
#[inline(always)]
pub fn dot3(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
#[inline(always)]
pub fn cross3(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}
#[inline]
pub fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
#[inline]
pub fn cross(a: V3, b: V3) -> V3 {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}
#[inline]
pub fn norm(a: V3) -> f64 {
    dot(a, a).sqrt()
}
/// `a / |a|`; the zero vector stays zero.
#[inline]
pub fn normalize(a: V3) -> V3 {
    let n = norm(a);
    if n > 0.0 {
        scale(a, 1.0 / n)
    } else {
        a
    }
}

/// A 3×3 matrix stored row-major: `m[row][col]`.
pub type M3 = [[f64; 3]; 3];

pub const IDENTITY: M3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

#[inline]
pub fn mat_vec(m: &M3, v: V3) -> V3 {
    [dot(m[0], v), dot(m[1], v), dot(m[2], v)]
}
/// `mᵀ · v`.
#[inline]
pub fn mat_t_vec(m: &M3, v: V3) -> V3 {
    [
        m[0][0] * v[0] + m[1][0] * v[1] + m[2][0] * v[2],
        m[0][1] * v[0] + m[1][1] * v[1] + m[2][1] * v[2],
        m[0][2] * v[0] + m[1][2] * v[1] + m[2][2] * v[2],
    ]
}

pub fn transpose(m: &M3) -> M3 {
    let mut t = [[0.0; 3]; 3];
    for (r, row) in m.iter().enumerate() {
        for (c, &x) in row.iter().enumerate() {
            t[c][r] = x;
        }
    }
    t
}

pub fn mat_mul(a: &M3, b: &M3) -> M3 {
    let mut out = [[0.0; 3]; 3];
    for (r, row) in out.iter_mut().enumerate() {
        for (c, x) in row.iter_mut().enumerate() {
            *x = (0..3).map(|k| a[r][k] * b[k][c]).sum();
        }
    }
    out
}

pub fn det(m: &M3) -> f64 {
    dot(m[0], cross(m[1], m[2]))
}

/// Rotation by `angle` radians about the unit `axis`, right-handed (Rodrigues' formula).
pub fn rotation(axis: V3, angle: f64) -> M3 {
    let [x, y, z] = normalize(axis);
    let (s, c) = angle.sin_cos();
    let t = 1.0 - c;
    [
        [t * x * x + c, t * x * y - s * z, t * x * z + s * y],
        [t * x * y + s * z, t * y * y + c, t * y * z - s * x],
        [t * x * z - s * y, t * y * z + s * x, t * z * z + c],
    ]
}

/// Largest deviation of `mᵀm` from the identity: 0 for an orthonormal matrix.
pub fn orthonormality_error(m: &M3) -> f64 {
    let p = mat_mul(&transpose(m), m);
    let mut e: f64 = 0.0;
    for (r, row) in p.iter().enumerate() {
        for (c, &x) in row.iter().enumerate() {
            let want = if r == c { 1.0 } else { 0.0 };
            e = e.max((x - want).abs());
        }
    }
    e
}

/// The next f32 toward +∞ (`f32::next_up`, stable only since Rust 1.86); NaN and +∞ stay.
pub fn next_up(x: f32) -> f32 {
    if x.is_nan() || x == f32::INFINITY {
        return x;
    }
    let b = x.to_bits();
    let b = if x == 0.0 {
        1
    } else if x > 0.0 {
        b + 1
    } else {
        b - 1
    };
    f32::from_bits(b)
}

/// The next f32 toward −∞; NaN and −∞ stay.
pub fn next_down(x: f32) -> f32 {
    -next_up(-x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn next_up_and_down_are_the_neighbouring_floats() {
        for x in [0.0f32, -0.0, 1.0, -1.0, 3.5e-38, -7.25e12, f32::MAX, f32::MIN_POSITIVE, 1e-45] {
            let (u, d) = (next_up(x), next_down(x));
            assert!(u > x && d < x, "{x}: {d} {u}");
            // nothing lies between: the midpoints round to an end
            for (a, b) in [(x, u), (d, x)] {
                let m = ((f64::from(a) + f64::from(b)) / 2.0) as f32;
                assert!(m == a || m == b, "{a} {b}");
            }
            assert_eq!(next_down(u), if x == 0.0 { 0.0 } else { x });
        }
        assert_eq!(next_up(f32::INFINITY), f32::INFINITY);
        assert_eq!(next_down(f32::NEG_INFINITY), f32::NEG_INFINITY);
        assert!(next_up(f32::NAN).is_nan());
    }

    #[test]
    fn rotation_is_right_handed() {
        let r = rotation([0.0, 0.0, 1.0], std::f64::consts::FRAC_PI_2);
        let v = mat_vec(&r, [1.0, 0.0, 0.0]);
        assert!((v[0]).abs() < 1e-12 && (v[1] - 1.0).abs() < 1e-12);
        assert!(orthonormality_error(&r) < 1e-12);
        assert!((det(&r) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn transpose_inverts_rotation() {
        let r = rotation([1.0, 2.0, 3.0], 0.7);
        let v = [0.3, -1.0, 2.0];
        let back = mat_t_vec(&r, mat_vec(&r, v));
        for k in 0..3 {
            assert!((back[k] - v[k]).abs() < 1e-12);
        }
    }
}
