//! A procedural test environment: sky gradient, bright horizon band, ground, an azimuthal
//! checker (so refraction and reflection are visible and seams show) and a small sun of
//! radiance 40. Deterministic; used by tests, benches and the golden set, never by users.

use super::EnvMap;
use glam::Vec3;
use std::f32::consts::{PI, TAU};

/// The sun's direction.
fn sun() -> Vec3 {
    Vec3::new(0.5, 0.6, 0.62).normalize()
}

/// Radiance of the test sky along unit world direction `d`, with the sun's direction computed
/// once by the caller (a map of the sky calls this per texel).
fn radiance(d: Vec3, sun: Vec3) -> [f32; 3] {
    let (u, v) = EnvMap::dir_to_uv(d);
    let elev = 0.5 * PI - v * PI; // +π/2 up, −π/2 down
    let checker = (((u * 16.0).floor() as i32 + (v * 8.0).floor() as i32) & 1) as f32;
    let mut c = if elev > 0.0 {
        let t = elev / (0.5 * PI);
        [0.35 + 0.25 * (1.0 - t), 0.55 + 0.15 * (1.0 - t), 0.95]
    } else {
        [0.30, 0.22, 0.15]
    };
    let tint = 0.6 + 0.4 * checker;
    // A warm band at the horizon varying with azimuth.
    let band = 1.5 * (-(elev * 12.0).powi(2)).exp();
    for (k, ch) in c.iter_mut().enumerate() {
        *ch *= tint;
        *ch += band * (0.6 + 0.4 * (TAU * u + k as f32).cos());
    }
    if d.normalize().dot(sun) > 0.995 {
        c = [40.0, 36.0, 30.0];
    }
    c
}

/// The test sky as interleaved RGB at `width × height`, sampled at texel centres. The map is
/// made at every run of `tnvs` without `--env`, so what depends only on the row or only on
/// the column is computed once for it (the same values: 13 → 8 ms for 512×256).
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) fn test_sky_rgb(width: usize, height: usize) -> Vec<f32> {
    let mut rgb = Vec::with_capacity(width * height * 3);
    let sun = sun();
    let columns: Vec<(f32, f32)> = (0..width)
        .map(|x| {
            let phi = (x as f32 + 0.5) / width as f32 * TAU;
            (phi.sin(), phi.cos())
        })
        .collect();
    for y in 0..height {
        let v = (y as f32 + 0.5) / height as f32;
        let (st, ct) = ((v * PI).sin(), (v * PI).cos());
        for &(sp, cp) in &columns {
            // Inverse of dir_to_uv: u = atan2(x, −z)/2π, v = acos(y)/π.
            let d = Vec3::new(st * sp, ct, -st * cp);
            rgb.extend_from_slice(&radiance(d, sun));
        }
    }
    rgb
}

/// The test sky as an [`EnvMap`].
pub fn test_sky(width: usize, height: usize) -> EnvMap {
    EnvMap::from_rgb(width, height, &test_sky_rgb(width, height))
        .expect("valid size")
        .0
}
