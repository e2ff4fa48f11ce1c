//! One description of a render: every option's key, type, default, check and error text.
//!
//! As Mitsuba 3 parses a component's properties once, in one place, the bindings hand the
//! engine a plain tree of [`Value`]s (what JSON or a Python dict holds) and
//! [`RenderSettings::set`] turns each into its typed field, so no layer above spells the
//! options out again. The named choices (modes, filters, models) are listed here too, each
//! with the one spelling every interface accepts.

use std::fmt;
use std::str::FromStr;
use std::sync::Arc;

use crate::camera::{Camera, Projection};
use crate::classify::Classification;
use crate::classify::Classifier;
use crate::error::{invalid, Error, Result};
use crate::gradient::GradientScheme;
use crate::image::GeometryLayer;
use crate::integrate::{
    Compositing, IsoSurface, LightSpace, MajorantGrid, OpticalModel, ProjectionKind, SceneLight, Shadows,
};
use crate::math::{self, V3};
use crate::render::Refinement;
use crate::sampler::Filter;
use crate::scene::Scene;
use crate::shade::{Light, Shading, ShadingModel};
use crate::volume::Geometry;

/// A setting's value as an interface passes it: JSON's types.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    None,
    Bool(bool),
    Int(i128),
    Float(f64),
    Str(String),
    List(Vec<Value>),
    Map(Vec<(String, Value)>),
}

impl Value {
    /// The entry `key` of a map (`None` when absent or not a map).
    pub fn get(&self, key: &str) -> Option<&Value> {
        match self {
            Value::Map(m) => m.iter().find(|(k, _)| k == key).map(|(_, v)| v),
            _ => None,
        }
    }
}

impl fmt::Display for Value {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Value::None => write!(f, "None"),
            Value::Bool(b) => write!(f, "{b}"),
            Value::Int(i) => write!(f, "{i}"),
            Value::Float(x) => write!(f, "{x}"),
            Value::Str(s) => write!(f, "{s:?}"),
            Value::List(l) => {
                write!(f, "(")?;
                for (i, v) in l.iter().enumerate() {
                    write!(f, "{}{v}", if i > 0 { ", " } else { "" })?;
                }
                write!(f, ")")
            }
            Value::Map(m) => {
                write!(f, "{{")?;
                for (i, (k, v)) in m.iter().enumerate() {
                    write!(f, "{}{k:?}: {v}", if i > 0 { ", " } else { "" })?;
                }
                write!(f, "}}")
            }
        }
    }
}

/// A type a setting can hold, read from a [`Value`]; the message names `key`.
pub trait FromValue: Sized {
    fn from_value(key: &str, v: &Value) -> std::result::Result<Self, String>;
}

fn wrong<T>(key: &str, what: &str, v: &Value) -> std::result::Result<T, String> {
    Err(format!("{key} must be {what}, got {v}"))
}

impl FromValue for bool {
    fn from_value(key: &str, v: &Value) -> std::result::Result<Self, String> {
        match v {
            Value::Bool(b) => Ok(*b),
            _ => wrong(key, "True or False", v),
        }
    }
}

impl FromValue for f64 {
    fn from_value(key: &str, v: &Value) -> std::result::Result<Self, String> {
        match v {
            Value::Float(x) => Ok(*x),
            Value::Int(i) => Ok(*i as f64),
            _ => wrong(key, "a number", v),
        }
    }
}

impl FromValue for f32 {
    fn from_value(key: &str, v: &Value) -> std::result::Result<Self, String> {
        f64::from_value(key, v).map(|x| x as f32)
    }
}

macro_rules! int_from_value {
    ($($t:ty),*) => {$(
        impl FromValue for $t {
            fn from_value(key: &str, v: &Value) -> std::result::Result<Self, String> {
                match v {
                    Value::Int(i) => <$t>::try_from(*i).or_else(|_| {
                        wrong(key, &format!("an integer in [{}, {}]", <$t>::MIN, <$t>::MAX), v)
                    }),
                    _ => wrong(key, "an integer", v),
                }
            }
        }
    )*};
}
int_from_value!(u64, u32, usize);

impl<T: FromValue> FromValue for Option<T> {
    fn from_value(key: &str, v: &Value) -> std::result::Result<Self, String> {
        match v {
            Value::None => Ok(None),
            _ => T::from_value(key, v).map(Some),
        }
    }
}

impl<T: FromValue> FromValue for Vec<T> {
    fn from_value(key: &str, v: &Value) -> std::result::Result<Self, String> {
        match v {
            Value::List(l) => l.iter().map(|x| T::from_value(key, x)).collect(),
            _ => wrong(key, "a list", v),
        }
    }
}

impl<T: FromValue, const N: usize> FromValue for [T; N] {
    fn from_value(key: &str, v: &Value) -> std::result::Result<Self, String> {
        match v {
            Value::List(l) if l.len() == N => {
                let items =
                    l.iter().map(|x| T::from_value(key, x)).collect::<std::result::Result<Vec<_>, _>>()?;
                items.try_into().map_err(|_| format!("{key} must hold {N} values"))
            }
            _ => wrong(key, &format!("{N} values"), v),
        }
    }
}

impl<A: FromValue, B: FromValue> FromValue for (A, B) {
    fn from_value(key: &str, v: &Value) -> std::result::Result<Self, String> {
        match v {
            Value::List(l) if l.len() == 2 => Ok((A::from_value(key, &l[0])?, B::from_value(key, &l[1])?)),
            _ => wrong(key, "a pair", v),
        }
    }
}

/// The entry `name` of the map `v`, or `default` where it is absent.
fn field<T: FromValue>(
    key: &str,
    v: &Value,
    name: &str,
    default: Option<T>,
) -> std::result::Result<T, String> {
    match (v.get(name), default) {
        (Some(x), _) => T::from_value(&format!("{key}.{name}"), x),
        (None, Some(d)) => Ok(d),
        (None, None) => Err(format!("{key} needs {name:?}")),
    }
}

fn check_keys(key: &str, v: &Value, known: &[&str]) -> std::result::Result<(), String> {
    match v {
        Value::Map(m) => match m.iter().find(|(k, _)| !known.contains(&k.as_str())) {
            Some((k, _)) => Err(format!("{key} has no entry {k:?}; its entries are {}", known.join(", "))),
            None => Ok(()),
        },
        _ => wrong(key, "a mapping", v),
    }
}

/// Named choices: the one spelling of each, `FromStr` and `Display` in it, and `CHOICES` to
/// list in help texts and errors.
macro_rules! choices {
    ($ty:ty, $what:literal, [$($val:expr => $name:literal),+ $(,)?]) => {
        impl $ty {
            /// Every accepted name, in the order help texts list them.
            pub const CHOICES: &'static [&'static str] = &[$($name),+];

            pub fn name(self) -> &'static str {
                $( if self == $val { return $name; } )+
                unreachable!()
            }
        }
        impl FromStr for $ty {
            type Err = Error;
            fn from_str(s: &str) -> Result<Self> {
                match s {
                    $( $name => Ok($val), )+
                    _ => invalid(format!(
                        "unknown {} {s:?}; choose one of {}", $what, Self::CHOICES.join(", ")
                    )),
                }
            }
        }
        impl fmt::Display for $ty {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(self.name())
            }
        }
        impl FromValue for $ty {
            fn from_value(key: &str, v: &Value) -> std::result::Result<Self, String> {
                match v {
                    Value::Str(s) => s.parse().map_err(|e: Error| e.to_string()),
                    _ => wrong(key, &format!("one of {}", Self::CHOICES.join(", ")), v),
                }
            }
        }
    };
}

choices!(Mode, "mode", [
    Mode::Dvr => "dvr",
    Mode::Projection(ProjectionKind::Max) => "mip",
    Mode::Projection(ProjectionKind::Min) => "minip",
    Mode::Projection(ProjectionKind::Average) => "average",
    Mode::Iso => "iso",
]);
choices!(ProjectionKind, "slab mode", [
    ProjectionKind::Max => "mip",
    ProjectionKind::Min => "minip",
    ProjectionKind::Average => "average",
]);
choices!(Filter, "interpolation", [
    Filter::Nearest => "nearest",
    Filter::Trilinear => "trilinear",
    Filter::CatmullRom => "catmull-rom",
    Filter::BSpline => "bspline",
]);
choices!(Classification, "classification", [
    Classification::Post => "post",
    Classification::Pre => "pre",
    Classification::PreIntegrated => "pre-integrated",
]);
choices!(OpticalModel, "optical_model", [
    OpticalModel::EmissionAbsorption => "emission-absorption",
    OpticalModel::Absorption => "absorption",
    OpticalModel::Emission => "emission",
    OpticalModel::SingleScattering => "single-scattering",
    OpticalModel::MultipleScattering => "multiple-scattering",
]);
choices!(Refinement, "refinement", [Refinement::None => "none", Refinement::Adaptive => "adaptive"]);
choices!(Shadows, "shadows", [Shadows::Exact => "exact", Shadows::LightVolume => "light-volume"]);
choices!(MajorantGrid, "majorants", [MajorantGrid::Local => "local", MajorantGrid::Global => "global"]);
choices!(LightSpace, "space", [LightSpace::World => "world", LightSpace::Camera => "camera"]);
choices!(Compositing, "compositing", [
    Compositing::FrontToBack => "front-to-back",
    Compositing::BackToFront => "back-to-front",
]);
choices!(GradientScheme, "gradient", [
    GradientScheme::Central => "central",
    GradientScheme::Forward => "forward",
    GradientScheme::Backward => "backward",
    GradientScheme::Sobel => "sobel",
]);
choices!(ShadingModel, "shading", [
    ShadingModel::None => "none",
    ShadingModel::Lambert => "lambert",
    ShadingModel::Phong => "phong",
]);

/// What a render draws.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mode {
    Dvr,
    Projection(ProjectionKind),
    /// Shaded iso-surfaces of the trilinear interpolant, found by exact cell traversal.
    Iso,
}

impl FromValue for Light {
    /// `"headlight"`, or `("camera" | "world", (x, y, z))` toward the light.
    fn from_value(key: &str, v: &Value) -> std::result::Result<Self, String> {
        let what = "\"headlight\", (\"camera\", (x, y, z)) or (\"world\", (x, y, z))";
        match v {
            Value::Str(s) if s == "headlight" => Ok(Light::Headlight),
            Value::List(l) if l.len() == 2 => {
                let d = <[f64; 3]>::from_value(key, &l[1])?;
                if d.iter().any(|x| !x.is_finite()) || d == [0.0; 3] {
                    return Err(format!("{key} needs a finite, non-zero direction, got {v}"));
                }
                match &l[0] {
                    Value::Str(s) if s == "camera" => Ok(Light::Camera(d)),
                    Value::Str(s) if s == "world" => Ok(Light::World(d)),
                    _ => wrong(key, what, v),
                }
            }
            _ => wrong(key, what, v),
        }
    }
}

impl FromValue for SceneLight {
    /// `{kind: "directional", direction, radiance, space}`, `{kind: "point", position,
    /// radiance}` or `{kind: "environment", top, bottom}`; radiances are RGB ≥ 0.
    fn from_value(key: &str, v: &Value) -> std::result::Result<Self, String> {
        let kind: String = match v.get("kind") {
            Some(Value::Str(k)) => k.clone(),
            _ => return wrong(key, "a light: a mapping with kind directional, point or environment", v),
        };
        let rgb = |name: &str| -> std::result::Result<[f32; 3], String> {
            let c: [f32; 3] = field(key, v, name, None)?;
            if c.iter().any(|x| !x.is_finite() || *x < 0.0) {
                return Err(format!("{key}.{name} must be three finite numbers ≥ 0, got {c:?}"));
            }
            Ok(c)
        };
        let point = |name: &str| -> std::result::Result<V3, String> {
            let p: V3 = field(key, v, name, None)?;
            if p.iter().any(|x| !x.is_finite()) {
                return Err(format!("{key}.{name} must be three finite numbers, got {p:?}"));
            }
            Ok(p)
        };
        match kind.as_str() {
            "directional" => {
                check_keys(key, v, &["kind", "direction", "radiance", "space"])?;
                let toward = point("direction")?;
                if toward == [0.0; 3] {
                    return Err(format!("{key}.direction must not be zero"));
                }
                let space = field(key, v, "space", Some(LightSpace::World))?;
                Ok(SceneLight::Directional { toward, space, radiance: rgb("radiance")? })
            }
            "point" => {
                check_keys(key, v, &["kind", "position", "radiance"])?;
                Ok(SceneLight::Point { position: point("position")?, radiance: rgb("radiance")? })
            }
            "environment" => {
                check_keys(key, v, &["kind", "top", "bottom"])?;
                Ok(SceneLight::Environment { top: rgb("top")?, bottom: rgb("bottom")? })
            }
            _ => Err(format!("{key}.kind must be directional, point or environment, got {kind:?}")),
        }
    }
}

impl FromValue for Shading {
    /// `{model, ambient, diffuse, specular, shininess, light}`; absent entries are the
    /// model's defaults ([`Shading::of`]).
    fn from_value(key: &str, v: &Value) -> std::result::Result<Self, String> {
        check_keys(key, v, &["model", "ambient", "diffuse", "specular", "shininess", "light"])?;
        let model: ShadingModel = field(key, v, "model", Some(ShadingModel::None))?;
        let d = Shading::of(model);
        let s = Shading {
            model,
            ambient: field(key, v, "ambient", Some(d.ambient))?,
            diffuse: field(key, v, "diffuse", Some(d.diffuse))?,
            specular: field(key, v, "specular", Some(d.specular))?,
            shininess: field(key, v, "shininess", Some(d.shininess))?,
            light: field(key, v, "light", Some(d.light))?,
        };
        let terms = [s.ambient, s.diffuse, s.specular, s.shininess];
        if terms.iter().any(|x| !x.is_finite() || *x < 0.0) {
            return Err(format!(
                "{key}'s ambient, diffuse, specular and shininess must be finite and ≥ 0, got {v}"
            ));
        }
        Ok(s)
    }
}

impl FromValue for IsoSurface {
    /// `{value, color, alpha}`: a finite value, an RGB colour and an opacity in [0, 1].
    fn from_value(key: &str, v: &Value) -> std::result::Result<Self, String> {
        check_keys(key, v, &["value", "color", "alpha"])?;
        let sf = IsoSurface {
            value: field(key, v, "value", None)?,
            color: field(key, v, "color", Some([0.9, 0.9, 0.9]))?,
            alpha: field(key, v, "alpha", Some(1.0))?,
        };
        if !sf.value.is_finite()
            || !(0.0..=1.0).contains(&sf.alpha)
            || sf.color.iter().any(|c| !(0.0..=1.0).contains(c))
        {
            return Err(format!("{key} needs a finite value and colour and opacity in [0, 1], got {v}"));
        }
        Ok(sf)
    }
}

impl FromValue for GeometryLayer {
    fn from_value(key: &str, v: &Value) -> std::result::Result<Self, String> {
        Err(format!("{key} is pixels drawn for the camera, not a value: pass it as the layer, got {v}"))
    }
}

impl FromValue for Arc<Scene> {
    fn from_value(key: &str, v: &Value) -> std::result::Result<Self, String> {
        Err(format!("{key} is meshes and planes, not a value: pass it as the scene, got {v}"))
    }
}

impl FromValue for Camera {
    /// `{position, focal_point, view_up, projection, view_angle, parallel_scale}` (world mm,
    /// degrees), as `voxray.Camera.to_dict()` writes it.
    fn from_value(key: &str, v: &Value) -> std::result::Result<Self, String> {
        check_keys(
            key,
            v,
            &["position", "focal_point", "view_up", "projection", "view_angle", "parallel_scale"],
        )?;
        let kind: String = field(key, v, "projection", Some("perspective".into()))?;
        let projection = match kind.as_str() {
            "perspective" => Projection::Perspective { view_angle: field(key, v, "view_angle", Some(30.0))? },
            "orthographic" => {
                Projection::Orthographic { parallel_scale: field(key, v, "parallel_scale", None)? }
            }
            _ => return Err(format!("{key}.projection must be perspective or orthographic, got {kind:?}")),
        };
        Camera::look_at(
            field(key, v, "position", None)?,
            field(key, v, "focal_point", None)?,
            field(key, v, "view_up", Some([0.0, 1.0, 0.0]))?,
            projection,
        )
        .map_err(|e| e.to_string())
    }
}

impl FromValue for String {
    fn from_value(key: &str, v: &Value) -> std::result::Result<Self, String> {
        match v {
            Value::Str(s) => Ok(s.clone()),
            _ => wrong(key, "a string", v),
        }
    }
}

type Check<T> = fn(&T) -> std::result::Result<(), String>;

/// The settings struct, its defaults, its keys and its field checks, from one list.
macro_rules! settings {
    ($(#[$smeta:meta])* pub struct $S:ident {
        $( $(#[$doc:meta])* $field:ident $key:literal : $ty:ty = $default:expr $(, check $check:expr)? ; )*
    }) => {
        $(#[$smeta])*
        #[derive(Debug, Clone)]
        pub struct $S { $( $(#[$doc])* pub $field: $ty, )* }

        impl Default for $S {
            fn default() -> Self { $S { $( $field: $default, )* } }
        }

        impl $S {
            /// Every setting's key, as the interfaces spell it.
            pub const KEYS: &'static [&'static str] = &[$($key),*];

            /// Sets the setting `key` from `v`, checked; an unknown key or a wrong value is an
            /// error naming the key.
            pub fn set(&mut self, key: &str, v: &Value) -> Result<()> {
                match key {
                    $( $key => {
                        let x: $ty = FromValue::from_value($key, v).map_err(Error::InvalidArgument)?;
                        $( check_field::<$ty>($key, &x, $check)?; )?
                        self.$field = x;
                    } )*
                    _ => return invalid(format!(
                        "unknown render setting {key:?}; the settings are {}", Self::KEYS.join(", ")
                    )),
                }
                Ok(())
            }

            /// Each field's own check (those between fields, and against the volume, are
            /// [`validate`](Self::validate)'s).
            pub fn check_fields(&self) -> Result<()> {
                $( $( check_field::<$ty>($key, &self.$field, $check)?; )? )*
                Ok(())
            }
        }
    };
}

fn check_field<T>(key: &str, v: &T, check: Check<T>) -> Result<()> {
    check(v).map_err(|m| Error::InvalidArgument(format!("{key} {m}")))
}

fn finite<const N: usize>(v: &[f32; N]) -> std::result::Result<(), String> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(format!("must be finite, got {v:?}"))
    }
}

settings! {
    /// Everything about a render except the volume, the camera and the transfer functions.
    pub struct RenderSettings {
        width "width": usize = 256;
        height "height": usize = 256;
        mode "mode": Mode = Mode::Dvr;
        filter "interpolation": Filter = Filter::Trilinear;
        /// World-space step in mm; `None` is half the smallest spacing.
        step "step": Option<f64> = None, check |s| match s {
            Some(x) if !(x.is_finite() && *x > 0.0) => Err(format!("must be a positive number of mm, got {x}")),
            _ => Ok(()),
        };
        jitter "jitter": bool = true;
        seed "seed": u64 = 0;
        background "background": [f32; 3] = [0.0; 3], check finite;
        optical "optical_model": OpticalModel = OpticalModel::EmissionAbsorption;
        compositing "compositing": Compositing = Compositing::FrontToBack;
        /// Front to back stops once the accumulated opacity reaches this.
        early_termination "early_termination": f32 = 0.99, check |e| {
            if *e > 0.0 && *e <= 1.0 { Ok(()) } else { Err(format!("must lie in (0, 1], got {e}")) }
        };
        classification "classification": Classification = Classification::Post;
        /// Multiplies every extinction the transfer functions give (a denser or thinner
        /// medium with the same colours): the same as dividing `opacity_unit_distance` by it.
        density_scale "density_scale": f64 = 1.0, check |d| {
            if d.is_finite() && *d > 0.0 { Ok(()) } else { Err(format!("must be a positive number, got {d}")) }
        };
        /// Projections: `(window, level)` of the grey map; `None` spans the value range.
        window_level "window_level": Option<(f64, f64)> = None, check |wl| match wl {
            // (the grey map runs in f32: both must be finite there)
            Some((w, l)) if !(*w > 0.0 && (*w as f32).is_finite() && (*l as f32).is_finite()) => {
                Err(format!("needs a positive window and a level within ±3.4e38, got window {w}, level {l}"))
            }
            _ => Ok(()),
        };
        /// Skip samples in macrocells that cannot contribute. Never changes the image; off
        /// only to prove that.
        empty_space_skipping "empty_space_skipping": bool = true;
        /// Iso mode: the surfaces, front to back in whatever order the ray meets them.
        surfaces "surfaces": Vec<IsoSurface> = Vec::new();
        shading "shading": Shading = Shading::NONE;
        gradient "gradient": GradientScheme = GradientScheme::Central;
        /// DVR shading fades out below this gradient magnitude (value per mm); `None` is 2%
        /// of the value range per smallest spacing.
        gradient_threshold "gradient_threshold": Option<f64> = None, check |g| match g {
            Some(x) if !(x.is_finite() && *x > 0.0) => Err(format!("must be positive, got {x}")),
            _ => Ok(()),
        };
        /// Precompute the gradient once into a compact cache (6 bytes per voxel) instead of
        /// computing it at every sample.
        gradient_cache "gradient_cache": bool = false;
        /// Clip planes `(point, normal)` in world mm: what lies where `(p − point)·normal < 0`
        /// is cut away.
        clip_planes "clip_planes": Vec<(V3, V3)> = Vec::new(), check |planes| {
            for (p, n) in planes {
                if p.iter().chain(n.iter()).any(|x| !x.is_finite()) || math::norm(*n) == 0.0 {
                    return Err(format!("needs a finite point and a non-zero normal, got ({p:?}, {n:?})"));
                }
            }
            Ok(())
        };
        /// A world-space box `[xmin, xmax, ymin, ymax, zmin, zmax]`: only its inside is drawn.
        crop "crop": Option<[f64; 6]> = None, check |c| match c {
            Some(b) if b.iter().any(|x| !x.is_finite()) || b[0] > b[1] || b[2] > b[3] || b[4] > b[5] => {
                Err(format!("must be (xmin, xmax, ymin, ymax, zmin, zmax) with min ≤ max, got {b:?}"))
            }
            _ => Ok(()),
        };
        /// Geometry already drawn for this camera (per pixel premultiplied RGBA and depth):
        /// rays stop at its depth and what lies in front is composited over it.
        geometry "geometry": Option<GeometryLayer> = None;
        /// Opaque meshes and textured planes that the scattering models light: they shadow
        /// the medium and each other and are shadowed by them. Built by the bindings.
        scene "scene": Option<Arc<Scene>> = None;
        /// The scattering models' lights: one directional light from the upper left behind
        /// the viewer, and a dim environment.
        /// (`None`: those of [`default_lights`].)
        lights "lights": Option<Vec<SceneLight>> = None, check |ls| {
            let env = ls.iter().flatten().filter(|l| matches!(l, SceneLight::Environment { .. })).count();
            if env > 1 { Err(format!("may hold one environment light, got {env}")) } else { Ok(()) }
        };
        /// The Henyey–Greenstein anisotropy g of the scattering models' phase function.
        phase "phase": f32 = 0.0, check |g| {
            if *g > -1.0 && *g < 1.0 { Ok(()) } else { Err(format!("must lie in (−1, 1), got {g}")) }
        };
        /// How single scattering finds the light's transmittance to a sample.
        shadows "shadows": Shadows = Shadows::Exact;
        /// Multiple scattering: paths per pixel.
        samples_per_pixel "samples_per_pixel": u32 = 16, check |n| {
            if *n >= 1 && *n <= 1 << 20 { Ok(()) } else { Err(format!("must lie in 1 … 2**20, got {n}")) }
        };
        /// The index of a pixel's first path: paths `o … o + n − 1` are traced, each from its
        /// own random stream, so renders of consecutive ranges average to the render of all.
        sample_offset "sample_offset": u32 = 0;
        /// Multiple scattering: the most scattering events on one path.
        max_bounces "max_bounces": u32 = 256, check |n| {
            if *n <= 1 << 20 { Ok(()) } else { Err(format!("must be at most 2**20, got {n}")) }
        };
        /// Multiple scattering's delta tracking: per-macrocell majorants, or one global one.
        majorants "majorants": MajorantGrid = MajorantGrid::Local;
        /// Trace every pixel, or every other pixel of every other row first and the rest only
        /// where those around them differ ([`Refinement`]).
        refinement "refinement": Refinement = Refinement::None;
        /// Adaptive refinement traces a pixel where the traced pixels around it differ by more
        /// than this in a channel of linear premultiplied RGBA (0: every pixel).
        refinement_tolerance "refinement_tolerance": f32 = 0.04, check |t| {
            if (0.0..=1.0).contains(t) { Ok(()) } else { Err(format!("must lie in [0, 1], got {t}")) }
        };
        /// Count the samples reconstructed and the rays cast ([`Image::samples`](crate::image::Image)),
        /// from a separate instance of the integrators, so the uncounted one carries no counter.
        count_samples "count_samples": bool = false;
    }
}

/// The scattering models' lights when none are given, for a volume alone or for a render
/// with opaque surfaces (iso-surfaces, meshes, slice planes): one directional light from the
/// upper left behind the viewer and a dim environment.
pub fn default_lights(surfaces: bool) -> Vec<SceneLight> {
    let toward = [-0.5, 0.7, 0.5];
    let (sun, sky) = if surfaces {
        // (irradiance 0.9π: a white Lambertian surface facing it returns radiance 0.9; a
        // sky of 0.1 fills what the sun does not reach, for paths that bounce. The light a
        // volume alone gets would return 4: every lit surface white)
        (0.9 * std::f32::consts::PI, 0.1)
    } else {
        // (irradiance 4π: an isotropic scatterer of albedo 1 facing it returns radiance ~1)
        (12.5, 0.005)
    };
    vec![
        SceneLight::Directional { toward, space: LightSpace::Camera, radiance: [sun; 3] },
        SceneLight::Environment { top: [sky; 3], bottom: [sky; 3] },
    ]
}

/// A ray's samples are capped so that a mistaken tiny step fails fast instead of running for hours.
pub const MAX_SAMPLES_PER_RAY: f64 = 1e7;

impl RenderSettings {
    /// Checks the settings for a render of a volume of `volume_geom` with `classifier`, and
    /// returns the step it takes (mm).
    pub fn validate(&self, volume_geom: &Geometry, classifier: Option<&Classifier>) -> Result<f32> {
        let st = self;
        st.check_fields()?;
        if st.width == 0 || st.height == 0 {
            return invalid(format!("image size must be at least 1×1, got {}×{}", st.width, st.height));
        }
        if st.width.saturating_mul(st.height) > 1 << 28 {
            return invalid(format!("image size {}×{} is too large", st.width, st.height));
        }
        let step = st.step.unwrap_or(0.5 * volume_geom.min_spacing());
        if !(step.is_finite() && step > 0.0) {
            return invalid(format!("step must be a positive number of mm, got {step}"));
        }
        let b = volume_geom.world_bounds();
        let diag = ((b[1] - b[0]).powi(2) + (b[3] - b[2]).powi(2) + (b[5] - b[4]).powi(2)).sqrt();
        if diag / step > MAX_SAMPLES_PER_RAY {
            // (the default step, half the smallest spacing, gets here only for extreme spacings:
            // say what to pass instead)
            let given = if st.step.is_some() { "" } else { " (half the smallest spacing, the default)" };
            // the least step that will do, rounded up to three digits
            let least = diag / MAX_SAMPLES_PER_RAY;
            let e = least.log10().floor();
            let (digits, unit) = ((2.0 - e).max(0.0) as usize, 10f64.powf(e - 2.0));
            return invalid(format!(
                "step {step} mm{given} would take {:.0} samples per ray across this volume (limit \
             {MAX_SAMPLES_PER_RAY:.0}); pass a step of at least {:.digits$} mm",
                diag / step,
                (least / unit).ceil() * unit
            ));
        }
        if let Some(gl) = &st.geometry {
            let n = st.width * st.height;
            if gl.rgba.len() != n || gl.depth.len() != n {
                return invalid(format!("the geometry layer must hold {}×{} pixels", st.width, st.height));
            }
        }
        if st.scene.is_some() {
            // (the scattering models light them; the other models have no light to cast)
            if !matches!(st.optical, OpticalModel::SingleScattering | OpticalModel::MultipleScattering)
                || !matches!(st.mode, Mode::Dvr | Mode::Iso)
            {
                return invalid(
                    "meshes and slice planes in the scene are lit by the scattering models: optical_model \
                     single-scattering or multiple-scattering, mode dvr or iso",
                );
            }
            if st.shadows != Shadows::Exact {
                return invalid(
                    "the light volume does not see meshes or slice planes: shadows must be exact with them",
                );
            }
            if st.geometry.is_some() {
                return invalid(
                    "a render takes its meshes and planes as the scene or as a geometry layer, not both",
                );
            }
        }
        if st.mode == Mode::Iso {
            if st.surfaces.is_empty() {
                return invalid("iso mode needs at least one iso value");
            }
            if st.filter != Filter::Trilinear {
                return invalid(format!(
                    "iso mode finds surfaces of the trilinear interpolant exactly; interpolation must be \
                 trilinear, not {}",
                    st.filter.name()
                ));
            }
            if volume_geom.dims.contains(&1) {
                return invalid("iso mode needs at least two voxels along every axis");
            }
            match st.optical {
                OpticalModel::EmissionAbsorption => {}
                OpticalModel::SingleScattering | OpticalModel::MultipleScattering => {
                    // (the lights shade the surfaces, which are opaque and cast exact shadows)
                    let m = format!("iso mode with optical_model {}", st.optical);
                    if st.shading.is_on() {
                        return invalid(format!("{m} is lit by its lights: shading must be none"));
                    }
                    if st.shadows != Shadows::Exact {
                        return invalid(format!(
                            "{m} walks its shadow rays through the surfaces: shadows is single \
                             scattering's in a volume"
                        ));
                    }
                    if st.surfaces.iter().any(|s| s.alpha < 1.0) {
                        return invalid(format!("{m} takes opaque iso-surfaces (alpha 1)"));
                    }
                }
                m => {
                    return invalid(format!(
                        "iso mode draws surfaces; optical_model {m} is a volume's (choose \
                         emission-absorption, single-scattering or multiple-scattering)"
                    ))
                }
            }
        }
        if st.mode == Mode::Dvr && !st.surfaces.is_empty() {
            // (opaque surfaces inside the medium, lit as the medium is)
            if !matches!(st.optical, OpticalModel::SingleScattering | OpticalModel::MultipleScattering) {
                return invalid(
                    "iso-surfaces inside a DVR are lit by the scattering models: optical_model \
                     single-scattering or multiple-scattering (or mode iso)",
                );
            }
            if st.shadows != Shadows::Exact {
                return invalid(
                    "the light volume does not see iso-surfaces: shadows must be exact with them",
                );
            }
            if st.surfaces.iter().any(|s| s.alpha < 1.0) {
                return invalid("iso-surfaces inside a DVR are opaque (alpha 1)");
            }
        }
        if st.mode == Mode::Dvr {
            match classifier {
                None => return invalid("direct volume rendering needs a transfer function"),
                Some(c) if c.needs_gradient() && st.classification == Classification::Pre => {
                    return invalid("pre-classification works with 1D transfer functions only");
                }
                Some(c) if c.needs_gradient() && st.classification == Classification::PreIntegrated => {
                    return invalid("pre-integrated classification works with 1D transfer functions only");
                }
                Some(c)
                    if matches!(
                        st.optical,
                        OpticalModel::SingleScattering | OpticalModel::MultipleScattering
                    ) =>
                {
                    // (the light shades it; each of these would be ignored)
                    let m = format!("optical_model {}", st.optical);
                    if st.optical == OpticalModel::MultipleScattering && st.shadows != Shadows::Exact {
                        return invalid(format!(
                            "{m} ratio-tracks its shadow rays: shadows is single scattering's"
                        ));
                    }
                    if c.needs_gradient() {
                        return invalid(format!(
                            "{m} takes 1D transfer functions (its albedo and extinction)"
                        ));
                    }
                    if st.classification != Classification::Post {
                        return invalid(format!("{m} classifies each sample (classification post)"));
                    }
                    if st.compositing == Compositing::BackToFront {
                        return invalid(format!("{m} integrates front to back"));
                    }
                    if st.shading.is_on() {
                        return invalid(format!("{m} is lit by its lights: shading must be none"));
                    }
                }
                _ => {}
            }
        }
        Ok(step as f32)
    }

    /// Settings from `(key, value)` pairs over the defaults.
    pub fn from_values<'a>(pairs: impl IntoIterator<Item = (&'a str, &'a Value)>) -> Result<Self> {
        let mut s = Self::default();
        for (k, v) in pairs {
            s.set(k, v)?;
        }
        Ok(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(x: &str) -> Value {
        Value::Str(x.into())
    }
    fn f(x: f64) -> Value {
        Value::Float(x)
    }
    fn list(v: Vec<Value>) -> Value {
        Value::List(v)
    }

    #[test]
    fn each_choice_reads_its_one_name_and_writes_it_back() {
        fn round_trip<T: FromStr<Err = Error> + fmt::Display + PartialEq + fmt::Debug>(names: &[&str]) {
            for n in names {
                let v: T = n.parse().unwrap();
                assert_eq!(v.to_string(), *n);
            }
            let e = "cubic".parse::<T>().unwrap_err().to_string();
            assert!(e.contains("\"cubic\"") && e.contains(&names.join(", ")), "{e}");
        }
        round_trip::<Mode>(Mode::CHOICES);
        round_trip::<ProjectionKind>(ProjectionKind::CHOICES);
        round_trip::<Filter>(Filter::CHOICES);
        round_trip::<Classification>(Classification::CHOICES);
        round_trip::<OpticalModel>(OpticalModel::CHOICES);
        round_trip::<Compositing>(Compositing::CHOICES);
        round_trip::<GradientScheme>(GradientScheme::CHOICES);
        round_trip::<ShadingModel>(ShadingModel::CHOICES);
        round_trip::<Refinement>(Refinement::CHOICES);
        assert_eq!(Mode::CHOICES, ["dvr", "mip", "minip", "average", "iso"]);
        // one spelling each: the aliases once accepted here alone are refused
        for alias in ["linear", "cubic", "tricubic", "b-spline"] {
            assert!(alias.parse::<Filter>().is_err(), "{alias}");
        }
    }

    #[test]
    fn every_key_is_read_from_plain_values() {
        let pairs: Vec<(&str, Value)> = vec![
            ("width", Value::Int(40)),
            ("height", Value::Int(30)),
            ("mode", s("iso")),
            ("interpolation", s("trilinear")),
            ("step", f(0.25)),
            ("jitter", Value::Bool(false)),
            ("seed", Value::Int(u64::MAX as i128)),
            ("background", list(vec![f(0.1), f(0.2), Value::Int(0)])),
            ("optical_model", s("absorption")),
            ("compositing", s("back-to-front")),
            ("early_termination", f(0.5)),
            ("classification", s("pre")),
            ("density_scale", f(2.5)),
            ("window_level", list(vec![f(100.0), f(20.0)])),
            ("empty_space_skipping", Value::Bool(false)),
            (
                "surfaces",
                list(vec![Value::Map(vec![
                    ("value".into(), f(3.0)),
                    ("color".into(), list(vec![f(1.0), f(0.5), f(0.0)])),
                ])]),
            ),
            (
                "shading",
                Value::Map(vec![
                    ("model".into(), s("phong")),
                    ("ambient".into(), f(0.3)),
                    ("light".into(), list(vec![s("world"), list(vec![f(0.0), f(0.0), f(1.0)])])),
                ]),
            ),
            ("gradient", s("sobel")),
            ("gradient_threshold", f(2.0)),
            ("gradient_cache", Value::Bool(true)),
            (
                "clip_planes",
                list(vec![list(vec![list(vec![f(1.0); 3]), list(vec![f(0.0), f(1.0), f(0.0)])])]),
            ),
            ("crop", list(vec![f(-1.0), f(1.0), f(-2.0), f(2.0), f(-3.0), f(3.0)])),
            ("geometry", Value::None),
            ("scene", Value::None),
            (
                "lights",
                list(vec![Value::Map(vec![
                    ("kind".into(), s("point")),
                    ("position".into(), list(vec![f(1.0), f(2.0), f(3.0)])),
                    ("radiance".into(), list(vec![f(4.0); 3])),
                ])]),
            ),
            ("phase", f(0.5)),
            ("shadows", s("light-volume")),
            ("samples_per_pixel", Value::Int(64)),
            ("sample_offset", Value::Int(32)),
            ("max_bounces", Value::Int(9)),
            ("majorants", s("global")),
            ("refinement", s("adaptive")),
            ("refinement_tolerance", f(0.125)),
            ("count_samples", Value::Bool(true)),
        ];
        let keys: Vec<&str> = pairs.iter().map(|(k, _)| *k).collect();
        assert_eq!(keys, RenderSettings::KEYS, "every key, in order");
        let st = RenderSettings::from_values(pairs.iter().map(|(k, v)| (*k, v))).unwrap();
        assert_eq!((st.width, st.height, st.mode, st.filter), (40, 30, Mode::Iso, Filter::Trilinear));
        assert_eq!((st.step, st.jitter, st.seed), (Some(0.25), false, u64::MAX));
        assert_eq!(st.background, [0.1, 0.2, 0.0]);
        assert_eq!(
            st.lights,
            Some(vec![SceneLight::Point { position: [1.0, 2.0, 3.0], radiance: [4.0; 3] }])
        );
        assert_eq!((st.phase, st.shadows), (0.5, Shadows::LightVolume));
        assert_eq!((st.samples_per_pixel, st.max_bounces, st.majorants), (64, 9, MajorantGrid::Global));
        assert_eq!(st.sample_offset, 32);
        assert_eq!((st.refinement, st.refinement_tolerance), (Refinement::Adaptive, 0.125));
        assert_eq!((st.optical, st.compositing), (OpticalModel::Absorption, Compositing::BackToFront));
        assert_eq!((st.early_termination, st.classification), (0.5, Classification::Pre));
        assert_eq!(st.density_scale, 2.5);
        assert_eq!((st.window_level, st.empty_space_skipping), (Some((100.0, 20.0)), false));
        assert_eq!(st.surfaces, vec![IsoSurface { value: 3.0, color: [1.0, 0.5, 0.0], alpha: 1.0 }]);
        // (absent entries: the model's own material)
        let phong = Shading::phong();
        assert_eq!(st.shading, Shading { ambient: 0.3, light: Light::World([0.0, 0.0, 1.0]), ..phong });
        assert_eq!(
            (st.gradient, st.gradient_threshold, st.gradient_cache),
            (GradientScheme::Sobel, Some(2.0), true)
        );
        assert_eq!(st.clip_planes, vec![([1.0; 3], [0.0, 1.0, 0.0])]);
        assert_eq!(st.crop, Some([-1.0, 1.0, -2.0, 2.0, -3.0, 3.0]));
        assert!(st.count_samples && st.geometry.is_none());
    }

    #[test]
    fn a_wrong_value_or_key_is_an_error_naming_it() {
        let err = |k: &str, v: Value| RenderSettings::default().set(k, &v).unwrap_err().to_string();
        assert!(err("colour", f(1.0))
            .starts_with("unknown render setting \"colour\"; the settings are width, height"));
        assert_eq!(err("step", s("fine")), "step must be a number, got \"fine\"");
        assert_eq!(err("step", f(-1.0)), "step must be a positive number of mm, got -1");
        assert_eq!(err("early_termination", f(2.0)), "early_termination must lie in (0, 1], got 2");
        assert_eq!(
            err("seed", Value::Int(-1)),
            format!("seed must be an integer in [0, {}], got -1", u64::MAX)
        );
        assert_eq!(err("jitter", Value::Int(1)), "jitter must be True or False, got 1");
        assert!(err("mode", s("volume")).contains("unknown mode \"volume\"; choose one of dvr, mip"));
        assert!(err("background", list(vec![f(0.0); 2])).starts_with("background must be 3 values"));
        assert!(err("background", list(vec![f(f64::NAN), f(0.0), f(0.0)]))
            .starts_with("background must be finite"));
        assert!(err("window_level", list(vec![f(0.0), f(1.0)])).starts_with("window_level needs a positive"));
        assert!(err("crop", list(vec![f(1.0), f(0.0), f(0.0), f(1.0), f(0.0), f(1.0)])).contains("min ≤ max"));
        let plane = list(vec![list(vec![f(0.0); 3]), list(vec![f(0.0); 3])]);
        assert!(err("clip_planes", list(vec![plane])).contains("non-zero normal"));
        let light = Value::Map(vec![("model".into(), s("lambert")), ("light".into(), s("sun"))]);
        assert!(err("shading", light).starts_with("shading.light must be \"headlight\""));
        let extra = Value::Map(vec![("value".into(), f(1.0)), ("colour".into(), f(1.0))]);
        assert!(err("surfaces", list(vec![extra])).contains("has no entry \"colour\""));
        assert!(err("geometry", f(1.0)).contains("pass it as the layer"));
        // a failed set leaves the setting as it was
        let mut st = RenderSettings::default();
        assert!(st.set("step", &f(0.0)).is_err());
        assert_eq!(st.step, None);
    }

    #[test]
    fn cameras_read_as_voxray_camera_to_dict_writes_them() {
        let m = |extra: Vec<(String, Value)>| {
            let mut v = vec![
                ("position".to_string(), list(vec![f(0.0), f(0.0), f(10.0)])),
                ("focal_point".to_string(), list(vec![f(0.0); 3])),
                ("view_up".to_string(), list(vec![f(0.0), f(1.0), f(0.0)])),
            ];
            v.extend(extra);
            Value::Map(v)
        };
        let c = Camera::from_value("camera", &m(vec![])).unwrap();
        assert_eq!(c.projection, Projection::Perspective { view_angle: 30.0 });
        let ortho = vec![("projection".into(), s("orthographic")), ("parallel_scale".into(), f(4.0))];
        let c = Camera::from_value("camera", &m(ortho)).unwrap();
        assert_eq!(c.projection, Projection::Orthographic { parallel_scale: 4.0 });
        let e = Camera::from_value("camera", &m(vec![("projection".into(), s("orthographic"))])).unwrap_err();
        assert_eq!(e, "camera needs \"parallel_scale\"");
        let e = Camera::from_value("camera", &m(vec![("view_angle".into(), f(200.0))])).unwrap_err();
        assert!(e.contains("view_angle must lie in (0, 180)"), "{e}");
    }
}
