//! Colour conversions (docs/design.md "Colour"): everything inside the program is linear radiance
//! in f32; PNG/JPEG inputs are sRGB-encoded and decoded here; 8-bit outputs are
//! `sRGB_OETF(clamp(x))`, with exposure already applied by the renderer.

/// The sRGB electro-optical transfer function: encoded value in [0, 1] → linear.
pub(crate) fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// Knots of [`srgb_to_linear_fast`]'s table over [0, 1].
const DECODE_KNOTS: usize = 4096;

/// [`srgb_to_linear`] of `c` in [0, 1] (clamped), by a table of [`DECODE_KNOTS`] + 1 knots and
/// linear interpolation between them: within 1e-6 of it (test
/// `the_fast_decoding_follows_the_function`), without `powf`.
pub(crate) fn srgb_to_linear_fast(c: f32) -> f32 {
    static TABLE: std::sync::OnceLock<Vec<f32>> = std::sync::OnceLock::new();
    let t = TABLE.get_or_init(|| {
        (0..=DECODE_KNOTS)
            .map(|k| srgb_to_linear(k as f32 / DECODE_KNOTS as f32))
            .collect()
    });
    let x = crate::fastmath::clamp_nan_low(c, 0.0, 1.0) * DECODE_KNOTS as f32;
    let k = (x as usize).min(DECODE_KNOTS - 1);
    let f = x - k as f32;
    t[k] + f * (t[k + 1] - t[k])
}

/// The sRGB opto-electronic transfer function: linear in [0, 1] → encoded.
pub fn linear_to_srgb(l: f32) -> f32 {
    if l <= 0.003_130_8 {
        12.92 * l
    } else {
        1.055 * l.powf(1.0 / 2.4) - 0.055
    }
}

/// Tone-maps one linear value to an 8-bit sRGB code: clamp to [0, 1] (NaN → 0), encode, round.
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) fn linear_to_srgb8(l: f32) -> u8 {
    let c = crate::fastmath::clamp_nan_low(l, 0.0, 1.0);
    (linear_to_srgb(c) * 255.0 + 0.5) as u8
}

/// Bins of the coarse table of [`Srgb8Table`] over [0, 1]: fine enough that a bin and the one
/// before it span less than one code anywhere (the OETF's steepest slope, 12.92 at 0, times
/// 255 · 2 / 65536 is 0.1), so [`Srgb8Table::encode`] steps up at most once, without a loop
/// (a 480×360 frame's encoding 1.68 ms with 4096 bins and a loop, 1.24 ms so, `cargo bench
/// --bench gif -- srgb8_one_frame`). 64 KiB.
const SRGB8_BINS: usize = 65536;

/// [`linear_to_srgb8`] by table lookup, equal to it for every `f32` (checked for every value
/// in [0, 1] by the ignored test `the_table_equals_the_function_everywhere`, and on a stride
/// and around every threshold in every run). Encoding a frame for an 8-bit output called
/// `powf` per channel, most of what the GIF/MP4/PNG sinks spent per frame; a table of the
/// 255 code thresholds, found with the function itself, gives the same bytes without it.
struct Srgb8Table {
    /// `threshold[k]`: the least value whose code is above `k` (`+∞` for 255).
    threshold: [f32; 256],
    /// The code of the start of each bin, or of the bin before (never above the code of a
    /// value in the bin, so the walk up `threshold` only goes forwards).
    start: Vec<u8>,
}

impl Srgb8Table {
    fn new() -> Srgb8Table {
        let mut threshold = [f32::INFINITY; 256];
        for (k, t) in threshold.iter_mut().enumerate().take(255) {
            // Positive floats are ordered as their bit patterns: binary search between 0 and 1.
            let (mut lo, mut hi) = (0f32.to_bits(), 1f32.to_bits());
            while lo < hi {
                let mid = lo + (hi - lo) / 2;
                if linear_to_srgb8(f32::from_bits(mid)) as usize > k {
                    hi = mid;
                } else {
                    lo = mid + 1;
                }
            }
            *t = f32::from_bits(lo);
        }
        let start = (0..=SRGB8_BINS)
            .map(|b| linear_to_srgb8(b.saturating_sub(1) as f32 / SRGB8_BINS as f32))
            .collect();
        Srgb8Table { threshold, start }
    }

    #[inline]
    fn encode(&self, l: f32) -> u8 {
        let c = crate::fastmath::clamp_nan_low(l, 0.0, 1.0);
        let k = self.start[(c * SRGB8_BINS as f32) as usize] as usize;
        // One step up at most: no bin pair holds two thresholds (see `SRGB8_BINS`).
        (k + (c >= self.threshold[k]) as usize) as u8
    }
}

fn srgb8_table_encoder() -> &'static Srgb8Table {
    static TABLE: std::sync::OnceLock<Srgb8Table> = std::sync::OnceLock::new();
    TABLE.get_or_init(Srgb8Table::new)
}

/// [`linear_to_srgb8`] of one value, by table: the same code without `powf`.
pub(crate) fn linear_to_srgb8_fast(l: f32) -> u8 {
    srgb8_table_encoder().encode(l)
}

/// [`linear_to_srgb8`] of every value of `linear`, appended to `out`: the same bytes, by table.
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) fn linear_to_srgb8_into(linear: &[f32], out: &mut Vec<u8>) {
    let table = srgb8_table_encoder();
    out.extend(linear.iter().map(|&v| table.encode(v)));
}

/// Linear values of the 256 8-bit sRGB codes, so decoding an 8-bit image is a table lookup.
pub(crate) fn srgb8_table() -> [f32; 256] {
    let mut t = [0.0; 256];
    for (i, v) in t.iter_mut().enumerate() {
        *v = srgb_to_linear(i as f32 / 255.0);
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_every_8bit_code() {
        let t = srgb8_table();
        for (i, &l) in t.iter().enumerate() {
            assert_eq!(linear_to_srgb8(l) as usize, i);
        }
    }

    fn table_agrees(v: f32) {
        let mut out = Vec::new();
        linear_to_srgb8_into(&[v], &mut out);
        assert_eq!(
            out[0],
            linear_to_srgb8(v),
            "value {v:e} (bits {:#x})",
            v.to_bits()
        );
    }

    #[test]
    fn the_table_equals_the_function_on_a_stride_and_at_every_threshold() {
        let (one, table) = (1f32.to_bits(), srgb8_table_encoder());
        (0..=one)
            .step_by(997)
            .for_each(|b| table_agrees(f32::from_bits(b)));
        for &t in &table.threshold[..255] {
            (t.to_bits().saturating_sub(64)..t.to_bits() + 64)
                .for_each(|b| table_agrees(f32::from_bits(b)));
        }
        for v in [
            f32::NAN,
            -0.0,
            -1.0,
            f32::NEG_INFINITY,
            1.0,
            1.0 + f32::EPSILON,
            3.5,
            f32::INFINITY,
            f32::MIN_POSITIVE,
            1e-45,
        ] {
            table_agrees(v);
        }
    }

    /// Every f32 in [0, 1] (about 10⁹ values; 39 s here, passed): `cargo test --release --lib -- --ignored the_table`.
    #[test]
    #[ignore]
    fn the_table_equals_the_function_everywhere() {
        (0..=1f32.to_bits()).for_each(|b| table_agrees(f32::from_bits(b)));
    }

    #[test]
    fn the_fast_decoding_follows_the_function() {
        for k in 0..=100_000 {
            let c = k as f32 / 100_000.0;
            let (a, b) = (srgb_to_linear_fast(c), srgb_to_linear(c));
            assert!((a - b).abs() <= 1e-6, "{c}: {a} against {b}");
        }
        assert_eq!(srgb_to_linear_fast(2.0), 1.0);
        assert_eq!(srgb_to_linear_fast(-1.0), 0.0);
    }

    #[test]
    fn clamps_and_clears_nan() {
        assert_eq!(linear_to_srgb8(f32::NAN), 0);
        assert_eq!(linear_to_srgb8(-3.0), 0);
        assert_eq!(linear_to_srgb8(7.0), 255);
        assert_eq!(linear_to_srgb8(f32::INFINITY), 255);
    }
}
