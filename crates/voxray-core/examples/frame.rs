//! Renders one scene repeatedly and prints ms per frame: a harness for profilers (perf,
//! callgrind). `cargo run --release --example frame -- RAW NX NY NZ MODE [FRAMES [STEP]]` with
//! an int16 little-endian raw file (1 mm voxels) holding CT in HU, or a uint8 one holding
//! HU / 8 + 128 (the bench's phantom); MODE is dvr, dvr-shaded, dvr-empty (a transparent TF:
//! what the rays cost without samples), mip, average or iso. FRAME_PX, FRAME_COUNT,
//! FRAME_FILTER, FRAME_CLASSIFICATION, FRAME_GRADIENT and FRAME_GRADIENT_CACHE set the image
//! size, sample counting, the filter, pre-classification, the gradient scheme and the gradient
//! cache (see below).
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
    let n: [usize; 3] = [a[2].parse().unwrap(), a[3].parse().unwrap(), a[4].parse().unwrap()];
    let bytes = std::fs::read(&a[1]).unwrap();
    if bytes.len() == n[0] * n[1] * n[2] {
        // one byte per voxel: the bench's uint8 phantom (HU / 8 + 128)
        let vol = Volume::new(bytes, Geometry::unit(n)).unwrap();
        return run(&vol, &a, |hu| hu / 8.0 + 128.0);
    }
    let data: Vec<i16> = bytes.chunks_exact(2).map(|b| i16::from_le_bytes([b[0], b[1]])).collect();
    let vol = Volume::new(data, Geometry::unit(n)).unwrap();
    run(&vol, &a, |hu| hu)
}

fn run<T: voxray_core::volume::Voxel>(vol: &Volume<'_, T>, a: &[String], hu: impl Fn(f32) -> f32) {
    let frames: usize = a.get(6).map_or(5, |s| s.parse().unwrap());
    let tf = |c: Vec<(f32, [f32; 3])>, o: Vec<(f32, f32)>| {
        let c = c.into_iter().map(|(v, rgb)| (hu(v), rgb)).collect();
        TransferFunction::new(c, o.into_iter().map(|(v, x)| (hu(v), x)).collect()).unwrap()
    };
    let skin = tf(
        vec![(-1024.0, [0.0; 3]), (-500.0, [0.93, 0.72, 0.6]), (0.0, [0.96, 0.8, 0.7])],
        vec![(-1024.0, 0.0), (-650.0, 0.0), (-400.0, 0.06), (-200.0, 0.0)],
    );
    let bone = tf(
        vec![
            (-1024.0, [0.0; 3]),
            (150.0, [0.55, 0.25, 0.15]),
            (300.0, [0.88, 0.78, 0.6]),
            (1200.0, [1.0, 0.98, 0.92]),
        ],
        vec![(-1024.0, 0.0), (150.0, 0.0), (350.0, 0.35), (800.0, 0.75), (3071.0, 0.9)],
    );
    let cls = if a[5] == "dvr-empty" {
        Classifier::new(vec![tf(vec![(-1024.0, [0.0; 3])], vec![(-1024.0, 0.0), (3071.0, 0.0)])], 1.0)
            .unwrap()
    } else {
        Classifier::new(vec![skin, bone], 1.0).unwrap()
    };
    let cam = Camera::orbit(vol.geometry(), 20.0, -60.0, 0.0, 1.5, true).unwrap();
    let step = a.get(7).map_or(0.5, |s| s.parse().unwrap());
    let px: usize = std::env::var("FRAME_PX").ok().map_or(512, |s| s.parse().unwrap());
    let mut st = RenderSettings { width: px, height: px, step: Some(step), ..Default::default() };
    // (FRAME_COUNT=1: count the samples taken and the rays cast, printed after the time)
    st.count_samples = std::env::var("FRAME_COUNT").is_ok_and(|v| v == "1");
    // (FRAME_GRADIENT_CACHE=1: shade from the precomputed gradients)
    st.gradient_cache = std::env::var("FRAME_GRADIENT_CACHE").is_ok_and(|v| v == "1");
    // (FRAME_FILTER=nearest|catmull-rom|bspline: reconstruct with that filter, not trilinear)
    if let Some(f) =
        std::env::var("FRAME_FILTER").ok().and_then(|f| f.parse::<voxray_core::sampler::Filter>().ok())
    {
        st.filter = f;
    }
    // (FRAME_CLASSIFICATION=pre: classify the stencil's voxels before interpolating)
    if std::env::var("FRAME_CLASSIFICATION").is_ok_and(|v| v == "pre") {
        st.classification = voxray_core::classify::Classification::Pre;
    }
    // (FRAME_GRADIENT=sobel|forward|backward: shade with that scheme instead of central)
    if let Some(g) = std::env::var("FRAME_GRADIENT")
        .ok()
        .and_then(|g| g.parse::<voxray_core::gradient::GradientScheme>().ok())
    {
        st.gradient = g;
    }
    match a[5].as_str() {
        "dvr" | "dvr-empty" => {}
        "dvr-shaded" => st.shading = Shading::phong(),
        "mip" => st.mode = Mode::Projection(ProjectionKind::Max),
        "average" => st.mode = Mode::Projection(ProjectionKind::Average),
        "iso" => {
            st.mode = Mode::Iso;
            st.shading = Shading::lambert();
            st.surfaces = vec![voxray_core::integrate::IsoSurface {
                value: hu(-400.0),
                color: [0.9, 0.8, 0.7],
                alpha: 1.0,
            }];
        }
        m => panic!("unknown mode {m}"),
    }
    let prepared = Prepared::new();
    for _ in 0..frames {
        let t = Instant::now();
        let img = render_prepared(vol, &cam, Some(&cls), &st, None, &prepared).unwrap();
        let mean: f32 = img.rgba.iter().sum::<f32>() / img.rgba.len() as f32;
        let counts = match (img.samples, img.rays) {
            (Some(s), Some(r)) => format!(" samples {s} rays {r}"),
            _ => String::new(),
        };
        println!("{:.1} ms (mean {mean:.5}){counts}", t.elapsed().as_secs_f64() * 1e3);
    }
}
