//! A CPU rasteriser for meshes and point splats, with a z-buffer and the same cameras and
//! shading as the ray caster, so that a marching-cubes mesh and the iso ray caster can be
//! compared pixel for pixel, and a mesh can sit inside a volume rendering at its true depth.
//!
//! Depth is the ray caster's: world mm along the pixel's unit ray from the eye (perspective)
//! or from the camera plane (orthographic). Tiles of the image are filled in parallel; each
//! pixel keeps the nearest fragment, ties going to the lower primitive index, so the image is
//! the same whatever the thread count.

use rayon::prelude::*;

use crate::camera::{Camera, CameraFrame};
use crate::error::{invalid, Result};
use crate::image::{GeometryLayer, TILE};
use crate::math::{self, V3};
use crate::mesh::Mesh;
use crate::shade::{shade, Shading};

/// How to draw a mesh or points.
#[derive(Debug, Clone, Copy)]
pub struct RasterStyle {
    pub color: [f32; 3],
    pub shading: Shading,
    /// Point splats: the side of the square drawn per point, in world mm.
    pub point_size: f32,
}

struct View {
    frame: CameraFrame,
    eye: V3,
    right: V3,
    up: V3,
    fwd: V3,
    /// Half the image's height at unit distance (perspective) or in mm (orthographic).
    half_h: f64,
    aspect: f64,
    perspective: bool,
    w: usize,
    h: usize,
}

impl View {
    fn new(camera: &Camera, w: usize, h: usize) -> Result<Self> {
        let frame = camera.frame(w, h)?;
        let fwd = frame.forward();
        let right = math::normalize(math::cross(fwd, camera.view_up));
        let up = math::cross(right, fwd);
        let (half_h, perspective) = match camera.projection {
            crate::camera::Projection::Perspective { view_angle } => {
                ((view_angle.to_radians() * 0.5).tan(), true)
            }
            crate::camera::Projection::Orthographic { parallel_scale } => (parallel_scale, false),
        };
        Ok(View {
            frame,
            eye: camera.position,
            right,
            up,
            fwd,
            half_h,
            aspect: w as f64 / h as f64,
            perspective,
            w,
            h,
        })
    }

    /// World point → (pixel x, pixel y, view depth z along the forward axis).
    fn project(&self, p: V3) -> [f64; 3] {
        let d = math::sub(p, self.eye);
        let (x, y, z) = (math::dot(d, self.right), math::dot(d, self.up), math::dot(d, self.fwd));
        let (sx, sy) = if self.perspective {
            (x / (z * self.half_h * self.aspect), y / (z * self.half_h))
        } else {
            (x / (self.half_h * self.aspect), y / self.half_h)
        };
        [(sx + 1.0) * 0.5 * self.w as f64, (1.0 - sy) * 0.5 * self.h as f64, z]
    }

    /// The unit ray direction through pixel point (px, py): the ray caster's own ray.
    fn ray_dir(&self, px: f64, py: f64) -> V3 {
        self.frame.ray(px, py).dir
    }
}

/// A fragment candidate: view depth, primitive index, and the interpolated normal.
#[derive(Clone, Copy)]
struct Frag {
    z: f64,
    prim: u32,
    normal: [f32; 3],
}

/// Rasterises `mesh` (triangles, or its vertices as square splats when `points`) into a layer
/// of premultiplied RGBA and depth.
pub fn rasterize(
    mesh: &Mesh,
    points: bool,
    camera: &Camera,
    width: usize,
    height: usize,
    style: &RasterStyle,
) -> Result<GeometryLayer> {
    if width == 0 || height == 0 {
        return invalid(format!("image size must be at least 1×1, got {width}×{height}"));
    }
    if let Some(f) = mesh.faces.iter().find(|f| f.iter().any(|&i| i as usize >= mesh.vertices.len())) {
        return invalid(format!("face {f:?} refers to a vertex that does not exist"));
    }
    let view = View::new(camera, width, height)?;
    let near = 1e-6;
    let proj: Vec<[f64; 3]> = mesh.vertices.par_iter().map(|v| view.project(v.map(|x| x as f64))).collect();
    let light = style.shading.light_dir(view.right, view.up, view.fwd);
    let (tiles_x, tiles_y) = (width.div_ceil(TILE), height.div_ceil(TILE));
    // primitives as screen bounding boxes
    let prims: Vec<[f64; 4]> = if points {
        proj.iter()
            .map(|p| {
                let r = splat_radius(&view, style.point_size as f64, p[2]);
                [p[0] - r, p[1] - r, p[0] + r, p[1] + r]
            })
            .collect()
    } else {
        mesh.faces
            .iter()
            .map(|f| {
                let [a, b, c] = f.map(|i| proj[i as usize]);
                [
                    a[0].min(b[0]).min(c[0]),
                    a[1].min(b[1]).min(c[1]),
                    a[0].max(b[0]).max(c[0]),
                    a[1].max(b[1]).max(c[1]),
                ]
            })
            .collect()
    };
    let tiles: Vec<Vec<Option<Frag>>> = (0..tiles_x * tiles_y)
        .into_par_iter()
        .map(|ti| {
            let (x0, y0) = ((ti % tiles_x) * TILE, (ti / tiles_x) * TILE);
            let (x1, y1) = ((x0 + TILE).min(width), (y0 + TILE).min(height));
            let tw = x1 - x0;
            let mut buf: Vec<Option<Frag>> = vec![None; tw * (y1 - y0)];
            let mut put = |px: usize, py: usize, frag: Frag| {
                let slot = &mut buf[(py - y0) * tw + (px - x0)];
                let better = match slot {
                    None => true,
                    Some(o) => frag.z < o.z || (frag.z == o.z && frag.prim < o.prim),
                };
                if better {
                    *slot = Some(frag);
                }
            };
            for (pi, bb) in prims.iter().enumerate() {
                if bb[2] < x0 as f64 || bb[0] > x1 as f64 || bb[3] < y0 as f64 || bb[1] > y1 as f64 {
                    continue;
                }
                let cx0 = (bb[0] - 0.5).ceil().max(x0 as f64) as usize;
                let cy0 = (bb[1] - 0.5).ceil().max(y0 as f64) as usize;
                let cx1 = ((bb[2] - 0.5).floor() as i64).min(x1 as i64 - 1);
                let cy1 = ((bb[3] - 0.5).floor() as i64).min(y1 as i64 - 1);
                if cx1 < cx0 as i64 || cy1 < cy0 as i64 {
                    continue;
                }
                if points {
                    let p = proj[pi];
                    if p[2] <= near {
                        continue;
                    }
                    for py in cy0..=cy1 as usize {
                        for px in cx0..=cx1 as usize {
                            put(px, py, Frag { z: p[2], prim: pi as u32, normal: mesh.normals[pi] });
                        }
                    }
                    continue;
                }
                let f = mesh.faces[pi];
                let [a, b, c] = f.map(|i| proj[i as usize]);
                if a[2] <= near || b[2] <= near || c[2] <= near {
                    continue; // behind the eye: not clipped, dropped
                }
                let area = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
                if area == 0.0 {
                    continue;
                }
                for py in cy0..=cy1 as usize {
                    for px in cx0..=cx1 as usize {
                        let (sx, sy) = (px as f64 + 0.5, py as f64 + 0.5);
                        let w0 = ((b[0] - sx) * (c[1] - sy) - (b[1] - sy) * (c[0] - sx)) / area;
                        let w1 = ((c[0] - sx) * (a[1] - sy) - (c[1] - sy) * (a[0] - sx)) / area;
                        let w2 = 1.0 - w0 - w1;
                        if w0 < 0.0 || w1 < 0.0 || w2 < 0.0 {
                            continue;
                        }
                        // perspective-correct interpolation: 1/z is linear on screen
                        let (z, bw) = if view.perspective {
                            let iz = w0 / a[2] + w1 / b[2] + w2 / c[2];
                            (1.0 / iz, [w0 / a[2] / iz, w1 / b[2] / iz, w2 / c[2] / iz])
                        } else {
                            (w0 * a[2] + w1 * b[2] + w2 * c[2], [w0, w1, w2])
                        };
                        let nv = f.map(|i| mesh.normals[i as usize]);
                        let mut nrm = [0.0f32; 3];
                        for k in 0..3 {
                            nrm[k] = (bw[0] as f32) * nv[0][k]
                                + (bw[1] as f32) * nv[1][k]
                                + (bw[2] as f32) * nv[2][k];
                        }
                        put(px, py, Frag { z, prim: pi as u32, normal: nrm });
                    }
                }
            }
            buf
        })
        .collect();
    let mut rgba = vec![[0.0f32; 4]; width * height];
    let mut depth = vec![f32::INFINITY; width * height];
    for (ti, buf) in tiles.iter().enumerate() {
        let (x0, y0) = ((ti % tiles_x) * TILE, (ti / tiles_x) * TILE);
        let tw = (x0 + TILE).min(width) - x0;
        for (k, frag) in buf.iter().enumerate() {
            let Some(fr) = frag else { continue };
            let (px, py) = (x0 + k % tw, y0 + k / tw);
            let d = view.ray_dir(px as f64 + 0.5, py as f64 + 0.5);
            let t = if view.perspective { fr.z / math::dot(d, view.fwd) } else { fr.z };
            let v = [-d[0] as f32, -d[1] as f32, -d[2] as f32];
            let l = (fr.normal[0].powi(2) + fr.normal[1].powi(2) + fr.normal[2].powi(2)).sqrt();
            let n = if l > 0.0 { fr.normal.map(|x| x / l) } else { v };
            let c = shade(&style.shading, style.color, n, v, light);
            rgba[py * width + px] = [c[0], c[1], c[2], 1.0];
            depth[py * width + px] = t as f32;
        }
    }
    Ok(GeometryLayer { rgba, depth })
}

/// Half the splat's side in pixels for a point at view depth `z`.
fn splat_radius(view: &View, size_mm: f64, z: f64) -> f64 {
    let mm_per_px = if view.perspective {
        2.0 * z * view.half_h / view.h as f64
    } else {
        2.0 * view.half_h / view.h as f64
    };
    (0.5 * size_mm / mm_per_px).max(0.5)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::Projection;

    fn quad(z: f32) -> Mesh {
        Mesh {
            vertices: vec![[-1.0, -1.0, z], [1.0, -1.0, z], [1.0, 1.0, z], [-1.0, 1.0, z]],
            faces: vec![[0, 1, 2], [0, 2, 3]],
            normals: vec![[0.0, 0.0, 1.0]; 4],
        }
    }

    #[test]
    fn a_quad_fills_its_pixels_at_its_depth() {
        let cam = Camera::look_at(
            [0.0, 0.0, 10.0],
            [0.0; 3],
            [0.0, 1.0, 0.0],
            Projection::Orthographic { parallel_scale: 2.0 },
        )
        .unwrap();
        let style = RasterStyle { color: [1.0, 0.5, 0.25], shading: Shading::lambert(), point_size: 1.0 };
        let l = rasterize(&quad(1.0), false, &cam, 8, 8, &style).unwrap();
        // the quad covers the middle half of the view: pixels 2..6
        for y in 0..8 {
            for x in 0..8 {
                let inside = (2..6).contains(&x) && (2..6).contains(&y);
                assert_eq!(l.depth[y * 8 + x].is_finite(), inside, "{x},{y}");
                if inside {
                    assert!((l.depth[y * 8 + x] - 9.0).abs() < 1e-5);
                    assert!((l.rgba[y * 8 + x][0] - 1.0).abs() < 1e-6); // headlight on a facing quad
                }
            }
        }
    }

    #[test]
    fn nearer_triangles_win_and_perspective_depth_is_along_the_ray() {
        let cam = Camera::look_at(
            [0.0, 0.0, 10.0],
            [0.0; 3],
            [0.0, 1.0, 0.0],
            Projection::Perspective { view_angle: 60.0 },
        )
        .unwrap();
        let style = RasterStyle { color: [1.0; 3], shading: Shading::NONE, point_size: 1.0 };
        let mut m = quad(0.0);
        let far = quad(-2.0);
        let off = m.vertices.len() as u32;
        m.vertices.extend(far.vertices);
        m.normals.extend(far.normals);
        m.faces.extend(far.faces.iter().map(|f| f.map(|i| i + off)));
        let l = rasterize(&m, false, &cam, 33, 33, &style).unwrap();
        assert!((l.depth[16 * 33 + 16] - 10.0).abs() < 1e-3);
        // an off-centre pixel: depth is the distance along its ray to the plane z = 0
        let view = View::new(&cam, 33, 33).unwrap();
        let d = view.ray_dir(18.5, 16.5);
        assert!((l.depth[16 * 33 + 18] as f64 - 10.0 / -d[2]).abs() < 1e-3);
        let one = rasterize(&m, false, &cam, 33, 33, &style).unwrap();
        let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        let two = pool.install(|| rasterize(&m, false, &cam, 33, 33, &style).unwrap());
        assert_eq!(one, two);
    }
}
