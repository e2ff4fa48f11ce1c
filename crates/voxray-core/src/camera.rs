//! Cameras: one world-space ray per pixel.
//!
//! Right-handed as in OpenGL and VTK: `right = forward × up`. Pixel (0, 0) is the top-left one
//! and pixel centres sit at half-integers, so pixel (i, j) is sampled at (i + ½, j + ½).

use crate::error::{invalid, Result};
use crate::math::{self, V3};
use crate::volume::Geometry;

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Projection {
    /// `view_angle` is the full vertical angle in degrees.
    Perspective { view_angle: f64 },
    /// `parallel_scale` is half the view's height in world mm.
    Orthographic { parallel_scale: f64 },
}

/// A camera in world space (mm).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    pub position: V3,
    pub focal_point: V3,
    /// Orthogonal to the view direction, unit length.
    pub view_up: V3,
    pub projection: Projection,
}

/// A ray with a unit direction; `t` measures world mm from `origin`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ray {
    pub origin: V3,
    pub dir: V3,
}

impl Camera {
    /// A camera at `position` looking at `focal_point`. `up` need not be orthogonal to the
    /// view direction (it is orthogonalised, as VTK's OrthogonalizeViewUp does) but must not be
    /// parallel to it.
    pub fn look_at(position: V3, focal_point: V3, up: V3, projection: Projection) -> Result<Self> {
        let fwd = math::sub(focal_point, position);
        if !(math::norm(fwd) > 0.0) || fwd.iter().chain(up.iter()).any(|x| !x.is_finite()) {
            return invalid(format!(
                "camera position {position:?} and focal point {focal_point:?} must differ and be finite"
            ));
        }
        let fwd = math::normalize(fwd);
        let right = math::cross(fwd, up);
        if math::norm(right) < 1e-9 * math::norm(up).max(1e-300) {
            return invalid(format!("camera up {up:?} is parallel to the view direction"));
        }
        let view_up = math::normalize(math::cross(math::normalize(right), fwd));
        match projection {
            Projection::Perspective { view_angle } if !(view_angle > 0.0 && view_angle < 180.0) => {
                return invalid(format!("view_angle must lie in (0, 180) degrees, got {view_angle}"));
            }
            Projection::Orthographic { parallel_scale }
                if !(parallel_scale > 0.0 && parallel_scale.is_finite()) =>
            {
                return invalid(format!("parallel_scale must be positive, got {parallel_scale}"));
            }
            _ => {}
        }
        Ok(Camera { position, focal_point, view_up, projection })
    }

    /// Frames the volume as VTK's `ResetCamera` does (looking down −z with +y up, the view angle
    /// 30°, at the distance where the bounding sphere fills the view), then applies VTK's
    /// `Azimuth`, `Elevation` and `Roll` (degrees) and divides the view angle or the parallel
    /// scale by `zoom`. Unlike VTK's `Elevation`, the up vector follows the elevation, so the
    /// view stays well defined at ±90°.
    pub fn orbit(
        geometry: &Geometry,
        azimuth: f64,
        elevation: f64,
        roll: f64,
        zoom: f64,
        perspective: bool,
    ) -> Result<Self> {
        Self::orbit_from(
            geometry,
            [0.0, 0.0, 1.0],
            [0.0, 1.0, 0.0],
            azimuth,
            elevation,
            roll,
            zoom,
            perspective,
        )
    }

    /// [`orbit`](Self::orbit) about another starting view: the camera on the side `toward`
    /// of the volume's centre (a world direction), with `up` as the view up (orthogonalised).
    /// `toward = +z, up = +y` is VTK's view; `toward = −y, up = +z` is the anterior view of a
    /// patient in LPS.
    #[allow(clippy::too_many_arguments)]
    pub fn orbit_from(
        geometry: &Geometry,
        toward: V3,
        up: V3,
        azimuth: f64,
        elevation: f64,
        roll: f64,
        zoom: f64,
        perspective: bool,
    ) -> Result<Self> {
        let n = math::norm(toward);
        if !(n > 0.0 && n.is_finite()) || up.iter().any(|x| !x.is_finite()) {
            return invalid(format!(
                "an orbit needs a finite, non-zero direction and up, got {toward:?}, {up:?}"
            ));
        }
        let toward = math::scale(toward, 1.0 / n);
        let side = math::cross(toward, up);
        if !(math::norm(side) > 1e-9 * math::norm(up)) {
            return invalid(format!("the view up {up:?} is parallel to the direction {toward:?}"));
        }
        if !(zoom > 0.0 && zoom.is_finite()) {
            return invalid(format!("zoom must be positive, got {zoom}"));
        }
        let b = geometry.world_bounds();
        let center = [(b[0] + b[1]) / 2.0, (b[2] + b[3]) / 2.0, (b[4] + b[5]) / 2.0];
        let r2: f64 = (0..3).map(|k| (b[2 * k + 1] - b[2 * k]).powi(2)).sum();
        let radius = if r2 > 0.0 { 0.5 * r2.sqrt() } else { 0.5 };
        let view_angle: f64 = 30.0;
        let distance = radius / (view_angle.to_radians() * 0.5).sin();
        let mut offset = math::scale(toward, distance); // position − focal point
        let mut up = math::normalize(math::cross(math::normalize(side), toward));
        // Azimuth: rotate the position about the view up, around the focal point.
        let az = math::rotation(up, azimuth.to_radians());
        offset = math::mat_vec(&az, offset);
        // Elevation: rotate about −right = (−direction of projection) × up.
        let dop = math::normalize(math::scale(offset, -1.0));
        let right = math::normalize(math::cross(dop, up));
        let el = math::rotation(math::scale(right, -1.0), elevation.to_radians());
        offset = math::mat_vec(&el, offset);
        up = math::mat_vec(&el, up);
        // Roll: rotate the view up about the direction of projection.
        let dop = math::normalize(math::scale(offset, -1.0));
        up = math::mat_vec(&math::rotation(dop, roll.to_radians()), up);
        let projection = if perspective {
            Projection::Perspective { view_angle: view_angle / zoom }
        } else {
            Projection::Orthographic { parallel_scale: radius / zoom }
        };
        Camera::look_at(math::add(center, offset), center, up, projection)
    }

    /// Precomputes the per-image basis used to make rays.
    pub fn frame(&self, width: usize, height: usize) -> Result<CameraFrame> {
        if width == 0 || height == 0 {
            return invalid(format!("image size must be at least 1×1, got {width}×{height}"));
        }
        let fwd = math::normalize(math::sub(self.focal_point, self.position));
        let right = math::normalize(math::cross(fwd, self.view_up));
        let up = math::cross(right, fwd);
        let aspect = width as f64 / height as f64;
        let half_h = match self.projection {
            Projection::Perspective { view_angle } => (view_angle.to_radians() * 0.5).tan(),
            Projection::Orthographic { parallel_scale } => parallel_scale,
        };
        Ok(CameraFrame {
            position: self.position,
            fwd,
            right: math::scale(right, half_h * aspect),
            up: math::scale(up, half_h),
            width: width as f64,
            height: height as f64,
            perspective: matches!(self.projection, Projection::Perspective { .. }),
        })
    }
}

/// A camera prepared for one image size.
#[derive(Debug, Clone, Copy)]
pub struct CameraFrame {
    position: V3,
    fwd: V3,
    /// Right and up scaled to half the image's extent (at unit distance in perspective).
    right: V3,
    up: V3,
    width: f64,
    height: f64,
    perspective: bool,
}

impl CameraFrame {
    /// The same camera seen from another frame: `point` maps positions and `dir` directions
    /// (a rigid motion, so lengths, and with them the rays' parameter t, are kept). The
    /// renderer makes its rays in the volume's own frame this way, once per image instead of
    /// once per pixel.
    pub fn transformed(&self, point: impl Fn(V3) -> V3, dir: impl Fn(V3) -> V3) -> CameraFrame {
        CameraFrame {
            position: point(self.position),
            fwd: dir(self.fwd),
            right: dir(self.right),
            up: dir(self.up),
            ..*self
        }
    }

    /// The ray through image point `(px, py)` in pixels, with (0, 0) the top-left corner of the
    /// image: the centre of pixel (i, j) is (i + ½, j + ½).
    pub fn ray(&self, px: f64, py: f64) -> Ray {
        let sx = 2.0 * px / self.width - 1.0;
        let sy = 1.0 - 2.0 * py / self.height;
        let offset = math::add(math::scale(self.right, sx), math::scale(self.up, sy));
        if self.perspective {
            Ray { origin: self.position, dir: math::normalize(math::add(self.fwd, offset)) }
        } else {
            Ray { origin: math::add(self.position, offset), dir: self.fwd }
        }
    }

    pub fn forward(&self) -> V3 {
        self.fwd
    }

    /// The image point `(px, py)` whose ray passes through `p`: the inverse of
    /// [`ray`](Self::ray). `None` in perspective for a point not in front of the eye (on or
    /// behind the plane through it facing forward), which no ray reaches at a positive time
    /// or whose image is unbounded. Orthographic points behind the camera plane project too.
    pub fn project(&self, p: V3) -> Option<(f64, f64)> {
        let rel = math::sub(p, self.position);
        // right and up are orthogonal to fwd and to each other, so the offset's coordinates
        // along them are the projections scaled by their squared lengths
        let mut sx = math::dot(rel, self.right) / math::dot(self.right, self.right);
        let mut sy = math::dot(rel, self.up) / math::dot(self.up, self.up);
        if self.perspective {
            let z = math::dot(rel, self.fwd);
            if !(z > 0.0) {
                return None;
            }
            sx /= z;
            sy /= z;
        }
        Some(((sx + 1.0) * 0.5 * self.width, (1.0 - sy) * 0.5 * self.height))
    }

    /// How far `p` lies in front of the eye (perspective) or of the camera plane
    /// (orthographic), along the view direction. A ray reaches depth z at time `z / cos θ`,
    /// θ its angle to the view direction ([`ray_time`](Self::ray_time)).
    pub fn depth(&self, p: V3) -> f64 {
        math::dot(math::sub(p, self.position), self.fwd)
    }

    /// The time at which `ray` (one of this frame's) reaches `depth`.
    #[inline]
    pub fn ray_time(&self, ray: &Ray, depth: f64) -> f64 {
        depth / math::dot(ray.dir, self.fwd)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn project_inverts_ray() {
        for perspective in [false, true] {
            let projection = if perspective {
                Projection::Perspective { view_angle: 40.0 }
            } else {
                Projection::Orthographic { parallel_scale: 3.0 }
            };
            let c = Camera::look_at([1.0, -2.0, 9.0], [0.5, 0.2, -0.3], [0.1, 1.0, 0.2], projection).unwrap();
            let f = c.frame(64, 48).unwrap();
            for &(px, py, t) in &[(0.5, 0.5, 1.0), (31.7, 12.25, 7.0), (63.5, 47.5, 20.0), (-5.0, 60.0, 3.0)]
            {
                let r = f.ray(px, py);
                let (x, y) = f.project(math::add(r.origin, math::scale(r.dir, t))).unwrap();
                assert!(
                    (x - px).abs() < 1e-9 && (y - py).abs() < 1e-9,
                    "{perspective}: {x} {y} vs {px} {py}"
                );
                let p = math::add(r.origin, math::scale(r.dir, t));
                assert!((f.ray_time(&r, f.depth(p)) - t).abs() < 1e-9);
            }
            // behind the eye: no image in perspective
            let r = f.ray(10.0, 10.0);
            assert_eq!(f.project(math::add(r.origin, math::scale(r.dir, -1.0))).is_none(), perspective);
        }
    }

    #[test]
    fn right_handed_and_centred() {
        let c = Camera::look_at(
            [0.0, 0.0, 10.0],
            [0.0; 3],
            [0.0, 1.0, 0.0],
            Projection::Orthographic { parallel_scale: 2.0 },
        )
        .unwrap();
        let f = c.frame(4, 4).unwrap();
        // Centre of the image looks straight at the focal point.
        let r = f.ray(2.0, 2.0);
        assert_eq!(r.origin, [0.0, 0.0, 10.0]);
        assert_eq!(r.dir, [0.0, 0.0, -1.0]);
        // Top-left pixel centre: left (−x) and up (+y); right = forward × up = +x.
        let r = f.ray(0.5, 0.5);
        assert!((r.origin[0] + 1.5).abs() < 1e-12 && (r.origin[1] - 1.5).abs() < 1e-12);
    }

    #[test]
    fn perspective_view_angle_is_vertical() {
        let c = Camera::look_at(
            [0.0; 3],
            [0.0, 0.0, -1.0],
            [0.0, 1.0, 0.0],
            Projection::Perspective { view_angle: 90.0 },
        )
        .unwrap();
        let f = c.frame(200, 100).unwrap();
        let top = f.ray(100.0, 0.0).dir; // top edge of the image: 45° up
        assert!((top[1] - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-12);
        let side = f.ray(200.0, 50.0).dir; // right edge: aspect 2 → tan = 2
        assert!((side[0] / -side[2] - 2.0).abs() < 1e-12);
    }

    #[test]
    fn orbit_frames_like_reset_camera() {
        let g = Geometry::new([11, 21, 31], [1.0; 3], [0.0; 3], math::IDENTITY).unwrap();
        let c = Camera::orbit(&g, 0.0, 0.0, 0.0, 1.0, true).unwrap();
        assert_eq!(c.focal_point, [5.0, 10.0, 15.0]);
        let radius = 0.5 * (100.0f64 + 400.0 + 900.0).sqrt();
        let d = radius / 15f64.to_radians().sin();
        assert!((c.position[2] - (15.0 + d)).abs() < 1e-9);
        assert_eq!(c.view_up, [0.0, 1.0, 0.0]);
        // Azimuth 90 moves the camera to +x; elevation 90 moves it to +y.
        let a = Camera::orbit(&g, 90.0, 0.0, 0.0, 1.0, true).unwrap();
        assert!((a.position[0] - (5.0 + d)).abs() < 1e-9);
        let e = Camera::orbit(&g, 0.0, 90.0, 0.0, 1.0, true).unwrap();
        assert!((e.position[1] - (10.0 + d)).abs() < 1e-9);
        assert!((e.view_up[2] + 1.0).abs() < 1e-9);
        // Zoom divides the view angle; orthographic gets the radius as parallel scale.
        let z = Camera::orbit(&g, 0.0, 0.0, 0.0, 2.0, false).unwrap();
        assert_eq!(z.projection, Projection::Orthographic { parallel_scale: radius / 2.0 });
    }

    #[test]
    fn bad_cameras_are_rejected() {
        let p = Projection::Perspective { view_angle: 30.0 };
        assert!(Camera::look_at([0.0; 3], [0.0; 3], [0.0, 1.0, 0.0], p).is_err());
        assert!(Camera::look_at([0.0; 3], [0.0, 1.0, 0.0], [0.0, 1.0, 0.0], p).is_err());
        let c = Camera::look_at([0.0; 3], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0], p).unwrap();
        assert!(c.frame(0, 10).is_err());
    }
}
