//! Local illumination: Lambert and Blinn–Phong with one directional light.
//!
//! Shading is two-sided: the normal is turned toward the viewer first, so a surface looks the
//! same whichever side of the iso-value is inside.

use crate::math::{self, dot3, V3};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShadingModel {
    None,
    /// colour · (ambient + diffuse · max(0, n·l))
    Lambert,
    /// Lambert plus a white specular term specular · max(0, n·h)^shininess (Blinn 1977).
    Phong,
}

/// Where the directional light comes from: the unit vector *toward* the light.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Light {
    /// Along the view direction, from the camera.
    Headlight,
    /// In camera space: x right, y up, z toward the viewer (out of the screen).
    Camera(V3),
    /// In world space (LPS mm).
    World(V3),
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shading {
    pub model: ShadingModel,
    pub ambient: f32,
    pub diffuse: f32,
    pub specular: f32,
    pub shininess: f32,
    pub light: Light,
}

impl Shading {
    pub const NONE: Shading = Shading {
        model: ShadingModel::None,
        ambient: 0.0,
        diffuse: 1.0,
        specular: 0.0,
        shininess: 1.0,
        light: Light::Headlight,
    };

    /// Pure Lambert: the diffuse term alone, so a headlit sphere shows cos θ.
    pub fn lambert() -> Self {
        Shading { model: ShadingModel::Lambert, ambient: 0.0, diffuse: 1.0, ..Self::NONE }
    }

    pub fn phong() -> Self {
        Shading {
            model: ShadingModel::Phong,
            ambient: 0.15,
            diffuse: 0.75,
            specular: 0.3,
            shininess: 32.0,
            light: Light::Headlight,
        }
    }

    /// The default material of `model`: [`Self::NONE`], [`Self::lambert`] or [`Self::phong`].
    pub fn of(model: ShadingModel) -> Self {
        match model {
            ShadingModel::None => Self::NONE,
            ShadingModel::Lambert => Self::lambert(),
            ShadingModel::Phong => Self::phong(),
        }
    }

    pub fn is_on(&self) -> bool {
        self.model != ShadingModel::None
    }

    /// The light direction in the world for a camera with basis (right, up, forward).
    pub fn light_dir(&self, right: V3, up: V3, forward: V3) -> [f32; 3] {
        let l = match self.light {
            Light::Headlight => math::scale(forward, -1.0),
            Light::Camera(d) => math::add(
                math::add(math::scale(right, d[0]), math::scale(up, d[1])),
                math::scale(forward, -d[2]),
            ),
            Light::World(d) => d,
        };
        math::f32x3(math::normalize(l))
    }
}

/// Shades `color` at a point with unit normal `n`, unit vector `v` toward the viewer and unit
/// `l` toward the light.
#[inline]
pub fn shade(s: &Shading, color: [f32; 3], n: [f32; 3], v: [f32; 3], l: [f32; 3]) -> [f32; 3] {
    let (diff, spec) = shade_terms(s, n, v, l);
    [color[0] * diff + spec, color[1] * diff + spec, color[2] * diff + spec]
}

/// The shaded colour is `color · diff + spec` (a white highlight): returns `(diff, spec)`.
/// Being affine in the colour, shading can be applied to premultiplied colours too.
#[inline]
pub fn shade_terms(s: &Shading, n: [f32; 3], v: [f32; 3], l: [f32; 3]) -> (f32, f32) {
    if s.model == ShadingModel::None {
        return (1.0, 0.0);
    }
    let n = if dot3(n, v) < 0.0 { [-n[0], -n[1], -n[2]] } else { n };
    let diff = s.ambient + s.diffuse * dot3(n, l).max(0.0);
    let mut spec = 0.0;
    if s.model == ShadingModel::Phong && s.specular > 0.0 {
        let h = [l[0] + v[0], l[1] + v[1], l[2] + v[2]];
        let hn = dot3(h, h).sqrt();
        if hn > 0.0 {
            let c = (dot3(n, h) / hn).max(0.0);
            // an integer exponent (the usual case) by repeated squaring: a few products
            // instead of a logarithm and an exponential per sample (written out, the order
            // of `powi`'s, so that no library call is left in the sample loop: neither the
            // integer test's `fract` nor `powi` itself inlines on the baseline x86-64 target)
            let k = s.shininess as u32;
            let p = if s.shininess <= 1024.0 && k as f32 == s.shininess {
                let (mut e, mut b, mut p) = (k, c, 1.0f32);
                while e > 0 {
                    if e & 1 == 1 {
                        p *= b;
                    }
                    b *= b;
                    e >>= 1;
                }
                p
            } else {
                c.powf(s.shininess)
            };
            spec = s.specular * p;
        }
    }
    (diff, spec)
}

/// [`shade_terms`] of eight unit normals laid out by axis, bit for bit: the same operations
/// lane by lane, the branches on a normal turned into selects, so that they vectorise.
#[inline(always)]
pub fn shade_terms8(s: &Shading, n: &[[f32; 8]; 3], v: [f32; 3], l: [f32; 3]) -> ([f32; 8], [f32; 8]) {
    if s.model == ShadingModel::None {
        return ([1.0; 8], [0.0; 8]);
    }
    let mut nn = *n;
    let mut diff = [0.0f32; 8];
    for i in 0..8 {
        let flip = n[0][i] * v[0] + n[1][i] * v[1] + n[2][i] * v[2] < 0.0;
        for k in 0..3 {
            nn[k][i] = if flip { -n[k][i] } else { n[k][i] };
        }
        let nl = nn[0][i] * l[0] + nn[1][i] * l[1] + nn[2][i] * l[2];
        diff[i] = s.ambient + s.diffuse * nl.max(0.0);
    }
    let mut spec = [0.0f32; 8];
    if s.model == ShadingModel::Phong && s.specular > 0.0 {
        let h = [l[0] + v[0], l[1] + v[1], l[2] + v[2]];
        let hn = dot3(h, h).sqrt();
        if hn > 0.0 {
            let mut c = [0.0f32; 8];
            for i in 0..8 {
                c[i] = ((nn[0][i] * h[0] + nn[1][i] * h[1] + nn[2][i] * h[2]) / hn).max(0.0);
            }
            let k = s.shininess as u32;
            let p = if s.shininess <= 1024.0 && k as f32 == s.shininess {
                // (`shade_terms`'s squaring, bit by bit of the exponent, all lanes at once)
                let (mut e, mut b, mut p) = (k, c, [1.0f32; 8]);
                while e > 0 {
                    if e & 1 == 1 {
                        for i in 0..8 {
                            p[i] *= b[i];
                        }
                    }
                    for bi in b.iter_mut() {
                        *bi *= *bi;
                    }
                    e >>= 1;
                }
                p
            } else {
                c.map(|x| x.powf(s.shininess))
            };
            for i in 0..8 {
                spec[i] = s.specular * p[i];
            }
        }
    }
    (diff, spec)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    #[allow(clippy::needless_range_loop)] // (lanes laid out by axis)
    fn eight_at_a_time_is_bit_for_bit_one_at_a_time() {
        let mut seed = 7u32;
        let mut r = || crate::testutil::lcg(&mut seed) * 2.0 - 1.0;
        let unit = |v: [f32; 3]| {
            let l = dot3(v, v).sqrt();
            [v[0] / l, v[1] / l, v[2] / l]
        };
        for s in [
            Shading::NONE,
            Shading::lambert(),
            Shading::phong(),
            Shading { shininess: 7.5, ..Shading::phong() },
            Shading { shininess: 1.0, specular: 0.8, ambient: 0.0, ..Shading::phong() },
        ] {
            for _ in 0..200 {
                let v = unit([r(), r(), r()]);
                let l = unit([r(), r(), r()]);
                let mut n = [[0.0f32; 8]; 3];
                for i in 0..8 {
                    let ni = unit([r(), r(), r()]);
                    for k in 0..3 {
                        n[k][i] = ni[k];
                    }
                }
                let (d8, s8) = shade_terms8(&s, &n, v, l);
                for i in 0..8 {
                    let (d, sp) = shade_terms(&s, [n[0][i], n[1][i], n[2][i]], v, l);
                    assert_eq!((d8[i].to_bits(), s8[i].to_bits()), (d.to_bits(), sp.to_bits()), "{s:?}");
                }
            }
        }
    }

    #[test]
    fn lambert_is_cosine_and_two_sided() {
        let s = Shading::lambert();
        let l = [0.0, 0.0, 1.0];
        let v = l;
        let th = 0.6f32;
        let n = [th.sin(), 0.0, th.cos()];
        let c = shade(&s, [1.0, 0.5, 0.25], n, v, l);
        assert!((c[0] - th.cos()).abs() < 1e-6 && (c[1] - 0.5 * th.cos()).abs() < 1e-6);
        let flipped = shade(&s, [1.0, 0.5, 0.25], [-n[0], -n[1], -n[2]], v, l);
        assert_eq!(c, flipped);
    }

    #[test]
    fn phong_highlight_peaks_at_the_half_vector() {
        let s = Shading::phong();
        let l = [0.0, 0.0, 1.0];
        let head_on = shade(&s, [0.0; 3], [0.0, 0.0, 1.0], l, l);
        let off = shade(&s, [0.0; 3], [0.5f32.sin(), 0.0, 0.5f32.cos()], l, l);
        assert!((head_on[0] - 0.3).abs() < 1e-6 && off[0] < 0.1);
    }

    #[test]
    fn camera_space_light() {
        let s = Shading { light: Light::Camera([1.0, 0.0, 0.0]), ..Shading::lambert() };
        let l = s.light_dir([0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]);
        assert_eq!(l, [0.0, 1.0, 0.0]);
        let h = Shading::lambert().light_dir([0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]);
        assert_eq!(h, [-1.0, 0.0, 0.0]);
    }
}
