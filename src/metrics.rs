//! Image error measures (DESIGN §6): PSNR on the 8-bit-equivalent tone-mapped image,
//! `sRGB_OETF(clamp(x))` in [0, 1] without quantisation, over the full frame or over a mask.

use crate::colour::linear_to_srgb;

/// The tone map every image metric is computed on.
pub fn tone_map(x: f32) -> f32 {
    linear_to_srgb(crate::fastmath::clamp_nan_low(x, 0.0, 1.0))
}

/// PSNR in dB (data range 1) between two interleaved linear RGB images, each value
/// tone-mapped first; `mask` (one weight per pixel, coverage in [0, 1]) restricts it to the
/// object. Infinite when the images are equal, NaN when the mask is empty.
pub fn psnr(a: &[f32], b: &[f32], mask: Option<&[f32]>) -> f64 {
    assert_eq!(a.len(), b.len(), "psnr: images of different sizes");
    let (mut se, mut w) = (0.0_f64, 0.0_f64);
    for (k, (pa, pb)) in a.chunks_exact(3).zip(b.chunks_exact(3)).enumerate() {
        let m = mask.map_or(1.0, |m| m[k] as f64);
        if m <= 0.0 {
            continue;
        }
        for c in 0..3 {
            let d = (tone_map(pa[c]) - tone_map(pb[c])) as f64;
            se += m * d * d;
        }
        w += 3.0 * m;
    }
    if w == 0.0 {
        return f64::NAN;
    }
    let mse = se / w;
    if mse == 0.0 {
        f64::INFINITY
    } else {
        -10.0 * mse.log10()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn psnr_of_a_known_offset() {
        // Tone-mapped values 1.0 vs ~0.9: linear inputs chosen so the sRGB values differ by 0.1.
        let a = vec![1.0_f32; 30];
        let lin = crate::colour::srgb_to_linear(0.9);
        let b = vec![lin; 30];
        let p = psnr(&a, &b, None);
        assert!((p - 20.0).abs() < 1e-3, "{p}");
        assert_eq!(psnr(&a, &a, None), f64::INFINITY);
        // A mask that keeps only equal pixels gives infinity; an empty one NaN.
        let mut c = a.clone();
        c[0] = 0.0;
        let mut m = vec![1.0_f32; 10];
        m[0] = 0.0;
        assert_eq!(psnr(&a, &c, Some(&m)), f64::INFINITY);
        assert!(psnr(&a, &c, Some(&[0.0; 10])).is_nan());
    }
}
