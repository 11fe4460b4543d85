//! The photo camera's elevation from the glass's own outline (issue "Real photos", item 2).
//!
//! A glass's rim and base are circles; seen from a camera above or below them they are
//! ellipses, as round as the camera is steep over their plane. The walls' outline does not
//! decide the elevation: `super::profile::fit_profile` fits a profile to it from any camera
//! height. The ellipses do: the profile fitted from the wrong height puts its rim and base
//! ellipses' arcs a few pixels off the mask's top and bottom. So each candidate elevation is
//! the profile fitted from there ([`super::Silhouette::find`] and the locally smoothed
//! profile, no render), scored by how far its outline's top and bottom, column by column,
//! lie from the mask's (`cap_error_px`); a coarse scan, then golden-section refinement.

use super::profile::{fit_profile, Binning, Smoothing};
use super::silhouette::{Refusal, Silhouette};
use super::solid::Profile;
use crate::camera::{Camera, Elevation};

/// The coarse scan, degrees: people photograph glassware from a little below to well above.
const SCAN_FROM_DEG: f32 = -15.0;
const SCAN_TO_DEG: f32 = 40.0;
const SCAN_STEP_DEG: f32 = 5.0;
/// The fine scan within one coarse step of the coarse best; a parabola fitted by least
/// squares through its points within [`PARABOLA_HALF_WIDTH_DEG`] of the best gives the
/// estimate (the score moves in small jumps as the fitted profile's samples change bins, so no
/// single point is the minimum to trust).
const FINE_STEP_DEG: f32 = 1.0;
const PARABOLA_HALF_WIDTH_DEG: f32 = 3.0;
/// A column's top or bottom edge further than this from the mask's (or missing) counts this
/// much: one grossly wrong column must not outweigh the rest.
const MAX_EDGE_PX: f32 = 6.0;
/// The estimate is taken only where it fits the outline's top and bottom this much better
/// than the level camera does (pixels, mean per column): a glass whose ellipses say little
/// (a rim at eye height and no base seen) keeps the level orbit.
pub(crate) const MIN_GAIN_PX: f64 = 0.05;

/// What [`estimate`] found.
#[derive(Debug, Clone, Copy)]
pub struct Estimate {
    pub elevation: Elevation,
    /// Mean distance of the fitted outline's top and bottom from the mask's there, pixels.
    pub cap_error_px: f64,
    /// The same with the level camera.
    pub level_cap_error_px: f64,
}

impl Estimate {
    /// Whether the ellipses decide the elevation: fitted clearly better than level.
    pub fn decided(&self) -> bool {
        self.cap_error_px + MIN_GAIN_PX <= self.level_cap_error_px
    }
}

/// Estimates the elevation of the camera that saw `mask` (`width × height` coverage, `fov`
/// horizontal) as an upright solid of revolution's silhouette, on `threads` threads (0: every
/// core); `Err` where the mask is none.
pub fn estimate(
    mask: &[f32],
    width: usize,
    height: usize,
    fov: f32,
    threads: usize,
) -> Result<Estimate, Refusal> {
    let camera_at = |deg: f32| {
        let e = Elevation::new(deg).expect("the scan stays within the range");
        Camera::on_orbit(0.0, e, width, height, fov)
            .expect("a size and a field of view checked by the caller")
    };
    // The rows and the mirror plane are the mask's, whatever the elevation: found once.
    let found = Silhouette::find(mask, &camera_at(0.0))?;
    let score = |deg: f32| -> Result<f64, Refusal> {
        let camera = camera_at(deg);
        let s = found.seen_from(mask, &camera)?;
        let profile = fit_profile(&s, &camera, Smoothing::Local, Binning::Means);
        Ok(cap_error_px(&profile, mask, &camera))
    };
    let level = score(0.0)?;
    let scan = |from: f32, to: f32, step: f32| -> Result<Vec<(f32, f64)>, Refusal> {
        let n = ((to - from) / step).round() as usize;
        let degrees: Vec<f32> = (0..=n).map(|k| from + k as f32 * step).collect();
        // Each elevation is a whole profile fit: worth a thread from two on.
        super::par_map_from(&degrees, threads, 2, |&deg| {
            Ok((deg, if deg == 0.0 { level } else { score(deg)? }))
        })
        .into_iter()
        .collect()
    };
    let best_of = |v: &[(f32, f64)]| {
        *v.iter()
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .expect("scanned")
    };
    let coarse = best_of(&scan(SCAN_FROM_DEG, SCAN_TO_DEG, SCAN_STEP_DEG)?);
    let limit = crate::camera::MAX_ELEVATION_DEG;
    let fine = scan(
        (coarse.0 - SCAN_STEP_DEG).max(-limit),
        (coarse.0 + SCAN_STEP_DEG).min(limit),
        FINE_STEP_DEG,
    )?;
    let best = best_of(&fine);
    let near: Vec<(f32, f64)> = fine
        .iter()
        .copied()
        .filter(|p| (p.0 - best.0).abs() <= PARABOLA_HALF_WIDTH_DEG)
        .collect();
    let (lo, hi) = (near[0].0, near[near.len() - 1].0);
    let deg = parabola_vertex(&near)
        .filter(|v| (lo..=hi).contains(v))
        .unwrap_or(best.0);
    let at = score(deg)?;
    // The parabola smooths the score's small jumps; where it lands somewhere clearly worse
    // than the best point scanned, the point is taken.
    let (deg, at) = if at <= best.1 + 0.05 { (deg, at) } else { best };
    Ok(Estimate {
        elevation: Elevation::new(deg).expect("within the scan"),
        cap_error_px: at,
        level_cap_error_px: level,
    })
}

/// The vertex of the least-squares parabola through `points` (x, y), where it opens upwards.
fn parabola_vertex(points: &[(f32, f64)]) -> Option<f32> {
    // Normal equations of y = a + b·t + c·t² with t centred on the points' mean.
    let n = points.len() as f64;
    let mean = points.iter().map(|p| p.0 as f64).sum::<f64>() / n;
    let mut m = [[0.0f64; 3]; 3];
    let mut r = [0.0f64; 3];
    for &(x, y) in points {
        let t = x as f64 - mean;
        let basis = [1.0, t, t * t];
        for i in 0..3 {
            for j in 0..3 {
                m[i][j] += basis[i] * basis[j];
            }
            r[i] += basis[i] * y;
        }
    }
    let det = |m: &[[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(&m);
    if d.abs() < 1e-12 {
        return None;
    }
    // Cramer's rule for b and c.
    let solve = |k: usize| {
        let mut mk = m;
        for i in 0..3 {
            mk[i][k] = r[i];
        }
        det(&mk) / d
    };
    let (b, c) = (solve(1), solve(2));
    (c > 1e-9).then(|| (mean - b / (2.0 * c)) as f32)
}

/// Rounds of [`cap_error_px`]'s search for a disc's height and radius.
const MAX_ROUNDS: usize = 40;

/// How far from the mask's (pixels, mean per column) the rim's ellipse is at the outline's top
/// and the base's at its bottom, seen by `camera`, over the columns where they are the outline
/// (`disc_columns`): each disc's height and radius fitted to the mask there, from the
/// profile's, so that what is left is the ellipses' *shape*, which the elevation decides (the
/// profile's own rim and base move in small jumps from one elevation to the next). The mask's
/// edge in a column is where its coverage crosses ½, sub-pixel.
pub(crate) fn cap_error_px(profile: &Profile, mask: &[f32], camera: &Camera) -> f64 {
    let (w, h) = (camera.width, camera.height);
    let n = profile.y.len();
    let pixel = crate::camera::ORBIT_RADIUS * camera.pixel_footprint_rad();
    let (mut sum, mut count) = (0.0f64, 0usize);
    for (k, top) in [(n - 1, true), (0, false)] {
        let edges: Vec<(f32, f32)> = disc_columns(profile, camera, k, w)
            .filter_map(|i| {
                let col: Vec<f32> = (0..h).map(|j| mask[j * w + i]).collect();
                let e = if top {
                    top_edge(&col)
                } else {
                    bottom_edge(&col)
                };
                e.map(|e| (i as f32 + 0.5, e))
            })
            .collect();
        if edges.is_empty() {
            continue;
        }
        let error = |y: f32, r: f32| -> f64 {
            let ring = Ring::new(camera, profile.axis, y, r);
            edges
                .iter()
                .map(|&(x, e)| {
                    ring.edge(x, top)
                        .map_or(MAX_EDGE_PX, |m| (m - e).abs().min(MAX_EDGE_PX))
                        as f64
                })
                .sum::<f64>()
                / edges.len() as f64
        };
        // Pattern search from the profile's disc: a step that helps doubles, one that does not
        // halves, from two pixels down to a hundredth of one (a bounded number of rounds: an
        // elevation far off is not worth a precise fit).
        let (mut y, mut r) = (profile.y[k], profile.r[k]);
        let mut best = error(y, r);
        let mut step = 2.0 * pixel;
        for _ in 0..MAX_ROUNDS {
            if step < 0.01 * pixel {
                break;
            }
            let mut moved = false;
            for (dy, dr) in [(step, 0.0), (-step, 0.0), (0.0, step), (0.0, -step)] {
                let (ty, tr) = (y + dy, (r + dr).max(pixel));
                let e = error(ty, tr);
                if e < best {
                    (y, r, best, moved) = (ty, tr, e, true);
                }
            }
            step *= if moved { 2.0 } else { 0.5 };
        }
        sum += best * edges.len() as f64;
        count += edges.len();
    }
    if count == 0 {
        MAX_EDGE_PX as f64
    } else {
        sum / count as f64
    }
}

/// A horizontal circle (a rim or a base) as the camera sees it: its ellipse as a closed
/// polyline in pixels.
struct Ring(Vec<(f32, f32)>);

impl Ring {
    const POINTS: usize = 128;

    fn new(camera: &Camera, axis: glam::Vec2, y: f32, r: f32) -> Self {
        Ring(
            (0..Self::POINTS)
                .filter_map(|a| {
                    let t = a as f32 * std::f32::consts::TAU / Self::POINTS as f32;
                    camera.project(glam::Vec3::new(
                        axis.x + r * t.cos(),
                        y,
                        axis.y + r * t.sin(),
                    ))
                })
                .collect(),
        )
    }

    /// The ellipse's topmost (`top`) or bottommost crossing of column `x`, in rows.
    fn edge(&self, x: f32, top: bool) -> Option<f32> {
        let n = self.0.len();
        let mut out: Option<f32> = None;
        for k in 0..n {
            let (a, b) = (self.0[k], self.0[(k + 1) % n]);
            if (a.0 - x) * (b.0 - x) > 0.0 || a.0 == b.0 {
                continue;
            }
            let v = a.1 + (b.1 - a.1) * (x - a.0) / (b.0 - a.0);
            out = Some(match out {
                None => v,
                Some(o) if top => o.min(v),
                Some(o) => o.max(v),
            });
        }
        out
    }
}

/// The columns over which the disc at `profile`'s sample `k` (the rim or the base) is the
/// outline's top or bottom: its ellipse's image span, less a sixth at each end, where the
/// ellipse is steep and meets the walls.
fn disc_columns(profile: &Profile, camera: &Camera, k: usize, w: usize) -> std::ops::Range<usize> {
    let (y, r) = (profile.y[k], profile.r[k]);
    let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
    for a in 0..64 {
        let t = a as f32 * std::f32::consts::TAU / 64.0;
        let p = glam::Vec3::new(
            profile.axis.x + r * t.cos(),
            y,
            profile.axis.y + r * t.sin(),
        );
        if let Some((u, _)) = camera.project(p) {
            (lo, hi) = (lo.min(u), hi.max(u));
        }
    }
    if hi <= lo {
        return 0..0;
    }
    let cut = (hi - lo) / 6.0;
    let (a, b) = ((lo + cut).ceil().max(0.0), (hi - cut).floor().min(w as f32));
    a as usize..(b as usize).max(a as usize)
}

/// Where a column's coverage first rises through ½, in pixels from the top (row `j` spans
/// `[j, j + 1)`; linear between pixel centres).
fn top_edge(col: &[f32]) -> Option<f32> {
    let j = col.iter().position(|&m| m >= 0.5)?;
    if j == 0 {
        return Some(0.0);
    }
    let (a, b) = (col[j - 1], col[j]);
    Some(j as f32 - 0.5 + (0.5 - a) / (b - a).max(1e-6))
}

/// Where a column's coverage last falls through ½ ([`top_edge`] from the bottom).
fn bottom_edge(col: &[f32]) -> Option<f32> {
    let rev: Vec<f32> = col.iter().rev().copied().collect();
    top_edge(&rev).map(|e| col.len() as f32 - e)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::DEFAULT_FOV_DEG;
    use glam::Vec2;

    /// A tumbler-like solid: narrower at the base, rim above the centre, base below.
    fn tumbler() -> Profile {
        let y: Vec<f32> = (0..=24).map(|k| -0.55 + 1.05 * k as f32 / 24.0).collect();
        let r = y.iter().map(|&y| 0.3 + 0.08 * (y + 0.55)).collect();
        Profile {
            axis: Vec2::ZERO,
            y,
            r,
        }
    }

    /// The solid's coverage seen by `camera`, 4×4 samples a pixel.
    fn mask_of(p: &Profile, camera: &Camera) -> Vec<f32> {
        crate::revolution::profile::tests::mask_of(p, camera, 4)
    }

    #[test]
    fn the_rim_and_base_give_the_elevation_they_were_seen_from() {
        let (w, h) = (320, 240);
        for truth in [0.0f32, 10.0, 25.0, -8.0] {
            let camera =
                Camera::on_orbit(0.0, Elevation::new(truth).unwrap(), w, h, DEFAULT_FOV_DEG)
                    .unwrap();
            let mask = mask_of(&tumbler(), &camera);
            let e = estimate(&mask, w, h, DEFAULT_FOV_DEG, 2).unwrap();
            let got = e.elevation.degrees();
            assert!(
                (got - truth).abs() <= 2.0,
                "seen from {truth}°, estimated {got}° ({e:?})"
            );
            if truth.abs() >= 8.0 {
                assert!(e.decided(), "{truth}°: {e:?}");
            }
        }
    }

    #[test]
    fn the_outline_fitted_from_the_right_height_meets_the_masks_top_and_bottom() {
        let (w, h) = (160, 120);
        let up = Elevation::new(12.0).unwrap();
        let camera = Camera::on_orbit(0.0, up, w, h, DEFAULT_FOV_DEG).unwrap();
        let mask = mask_of(&tumbler(), &camera);
        let s = Silhouette::find(&mask, &camera).unwrap();
        let fitted = fit_profile(&s, &camera, Smoothing::Local, Binning::Means);
        let right = cap_error_px(&fitted, &mask, &camera);
        assert!(right < 0.5, "{right}");
        // The same mask taken as a level photo: its rim and base ellipses are off.
        let level = Camera::orbit(0.0, w, h, DEFAULT_FOV_DEG).unwrap();
        let s = Silhouette::find(&mask, &level).unwrap();
        let wrong = cap_error_px(
            &fit_profile(&s, &level, Smoothing::Local, Binning::Means),
            &mask,
            &level,
        );
        assert!(wrong > 2.0 * right, "level {wrong}, right {right}");
        // And the profile fitted from the right height is the solid's.
        let truth = tumbler();
        for k in 2..fitted.y.len() - 2 {
            let (y, r) = (fitted.y[k], fitted.r[k]);
            assert!(
                (r - truth.radius_at(y)).abs() < 0.02,
                "y {y}: {r} against {}",
                truth.radius_at(y)
            );
        }
    }
}
