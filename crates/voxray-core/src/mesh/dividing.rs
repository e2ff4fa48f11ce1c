//! Dividing cubes (Cline, Lorensen, Ludke, Crawford & Teeter 1988): the cells the surface
//! crosses are subdivided until a subcell is no larger than the wanted point spacing, and the
//! centre of every subcell the trilinear interpolant crosses becomes a shaded surface point.

use rayon::prelude::*;

use super::Mesh;
use crate::error::{invalid, Result};
use crate::gradient::{GradientFrame, GradientScheme, GradientSource};
use crate::sampler::{Filter, Sampler};
use crate::volume::{Volume, Voxel};

/// Surface points (with normals, no faces) of the iso-surface `iso`, spaced about `spacing` mm.
pub fn dividing_cubes<T: Voxel>(volume: &Volume<'_, T>, iso: f32, spacing: f64) -> Result<Mesh> {
    if !iso.is_finite() {
        return invalid(format!("iso-value must be finite, got {iso}"));
    }
    if !(spacing > 0.0 && spacing.is_finite()) {
        return invalid(format!("point spacing must be positive, got {spacing}"));
    }
    let n = volume.dims();
    if n.contains(&1) {
        return invalid(format!("dividing cubes needs at least two voxels along every axis, got {n:?}"));
    }
    let g = volume.geometry();
    let div = g.spacing.map(|s| ((s / spacing).ceil() as usize).clamp(1, 64));
    let cells_max = (n[0] - 1) * (n[1] - 1) * (n[2] - 1) * div.iter().product::<usize>();
    if cells_max > 1 << 31 {
        return invalid(format!("point spacing {spacing} mm would make too many subcells"));
    }
    let s = Sampler::new(volume, Filter::Trilinear);
    let slabs: Vec<Vec<[f32; 3]>> = (0..n[2] - 1)
        .into_par_iter()
        .map(|z| {
            let mut out = Vec::new();
            for y in 0..n[1] - 1 {
                for x in 0..n[0] - 1 {
                    let corner =
                        |dx: usize, dy: usize, dz: usize| volume.get(x + dx, y + dy, z + dz).to_f32() - iso;
                    let c: [f32; 8] = std::array::from_fn(|i| corner(i & 1, (i >> 1) & 1, (i >> 2) & 1));
                    if c.iter().all(|&v| v > 0.0) || c.iter().all(|&v| !(v > 0.0)) {
                        continue;
                    }
                    let tri = |u: f32, v: f32, w: f32| {
                        let a = c[0] + u * (c[1] - c[0]);
                        let b = c[2] + u * (c[3] - c[2]);
                        let d = c[4] + u * (c[5] - c[4]);
                        let e = c[6] + u * (c[7] - c[6]);
                        let f = a + v * (b - a);
                        let h = d + v * (e - d);
                        f + w * (h - f)
                    };
                    for k in 0..div[2] {
                        for j in 0..div[1] {
                            for i in 0..div[0] {
                                let lo = [
                                    i as f32 / div[0] as f32,
                                    j as f32 / div[1] as f32,
                                    k as f32 / div[2] as f32,
                                ];
                                let hi = [
                                    (i + 1) as f32 / div[0] as f32,
                                    (j + 1) as f32 / div[1] as f32,
                                    (k + 1) as f32 / div[2] as f32,
                                ];
                                let mut pos = 0;
                                for m in 0..8 {
                                    let p = [
                                        if m & 1 == 0 { lo[0] } else { hi[0] },
                                        if m & 2 == 0 { lo[1] } else { hi[1] },
                                        if m & 4 == 0 { lo[2] } else { hi[2] },
                                    ];
                                    if tri(p[0], p[1], p[2]) > 0.0 {
                                        pos += 1;
                                    }
                                }
                                if pos != 0 && pos != 8 {
                                    out.push([
                                        x as f32 + 0.5 * (lo[0] + hi[0]),
                                        y as f32 + 0.5 * (lo[1] + hi[1]),
                                        z as f32 + 0.5 * (lo[2] + hi[2]),
                                    ]);
                                }
                            }
                        }
                    }
                }
            }
            out
        })
        .collect();
    let qs: Vec<[f32; 3]> = slabs.into_iter().flatten().collect();
    let grad = GradientSource::OnTheFly(GradientScheme::Central, GradientFrame::new(g.spacing, &g.direction));
    let (vertices, normals) = qs
        .par_iter()
        .map(|q| {
            let w = g.index_to_world([q[0] as f64, q[1] as f64, q[2] as f64]);
            let gr = grad.world(&s, *q);
            let l = (gr[0] * gr[0] + gr[1] * gr[1] + gr[2] * gr[2]).sqrt();
            ([w[0] as f32, w[1] as f32, w[2] as f32], if l > 0.0 { gr.map(|x| -x / l) } else { [0.0; 3] })
        })
        .unzip();
    Ok(Mesh { vertices, faces: Vec::new(), normals })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math;
    use crate::volume::Geometry;

    #[test]
    fn points_lie_on_the_sphere_and_cover_it() {
        let g = Geometry::unit([32, 32, 32]);
        let c = [15.5; 3];
        let v = Volume::from_fn(g, |x, y, z| {
            (10.0 - math::norm(math::sub([x as f64, y as f64, z as f64], c))) as f32
        });
        let m = dividing_cubes(&v, 0.0, 0.25).unwrap();
        assert!(m.faces.is_empty());
        for (p, nrm) in m.vertices.iter().zip(&m.normals) {
            let d = math::sub(p.map(|x| x as f64), c);
            assert!((math::norm(d) - 10.0).abs() < 0.25, "{}", math::norm(d));
            assert!(math::dot(math::normalize(d), nrm.map(|x| x as f64)) > 0.95);
        }
        // about one point per (0.25 mm)² of the 4π·10² mm² surface, within a factor of two
        let per_area = m.vertices.len() as f64 / (4.0 * std::f64::consts::PI * 100.0) * 0.0625;
        assert!((0.8..2.5).contains(&per_area), "{per_area}");
        assert!(dividing_cubes(&v, 0.0, 0.0).is_err());
    }
}
