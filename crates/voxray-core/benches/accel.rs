//! The macrocell grid × its queries: building it, classifying it for a transfer function (what
//! a transfer-function edit costs), walking it along rays (the DDA), and projecting its visible
//! cells onto the image (the footprint, once per frame).
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use std::hint::black_box;
use voxray_core::accel::{EmptySpace, Footprint, MacroGrid};
use voxray_core::camera::Camera;
use voxray_core::sampler::Filter;

mod common;

fn macrocells(c: &mut Criterion) {
    let v = common::phantom_hu(256);
    let cls = common::bone_skin();
    let mut g = c.benchmark_group("macrocell/256³ int16");
    g.bench_function("build", |b| b.iter(|| MacroGrid::build(black_box(&v), Filter::Trilinear)));
    let grid = MacroGrid::build(&v, Filter::Trilinear);
    g.bench_function("classify (a TF change)", |b| b.iter(|| grid.classify(black_box(&cls))));
    let empty = grid.classify(&cls);
    g.bench_function("leap distances (a TF change)", |b| {
        b.iter(|| EmptySpace::new(grid.cells(), black_box(&empty)))
    });
    let space = EmptySpace::new(grid.cells(), &empty);
    let rays: Vec<([f32; 3], [f32; 3])> = common::ray_positions(256, 4096 * 256)
        .chunks(256)
        .map(|c| {
            (
                c[0],
                [(c[255][0] - c[0][0]) / 255.0, (c[255][1] - c[0][1]) / 255.0, (c[255][2] - c[0][2]) / 255.0],
            )
        })
        .collect();
    g.throughput(Throughput::Elements(rays.len() as u64));
    g.bench_function("walk (DDA, per ray)", |b| {
        b.iter(|| {
            let mut cells = 0usize;
            for (q0, dq) in &rays {
                grid.walk(*q0, *dq, 0.0, 255.0, |_, _, _| {
                    cells += 1;
                    true
                });
            }
            cells
        })
    });
    g.bench_function("runs (DDA leaping over empty space, per ray)", |b| {
        b.iter(|| {
            let mut runs = 0usize;
            for (q0, dq) in &rays {
                grid.runs(*q0, *dq, 0.0, 255.0, &space, |_, _| {
                    runs += 1;
                    true
                });
            }
            runs
        })
    });
    // (the bench's view: the volume's local frame is its world frame here)
    let frame = Camera::orbit(v.geometry(), 20.0, -60.0, 0.0, 1.3, true).unwrap().frame(512, 512).unwrap();
    g.throughput(Throughput::Elements(empty.iter().filter(|e| !**e).count() as u64));
    g.bench_function("footprint at 512² (per visible cell)", |b| {
        b.iter(|| Footprint::new(&frame, v.geometry().spacing, grid.cells(), black_box(&empty), 512, 512))
    });
    // a transfer function that shows every cell: only the grid's faces are projected
    let all = vec![false; grid.cell_count()];
    g.throughput(Throughput::Elements(all.len() as u64));
    g.bench_function("footprint at 512², every cell visible (per cell)", |b| {
        b.iter(|| Footprint::new(&frame, v.geometry().spacing, grid.cells(), black_box(&all), 512, 512))
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10).measurement_time(std::time::Duration::from_secs(2));
    targets = macrocells
}
criterion_main!(benches);
