//! Environment-map loading speed: a 1024×512 and a 512×256 OpenEXR, DWAB-compressed (the
//! compression of the Poly Haven maps the project trains with), written once from the
//! procedural test sky plus fine noise (so DWAB has detail to code). Measures the decode
//! alone (`exrio::read`) and the whole load (decode + sanitise + mip levels).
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
}

criterion_group!(benches, bench);
criterion_main!(benches);
