//! The centre-ray pass of a traced view: every window pixel's centre-ray hit
//! ([`centre_hits`]), intersected only where a ray can reach the shape's bounds
//! ([`reachable_pixels`], from the box's projected corners). Apart from [`super`], which traces
//! each pixel's samples, because it runs first and on its own: the parent reads its hits to
//! find the silhouette's pixels and to start each centre ray's path.

use super::Window;
use crate::camera::Camera;
use crate::trace::shape::{Hit, Shape};
use glam::Vec3;

/// Every window pixel's centre-ray hit, row-major, in bands of rows on `threads` threads. Only
/// pixels whose ray can reach the shape's [`Shape::bounds`] are intersected: the rest of a
/// clip's frame is background, and its 140 000 rays were an eighth of the frame's time.
pub(super) fn centre_hits(
    shape: &dyn Shape,
    camera: &Camera,
    win: &Window,
    threads: usize,
) -> Vec<Option<Hit>> {
    let (w, h) = (win.width, win.height);
    let mut hits = vec![None; w * h];
    if w == 0 || h == 0 {
        return hits;
    }
    let Some([i0, i1, j0, j1]) = shape.bounds().map_or(Some([0, w, 0, h]), |(lo, hi)| {
        reachable_pixels(camera, win, lo, hi)
    }) else {
        return hits; // the box is outside the view: every ray misses
    };
    let band = (j1 - j0).div_ceil(threads.max(1)).max(1);
    std::thread::scope(|s| {
        for (b, rows) in hits[j0 * w..j1 * w].chunks_mut(band * w).enumerate() {
            s.spawn(move || {
                for (r, row) in rows.chunks_mut(w).enumerate() {
                    let j = j0 + b * band + r;
                    for (i, out) in row.iter_mut().enumerate().take(i1).skip(i0) {
                        *out = shape.intersect(
                            camera.eye,
                            win.ray(camera, i as f32 + 0.5, j as f32 + 0.5),
                            1e-4,
                        );
                    }
                }
            });
        }
    });
    hits
}

/// The window pixels `[i0, i1) × [j0, j1)` outside which no pixel-centre ray can meet the box
/// `lo..hi`, or `None` when the box lies wholly outside the window. The box's image is inside
/// the convex hull of its eight projected corners when all are in front of the eye (a
/// perspective projection maps convex sets in front of the eye to convex sets), so their 2D
/// bounds, widened by a pixel for rounding, hold every pixel whose ray reaches it; with a
/// corner beside or behind the eye (or a box that is not finite) every pixel may.
fn reachable_pixels(camera: &Camera, win: &Window, lo: Vec3, hi: Vec3) -> Option<[usize; 4]> {
    let (w, h) = (win.width, win.height);
    let all = Some([0, w, 0, h]);
    if !(lo.is_finite() && hi.is_finite()) {
        return all;
    }
    let (mut x_lo, mut x_hi, mut y_lo, mut y_hi) = (
        f32::INFINITY,
        f32::NEG_INFINITY,
        f32::INFINITY,
        f32::NEG_INFINITY,
    );
    for k in 0..8 {
        let c = Vec3::new(
            if k & 1 == 0 { lo.x } else { hi.x },
            if k & 2 == 0 { lo.y } else { hi.y },
            if k & 4 == 0 { lo.z } else { hi.z },
        );
        let Some((x, y)) = camera.project(c) else {
            return all;
        };
        // Window pixel i's centre ray goes through frame position x0 + (i + 0.5)·scale.
        let (x, y) = (
            (x - win.x0) / win.scale - 0.5,
            (y - win.y0) / win.scale - 0.5,
        );
        (x_lo, x_hi, y_lo, y_hi) = (x_lo.min(x), x_hi.max(x), y_lo.min(y), y_hi.max(y));
    }
    if !(x_lo.is_finite() && x_hi.is_finite() && y_lo.is_finite() && y_hi.is_finite()) {
        return all;
    }
    // Pixel indices in [floor(lo) − 1, ceil(hi) + 1], clamped to the window.
    let span = |a: f32, b: f32, n: usize| -> Option<(usize, usize)> {
        let first = (a.floor() - 1.0).max(0.0);
        let last = (b.ceil() + 1.0).min(n as f32 - 1.0);
        (first <= last).then_some((first as usize, last as usize + 1))
    };
    let (i0, i1) = span(x_lo, x_hi, w)?;
    let (j0, j1) = span(y_lo, y_hi, h)?;
    Some([i0, i1, j0, j1])
}
