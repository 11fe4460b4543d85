//! The layered tracer's speed beside today's rendering layer (issue "Layered scene model"):
//! one 480×360 frame of a hollow bottle (`bottle:3`) at θ = 3°, in one run —
//! the rendering layer (two bounces) on the view's true normals, and the meshed true layers of
//! the source view traced with every bounce at 1 sample per pixel and at 4 in every pixel
//! (the sampling the ceiling figures use), and as a `--bounces layers` clip traces a frame
//! (`pipeline::CLIP_TRACE_*`, radiance only, 4 samples on the silhouette). Mesh building is
//! timed too (once per clip).
//!
//! `cargo bench --bench layers`

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use std::time::Duration;
use tnvs::camera::{Camera, DEFAULT_FOV_DEG};
use tnvs::envmap::procedural;
use tnvs::quantity::{Exposure, Ior};
use tnvs::render::{render, Frame, RenderInputs, ShadeParams, DEFAULT_IOR};
use tnvs::synth::dataset::{DATASET_DEPTH, DATASET_MIN_WEIGHT};
use tnvs::trace::path::TraceParams;
use tnvs::trace::view::render_view_sampled;

const W: usize = 480;
const H: usize = 360;

fn layers_against_two_bounces(c: &mut Criterion) {
    let shape = tnvs::synth::spec::ShapeSpec::parse("bottle:3")
        .unwrap()
        .build()
        .unwrap();
    let env = procedural::test_sky(1024, 512);
    let source = Camera::orbit(0.0, W, H, DEFAULT_FOV_DEG).unwrap();
    let cam = Camera::orbit(3.0, W, H, DEFAULT_FOV_DEG).unwrap();
    let level = env.level_for_footprint(cam.pixel_footprint_rad());
    let p = TraceParams {
        ior: DEFAULT_IOR,
        max_depth: DATASET_DEPTH,
        min_weight: DATASET_MIN_WEIGHT,
        level,
        faint: tnvs::trace::path::Faint::Drop,
    };
    // The view's true normals (for the rendering layer) and the source view's true layers.
    let normals = render_view_sampled(shape.as_ref(), &cam, &env, &p, 1, 2, false).normals;
    let layers = tnvs::layers::peel::peel(shape.as_ref(), &source, &vec![1.0; W * H]);
    let (mesh, _) = tnvs::layers::mesh::mesh_layers(&layers, &source).unwrap();
    let mut g = c.benchmark_group("frame_480x360_bottle");
    g.throughput(Throughput::Elements((W * H) as u64));
    g.sample_size(10)
        .measurement_time(Duration::from_secs(8))
        .warm_up_time(Duration::from_secs(1));
    let mut frame = Frame::new(W, H);
    let inp = RenderInputs::new(
        &normals,
        &cam,
        &env,
        ShadeParams::new(Ior::DEFAULT, Exposure::ONE),
    );
    g.bench_function("two_bounce_rendering_layer/threads=2", |b| {
        b.iter(|| render(&inp, &mut frame, 2).unwrap())
    });
    g.bench_function("layers_mesh_build", |b| {
        b.iter(|| tnvs::layers::mesh::mesh_layers(&layers, &source).unwrap())
    });
    g.bench_function("layers_traced_1spp/threads=2", |b| {
        b.iter(|| render_view_sampled(&mesh, &cam, &env, &p, 1, 2, false))
    });
    g.bench_function("layers_traced_4spp_everywhere/threads=2", |b| {
        b.iter(|| render_view_sampled(&mesh, &cam, &env, &p, 4, 2, true))
    });
    // What a `--bounces layers` clip traces per frame: its path policy, radiance only, the
    // silhouette at 4 samples.
    let clip = TraceParams {
        max_depth: tnvs::pipeline::CLIP_TRACE_DEPTH,
        min_weight: tnvs::pipeline::CLIP_TRACE_MIN_WEIGHT,
        faint: tnvs::trace::path::Faint::Environment,
        ..p
    };
    g.bench_function("layers_clip_frame/threads=2", |b| {
        b.iter(|| tnvs::trace::view::render_radiance(&mesh, &cam, &env, &clip, 4, 2))
    });
    g.finish();
}

criterion_group!(benches, layers_against_two_bounces);
criterion_main!(benches);
