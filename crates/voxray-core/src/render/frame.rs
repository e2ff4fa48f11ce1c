//! A frame: what is worked out once for all its rays ([`Frame::new`]), and the tracer that
//! integrates one pixel's ray and one tile of them ([`Frame::trace_tile`]).

use std::sync::Arc;

use super::ray::{clip_interval, clipped_local_ray, index_line, BoxFrame};
use crate::accel::{
    Classified, ClassifiedKey, EmptySpace, Footprint, MacroGrid, PreparedVolume, RayIntervals,
};
use crate::camera::{Camera, CameraFrame, Ray};
use crate::classify::{Classification, Classifier, OpticalTable, PreIntegral, PreTable};
use crate::gradient::{GradientCache, GradientFrame, GradientSource};
use crate::image::TILE;
use crate::integrate::{
    integrate_dvr, integrate_iso, integrate_projection, iso_span, misses_span, DvrParams, IndexRay,
    IsoParams, Majorants, OpticalModel, ProjectionKind, Scatter,
};
use crate::math;
use crate::rng::{pixel_jitter, pixel_key, PathRng};
use crate::sampler::{Filter, Sampler};
use crate::settings::{default_lights, Mode, RenderSettings};
use crate::volume::{Volume, Voxel};

/// A pixel as the tracer leaves it: its colour and depth, with `count` the samples it
/// reconstructed, whether its ray was cast, and its projected value (MIP's and MinIP's
/// neighbours start from it).
pub(super) struct Traced {
    pub pixel: ([f32; 4], f32),
    pub value: Option<f32>,
    pub samples: u64,
    pub cast: bool,
}

/// Everything a frame's rays share, made once per frame.
pub(super) struct Frame<'v, T: Voxel> {
    st: &'v RenderSettings,
    classifier: Option<&'v Classifier>,
    sampler: Sampler<'v, T>,
    /// The camera's rays in the world and in the volume's local frame.
    world: CameraFrame,
    local: CameraFrame,
    box_frame: BoxFrame,
    step: f32,
    /// The grey map of the projections: `(v − grey_lo) / window`.
    grey_lo: f32,
    window: f32,
    /// The greatest magnitude a finite sample can take (the average's fixed-point sums).
    bound: f32,
    /// How far short of its neighbours' extremes a MIP or MinIP pixel's guess starts.
    guess_margin: f32,
    light: [f32; 3],
    grad_threshold: f32,
    gframe: GradientFrame,
    needs_world_ray: bool,
    grid: Option<Arc<MacroGrid>>,
    classified: Option<Arc<Classified>>,
    cache: Option<Arc<GradientCache>>,
    /// The pixels whose rays can meet a visible cell: the others see the background only.
    footprint: Option<Footprint>,
    /// The scattering models' lights and light volumes.
    scatter: Option<Scatter<'v>>,
    /// Multiple scattering's majorants of κ.
    majorants: Option<Majorants>,
}

/// Every value a sample of `filter` can take, without the skipping grid: the value range,
/// widened by Catmull–Rom's overshoot.
fn sample_range<T: Voxel>(p: &PreparedVolume<'_, '_, T>, filter: Filter) -> Option<(f32, f32)> {
    let (lo, hi) = p.value_range().0?;
    let o = filter.overshoot() as f64 * (hi - lo);
    Some(((lo - o) as f32, (hi + o) as f32))
}

impl<'v, T: Voxel> Frame<'v, T> {
    /// Sets up a frame of validated settings `st` (`step` from [`RenderSettings::validate`]),
    /// taking the volume's structures from `prepared` (built there on first use).
    pub fn new(
        volume: &'v Volume<'_, T>,
        camera: &Camera,
        classifier: Option<&'v Classifier>,
        st: &'v RenderSettings,
        step: f32,
        prepared: &PreparedVolume<'_, '_, T>,
    ) -> crate::Result<Self> {
        let geom = volume.geometry();
        let world = camera.frame(st.width, st.height)?;
        let filter = if st.mode == Mode::Iso { Filter::Trilinear } else { st.filter };
        let sampler = Sampler::new(volume, filter);
        let needs_range = (st.window_level.is_none() && matches!(st.mode, Mode::Projection(_)))
            || (st.gradient_threshold.is_none() && st.shading.is_on());
        let range = if needs_range { prepared.value_range().0.unwrap_or((0.0, 1.0)) } else { (0.0, 1.0) };
        let (window, level) = match st.window_level {
            Some(wl) => wl,
            None if ((range.1 - range.0) as f32) > 0.0 => (range.1 - range.0, 0.5 * (range.0 + range.1)),
            // a volume of one value (or a range below what f32 resolves) has no window to
            // span: any window centred on it draws it mid-grey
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
        let light = {
            let fwd = world.forward();
            let right = math::normalize(math::cross(fwd, camera.view_up));
            let up = math::cross(right, fwd);
            st.shading.light_dir(right, up, fwd)
        };
        let grey_lo = (level - window / 2.0) as f32;
        // (a window too narrow for f32 is a step at the level, not a division by zero)
        let window = (window as f32).max(f32::MIN_POSITIVE);
        // (the average skips no sample, but sums stretches of one value in closed form, and
        // only nearest and trilinear samples of equal voxels are that value to the bit)
        let use_grid = st.empty_space_skipping
            && (st.mode != Mode::Projection(ProjectionKind::Average) || st.filter.keeps_constants());
        let grid = use_grid.then(|| prepared.grid(filter));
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
        let g = grid.as_deref();
        let classified = match (classifier, st.mode) {
            (Some(c), Mode::Dvr) => {
                let post = st.classification == Classification::Post;
                // (from the volume, not the grid: with skipping on or off, the same tables)
                let range = if c.needs_gradient() { None } else { sample_range(prepared, filter) };
                let key = ClassifiedKey {
                    classifier: c,
                    classification: st.classification,
                    step,
                    filter: g.is_some().then_some(filter),
                    range,
                };
                Some(prepared.classified(key, || {
                    let table =
                        range.filter(|_| post).and_then(|(lo, hi)| OpticalTable::new(c, lo, hi, step));
                    let of = |k: Classification| range.filter(|_| st.classification == k);
                    let pre_table = of(Classification::Pre).and_then(|(lo, hi)| PreTable::new(c, lo, hi));
                    let integral =
                        of(Classification::PreIntegrated).and_then(|(lo, hi)| PreIntegral::new(c, lo, hi));
                    // (against the table a sample will read, where there is one, so that
                    // skipping never changes a pixel)
                    let flags = g.map(|g| match (&table, &pre_table, &integral) {
                        (Some(t), _, _) => g.classify_with(|a, b| t.is_transparent(a, b)),
                        (None, Some(t), _) => g.classify_with(|a, b| t.is_transparent(a, b)),
                        (None, None, Some(t)) => g.classify_with(|a, b| t.is_transparent(a, b)),
                        (None, None, None) => g.classify(c),
                    });
                    let empty = g.zip(flags.as_ref()).map(|(g, f)| EmptySpace::new(g.cells(), f));
                    Classified { table, pre_table, integral, flags, empty, derived: Default::default() }
                }))
            }
            _ => None,
        };
        // one flag per macrocell: nothing in it can be seen (with this transfer function; or
        // for iso-surfaces, no iso-value lies in its range, so no surface crosses it)
        let iso_flags = match (g, st.mode) {
            (Some(g), Mode::Iso) => {
                let span = iso_span(&st.surfaces);
                Some(g.classify_with(|a, b| misses_span(a, b, span)))
            }
            _ => None,
        };
        let flags = classified.as_ref().and_then(|c| c.flags.as_ref()).or(iso_flags.as_ref());
        // rays are made in the volume's frame; the world ray only where something needs it
        let local = world.transformed(|p| geom.world_to_local(p), |d| geom.world_dir_to_local(d));
        // (surfaces in a scattering medium, and meshes anywhere, may lie where it is clear:
        // every ray is cast)
        let flags = flags.filter(|_| (st.mode != Mode::Dvr || st.surfaces.is_empty()) && st.scene.is_none());
        let footprint = g
            .zip(flags)
            .and_then(|(g, f)| Footprint::new(&local, geom.spacing, g.cells(), f, st.width, st.height));
        let guess_margin = match st.mode {
            Mode::Projection(ProjectionKind::Max | ProjectionKind::Min) if g.is_some() => {
                let (lo, hi) = prepared.value_range().0.unwrap_or((0.0, 0.0));
                (0.004 * (hi - lo)) as f32
            }
            _ => 0.0,
        };
        // (iso-surfaces lit by the scattering models are alone in clear space: no medium)
        let scatters =
            matches!(st.optical, OpticalModel::SingleScattering | OpticalModel::MultipleScattering);
        let medium = match st.mode {
            Mode::Dvr => classifier,
            _ => None,
        };
        let scatter = match (scatters, st.mode) {
            (true, Mode::Dvr | Mode::Iso) => {
                let fwd = world.forward();
                let right = math::normalize(math::cross(fwd, camera.view_up));
                let up = math::cross(right, fwd);
                Some(
                    Scatter::new(
                        &sampler,
                        geom,
                        medium,
                        classified.clone(),
                        &st.lights.clone().unwrap_or_else(|| {
                            default_lights(
                                st.mode == Mode::Iso || !st.surfaces.is_empty() || st.scene.is_some(),
                            )
                        }),
                        (right, up, fwd),
                        st.phase,
                        step,
                        st.early_termination,
                        st.shadows,
                        &st.clip_planes,
                        st.crop,
                    )
                    .with_scene(st.scene.as_deref()),
                )
            }
            _ => None,
        };
        // (from the grid whether or not skipping is on: delta tracking needs bounds)
        // (iso mode's paths meet the surfaces alone, in no medium)
        let majorants = match (&scatter, st.optical, st.mode) {
            (Some(sc), OpticalModel::MultipleScattering, Mode::Dvr) => {
                Some(Majorants::new(&prepared.grid(filter), sc, st.majorants))
            }
            (Some(_), OpticalModel::MultipleScattering, Mode::Iso) => Some(Majorants::none()),
            _ => None,
        };
        let needs_world_ray = !st.clip_planes.is_empty()
            || st.crop.is_some()
            || st.shading.is_on()
            || st.mode == Mode::Iso
            || scatter.is_some();
        Ok(Frame {
            st,
            classifier,
            sampler,
            world,
            local,
            box_frame: BoxFrame::new(geom),
            step,
            grey_lo,
            window,
            bound,
            guess_margin,
            light,
            grad_threshold,
            gframe,
            needs_world_ray,
            grid,
            classified,
            cache,
            footprint,
            scatter,
            majorants,
        })
    }

    /// The integrators' parameters, borrowing the frame's tables and caches.
    pub(super) fn params(&self) -> (DvrParams<'_>, IsoParams<'_>) {
        let st = self.st;
        let gradient = match &self.cache {
            Some(c) => GradientSource::Cached(c.as_ref()),
            None => GradientSource::OnTheFly(st.gradient, self.gframe),
        };
        let dvr = DvrParams {
            step: self.step,
            optical: st.optical,
            compositing: st.compositing,
            early_termination: st.early_termination,
            classification: st.classification,
            shading: st.shading,
            gradient,
            light: self.light,
            grad_threshold: self.grad_threshold,
            table: self.classified.as_ref().and_then(|c| c.table.as_ref()),
            pre_table: self.classified.as_ref().and_then(|c| c.pre_table.as_ref()),
            integral: self.classified.as_ref().and_then(|c| c.integral.as_ref()),
        };
        let iso = IsoParams {
            surfaces: &st.surfaces,
            shading: st.shading,
            gradient,
            light: self.light,
            early_termination: st.early_termination,
            grid: self.grid.as_deref(),
        };
        (dvr, iso)
    }

    /// One pixel's ray; `guess` is a neighbour's projected value (MIP and MinIP find their
    /// extreme faster from it; it never changes the answer).
    #[inline]
    pub(super) fn trace_pixel(
        &self,
        dvr: &DvrParams<'_>,
        iso: &IsoParams<'_>,
        px: usize,
        py: usize,
        guess: Option<f32>,
    ) -> Traced {
        let st = self.st;
        let (w, bg) = (st.width, st.background);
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
        // (the scattering models' rays that leave the volume see the environment, if any)
        let behind = match (&self.scatter, &st.geometry) {
            (Some(sc), None) => match sc.environment(self.world.ray(wx, wy).dir) {
                Some([r, g, b]) => [r, g, b, 0.0],
                None => behind,
            },
            _ => behind,
        };
        let missed = Traced { pixel: (behind, geo_depth), value: None, samples: 0, cast: false };
        let over = |[r, g, b, a]: [f32; 4]| {
            let t = 1.0 - a;
            [r + t * behind[0], g + t * behind[1], b + t * behind[2], a + t * behind[3]]
        };
        if let (Some(sc), Some(maj)) = (&self.scatter, &self.majorants) {
            let (c, depth, samples, cast) = self.trace_paths(sc, maj, iso, px, py, geo_depth);
            return Traced { pixel: (over(c), depth.min(geo_depth)), value: None, samples, cast };
        }
        // the depths within which this pixel's ray may meet a visible cell
        let depths = match &self.footprint {
            Some(f) => match f.depths(px, py) {
                Some(d) => Some(d),
                None => return missed,
            },
            None => None,
        };
        let local_ray = self.local.ray(wx, wy);
        let world_ray = self.needs_world_ray.then(|| self.world.ray(wx, wy));
        let (c0, c1) = match &world_ray {
            Some(r) => clip_interval(r, &st.clip_planes, st.crop),
            None => (0.0, f64::INFINITY),
        };
        let Some(ray) = self.index_ray(local_ray, c0, c1.min(geo_depth as f64)) else {
            return missed;
        };
        // the times of those depths along the ray, rounded outward: where its walk begins and ends
        let walk = match depths {
            Some([z0, z1]) => {
                let t = |z: f32| self.local.ray_time(&local_ray, z as f64) as f32;
                (math::next_down(t(z0)), math::next_up(t(z1)))
            }
            None => (f32::NEG_INFINITY, f32::INFINITY),
        };
        let view = match world_ray {
            Some(Ray { dir: d, .. }) => [-d[0] as f32, -d[1] as f32, -d[2] as f32],
            None => [0.0; 3], // (unshaded DVR and the projections: unused)
        };
        let j = if st.jitter { pixel_jitter(st.seed, px, py) } else { 1.0 };
        let grid = self.grid.as_deref();
        let s = &self.sampler;
        match st.mode {
            Mode::Dvr => {
                let cls = self.classifier.expect("validated");
                let empty = self.classified.as_ref().and_then(|c| c.empty.as_ref());
                let intervals = match grid.zip(empty) {
                    // (plain comparisons: the times are never NaN)
                    Some((grid, space)) => RayIntervals::Visible {
                        grid,
                        space,
                        q0: ray.q0,
                        dq: ray.dq,
                        from: if walk.0 > ray.t0 { walk.0 } else { ray.t0 },
                        to: if walk.1 < ray.t1 { walk.1 } else { ray.t1 },
                    },
                    None => RayIntervals::Whole { t0: ray.t0, t1: ray.t1 },
                };
                if let (Some(sc), Some(w)) = (&self.scatter, &world_ray) {
                    let (c, depth, n) =
                        sc.integrate(s, &ray, (w.origin, w.dir), j, intervals, self.lit_surfaces(iso));
                    let n = if st.count_samples { n } else { 0 };
                    return Traced {
                        pixel: (over(c), depth.min(geo_depth)),
                        value: None,
                        samples: n,
                        cast: true,
                    };
                }
                let (c, depth, n) = if st.count_samples {
                    integrate_dvr::<T, true>(s, cls, &ray, j, dvr, intervals, view)
                } else {
                    integrate_dvr::<T, false>(s, cls, &ray, j, dvr, intervals, view)
                };
                Traced { pixel: (over(c), depth.min(geo_depth)), value: None, samples: n, cast: true }
            }
            Mode::Iso => {
                // (the voxel walk only where a cell holds an iso-value: the hits keep their times)
                let (t0, t1) = (ray.t0.max(walk.0), ray.t1.min(walk.1));
                if !(t0 < t1) && st.scene.is_none() {
                    return missed;
                }
                let ray = IndexRay { t0, t1, ..ray };
                if let (Some(sc), Some(w)) = (&self.scatter, &world_ray) {
                    return match sc.lit_surface(s, Some(iso), &ray, (w.origin, w.dir)) {
                        Some((c, depth)) => Traced { pixel: (c, depth), value: None, samples: 0, cast: true },
                        None => Traced { cast: true, ..missed },
                    };
                }
                let (c, depth) = integrate_iso(s, &ray, iso, view);
                Traced { pixel: (over(c), depth.min(geo_depth)), value: None, samples: 0, cast: true }
            }
            Mode::Projection(kind) => {
                let (step, bound) = (self.step, self.bound);
                let (v, n) = if st.count_samples {
                    integrate_projection::<T, true>(s, &ray, j, step, kind, grid, guess, bound)
                } else {
                    integrate_projection::<T, false>(s, &ray, j, step, kind, grid, guess, bound)
                };
                match v {
                    None => Traced { samples: n, cast: true, ..missed },
                    Some(v) => {
                        let c = match self.classifier {
                            Some(cls) => cls.color_map(v),
                            // a division, not a reciprocal product: exact where numpy's f32 division is
                            None => [((v - self.grey_lo) / self.window).clamp(0.0, 1.0); 3],
                        };
                        Traced {
                            pixel: ([c[0], c[1], c[2], 1.0], ray.t0),
                            value: Some(v),
                            samples: n,
                            cast: true,
                        }
                    }
                }
            }
        }
    }

    /// Multiple scattering's pixel: the mean of its paths, each through its own point of the
    /// pixel (uniform over its square: the box filter), premultiplied by the share whose first
    /// flight met the medium (what lies behind is the caller's), the nearest first event of its
    /// paths (the depth), the collisions counted, and whether a path met the box. Not limited
    /// by the footprint, which holds for the pixel's centre only.
    fn trace_paths(
        &self,
        sc: &Scatter<'_>,
        maj: &Majorants,
        iso: &IsoParams<'_>,
        px: usize,
        py: usize,
        geo_depth: f32,
    ) -> ([f32; 4], f32, u64, bool) {
        let st = self.st;
        let key = pixel_key(st.seed, px, py);
        let first = st.sample_offset as u64;
        let n = st.samples_per_pixel.max(1) as u64;
        let (mut sum, mut hits, mut events, mut cast) = ([0.0f64; 3], 0u64, 0u64, false);
        let mut depth = f32::INFINITY;
        for i in first..first + n {
            let mut rng = PathRng::new(key, i);
            let (wx, wy) = (px as f64 + rng.uniform() as f64, py as f64 + rng.uniform() as f64);
            let w = self.world.ray(wx, wy);
            let (c0, c1) = clip_interval(&w, &st.clip_planes, st.crop);
            let local = self.local.ray(wx, wy);
            let Some(ray) = self.index_ray(local, c0, c1.min(geo_depth as f64)) else {
                continue;
            };
            cast = true;
            let world = (w.origin, w.dir);
            let (c, hit, k) = sc.trace_path(
                &self.sampler,
                maj,
                &ray,
                world,
                &mut rng,
                st.max_bounces,
                self.lit_surfaces(iso),
            );
            for (acc, x) in sum.iter_mut().zip(c) {
                *acc += x as f64;
            }
            if let Some(t) = hit {
                hits += 1;
                depth = if t < depth { t } else { depth };
            }
            events += k;
        }
        let [r, g, b] = sum.map(|x| (x / n as f64) as f32);
        let samples = if st.count_samples { events } else { 0 };
        ([r, g, b, (hits as f64 / n as f64) as f32], depth, samples, cast)
    }

    /// A local ray in index space, clipped to the cuts `[c0, c1]` and the box; where it misses
    /// the box, the whole line if the scene's meshes and planes may still meet it, else None.
    fn index_ray(&self, local: Ray, c0: f64, c1: f64) -> Option<IndexRay> {
        clipped_local_ray(&self.box_frame, local, c0, c1)
            .or_else(|| self.st.scene.is_some().then(|| index_line(&self.box_frame, local)))
    }

    /// The opaque iso-surfaces the scattering models light, where there are any: iso mode's,
    /// or those embedded in the medium.
    fn lit_surfaces<'a>(&self, iso: &'a IsoParams<'a>) -> Option<&'a IsoParams<'a>> {
        (self.st.mode == Mode::Iso || !self.st.surfaces.is_empty()).then_some(iso)
    }

    /// The guess for a pixel from its traced neighbours' projected values: the lesser of them
    /// for MIP (MinIP: the greater), a little short of it, so that a pixel whose extreme falls
    /// just shy of theirs rarely needs a second pass.
    pub(super) fn guess(&self, a: Option<f32>, b: Option<f32>) -> Option<f32> {
        let lesser = self.st.mode != Mode::Projection(ProjectionKind::Min);
        let g = match (a, b) {
            (Some(a), Some(b)) => Some(if lesser { a.min(b) } else { a.max(b) }),
            (a, b) => a.or(b),
        };
        let m = self.guess_margin;
        g.map(|x| if lesser { x - m } else { x + m })
    }

    /// The settings the frame was made for.
    pub(super) fn settings(&self) -> &RenderSettings {
        self.st
    }

    /// Tile `ti` (row-major over the image's tiles): its pixels row by row, the samples it
    /// reconstructed and the rays it cast.
    pub fn trace_tile(&self, ti: usize) -> (Vec<([f32; 4], f32)>, u64, u64) {
        let (dvr, iso) = self.params();
        let ((x0, y0), (x1, y1)) = tile_bounds(self.st, ti);
        let mut out = Vec::with_capacity((x1 - x0) * (y1 - y0));
        // each pixel's guess comes from its left and upper neighbours inside the tile, so it
        // is the same whatever the threads do
        let mut above = [None::<f32>; TILE];
        let (mut taken, mut cast) = (0u64, 0u64);
        for py in y0..y1 {
            let mut left: Option<f32> = None;
            for px in x0..x1 {
                let t = self.trace_pixel(&dvr, &iso, px, py, self.guess(left, above[px - x0]));
                taken += t.samples;
                cast += u64::from(t.cast);
                left = t.value;
                above[px - x0] = t.value;
                out.push(t.pixel);
            }
        }
        (out, taken, cast)
    }
}

/// Tile `ti`'s pixels `[x0, x1) × [y0, y1)` (row-major over the image's tiles).
pub(super) fn tile_bounds(st: &RenderSettings, ti: usize) -> ((usize, usize), (usize, usize)) {
    let (w, h) = (st.width, st.height);
    let tiles_x = w.div_ceil(TILE);
    let (x0, y0) = ((ti % tiles_x) * TILE, (ti / tiles_x) * TILE);
    ((x0, y0), ((x0 + TILE).min(w), (y0 + TILE).min(h)))
}
