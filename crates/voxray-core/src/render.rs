//! The image driver: one ray per pixel, tiles spread over rayon threads.
//!
//! Each pixel is computed from its own inputs only (camera, volume, seed and pixel index), so
//! the image is bit-identical whatever the number of threads and the order of the tiles.

use rayon::prelude::*;

use crate::accel::{Classified, ClassifiedKey, EmptySpace, Footprint, Prepared, PreparedVolume};
use crate::camera::{Camera, CameraFrame, Ray};
use crate::classify::{Classification, Classifier, OpticalTable, PreTable};
use crate::error::{invalid, Error, Result};
use crate::gradient::{GradientFrame, GradientScheme, GradientSource};
use crate::integrate::{
    integrate_dvr, integrate_iso, integrate_projection, iso_span, misses_span, Compositing, DvrParams,
    IndexRay, IsoParams, IsoSurface, OpticalModel, ProjectionKind,
};
use crate::math::{self, V3};
use crate::progress::Progress;
use crate::rng::pixel_jitter;
use crate::sampler::{Filter, Sampler};
use crate::shade::Shading;
use crate::volume::{Geometry, Volume, Voxel};

/// Pixels per tile side. 16×16 rays that start close together read nearby voxels.
pub const TILE: usize = 16;

/// A ray's samples are capped so that a mistaken tiny step fails fast instead of running for hours.
const MAX_SAMPLES_PER_RAY: f64 = 1e7;

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mode {
    Dvr,
    Projection(ProjectionKind),
    /// Shaded iso-surfaces of the trilinear interpolant, found by exact cell traversal.
    Iso,
}

/// Everything about a render except the volume, the camera and the transfer functions.
#[derive(Debug, Clone)]
pub struct RenderSettings {
    pub width: usize,
    pub height: usize,
    pub mode: Mode,
    pub filter: Filter,
    /// World-space step in mm; `None` is half the smallest spacing.
    pub step: Option<f64>,
    pub jitter: bool,
    pub seed: u64,
    pub background: [f32; 3],
    pub optical: OpticalModel,
    pub compositing: Compositing,
    pub early_termination: f32,
    pub classification: Classification,
    /// Projections: `(window, level)` of the grey map; `None` spans the value range.
    pub window_level: Option<(f64, f64)>,
    /// Skip samples in macrocells that cannot contribute. Never changes the image; off only
    /// to prove that.
    pub empty_space_skipping: bool,
    /// Iso mode: the surfaces, front to back in whatever order the ray meets them.
    pub surfaces: Vec<IsoSurface>,
    pub shading: Shading,
    pub gradient: GradientScheme,
    /// DVR shading fades out below this gradient magnitude (value per mm); `None` is 2% of
    /// the value range per smallest spacing.
    pub gradient_threshold: Option<f64>,
    /// Precompute the gradient once into a compact cache (6 bytes per voxel) instead of
    /// computing it on the fly at every sample.
    pub gradient_cache: bool,
    /// Clip planes `(point, normal)` in world mm: what lies where `(p − point)·normal < 0` is
    /// cut away.
    pub clip_planes: Vec<(V3, V3)>,
    /// A world-space crop box `[xmin, xmax, ymin, ymax, zmin, zmax]`: only its inside is drawn.
    pub crop: Option<[f64; 6]>,
    /// Opaque (or translucent) geometry already drawn for this camera: per pixel premultiplied
    /// RGBA and depth. Rays stop at its depth and what lies in front is composited over it.
    pub geometry: Option<GeometryLayer>,
    /// Count the samples reconstructed ([`Image::samples`]): DVR and the projections. The
    /// same image, from a separate instance of the integrators (the uncounted one carries no
    /// counter), for benchmarks.
    pub count_samples: bool,
}

/// Geometry rendered elsewhere (slice planes, rasterised meshes) for the same camera and size.
#[derive(Debug, Clone, PartialEq)]
pub struct GeometryLayer {
    pub rgba: Vec<[f32; 4]>,
    /// World mm along the ray, `inf` where there is no geometry.
    pub depth: Vec<f32>,
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings {
            width: 256,
            height: 256,
            mode: Mode::Dvr,
            filter: Filter::Trilinear,
            step: None,
            jitter: true,
            seed: 0,
            background: [0.0; 3],
            optical: OpticalModel::EmissionAbsorption,
            compositing: Compositing::FrontToBack,
            early_termination: 0.99,
            classification: Classification::Post,
            window_level: None,
            empty_space_skipping: true,
            surfaces: Vec::new(),
            shading: Shading::NONE,
            gradient: GradientScheme::Central,
            gradient_threshold: None,
            gradient_cache: false,
            clip_planes: Vec::new(),
            crop: None,
            geometry: None,
            count_samples: false,
        }
    }
}

/// A float RGBA image, rows from the top, premultiplied, linear. With a background, RGB holds
/// the accumulated colour plus (1 − A) · background and A the accumulated opacity.
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    pub width: usize,
    pub height: usize,
    pub rgba: Vec<f32>,
    /// Per pixel, world mm along the ray from the eye (perspective) or the camera plane
    /// (orthographic) to the first surface (iso) or first contributing sample (DVR); `inf`
    /// where there is none. Projections give the entry into the volume.
    pub depth: Vec<f32>,
    /// With [`RenderSettings::count_samples`] (DVR, projections): the samples reconstructed
    /// along all rays, the gradients' reads not included.
    pub samples: Option<u64>,
    /// With [`RenderSettings::count_samples`] (every mode): the rays cast, the pixels whose ray
    /// met the volume's box and was integrated; the others (outside the box, clipped away, or
    /// left out by the image's footprint of the visible cells) cost next to nothing.
    pub rays: Option<u64>,
}

impl Image {
    pub fn pixel(&self, x: usize, y: usize) -> [f32; 4] {
        let i = (y * self.width + x) * 4;
        [self.rgba[i], self.rgba[i + 1], self.rgba[i + 2], self.rgba[i + 3]]
    }
}

/// The ray through a pixel, clipped to the volume's box and expressed in index space.
pub fn index_ray(geometry: &Geometry, frame: &CameraFrame, px: f64, py: f64) -> Option<IndexRay> {
    clipped_index_ray(geometry, frame.ray(px, py), 0.0, f64::INFINITY)
}

/// `[t0, t1]` of a world ray kept by the clip planes and the crop box (empty: t0 ≥ t1).
fn clip_interval(ray: &Ray, planes: &[(V3, V3)], crop: Option<[f64; 6]>) -> (f64, f64) {
    let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
    for (point, normal) in planes {
        // keep (o + t d − point)·n ≥ 0
        let dn = math::dot(ray.dir, *normal);
        let s = math::dot(math::sub(ray.origin, *point), *normal);
        if dn.abs() < 1e-300 {
            if s < 0.0 {
                return (1.0, 0.0);
            }
        } else if dn > 0.0 {
            t0 = t0.max(-s / dn);
        } else {
            t1 = t1.min(-s / dn);
        }
    }
    if let Some(b) = crop {
        for k in 0..3 {
            let (lo, hi) = (b[2 * k], b[2 * k + 1]);
            if ray.dir[k].abs() < 1e-300 {
                if ray.origin[k] < lo || ray.origin[k] > hi {
                    return (1.0, 0.0);
                }
            } else {
                let a = (lo - ray.origin[k]) / ray.dir[k];
                let c = (hi - ray.origin[k]) / ray.dir[k];
                t0 = t0.max(a.min(c));
                t1 = t1.min(a.max(c));
            }
        }
    }
    (t0, t1)
}

/// A world ray restricted to `[tmin, tmax]` and to the volume's box, in index space.
pub fn clipped_index_ray(geometry: &Geometry, ray: Ray, tmin: f64, tmax: f64) -> Option<IndexRay> {
    let local =
        Ray { origin: geometry.world_to_local(ray.origin), dir: geometry.world_dir_to_local(ray.dir) };
    clipped_local_ray(&BoxFrame::new(geometry), local, tmin, tmax)
}

/// What clipping a local-frame ray to the box needs, computed once per image: the box and
/// the reciprocal spacing (index = local mm × 1/spacing).
#[derive(Debug, Clone, Copy)]
struct BoxFrame {
    lo: V3,
    hi: V3,
    inv_spacing: V3,
}

impl BoxFrame {
    fn new(geometry: &Geometry) -> Self {
        let (lo, hi) = geometry.local_box();
        let s = geometry.spacing;
        BoxFrame { lo, hi, inv_spacing: [1.0 / s[0], 1.0 / s[1], 1.0 / s[2]] }
    }
}

/// [`clipped_index_ray`] for a ray already in the volume's local frame (mm, axis-aligned).
#[inline]
fn clipped_local_ray(b: &BoxFrame, local: Ray, tmin: f64, tmax: f64) -> Option<IndexRay> {
    let (o, d) = (local.origin, local.dir);
    let (lo, hi) = (b.lo, b.hi);
    let mut t0 = tmin.max(0.0); // nothing behind the eye (or the orthographic camera plane)
    let mut t1 = tmax;
    for k in 0..3 {
        if d[k].abs() < 1e-300 {
            if o[k] < lo[k] || o[k] > hi[k] {
                return None;
            }
        } else {
            let inv = 1.0 / d[k];
            let a = (lo[k] - o[k]) * inv;
            let c = (hi[k] - o[k]) * inv;
            // (plain comparisons: a camera ray is finite, and NaN-aware `min`/`max` take
            // several instructions each on the baseline target)
            let (near, far) = if a < c { (a, c) } else { (c, a) };
            t0 = if near > t0 { near } else { t0 };
            t1 = if far < t1 { far } else { t1 };
        }
    }
    if !(t1 > t0) {
        return None;
    }
    let r = b.inv_spacing;
    Some(IndexRay {
        q0: [(o[0] * r[0]) as f32, (o[1] * r[1]) as f32, (o[2] * r[2]) as f32],
        dq: [(d[0] * r[0]) as f32, (d[1] * r[1]) as f32, (d[2] * r[2]) as f32],
        t0: t0 as f32,
        t1: t1 as f32,
    })
}

fn validate(volume_geom: &Geometry, st: &RenderSettings, classifier: Option<&Classifier>) -> Result<f32> {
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
    if !(st.early_termination > 0.0 && st.early_termination <= 1.0) {
        return invalid(format!("early_termination must lie in (0, 1], got {}", st.early_termination));
    }
    if let Some((w, l)) = st.window_level {
        if !(w > 0.0 && w.is_finite() && l.is_finite()) {
            return invalid(format!("window must be positive and level finite, got window {w}, level {l}"));
        }
    }
    if let Some(gl) = &st.geometry {
        let n = st.width * st.height;
        if gl.rgba.len() != n || gl.depth.len() != n {
            return invalid(format!("the geometry layer must hold {}×{} pixels", st.width, st.height));
        }
    }
    for (p, n) in &st.clip_planes {
        if p.iter().chain(n.iter()).any(|x| !x.is_finite()) || math::norm(*n) == 0.0 {
            return invalid(format!("clip plane ({p:?}, {n:?}) needs a finite point and a non-zero normal"));
        }
    }
    if let Some(b) = st.crop {
        if b.iter().any(|x| !x.is_finite()) || b[0] > b[1] || b[2] > b[3] || b[4] > b[5] {
            return invalid(format!(
                "crop must be (xmin, xmax, ymin, ymax, zmin, zmax) with min ≤ max, got {b:?}"
            ));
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
        for sf in &st.surfaces {
            if !sf.value.is_finite()
                || !(0.0..=1.0).contains(&sf.alpha)
                || sf.color.iter().any(|c| !(0.0..=1.0).contains(c))
            {
                return invalid(format!(
                    "iso surface {sf:?} needs a finite value and colour/opacity in [0, 1]"
                ));
            }
        }
    }
    if st.mode == Mode::Dvr {
        match classifier {
            None => return invalid("direct volume rendering needs a transfer function"),
            Some(c) if c.needs_gradient() && st.classification == Classification::Pre => {
                return invalid("pre-classification works with 1D transfer functions only");
            }
            _ => {}
        }
    }
    Ok(step as f32)
}

/// Every value a sample of `filter` can take, without the skipping grid: the value range,
/// widened by Catmull–Rom's overshoot.
fn prepared_sample_range<T: Voxel>(p: &PreparedVolume<'_, '_, T>, filter: Filter) -> Option<(f32, f32)> {
    let (lo, hi) = p.value_range().0?;
    let o = filter.overshoot() as f64 * (hi - lo);
    Some(((lo - o) as f32, (hi + o) as f32))
}

/// Renders `volume` through `camera`. `classifier` is needed for DVR and optional for the
/// projections (where it supplies a colour map instead of the grey window/level ramp).
/// Builds the acceleration structures for this one image; see [`render_prepared`] to keep them.
pub fn render<T: Voxel>(
    volume: &Volume<'_, T>,
    camera: &Camera,
    classifier: Option<&Classifier>,
    st: &RenderSettings,
    progress: Option<&Progress>,
) -> Result<Image> {
    render_prepared(volume, camera, classifier, st, progress, &Prepared::new())
}

/// [`render`] with the volume's acceleration structures (grids, value range, gradient cache)
/// taken from `prepared`, built there on first use and kept for the next frame.
pub fn render_prepared<T: Voxel>(
    volume: &Volume<'_, T>,
    camera: &Camera,
    classifier: Option<&Classifier>,
    st: &RenderSettings,
    progress: Option<&Progress>,
    prepared: &Prepared,
) -> Result<Image> {
    let geom = volume.geometry();
    let step = validate(geom, st, classifier)?;
    let frame = camera.frame(st.width, st.height)?;
    // (the volume's fingerprint checked once for the whole frame)
    let prepared = prepared.of(volume);
    let sampler_filter = if st.mode == Mode::Iso { Filter::Trilinear } else { st.filter };
    let sampler = Sampler::new(volume, sampler_filter);
    let (w, h) = (st.width, st.height);
    let (tiles_x, tiles_y) = (w.div_ceil(TILE), h.div_ceil(TILE));
    if let Some(p) = progress {
        p.start(tiles_x * tiles_y);
    }
    let needs_range = (st.window_level.is_none() && matches!(st.mode, Mode::Projection(_)))
        || (st.gradient_threshold.is_none() && st.shading.is_on());
    let range = if needs_range { prepared.value_range().0.unwrap_or((0.0, 1.0)) } else { (0.0, 1.0) };
    let (window, level) = match st.window_level {
        Some(wl) => wl,
        None if ((range.1 - range.0) as f32) > 0.0 => (range.1 - range.0, 0.5 * (range.0 + range.1)),
        // a volume of one value (or a range below what f32 resolves) has no window to span:
        // any window centred on it draws it mid-grey (one that rounded to 0 in f32 drew NaN)
        None => (1.0, 0.5 * (range.0 + range.1)),
    };
    let grad_threshold = st
        .gradient_threshold
        .unwrap_or(0.02 * (range.1 - range.0) / geom.min_spacing())
        .max(f64::MIN_POSITIVE) as f32;
    let gframe = GradientFrame::new(geom.spacing, &geom.direction);
    let needs_gradient =
        st.shading.is_on() || classifier.is_some_and(|c| c.needs_gradient() && st.mode == Mode::Dvr);
    let cache = (st.gradient_cache && needs_gradient).then(|| prepared.gradient(st.gradient));
    let gradient = match &cache {
        Some(c) => GradientSource::Cached(c.as_ref()),
        None => GradientSource::OnTheFly(st.gradient, gframe),
    };
    let light = {
        let fwd = frame.forward();
        let right = crate::math::normalize(crate::math::cross(fwd, camera.view_up));
        let up = crate::math::cross(right, fwd);
        st.shading.light_dir(right, up, fwd)
    };
    let grey_lo = (level - window / 2.0) as f32;
    // (a window too narrow for f32 is a step at the level, not a division by zero)
    let window = (window as f32).max(f32::MIN_POSITIVE);
    let params = DvrParams {
        step,
        optical: st.optical,
        compositing: st.compositing,
        early_termination: st.early_termination,
        classification: st.classification,
        shading: st.shading,
        gradient,
        light,
        grad_threshold,
        table: None,
        pre_table: None,
    };
    let bg = st.background;
    // (the average skips no sample, but sums stretches of one value in closed form, and
    // only nearest and trilinear samples of equal voxels are that value to the bit)
    let use_grid = st.empty_space_skipping
        && (st.mode != Mode::Projection(ProjectionKind::Average) || st.filter.keeps_constants());
    let filter = if st.mode == Mode::Iso { Filter::Trilinear } else { st.filter };
    let grid = use_grid.then(|| prepared.grid(filter));
    let grid = grid.as_deref();
    // the greatest magnitude a finite sample can take, for the average's fixed-point sums
    let bound = match st.mode {
        Mode::Projection(ProjectionKind::Average) => {
            let (lo, hi) = prepared.value_range().0.unwrap_or((0.0, 0.0));
            (lo.abs().max(hi.abs()) + f64::from(st.filter.overshoot()) * (hi - lo)) as f32
        }
        _ => 0.0,
    };
    // DVR's classification, kept across frames that share the transfer function and step
    // (see `Classified`): 1D transfer functions tabulated over every value a sample can
    // take, one flag per macrocell (nothing in it can be seen) and the leap distances
    let classified = match (classifier, st.mode) {
        (Some(c), Mode::Dvr) => {
            let post = st.classification == Classification::Post;
            // (from the volume, not the grid: with skipping on or off, the same tables)
            let range = if c.needs_gradient() { None } else { prepared_sample_range(&prepared, filter) };
            let key = ClassifiedKey {
                classifier: c,
                classification: st.classification,
                step,
                filter: grid.is_some().then_some(filter),
                range,
            };
            Some(prepared.classified(key, || {
                let table = range.filter(|_| post).and_then(|(lo, hi)| OpticalTable::new(c, lo, hi, step));
                let pre_table = range.filter(|_| !post).and_then(|(lo, hi)| PreTable::new(c, lo, hi));
                // (against the table a sample will read, where there is one, so that
                // skipping never changes a pixel)
                let flags = grid.map(|g| match (&table, &pre_table) {
                    (Some(t), _) => g.classify_with(|a, b| t.is_transparent(a, b)),
                    (None, Some(t)) => g.classify_with(|a, b| t.is_transparent(a, b)),
                    (None, None) => g.classify(c),
                });
                let empty = grid.zip(flags.as_ref()).map(|(g, f)| EmptySpace::new(g.cells(), f));
                Classified { table, pre_table, flags, empty }
            }))
        }
        _ => None,
    };
    let params = DvrParams {
        table: classified.as_ref().and_then(|c| c.table.as_ref()),
        pre_table: classified.as_ref().and_then(|c| c.pre_table.as_ref()),
        ..params
    };
    // one flag per macrocell: nothing in it can be seen (with this transfer function; or
    // for iso-surfaces, no iso-value lies in its range, so no surface crosses it: the cells
    // the iso walk skips)
    let iso_flags = match (grid, st.mode) {
        (Some(g), Mode::Iso) => {
            let span = iso_span(&st.surfaces);
            Some(g.classify_with(|a, b| misses_span(a, b, span)))
        }
        _ => None,
    };
    let flags = classified.as_ref().and_then(|c| c.flags.as_ref()).or(iso_flags.as_ref());
    let empty = classified.as_ref().and_then(|c| c.empty.as_ref());
    let skip = grid.zip(empty);
    // rays are made in the volume's frame; the world ray only where something needs it
    let local_frame = frame.transformed(|p| geom.world_to_local(p), |d| geom.world_dir_to_local(d));
    // the pixels whose rays can meet a visible cell: the others see the background only
    let footprint =
        grid.zip(flags).and_then(|(g, f)| Footprint::new(&local_frame, geom.spacing, g.cells(), f, w, h));
    let iso = IsoParams {
        surfaces: &st.surfaces,
        shading: st.shading,
        gradient,
        light,
        early_termination: st.early_termination,
        grid,
    };

    let box_frame = BoxFrame::new(geom);
    let needs_world_ray =
        !st.clip_planes.is_empty() || st.crop.is_some() || st.shading.is_on() || st.mode == Mode::Iso;
    // (`guess`: a neighbour's projected value, which speeds up MIP and MinIP without changing
    // them; the pixel's own projected value is returned beside its colour and depth)
    let count = st.count_samples;
    // (the pixel, its projected value, with `count` the samples it reconstructed, and whether
    // its ray was cast)
    #[allow(clippy::type_complexity)]
    let shade_pixel =
        |px: usize, py: usize, guess: Option<f32>| -> (([f32; 4], f32), Option<f32>, u64, bool) {
            let (wx, wy) = (px as f64 + 0.5, py as f64 + 0.5);
            // what lies behind the volume: the geometry layer over the background
            let (behind, geo_depth) = match &st.geometry {
                Some(gl) => {
                    let [r, g, b, a] = gl.rgba[py * w + px];
                    let t = 1.0 - a;
                    ([r + t * bg[0], g + t * bg[1], b + t * bg[2], a], gl.depth[py * w + px])
                }
                None => ([bg[0], bg[1], bg[2], 0.0], f32::INFINITY),
            };
            // the depths within which this pixel's ray may meet a visible cell
            let depths = match &footprint {
                Some(f) => match f.depths(px, py) {
                    Some(d) => Some(d),
                    // (what the integrator gives a ray that meets no visible cell: nothing, and
                    // the background and geometry behind it)
                    None => return ((behind, geo_depth), None, 0, false),
                },
                None => None,
            };
            let local_ray = local_frame.ray(wx, wy);
            let world_ray = needs_world_ray.then(|| frame.ray(wx, wy));
            let (c0, c1) = match &world_ray {
                Some(r) => clip_interval(r, &st.clip_planes, st.crop),
                None => (0.0, f64::INFINITY),
            };
            let Some(ray) = clipped_local_ray(&box_frame, local_ray, c0, c1.min(geo_depth as f64)) else {
                return ((behind, geo_depth), None, 0, false);
            };
            // the times of those depths along the ray, rounded outward: where its walk begins and ends
            let walk = match depths {
                Some([z0, z1]) => {
                    let t = |z: f32| local_frame.ray_time(&local_ray, z as f64) as f32;
                    (math::next_down(t(z0)), math::next_up(t(z1)))
                }
                None => (f32::NEG_INFINITY, f32::INFINITY),
            };
            let skip = skip.map(|(g, e)| (g, e, walk));
            let view = match world_ray {
                Some(Ray { dir: d, .. }) => [-d[0] as f32, -d[1] as f32, -d[2] as f32],
                None => [0.0; 3], // (unshaded DVR and the projections: unused)
            };
            let j = if st.jitter { pixel_jitter(st.seed, px, py) } else { 1.0 };
            let over = |[r, g, b, a]: [f32; 4]| {
                let t = 1.0 - a;
                [r + t * behind[0], g + t * behind[1], b + t * behind[2], a + t * behind[3]]
            };
            match st.mode {
                Mode::Dvr => {
                    let cls = classifier.expect("validated above");
                    let (c, depth, n) = if count {
                        integrate_dvr::<T, true>(&sampler, cls, &ray, j, &params, skip, view)
                    } else {
                        integrate_dvr::<T, false>(&sampler, cls, &ray, j, &params, skip, view)
                    };
                    ((over(c), depth.min(geo_depth)), None, n, true)
                }
                Mode::Iso => {
                    // (the voxel walk only where a cell holds an iso-value: the hits keep their times)
                    let (t0, t1) = (ray.t0.max(walk.0), ray.t1.min(walk.1));
                    if !(t0 < t1) {
                        return ((behind, geo_depth), None, 0, false);
                    }
                    let (c, depth) = integrate_iso(&sampler, &IndexRay { t0, t1, ..ray }, &iso, view);
                    ((over(c), depth.min(geo_depth)), None, 0, true)
                }
                Mode::Projection(kind) => {
                    let (v, n) = if count {
                        integrate_projection::<T, true>(&sampler, &ray, j, step, kind, grid, guess, bound)
                    } else {
                        integrate_projection::<T, false>(&sampler, &ray, j, step, kind, grid, guess, bound)
                    };
                    match v {
                        None => ((behind, geo_depth), None, n, true),
                        Some(v) => {
                            let c = match classifier {
                                Some(cls) => cls.color_map(v),
                                // a division, not a reciprocal product: exact where numpy's f32 division is
                                None => [((v - grey_lo) / window).clamp(0.0, 1.0); 3],
                            };
                            (([c[0], c[1], c[2], 1.0], ray.t0), Some(v), n, true)
                        }
                    }
                }
            }
        };

    let lesser_guess = st.mode != Mode::Projection(ProjectionKind::Min);
    let guess_margin = match st.mode {
        Mode::Projection(ProjectionKind::Max | ProjectionKind::Min) if grid.is_some() => {
            let (lo, hi) = prepared.value_range().0.unwrap_or((0.0, 0.0));
            (0.004 * (hi - lo)) as f32
        }
        _ => 0.0,
    };
    let samples = std::sync::atomic::AtomicU64::new(0);
    let rays = std::sync::atomic::AtomicU64::new(0);
    let tiles: Vec<Vec<([f32; 4], f32)>> = (0..tiles_x * tiles_y)
        .into_par_iter()
        .map(|ti| {
            if progress.is_some_and(|p| p.is_cancelled()) {
                return Err(Error::Cancelled);
            }
            let (tx, ty) = (ti % tiles_x, ti / tiles_x);
            let (x0, y0) = (tx * TILE, ty * TILE);
            let (x1, y1) = ((x0 + TILE).min(w), (y0 + TILE).min(h));
            let mut out = Vec::with_capacity((x1 - x0) * (y1 - y0));
            // each pixel's guess is the lesser (MIP; MinIP: greater) of its left and upper
            // neighbours' projected values, inside the tile, so it is the same whatever the
            // threads do
            let mut above = [None::<f32>; TILE];
            let (mut taken, mut cast) = (0u64, 0u64);
            for py in y0..y1 {
                let mut left: Option<f32> = None;
                for px in x0..x1 {
                    let up = above[px - x0];
                    let guess = match (left, up) {
                        (Some(a), Some(b)) => Some(if lesser_guess { a.min(b) } else { a.max(b) }),
                        (a, b) => a.or(b),
                    };
                    // a little short of the neighbours, so that a pixel whose extreme falls
                    // just shy of theirs rarely needs the second pass: with no margin a third
                    // of the phantom's pixels needed it and MIP got slower; margins of
                    // 0.25-1.2 % of the value range were all faster, 0.4 % about the best
                    let guess = guess.map(|x| if lesser_guess { x - guess_margin } else { x + guess_margin });
                    let (pixel, v, n, c) = shade_pixel(px, py, guess);
                    taken += n;
                    cast += u64::from(c);
                    left = v;
                    above[px - x0] = v;
                    out.push(pixel);
                }
            }
            if count {
                samples.fetch_add(taken, std::sync::atomic::Ordering::Relaxed);
                rays.fetch_add(cast, std::sync::atomic::Ordering::Relaxed);
            }
            if let Some(p) = progress {
                p.advance();
            }
            Ok(out)
        })
        .collect::<Result<_>>()?;

    // (put together a band of tile rows per task: a 512² image's 5 MB written by one thread,
    // page faults included, took 2.5-3 ms of a 75 ms frame on the 2-core VM)
    let mut rgba = vec![0.0f32; w * h * 4];
    let mut depth = vec![f32::INFINITY; w * h];
    rgba.par_chunks_mut(w * TILE * 4).zip(depth.par_chunks_mut(w * TILE)).enumerate().for_each(
        |(ty, (rgba, depth))| {
            for tx in 0..tiles_x {
                let x0 = tx * TILE;
                let tw = (x0 + TILE).min(w) - x0;
                for (k, (px, d)) in tiles[ty * tiles_x + tx].iter().enumerate() {
                    let (x, y) = (x0 + k % tw, k / tw);
                    rgba[(y * w + x) * 4..(y * w + x) * 4 + 4].copy_from_slice(px);
                    depth[y * w + x] = *d;
                }
            }
        },
    );
    let counted = count && matches!(st.mode, Mode::Dvr | Mode::Projection(_));
    let samples = counted.then(|| samples.into_inner());
    let rays = count.then(|| rays.into_inner());
    Ok(Image { width: w, height: h, rgba, depth, samples, rays })
}

#[cfg(test)]
mod tests;

#[cfg(test)]
mod iso_tests;
