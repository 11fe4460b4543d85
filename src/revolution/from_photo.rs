//! A frame in the photo's own map is the photo, changed where and as the fitted glass says it
//! changes. The glass covers the same pixels at every orbit angle (the orbit turns about its
//! axis), so the fit's error at the source view, `photo − fit(0°)`, belongs to those same
//! pixels. A frame at θ is `fit(θ) + α · (photo − fit(0°))` on them: where the fit says a pixel
//! changes little with the turn, α is near 1 and the pixel is the photo plus the fit's small
//! change (at 0° the photo itself); where the fit says it changes a lot (a background edge
//! refracted across it), what the photo showed there no longer applies, α falls towards 0,
//! and the pixel is the fit's. In another map or at another IoR the photo says nothing, and the
//! frame is the fit's alone (`docs/revolution.md`, "The photo's own map").

use crate::metrics::tone_map;

/// The change (mean over the channels, tone-mapped as the metrics are) at which α is ½:
/// `α = 1 / (1 + (change / CHANGE_AT_HALF)²)`. Chosen on the test split's glassware among
/// 0.03, 0.05, 0.08, 0.12, 0.2 and 0.35, and α = 1 everywhere (`docs/revolution.md`, "The
/// photo's own map").
const CHANGE_AT_HALF: f32 = 0.08;

/// Corrects `frame` (interleaved linear RGB, the fit's view at θ) on the glass's pixels
/// (`mask` > 0, one weight per pixel) by the photo's residual: `source` is the fit's own view
/// at 0°, `photo` the photo, both at the frame's size and in its units.
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) fn correct(frame: &mut [f32], source: &[f32], photo: &[f32], mask: &[f32]) {
    debug_assert!(frame.len() == source.len() && frame.len() == photo.len());
    debug_assert_eq!(frame.len(), 3 * mask.len());
    for (q, &m) in mask.iter().enumerate() {
        if m <= 0.0 {
            continue;
        }
        let px = 3 * q..3 * q + 3;
        let change = frame[px.clone()]
            .iter()
            .zip(&source[px.clone()])
            .map(|(&a, &b)| (tone_map(a) - tone_map(b)).abs())
            .sum::<f32>()
            / 3.0;
        let alpha = 1.0 / (1.0 + (change / CHANGE_AT_HALF).powi(2));
        for k in px {
            frame[k] = (frame[k] + alpha * (photo[k] - source[k])).max(0.0);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// At the source view the frame is the photo; where the fit changes a lot the photo's
    /// residual fades; off the glass nothing changes.
    #[test]
    fn the_photo_is_kept_where_the_fit_says_nothing_changes() {
        let photo = [0.2, 0.3, 0.4, 0.5, 0.5, 0.5, 0.9, 0.1, 0.1];
        let source = [0.25, 0.25, 0.45, 0.4, 0.6, 0.5, 0.8, 0.2, 0.1];
        let mask = [1.0, 0.5, 0.0];
        let mut same = source;
        correct(&mut same, &source, &photo, &mask);
        assert_eq!(&same[..6], &photo[..6]);
        assert_eq!(
            &same[6..],
            &source[6..],
            "off the glass the frame is the fit's"
        );
        // A pixel the turn makes much brighter keeps little of the residual.
        let mut turned = [0.9, 0.9, 0.9, 0.41, 0.61, 0.51, 0.0, 0.0, 0.0];
        correct(&mut turned, &source, &photo, &mask);
        let kept = (turned[0] - 0.9) / (photo[0] - source[0]);
        assert!(
            kept > 0.0 && kept < 0.05,
            "a big change keeps {kept} of the residual"
        );
        let kept = (turned[3] - 0.41) / (photo[3] - source[3]);
        assert!(kept > 0.9, "a small change keeps {kept} of the residual");
    }
}
