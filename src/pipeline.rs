//! The clip pipeline (DESIGN §3): S1 once, then per frame S2 → tiled render → encode, each
//! stage on its own named thread, joined by bounded channels so that memory does not grow with
//! the number of frames and frames leave in order.
//!
//! ```text
//!  caller: decode, crop ──▶ "s2": S1 once, S2 encoder once, decoder per angle
//!                               │ bounded(2): crop normals + coverage per frame
//!                               ▼
//!                           "render": paste into the frame, rendering layer (tiles, threads)
//!                               │ bounded(2): linear RGB frames
//!                               ▼
//!  caller thread: encode (the sink: GIF, MP4, sequence, stdout)
//! ```
//!
//! A stage that fails returns its error and drops its channel ends; the stages beside it then
//! see a closed channel and stop. [`run_clip`] joins them all and reports the first *real*
//! error (a closed channel is a consequence, not a cause).

use crate::camera::{Camera, ORBIT_RADIUS};
use crate::crop::{bilinear, CropWindow};
use crate::encode::clip::{ClipFrame, FrameSink};
use crate::envmap::EnvMap;
use crate::infer::{Networks, SIZE};
use crate::normals::NormalMaps;
use crate::render::{render, Frame, RenderInputs, ShadeParams, TirShading};
use anyhow::{anyhow, Context, Result};
use crossbeam_channel::bounded;
use glam::Vec3;
use std::time::{Duration, Instant};

/// The photo the clip is made from, at its own size.
#[derive(Debug, Clone)]
pub struct Scene {
    pub width: usize,
    pub height: usize,
    /// Linear RGB, interleaved.
    pub rgb: Vec<f32>,
    /// Coverage in [0, 1].
    pub mask: Vec<f32>,
    pub window: CropWindow,
}

/// What one output frame shows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FramePlan {
    /// Orbit angle from the photo's view, degrees.
    pub angle: f32,
    pub ior: f32,
    /// Index into the clip's environment maps.
    pub env: usize,
}

/// Everything but the scene, the networks and the maps.
#[derive(Debug, Clone)]
pub struct ClipConfig {
    pub frames: Vec<FramePlan>,
    pub fov: f32,
    /// Linear factor on the rendered radiance (see [`auto_exposure`]).
    pub exposure: f32,
    pub tir: TirShading,
    /// Output size (the scene is scaled about its centre to it, keeping the field of view).
    pub width: usize,
    pub height: usize,
    /// Threads for the rendering layer (0 = all cores).
    pub threads: usize,
}

/// Time spent in each stage, summed over frames.
#[derive(Debug, Clone, Default)]
pub struct Timings {
    pub s1: Duration,
    pub s2: Duration,
    pub render: Duration,
    pub encode: Duration,
    /// From the start of [`run_clip`] to the first frame handed to the encoder.
    pub first_frame: Duration,
    pub total: Duration,
}

impl Scene {
    /// The crop the networks see: image (3 planes) and mask, `SIZE`×`SIZE`.
    pub fn crop(&self) -> (Vec<f32>, Vec<f32>) {
        let (w, h) = (self.width, self.height);
        let mut image = Vec::with_capacity(3 * SIZE * SIZE);
        for c in 0..3 {
            let plane: Vec<f32> = self.rgb.iter().skip(c).step_by(3).copied().collect();
            image.extend(self.window.sample(&plane, w, h, SIZE, None));
        }
        (image, self.window.sample(&self.mask, w, h, SIZE, Some(0.0)))
    }

    /// The point the orbit turns about: on the ray through the crop's centre, at the orbit
    /// radius (where the training scenes have their object), in the source camera's world.
    pub fn pivot(&self, fov: f32) -> Result<Vec3> {
        let cam = Camera::orbit(0.0, self.width, self.height, fov)?;
        let (cx, cy) = self.window.centre();
        Ok(cam.eye + ORBIT_RADIUS * cam.to_world(cam.ray_cam_at(cx, cy)))
    }
}

/// Linear exposure that makes the environment's background, seen through the photo's camera,
/// as bright on average as the photo's own background (pixels off the mask).
pub fn auto_exposure(scene: &Scene, env: &EnvMap, fov: f32) -> Result<f32> {
    let cam = Camera::orbit(0.0, scene.width, scene.height, fov)?;
    let level = env.level_for_footprint(cam.pixel_footprint_rad());
    let lum = |p: [f32; 3]| 0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2];
    let (mut photo, mut map, mut n) = (0.0f64, 0.0f64, 0usize);
    // Every 4th pixel each way is plenty for a mean.
    for j in (0..scene.height).step_by(4) {
        for i in (0..scene.width).step_by(4) {
            let k = j * scene.width + i;
            if scene.mask[k] < 0.5 {
                photo += lum([scene.rgb[3 * k], scene.rgb[3 * k + 1], scene.rgb[3 * k + 2]]) as f64;
                map += lum(env.lookup(level, cam.to_world(cam.ray_cam(i, j)))) as f64;
                n += 1;
            }
        }
    }
    if n == 0 || map <= 0.0 || photo <= 0.0 {
        return Ok(1.0);
    }
    Ok((photo / map) as f32)
}

/// Normal maps at the output size from the networks' crop: bilinear inside the window
/// (normals renormalised), background elsewhere. `source_mask` (at output size) replaces the
/// predicted coverage for the source view, which the photo's mask gives exactly.
fn paste(win: &CropWindow, crop_normals: &[f32], crop_mask: &[f32], width: usize, height: usize, source_mask: Option<&[f32]>) -> NormalMaps {
    let mut maps = NormalMaps::background(width, height);
    let plane = |c: usize| &crop_normals[c * SIZE * SIZE..(c + 1) * SIZE * SIZE];
    for y in 0..height {
        for x in 0..width {
            let Some((u, v)) = win.frame_to_crop(x, y, SIZE) else { continue };
            let p = bilinear(crop_mask, SIZE, SIZE, u, v);
            // The network's coverage is a probability; a steep ramp keeps one-pixel soft edges.
            let cov = source_mask.map_or_else(|| ((p - 0.3) / 0.4).clamp(0.0, 1.0), |m| m[y * width + x]);
            if cov <= 0.0 {
                continue;
            }
            let s = |c| bilinear(plane(c), SIZE, SIZE, u, v);
            let n1 = Vec3::new(s(0), s(1), s(2)).normalize_or_zero();
            let n2 = Vec3::new(s(3), s(4), s(5)).normalize_or_zero();
            maps.set(x, y, n1, n2, cov);
        }
    }
    maps
}

/// The networks' crop normals pasted into the photo's frame (for `tnvs normals`).
pub fn paste_normals(scene: &Scene, crop_normals: &[f32], crop_mask: &[f32], source: bool) -> NormalMaps {
    paste(&scene.window, crop_normals, crop_mask, scene.width, scene.height, source.then_some(&scene.mask[..]))
}

/// The scene's window and mask at the output size.
fn output_geometry(scene: &Scene, cfg: &ClipConfig) -> (CropWindow, Vec<f32>) {
    let s = cfg.width as f32 / scene.width as f32;
    let w = &scene.window;
    // Scaled about the frame centres, so that angles (the field of view is horizontal) stay.
    let win = CropWindow {
        x0: (w.x0 - scene.width as f32 / 2.0) * s + cfg.width as f32 / 2.0,
        y0: (w.y0 - scene.height as f32 / 2.0) * s + cfg.height as f32 / 2.0,
        side: w.side * s,
    };
    let mut mask = vec![0.0; cfg.width * cfg.height];
    for y in 0..cfg.height {
        for x in 0..cfg.width {
            let sx = (x as f32 + 0.5 - cfg.width as f32 / 2.0) / s + scene.width as f32 / 2.0 - 0.5;
            let sy = (y as f32 + 0.5 - cfg.height as f32 / 2.0) / s + scene.height as f32 / 2.0 - 0.5;
            if sx >= -0.5 && sy >= -0.5 && sx <= scene.width as f32 - 0.5 && sy <= scene.height as f32 - 0.5 {
                mask[y * cfg.width + x] = bilinear(&scene.mask, scene.width, scene.height, sx, sy);
            }
        }
    }
    (win, mask)
}

#[derive(Clone)]
struct CropFrame {
    plan: FramePlan,
    normals: std::sync::Arc<Vec<f32>>,
    mask: std::sync::Arc<Vec<f32>>,
    source: bool,
}

/// Runs the clip: S1 once, S2 per distinct angle, the rendering layer per frame, every frame
/// into `sink` in order; `progress(k)` after frame k is encoded. `finish`es the sink on
/// success (an error drops it, which removes its temporary output).
pub fn run_clip(scene: &Scene, envs: &[EnvMap], nets: &Networks, cfg: &ClipConfig, mut sink: Box<dyn FrameSink>, progress: &(dyn Fn(usize) + Sync)) -> Result<Timings> {
    let t0 = Instant::now();
    let (win_out, mask_out) = output_geometry(scene, cfg);
    let pivot = scene.pivot(cfg.fov)?;
    let (crop_image, crop_mask) = scene.crop();
    let mut timings = Timings::default();
    let (crop_tx, crop_rx) = bounded::<CropFrame>(2);
    let (frame_tx, frame_rx) = bounded::<Frame>(2);

    let result: Result<(Duration, Duration)> = std::thread::scope(|s| {
        let s2 = std::thread::Builder::new()
            .name("s2".into())
            .spawn_scoped(s, || -> Result<(Duration, Duration)> {
                let t = Instant::now();
                let n_src = std::sync::Arc::new(nets.s1(&crop_image, &crop_mask).context("S1")?);
                let t_s1 = t.elapsed();
                let mut t_s2 = Duration::ZERO;
                let mut features = None;
                let mut last: Option<CropFrame> = None;
                for plan in &cfg.frames {
                    let frame = match &last {
                        // An IoR sweep or a relighting sequence repeats the angle: reuse its normals.
                        Some(f) if f.plan.angle == plan.angle => CropFrame { plan: *plan, ..f.clone() },
                        // The source view needs no S2: S1's normals and the photo's mask.
                        _ if plan.angle == 0.0 => CropFrame { plan: *plan, normals: n_src.clone(), mask: std::sync::Arc::new(crop_mask.clone()), source: true },
                        _ => {
                            let t = Instant::now();
                            if features.is_none() {
                                features = Some(nets.s2_encode(&n_src, &crop_mask).context("S2 encoder")?);
                            }
                            let f = features.as_ref().ok_or_else(|| anyhow!("S2 features missing"))?;
                            let (n, m) = nets.s2_decode(f, plan.angle).with_context(|| format!("S2 decoder at {}°", plan.angle))?;
                            t_s2 += t.elapsed();
                            CropFrame { plan: *plan, normals: std::sync::Arc::new(n), mask: std::sync::Arc::new(m), source: false }
                        }
                    };
                    last = Some(frame.clone());
                    if crop_tx.send(frame).is_err() {
                        break; // the renderer stopped; its error is the one to report
                    }
                }
                drop(crop_tx);
                Ok((t_s1, t_s2))
            })
            .context("cannot start the S2 thread")?;
        let renderer = std::thread::Builder::new()
            .name("render".into())
            .spawn_scoped(s, || -> Result<Duration> {
                let mut spent = Duration::ZERO;
                for f in crop_rx.iter() {
                    let t = Instant::now();
                    let normals = paste(&win_out, &f.normals, &f.mask, cfg.width, cfg.height, f.source.then_some(&mask_out[..]));
                    let camera = Camera::orbit_about(pivot, f.plan.angle, cfg.width, cfg.height, cfg.fov)?;
                    let env = &envs[f.plan.env];
                    let params = ShadeParams::new(f.plan.ior, cfg.exposure)?.with_tir(cfg.tir);
                    let mut frame = Frame::new(cfg.width, cfg.height);
                    render(&RenderInputs::new(&normals, &camera, env, params), &mut frame, cfg.threads)?;
                    spent += t.elapsed();
                    if frame_tx.send(frame).is_err() {
                        break;
                    }
                }
                drop(frame_tx);
                Ok(spent)
            })
            .context("cannot start the render thread")?;
        // Encode on this thread.
        let mut encode = Duration::ZERO;
        let mut enc_result = Ok(());
        let mut first = None;
        for (k, frame) in frame_rx.iter().enumerate() {
            first.get_or_insert_with(|| t0.elapsed());
            let t = Instant::now();
            let clip_frame = ClipFrame::from(&frame);
            if let Err(e) = sink.push(&clip_frame) {
                enc_result = Err(e);
                break;
            }
            encode += t.elapsed();
            progress(k);
        }
        drop(frame_rx);
        let s2_res = s2.join().map_err(|_| anyhow!("the S2 thread panicked"))?;
        let render_res = renderer.join().map_err(|_| anyhow!("the render thread panicked"))?;
        // The first real error: the stage that failed, not the ones that saw a closed channel.
        let (t_s1, t_s2) = s2_res?;
        let t_render = render_res?;
        enc_result?;
        timings.first_frame = first.unwrap_or_default();
        timings.s1 = t_s1;
        timings.s2 = t_s2;
        Ok((t_render, encode))
    });
    let (t_render, t_encode) = result?;
    let t = Instant::now();
    sink.finish()?;
    timings.render = t_render;
    timings.encode = t_encode + t.elapsed();
    timings.total = t0.elapsed();
    Ok(timings)
}
