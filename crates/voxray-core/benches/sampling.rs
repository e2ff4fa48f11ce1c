//! Volume × query, as Open VKL lays out its benchmarks: each voxel type through each filter,
//! one sample at a time and in batches, and the gradient schemes on the fly and cached.
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use std::hint::black_box;
use voxray_core::gradient::{GradientCache, GradientFrame, GradientScheme, GradientSource};
use voxray_core::sampler::{Filter, Sampler};
use voxray_core::volume::{Volume, Voxel};

mod common;

const N: usize = 128;
const COUNT: usize = 1 << 16;

fn sample_group<T: Voxel>(c: &mut Criterion, name: &str, v: &Volume<'_, T>) {
    let qs = common::ray_positions(N, COUNT);
    let mut g = c.benchmark_group(format!("sample/{name}"));
    g.throughput(Throughput::Elements(COUNT as u64));
    for f in [Filter::Nearest, Filter::Trilinear, Filter::CatmullRom] {
        let s = Sampler::new(v, f);
        g.bench_function(BenchmarkId::new("one", f.name()), |b| {
            b.iter(|| qs.iter().map(|&q| s.sample(black_box(q))).sum::<f32>())
        });
        let mut out = vec![0.0f32; 16];
        g.bench_function(BenchmarkId::new("batch16", f.name()), |b| {
            b.iter(|| {
                let mut acc = 0.0;
                for chunk in qs.chunks(16) {
                    s.sample_batch(black_box(chunk), &mut out);
                    acc += out[0];
                }
                acc
            })
        });
        // eight positions laid out by axis, as the integrators hand them over
        let soa: Vec<[[f32; 8]; 3]> = qs
            .chunks_exact(8)
            .map(|c| [0, 1, 2].map(|k| [0, 1, 2, 3, 4, 5, 6, 7].map(|l| c[l][k])))
            .collect();
        g.bench_function(BenchmarkId::new("sample8", f.name()), |b| {
            b.iter(|| {
                let mut acc = 0.0;
                let mut o = [0.0f32; 8];
                for q in &soa {
                    s.sample8(black_box(q), &mut o);
                    acc += o[0];
                }
                acc
            })
        });
    }
    g.finish();
}

fn gradients(c: &mut Criterion) {
    let v = common::phantom_hu(N);
    let qs = common::ray_positions(N, COUNT / 4);
    let s = Sampler::new(&v, Filter::Trilinear);
    let frame = GradientFrame::new(v.geometry().spacing, &v.geometry().direction);
    let mut g = c.benchmark_group("gradient/int16");
    g.throughput(Throughput::Elements(qs.len() as u64));
    for scheme in [GradientScheme::Central, GradientScheme::Sobel] {
        let src = GradientSource::OnTheFly(scheme, frame);
        g.bench_function(BenchmarkId::new("on-the-fly", format!("{scheme:?}")), |b| {
            b.iter(|| qs.iter().map(|&q| src.world(&s, black_box(q))[0]).sum::<f32>())
        });
    }
    let cache = GradientCache::build(&v, GradientScheme::Central);
    let src = GradientSource::Cached(&cache);
    g.bench_function("cached/Central", |b| {
        b.iter(|| qs.iter().map(|&q| src.world(&s, black_box(q))[0]).sum::<f32>())
    });
    g.finish();
}

fn samplers(c: &mut Criterion) {
    let hu = common::phantom_hu(N);
    sample_group(c, "uint8", &common::to_u8(&hu));
    sample_group(c, "int16", &hu);
    sample_group(c, "float32", &common::to_f32(&hu));
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10).measurement_time(std::time::Duration::from_secs(2));
    targets = samplers, gradients
}
criterion_main!(benches);
