//! What the mask says before anything is traced: whether it can be the silhouette of one
//! upright solid of revolution seen from the orbit's side, and where its axis is.
//!
//! The source camera's up is +Y (docs/design.md "Frames"; level, or looking down from the
//! orbit's [`crate::camera::Elevation`]), and a solid of revolution about a vertical axis is
//! mirror-symmetric about the vertical plane through the eye and its axis — exactly,
//! perspective and elevation included, wherever the axis stands. [`Silhouette::find`] therefore
//! reflects every pixel's *ray* in that plane (not the pixel about a column), re-projects it
//! and compares the mask there: the mirror IoU, searched over the plane's azimuth. A mask cut
//! by the frame's border, with a hole, with two pieces side by side in a row, or too thin to
//! fit is no such silhouette, and [`Refusal`] says which.

use crate::camera::{Camera, ORBIT_RADIUS};
use crate::crop::bilinear;
use glam::{Vec2, Vec3};

/// Coverage at or above this is the object.
const INSIDE: f32 = 0.5;
/// Coverage at or above this covers a pixel wholly.
const FULL: f32 = 0.99;
/// Coverage under this is background: a hole, or the gap between two pieces of a row, must
/// be that empty (a soft outline's pixels between ½ and this are neither).
const EMPTY: f32 = 0.05;
/// Narrower than this many pixels anywhere (a stem, a sliver) and the profile cannot be fitted.
pub(crate) const MIN_WIDTH_PX: f32 = 2.0;
/// Fewer object rows or columns than this and there is no profile to fit.
pub(crate) const MIN_SIZE_PX: usize = 12;

/// Why a mask is not the silhouette of an upright solid of revolution.
#[derive(Debug, Clone, PartialEq)]
pub enum Refusal {
    Empty,
    TouchesBorder,
    Hole,
    TwoPiecesInARow { row: usize },
    TooSmall { width: usize, height: usize },
    TooThin { row: usize, width_px: f32 },
}

impl std::fmt::Display for Refusal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Refusal::Empty => write!(f, "the mask is empty"),
            Refusal::TouchesBorder => write!(f, "the mask touches the frame's border, so the object's outline is cut"),
            Refusal::Hole => write!(f, "the mask has a hole, which no solid of revolution seen from the side shows"),
            Refusal::TwoPiecesInARow { row } => {
                write!(f, "row {row} of the mask crosses the object twice, which no solid of revolution seen from the side does")
            }
            Refusal::TooSmall { width, height } => write!(f, "the mask is {width}×{height} pixels, under the {MIN_SIZE_PX} a profile needs each way"),
            Refusal::TooThin { row, width_px } => write!(f, "row {row} of the mask is {width_px:.1} pixels wide, under the {MIN_WIDTH_PX} a profile needs"),
        }
    }
}

/// One row's outline: where the mask begins and ends, in pixels (sub-pixel, from coverage).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct RowEdges {
    pub row: usize,
    pub left: f32,
    pub right: f32,
}

/// A mask that passed the checks, with its best mirror plane.
#[derive(Debug, Clone)]
pub struct Silhouette {
    /// Azimuth of the axis seen from the eye, radians (0: straight ahead, positive to the right).
    pub azimuth: f32,
    /// The axis's position (world x, z) at `ORBIT_RADIUS` from the eye along that azimuth.
    pub axis: Vec2,
    /// Mirror IoU of the mask about the plane through the eye and the axis (1: symmetric).
    pub mirror_iou: f64,
    pub(crate) rows: Vec<RowEdges>,
    /// Object pixels (coverage ≥ ½).
    pub pixels: usize,
    /// The topmost and bottommost covered rows' edges, sub-pixel, along the axis's column.
    pub top: f32,
    pub bottom: f32,
}

impl Silhouette {
    /// Checks `mask` (`camera.width × camera.height` coverage) and finds its mirror plane.
    pub fn find(mask: &[f32], camera: &Camera) -> Result<Silhouette, Refusal> {
        let (w, h) = (camera.width, camera.height);
        let inside = |i: usize, j: usize| mask[j * w + i] >= INSIDE;
        let pixels = mask.iter().filter(|&&m| m >= INSIDE).count();
        if pixels == 0 {
            return Err(Refusal::Empty);
        }
        if (0..w).any(|i| inside(i, 0) || inside(i, h - 1))
            || (0..h).any(|j| inside(0, j) || inside(w - 1, j))
        {
            return Err(Refusal::TouchesBorder);
        }
        if has_hole(mask, w, h) {
            return Err(Refusal::Hole);
        }
        let mut rows = Vec::new();
        let (mut x_lo, mut x_hi) = (w, 0);
        for j in 0..h {
            // A row the outline only grazes (no pixel wholly covered: the slivers at the top
            // and bottom of a soft mask) says nothing about the walls.
            if !mask[j * w..(j + 1) * w].iter().any(|&m| m >= FULL) {
                continue;
            }
            let runs = runs(&mask[j * w..(j + 1) * w]);
            match runs.len() {
                0 => continue,
                1 => {}
                _ => return Err(Refusal::TwoPiecesInARow { row: j }),
            }
            let (a, b) = runs[0];
            x_lo = x_lo.min(a);
            x_hi = x_hi.max(b);
            let row = &mask[j * w..(j + 1) * w];
            rows.push(RowEdges {
                row: j,
                left: edge_before(row, a),
                right: edge_after(row, b),
            });
        }
        let height = rows.len();
        let width = x_hi + 1 - x_lo;
        if height < MIN_SIZE_PX || width < MIN_SIZE_PX {
            return Err(Refusal::TooSmall { width, height });
        }
        if let Some(r) = rows.iter().find(|r| r.right - r.left < MIN_WIDTH_PX) {
            return Err(Refusal::TooThin {
                row: r.row,
                width_px: r.right - r.left,
            });
        }
        let (azimuth, mirror_iou) = best_mirror(mask, camera, &rows);
        Silhouette {
            azimuth,
            axis: Vec2::ZERO,
            mirror_iou,
            rows,
            pixels,
            top: 0.0,
            bottom: 0.0,
        }
        .seen_from(mask, camera)
    }

    /// The same mask's silhouette taken as seen by `camera` (the photo's, at another
    /// elevation): the rows and the mirror plane's azimuth kept, the axis and the outline's
    /// top and bottom along it found again. [`crate::revolution::elevation`] tries many.
    pub(crate) fn seen_from(&self, mask: &[f32], camera: &Camera) -> Result<Silhouette, Refusal> {
        let (w, h) = (camera.width, camera.height);
        let axis = axis_at(camera, self.azimuth);
        // Along the axis's image (a vertical line is vertical in the image of a level camera,
        // and leans towards the vanishing point below of one that looks down).
        let col: Vec<f32> = (0..h)
            .map(|j| {
                let column = axis_column(camera, axis, j as f32 + 0.5);
                bilinear(mask, w, h, column - 0.5, j as f32)
            })
            .collect();
        let along = runs(&col);
        let (Some(first), Some(last)) = (along.first(), along.last()) else {
            return Err(Refusal::TooThin {
                row: self.rows[self.rows.len() / 2].row,
                width_px: 0.0,
            });
        };
        Ok(Silhouette {
            axis,
            top: edge_before(&col, first.0),
            bottom: edge_after(&col, last.1),
            ..self.clone()
        })
    }
}

/// The camera's forward direction in the horizontal plane, unit, and the horizontal share of
/// its forward direction (`cos` of the elevation).
fn forward_level(camera: &Camera) -> (Vec3, f32) {
    let fwd = camera.to_world(Vec3::NEG_Z) * Vec3::new(1.0, 0.0, 1.0);
    (fwd.normalize(), fwd.length())
}

/// The axis's world position (x, z) along the horizontal azimuth `az` (0 = the camera's
/// forward direction) as far from `camera`'s eye as the orbit's centre is horizontally
/// (`ORBIT_RADIUS · cos elevation`).
pub(crate) fn axis_at(camera: &Camera, az: f32) -> Vec2 {
    let (fwd, level) = forward_level(camera);
    let right = camera.to_world(Vec3::X);
    let dir = fwd * az.cos() + right * az.sin();
    let p = camera.eye + ORBIT_RADIUS * level * dir.normalize();
    Vec2::new(p.x, p.z)
}

/// The column (pixels, `ray_cam_at`'s coordinates) where the vertical line through `axis`
/// crosses the image's `row`: the image of a line is a line, so two of its points fix it.
pub(crate) fn axis_column(camera: &Camera, axis: Vec2, row: f32) -> f32 {
    let at = |y: f32| camera.project(Vec3::new(axis.x, y, axis.y));
    let centre = camera.width as f32 / 2.0;
    match (at(camera.eye.y - 1.0), at(camera.eye.y + 1.0)) {
        (Some(a), Some(b)) if (b.1 - a.1).abs() > 1e-6 => {
            a.0 + (b.0 - a.0) * (row - a.1) / (b.1 - a.1)
        }
        (Some(a), _) | (_, Some(a)) => a.0,
        _ => centre,
    }
}

/// The runs of covered pixels of one row, first and last index each; two runs with no empty
/// pixel between them (a soft outline dipping under ½) are one.
fn runs(row: &[f32]) -> Vec<(usize, usize)> {
    let mut out: Vec<(usize, usize)> = Vec::new();
    for r in covered_runs(row) {
        match out.last_mut() {
            Some(last) if row[last.1 + 1..r.0].iter().all(|&m| m >= EMPTY) => last.1 = r.1,
            _ => out.push(r),
        }
    }
    out
}

/// The runs of pixels with coverage ≥ ½.
fn covered_runs(row: &[f32]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut start = None;
    for (i, &m) in row.iter().enumerate() {
        match (m >= INSIDE, start) {
            (true, None) => start = Some(i),
            (false, Some(s)) => {
                out.push((s, i - 1));
                start = None;
            }
            _ => {}
        }
    }
    if let Some(s) = start {
        out.push((s, row.len() - 1));
    }
    out
}

/// How far past the first covered pixel a slanted edge can leave pixels partly covered: a
/// wall at 70° to the row crosses three.
const EDGE_SPAN: usize = 3;

/// Where the object begins, covered pixel `a` being its first: the edge's mean position over
/// the row is the first wholly covered pixel's left side less the coverage of every partly
/// covered pixel before it. A slanted edge spreads over a few pixels each side of `a`, and
/// taking the pixels after `a` as whole put a vase's steep shoulder a fraction of a pixel
/// out (`docs/revolution.md`, "What limits it").
fn edge_before(row: &[f32], a: usize) -> f32 {
    let full = (a..row.len().min(a + EDGE_SPAN + 1))
        .find(|&i| row[i] >= FULL)
        .unwrap_or(a + 1);
    let mut sum: f32 = row[a..full].iter().map(|m| m.min(1.0)).sum();
    for i in (a.saturating_sub(EDGE_SPAN)..a).rev() {
        if row[i] <= 0.0 {
            break;
        }
        sum += row[i].min(1.0);
    }
    full as f32 - sum
}

/// Where the object ends, covered pixel `b` being its last ([`edge_before`], mirrored).
fn edge_after(row: &[f32], b: usize) -> f32 {
    let full = (b.saturating_sub(EDGE_SPAN)..=b)
        .rev()
        .find(|&i| row[i] >= FULL)
        .unwrap_or(b.saturating_sub(1));
    let mut sum: f32 = row[full + 1..=b].iter().map(|m| m.min(1.0)).sum();
    for &m in row.iter().skip(b + 1).take(EDGE_SPAN) {
        if m <= 0.0 {
            break;
        }
        sum += m.min(1.0);
    }
    (full + 1) as f32 + sum
}

/// Whether some background pixel cannot reach the border through background.
fn has_hole(mask: &[f32], w: usize, h: usize) -> bool {
    let mut seen = vec![false; w * h];
    let mut stack: Vec<usize> = Vec::new();
    for j in 0..h {
        for i in 0..w {
            if (i == 0 || j == 0 || i == w - 1 || j == h - 1) && mask[j * w + i] < EMPTY {
                seen[j * w + i] = true;
                stack.push(j * w + i);
            }
        }
    }
    while let Some(p) = stack.pop() {
        let (i, j) = (p % w, p / w);
        let mut visit = |q: usize| {
            if !seen[q] && mask[q] < EMPTY {
                seen[q] = true;
                stack.push(q);
            }
        };
        if i > 0 {
            visit(p - 1);
        }
        if i + 1 < w {
            visit(p + 1);
        }
        if j > 0 {
            visit(p - w);
        }
        if j + 1 < h {
            visit(p + w);
        }
    }
    (0..w * h).any(|p| mask[p] < EMPTY && !seen[p])
}

/// Soft mirror IoU of the mask about the vertical plane through the eye at azimuth `az`.
pub(crate) fn mirror_iou(mask: &[f32], camera: &Camera, rows: &[RowEdges], az: f32) -> f64 {
    let (w, h) = (camera.width, camera.height);
    let (fwd, _) = forward_level(camera);
    let right = camera.to_world(Vec3::X);
    let n = (fwd * (-az.sin()) + right * az.cos()).normalize();
    let (mut inter, mut union) = (0.0f64, 0.0f64);
    // Every pixel of the rows the mask spans, with a margin for the mirror image's spill.
    let (mut lo, mut hi) = (w as f32, 0.0f32);
    for r in rows {
        lo = lo.min(r.left);
        hi = hi.max(r.right);
    }
    let margin = 0.25 * (hi - lo) + 2.0;
    let (i0, i1) = (
        (lo - margin).max(0.0) as usize,
        ((hi + margin) as usize).min(w - 1),
    );
    for r in rows {
        let j = r.row;
        for i in i0..=i1 {
            let m = mask[j * w + i];
            let d = camera.to_world(camera.ray_cam(i, j));
            let d2 = d - 2.0 * d.dot(n) * n;
            let m2 = camera
                .project(camera.eye + d2)
                .map_or(0.0, |(u, v)| bilinear(mask, w, h, u - 0.5, v - 0.5));
            inter += m.min(m2) as f64;
            union += m.max(m2) as f64;
        }
    }
    if union > 0.0 {
        inter / union
    } else {
        0.0
    }
}

/// The azimuth of the best mirror plane: a scan over the mask's columns, then golden-section
/// refinement; with its IoU.
fn best_mirror(mask: &[f32], camera: &Camera, rows: &[RowEdges]) -> (f32, f64) {
    // The plane through each row's midpoint is a first guess; scan around their median.
    let mut mids: Vec<f32> = rows.iter().map(|r| 0.5 * (r.left + r.right)).collect();
    mids.sort_by(f32::total_cmp);
    let mid = mids[mids.len() / 2];
    let (fwd, _) = forward_level(camera);
    let right = camera.to_world(Vec3::X);
    let az_of = |x: f32| {
        let d = camera.to_world(camera.ray_cam_at(x, camera.height as f32 / 2.0));
        d.dot(right).atan2(d.dot(fwd))
    };
    let px = camera.pixel_footprint_rad();
    let centre = az_of(mid);
    let score = |az: f32| mirror_iou(mask, camera, rows, az);
    let mut best = (centre, score(centre));
    for k in -6i32..=6 {
        let az = centre + k as f32 * px;
        let s = score(az);
        if s > best.1 {
            best = (az, s);
        }
    }
    // Golden section within a pixel either side of the best scan point.
    let (az, s) = crate::search::golden_max((best.0 - px, best.0 + px), 12, score);
    if s > best.1 {
        (az, s)
    } else {
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::DEFAULT_FOV_DEG;

    /// A disc's coverage, supersampled: a sphere's silhouette, symmetric about its centre.
    fn disc(w: usize, h: usize, cx: f32, cy: f32, r: f32) -> Vec<f32> {
        (0..w * h)
            .map(|p| {
                let (i, j) = ((p % w) as f32, (p / w) as f32);
                let n = 4;
                let hits = (0..n * n).filter(|s| {
                    let (x, y) = (
                        i + (s % n) as f32 / n as f32 + 0.125,
                        j + (s / n) as f32 / n as f32 + 0.125,
                    );
                    (x - cx).powi(2) + (y - cy).powi(2) <= r * r
                });
                hits.count() as f32 / (n * n) as f32
            })
            .collect()
    }

    #[test]
    fn a_disc_is_symmetric_about_its_centre_and_its_edges_are_sub_pixel() {
        let cam = Camera::orbit(0.0, 96, 72, DEFAULT_FOV_DEG).unwrap();
        let s = Silhouette::find(&disc(96, 72, 48.0, 36.0, 20.0), &cam).unwrap();
        assert!(s.mirror_iou > 0.995, "{}", s.mirror_iou);
        assert!(
            s.azimuth.abs() < 0.2 * cam.pixel_footprint_rad(),
            "azimuth {}",
            s.azimuth
        );
        let mid = s.rows.iter().find(|r| r.row == 36).unwrap();
        assert!(
            (mid.left - 28.0).abs() < 0.1 && (mid.right - 68.0).abs() < 0.1,
            "{mid:?}"
        );
    }

    /// A row of coverage cut by a slanted edge: the object lies right of `x(v)` (left
    /// edge) or left of it (right edge), `x` going linearly from `top` to `bottom` down the
    /// row; supersampled 64 × 64 a pixel.
    fn slanted_row(width: usize, top: f32, bottom: f32, object_right: bool) -> Vec<f32> {
        let n = 64;
        (0..width)
            .map(|i| {
                let hits = (0..n * n)
                    .filter(|s| {
                        let (u, v) = (
                            i as f32 + ((s % n) as f32 + 0.5) / n as f32,
                            ((s / n) as f32 + 0.5) / n as f32,
                        );
                        let x = top + (bottom - top) * v;
                        (u >= x) == object_right
                    })
                    .count();
                hits as f32 / (n * n) as f32
            })
            .collect()
    }

    /// A wall at 61° to the row (its edge crosses three pixels of one row, the first one
    /// covered by half, the next not wholly): the edge comes back at its mean position within a
    /// hundredth of a pixel, both sides. Taking the pixels after the first covered one as whole
    /// put it 0.05 px out.
    #[test]
    fn a_steep_slanted_edge_is_found_at_its_mean_position() {
        let (top, bottom) = (10.6f32, 12.4f32);
        let mean = 0.5 * (top + bottom);
        let left = slanted_row(24, top, bottom, true);
        let a = left.iter().position(|&m| m >= INSIDE).unwrap();
        let found = edge_before(&left, a);
        assert!((found - mean).abs() < 0.01, "left {found} against {mean}");
        let right = slanted_row(24, top, bottom, false);
        let b = right.iter().rposition(|&m| m >= INSIDE).unwrap();
        let found = edge_after(&right, b);
        assert!((found - mean).abs() < 0.01, "right {found} against {mean}");
    }

    #[test]
    fn masks_that_cannot_be_a_side_view_are_refused_with_the_reason() {
        let cam = Camera::orbit(0.0, 96, 72, DEFAULT_FOV_DEG).unwrap();
        let mut m = disc(96, 72, 48.0, 36.0, 20.0);
        assert_eq!(
            Silhouette::find(&disc(96, 72, 10.0, 36.0, 20.0), &cam).unwrap_err(),
            Refusal::TouchesBorder
        );
        m[36 * 96 + 48] = 0.0;
        assert_eq!(Silhouette::find(&m, &cam).unwrap_err(), Refusal::Hole);
        let two: Vec<f32> = disc(96, 72, 25.0, 36.0, 10.0)
            .iter()
            .zip(disc(96, 72, 70.0, 36.0, 10.0))
            .map(|(a, b)| a.max(b))
            .collect();
        assert!(matches!(
            Silhouette::find(&two, &cam).unwrap_err(),
            Refusal::TwoPiecesInARow { .. }
        ));
        // A one-pixel stem under a disc.
        let mut stem = disc(96, 72, 48.0, 25.0, 12.0);
        for j in 37..60 {
            stem[j * 96 + 48] = 1.0;
        }
        assert!(matches!(
            Silhouette::find(&stem, &cam).unwrap_err(),
            Refusal::TooThin { .. }
        ));
        assert_eq!(
            Silhouette::find(&vec![0.0; 96 * 72], &cam).unwrap_err(),
            Refusal::Empty
        );
    }
}
