//! The square window of the frame the networks see (docs/design.md "Pipeline": "model only what a scene
//! needs"): the mask's bounding box plus a margin, made square, sampled at the network's size.
//! The same window serves every target view, as in training (`src/synth/dataset.rs` crops
//! each object's views with one window). Sampling is bilinear at the crop pixels' centres, the
//! way the training crops were traced (one ray per pixel centre); positions outside the photo
//! repeat its edge for the image and read 0 for the mask.

use anyhow::{bail, Result};

/// Margin around the mask's bounding box, per side, as a fraction of its larger side: one
/// value for the networks' crop here and the training crops the dataset writer traces
/// (`synth::dataset` takes it from here).
pub(crate) const MARGIN: f32 = 0.08;

/// A square window in frame pixels: `[x0, x0 + side) × [y0, y0 + side)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CropWindow {
    pub x0: f32,
    pub y0: f32,
    pub side: f32,
}

impl CropWindow {
    /// The square around the box `[x_lo, x_hi) × [y_lo, y_hi)` (frame pixels): its larger side
    /// plus [`MARGIN`] on each side, centred on the box. The rule the dataset's crops and the
    /// filter's share, so the networks see at run time what they were trained on.
    pub(crate) fn around_box(x_lo: f32, x_hi: f32, y_lo: f32, y_hi: f32) -> Self {
        let side = (x_hi - x_lo).max(y_hi - y_lo) * (1.0 + 2.0 * MARGIN);
        let (cx, cy) = ((x_lo + x_hi) / 2.0, (y_lo + y_hi) / 2.0);
        CropWindow {
            x0: cx - side / 2.0,
            y0: cy - side / 2.0,
            side,
        }
    }

    /// The window around the pixels of `mask` (`w`×`h`, coverage in [0, 1]) at ≥ 0.5. An
    /// empty mask, or one that fills the frame (no background to see the object against, and
    /// nothing like what the networks were trained on), is an error naming `what`.
    pub fn from_mask(mask: &[f32], w: usize, h: usize, what: &str) -> Result<Self> {
        let (mut x_lo, mut x_hi, mut y_lo, mut y_hi, mut n) =
            (usize::MAX, 0, usize::MAX, 0, 0usize);
        for y in 0..h {
            for x in 0..w {
                if mask[y * w + x] >= 0.5 {
                    x_lo = x_lo.min(x);
                    x_hi = x_hi.max(x);
                    y_lo = y_lo.min(y);
                    y_hi = y_hi.max(y);
                    n += 1;
                }
            }
        }
        if n == 0 {
            bail!("{what}: the mask is empty (no pixel at or above 0.5); expected the object's silhouette in white on black");
        }
        if n == w * h {
            bail!("{what}: the mask covers the whole frame; expected the object's silhouette with background around it");
        }
        let w = Self::around_box(
            x_lo as f32,
            (x_hi + 1) as f32,
            y_lo as f32,
            (y_hi + 1) as f32,
        );
        // At least a 2-pixel box, so a one-pixel mask still gives a window to sample.
        let side = w.side.max(2.0 * (1.0 + 2.0 * MARGIN));
        let (cx, cy) = w.centre();
        Ok(CropWindow {
            x0: cx - side / 2.0,
            y0: cy - side / 2.0,
            side,
        })
    }

    /// Frame pixels per crop pixel at crop size `size`.
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn scale(&self, size: usize) -> f32 {
        self.side / size as f32
    }

    /// The camera-space unit rays through the centres of a `size`×`size` crop of this window
    /// in `camera`'s frame, row-major (what `models/train/data.py::crop_rays` gives training).
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn rays(&self, camera: &crate::camera::Camera, size: usize) -> Vec<glam::Vec3> {
        let s = self.scale(size);
        (0..size * size)
            .map(|p| {
                camera.ray_cam_at(
                    self.x0 + ((p % size) as f32 + 0.5) * s,
                    self.y0 + ((p / size) as f32 + 0.5) * s,
                )
            })
            .collect()
    }

    /// The window's centre in frame pixels (continuous).
    pub(crate) fn centre(&self) -> (f32, f32) {
        (self.x0 + self.side / 2.0, self.y0 + self.side / 2.0)
    }

    /// `plane` (`w`×`h`) sampled at the centres of a `size`×`size` crop; `outside` is the value
    /// off the frame (`None`: repeat the edge).
    pub(crate) fn sample(
        &self,
        plane: &[f32],
        w: usize,
        h: usize,
        size: usize,
        outside: Option<f32>,
    ) -> Vec<f32> {
        let s = self.scale(size);
        let mut out = Vec::with_capacity(size * size);
        for j in 0..size {
            for i in 0..size {
                let x = self.x0 + (i as f32 + 0.5) * s;
                let y = self.y0 + (j as f32 + 0.5) * s;
                out.push(match outside {
                    Some(v) if x < 0.0 || y < 0.0 || x > w as f32 || y > h as f32 => v,
                    _ => bilinear(plane, w, h, x - 0.5, y - 0.5),
                });
            }
        }
        out
    }

    /// The inverse: a `size`×`size` crop plane sampled at the centres of the frame's pixels
    /// inside the window (bilinear, edge repeated); `None` outside it.
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn frame_to_crop(&self, x: usize, y: usize, size: usize) -> Option<(f32, f32)> {
        Some((
            self.crop_coord(x, self.x0, size)?,
            self.crop_coord(y, self.y0, size)?,
        ))
    }

    /// One axis of [`CropWindow::frame_to_crop`]: frame pixel `k`'s centre in crop pixels,
    /// along the axis whose window edge is at `origin` (`x0` or `y0`); `None` outside. The
    /// axes are independent, so a per-frame loop computes each column's once.
    pub(crate) fn crop_coord(&self, k: usize, origin: f32, size: usize) -> Option<f32> {
        let f = k as f32 + 0.5;
        if f < origin || f >= origin + self.side {
            return None;
        }
        Some((f - origin) / self.scale(size) - 0.5)
    }
}

/// One axis of a bilinear sample: the two pixels it reads (clamped to the edge) and the
/// second one's weight. A sample of several planes at one place computes its two taps once.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Tap {
    lo: usize,
    hi: usize,
    f: f32,
}

impl Tap {
    /// The taps at continuous coordinate `x` (pixel k's centre at k) along an axis of `n > 0`
    /// pixels.
    pub(crate) fn new(x: f32, n: usize) -> Tap {
        let x = x.clamp(0.0, (n - 1) as f32);
        // x ≥ 0 (NaN goes to 0 either way), so truncation is the floor, without a libm call.
        let lo = x as usize;
        Tap {
            lo,
            hi: (lo + 1).min(n - 1),
            f: x - lo as f32,
        }
    }
}

/// Bilinear sample of `plane` (rows `w` wide) at the taps `tx`, `ty`.
pub(crate) fn bilinear_at(plane: &[f32], w: usize, tx: Tap, ty: Tap) -> f32 {
    let top = plane[ty.lo * w + tx.lo] * (1.0 - tx.f) + plane[ty.lo * w + tx.hi] * tx.f;
    let bottom = plane[ty.hi * w + tx.lo] * (1.0 - tx.f) + plane[ty.hi * w + tx.hi] * tx.f;
    top * (1.0 - ty.f) + bottom * ty.f
}

/// Bilinear sample of `plane` at continuous pixel coordinates (pixel k's centre at k),
/// clamped to the edge.
pub(crate) fn bilinear(plane: &[f32], w: usize, h: usize, x: f32, y: f32) -> f32 {
    bilinear_at(plane, w, Tap::new(x, w), Tap::new(y, h))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_window_is_the_boxed_mask_plus_margin_and_round_trips() {
        let (w, h) = (40, 30);
        let mut mask = vec![0.0; w * h];
        for y in 10..20 {
            for x in 5..25 {
                mask[y * w + x] = 1.0;
            }
        }
        let c = CropWindow::from_mask(&mask, w, h, "m.png").unwrap();
        assert!((c.side - 20.0 * (1.0 + 2.0 * MARGIN)).abs() < 1e-4);
        assert_eq!(c.centre(), (15.0, 15.0));
        // A crop at the window's own resolution reproduces the pixels it covers.
        let size = c.side.round() as usize;
        let c = CropWindow {
            side: size as f32,
            x0: c.x0.round(),
            y0: c.y0.round(),
        };
        let crop = c.sample(&mask, w, h, size, Some(0.0));
        for y in 0..h {
            for x in 0..w {
                if let Some((u, v)) = c.frame_to_crop(x, y, size) {
                    assert!((bilinear(&crop, size, size, u, v) - mask[y * w + x]).abs() < 1e-5);
                }
            }
        }
    }

    #[test]
    fn empty_and_full_masks_are_errors_naming_the_file() {
        let e = CropWindow::from_mask(&[0.0; 12], 4, 3, "m.png")
            .unwrap_err()
            .to_string();
        assert!(e.contains("m.png") && e.contains("empty"), "{e}");
        let e = CropWindow::from_mask(&[1.0; 12], 4, 3, "m.png")
            .unwrap_err()
            .to_string();
        assert!(e.contains("m.png") && e.contains("whole frame"), "{e}");
    }
}
