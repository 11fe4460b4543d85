//! Colour conversions (DESIGN §2 "Colour"): everything inside the program is linear radiance
//! in f32; PNG/JPEG inputs are sRGB-encoded and decoded here; 8-bit outputs are
//! `sRGB_OETF(clamp(x))`, with exposure already applied by the renderer.

/// The sRGB electro-optical transfer function: encoded value in [0, 1] → linear.
pub fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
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
pub fn linear_to_srgb8(l: f32) -> u8 {
    let c = crate::fastmath::clamp_nan_low(l, 0.0, 1.0);
    (linear_to_srgb(c) * 255.0 + 0.5) as u8
}

/// Linear values of the 256 8-bit sRGB codes, so decoding an 8-bit image is a table lookup.
pub fn srgb8_table() -> [f32; 256] {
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

    #[test]
    fn clamps_and_clears_nan() {
        assert_eq!(linear_to_srgb8(f32::NAN), 0);
        assert_eq!(linear_to_srgb8(-3.0), 0);
        assert_eq!(linear_to_srgb8(7.0), 255);
        assert_eq!(linear_to_srgb8(f32::INFINITY), 255);
    }
}
