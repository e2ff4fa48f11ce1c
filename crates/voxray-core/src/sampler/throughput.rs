//! The raw reconstruction rate of this machine: the floor the renderers' sample rates are
//! measured against (`voxray bench`).
//!
//! Trilinear samples at one-voxel steps along the rays of an orthographic view, oblique to
//! every axis, one ray per voxel of the view plane, taken in 16 × 16 tiles as the renderer
//! takes them (so neighbouring rays share cache lines as they do in a frame), eight at a time
//! laid out by axis (`Sampler::sample8`: AVX2 gathers where the CPU has them), on every rayon
//! thread; no classification, compositing or skipping.
//!
//! Beside it, the clock this core runs at now ([`core_clock_ghz`]): on a virtual machine it
//! can wander by 2× within minutes, so a bench
//! prints it beside its times to say which of them may be compared.

use std::hint::black_box;
use std::time::Instant;

use rayon::prelude::*;

use super::{Filter, Sampler};
use crate::volume::{Volume, Voxel};

/// The core's clock in GHz, as a loop of dependent 64-bit adds (one a cycle on every x86-64
/// core since the Pentium Pro) measures it on the calling thread: the fastest of its chunks of
/// 2²⁰ adds over at least `min_seconds` (a chunk the thread was preempted in only reads
/// slower). Elsewhere the same loop, which may then run at another rate: a relative figure.
pub fn core_clock_ghz(min_seconds: f64) -> f64 {
    const CHUNK: u64 = 1 << 20;
    let start = Instant::now();
    let mut s = 0u64;
    let mut best = f64::INFINITY;
    loop {
        let t = Instant::now();
        for i in 0..CHUNK {
            s = s.wrapping_add(i);
            // (the sum is read every iteration, so the compiler can neither vectorise the
            // chain nor sum it in closed form: one add of latency one a cycle)
            #[cfg(target_arch = "x86_64")]
            // SAFETY: an empty instruction that reads a register, no memory, no flags
            unsafe {
                std::arch::asm!("/* {0} */", in(reg) s, options(nomem, nostack, preserves_flags));
            }
            #[cfg(not(target_arch = "x86_64"))]
            {
                s = black_box(s);
            }
        }
        best = best.min(t.elapsed().as_secs_f64());
        if start.elapsed().as_secs_f64() >= min_seconds {
            black_box(s);
            return CHUNK as f64 / best / 1e9;
        }
    }
}

/// How a probe lays its samples out in a batch of eight.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layout {
    /// Eight consecutive samples along one ray, as the ray caster takes them.
    AlongRay,
    /// One sample on each of eight neighbouring rays of a tile's row, at the same distance
    /// from the view plane (a packet: the eight share cache lines at every step); lanes
    /// outside the box are sampled at its faces and not counted.
    Packet,
}

/// Trilinear samples per second over at least `min_seconds` (after one untimed pass), all
/// threads together, in batches laid out by `layout`.
pub fn raw_trilinear_rate<T: Voxel>(volume: &Volume<'_, T>, min_seconds: f64, layout: Layout) -> f64 {
    let s = Sampler::new(volume, Filter::Trilinear);
    let n = volume.dims();
    let hi = [n[0] as f32 - 1.0, n[1] as f32 - 1.0, n[2] as f32 - 1.0];
    let unit = |v: [f32; 3]| {
        let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        [v[0] / l, v[1] / l, v[2] / l]
    };
    let cross = |a: [f32; 3], b: [f32; 3]| {
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    };
    // the view: oblique to every axis, through the grid's centre, a plane as wide as its
    // diagonal
    let d = unit([0.31, -0.52, 0.79]);
    let u = unit(cross(d, [0.0, 0.0, 1.0]));
    let v = cross(d, u);
    let c = [hi[0] / 2.0, hi[1] / 2.0, hi[2] / 2.0];
    let side = (hi[0] * hi[0] + hi[1] * hi[1] + hi[2] * hi[2]).sqrt().ceil() as usize;
    const TILE: usize = 16;
    const LANES: [f32; 8] = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0];
    let tiles = side.div_ceil(TILE);
    // one ray: its point on the view plane and the span of its distances from there inside
    // the grid's box, or None
    let span = |i: usize, j: usize| -> Option<([f32; 3], f32, f32)> {
        let (a, b) = (i as f32 - side as f32 / 2.0, j as f32 - side as f32 / 2.0);
        let o = [0, 1, 2].map(|k| c[k] + a * u[k] + b * v[k]);
        let (mut t0, mut t1) = (f32::NEG_INFINITY, f32::INFINITY);
        for k in 0..3 {
            let (p, q) = ((0.0 - o[k]) / d[k], (hi[k] - o[k]) / d[k]);
            t0 = t0.max(p.min(q));
            t1 = t1.min(p.max(q));
        }
        (t1 > t0).then_some((o, t0, t1))
    };
    // its entry into the box and how many samples it takes there
    let ray = |i: usize, j: usize| -> Option<([f32; 3], usize)> {
        span(i, j).map(|(o, t0, t1)| ([0, 1, 2].map(|k| o[k] + t0 * d[k]), (t1 - t0) as usize + 1))
    };
    // eight rays from `i0` of row `j` (those before `end`), stepped together one voxel at a
    // time from the first one's entry to the last one's exit: the samples inside the box
    let packet = |s: &Sampler<'_, T>, i0: usize, j: usize, end: usize, acc: &mut f32| -> usize {
        let rays: [Option<([f32; 3], f32, f32)>; 8] =
            std::array::from_fn(|l| if i0 + l < end { span(i0 + l, j) } else { None });
        let (lo, hi) = rays
            .iter()
            .flatten()
            .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), r| (lo.min(r.1), hi.max(r.2)));
        let Some(&(first, ..)) = rays.iter().flatten().next().filter(|_| lo < hi) else { return 0 };
        // the samples at lo + n inside each ray's span, counted once
        let inside: usize = rays
            .iter()
            .flatten()
            .map(|&(_, t0, t1)| ((t1 - lo).floor() - (t0 - lo).ceil() + 1.0).max(0.0) as usize)
            .sum();
        // (a lane without a ray follows the first one's, uncounted)
        let o: [[f32; 8]; 3] =
            std::array::from_fn(|k| std::array::from_fn(|l| rays[l].map_or(first[k], |r| r.0[k])));
        let mut out = [0.0f32; 8];
        let steps = (hi - lo) as usize + 1;
        for n in 0..steps {
            let t = lo + n as f32;
            let q = [0, 1, 2].map(|k| o[k].map(|x| x + t * d[k]));
            s.sample8(&q, &mut out);
            *acc += out[0] + out[7];
        }
        inside
    };
    let pass = || -> usize {
        (0..tiles * tiles)
            .into_par_iter()
            .map(|tile| {
                let (tx, ty) = (tile % tiles * TILE, tile / tiles * TILE);
                let mut acc = 0.0f32;
                let mut count = 0usize;
                let mut out = [0.0f32; 8];
                let s = &s;
                for j in ty..(ty + TILE).min(side) {
                    if layout == Layout::Packet {
                        for i0 in (tx..(tx + TILE).min(side)).step_by(8) {
                            count += packet(&s, i0, j, (tx + TILE).min(side), &mut acc);
                        }
                        continue;
                    }
                    for i in tx..(tx + TILE).min(side) {
                        let Some((a, len)) = ray(i, j) else { continue };
                        for i0 in (0..len).step_by(8) {
                            // (the last lanes may run a little past the box: the filter
                            // clamps them to its faces)
                            let base = i0 as i32 as f32;
                            let q = [0, 1, 2].map(|k| LANES.map(|l| a[k] + (base + l) * d[k]));
                            s.sample8(&q, &mut out);
                            acc += out[0] + out[7];
                        }
                        count += len;
                    }
                }
                black_box(acc);
                count
            })
            .sum()
    };
    pass();
    let t = Instant::now();
    let mut samples = 0usize;
    while samples == 0 || t.elapsed().as_secs_f64() < min_seconds {
        samples += pass();
    }
    samples as f64 / t.elapsed().as_secs_f64()
}
