//! Renders one scene repeatedly and prints ms per frame: a harness for profilers (perf,
//! callgrind). `cargo run --release --example frame -- RAW NX NY NZ MODE [FRAMES]` with an
//! int16 little-endian raw file (1 mm voxels) holding CT in HU; MODE is dvr, dvr-shaded, mip
//! or iso.
use std::time::Instant;

use voxray_core::accel::Prepared;
use voxray_core::camera::Camera;
use voxray_core::classify::{Classifier, TransferFunction};
use voxray_core::integrate::ProjectionKind;
use voxray_core::render::{render_prepared, Mode, RenderSettings};
use voxray_core::shade::Shading;
use voxray_core::volume::{Geometry, Volume};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let n = [a[2].parse().unwrap(), a[3].parse().unwrap(), a[4].parse().unwrap()];
    let bytes = std::fs::read(&a[1]).unwrap();
    let data: Vec<i16> = bytes.chunks_exact(2).map(|b| i16::from_le_bytes([b[0], b[1]])).collect();
    let vol = Volume::new(data, Geometry::unit(n)).unwrap();
    let frames: usize = a.get(6).map_or(5, |s| s.parse().unwrap());
    let skin = TransferFunction::new(
        vec![(-1024.0, [0.0; 3]), (-500.0, [0.93, 0.72, 0.6]), (0.0, [0.96, 0.8, 0.7])],
        vec![(-1024.0, 0.0), (-650.0, 0.0), (-400.0, 0.06), (-200.0, 0.0)],
    )
    .unwrap();
    let bone = TransferFunction::new(
        vec![
            (-1024.0, [0.0; 3]),
            (150.0, [0.55, 0.25, 0.15]),
            (300.0, [0.88, 0.78, 0.6]),
            (1200.0, [1.0, 0.98, 0.92]),
        ],
        vec![(-1024.0, 0.0), (150.0, 0.0), (350.0, 0.35), (800.0, 0.75), (3071.0, 0.9)],
    )
    .unwrap();
    let cls = Classifier::new(vec![skin, bone], 1.0).unwrap();
    let cam = Camera::orbit(vol.geometry(), 20.0, -60.0, 0.0, 1.5, true).unwrap();
    let mut st = RenderSettings { width: 512, height: 512, step: Some(0.5), ..Default::default() };
    match a[5].as_str() {
        "dvr" => {}
        "dvr-shaded" => st.shading = Shading::phong(),
        "mip" => st.mode = Mode::Projection(ProjectionKind::Max),
        "iso" => {
            st.mode = Mode::Iso;
            st.shading = Shading::lambert();
            st.surfaces = vec![voxray_core::integrate::IsoSurface {
                value: -400.0,
                color: [0.9, 0.8, 0.7],
                alpha: 1.0,
            }];
        }
        m => panic!("unknown mode {m}"),
    }
    let prepared = Prepared::new();
    for _ in 0..frames {
        let t = Instant::now();
        let img = render_prepared(&vol, &cam, Some(&cls), &st, None, &prepared).unwrap();
        let mean: f32 = img.rgba.iter().sum::<f32>() / img.rgba.len() as f32;
        println!("{:.1} ms (mean {mean:.5})", t.elapsed().as_secs_f64() * 1e3);
    }
}
