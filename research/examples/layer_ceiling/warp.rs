//! The photo warped along the refraction flow (`--warp`, issue "Networks that predict the
//! layers": beating copy): in the photo's own environment a pixel of a new view shows the
//! environment along the direction its path leaves the object, and the photo already shows the
//! environment along the directions the source view's paths leave it. So a new view's object
//! pixel can take the colour of the photo's pixel whose exit direction is the one it needs —
//! colours from the photo, as copy's, moved by what the layers say about the light, instead of
//! read from the map through layers whose absolute directions are far off.
//!
//! Exit directions come from the tracer itself, unchanged: a shape traced in a map whose
//! radiance along world direction d is ½ + ½d, beside the same shape traced in a white map,
//! gives each pixel Σwᵢ(½ + ½dᵢ) and Σwᵢ over its paths, so the weighted mean direction is
//! 2C − W (Fresnel splits and the pixel's samples averaged, as its colour is).

use anyhow::Result;
use glam::Vec3;
use tnvs::envmap::EnvMap;

/// Texels of the direction map across (0.35° each: finer than a 256-wide view's pixel).
const CODED_WIDTH: usize = 1024;

/// The map whose radiance along world direction d is ½ + ½d (the inverse of
/// `EnvMap::dir_to_uv` at each texel's centre), and a white one.
pub fn direction_maps() -> Result<(EnvMap, EnvMap)> {
    let (w, h) = (CODED_WIDTH, CODED_WIDTH / 2);
    let mut rgb = Vec::with_capacity(w * h * 3);
    for y in 0..h {
        let theta = (y as f32 + 0.5) / h as f32 * std::f32::consts::PI;
        for x in 0..w {
            let phi = (x as f32 + 0.5) / w as f32 * std::f32::consts::TAU;
            let d = Vec3::new(
                theta.sin() * phi.sin(),
                theta.cos(),
                -theta.sin() * phi.cos(),
            );
            rgb.extend([0.5 + 0.5 * d.x, 0.5 + 0.5 * d.y, 0.5 + 0.5 * d.z]);
        }
    }
    let (coded, _) = EnvMap::from_rgb(w, h, &rgb)?;
    let (white, _) = EnvMap::from_rgb(8, 4, &[1.0; 8 * 4 * 3])?;
    Ok((coded, white))
}

/// Each pixel's mean exit direction (unit; zero where no path carried weight) from its render
/// in the direction map (`coded`) and in the white one (`white`), interleaved RGB.
pub fn exit_directions(coded: &[f32], white: &[f32]) -> Vec<Vec3> {
    coded
        .chunks_exact(3)
        .zip(white.chunks_exact(3))
        .map(|(c, w)| {
            let d = Vec3::new(2.0 * c[0] - w[0], 2.0 * c[1] - w[1], 2.0 * c[2] - w[2]);
            if w[0] > 1e-3 && d.length_squared() > 1e-12 {
                d.normalize()
            } else {
                Vec3::ZERO
            }
        })
        .collect()
}

/// What a warp needs of the source view and of the new one.
pub struct Views<'a> {
    pub width: usize,
    pub height: usize,
    /// The photo (interleaved RGB), its coverage and its pixels' exit directions.
    pub photo: &'a [f32],
    pub photo_mask: &'a [f32],
    pub source_dirs: &'a [Vec3],
    /// The new view's exit directions and coverage by the shape that made them.
    pub dirs: &'a [Vec3],
    pub cover: &'a [f32],
    /// The new view's background (interleaved RGB).
    pub background: &'a [f32],
}

/// A warped view and the share of its covered pixels that found a photo pixel.
pub struct Warped {
    pub rgb: Vec<f32>,
    pub matched: f64,
}

/// Search half-width around the pixel itself (pixels): a 9° orbit moves a 256-wide view's
/// refracted background by a few tens of pixels at most.
const RADIUS: i64 = 24;
/// The nearest photo direction must be this close (degrees), else the direction is one the
/// photo does not show and the pixel keeps `fallback`.
const TOLERANCE_DEG: f32 = 2.0;
/// Degrees of direction an extra pixel of displacement costs: among photo pixels that show
/// nearly the same direction (a smooth stretch of the map), the nearest wins.
const PIXEL_COST_DEG: f32 = 0.02;

/// Every covered pixel of the new view takes the photo pixel (within [`RADIUS`], on the
/// photo's object) whose exit direction is nearest its own, moved `alpha` of the way from the
/// pixel to it (1: the match itself; 0: copy's own pixel); an uncovered one, or one with no
/// photo direction within [`TOLERANCE_DEG`], takes `fallback` (a render of the same view).
pub fn warp(v: &Views, fallback: &[f32], alpha: f32) -> Warped {
    let (w, h) = (v.width as i64, v.height as i64);
    let cos_tol = TOLERANCE_DEG.to_radians().cos();
    let mut rgb = fallback.to_vec();
    let (mut covered, mut matched) = (0usize, 0usize);
    for p in 0..v.width * v.height {
        let c = v.cover[p];
        let d = v.dirs[p];
        if c < 0.5 || d == Vec3::ZERO {
            continue;
        }
        covered += 1;
        let (x, y) = (p as i64 % w, p as i64 / w);
        let mut best: Option<(f32, i64, i64)> = None;
        for j in (y - RADIUS).max(0)..(y + RADIUS + 1).min(h) {
            for i in (x - RADIUS).max(0)..(x + RADIUS + 1).min(w) {
                let q = (j * w + i) as usize;
                if v.photo_mask[q] < 0.5 {
                    continue;
                }
                let cos = v.source_dirs[q].dot(d);
                if cos < cos_tol {
                    continue;
                }
                let cost = cos.min(1.0).acos().to_degrees()
                    + PIXEL_COST_DEG * (((i - x).pow(2) + (j - y).pow(2)) as f32).sqrt();
                if best.is_none_or(|b| cost < b.0) {
                    best = Some((cost, i, j));
                }
            }
        }
        let Some((_, i, j)) = best else { continue };
        matched += 1;
        let (qx, qy) = refine(v, i, j, d);
        let (u, t) = (
            x as f32 + alpha * (qx - x as f32),
            y as f32 + alpha * (qy - y as f32),
        );
        let colour = bilinear(v.photo, v.width, v.height, u, t);
        for ch in 0..3 {
            rgb[3 * p + ch] = c * colour[ch] + (1.0 - c) * v.background[3 * p + ch];
        }
    }
    Warped {
        rgb,
        matched: matched as f64 / covered.max(1) as f64,
    }
}

/// The match (i, j) moved to sub-pixel accuracy: the photo's exit directions linearised about
/// it by central differences (where its four neighbours are on the object), the offset that
/// brings them nearest `d` (least squares, at most a pixel each way).
fn refine(v: &Views, i: i64, j: i64, d: Vec3) -> (f32, f32) {
    let (w, h) = (v.width as i64, v.height as i64);
    let at = |x: i64, y: i64| {
        (x >= 0 && y >= 0 && x < w && y < h && v.photo_mask[(y * w + x) as usize] >= 0.5)
            .then(|| v.source_dirs[(y * w + x) as usize])
    };
    let (Some(c), Some(l), Some(r), Some(u), Some(b)) = (
        at(i, j),
        at(i - 1, j),
        at(i + 1, j),
        at(i, j - 1),
        at(i, j + 1),
    ) else {
        return (i as f32, j as f32);
    };
    let (jx, jy) = ((r - l) * 0.5, (b - u) * 0.5);
    let e = d - c;
    let (a11, a12, a22) = (jx.dot(jx), jx.dot(jy), jy.dot(jy));
    let det = a11 * a22 - a12 * a12;
    if det.abs() < 1e-12 {
        return (i as f32, j as f32);
    }
    let (b1, b2) = (jx.dot(e), jy.dot(e));
    let dx = ((a22 * b1 - a12 * b2) / det).clamp(-1.0, 1.0);
    let dy = ((a11 * b2 - a12 * b1) / det).clamp(-1.0, 1.0);
    (i as f32 + dx, j as f32 + dy)
}

/// Interleaved RGB sampled bilinearly at pixel coordinates (x, y) (pixel centres at integers),
/// clamped to the image.
fn bilinear(rgb: &[f32], w: usize, h: usize, x: f32, y: f32) -> [f32; 3] {
    let (x, y) = (x.clamp(0.0, (w - 1) as f32), y.clamp(0.0, (h - 1) as f32));
    let (x0, y0) = (x.floor() as usize, y.floor() as usize);
    let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
    let (fx, fy) = (x - x0 as f32, y - y0 as f32);
    let px = |x: usize, y: usize, ch: usize| rgb[3 * (y * w + x) + ch];
    std::array::from_fn(|ch| {
        (1.0 - fy) * ((1.0 - fx) * px(x0, y0, ch) + fx * px(x1, y0, ch))
            + fy * ((1.0 - fx) * px(x0, y1, ch) + fx * px(x1, y1, ch))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_direction_map_reads_back_its_direction() {
        let (coded, white) = direction_maps().unwrap();
        for d in [
            Vec3::new(0.3, 0.5, -0.8),
            Vec3::new(-0.9, -0.1, 0.2),
            Vec3::new(0.0, 0.99, 0.1),
        ] {
            let d = d.normalize();
            let (c, w) = (coded.lookup(0, d), white.lookup(0, d));
            let got = exit_directions(&c, &w)[0];
            assert!(
                got.angle_between(d).to_degrees() < 0.5,
                "{d} read back as {got}"
            );
        }
    }
}
