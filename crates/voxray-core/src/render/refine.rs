//! Adaptive image refinement ([`Refinement::Adaptive`](super::Refinement)): a tile's pixels of
//! even column and row are traced first (the lattice), then each other pixel is either the
//! mean of the lattice pixels around it or, where they differ, its own ray.
//!
//! A tile's lattice reaches one column and row into the next tiles (their first, which is on
//! the lattice too), so that every pixel finds its neighbours in its own tile and a tile still
//! depends on nothing but its index: the same image whatever the threads do.

use super::frame::{tile_bounds, Frame};
use crate::volume::Voxel;

/// A lattice pixel as traced: colour, depth and projected value.
#[derive(Clone, Copy)]
struct Node {
    rgba: [f32; 4],
    depth: f32,
    value: Option<f32>,
}

/// Whether the nodes agree: every channel within `tol` of every other's, and depths all
/// finite or all not (an edge of the object's silhouette is traced, whatever its colour).
fn agree(nodes: &[Node], tol: f32) -> bool {
    let first = nodes[0];
    let finite = first.depth.is_finite();
    let mut lo = first.rgba;
    let mut hi = first.rgba;
    for n in &nodes[1..] {
        if n.depth.is_finite() != finite {
            return false;
        }
        for c in 0..4 {
            lo[c] = lo[c].min(n.rgba[c]);
            hi[c] = hi[c].max(n.rgba[c]);
        }
    }
    (0..4).all(|c| hi[c] - lo[c] <= tol)
}

/// The nodes' mean colour and depth (their mean where finite, else infinite).
fn mean(nodes: &[Node]) -> ([f32; 4], f32) {
    let k = 1.0 / nodes.len() as f32;
    let mut rgba = [0.0f32; 4];
    let mut depth = 0.0f32;
    for n in nodes {
        for (sum, x) in rgba.iter_mut().zip(n.rgba) {
            *sum += x;
        }
        depth += n.depth;
    }
    (rgba.map(|x| x * k), if depth.is_finite() { depth * k } else { f32::INFINITY })
}

impl<T: Voxel> Frame<'_, T> {
    /// [`trace_tile`](Frame::trace_tile) by adaptive refinement: the same outputs.
    pub fn trace_tile_refined(&self, ti: usize) -> (Vec<([f32; 4], f32)>, u64, u64) {
        let st = self.settings();
        let (w, h) = (st.width, st.height);
        let tol = st.refinement_tolerance;
        let (dvr, iso) = self.params();
        let ((x0, y0), (x1, y1)) = tile_bounds(st, ti);
        // the lattice: even pixels from the tile's start (even: the tile size is) up to the
        // next tile's first column and row where the image has them
        let (nx, ny) = ((x1.min(w - 1) - x0) / 2 + 1, (y1.min(h - 1) - y0) / 2 + 1);
        let (mut taken, mut cast) = (0u64, 0u64);
        let mut lattice: Vec<Node> = Vec::with_capacity(nx * ny);
        for j in 0..ny {
            for i in 0..nx {
                let left = (i > 0).then(|| lattice[j * nx + i - 1].value).flatten();
                let above = (j > 0).then(|| lattice[(j - 1) * nx + i].value).flatten();
                let t = self.trace_pixel(&dvr, &iso, x0 + 2 * i, y0 + 2 * j, self.guess(left, above));
                taken += t.samples;
                cast += u64::from(t.cast);
                lattice.push(Node { rgba: t.pixel.0, depth: t.pixel.1, value: t.value });
            }
        }
        let mut out = Vec::with_capacity((x1 - x0) * (y1 - y0));
        let mut around = Vec::with_capacity(4);
        for py in y0..y1 {
            for px in x0..x1 {
                let (dx, dy) = (px - x0, py - y0);
                // the lattice columns and rows around this pixel: its own, or the two beside
                // (none where the image ends first: then it is traced)
                let cols = if dx % 2 == 0 {
                    Some((dx / 2, dx / 2))
                } else {
                    (px + 1 < w).then_some((dx / 2, dx / 2 + 1))
                };
                let rows = if dy % 2 == 0 {
                    Some((dy / 2, dy / 2))
                } else {
                    (py + 1 < h).then_some((dy / 2, dy / 2 + 1))
                };
                around.clear();
                if let (Some((i0, i1)), Some((j0, j1))) = (cols, rows) {
                    for j in [j0, j1].into_iter().take(1 + usize::from(j1 != j0)) {
                        for i in [i0, i1].into_iter().take(1 + usize::from(i1 != i0)) {
                            around.push(lattice[j * nx + i]);
                        }
                    }
                }
                let pixel = match around.len() {
                    1 => (around[0].rgba, around[0].depth),
                    2 | 4 if agree(&around, tol) => mean(&around),
                    _ => {
                        let value = |n: Option<&Node>| n.and_then(|n| n.value);
                        let guess = self.guess(value(around.first()), value(around.last()));
                        let t = self.trace_pixel(&dvr, &iso, px, py, guess);
                        taken += t.samples;
                        cast += u64::from(t.cast);
                        t.pixel
                    }
                };
                out.push(pixel);
            }
        }
        (out, taken, cast)
    }
}

#[cfg(test)]
mod tests {
    use super::super::{render, Refinement, RenderSettings};
    use crate::camera::Camera;
    use crate::classify::{Classifier, TransferFunction};
    use crate::math;
    use crate::volume::{Geometry, Volume};

    /// Every lattice pixel is the full frame's, bit for bit; every other pixel is either the
    /// full frame's (traced) or the mean of the lattice pixels around it where those agree,
    /// as the full frame has them; whatever the thread count.
    #[test]
    fn a_pixel_is_traced_or_the_mean_of_neighbours_that_agree() {
        let g = Geometry::new([40, 36, 30], [1.0, 0.9, 1.4], [0.0; 3], math::IDENTITY).unwrap();
        let v = Volume::from_fn(g, |x, y, z| {
            let d =
                ((x as f32 - 20.0).powi(2) + (y as f32 - 15.0).powi(2) + (z as f32 - 12.0).powi(2)).sqrt();
            (1000.0 - 60.0 * d + 40.0 * (x as f32 * 0.9).sin()).max(-1000.0) as i16
        });
        let tf = TransferFunction::new(
            vec![(0.0, [1.0, 0.8, 0.6]), (900.0, [0.2, 0.5, 1.0])],
            vec![(100.0, 0.0), (500.0, 0.4)],
        )
        .unwrap();
        let cls = Classifier::new(vec![tf], 1.0).unwrap();
        let cam = Camera::orbit(v.geometry(), 25.0, 15.0, 0.0, 1.3, true).unwrap();
        let tol = 0.05f32;
        // (odd sizes over several tiles: lattices that end inside the image and at its edge)
        let full = RenderSettings { width: 45, height: 37, count_samples: true, ..Default::default() };
        let adaptive =
            RenderSettings { refinement: Refinement::Adaptive, refinement_tolerance: tol, ..full.clone() };
        let want = render(&v, &cam, Some(&cls), &full, None).unwrap();
        let pool = |n: usize| rayon::ThreadPoolBuilder::new().num_threads(n).build().unwrap();
        let got = pool(1).install(|| render(&v, &cam, Some(&cls), &adaptive, None).unwrap());
        let again = pool(2).install(|| render(&v, &cam, Some(&cls), &adaptive, None).unwrap());
        assert_eq!(got.rgba, again.rgba);
        let (w, h) = (full.width, full.height);
        let px = |img: &crate::image::Image, x: usize, y: usize| (img.pixel(x, y), img.depth[y * w + x]);
        let (mut traced, mut interpolated) = (0, 0);
        for y in 0..h {
            for x in 0..w {
                let (g, gd) = px(&got, x, y);
                let (f, fd) = px(&want, x, y);
                let near = |c: usize, n: usize| -> Option<Vec<usize>> {
                    if c % 2 == 0 {
                        Some(vec![c])
                    } else {
                        (c + 1 < n).then(|| vec![c - 1, c + 1])
                    }
                };
                let around: Vec<_> = match (near(x, w), near(y, h)) {
                    (Some(xs), Some(ys)) => {
                        ys.iter().flat_map(|&j| xs.iter().map(move |&i| (i, j))).collect()
                    }
                    _ => vec![],
                };
                if around.len() == 1 {
                    assert_eq!(
                        (g.map(f32::to_bits), gd.to_bits()),
                        (f.map(f32::to_bits), fd.to_bits()),
                        "lattice {x},{y}"
                    );
                    continue;
                }
                let ns: Vec<_> = around.iter().map(|&(i, j)| px(&want, i, j)).collect();
                let finite = ns[0].1.is_finite();
                let agree = !ns.is_empty()
                    && ns.iter().all(|n| n.1.is_finite() == finite)
                    && (0..4).all(|c| {
                        let lo = ns.iter().map(|n| n.0[c]).fold(f32::INFINITY, f32::min);
                        let hi = ns.iter().map(|n| n.0[c]).fold(f32::NEG_INFINITY, f32::max);
                        hi - lo <= tol
                    });
                if agree {
                    interpolated += 1;
                    for c in 0..4 {
                        let m = ns.iter().map(|n| n.0[c]).sum::<f32>() / ns.len() as f32;
                        assert!((g[c] - m).abs() < 1e-6, "{x},{y}: {g:?} vs the mean {m}");
                    }
                } else {
                    traced += 1;
                    assert_eq!(g.map(f32::to_bits), f.map(f32::to_bits), "traced {x},{y}");
                }
            }
        }
        assert!(traced > 50 && interpolated > 500, "{traced} traced, {interpolated} interpolated");
        assert!(got.rays.unwrap() < want.rays.unwrap() * 3 / 4, "{:?} vs {:?}", got.rays, want.rays);
    }
}
