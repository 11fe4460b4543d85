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
//! With [`Bounces::All`] the "s2" stage runs the appearance network instead of S1 and S2 (the
//! photo's own pixels, moved to each view: [`crop_background`], [`transfer`]), and the renderer
//! draws only the background under them.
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

/// What light a clip shows inside the object (`--bounces`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Bounces {
    /// The paper's rendering layer on S1 + S2's normals: two refractions and a reflection, in
    /// any environment.
    #[default]
    Two,
    /// The photo's own appearance at each view: *copy* (its object pixels over the view's
    /// background) plus the appearance network's residual; every bounce the photo holds, right
    /// when the environment is the one the photo was taken in (issue "beyond two bounces").
    All,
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
    pub bounces: Bounces,
}

/// Time spent in each stage, summed over frames.
#[derive(Debug, Clone, Default)]
pub struct Timings {
    pub s1: Duration,
    pub s2: Duration,
    /// The appearance network ([`Bounces::All`]), with the crop backgrounds it takes.
    pub appearance: Duration,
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

/// The environment behind every crop pixel (the scene's window, `SIZE`×`SIZE`, 3 planes, linear,
/// `exposure` applied) seen from the camera at orbit angle `angle`: the target background the
/// appearance network and *copy* take (the dataset's crop rays, `models/train/data.py`), read
/// at the mip level of a crop pixel's footprint.
pub fn crop_background(scene: &Scene, pivot: Vec3, angle: f32, fov: f32, env: &EnvMap, exposure: f32) -> Result<Vec<f32>> {
    let cam = Camera::orbit_about(pivot, angle, scene.width, scene.height, fov)?;
    let win = &scene.window;
    let s = win.scale(SIZE);
    let level = env.level_for_footprint(cam.pixel_footprint_rad() * s);
    let n = SIZE * SIZE;
    let mut out = vec![0.0; 3 * n];
    for j in 0..SIZE {
        for i in 0..SIZE {
            let (x, y) = (win.x0 + (i as f32 + 0.5) * s, win.y0 + (j as f32 + 0.5) * s);
            let c = env.lookup(level, cam.to_world(cam.ray_cam_at(x, y)));
            for (k, v) in c.into_iter().enumerate() {
                out[k * n + j * SIZE + i] = v * exposure;
            }
        }
    }
    Ok(out)
}

/// *Copy* at crop size: the photo's crop (`3·S·S`) where its mask is, `bg` elsewhere.
pub fn crop_copy(image: &[f32], mask: &[f32], bg: &[f32]) -> Vec<f32> {
    let n = SIZE * SIZE;
    (0..3 * n).map(|k| mask[k % n] * image[k] + (1.0 - mask[k % n]) * bg[k]).collect()
}

/// [`Bounces::All`] at output size: the photo's pixels (`photo`, interleaved RGB) over the
/// background already in `frame` by the photo's coverage, plus the appearance network's
/// `residual` (crop planes, bilinear) inside the window; clamped at 0. The source view passes
/// no residual: copy is the photo there.
fn transfer(frame: &mut Frame, photo: &[f32], mask: &[f32], residual: Option<&[f32]>, win: &CropWindow) {
    let (w, h) = (frame.width, frame.height);
    let n = SIZE * SIZE;
    for y in 0..h {
        for x in 0..w {
            let k = y * w + x;
            let m = mask[k];
            let at = residual.and_then(|r| Some((r, win.frame_to_crop(x, y, SIZE)?)));
            for c in 0..3 {
                let mut v = m * photo[3 * k + c] + (1.0 - m) * frame.rgb[3 * k + c];
                if let Some((r, (u, vv))) = at {
                    v += bilinear(&r[c * n..(c + 1) * n], SIZE, SIZE, u, vv);
                }
                frame.rgb[3 * k + c] = v.max(0.0);
            }
        }
    }
}

/// The scene's window and mask at the output size, and (`with_photo`) the photo there
/// (interleaved RGB, bilinear; empty otherwise).
fn output_geometry(scene: &Scene, cfg: &ClipConfig, with_photo: bool) -> (CropWindow, Vec<f32>, Vec<f32>) {
    let s = cfg.width as f32 / scene.width as f32;
    let w = &scene.window;
    // Scaled about the frame centres, so that angles (the field of view is horizontal) stay.
    let win = CropWindow {
        x0: (w.x0 - scene.width as f32 / 2.0) * s + cfg.width as f32 / 2.0,
        y0: (w.y0 - scene.height as f32 / 2.0) * s + cfg.height as f32 / 2.0,
        side: w.side * s,
    };
    let mut mask = vec![0.0; cfg.width * cfg.height];
    let planes: Vec<Vec<f32>> =
        if with_photo { (0..3).map(|c| scene.rgb.iter().skip(c).step_by(3).copied().collect()).collect() } else { Vec::new() };
    let mut photo = vec![0.0; if with_photo { 3 * cfg.width * cfg.height } else { 0 }];
    for y in 0..cfg.height {
        for x in 0..cfg.width {
            let sx = (x as f32 + 0.5 - cfg.width as f32 / 2.0) / s + scene.width as f32 / 2.0 - 0.5;
            let sy = (y as f32 + 0.5 - cfg.height as f32 / 2.0) / s + scene.height as f32 / 2.0 - 0.5;
            if sx >= -0.5 && sy >= -0.5 && sx <= scene.width as f32 - 0.5 && sy <= scene.height as f32 - 0.5 {
                let k = y * cfg.width + x;
                mask[k] = bilinear(&scene.mask, scene.width, scene.height, sx, sy);
                for (c, plane) in planes.iter().enumerate() {
                    photo[3 * k + c] = bilinear(plane, scene.width, scene.height, sx, sy);
                }
            }
        }
    }
    (win, mask, photo)
}

#[derive(Clone)]
struct CropFrame {
    plan: FramePlan,
    /// S2's (or at the source view S1's) normals and coverage; empty with [`Bounces::All`].
    normals: std::sync::Arc<Vec<f32>>,
    mask: std::sync::Arc<Vec<f32>>,
    source: bool,
    /// The appearance network's residual ([`Bounces::All`], not at the source view).
    residual: Option<std::sync::Arc<Vec<f32>>>,
}

/// The "s2" stage of a [`Bounces::All`] clip: per distinct angle the crop background, copy and
/// the appearance network's residual; the source view is the photo itself. Returns the time
/// spent (S1, S2: zero; appearance).
#[allow(clippy::too_many_arguments)]
fn appearance_stage(
    scene: &Scene,
    envs: &[EnvMap],
    nets: &Networks,
    cfg: &ClipConfig,
    pivot: Vec3,
    crop_image: &[f32],
    crop_mask: &[f32],
    crop_tx: &crossbeam_channel::Sender<CropFrame>,
) -> Result<(Duration, Duration, Duration)> {
    let mut spent = Duration::ZERO;
    let empty = std::sync::Arc::new(Vec::new());
    let mut last: Option<CropFrame> = None;
    for plan in &cfg.frames {
        let frame = match &last {
            Some(f) if f.plan.angle == plan.angle && f.plan.env == plan.env => CropFrame { plan: *plan, ..f.clone() },
            _ if plan.angle == 0.0 => CropFrame { plan: *plan, normals: empty.clone(), mask: empty.clone(), source: true, residual: None },
            _ => {
                let t = Instant::now();
                let bg = crop_background(scene, pivot, plan.angle, cfg.fov, &envs[plan.env], cfg.exposure)?;
                let copy = crop_copy(crop_image, crop_mask, &bg);
                let r = nets.appearance(&copy, &bg, crop_mask, plan.angle).with_context(|| format!("appearance network at {}°", plan.angle))?;
                spent += t.elapsed();
                CropFrame { plan: *plan, normals: empty.clone(), mask: empty.clone(), source: false, residual: Some(std::sync::Arc::new(r)) }
            }
        };
        last = Some(frame.clone());
        if crop_tx.send(frame).is_err() {
            break; // the renderer stopped; its error is the one to report
        }
    }
    Ok((Duration::ZERO, Duration::ZERO, spent))
}

/// Runs the clip: S1 once, S2 per distinct angle, the rendering layer per frame, every frame
/// into `sink` in order; `progress(k)` after frame k is encoded. `finish`es the sink on
/// success (an error drops it, which removes its temporary output).
pub fn run_clip(scene: &Scene, envs: &[EnvMap], nets: &Networks, cfg: &ClipConfig, mut sink: Box<dyn FrameSink>, progress: &(dyn Fn(usize) + Sync)) -> Result<Timings> {
    let t0 = Instant::now();
    let all = cfg.bounces == Bounces::All;
    let (win_out, mask_out, photo_out) = output_geometry(scene, cfg, all);
    let pivot = scene.pivot(cfg.fov)?;
    let (crop_image, crop_mask) = scene.crop();
    let mut timings = Timings::default();
    let (crop_tx, crop_rx) = bounded::<CropFrame>(2);
    let (frame_tx, frame_rx) = bounded::<Frame>(2);

    let result: Result<(Duration, Duration)> = std::thread::scope(|s| {
        let s2 = std::thread::Builder::new()
            .name("s2".into())
            .spawn_scoped(s, || -> Result<(Duration, Duration, Duration)> {
                if all {
                    return appearance_stage(scene, envs, nets, cfg, pivot, &crop_image, &crop_mask, &crop_tx);
                }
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
                        _ if plan.angle == 0.0 => CropFrame { plan: *plan, normals: n_src.clone(), mask: std::sync::Arc::new(crop_mask.clone()), source: true, residual: None },
                        _ => {
                            let t = Instant::now();
                            if features.is_none() {
                                features = Some(nets.s2_encode(&n_src, &crop_mask).context("S2 encoder")?);
                            }
                            let f = features.as_ref().ok_or_else(|| anyhow!("S2 features missing"))?;
                            let (n, m) = nets.s2_decode(f, plan.angle).with_context(|| format!("S2 decoder at {}°", plan.angle))?;
                            t_s2 += t.elapsed();
                            CropFrame { plan: *plan, normals: std::sync::Arc::new(n), mask: std::sync::Arc::new(m), source: false, residual: None }
                        }
                    };
                    last = Some(frame.clone());
                    if crop_tx.send(frame).is_err() {
                        break; // the renderer stopped; its error is the one to report
                    }
                }
                drop(crop_tx);
                Ok((t_s1, t_s2, Duration::ZERO))
            })
            .context("cannot start the S2 thread")?;
        let renderer = std::thread::Builder::new()
            .name("render".into())
            .spawn_scoped(s, || -> Result<Duration> {
                let mut spent = Duration::ZERO;
                for f in crop_rx.iter() {
                    let t = Instant::now();
                    // With every bounce from the photo the renderer draws only the background.
                    let normals = if all {
                        NormalMaps::background(cfg.width, cfg.height)
                    } else {
                        paste(&win_out, &f.normals, &f.mask, cfg.width, cfg.height, f.source.then_some(&mask_out[..]))
                    };
                    let camera = Camera::orbit_about(pivot, f.plan.angle, cfg.width, cfg.height, cfg.fov)?;
                    let env = &envs[f.plan.env];
                    let params = ShadeParams::new(f.plan.ior, cfg.exposure)?.with_tir(cfg.tir);
                    let mut frame = Frame::new(cfg.width, cfg.height);
                    render(&RenderInputs::new(&normals, &camera, env, params), &mut frame, cfg.threads)?;
                    if all {
                        transfer(&mut frame, &photo_out, &mask_out, f.residual.as_deref().map(|r| &r[..]), &win_out);
                    }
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
        let (t_s1, t_s2, t_app) = s2_res?;
        let t_render = render_res?;
        enc_result?;
        timings.first_frame = first.unwrap_or_default();
        timings.s1 = t_s1;
        timings.s2 = t_s2;
        timings.appearance = t_app;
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envmap::procedural::test_sky;

    /// A scene whose crop pixels are exactly frame pixels (window side = SIZE, integer origin).
    fn scene() -> Scene {
        let (width, height) = (200, 150);
        let mut mask = vec![0.0; width * height];
        for y in 40..100 {
            for x in 50..110 {
                mask[y * width + x] = 1.0;
            }
        }
        let rgb = (0..width * height * 3).map(|k| 0.1 + (k % 7) as f32 * 0.05).collect();
        Scene { width, height, rgb, mask, window: CropWindow { x0: 16.0, y0: 7.0, side: SIZE as f32 } }
    }

    /// The appearance network's background is the renderer's background at the same pixels:
    /// same rays, same orbit, same mip level, same exposure, planes in the contract's order.
    #[test]
    fn crop_background_is_the_rendered_background_at_the_crop_pixels() {
        let sc = scene();
        let env = test_sky(512, 256);
        let pivot = sc.pivot(50.0).unwrap();
        for angle in [0.0, 6.0, -9.0] {
            let bg = crop_background(&sc, pivot, angle, 50.0, &env, 1.7).unwrap();
            let camera = Camera::orbit_about(pivot, angle, sc.width, sc.height, 50.0).unwrap();
            let normals = NormalMaps::background(sc.width, sc.height);
            let mut frame = Frame::new(sc.width, sc.height);
            render(&RenderInputs::new(&normals, &camera, &env, ShadeParams::new(1.5, 1.7).unwrap()), &mut frame, 1).unwrap();
            let mut worst = 0.0f32;
            for j in 0..SIZE {
                for i in 0..SIZE {
                    let k = (j + 7) * sc.width + i + 16;
                    for c in 0..3 {
                        worst = worst.max((bg[c * SIZE * SIZE + j * SIZE + i] - frame.rgb[3 * k + c]).abs());
                    }
                }
            }
            assert!(worst <= 1e-4, "{angle}°: crop background differs from the rendered one by {worst}");
        }
    }

    /// Copy is the photo on the mask and the background off it; `transfer` without a residual
    /// puts the photo over the frame by coverage, and adds a residual only inside the window.
    #[test]
    fn copy_and_transfer_blend_by_the_mask() {
        let n = SIZE * SIZE;
        let image: Vec<f32> = (0..3 * n).map(|k| (k % 5) as f32).collect();
        let bg = vec![9.0; 3 * n];
        let mut mask = vec![0.0; n];
        mask[3] = 1.0;
        mask[4] = 0.25;
        let c = crop_copy(&image, &mask, &bg);
        assert_eq!((c[3], c[n + 3], c[0]), (image[3], image[n + 3], 9.0));
        assert!((c[4] - (0.25 * image[4] + 0.75 * 9.0)).abs() < 1e-6);

        let (w, h) = (300, 200);
        let win = CropWindow { x0: 100.0, y0: 50.0, side: 64.0 };
        let photo = vec![2.0; 3 * w * h];
        let mut cov = vec![0.0; w * h];
        cov[60 * w + 120] = 1.0;
        let mut frame = Frame::new(w, h);
        frame.rgb.iter_mut().for_each(|v| *v = 5.0);
        let mut plain = frame.clone();
        transfer(&mut plain, &photo, &cov, None, &win);
        assert_eq!(plain.rgb[3 * (60 * w + 120)], 2.0);
        assert_eq!(plain.rgb[3 * (60 * w + 121)], 5.0);
        let residual = vec![-10.0; 3 * n];
        transfer(&mut frame, &photo, &cov, Some(&residual), &win);
        assert_eq!(frame.rgb[3 * (60 * w + 121)], 0.0, "inside the window: residual added, clamped at 0");
        assert_eq!(frame.rgb[3 * (10 * w + 10)], 5.0, "outside the window: untouched");
    }
}
