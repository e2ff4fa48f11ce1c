//! Whole frames per mode on the 128³ CT phantom at 256²: DVR (plain and shaded, one sample per
//! voxel; and at a step of 0.7 voxel, which most steps are like: see `Segments::get_f`), MIP
//! and iso. The per-volume structures are kept across frames, as a viewer keeps them.
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use voxray_core::accel::Prepared;
use voxray_core::integrate::{IsoSurface, ProjectionKind};
use voxray_core::render::{render_prepared, Mode, RenderSettings};
use voxray_core::shade::Shading;

mod common;

fn frames(c: &mut Criterion) {
    let v = common::phantom_hu(128);
    let cls = common::bone_skin();
    let cam = common::camera(&v);
    let prepared = Prepared::new();
    let base = RenderSettings { width: 256, height: 256, step: Some(1.0), ..Default::default() };
    let cases = [
        ("dvr", base.clone()),
        ("dvr-shaded", RenderSettings { shading: Shading::phong(), ..base.clone() }),
        ("dvr-step-0.7", RenderSettings { step: Some(0.7), ..base.clone() }),
        ("mip", RenderSettings { mode: Mode::Projection(ProjectionKind::Max), ..base.clone() }),
        ("average", RenderSettings { mode: Mode::Projection(ProjectionKind::Average), ..base.clone() }),
        (
            "iso",
            RenderSettings {
                mode: Mode::Iso,
                shading: Shading::lambert(),
                surfaces: vec![IsoSurface { value: -400.0, color: [0.9, 0.8, 0.7], alpha: 1.0 }],
                ..base.clone()
            },
        ),
    ];
    let mut g = c.benchmark_group("frame/128³ int16 @256²");
    for (name, st) in cases {
        g.bench_function(BenchmarkId::from_parameter(name), |b| {
            b.iter(|| render_prepared(&v, &cam, Some(&cls), &st, None, &prepared).unwrap())
        });
    }
    g.finish();
    // the average with the air padded to one value: its stretches summed in closed form,
    // against every sample reconstructed
    let padded = common::padded(&v);
    let average = RenderSettings { mode: Mode::Projection(ProjectionKind::Average), ..base.clone() };
    let mut g = c.benchmark_group("frame/128³ int16 padded air @256²");
    for (name, st) in [
        ("average", average.clone()),
        ("average-sampling-all", RenderSettings { empty_space_skipping: false, ..average }),
    ] {
        let prepared = Prepared::new();
        g.bench_function(BenchmarkId::from_parameter(name), |b| {
            b.iter(|| render_prepared(&padded, &cam, None, &st, None, &prepared).unwrap())
        });
    }
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10).measurement_time(std::time::Duration::from_secs(3));
    targets = frames
}
criterion_main!(benches);
