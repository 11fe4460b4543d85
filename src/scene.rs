//! The clip's scene and the pure per-pixel functions the pipeline's stages apply to it: the
//! photo and its crop window ([`Scene`]), the exposure that matches an environment to the
//! photo ([`auto_exposure`]), the networks' crop normals pasted into an output frame
//! (`paste`), and for `--bounces all` the crop background, *copy* and the transfer of the
//! photo's pixels to a view (`crop_background`, `crop_copy`, `transfer`). No threads and
//! no I/O here: `src/pipeline/` owns the stages that call these.

use crate::camera::{Camera, Elevation, ORBIT_RADIUS};
use crate::crop::{bilinear, bilinear_at, CropWindow, Tap};
use crate::envmap::EnvMap;
use crate::infer::SIZE;
use crate::normals::NormalMaps;
use crate::quantity::Exposure;
use crate::render::Frame;
use anyhow::{bail, Result};
use glam::Vec3;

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
    /// How far above the object's centre the photo's camera sits (given, estimated from the
    /// revolution model's fit, or level).
    pub elevation: Elevation,
}

impl Scene {
    /// The photo's camera: the source view at the photo's size.
    pub fn camera(&self, fov: f32) -> crate::Result<Camera> {
        Camera::on_orbit(0.0, self.elevation, self.width, self.height, fov)
    }

    /// The orbit's camera at `angle` about `pivot`, `width × height`, at the photo's elevation.
    pub(crate) fn view(
        &self,
        pivot: Vec3,
        angle: f32,
        width: usize,
        height: usize,
        fov: f32,
    ) -> crate::Result<Camera> {
        Camera::orbit_about(pivot, angle, self.elevation, width, height, fov)
    }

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

    /// The finest footprint (radians per pixel) at which a clip of `width × height` reads the
    /// environment: its frames, the photo's own view (the exposure), and the networks' crop
    /// (`--bounces all`'s background, finer than a photo pixel when the window is smaller
    /// than the crop). Mip levels finer than this are never read.
    pub fn finest_footprint(&self, width: usize, height: usize, fov: f32) -> Result<f32> {
        let out = Camera::orbit(0.0, width, height, fov)?.pixel_footprint_rad();
        let photo = Camera::orbit(0.0, self.width, self.height, fov)?.pixel_footprint_rad();
        Ok(out.min(photo).min(photo * self.window.scale(SIZE)))
    }

    /// The point the orbit turns about: on the ray through the crop's centre, at the orbit
    /// radius (where the training scenes have their object), in the source camera's world.
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn pivot(&self, fov: f32) -> Result<Vec3> {
        let cam = self.camera(fov)?;
        let (cx, cy) = self.window.centre();
        Ok(cam.eye + ORBIT_RADIUS * cam.to_world(cam.ray_cam_at(cx, cy)))
    }
}

/// Replaces the photo values no later step can use: NaN and negative (−Inf included) with 0,
/// +Inf with the largest finite value of its channel (interleaved RGB). Returns how many.
pub fn sanitise_photo(rgb: &mut [f32]) -> usize {
    let mut max_finite = [0.0f32; 3];
    for p in rgb.chunks_exact(3) {
        for c in 0..3 {
            if p[c].is_finite() && p[c] > max_finite[c] {
                max_finite[c] = p[c];
            }
        }
    }
    let mut replaced = 0;
    for p in rgb.chunks_exact_mut(3) {
        for c in 0..3 {
            let v = p[c];
            if !(v.is_finite() && v >= 0.0) {
                p[c] = if v == f32::INFINITY {
                    max_finite[c]
                } else {
                    0.0
                };
                replaced += 1;
            }
        }
    }
    replaced
}

/// Linear exposure that makes the environment's background, seen through the photo's camera,
/// as bright on average as the photo's own background (pixels off the mask). `photo` and
/// `env_name` name the two files in messages: the value is computed, so a value that cannot
/// be used is blamed on the input that makes it, never on a given exposure (the CLI's
/// `--exposure`, which it names).
///
/// - no background pixel (the mask covers the photo): 1, nothing to match;
/// - a black photo background (a studio shot on black): 1, with `Some(note)` to print;
/// - an environment black where the camera sees it, or a ratio outside `(0, Exposure::MAX]`:
///   an error that asks for an exposure.
pub fn auto_exposure(
    scene: &Scene,
    env: &EnvMap,
    fov: f32,
    photo: &str,
    env_name: &str,
) -> Result<(Exposure, Option<String>)> {
    let cam = scene.camera(fov)?;
    let level = env.level_for_footprint(cam.pixel_footprint_rad());
    let lum = |p: [f32; 3]| 0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2];
    let (mut photo_sum, mut map_sum, mut n) = (0.0f64, 0.0f64, 0usize);
    // Every 4th pixel each way is plenty for a mean.
    for j in (0..scene.height).step_by(4) {
        for i in (0..scene.width).step_by(4) {
            let k = j * scene.width + i;
            if scene.mask[k] < 0.5 {
                photo_sum +=
                    lum([scene.rgb[3 * k], scene.rgb[3 * k + 1], scene.rgb[3 * k + 2]]) as f64;
                map_sum += lum(env.lookup(level, cam.to_world(cam.ray_cam(i, j)))) as f64;
                n += 1;
            }
        }
    }
    if n == 0 {
        return Ok((Exposure::ONE, None));
    }
    // Both inputs are sanitised when read (finite, non-negative), so the sums are too.
    if photo_sum <= 0.0 {
        let note = format!(
            "{photo}: the background around the object is black, so the environment is shown at its own brightness (exposure 1); give an exposure to choose another"
        );
        return Ok((Exposure::ONE, Some(note)));
    }
    if map_sum <= 0.0 {
        bail!("{env_name}: the environment map is black everywhere the photo's background is seen, so no exposure can match the photo; expected a map with light there, or give an exposure");
    }
    let exposure = (photo_sum / map_sum) as f32;
    let Ok(exposure) = Exposure::new(exposure) else {
        bail!(
            "{env_name}: matching its brightness to the photo's background ({photo}) needs an exposure of {exposure:e}, outside (0, {:e}]; \
             expected a map within a million times the photo's brightness, or give an exposure",
            Exposure::MAX
        );
    };
    Ok((exposure, None))
}

/// Normal maps at the output size from the networks' crop: bilinear inside the window
/// (normals renormalised), background elsewhere. `source_mask` (at output size) replaces the
/// predicted coverage for the source view, which the photo's mask gives exactly.
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) fn paste(
    win: &CropWindow,
    crop_normals: &[f32],
    crop_mask: &[f32],
    width: usize,
    height: usize,
    source_mask: Option<&[f32]>,
) -> NormalMaps {
    let mut maps = NormalMaps::background(width, height);
    let plane = |c: usize| &crop_normals[c * SIZE * SIZE..(c + 1) * SIZE * SIZE];
    // Every frame of a clip pastes once, so the taps are computed per column and per row
    // (the axes are independent) and shared by the seven planes.
    let columns: Vec<(usize, Tap)> = (0..width)
        .filter_map(|x| Some((x, Tap::new(win.crop_coord(x, win.x0, SIZE)?, SIZE))))
        .collect();
    for y in 0..height {
        let Some(v) = win.crop_coord(y, win.y0, SIZE) else {
            continue;
        };
        let ty = Tap::new(v, SIZE);
        for &(x, tx) in &columns {
            let p = bilinear_at(crop_mask, SIZE, tx, ty);
            // The network's coverage is a probability; a steep ramp keeps one-pixel soft edges.
            let cov =
                source_mask.map_or_else(|| ((p - 0.3) / 0.4).clamp(0.0, 1.0), |m| m[y * width + x]);
            if cov <= 0.0 {
                continue;
            }
            let s = |c| bilinear_at(plane(c), SIZE, tx, ty);
            let n1 = Vec3::new(s(0), s(1), s(2)).normalize_or_zero();
            let n2 = Vec3::new(s(3), s(4), s(5)).normalize_or_zero();
            maps.set(x, y, n1, n2, cov);
        }
    }
    maps
}

/// The networks' crop normals pasted into the photo's frame (for `tnvs normals`).
pub fn paste_normals(
    scene: &Scene,
    crop_normals: &[f32],
    crop_mask: &[f32],
    source: bool,
) -> NormalMaps {
    paste(
        &scene.window,
        crop_normals,
        crop_mask,
        scene.width,
        scene.height,
        source.then_some(&scene.mask[..]),
    )
}

/// The environment behind every crop pixel (the scene's window, `SIZE`×`SIZE`, 3 planes, linear,
/// `exposure` applied) seen from the camera at orbit angle `angle`: the target background the
/// appearance network and *copy* take (the dataset's crop rays, `models/train/data.py`), read
/// at the mip level of a crop pixel's footprint.
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) fn crop_background(
    scene: &Scene,
    pivot: Vec3,
    angle: f32,
    fov: f32,
    env: &EnvMap,
    exposure: f32,
) -> Result<Vec<f32>> {
    let cam = scene.view(pivot, angle, scene.width, scene.height, fov)?;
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
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) fn crop_copy(image: &[f32], mask: &[f32], bg: &[f32]) -> Vec<f32> {
    let n = SIZE * SIZE;
    (0..3 * n)
        .map(|k| mask[k % n] * image[k] + (1.0 - mask[k % n]) * bg[k])
        .collect()
}

/// [`crate::pipeline::Bounces::All`] at output size: the photo's pixels (`photo`, interleaved RGB) over the
/// background already in `frame` by the photo's coverage, plus the appearance network's
/// `residual` (crop planes, bilinear) inside the window; clamped at 0. The source view passes
/// no residual: copy is the photo there.
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) fn transfer(
    frame: &mut Frame,
    photo: &[f32],
    mask: &[f32],
    residual: Option<&[f32]>,
    win: &CropWindow,
) {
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
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) fn output_geometry(
    scene: &Scene,
    width: usize,
    height: usize,
    with_photo: bool,
) -> (CropWindow, Vec<f32>, Vec<f32>) {
    let s = width as f32 / scene.width as f32;
    let w = &scene.window;
    // Scaled about the frame centres, so that angles (the field of view is horizontal) stay.
    let win = CropWindow {
        x0: (w.x0 - scene.width as f32 / 2.0) * s + width as f32 / 2.0,
        y0: (w.y0 - scene.height as f32 / 2.0) * s + height as f32 / 2.0,
        side: w.side * s,
    };
    let mut mask = vec![0.0; width * height];
    let planes: Vec<Vec<f32>> = if with_photo {
        (0..3)
            .map(|c| scene.rgb.iter().skip(c).step_by(3).copied().collect())
            .collect()
    } else {
        Vec::new()
    };
    let mut photo = vec![0.0; if with_photo { 3 * width * height } else { 0 }];
    for y in 0..height {
        for x in 0..width {
            let sx = (x as f32 + 0.5 - width as f32 / 2.0) / s + scene.width as f32 / 2.0 - 0.5;
            let sy = (y as f32 + 0.5 - height as f32 / 2.0) / s + scene.height as f32 / 2.0 - 0.5;
            if sx >= -0.5
                && sy >= -0.5
                && sx <= scene.width as f32 - 0.5
                && sy <= scene.height as f32 - 0.5
            {
                let k = y * width + x;
                mask[k] = bilinear(&scene.mask, scene.width, scene.height, sx, sy);
                for (c, plane) in planes.iter().enumerate() {
                    photo[3 * k + c] = bilinear(plane, scene.width, scene.height, sx, sy);
                }
            }
        }
    }
    (win, mask, photo)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envmap::procedural::test_sky;
    use crate::quantity::{Exposure, Ior};
    use crate::render::{render, RenderInputs, ShadeParams};

    /// A scene whose crop pixels are exactly frame pixels (window side = SIZE, integer origin).
    fn scene() -> Scene {
        let (width, height) = (200, 150);
        let mut mask = vec![0.0; width * height];
        for y in 40..100 {
            for x in 50..110 {
                mask[y * width + x] = 1.0;
            }
        }
        let rgb = (0..width * height * 3)
            .map(|k| 0.1 + (k % 7) as f32 * 0.05)
            .collect();
        Scene {
            width,
            height,
            rgb,
            mask,
            window: CropWindow {
                x0: 16.0,
                y0: 7.0,
                side: SIZE as f32,
            },
            elevation: Elevation::LEVEL,
        }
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
            let camera = sc.view(pivot, angle, sc.width, sc.height, 50.0).unwrap();
            let normals = NormalMaps::background(sc.width, sc.height);
            let mut frame = Frame::new(sc.width, sc.height);
            render(
                &RenderInputs::new(
                    &normals,
                    &camera,
                    &env,
                    ShadeParams::new(Ior::new(1.5).unwrap(), Exposure::new(1.7).unwrap()),
                ),
                &mut frame,
                1,
            )
            .unwrap();
            let mut worst = 0.0f32;
            for j in 0..SIZE {
                for i in 0..SIZE {
                    let k = (j + 7) * sc.width + i + 16;
                    for c in 0..3 {
                        worst = worst
                            .max((bg[c * SIZE * SIZE + j * SIZE + i] - frame.rgb[3 * k + c]).abs());
                    }
                }
            }
            assert!(
                worst <= 1e-4,
                "{angle}°: crop background differs from the rendered one by {worst}"
            );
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
        let win = CropWindow {
            x0: 100.0,
            y0: 50.0,
            side: 64.0,
        };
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
        assert_eq!(
            frame.rgb[3 * (60 * w + 121)],
            0.0,
            "inside the window: residual added, clamped at 0"
        );
        assert_eq!(
            frame.rgb[3 * (10 * w + 10)],
            5.0,
            "outside the window: untouched"
        );
    }
}
