//! Iso-surfaces by exact cell traversal.
//!
//! The ray walks every cell (the cube between eight voxel centres) it passes through, in
//! order (Amanatides & Woo 1987). Inside a cell the trilinear interpolant restricted to the ray
//! is a cubic polynomial in the ray parameter; its critical points split the segment into
//! monotone pieces, and each piece holds at most one crossing of each iso-value, found by
//! bisection to 1e-4 voxel (Marmitt et al. 2004). Since no cell is skipped unless its eight
//! corners — which bound the interpolant — exclude every iso-value, no sign change is ever
//! stepped over, however thin the feature.

use super::IndexRay;
use crate::accel::{MacroGrid, MACROCELL};
use crate::gradient::GradientSource;
use crate::sampler::Sampler;
use crate::shade::{shade, Shading};
use crate::volume::Voxel;

/// One iso-surface: its value, colour and opacity (1 is opaque).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IsoSurface {
    pub value: f32,
    pub color: [f32; 3],
    pub alpha: f32,
}

/// What the iso integrator needs besides the ray.
#[derive(Clone, Copy)]
pub struct IsoParams<'a> {
    pub surfaces: &'a [IsoSurface],
    pub shading: Shading,
    pub gradient: GradientSource<'a>,
    /// Unit vector toward the light, world space.
    pub light: [f32; 3],
    pub early_termination: f32,
    pub grid: Option<&'a MacroGrid>,
}

/// Cubic `c[0] + c[1] s + c[2] s² + c[3] s³`.
#[inline(always)]
fn eval(c: &[f32; 4], s: f32) -> f32 {
    ((c[3] * s + c[2]) * s + c[1]) * s + c[0]
}

#[inline(always)]
fn mul_lin(p: [f32; 4], a: f32, b: f32) -> [f32; 4] {
    // p(s) · (a + b s), p of degree ≤ 2
    [p[0] * a, p[1] * a + p[0] * b, p[2] * a + p[1] * b, p[3] * a + p[2] * b]
}

/// The trilinear interpolant of a cell along `u(s) = u0 + s·du` (u in [0, 1]³), as a cubic.
fn cell_cubic(v: &[f32; 8], u0: [f32; 3], du: [f32; 3]) -> [f32; 4] {
    let mut c = [0.0f32; 4];
    for (i, &val) in v.iter().enumerate() {
        let mut p = [val, 0.0, 0.0, 0.0];
        for k in 0..3 {
            let bit = (i >> k) & 1;
            // weight along axis k: u (bit 1) or 1 − u (bit 0), linear in s
            let (a, b) = if bit == 1 { (u0[k], du[k]) } else { (1.0 - u0[k], -du[k]) };
            p = mul_lin(p, a, b);
        }
        for j in 0..4 {
            c[j] += p[j];
        }
    }
    c
}

/// Splits `[0, len]` at the cubic's critical points: up to three monotone pieces.
fn monotone_pieces(c: &[f32; 4], len: f32) -> ([f32; 4], usize) {
    let mut cuts = [0.0f32, len, len, len];
    let mut n = 1;
    // derivative 3 c3 s² + 2 c2 s + c1
    let (a, b, cc) = (3.0 * c[3], 2.0 * c[2], c[1]);
    let mut roots = [f32::NAN; 2];
    if a.abs() > 1e-12 * (b.abs() + cc.abs()).max(1e-30) {
        let disc = b * b - 4.0 * a * cc;
        if disc >= 0.0 {
            let sq = disc.sqrt();
            let q = -0.5 * (b + b.signum() * sq);
            roots = [q / a, if q != 0.0 { cc / q } else { f32::NAN }];
        }
    } else if b != 0.0 {
        roots[0] = -cc / b;
    }
    roots.sort_by(|x, y| x.partial_cmp(y).unwrap_or(std::cmp::Ordering::Greater));
    for r in roots {
        if r > 0.0 && r < len {
            cuts[n] = r;
            n += 1;
        }
    }
    cuts[n] = len;
    (cuts, n)
}

/// The crossing of `level` in `(a, b]` (in `[a, b]` with `include_start`) where `f − level`
/// changes sign or reaches 0. Pieces and cells share their ends; the half-open interval makes
/// a crossing exactly on a shared end count once.
fn bisect(c: &[f32; 4], level: f32, mut a: f32, mut b: f32, tol: f32, include_start: bool) -> Option<f32> {
    let mut fa = eval(c, a) - level;
    let fb = eval(c, b) - level;
    if fa == 0.0 {
        return include_start.then_some(a);
    }
    if fa * fb > 0.0 {
        return None;
    }
    if fb == 0.0 {
        return Some(b);
    }
    for _ in 0..60 {
        if b - a <= tol {
            break;
        }
        let m = 0.5 * (a + b);
        let fm = eval(c, m) - level;
        if fm == 0.0 {
            return Some(m);
        }
        if (fa < 0.0) == (fm < 0.0) {
            a = m;
            fa = fm;
        } else {
            b = m;
        }
    }
    Some(0.5 * (a + b))
}

/// The least and greatest iso-value of `surfaces` (`(∞, −∞)` for none).
pub fn iso_span(surfaces: &[IsoSurface]) -> (f32, f32) {
    surfaces.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), s| (lo.min(s.value), hi.max(s.value)))
}

/// Whether a macrocell whose samples lie in `[a, b]` holds no iso-value of `span` (no surface
/// crosses it): the cells the iso walk jumps, and those the image's footprint leaves out.
#[inline(always)]
pub fn misses_span(a: f32, b: f32, span: (f32, f32)) -> bool {
    b < span.0 || a > span.1
}

/// Result of one iso ray: premultiplied colour and opacity, and the depth (world mm along
/// the ray) of the first surface, `inf` where there is none.
pub fn integrate_iso<T: Voxel>(
    s: &Sampler<'_, T>,
    ray: &IndexRay,
    p: &IsoParams<'_>,
    view: [f32; 3],
) -> ([f32; 4], f32) {
    let n = s.dims();
    let mut color = [0.0f32; 3];
    let mut alpha = 0.0f32;
    let mut depth = f32::INFINITY;
    let (lo_iso, hi_iso) = iso_span(p.surfaces);
    // Start a hair inside the box (or a skipped macrocell) so the first cell is well defined.
    let eps = 1e-5 * (ray.t1 - ray.t0).max(1.0);
    let mut t = ray.t0;
    let mut cell = [0usize; 3];
    let mut step = [0isize; 3];
    let mut t_max = [f32::INFINITY; 3];
    // every crossing time is (plane − q0) · inv, in one form everywhere (the walk's steps,
    // its restarts, the macrocells' exits), so that the same plane always gives the same time
    let inv = ray.dq.map(|d| 1.0 / d);
    // the coordinate of the next voxel plane the ray crosses along each axis
    let mut plane = [0.0f32; 3];
    let init =
        |t: f32, cell: &mut [usize; 3], step: &mut [isize; 3], t_max: &mut [f32; 3], plane: &mut [f32; 3]| {
            let start = ray.at(t + eps);
            for k in 0..3 {
                let last = n[k].saturating_sub(2);
                // clamped as a float first (NaN becomes 0), so the conversion needs no checks
                let x = start[k].max(0.0).min(last as f32);
                // SAFETY: x is finite and in [0, last], which fits an i64
                cell[k] = unsafe { x.to_int_unchecked::<i64>() } as usize;
                if ray.dq[k] > 0.0 {
                    step[k] = 1;
                    plane[k] = cell[k] as f32 + 1.0;
                    t_max[k] = (plane[k] - ray.q0[k]) * inv[k];
                } else if ray.dq[k] < 0.0 {
                    step[k] = -1;
                    plane[k] = cell[k] as f32;
                    t_max[k] = (plane[k] - ray.q0[k]) * inv[k];
                }
            }
        };
    init(t, &mut cell, &mut step, &mut t_max, &mut plane);
    // where the ray leaves the macrocell holding voxel cell `c` (border cells reach the box)
    let macro_exit = |c: &[usize; 3], g: &MacroGrid| -> f32 {
        let cells = g.cells();
        let mut te = f32::INFINITY;
        for k in 0..3 {
            let mc = c[k] / MACROCELL;
            let b = if ray.dq[k] > 0.0 && mc + 1 < cells[k] {
                ((mc + 1) * MACROCELL) as f32
            } else if ray.dq[k] < 0.0 && mc > 0 {
                (mc * MACROCELL) as f32
            } else {
                continue;
            };
            te = te.min((b - ray.q0[k]) * inv[k]);
        }
        te
    };
    let stride = [1usize, n[0], n[0] * n[1]];
    let data_at = |x: usize, y: usize, z: usize| s.voxel(x + y * stride[1] + z * stride[2]);
    let du_len = (ray.dq[0] * ray.dq[0] + ray.dq[1] * ray.dq[1] + ray.dq[2] * ray.dq[2]).sqrt();
    // 1e-4 voxel along the ray, in mm
    let tol = 1e-4 / du_len.max(1e-12);
    let mut hits: Vec<(f32, usize)> = Vec::new();
    let mut first_cell = true;
    loop {
        // (plain comparisons: the crossing times are never NaN)
        let lesser = |a: f32, b: f32| if b < a { b } else { a };
        let t_exit = lesser(lesser(lesser(t_max[0], t_max[1]), t_max[2]), ray.t1);
        let skip = p.grid.is_some_and(|g| {
            let (a, b) = g.range(g.cell_index(cell));
            misses_span(a, b, (lo_iso, hi_iso))
        });
        if skip {
            // no cell of this macrocell holds the iso-value: jump past all of them and start
            // the voxel walk afresh in the next macrocell (its borders are cell borders)
            let te = macro_exit(&cell, p.grid.expect("skip needs the grid"));
            if !(te < ray.t1) {
                break;
            }
            if te > t_exit {
                first_cell = false;
                t = te;
                init(t, &mut cell, &mut step, &mut t_max, &mut plane);
                continue;
            }
        }
        if !skip && t_exit > t {
            let (x, y, z) = (cell[0], cell[1], cell[2]);
            let (x1, y1, z1) = ((x + 1).min(n[0] - 1), (y + 1).min(n[1] - 1), (z + 1).min(n[2] - 1));
            let v = [
                data_at(x, y, z),
                data_at(x1, y, z),
                data_at(x, y1, z),
                data_at(x1, y1, z),
                data_at(x, y, z1),
                data_at(x1, y, z1),
                data_at(x, y1, z1),
                data_at(x1, y1, z1),
            ];
            // (plain comparisons, no NaN handling: a NaN corner is passed over here, and a
            // NaN first corner fails the test below; either way, comparisons with NaN are
            // false, so a NaN corner never yields a crossing)
            let (mut vmin, mut vmax) = (v[0], v[0]);
            for &w in &v[1..] {
                vmin = if w < vmin { w } else { vmin };
                vmax = if w > vmax { w } else { vmax };
            }
            if vmin <= hi_iso && vmax >= lo_iso {
                let q_in = ray.at(t);
                let u0 = [q_in[0] - x as f32, q_in[1] - y as f32, q_in[2] - z as f32];
                let cubic = cell_cubic(&v, u0, ray.dq);
                let len = t_exit - t;
                let (cuts, pieces) = monotone_pieces(&cubic, len);
                hits.clear();
                for (i, sf) in p.surfaces.iter().enumerate() {
                    if sf.value < vmin || sf.value > vmax {
                        continue;
                    }
                    for k in 0..pieces {
                        let include_start = first_cell && k == 0;
                        if let Some(r) = bisect(&cubic, sf.value, cuts[k], cuts[k + 1], tol, include_start) {
                            hits.push((t + r, i));
                        }
                    }
                }
                hits.sort_by(|a, b| a.0.partial_cmp(&b.0).unwrap_or(std::cmp::Ordering::Equal));
                for &(th, i) in hits.iter() {
                    let sf = p.surfaces[i];
                    if sf.alpha <= 0.0 {
                        continue;
                    }
                    if depth.is_infinite() {
                        depth = th;
                    }
                    let q = ray.at(th);
                    let g = p.gradient.world(s, q);
                    let gl = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
                    let nrm = if gl > 0.0 { [-g[0] / gl, -g[1] / gl, -g[2] / gl] } else { view };
                    let c = shade(&p.shading, sf.color, nrm, view, p.light);
                    let w = (1.0 - alpha) * sf.alpha;
                    color[0] += w * c[0];
                    color[1] += w * c[1];
                    color[2] += w * c[2];
                    alpha += w;
                    if alpha >= p.early_termination {
                        return ([color[0], color[1], color[2], alpha], depth);
                    }
                }
            }
        }
        first_cell = false;
        if t_exit >= ray.t1 {
            break;
        }
        // step to the next cell along the axis whose boundary comes first
        let k = if t_max[0] <= t_max[1] && t_max[0] <= t_max[2] {
            0
        } else if t_max[1] <= t_max[2] {
            1
        } else {
            2
        };
        let next = cell[k] as isize + step[k];
        if next < 0 || next > n[k] as isize - 2 {
            break;
        }
        cell[k] = next as usize;
        t = t_exit;
        // from the crossing's plane, never accumulated: the same time as a walk restarted
        // here (after a skipped macrocell, `init`) computes, so the cells' intervals, and the
        // roots found in them, do not depend on where the walk began (a sum of steps drifted
        // by up to 0.15 mm over the ankle CT's rays, enough to miss a grazing hit)
        // (the plane kept as a float and moved by whole voxels, exact below 2²⁴: no
        // conversion on this loop's critical path)
        plane[k] += step[k] as f32;
        t_max[k] = (plane[k] - ray.q0[k]) * inv[k];
    }
    ([color[0], color[1], color[2], alpha], depth)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cell_cubic_matches_trilinear() {
        let v = [0.3, -1.0, 2.0, 0.5, 1.5, -0.2, 0.9, 3.0];
        let tri = |u: [f32; 3]| {
            let mut acc = 0.0;
            for (i, &val) in v.iter().enumerate() {
                let mut w = 1.0;
                for (k, uk) in u.iter().enumerate() {
                    w *= if (i >> k) & 1 == 1 { *uk } else { 1.0 - uk };
                }
                acc += w * val;
            }
            acc
        };
        let (u0, du) = ([0.1, 0.7, 0.2], [0.5, -0.4, 0.6]);
        let c = cell_cubic(&v, u0, du);
        for s in [0.0f32, 0.3, 0.9, 1.2] {
            let u = [u0[0] + s * du[0], u0[1] + s * du[1], u0[2] + s * du[2]];
            assert!((eval(&c, s) - tri(u)).abs() < 1e-5);
        }
    }

    #[test]
    fn all_roots_of_a_wiggly_cubic_are_found_in_order() {
        // (s − 0.2)(s − 0.5)(s − 0.8) = s³ − 1.5 s² + 0.66 s − 0.08
        let c = [-0.08, 0.66, -1.5, 1.0];
        let (cuts, n) = monotone_pieces(&c, 1.0);
        assert_eq!(n, 3);
        let roots: Vec<f32> =
            (0..n).filter_map(|k| bisect(&c, 0.0, cuts[k], cuts[k + 1], 1e-6, k == 0)).collect();
        assert_eq!(roots.len(), 3);
        for (r, want) in roots.iter().zip([0.2, 0.5, 0.8]) {
            assert!((r - want).abs() < 1e-5, "{roots:?}");
        }
    }
}
