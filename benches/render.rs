//! Rendering-layer speed: one 480×360 frame fully covered by the object (the wavy slab of
//! `tnvs::analytic`), camera at θ = 3°, a 1024×512 environment map. Compares the lane kernel
//! (fast and exact math, dispatched AVX2 and portable builds, one and two threads) with the
//! plain scalar per-pixel reference (`tnvs::render::reference`), all in one run.
//!
//! `cargo bench --bench render`

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use std::time::Duration;
use tnvs::analytic::wavy_slab;
use tnvs::camera::{Camera, DEFAULT_FOV_DEG};
use tnvs::envmap::procedural;
use tnvs::render::{lanes, reference, render_with_kernel, Frame, MathMode, RenderInputs, ShadeParams};

fn bench(c: &mut Criterion) {
    let (w, h) = (480, 360);
    let normals = wavy_slab(w, h);
    let cam = Camera::orbit(3.0, w, h, DEFAULT_FOV_DEG).unwrap();
    let es: usize = std::env::var("ES").ok().and_then(|s| s.parse().ok()).unwrap_or(1024);
    let env = procedural::test_sky(es, es / 2);
    let mut g = c.benchmark_group("render_480x360_full_cover");
    g.throughput(Throughput::Elements((w * h) as u64));
    g.sample_size(40).measurement_time(Duration::from_secs(4)).warm_up_time(Duration::from_secs(1));
    let mut frame = Frame::new(w, h);
    for (name, math) in [("fast", MathMode::Fast), ("exact", MathMode::Exact)] {
        let inp = RenderInputs::new(&normals, &cam, &env, ShadeParams::new(1.4723, 1.0).unwrap().with_math(math));
        for threads in [1, 2] {
            g.bench_function(format!("lanes_{name}/threads={threads}"), |b| {
                b.iter(|| render_with_kernel(&inp, &mut frame, threads, lanes::select_kernel(math)).unwrap())
            });
        }
        g.bench_function(format!("lanes_{name}_portable/threads=1"), |b| {
            b.iter(|| render_with_kernel(&inp, &mut frame, 1, lanes::portable_kernel(math)).unwrap())
        });
    }
    let inp = RenderInputs::new(&normals, &cam, &env, ShadeParams::new(1.4723, 1.0).unwrap().with_math(MathMode::Exact));
    g.bench_function("scalar_reference/threads=1", |b| b.iter(|| reference::render_reference(&inp, &mut frame)));
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
