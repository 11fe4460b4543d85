//! Sanitising a map's texels (the module's "Sanitising" rule): a [`Survey`] over every texel
//! first (the counts, each channel's largest finite value, the mean blue), then a
//! [`Sanitiser`] that replaces each texel, and the [`Sanitized`] counts the caller warns with.
//! Kept apart from the map's sampling and mip levels because two builders use it alike: the
//! whole-map one ([`EnvMap::from_rgb`](super::EnvMap::from_rgb) and the others) and the
//! reduced reader (`stream.rs`), which surveys and replaces rows as they arrive.

/// What sanitising learns from a first look at every texel: the counts, each channel's
/// largest finite value and the map's mean blue (for the blue-sun threshold).
#[derive(Debug, Default)]
pub(super) struct Survey {
    report: Sanitized,
    max_finite: [f32; 3],
    blue_sum: f64,
    texels: usize,
}

impl Survey {
    pub(super) fn add(&mut self, p: [f32; 3]) {
        for (c, &s) in p.iter().enumerate() {
            self.report.nan += s.is_nan() as usize;
            self.report.pos_inf += (s == f32::INFINITY) as usize;
            self.report.negative += (s < 0.0) as usize;
            self.max_finite[c] = if s.is_finite() && s > self.max_finite[c] {
                s
            } else {
                self.max_finite[c]
            };
        }
        self.blue_sum += if p[2].is_finite() && p[2] > 0.0 {
            p[2] as f64
        } else {
            0.0
        };
        self.texels += 1;
    }

    pub(super) fn sanitiser(self) -> Sanitiser {
        let blue_sun = 16.0 * (self.blue_sum / self.texels.max(1) as f64) as f32;
        Sanitiser {
            report: Sanitized {
                blue_sun: 0,
                ..self.report
            },
            max_finite: self.max_finite,
            blue_sun,
        }
    }
}

/// The second look: each texel made finite, non-negative and, if a blue sun, grey.
#[derive(Debug)]
pub(super) struct Sanitiser {
    pub(super) report: Sanitized,
    max_finite: [f32; 3],
    blue_sun: f32,
}

impl Sanitiser {
    pub(super) fn texel(&mut self, p: [f32; 3]) -> [f32; 4] {
        let mut t = [0.0; 4];
        for c in 0..3 {
            let s = if p[c] == f32::INFINITY {
                self.max_finite[c]
            } else {
                p[c]
            };
            // Negative and NaN both fail `s >= 0`.
            t[c] = if s >= 0.0 { s } else { 0.0 };
        }
        if is_blue_sun(t, self.blue_sun) {
            self.report.blue_sun += 1;
            t[0] = t[2];
            t[1] = t[2];
        }
        t
    }
}

/// A texel far brighter than the map's average blue (`threshold`) with red and green under
/// 5 % of its blue: the DWAB-decoded sun texels of some Poly Haven maps (docs/design.md "Environment maps"), which
/// are made grey at their blue value.
fn is_blue_sun(t: [f32; 4], threshold: f32) -> bool {
    t[2] > threshold && t[2] > 1.0 && t[0].max(t[1]) < 0.05 * t[2]
}

/// Texel counts replaced while sanitising a map.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct Sanitized {
    pub nan: usize,
    pub pos_inf: usize,
    pub negative: usize,
    /// Pure-blue sun texels made grey.
    pub blue_sun: usize,
}

impl Sanitized {
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn total(&self) -> usize {
        self.nan + self.pos_inf + self.negative + self.blue_sun
    }

    /// The one-line warning to print, or `None` when nothing was replaced.
    pub fn warning(&self, what: &str) -> Option<String> {
        (self.total() > 0).then(|| {
            format!(
                "warning: {what}: replaced {} NaN sample(s) with 0, {} +Inf with the channel's largest finite value, {} negative with 0, {} pure-blue sun texel(s) with grey",
                self.nan, self.pos_inf, self.negative, self.blue_sun
            )
        })
    }
}
