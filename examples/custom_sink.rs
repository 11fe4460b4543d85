//! Runs a clip through the library's pipeline into a frame sink of one's own: the pipeline
//! hands every rendered frame, in order, to a [`FrameSink`] (the trait the GIF, MP4 and PNG
//! encoders implement), which here counts the frames, prints each one's mean brightness and,
//! given a folder, writes it there as `NNN.png`. The clip is the CLI's default one: the photo
//! and its mask through the embedded networks (S1, S2) and the rendering layer, in the
//! procedural test sky, the exposure matched to the photo's background.
//!
//! ```text
//! cargo run --release --example custom_sink -- tests/fixtures/bottle.png tests/fixtures/bottle_mask.png [DIR]
//! ```

use anyhow::{ensure, Context, Result};
use std::path::{Path, PathBuf};
use tnvs::camera::{Elevation, DEFAULT_FOV_DEG};
use tnvs::crop::CropWindow;
use tnvs::encode::frame::{ClipFrame, FrameSink};
use tnvs::infer::Networks;
use tnvs::pipeline::{run_clip, Bounces, ClipConfig, FramePlan};
use tnvs::quantity::{FieldOfView, Ior, SamplesPerPixel};
use tnvs::render::ShadeParams;
use tnvs::scene::{auto_exposure, Scene};

/// Counts the frames; writes each as a PNG when it has a folder.
struct Counter {
    frames: usize,
    dir: Option<PathBuf>,
}

impl FrameSink for Counter {
    fn push(&mut self, frame: &ClipFrame<'_>) -> Result<()> {
        let mean = frame.rgb.iter().sum::<f32>() / frame.rgb.len() as f32;
        println!("frame {}: mean linear radiance {mean:.4}", self.frames);
        if let Some(dir) = &self.dir {
            let path = dir.join(format!("{:03}.png", self.frames));
            tnvs::encode::still::write_png_rgb(&path, frame.width, frame.height, frame.rgb)?;
        }
        self.frames += 1;
        Ok(())
    }

    fn finish(self: Box<Self>) -> Result<()> {
        println!("{} frames", self.frames);
        Ok(())
    }
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    ensure!(
        (2..=3).contains(&args.len()),
        "usage: custom_sink PHOTO MASK [DIR]"
    );
    let photo = tnvs::decode::decode_linear(Path::new(&args[0]))?;
    let mask = tnvs::decode::decode_linear(Path::new(&args[1]))?;
    let (w, h) = (photo.width, photo.height);
    ensure!(
        (mask.width, mask.height) == (w, h),
        "the mask is not the photo's size"
    );
    // Linear RGB of the photo; the mask's coverage as coded in its (8-bit) file.
    let rgb = photo.rgba.chunks_exact(4).flat_map(|p| [p[0], p[1], p[2]]);
    let cover = mask.rgba.chunks_exact(4);
    let cover: Vec<f32> = cover
        .map(|p| tnvs::colour::linear_to_srgb(p[0].clamp(0.0, 1.0)))
        .collect();
    let scene = Scene {
        width: w,
        height: h,
        rgb: rgb.collect(),
        window: CropWindow::from_mask(&cover, w, h, &args[1])?,
        mask: cover,
        elevation: Elevation::LEVEL,
    };
    let envs = vec![tnvs::envmap::procedural::test_sky(512, 256)];
    let (exposure, _) = auto_exposure(&scene, &envs[0], DEFAULT_FOV_DEG, &args[0], "the sky")?;
    let cfg = ClipConfig {
        // Nine views from −20° to 20°.
        frames: (0..9)
            .map(|k| FramePlan {
                angle: -20.0 + 5.0 * k as f32,
                ior: Ior::DEFAULT,
                env: 0,
            })
            .collect(),
        fov: FieldOfView::DEFAULT,
        params: ShadeParams::new(Ior::DEFAULT, exposure),
        width: w,
        height: h,
        threads: 0,
        bounces: Bounces::Two,
        spp: SamplesPerPixel::new(1)?,
        s2_step: None,
        revolution: None,
    };
    let dir = args.get(2).map(PathBuf::from);
    if let Some(dir) = &dir {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let nets = Networks::embedded()?;
    let sink = Box::new(Counter { frames: 0, dir });
    let timings = run_clip(&scene, &envs, &nets, &cfg, sink, &|_| {})?;
    println!("pipeline {:.2} s", timings.total.as_secs_f64());
    Ok(())
}
