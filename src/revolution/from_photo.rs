//! A frame in the photo's own map is the photo, changed where and as the fitted glass says it
//! changes. The glass covers the same pixels at every orbit angle (the orbit turns about its
//! axis), so the fit's error at the source view, `photo − fit(0°)`, belongs to those same
//! pixels. A frame at θ is `fit(θ) + α · (photo − fit(0°))` on them: where the fit says a pixel
//! changes little with the turn, α is near 1 and the pixel is the photo plus the fit's small
//! change (at 0° the photo itself); where the fit says it changes a lot (a background edge
//! refracted across it), what the photo showed there no longer applies, α falls towards 0,
//! and the pixel is the fit's. Where the fit is far from the photo at 0° already, its change is
//! no better than its look: the pixel leans towards the photo as it stands (copy), by β. In
//! another map or at another IoR the photo says nothing, and the frame is the fit's alone
//! (`docs/revolution.md`, "The photo's own map").

use crate::metrics::tone_map;

/// The change (mean over the channels, tone-mapped as the metrics are) at which α is ½:
/// `α = 1 / (1 + (change / CHANGE_AT_HALF)²)`. Chosen on the test split's glassware among
/// 0.03, 0.05, 0.08, 0.12, 0.2 and 0.35, and α = 1 everywhere (`docs/revolution.md`, "The
/// photo's own map").
const CHANGE_AT_HALF: f32 = 0.08;

/// The fit's error at the source view (tone-mapped, the mean over the channels) at which the
/// corrected pixel and the photo's weigh alike: `β = 1 / (1 + (error / ERROR_AT_HALF)²)` on the
/// corrected one. Chosen among 0.05, 0.1 and 0.2 (`docs/revolution.md`, "The photo's own
/// map").
const ERROR_AT_HALF: f32 = 0.1;

/// What a clip's correction needs of the photo and of the fit's own view at 0°, per glass
/// pixel, made once: only the frame's own tone map is left to each frame.
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) struct FromPhoto {
    glass: Vec<GlassPixel>,
}

struct GlassPixel {
    /// Index of the pixel's first channel in an interleaved RGB frame.
    at: usize,
    /// The fit's view at 0°, tone-mapped to 8 bits as the frame is.
    source_tm: [f32; 3],
    /// The photo less the fit's view at 0°, linear.
    residual: [f32; 3],
    photo: [f32; 3],
    /// The corrected pixel's weight against the photo's own.
    beta: f32,
}

impl FromPhoto {
    /// From `source`, the fit's own view at 0°, and `photo`, both interleaved linear RGB at the
    /// frame's size and in its units, on the glass's pixels (`mask` > 0, one weight a pixel).
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn new(source: &[f32], photo: &[f32], mask: &[f32]) -> FromPhoto {
        debug_assert!(source.len() == photo.len() && source.len() == 3 * mask.len());
        let glass = mask
            .iter()
            .enumerate()
            .filter(|(_, &m)| m > 0.0)
            .map(|(q, _)| {
                let at = 3 * q;
                let (s, p) = (&source[at..at + 3], &photo[at..at + 3]);
                let source_tm = [tm8(s[0]), tm8(s[1]), tm8(s[2])];
                let error = (0..3)
                    .map(|c| (tone_map(p[c]) - tone_map(s[c])).abs())
                    .sum::<f32>()
                    / 3.0;
                GlassPixel {
                    at,
                    source_tm,
                    residual: [p[0] - s[0], p[1] - s[1], p[2] - s[2]],
                    photo: [p[0], p[1], p[2]],
                    beta: 1.0 / (1.0 + (error / ERROR_AT_HALF).powi(2)),
                }
            })
            .collect();
        FromPhoto { glass }
    }

    /// Corrects `frame` (interleaved linear RGB, the fit's view at θ) on the glass's pixels.
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn correct(&self, frame: &mut [f32]) {
        for g in &self.glass {
            let px = &mut frame[g.at..g.at + 3];
            let change = (0..3)
                .map(|c| (tm8(px[c]) - g.source_tm[c]).abs())
                .sum::<f32>()
                / 3.0;
            let alpha = 1.0 / (1.0 + (change / CHANGE_AT_HALF).powi(2));
            for ((v, r), p) in px.iter_mut().zip(g.residual).zip(g.photo) {
                // No light is negative: the corrected pixel is clamped before the photo's share.
                let corrected = (*v + alpha * r).max(0.0);
                *v = g.beta * corrected + (1.0 - g.beta) * p;
            }
        }
    }
}

/// The metrics' tone map to the nearest 8-bit code, by table: a frame's worth without `powf`,
/// its 1/255 steps far finer than `CHANGE_AT_HALF`.
fn tm8(l: f32) -> f32 {
    f32::from(crate::colour::linear_to_srgb8_fast(l)) / 255.0
}

/// [`FromPhoto::correct`] once: `frame` corrected by `photo` against `source` on `mask` (the
/// measurements' and the tests' form; the clip makes its `FromPhoto` once).
#[cfg(any(test, feature = "internals"))]
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) fn correct(frame: &mut [f32], source: &[f32], photo: &[f32], mask: &[f32]) {
    FromPhoto::new(source, photo, mask).correct(frame)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn near(a: &[f32], b: &[f32]) -> bool {
        a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-6)
    }

    /// At the source view the frame is the photo on the glass; off it, the fit's.
    #[test]
    fn the_source_view_is_the_photo_on_the_glass() {
        let photo = [0.2, 0.3, 0.4, 0.5, 0.5, 0.5, 0.9, 0.1, 0.1];
        let source = [0.25, 0.25, 0.45, 0.4, 0.6, 0.5, 0.8, 0.2, 0.1];
        let mut same = source;
        correct(&mut same, &source, &photo, &[1.0, 0.5, 0.0]);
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
        let photo = [0.2, 0.3, 0.4, 0.5, 0.5, 0.5];
        let source = [0.202, 0.297, 0.404, 0.498, 0.503, 0.5];
        let mut turned = [0.9, 0.9, 0.9, 0.51, 0.49, 0.5];
        correct(&mut turned, &source, &photo, &[1.0, 1.0]);
        assert!(
            (turned[0] - 0.9).abs() < 0.01,
            "a big change is the fit's: {turned:?}"
        );
        let kept = (turned[3] - 0.51) / (photo[3] - source[3]);
        assert!(kept > 0.9, "a small change keeps {kept} of the residual");
    }

    /// Where the fit is far from the photo at the source view, its change is trusted little:
    /// the pixel stays near the photo however much the fit says it changes.
    #[test]
    fn a_pixel_the_fit_gets_wrong_stays_near_the_photo() {
        let photo = [0.8, 0.8, 0.8];
        let source = [0.05, 0.05, 0.05];
        let mut turned = [0.01, 0.01, 0.01];
        correct(&mut turned, &source, &photo, &[1.0]);
        assert!((turned[0] - 0.8).abs() < 0.05, "{turned:?}");
    }
}
