//! Environment-map loading speed: a 1024×512 and a 512×256 OpenEXR, DWAB-compressed (the
//! compression of the Poly Haven maps the project trains with), written once from the
//! procedural test sky plus fine noise (so DWAB has detail to code). Measures the decode
//! alone (`exrio::read`) and the whole load (decode + sanitise + mip levels). Then the photo's
//! own map (`tnvs::envmap::photo`, `docs/photo_env.md`) rebuilt from a 480×360 photo with an
//! object in its middle: with the map filling what the object hid, and with the photo filling
//! it (rows bridged, then pull-push, on a canvas a quarter wider each side), each the source
//! made alone and then the rebuild of a 1024×512 map.
//!
//! `cargo bench --bench envmap`

use criterion::{criterion_group, criterion_main, Criterion};
use exr::prelude::Compression;
use std::time::Duration;
use tnvs::encode::still::planes_of;
use tnvs::envmap::{self, procedural};
use tnvs::exrio;

fn bench(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    let mut g = c.benchmark_group("envmap_dwab");
    g.sample_size(20)
        .measurement_time(Duration::from_secs(4))
        .warm_up_time(Duration::from_secs(1));
    for (w, h) in [(1024, 512), (512, 256)] {
        let mut rgb = procedural::test_sky_rgb(w, h);
        for (k, v) in rgb.iter_mut().enumerate() {
            *v *= 1.0 + 0.05 * (((k * 2_654_435_761) % 1000) as f32 / 1000.0 - 0.5);
        }
        let [r, gg, b] = planes_of(&rgb);
        let path = dir.path().join(format!("sky_{w}x{h}.exr"));
        exrio::write_compressed(
            &path,
            w,
            h,
            &[("R", &r), ("G", &gg), ("B", &b)],
            Compression::DWAB(None),
        )
        .unwrap();
        let bytes = std::fs::metadata(&path).unwrap().len();
        eprintln!(
            "envmap bench: {} is {bytes} bytes",
            path.file_name().unwrap().to_string_lossy()
        );
        g.bench_function(format!("decode/{w}x{h}"), |bch| {
            bch.iter(|| exrio::read(&path).unwrap())
        });
        g.bench_function(format!("load_sanitise_mips/{w}x{h}"), |bch| {
            bch.iter(|| envmap::load(&path).unwrap())
        });
    }
    g.finish();
    photo_env(c);
}

fn photo_env(c: &mut Criterion) {
    use tnvs::camera::{Camera, DEFAULT_FOV_DEG};
    use tnvs::envmap::photo::{with_photo, PhotoSource, PhotoView};
    let (w, h) = (480usize, 360usize);
    let cam = Camera::orbit(0.0, w, h, DEFAULT_FOV_DEG).unwrap();
    let mask: Vec<f32> = (0..w * h)
        .map(|p| {
            let (x, y) = ((p % w) as f32 - 240.0, (p / w) as f32 - 180.0);
            f32::from(u8::from((x / 90.0).powi(2) + (y / 140.0).powi(2) < 1.0))
        })
        .collect();
    let rgb: Vec<f32> = (0..w * h)
        .flat_map(|p| {
            let (x, y) = ((p % w) as f32 / w as f32, (p / w) as f32 / h as f32);
            [0.2 + 0.6 * x, 0.3 + 0.4 * y, 0.5]
        })
        .collect();
    let map = envmap::EnvMap::from_rgb(1024, 512, &procedural::test_sky_rgb(1024, 512))
        .unwrap()
        .0;
    let photo = PhotoView {
        rgb: &rgb,
        mask: &mask,
        camera: &cam,
    };
    let mut g = c.benchmark_group("photo_env_480x360");
    g.sample_size(10)
        .measurement_time(Duration::from_secs(4))
        .warm_up_time(Duration::from_secs(1));
    g.bench_function("source/map_fills_hidden", |b| {
        b.iter(|| PhotoSource::new(&photo))
    });
    g.bench_function("source/photo_fills_hidden", |b| {
        b.iter(|| PhotoSource::filling_hidden(&photo))
    });
    for (name, source) in [
        ("map_fills_hidden", PhotoSource::new(&photo)),
        ("photo_fills_hidden", PhotoSource::filling_hidden(&photo)),
    ] {
        g.bench_function(format!("rebuild_1024x512/{name}"), |b| {
            b.iter(|| with_photo(&map, &source, 1.0, cam.pixel_footprint_rad()))
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
