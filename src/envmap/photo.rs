//! The photo as the environment where it saw it (issue "Real photos", item 1). Under the
//! distant-environment assumption each background pixel of the photo is the map's radiance
//! in that pixel's direction, and the photo shows it far more sharply than a captured map
//! does (a 512×256 map is about 23 times coarser per degree than a phone photo). So the map a
//! clip reads is rebuilt: in every direction the photo saw past the object, the photo's own
//! pixel (divided by the clip's exposure, which already matches the map to the photo), faded
//! over a few pixels towards the object and the frame's edge; elsewhere the given map. Every
//! reader — the frames' background, the rendering layer, the layers, the revolution model's
//! lookups, the networks' crop background — then sees it without knowing.
//!
//! The rebuilt map is as fine as the finest footprint the clip reads, up to `MAX_WIDTH`
//! texels around, never coarser than the given map.

use super::{EnvLevel, EnvMap};
use crate::camera::Camera;
use glam::Vec3;
use std::f32::consts::{PI, TAU};

/// The widest rebuilt map: 2048×1024 is 0.18° a texel, 1.3 pixels of a 480-wide photo at the
/// default field of view, and 33 MB.
pub(crate) const MAX_WIDTH: usize = 2048;
/// Pixels over which the photo fades out towards the object's mask and the frame's edge:
/// the mask's soft edge and a refracting rim are not the background.
const FADE_OBJECT_PX: f32 = 3.0;
const GAP_OBJECT_PX: f32 = 1.5;
const FADE_EDGE_PX: f32 = 2.0;
/// How far past the frame's edge the photo made whole reaches, as a share of the frame's width
/// and height each side: a turn of the orbit by a fifth of the field of view still finds it.
const MARGIN: f32 = 0.25;
/// The share of that margin over which the photo made whole fades into the map.
const FADE_WHOLE: f32 = 0.5;
/// Coverage above this is the object, not the background.
const OBJECT_COVERAGE: f32 = 0.004;

/// The photo, as the environment's source: its linear RGB (interleaved), its coverage and
/// its camera (the source view).
pub struct PhotoView<'a> {
    pub rgb: &'a [f32],
    pub mask: &'a [f32],
    pub camera: &'a Camera,
}

/// Where the photo can stand in for the map: each pixel's distance to the object, pixels;
/// and, where the photo also fills what the object hid, the photo made whole.
pub struct PhotoSource<'a> {
    photo: &'a PhotoView<'a>,
    distance: Vec<f32>,
    whole: Option<Whole>,
}

/// The photo made whole for [`PhotoSource::filling_hidden`]: on a canvas [`MARGIN`] wider and
/// taller each side than the frame, its background carried over the object and past the
/// frame's edge by pull-push.
struct Whole {
    rgb: Vec<f32>,
    width: usize,
    height: usize,
    /// The frame's top-left corner on the canvas, pixels.
    margin: (usize, usize),
}

impl<'a> PhotoSource<'a> {
    /// The photo where it saw past the object; the directions the object hid are left to the
    /// map.
    pub fn new(photo: &'a PhotoView<'a>) -> Self {
        let (w, h) = (photo.camera.width, photo.camera.height);
        PhotoSource {
            photo,
            distance: distance_to_object(photo.mask, w, h),
            whole: None,
        }
    }

    /// The photo where it saw past the object, and its background carried over the object and
    /// past the frame (each row's gap bridged, then pull-push: `src/envmap/fill.rs`) for the
    /// directions the object hid: for a map that is not the photo's room (or the default
    /// sky), whose view behind the object would be another place's.
    pub fn filling_hidden(photo: &'a PhotoView<'a>) -> Self {
        let mut source = Self::new(photo);
        let (w, h) = (photo.camera.width, photo.camera.height);
        let (mx, my) = (
            (w as f32 * MARGIN).ceil() as usize,
            (h as f32 * MARGIN).ceil() as usize,
        );
        let (cw, ch) = (w + 2 * mx, h + 2 * my);
        let (mut rgb, mut weight) = (vec![0.0f32; 3 * cw * ch], vec![0.0f32; cw * ch]);
        for j in 0..h {
            for i in 0..w {
                let (p, q) = (j * w + i, (j + my) * cw + i + mx);
                // Faded at the frame's edge as [`Self::sample`] fades it, so that the canvas
                // past the edge continues what the frame shows well inside it.
                let edge = (i.min(w - 1 - i).min(j).min(h - 1 - j)) as f32;
                weight[q] = object_fade(source.distance[p]) * (edge / FADE_EDGE_PX).clamp(0.0, 1.0);
                rgb[3 * q..3 * q + 3].copy_from_slice(&photo.rgb[3 * p..3 * p + 3]);
            }
        }
        if weight.iter().all(|&k| k <= 0.0) {
            // No background to carry over (a mask all but filling the frame): the map fills.
            return source;
        }
        source.whole = Some(Whole {
            rgb: super::fill::gaps(&rgb, &weight, cw, ch),
            width: cw,
            height: ch,
            margin: (mx, my),
        });
        source
    }

    /// Whether the photo fills what the object hid ([`Self::filling_hidden`], where the photo
    /// shows any background to fill it with).
    pub fn fills_hidden(&self) -> bool {
        self.whole.is_some()
    }

    /// How much the photo supplies in world direction `d` (0 to 1), and its radiance there.
    pub(crate) fn sample(&self, d: Vec3) -> (f32, [f32; 3]) {
        let cam = self.photo.camera;
        let Some((x, y)) = cam.project(cam.eye + d) else {
            return (0.0, [0.0; 3]);
        };
        if let Some(whole) = &self.whole {
            return whole.sample(x, y);
        }
        let (w, h) = (cam.width as f32, cam.height as f32);
        let edge = x.min(y).min(w - x).min(h - y);
        if edge <= 0.0 {
            return (0.0, [0.0; 3]);
        }
        // Bilinear between pixel centres, clamped at the frame's edge.
        let (fx, fy) = ((x - 0.5).clamp(0.0, w - 1.0), (y - 0.5).clamp(0.0, h - 1.0));
        let (i0, j0) = (fx as usize, fy as usize);
        let (i1, j1) = ((i0 + 1).min(cam.width - 1), (j0 + 1).min(cam.height - 1));
        let (ax, ay) = (fx - i0 as f32, fy - j0 as f32);
        let at = |i: usize, j: usize| j * cam.width + i;
        let corners = [
            (at(i0, j0), (1.0 - ax) * (1.0 - ay)),
            (at(i1, j0), ax * (1.0 - ay)),
            (at(i0, j1), (1.0 - ax) * ay),
            (at(i1, j1), ax * ay),
        ];
        let dist = corners
            .iter()
            .map(|&(p, wt)| wt * self.distance[p])
            .sum::<f32>();
        let weight = ((edge - 0.5) / FADE_EDGE_PX).clamp(0.0, 1.0) * object_fade(dist);
        if weight <= 0.0 {
            return (0.0, [0.0; 3]);
        }
        (
            weight,
            bicubic(self.photo.rgb, cam.width, cam.height, fx, fy),
        )
    }

    /// The share of `camera`'s pixels (every `step`-th each way) whose direction the photo
    /// supplies (weight over one half): how much of a frame's background is the photo's.
    pub fn share(&self, camera: &Camera, step: usize) -> f64 {
        let step = step.max(1);
        let (mut yes, mut all) = (0usize, 0usize);
        for j in (0..camera.height).step_by(step) {
            for i in (0..camera.width).step_by(step) {
                all += 1;
                yes += usize::from(self.sample(camera.to_world(camera.ray_cam(i, j))).0 > 0.5);
            }
        }
        yes as f64 / all.max(1) as f64
    }
}

/// An image (`rgb`, `width`×`height`) at continuous pixel position (`fx`, `fy`: pixel centres
/// at integers), Catmull-Rom: the rebuilt map is read bilinearly again by every frame, and two bilinear
/// passes would blur the photo's own sharpness away; negative lobes are clamped at 0.
fn bicubic(rgb: &[f32], width: usize, height: usize, fx: f32, fy: f32) -> [f32; 3] {
    let (w, h) = (width as i64, height as i64);
    let (i0, j0) = (fx.floor() as i64, fy.floor() as i64);
    let (tx, ty) = (fx - i0 as f32, fy - j0 as f32);
    let (wx, wy) = (super::catmull_rom(tx), super::catmull_rom(ty));
    let mut c = [0.0f32; 3];
    for (b, wyb) in wy.iter().enumerate() {
        let j = (j0 + b as i64 - 1).clamp(0, h - 1) as usize;
        for (a, wxa) in wx.iter().enumerate() {
            let i = (i0 + a as i64 - 1).clamp(0, w - 1) as usize;
            let p = 3 * (j * width + i);
            for (ch, v) in c.iter_mut().enumerate() {
                *v += wyb * wxa * rgb[p + ch];
            }
        }
    }
    c.map(|v| v.max(0.0))
}

impl Whole {
    /// How much the canvas supplies at the photo's pixel position (`x`, `y`), and its
    /// radiance: all of it on the canvas, fading to nothing over its outer [`FADE_WHOLE`].
    fn sample(&self, x: f32, y: f32) -> (f32, [f32; 3]) {
        let (x, y) = (x + self.margin.0 as f32, y + self.margin.1 as f32);
        let (w, h) = (self.width as f32, self.height as f32);
        let edge = x.min(y).min(w - x).min(h - y);
        if edge <= 0.0 {
            return (0.0, [0.0; 3]);
        }
        let fade = self.margin.0.min(self.margin.1) as f32 * FADE_WHOLE;
        let (fx, fy) = ((x - 0.5).clamp(0.0, w - 1.0), (y - 0.5).clamp(0.0, h - 1.0));
        (
            (edge / fade.max(1.0)).clamp(0.0, 1.0),
            bicubic(&self.rgb, self.width, self.height, fx, fy),
        )
    }
}

/// `env` rebuilt with the photo where the photo saw the environment, at least as fine as
/// `footprint_rad` (up to `MAX_WIDTH`); the photo's radiance divided by `exposure` (the
/// clip multiplies every lookup by it). Returns the map and how many texels the photo gave.
pub fn with_photo(
    env: &EnvMap,
    source: &PhotoSource,
    exposure: f32,
    footprint_rad: f32,
) -> (EnvMap, usize) {
    let base = &env.levels[0];
    let wanted = (TAU / footprint_rad.max(1e-6)).ceil() as usize;
    let width = wanted.min(MAX_WIDTH).max(base.width).next_multiple_of(2);
    let height = (width / 2).max(1);
    let inv = 1.0 / exposure.max(1e-30);
    // Texels the photo's frustum can reach: their direction within the frame's diagonal
    // half-angle of its axis (a cheap test before the projection).
    let cam = source.photo.camera;
    let forward = cam.to_world(Vec3::NEG_Z);
    let corner = match &source.whole {
        Some(w) => cam.to_world(cam.ray_cam_at(-(w.margin.0 as f32), -(w.margin.1 as f32))),
        None => cam.to_world(cam.ray_cam_at(0.0, 0.0)),
    };
    let reach = forward.dot(corner) - 1e-3;
    // Each column's (sin, cos) of 2πu, made once; rows split over the cores.
    let columns: Vec<(f32, f32)> = (0..width)
        .map(|x| (TAU * (x as f32 + 0.5) / width as f32).sin_cos())
        .collect();
    let row = |y: usize, out: &mut [[f32; 4]]| -> usize {
        let (sv, cv) = (PI * (y as f32 + 0.5) / height as f32).sin_cos();
        let mut n = 0;
        for (t, &(su, cu)) in out.iter_mut().zip(&columns) {
            // The inverse of `EnvMap::dir_to_uv`: u = atan2(d.x, −d.z)/2π, v = acos(d.y)/π.
            let d = Vec3::new(su * sv, cv, -cu * sv);
            let b = env.lookup_fast(0, d);
            let (wt, c) = if d.dot(forward) >= reach {
                source.sample(d)
            } else {
                (0.0, [0.0; 3])
            };
            n += usize::from(wt > 0.0);
            *t = [
                b[0] + wt * (c[0] * inv - b[0]),
                b[1] + wt * (c[1] * inv - b[1]),
                b[2] + wt * (c[2] * inv - b[2]),
                0.0,
            ];
        }
        n
    };
    let mut texels = vec![[0.0f32; 4]; width * height];
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(height);
    let rows_each = height.div_ceil(threads);
    let from_photo = std::thread::scope(|s| {
        let parts: Vec<_> = texels
            .chunks_mut(rows_each * width)
            .enumerate()
            .map(|(k, chunk)| {
                let row = &row;
                s.spawn(move || {
                    chunk
                        .chunks_mut(width)
                        .enumerate()
                        .map(|(r, out)| row(k * rows_each + r, out))
                        .sum::<usize>()
                })
            })
            .collect();
        parts
            .into_iter()
            .map(|p| p.join().expect("a photo-environment worker panicked"))
            .sum::<usize>()
    });
    (
        EnvMap::from_level(EnvLevel {
            width,
            height,
            texels,
        }),
        from_photo,
    )
}

/// How much of the photo's pixel `distance` pixels from the object is background (0 to 1).
fn object_fade(distance: f32) -> f32 {
    ((distance - GAP_OBJECT_PX) / FADE_OBJECT_PX).clamp(0.0, 1.0)
}

/// Each pixel's distance to the nearest object pixel (coverage over [`OBJECT_COVERAGE`]), in
/// pixels; the frame's edge is no object.
fn distance_to_object(mask: &[f32], w: usize, h: usize) -> Vec<f32> {
    crate::distance::distance_to(|k| mask[k] > OBJECT_COVERAGE, w, h, false)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 64×48 photo of a room of one colour (0.8, 0.4, 0.2) with a black box of an object in
    /// its middle, and a grey map (0.1) of 16×8.
    fn grey_room() -> (Camera, Vec<f32>, Vec<f32>, EnvMap) {
        let cam = Camera::orbit(0.0, 64, 48, 60.0).unwrap();
        let (w, h) = (64usize, 48usize);
        let inside = |p: usize| (p % w).abs_diff(32) < 6 && (p / w).abs_diff(24) < 8;
        let mask: Vec<f32> = (0..w * h).map(|p| f32::from(u8::from(inside(p)))).collect();
        let rgb: Vec<f32> = (0..w * h)
            .flat_map(|p| if inside(p) { [0.0; 3] } else { [0.8, 0.4, 0.2] })
            .collect();
        let env = EnvMap::from_rgb(16, 8, &vec![0.1; 16 * 8 * 3]).unwrap().0;
        (cam, mask, rgb, env)
    }

    /// A photo of a grey room with a dark object in the middle: the rebuilt map gives the
    /// photo's radiance (over the exposure) where the photo saw the background, the map's
    /// behind the object and outside the frame.
    #[test]
    fn the_photo_replaces_the_map_where_it_saw_the_background_only() {
        let (cam, mask, rgb, env) = grey_room();
        let photo = PhotoView {
            rgb: &rgb,
            mask: &mask,
            camera: &cam,
        };
        let source = PhotoSource::new(&photo);
        let (baked, n) = with_photo(&env, &source, 2.0, cam.pixel_footprint_rad());
        assert!(n > 0 && baked.levels[0].width >= 16);
        let dir = |i: f32, j: f32| cam.to_world(cam.ray_cam_at(i, j));
        let near = |a: [f32; 3], b: [f32; 3]| (0..3).all(|c| (a[c] - b[c]).abs() < 1e-3);
        assert!(
            near(baked.lookup(0, dir(8.0, 8.0)), [0.4, 0.2, 0.1]),
            "background: the photo over the exposure"
        );
        assert!(
            near(baked.lookup(0, dir(32.0, 24.0)), [0.1; 3]),
            "behind the object: the map"
        );
        assert!(
            near(baked.lookup(0, -dir(8.0, 8.0)), [0.1; 3]),
            "behind the camera: the map"
        );
        let share = source.share(&cam, 1);
        assert!(
            share > 0.7 && share < 0.95,
            "share of the source view from the photo: {share}"
        );
    }

    /// Made whole, the photo also supplies what the object hid (its surroundings) and a margin
    /// past the frame's edge; behind the camera it is still the map.
    #[test]
    fn made_whole_the_photo_fills_behind_the_object_and_past_the_frame() {
        let (cam, mask, rgb, env) = grey_room();
        let photo = PhotoView {
            rgb: &rgb,
            mask: &mask,
            camera: &cam,
        };
        let source = PhotoSource::filling_hidden(&photo);
        let (baked, _) = with_photo(&env, &source, 2.0, cam.pixel_footprint_rad());
        let dir = |i: f32, j: f32| cam.to_world(cam.ray_cam_at(i, j));
        let near = |a: [f32; 3], b: [f32; 3]| (0..3).all(|c| (a[c] - b[c]).abs() < 2e-3);
        for (what, d) in [
            ("the background", dir(8.0, 8.0)),
            ("behind the object", dir(32.0, 24.0)),
            ("past the frame's edge", dir(-4.0, 24.0)),
        ] {
            let got = baked.lookup(0, d);
            assert!(near(got, [0.4, 0.2, 0.1]), "{what}: {got:?}");
        }
        assert!(
            near(baked.lookup(0, -dir(8.0, 8.0)), [0.1; 3]),
            "behind the camera: the map"
        );
    }

    /// A photo with no background to carry over leaves what the object hid to the map.
    #[test]
    fn a_photo_without_background_fills_nothing() {
        let cam = Camera::orbit(0.0, 16, 12, 60.0).unwrap();
        let (rgb, mask) = (vec![0.5f32; 3 * 16 * 12], vec![1.0f32; 16 * 12]);
        let photo = PhotoView {
            rgb: &rgb,
            mask: &mask,
            camera: &cam,
        };
        assert!(!PhotoSource::filling_hidden(&photo).fills_hidden());
    }
}
