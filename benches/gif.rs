//! The built-in GIF encoder (`src/encode/gif.rs`) on a clip like the main job's: 19 frames of
//! 480×360, the unit sphere over the procedural sky at −9…9° (smooth gradients and a refracting
//! object, so the palette is quantised and dithered). Groups: the whole sink (push every frame,
//! then finish: palette, mapping, LZW, write) and its parts in one run — the palette from the
//! sample, mapping one frame with dithering, LZW-compressing one frame, and a frame's
//! tone map to 8-bit sRGB (by table, and by `powf` per value as before).
//!
//! `cargo bench --bench gif && python3 benches/medians.py gif_`

use criterion::{criterion_group, criterion_main, Criterion};
use std::borrow::Cow;
use std::time::Duration;
use tnvs::analytic::sphere;
use tnvs::camera::{Camera, DEFAULT_FOV_DEG};
use tnvs::encode::gif::{GifSink, Palette};
use tnvs::encode::output::Output;
use tnvs::encode::quantize::Histogram;
use tnvs::encode::{ClipFrame, FrameSink};
use tnvs::envmap::procedural;
use tnvs::quantity::{Exposure, Ior};
use tnvs::render::{render, Frame, RenderInputs, ShadeParams, DEFAULT_IOR};

const W: usize = 480;
const H: usize = 360;

/// The clip's 19 frames, linear RGB.
fn frames() -> Vec<Frame> {
    let env = procedural::test_sky(1024, 512);
    let params = ShadeParams::new(Ior::DEFAULT, Exposure::ONE);
    (-9..=9)
        .map(|a| {
            let cam = Camera::orbit(a as f32, W, H, DEFAULT_FOV_DEG).unwrap();
            let normals = sphere(&cam, DEFAULT_IOR);
            let mut f = Frame::new(W, H);
            render(&RenderInputs::new(&normals, &cam, &env, params), &mut f, 2).unwrap();
            f
        })
        .collect()
}

fn gif(c: &mut Criterion) {
    let frames = frames();
    let srgb: Vec<Vec<u8>> = frames
        .iter()
        .map(|f| ClipFrame::new(W, H, &f.rgb).srgb8())
        .collect();
    let dir = tempfile::tempdir().unwrap();
    let mut g = c.benchmark_group("gif_19x480x360");
    g.sample_size(10)
        .measurement_time(Duration::from_secs(8))
        .warm_up_time(Duration::from_secs(1));
    g.bench_function("sink_push_and_finish", |b| {
        b.iter(|| {
            let out = Output::file(&dir.path().join("clip.gif")).unwrap();
            let mut sink: Box<dyn FrameSink> = Box::new(GifSink::new(out, W, H, 12.0).unwrap());
            for f in &frames {
                sink.push(&ClipFrame::new(W, H, &f.rgb)).unwrap();
            }
            sink.finish().unwrap();
        })
    });
    let mut bytes = Vec::new();
    g.bench_function("srgb8_one_frame", |b| {
        b.iter(|| {
            bytes.clear();
            tnvs::colour::linear_to_srgb8_into(&frames[9].rgb, &mut bytes);
        })
    });
    g.bench_function("srgb8_one_frame_powf", |b| {
        b.iter(|| {
            frames[9]
                .rgb
                .iter()
                .map(|&v| tnvs::colour::linear_to_srgb8(v))
                .collect::<Vec<u8>>()
        })
    });
    let mut histogram = Histogram::new();
    g.bench_function("histogram_one_frame", |b| {
        b.iter(|| histogram.add(&srgb[9]))
    });
    let mut histogram = Histogram::new();
    srgb.iter().for_each(|f| histogram.add(f));
    g.bench_function("palette_from_histogram", |b| {
        b.iter(|| Palette::for_clip(&histogram))
    });
    let mut palette = Palette::for_clip(&histogram);
    let mut indices = Vec::new();
    g.bench_function("map_one_frame_dithered", |b| {
        b.iter(|| palette.dithered_indices_into(&srgb[9], W, &mut indices))
    });
    g.bench_function("lzw_one_frame", |b| {
        b.iter(|| {
            let mut f = gif::Frame {
                width: W as u16,
                height: H as u16,
                buffer: Cow::Borrowed(&indices),
                ..gif::Frame::default()
            };
            f.make_lzw_pre_encoded();
            f.buffer.len()
        })
    });
    g.finish();
}

criterion_group!(benches, gif);
criterion_main!(benches);
