//! Which orbit angles a `--bounces 2` clip runs the S2 decoder at, and the normals of the
//! frames between them (issue "Speed": the decoder's calls were the clip's critical path, one
//! per frame). The decoder's output moves smoothly with the angle, so it runs at *key* angles
//! a step apart and a frame between two keys takes their normals blended by its place between
//! them (each pixel's N1 and N2 the weighted mean made unit again, the coverage the weighted
//! mean). Keys sit at odd multiples of half the step (±2°, ±6°, ±10° for the default 4°), never at 0°: the
//! source view is S1's, which the decoder's views near it do not continue (blending from it
//! measured 30 dB against decoding at ±1°, from the decoder's ±1° about 47 dB;
//! `benches/README.md`). A frame within `EXACT_DEG` of a key is decoded at its own angle, as
//! before, so a 19-frame clip at whole degrees decodes 6 angles instead of 18 (±2° and ±6° are
//! its own frames) and blends the rest, and a 361-frame clip decodes as often as a 19-frame
//! one. The step is 4° because against full-path truth 2°, 4° and 6° measure the same (the
//! error is the networks', not the blend's), and at 4° a blended frame stays 42–47 dB from
//! its own angle decoded, under the GIF's own quantisation (43 dB); at 6° it is 40–44
//! (`benches/README.md`, "Key angles"). Keys are used only
//! where they take fewer decoder calls than the frames' own angles (`KeyStep::saves_calls`):
//! a single view between keys is decoded at its own angle.

use anyhow::{ensure, Result};

/// The default step between key angles, degrees.
pub const DEFAULT_STEP_DEG: f32 = 4.0;

/// The largest step accepted: the decoder was trained up to 9° from the source view.
pub(crate) const MAX_STEP_DEG: f32 = 9.0;

/// A frame this close to a key (degrees) is decoded at its own angle.
pub(crate) const EXACT_DEG: f32 = 1e-4;

/// The validated step between key angles (degrees, in (0, `MAX_STEP_DEG`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KeyStep(f32);

/// Where a frame's normals come from.
#[cfg_attr(feature = "internals", visibility::make(pub))]
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum KeySource {
    /// The decoder at the frame's own angle.
    Exact,
    /// The keys `a` < `b` around the frame, blended: weight `w` ∈ (0, 1) on `b`.
    Between { a: f32, b: f32, w: f32 },
}

impl KeyStep {
    /// `deg` as a step; 0 means no keys (the decoder at every frame's angle, the paper's way):
    /// `None`. `what` names the value in the error (the CLI passes its flag).
    pub fn new(deg: f32, what: &str) -> Result<Option<Self>> {
        ensure!(
            deg.is_finite() && (0.0..=MAX_STEP_DEG).contains(&deg),
            "{what}: expected 0 (every angle) to {MAX_STEP_DEG} degrees, got {deg}"
        );
        Ok((deg > 0.0).then_some(KeyStep(deg)))
    }

    /// Where the normals of the frame at orbit angle `theta` (finite, not the source view)
    /// come from.
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn source(self, theta: f32) -> KeySource {
        let (s, half) = (self.0, self.0 * 0.5);
        // theta = half + x·s: keys at integer x.
        let x = (theta - half) / s;
        if (x - x.round()).abs() * s <= EXACT_DEG {
            return KeySource::Exact;
        }
        let a = half + x.floor() * s;
        let b = a + s;
        KeySource::Between {
            a,
            b,
            w: ((theta - a) / s).clamp(0.0, 1.0),
        }
    }

    /// Whether decoding at the keys takes fewer decoder calls than decoding each of `angles`
    /// (the frames' orbit angles; 0°, the source view, needs none): a single view at 4°
    /// would otherwise cost the two keys around it instead of one call, and only approximately.
    pub(crate) fn saves_calls(self, angles: &[f32]) -> bool {
        let mut own: Vec<u32> = angles
            .iter()
            .filter(|&&a| a != 0.0)
            .map(|a| a.to_bits())
            .collect();
        own.sort_unstable();
        own.dedup();
        let mut keyed: Vec<u32> = Vec::new();
        for &a in angles.iter().filter(|&&a| a != 0.0) {
            match self.source(a) {
                KeySource::Exact => keyed.push(a.to_bits()),
                KeySource::Between { a, b, .. } => keyed.extend([a.to_bits(), b.to_bits()]),
            }
        }
        keyed.sort_unstable();
        keyed.dedup();
        keyed.len() < own.len()
    }
}

/// The normals and coverage between two keys' (`na`, `ma` at weight 1 − `w`; `nb`, `mb` at
/// `w`): planar N1 then N2 (6 × P values for P pixels, as the decoder gives them) each pixel's
/// weighted mean made unit (a zero mean stays zero), the coverage the weighted mean.
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) fn blend(
    na: &[f32],
    ma: &[f32],
    nb: &[f32],
    mb: &[f32],
    w: f32,
) -> (Vec<f32>, Vec<f32>) {
    let px = ma.len();
    debug_assert!(na.len() == 6 * px && nb.len() == 6 * px && mb.len() == px);
    let mut n: Vec<f32> = na
        .iter()
        .zip(nb)
        .map(|(x, y)| (1.0 - w) * x + w * y)
        .collect();
    for first in [0, 3 * px] {
        let (x, rest) = n[first..first + 3 * px].split_at_mut(px);
        let (y, z) = rest.split_at_mut(px);
        for q in 0..px {
            let len = (x[q] * x[q] + y[q] * y[q] + z[q] * z[q]).sqrt();
            if len > 0.0 {
                (x[q], y[q], z[q]) = (x[q] / len, y[q] / len, z[q] / len);
            }
        }
    }
    (
        n,
        ma.iter()
            .zip(mb)
            .map(|(x, y)| (1.0 - w) * x + w * y)
            .collect(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_are_odd_multiples_of_half_the_step() {
        let s = KeyStep::new(2.0, "key step").unwrap().unwrap();
        for theta in [-9.0, -7.0, -1.0, 1.0, 3.0, 9.0, 11.0, 1.00005] {
            assert_eq!(s.source(theta), KeySource::Exact, "{theta}");
        }
        assert_eq!(
            s.source(2.0),
            KeySource::Between {
                a: 1.0,
                b: 3.0,
                w: 0.5
            }
        );
        assert_eq!(
            s.source(-8.0),
            KeySource::Between {
                a: -9.0,
                b: -7.0,
                w: 0.5
            }
        );
        // Across the source view: from the decoder's −1° to its +1°.
        assert_eq!(
            s.source(0.5),
            KeySource::Between {
                a: -1.0,
                b: 1.0,
                w: 0.75
            }
        );
        assert_eq!(
            s.source(-0.05),
            KeySource::Between {
                a: -1.0,
                b: 1.0,
                w: 0.475
            }
        );
        let s3 = KeyStep::new(3.0, "f").unwrap().unwrap();
        assert_eq!(s3.source(1.5), KeySource::Exact);
        assert_eq!(
            s3.source(3.0),
            KeySource::Between {
                a: 1.5,
                b: 4.5,
                w: 0.5
            }
        );
    }

    #[test]
    fn keys_are_used_only_where_they_save_decoder_calls() {
        let s = KeyStep::new(2.0, "key step").unwrap().unwrap();
        let clip: Vec<f32> = (-9..=9).map(|k| k as f32).collect();
        assert!(s.saves_calls(&clip), "19 frames: 10 keys against 18 angles");
        let fine: Vec<f32> = (0..=360).map(|k| -9.0 + 0.05 * k as f32).collect();
        assert!(s.saves_calls(&fine));
        assert!(
            !s.saves_calls(&[4.0]),
            "one view between keys: one call, not two"
        );
        assert!(
            !s.saves_calls(&[0.0, 4.0, 4.0, 4.0]),
            "an IoR sweep at one view"
        );
        assert!(!s.saves_calls(&[0.0]));
        assert!(!s.saves_calls(&[2.0, 4.0]), "two views need three keys");
    }

    #[test]
    fn a_step_is_validated_and_zero_means_every_angle() {
        assert_eq!(KeyStep::new(0.0, "key step").unwrap(), None);
        for bad in [-1.0, f32::NAN, f32::INFINITY, 9.5] {
            let e = KeyStep::new(bad, "key step").unwrap_err().to_string();
            assert!(e.contains("key step") && e.contains("degrees"), "{e}");
        }
    }

    #[test]
    fn a_blend_is_unit_and_ends_at_its_keys() {
        // Two pixels, planar (N1 x, y, z then N2 x, y, z, two values each): pixel 0's N1 +x
        // and N2 −z, pixel 1's +y and +x; at the second key pixel 0's are +y, +y and pixel
        // 1's +z, −y.
        let na = [1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, -1.0, 0.0];
        let nb = [0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, -1.0, 0.0, 0.0];
        let (ma, mb) = ([1.0, 0.0], [0.0, 1.0]);
        let (n, m) = blend(&na, &ma, &nb, &mb, 0.25);
        assert_eq!(m, vec![0.75, 0.25]);
        for first in [0, 6] {
            for q in 0..2 {
                let v = glam::Vec3::new(n[first + q], n[first + 2 + q], n[first + 4 + q]);
                assert!((v.length() - 1.0).abs() < 1e-6, "{v}");
            }
        }
        // Pixel 0's N1 from +x toward +y: a quarter of the way in weight.
        assert!(
            (n[0] - 0.75 / 0.625f32.sqrt()).abs() < 1e-6
                && (n[2] - 0.25 / 0.625f32.sqrt()).abs() < 1e-6,
            "{n:?}"
        );
        assert_eq!(blend(&na, &ma, &nb, &mb, 0.0), (na.to_vec(), ma.to_vec()));
        // Opposite normals at w = ½ cancel: the zero stays zero, no NaN.
        let (z, _) = blend(&[1.0; 12], &ma, &[-1.0; 12], &mb, 0.5);
        assert!(z.iter().all(|&x| x == 0.0));
    }
}
