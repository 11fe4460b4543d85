//! A frame in the photo's own map is the photo, changed where and as the fitted glass says it
//! changes. The glass covers the same pixels at every orbit angle (the orbit turns about its
//! axis), so the fit's error at the source view, `photo − fit(0°)`, belongs to those same
//! pixels. A frame at θ is `fit(θ) + α · (photo − fit(0°))` on them: where the fit says a pixel
//! changes little with the turn, α is near 1 and the pixel is the photo plus the fit's small
//! change (at 0° the photo itself); where the fit says it changes a lot (a background edge
//! refracted across it), what the photo showed there no longer applies, α falls towards 0,
//! and the pixel is the fit's. Where the fit is far from the photo at 0° already, its change is
//! no better than its look: the pixel leans towards copy (the photo over the view's
//! background), by β. All of it is done as the frame is shown, tone-mapped: the photo's light
//! is at most 1, and a residual in linear light would be as big as a glint the fit puts where
//! the photo has none. The fit's change is spread over the pixel's neighbours by half, since
//! where it falls is known to about a pixel (a glint a pixel off costs twice, where it is and
//! where it should be). In another map or at another IoR the photo says nothing, and the frame
//! is the fit's alone (`docs/revolution.md`, "The photo's own map").

use crate::colour::srgb_to_linear_fast;
use crate::metrics::tone_map;

/// The change (mean over the channels, tone-mapped) at which α is ½:
/// `α = 1 / (1 + (change / CHANGE_AT_HALF)²)`. Chosen on the test split's glassware among
/// 0.05, 0.08, 0.12 and 0.2, within 0.1 dB of each other (`docs/revolution.md`, "The photo's
/// own map").
const CHANGE_AT_HALF: f32 = 0.08;

/// The fit's error at the source view (tone-mapped, the mean over the channels) at which the
/// corrected pixel and copy's weigh alike: `β = 1 / (1 + (error / ERROR_AT_HALF)²)` on the
/// corrected one. Chosen among 0.05, 0.1 and 0.2 (`docs/revolution.md`, "The photo's own
/// map").
const ERROR_AT_HALF: f32 = 0.1;

/// The share of the fit's change taken from its 3 × 3 neighbourhood (weights 4, 2, 1) rather
/// than from the pixel alone. Chosen among 0, ½ and 1 (`docs/revolution.md`, "The photo's own
/// map").
const SPREAD: f32 = 0.5;

/// What a clip's correction needs of the photo and of the fit's own view at 0°, per glass
/// pixel, made once: only the frame's own tone map is left to each frame.
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) struct FromPhoto {
    glass: Vec<GlassPixel>,
    /// The glass's bounding box in the frame (column, row, width, height): the change is
    /// spread on this grid.
    bbox: (usize, usize, usize, usize),
    /// Each glass pixel's cell in the box, row-major.
    cell: Vec<u32>,
    /// One over the spread's weight of glass at each glass pixel (the 3 × 3 kernel, weights
    /// 4, 2, 1, summed over the neighbours on the glass).
    norm: Vec<f32>,
}

struct GlassPixel {
    /// Index of the pixel's first channel in an interleaved RGB frame.
    at: usize,
    /// The fit's view at 0°, tone-mapped to 8 bits as the frame is: the residual is
    /// `photo_tm − source_tm`, against the fit's view as the frames' own is read, so that the
    /// frame at 0° is the photo exactly.
    source_tm: [f32; 3],
    /// The photo, linear, and tone-mapped.
    photo: [f32; 3],
    photo_tm: [f32; 3],
    /// The photo's coverage of the pixel: copy's weight on it against the view's background.
    cover: f32,
    /// The corrected pixel's weight against copy's.
    beta: f32,
}

impl FromPhoto {
    /// From `source`, the fit's own view at 0°, and `photo`, both interleaved linear RGB at the
    /// frame's size (`width` pixels a row) and in its units, on the glass's pixels (`mask` > 0,
    /// one weight a pixel).
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn new(source: &[f32], photo: &[f32], mask: &[f32], width: usize) -> FromPhoto {
        debug_assert!(source.len() == photo.len() && source.len() == 3 * mask.len());
        debug_assert!(width > 0 && mask.len().is_multiple_of(width));
        let glass: Vec<GlassPixel> = mask
            .iter()
            .enumerate()
            .filter(|(_, &m)| m > 0.0)
            .map(|(q, &m)| {
                let at = 3 * q;
                let (s, p) = (&source[at..at + 3], &photo[at..at + 3]);
                let source_tm = [tm8(s[0]), tm8(s[1]), tm8(s[2])];
                let photo_tm = [0, 1, 2].map(|c| tone_map(p[c]));
                let error = (0..3)
                    .map(|c| (photo_tm[c] - source_tm[c]).abs())
                    .sum::<f32>()
                    / 3.0;
                GlassPixel {
                    at,
                    source_tm,
                    photo: [p[0], p[1], p[2]],
                    photo_tm,
                    cover: m.min(1.0),
                    beta: 1.0 / (1.0 + (error / ERROR_AT_HALF).powi(2)),
                }
            })
            .collect();
        let (w, h) = (width, mask.len() / width);
        let (mut x0, mut x1, mut y0, mut y1) = (w, 0, h, 0);
        for g in &glass {
            let (x, y) = ((g.at / 3) % w, (g.at / 3) / w);
            (x0, x1, y0, y1) = (x0.min(x), x1.max(x + 1), y0.min(y), y1.max(y + 1));
        }
        let bbox = (x0, y0, x1.saturating_sub(x0), y1.saturating_sub(y0));
        let cell: Vec<u32> = glass
            .iter()
            .map(|g| {
                let (x, y) = ((g.at / 3) % w, (g.at / 3) / w);
                ((y - y0) * bbox.2 + (x - x0)) as u32
            })
            .collect();
        let mut on = vec![[0.0f32; 3]; bbox.2 * bbox.3];
        for &c in &cell {
            on[c as usize] = [1.0; 3];
        }
        let weight = spread_3x3(&on, bbox.2, bbox.3);
        let norm = cell.iter().map(|&c| 1.0 / weight[c as usize][0]).collect();
        FromPhoto {
            glass,
            bbox,
            cell,
            norm,
        }
    }

    /// The view's background at the glass's pixels, from `frame` (interleaved linear RGB) before
    /// the glass is drawn on it: what copy shows where the photo's coverage is partial.
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn behind_glass(&self, frame: &[f32]) -> Vec<[f32; 3]> {
        self.glass
            .iter()
            .map(|g| [frame[g.at], frame[g.at + 1], frame[g.at + 2]])
            .collect()
    }

    /// Corrects `frame` (interleaved linear RGB, the fit's view at θ) on the glass's pixels;
    /// `backdrop` is [`FromPhoto::behind_glass`] of the same view.
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn correct(&self, frame: &mut [f32], backdrop: &[[f32; 3]]) {
        debug_assert_eq!(backdrop.len(), self.glass.len());
        // The fit's change at each glass pixel, as shown, on the box's grid.
        let (_, _, bw, bh) = self.bbox;
        let mut own = vec![[0.0f32; 3]; bw * bh];
        for (g, &c) in self.glass.iter().zip(&self.cell) {
            own[c as usize] = [0, 1, 2].map(|ch| tm8(frame[g.at + ch]) - g.source_tm[ch]);
        }
        let spread = spread_3x3(&own, bw, bh);
        for (k, (g, bg)) in self.glass.iter().zip(backdrop).enumerate() {
            let c = self.cell[k] as usize;
            let (mine, near) = (own[c], spread[c].map(|v| v * self.norm[k]));
            let change = [0, 1, 2].map(|ch| (1.0 - SPREAD) * mine[ch] + SPREAD * near[ch]);
            let size = change.iter().map(|d| d.abs()).sum::<f32>() / 3.0;
            let alpha = 1.0 / (1.0 + (size / CHANGE_AT_HALF).powi(2));
            let px = &mut frame[g.at..g.at + 3];
            for c in 0..3 {
                let residual = g.photo_tm[c] - g.source_tm[c];
                let corrected = (g.source_tm[c] + change[c] + alpha * residual).clamp(0.0, 1.0);
                // Copy's pixel: the photo's share of it over this view's background, so that
                // the source view's background in a partly covered pixel is not kept.
                let copy = if g.cover < 1.0 {
                    tone_map(g.cover * g.photo[c] + (1.0 - g.cover) * bg[c])
                } else {
                    g.photo_tm[c]
                };
                let shown = g.beta * corrected + (1.0 - g.beta) * copy;
                px[c] = srgb_to_linear_fast(shown);
            }
        }
    }
}

/// `v` (a `w × h` grid) filtered by the 3 × 3 kernel of weights 4, 2, 1 (`[1, 2, 1]` across,
/// then down), zero beyond the grid.
fn spread_3x3(v: &[[f32; 3]], w: usize, h: usize) -> Vec<[f32; 3]> {
    let add =
        |a: [f32; 3], b: [f32; 3], k: f32| [a[0] + k * b[0], a[1] + k * b[1], a[2] + k * b[2]];
    let mut across = vec![[0.0f32; 3]; w * h];
    for (row, out) in v
        .chunks_exact(w.max(1))
        .zip(across.chunks_exact_mut(w.max(1)))
    {
        for x in 0..w {
            let mut s = [2.0 * row[x][0], 2.0 * row[x][1], 2.0 * row[x][2]];
            if x > 0 {
                s = add(s, row[x - 1], 1.0);
            }
            if x + 1 < w {
                s = add(s, row[x + 1], 1.0);
            }
            out[x] = s;
        }
    }
    let mut down = vec![[0.0f32; 3]; w * h];
    for y in 0..h {
        for x in 0..w {
            let mut s = add([0.0; 3], across[y * w + x], 2.0);
            if y > 0 {
                s = add(s, across[(y - 1) * w + x], 1.0);
            }
            if y + 1 < h {
                s = add(s, across[(y + 1) * w + x], 1.0);
            }
            down[y * w + x] = s;
        }
    }
    down
}

/// The metrics' tone map to the nearest 8-bit code, by table: a frame's worth without `powf`,
/// its 1/255 steps far finer than `CHANGE_AT_HALF`.
fn tm8(l: f32) -> f32 {
    f32::from(crate::colour::linear_to_srgb8_fast(l)) / 255.0
}

/// [`FromPhoto::correct`] once: `frame` corrected by `photo` against `source` on `mask`, over
/// the view's `background`, all `width` pixels a row (the measurements' and the tests' form;
/// the clip makes its `FromPhoto` once).
#[cfg(any(test, feature = "internals"))]
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) fn correct(
    frame: &mut [f32],
    source: &[f32],
    photo: &[f32],
    mask: &[f32],
    background: &[f32],
    width: usize,
) {
    let fix = FromPhoto::new(source, photo, mask, width);
    let backdrop = fix.behind_glass(background);
    fix.correct(frame, &backdrop)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn near(a: &[f32], b: &[f32]) -> bool {
        a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-6)
    }

    /// At the source view (its background the photo's own there) the frame is the photo on
    /// the glass; off it, the fit's.
    #[test]
    fn the_source_view_is_the_photo_on_the_glass() {
        let photo = [0.2, 0.3, 0.4, 0.5, 0.5, 0.5, 0.9, 0.1, 0.1];
        let source = [0.25, 0.25, 0.45, 0.4, 0.6, 0.5, 0.8, 0.2, 0.1];
        let mut same = source;
        correct(&mut same, &source, &photo, &[1.0, 0.5, 0.0], &photo, 3);
        assert!(near(&same[..6], &photo[..6]), "{same:?}");
        assert_eq!(
            &same[6..],
            &source[6..],
            "off the glass the frame is the fit's"
        );
    }

    /// Where the fit matches the photo at the source view, a small change of the fit's keeps
    /// the photo's residual and a big one is the fit's.
    #[test]
    fn the_photo_is_kept_where_the_fit_says_little_changes() {
        // Two glass pixels, apart (the one between is off the glass), so that neither's
        // change spreads to the other.
        let photo = [0.2, 0.3, 0.4, 0.0, 0.0, 0.0, 0.5, 0.5, 0.5];
        let source = [0.202, 0.297, 0.404, 0.0, 0.0, 0.0, 0.498, 0.503, 0.5];
        let mut turned = [0.9, 0.9, 0.9, 0.0, 0.0, 0.0, 0.51, 0.49, 0.5];
        correct(&mut turned, &source, &photo, &[1.0, 0.0, 1.0], &source, 3);
        assert!(
            (turned[0] - 0.9).abs() < 0.02,
            "a big change is the fit's: {turned:?}"
        );
        let kept = (turned[6] - 0.51) / (photo[6] - source[6]);
        assert!(kept > 0.9, "a small change keeps {kept} of the residual");
    }

    /// A glint the fit puts where the photo has none (far brighter than the photo can show)
    /// leaves the pixel as the photo when it moves on: the residual is taken as the frame is
    /// shown, so the glint's linear excess does not drive the next frame's pixel black.
    #[test]
    fn a_glint_of_the_fits_that_moves_on_leaves_no_black_pixel() {
        let photo = [0.9, 0.9, 0.9];
        let source = [40.0, 40.0, 40.0];
        let mut turned = [0.9, 0.9, 0.9];
        correct(&mut turned, &source, &photo, &[1.0], &photo, 1);
        assert!(turned.iter().all(|&v| v > 0.7), "{turned:?}");
    }

    /// A change the fit puts on one pixel of a patch it gets right is shared with the pixel's
    /// neighbours: where it falls is known to about a pixel.
    #[test]
    fn a_one_pixel_change_is_spread_over_its_neighbours() {
        let (photo, source) = ([0.2f32; 27], [0.2f32; 27]);
        let mut turned = [0.2f32; 27];
        turned[12..15].copy_from_slice(&[0.3, 0.3, 0.3]);
        correct(&mut turned, &source, &photo, &[1.0; 9], &source, 3);
        let (centre, side, corner) = (turned[12], turned[9], turned[0]);
        assert!(0.2 < centre && centre < 0.3, "{turned:?}");
        assert!(0.2 < corner && corner < side && side < centre, "{turned:?}");
    }

    /// Where the fit is far from the photo at the source view, its change is trusted little:
    /// the pixel stays near the photo however much the fit says it changes.
    #[test]
    fn a_pixel_the_fit_gets_wrong_stays_near_the_photo() {
        let photo = [0.8, 0.8, 0.8];
        let source = [0.05, 0.05, 0.05];
        let mut turned = [0.01, 0.01, 0.01];
        correct(&mut turned, &source, &photo, &[1.0], &source, 1);
        assert!((turned[0] - 0.8).abs() < 0.05, "{turned:?}");
    }
}
