//! Rendering-layer speed. Main group: one 480×360 frame fully covered by the object (the
//! wavy slab of `tnvs::analytic`), camera at θ = 3°, a 1024×512 environment map; the lane
//! kernel (fast and exact math, dispatched AVX2 and portable builds, one and two threads)
//! beside the plain scalar per-pixel reference (`tnvs::render::reference`), all in one run.
//! Then the same frame with 512×256 and 2048×1024 maps (cache effects of the gathers), and
//! the unit sphere (about 10 % of the frame is object: background lanes take the short path),
//! and a frame with no object (background only).
//!
//! `cargo bench --bench render`

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use std::time::Duration;
use tnvs::analytic::{sphere, wavy_slab};
use tnvs::camera::{Camera, DEFAULT_FOV_DEG};
use tnvs::envmap::procedural;
use tnvs::quantity::{Exposure, Ior};
use tnvs::render::{
    lanes, reference, render_with_kernel, Frame, MathMode, RenderInputs, ShadeParams, DEFAULT_IOR,
};

const W: usize = 480;
const H: usize = 360;

fn params(math: MathMode) -> ShadeParams {
    ShadeParams::new(Ior::DEFAULT, Exposure::ONE).with_math(math)
}

fn full_cover(c: &mut Criterion) {
    let normals = wavy_slab(W, H);
    let cam = Camera::orbit(3.0, W, H, DEFAULT_FOV_DEG).unwrap();
    let env = procedural::test_sky(1024, 512);
    let mut g = c.benchmark_group("render_480x360_full_cover");
    g.throughput(Throughput::Elements((W * H) as u64));
    g.sample_size(40)
        .measurement_time(Duration::from_secs(4))
        .warm_up_time(Duration::from_secs(1));
    let mut frame = Frame::new(W, H);
    for (name, math) in [("fast", MathMode::Fast), ("exact", MathMode::Exact)] {
        let inp = RenderInputs::new(&normals, &cam, &env, params(math));
        for threads in [1, 2] {
            g.bench_function(format!("lanes_{name}/threads={threads}"), |b| {
                b.iter(|| {
                    render_with_kernel(&inp, &mut frame, threads, lanes::select_kernel(math))
                        .unwrap()
                })
            });
        }
        g.bench_function(format!("lanes_{name}_portable/threads=1"), |b| {
            b.iter(|| {
                render_with_kernel(&inp, &mut frame, 1, lanes::portable_kernel(math)).unwrap()
            })
        });
    }
    let inp = RenderInputs::new(&normals, &cam, &env, params(MathMode::Exact));
    g.bench_function("scalar_reference/threads=1", |b| {
        b.iter(|| reference::render_reference(&inp, &mut frame))
    });
    g.finish();
}

fn env_sizes_and_sphere(c: &mut Criterion) {
    let cam = Camera::orbit(3.0, W, H, DEFAULT_FOV_DEG).unwrap();
    let slab = wavy_slab(W, H);
    let ball = sphere(&cam, DEFAULT_IOR);
    let mut g = c.benchmark_group("render_480x360_scenes");
    g.throughput(Throughput::Elements((W * H) as u64));
    g.sample_size(40)
        .measurement_time(Duration::from_secs(4))
        .warm_up_time(Duration::from_secs(1));
    let mut frame = Frame::new(W, H);
    for (ew, eh) in [(512, 256), (2048, 1024)] {
        let env = procedural::test_sky(ew, eh);
        let inp = RenderInputs::new(&slab, &cam, &env, params(MathMode::Fast));
        g.bench_function(
            format!("full_cover_env{ew}x{eh}/lanes_fast/threads=2"),
            |b| {
                b.iter(|| {
                    render_with_kernel(&inp, &mut frame, 2, lanes::select_kernel(MathMode::Fast))
                        .unwrap()
                })
            },
        );
    }
    let env = procedural::test_sky(1024, 512);
    let inp = RenderInputs::new(&ball, &cam, &env, params(MathMode::Fast));
    g.bench_function("sphere_env1024x512/lanes_fast/threads=2", |b| {
        b.iter(|| {
            render_with_kernel(&inp, &mut frame, 2, lanes::select_kernel(MathMode::Fast)).unwrap()
        })
    });
    // No object at all: what every background pixel of a clip costs (issue "Speed":
    // background-only against object-covered Mpix/s), one thread and two.
    let empty = tnvs::NormalMaps::background(W, H);
    let inp = RenderInputs::new(&empty, &cam, &env, params(MathMode::Fast));
    for threads in [1, 2] {
        g.bench_function(
            format!("background_only_env1024x512/lanes_fast/threads={threads}"),
            |b| {
                b.iter(|| {
                    render_with_kernel(
                        &inp,
                        &mut frame,
                        threads,
                        lanes::select_kernel(MathMode::Fast),
                    )
                    .unwrap()
                })
            },
        );
    }
    g.finish();
}

criterion_group!(benches, full_cover, env_sizes_and_sphere);
criterion_main!(benches);
