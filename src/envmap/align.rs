//! The map lined up with the photo (issue "Real photos", item 3). A captured map comes in the
//! capture's own frame; the photo's background shows the same environment in the directions
//! it saw. So the rotation is the one under which the map, looked up along the photo's
//! background rays, best matches the photo: yaw first (every degree round), then a small pitch
//! and roll, refined to a tenth of a degree. The match is the correlation of log-luminance,
//! which no exposure changes. A best match that is poor means the map is not the photo's.

use super::photo::{PhotoSource, PhotoView};
use super::EnvMap;
use glam::{Mat3, Vec3};

/// A rotation of the map: the map turned so that the radiance from direction `d` is the
/// given map's from `matrix()·d`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Rotation {
    pub yaw_deg: f32,
    pub pitch_deg: f32,
    pub roll_deg: f32,
}

impl Rotation {
    pub(crate) fn matrix(&self) -> Mat3 {
        Mat3::from_rotation_y(self.yaw_deg.to_radians())
            * Mat3::from_rotation_x(self.pitch_deg.to_radians())
            * Mat3::from_rotation_z(self.roll_deg.to_radians())
    }

    #[cfg(test)]
    pub(crate) fn is_identity(&self) -> bool {
        self.yaw_deg == 0.0 && self.pitch_deg == 0.0 && self.roll_deg == 0.0
    }

    /// `env` turned by this rotation. A yaw alone is exact (a shift of the map's `u`);
    /// pitch or roll resample the finest level (bilinear) and remake the coarser ones.
    pub fn apply(&self, env: EnvMap) -> anyhow::Result<EnvMap> {
        if self.pitch_deg == 0.0 && self.roll_deg == 0.0 {
            // lookup(d) reads u + yaw_u: a yaw ψ of the map is a turn by −ψ of the direction.
            let yaw = env.yaw_u() * 360.0 - self.yaw_deg;
            return env.with_yaw(yaw);
        }
        let base = &env.levels[0];
        let (w, h) = (base.width, base.height);
        let m = self.matrix();
        // Catmull-Rom: the turned map is read bilinearly again by every frame, and a bilinear
        // resampling here would blur it a second time (`docs/photo_env.md`, "The map lined up").
        let texels = (0..w * h)
            .map(|k| {
                let (u, v) = EnvMap::dir_to_uv(m * direction(k % w, k / w, w, h));
                let c = base.sample_cubic(u + env.yaw_u(), v);
                [c[0], c[1], c[2], 0.0]
            })
            .collect();
        Ok(EnvMap::from_level(super::EnvLevel {
            width: w,
            height: h,
            texels,
        }))
    }
}

/// The direction of texel (x, y)'s centre in a `w × h` map (the inverse of
/// [`EnvMap::dir_to_uv`]).
pub(crate) fn direction(x: usize, y: usize, w: usize, h: usize) -> Vec3 {
    let (su, cu) = (std::f32::consts::TAU * (x as f32 + 0.5) / w as f32).sin_cos();
    let (sv, cv) = (std::f32::consts::PI * (y as f32 + 0.5) / h as f32).sin_cos();
    Vec3::new(su * sv, cv, -cu * sv)
}

/// What alignment found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Alignment {
    pub rotation: Rotation,
    /// Correlation of log-luminance at the rotation found (1: a perfect match).
    pub score: f64,
    /// … and with the map as given.
    pub as_given: f64,
    /// Background rays it was judged on.
    pub samples: usize,
}

/// At least this many background rays for an alignment, and this correlation for a match
/// (`docs/photo_env.md`, "The map lined up": the photo's own map turned scores 0.99 and more,
/// another map 0.56).
pub(crate) const MIN_SAMPLES: usize = 400;
pub const MIN_SCORE: f64 = 0.8;
/// Background rays compared, at most.
const MAX_SAMPLES: usize = 3000;
/// Pitch and roll searched, each way, degrees.
const TILT_RANGE_DEG: f32 = 10.0;
/// Rays of the coarse search, and peaks of it refined.
const COARSE_SAMPLES: usize = 600;
const PEAKS: usize = 3;

/// The background rays of the photo (directions, log-luminance), where the photo alone
/// supplies the environment (away from the object and the frame's edge).
fn background(source: &PhotoSource, photo: &PhotoView) -> Vec<(Vec3, f32)> {
    let cam = photo.camera;
    // Every other pixel each way is plenty for MAX_SAMPLES rays and a quarter of the cost.
    let all: Vec<(Vec3, f32)> = (0..cam.height)
        .step_by(2)
        .flat_map(|j| (0..cam.width).step_by(2).map(move |i| (i, j)))
        .map(|(i, j)| cam.to_world(cam.ray_cam(i, j)))
        .filter_map(|d| {
            let (w, c) = source.sample(d);
            (w >= 1.0).then(|| (d, luma(c)))
        })
        .collect();
    let step = (all.len() / MAX_SAMPLES).max(1);
    let picked: Vec<(Vec3, f32)> = all.into_iter().step_by(step).collect();
    let mean = picked.iter().map(|p| p.1 as f64).sum::<f64>() / picked.len().max(1) as f64;
    let eps = (1e-3 * mean).max(1e-9) as f32;
    picked
        .into_iter()
        .map(|(d, l)| (d, (l + eps).ln()))
        .collect()
}

fn luma(c: [f32; 3]) -> f32 {
    0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2]
}

/// Correlation of the photo's log-luminance with the map's along `rot`'s turned rays.
fn score(env: &EnvMap, level: usize, rays: &[(Vec3, f32)], rot: Rotation) -> f64 {
    let m = rot.matrix();
    let (mut sa, mut sb, mut saa, mut sbb, mut sab) = (0.0f64, 0.0, 0.0, 0.0, 0.0);
    let map: Vec<f64> = rays
        .iter()
        .map(|(d, _)| luma(env.lookup_fast(level, m * *d)) as f64)
        .collect();
    let eps = (1e-3 * map.iter().sum::<f64>() / rays.len().max(1) as f64).max(1e-12);
    for ((_, a), b) in rays.iter().zip(&map) {
        let b = (b + eps).ln();
        let a = *a as f64;
        (sa, sb, saa, sbb, sab) = (sa + a, sb + b, saa + a * a, sbb + b * b, sab + a * b);
    }
    let n = rays.len().max(1) as f64;
    let cov = sab / n - sa / n * sb / n;
    let va = (saa / n - (sa / n).powi(2)).max(0.0);
    let vb = (sbb / n - (sb / n).powi(2)).max(0.0);
    if va <= 1e-12 || vb <= 1e-12 {
        return 0.0;
    }
    cov / (va * vb).sqrt()
}

/// Coordinate descent on yaw, pitch and roll from `at`, in steps of 1° down to 0.1°.
fn refine(env: &EnvMap, level: usize, rays: &[(Vec3, f32)], mut at: Rotation) -> (Rotation, f64) {
    let mut now = score(env, level, rays, at);
    for step in [1.0f32, 0.5, 0.25, 0.1] {
        loop {
            let mut moved = false;
            for axis in 0..3 {
                for sign in [-1.0f32, 1.0] {
                    let mut c = at;
                    match axis {
                        0 => c.yaw_deg += sign * step,
                        1 => {
                            c.pitch_deg =
                                (c.pitch_deg + sign * step).clamp(-TILT_RANGE_DEG, TILT_RANGE_DEG)
                        }
                        _ => {
                            c.roll_deg =
                                (c.roll_deg + sign * step).clamp(-TILT_RANGE_DEG, TILT_RANGE_DEG)
                        }
                    }
                    let s = score(env, level, rays, c);
                    if s > now + 1e-6 {
                        (at, now, moved) = (c, s, true);
                    }
                }
            }
            if !moved {
                break;
            }
        }
    }
    (at, now)
}

/// Finds the rotation that lines `env` up with the photo's background; `None` when the photo
/// shows too little background (`MIN_SAMPLES` rays) to judge.
pub fn align(env: &EnvMap, photo: &PhotoView) -> Option<Alignment> {
    let source = PhotoSource::new(photo);
    let rays = background(&source, photo);
    if rays.len() < MIN_SAMPLES {
        return None;
    }
    let coarse = env.level_for_footprint(2f32.to_radians());
    let fine = env.level_for_footprint(photo.camera.pixel_footprint_rad());
    // Every yaw (2° apart) with pitch and roll on a grid, on a subsample of the rays at a
    // level of about 2° a texel: a yaw found with the tilt left out can be a wrong peak.
    let few: Vec<(Vec3, f32)> = rays
        .iter()
        .step_by((rays.len() / COARSE_SAMPLES).max(1))
        .copied()
        .collect();
    let cands: Vec<Rotation> = (0..180)
        .flat_map(|k| (-4..=4).flat_map(move |p| (-2..=2).map(move |r| (k, p, r))))
        .map(|(k, p, r)| Rotation {
            yaw_deg: 2.0 * k as f32,
            pitch_deg: 2.5 * p as f32,
            roll_deg: 5.0 * r as f32,
        })
        .collect();
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut grid: Vec<(f64, Rotation)> = std::thread::scope(|s| {
        let parts: Vec<_> = cands
            .chunks(cands.len().div_ceil(threads))
            .map(|part| {
                s.spawn(|| {
                    part.iter()
                        .map(|&c| (score(env, coarse, &few, c), c))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        parts
            .into_iter()
            .flat_map(|p| p.join().expect("an alignment worker panicked"))
            .collect()
    });
    grid.sort_by(|a, b| b.0.total_cmp(&a.0));
    // The best few peaks, each at least 6° of yaw from the others, refined on all the rays.
    let mut peaks: Vec<Rotation> = Vec::new();
    for (_, c) in &grid {
        let apart =
            |p: &Rotation| ((p.yaw_deg - c.yaw_deg + 540.0).rem_euclid(360.0) - 180.0).abs() >= 6.0;
        if peaks.iter().all(apart) {
            peaks.push(*c);
        }
        if peaks.len() == PEAKS {
            break;
        }
    }
    let (mut at, mut now) = (Rotation::default(), f64::NEG_INFINITY);
    for start in peaks {
        let (r, s) = refine(env, fine, &rays, start);
        if s > now {
            (at, now) = (r, s);
        }
    }
    at.yaw_deg = at.yaw_deg.rem_euclid(360.0);
    if at.yaw_deg > 180.0 {
        at.yaw_deg -= 360.0;
    }
    let as_given = score(env, fine, &rays, Rotation::default());
    Some(Alignment {
        rotation: at,
        score: now,
        as_given,
        samples: rays.len(),
    })
}

/// The pitch of `env` within ±`range_deg` that best matches the photo's background (the
/// alignment's correlation of log-luminance, the background rays taken once), by golden
/// section: `(pitch, match there, match as given)`; `None` when the photo shows too little
/// background. At the source view a camera tilted down by δ sees what the map pitched by −δ
/// shows, so this reads the photo camera's elevation where a glass's outline leaves it
/// uncertain (`tnvs::revolution::elevation`).
pub fn best_pitch(env: &EnvMap, photo: &PhotoView, range_deg: f32) -> Option<(f32, f64, f64)> {
    let rays = background(&PhotoSource::new(photo), photo);
    if rays.len() < MIN_SAMPLES {
        return None;
    }
    let fine = env.level_for_footprint(photo.camera.pixel_footprint_rad());
    let at = |pitch_deg: f32| {
        let r = Rotation {
            pitch_deg,
            ..Rotation::default()
        };
        score(env, fine, &rays, r)
    };
    // 14 steps shrink the bracket 800-fold: under 0.005° for ±1.5°.
    let (pitch, best) = crate::search::golden_max((-range_deg, range_deg), 14, at);
    Some((pitch, best, at(0.0)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::Camera;

    /// A map with structure in every direction (bands and blobs), a photo of its background
    /// with a small object, and the map turned by a known rotation: alignment finds it back
    /// within a degree, and the turned map then reads as the original.
    #[test]
    fn a_turned_map_is_found_back_within_a_degree() {
        let (w, h) = (256, 128);
        let rgb: Vec<f32> = (0..w * h)
            .flat_map(|k| {
                let d = direction(k % w, k / w, w, h);
                let v = 1.0
                    + 0.8 * (5.0 * d.x).sin() * (3.0 * d.y + 1.0).cos()
                    + 0.5 * (7.0 * d.z + 2.0 * d.y).sin()
                    + 0.4 * (13.0 * d.x + 11.0 * d.y).sin();
                [v.max(0.05), (0.9 * v).max(0.05), (1.1 * v).max(0.05)]
            })
            .collect();
        let env = EnvMap::from_rgb(w, h, &rgb).unwrap().0;
        let cam = Camera::orbit(0.0, 96, 72, 63.4).unwrap();
        let mask: Vec<f32> = (0..96 * 72)
            .map(|p| {
                if (p % 96usize).abs_diff(48) < 8 && (p / 96usize).abs_diff(36) < 12 {
                    1.0
                } else {
                    0.0
                }
            })
            .collect();
        let photo_rgb: Vec<f32> = (0..96 * 72)
            .flat_map(|p| {
                env.lookup(0, cam.to_world(cam.ray_cam(p % 96, p / 96)))
                    .map(|c| 2.0 * c)
            })
            .collect();
        let photo = PhotoView {
            rgb: &photo_rgb,
            mask: &mask,
            camera: &cam,
        };
        let truth = Rotation {
            yaw_deg: 37.0,
            pitch_deg: 5.0,
            roll_deg: 0.0,
        };
        // The given map is the photo's turned by the inverse: aligning it must undo that.
        let given = Rotation {
            yaw_deg: 0.0,
            pitch_deg: 0.0,
            roll_deg: 0.0,
        };
        let inverse = truth.matrix().transpose();
        let texels: Vec<f32> = (0..w * h)
            .flat_map(|k| env.lookup(0, inverse * direction(k % w, k / w, w, h)))
            .collect();
        let turned = EnvMap::from_rgb(w, h, &texels).unwrap().0;
        let found = align(&turned, &photo).expect("enough background");
        let r = found.rotation;
        assert!(found.score > 0.95, "{found:?}");
        assert!(
            (r.yaw_deg - 37.0).abs() < 1.0
                && (r.pitch_deg - 5.0).abs() < 1.0
                && r.roll_deg.abs() < 1.0,
            "{found:?}"
        );
        assert!(found.as_given < found.score - 0.1, "{found:?}");
        let aligned = r.apply(turned).unwrap();
        let d = cam.to_world(cam.ray_cam(10, 10));
        let (a, b) = (aligned.lookup(0, d), env.lookup(0, d));
        assert!(
            (0..3).all(|c| (a[c] - b[c]).abs() < 0.08 * b[c].max(0.1)),
            "{a:?} against {b:?}"
        );
        assert!(given.is_identity());
        // A yaw alone is the exact shift.
        let yawed = Rotation {
            yaw_deg: 30.0,
            ..Rotation::default()
        }
        .apply(env.clone())
        .unwrap();
        let m = Rotation {
            yaw_deg: 30.0,
            ..Rotation::default()
        }
        .matrix();
        let (a, b) = (yawed.lookup(0, d), env.lookup(0, m * d));
        assert!(
            (0..3).all(|c| (a[c] - b[c]).abs() < 1e-3),
            "yaw: {a:?} against {b:?}"
        );
    }
}
