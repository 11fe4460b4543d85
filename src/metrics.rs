//! Image error measures (docs/design.md "Metrics"): PSNR and SSIM on the 8-bit-equivalent tone-mapped image,
//! `sRGB_OETF(clamp(x))` in [0, 1] without quantisation, over the full frame or over a mask.

use crate::colour::linear_to_srgb;

/// The tone map every image metric is computed on.
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) fn tone_map(x: f32) -> f32 {
    linear_to_srgb(crate::fastmath::clamp_nan_low(x, 0.0, 1.0))
}

/// PSNR in dB (data range 1) between two interleaved linear RGB images, each value
/// tone-mapped first; `mask` (one weight per pixel, coverage in [0, 1]) restricts it to the
/// object. Infinite when the images are equal, NaN when the mask is empty.
#[cfg(any(test, feature = "internals"))]
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) fn psnr(a: &[f32], b: &[f32], mask: Option<&[f32]>) -> f64 {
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

/// SSIM (docs/design.md "Metrics": Gaussian window 11, σ 1.5, K1 0.01, K2 0.03, data range 1) between two
/// interleaved linear RGB `width`×`height` images, tone-mapped first: the SSIM map of each
/// channel (image edges reflected, as `models/train/evaluate.py::ssim` pads), averaged over the
/// channels and over the pixels weighted by `mask` (coverage; `None`: the whole frame). NaN when
/// the mask is empty.
#[cfg(any(test, feature = "internals"))]
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) fn ssim(a: &[f32], b: &[f32], width: usize, height: usize, mask: Option<&[f32]>) -> f64 {
    assert!(
        a.len() == b.len() && a.len() == 3 * width * height,
        "ssim: images of different sizes"
    );
    let g: Vec<f64> = {
        let w: Vec<f64> = (-5..=5)
            .map(|i: i32| (-(i * i) as f64 / (2.0 * 1.5 * 1.5)).exp())
            .collect();
        let sum: f64 = w.iter().sum();
        w.into_iter().map(|v| v / sum).collect()
    };
    // Reflect without repeating the edge (numpy/torch "reflect"): -1 → 1, n → n − 2.
    let reflect = |i: i64, n: usize| -> usize {
        let n = n as i64;
        let i = if i < 0 { -i } else { i };
        (if i >= n { 2 * (n - 1) - i } else { i }).clamp(0, n - 1) as usize
    };
    let blur = |x: &[f64]| -> Vec<f64> {
        let mut rows = vec![0.0; x.len()];
        for y in 0..height {
            for i in 0..width {
                rows[y * width + i] = (0..11)
                    .map(|k| g[k] * x[y * width + reflect(i as i64 + k as i64 - 5, width)])
                    .sum();
            }
        }
        let mut out = vec![0.0; x.len()];
        for y in 0..height {
            for i in 0..width {
                out[y * width + i] = (0..11)
                    .map(|k| g[k] * rows[reflect(y as i64 + k as i64 - 5, height) * width + i])
                    .sum();
            }
        }
        out
    };
    let (c1, c2) = (0.01f64 * 0.01, 0.03f64 * 0.03);
    let (mut total, mut weight) = (0.0f64, 0.0f64);
    for c in 0..3 {
        let x: Vec<f64> = a
            .iter()
            .skip(c)
            .step_by(3)
            .map(|&v| tone_map(v) as f64)
            .collect();
        let y: Vec<f64> = b
            .iter()
            .skip(c)
            .step_by(3)
            .map(|&v| tone_map(v) as f64)
            .collect();
        let (mx, my) = (blur(&x), blur(&y));
        let sxx = blur(&x.iter().map(|v| v * v).collect::<Vec<_>>());
        let syy = blur(&y.iter().map(|v| v * v).collect::<Vec<_>>());
        let sxy = blur(&x.iter().zip(&y).map(|(p, q)| p * q).collect::<Vec<_>>());
        for p in 0..width * height {
            let m = mask.map_or(1.0, |m| m[p] as f64);
            if m <= 0.0 {
                continue;
            }
            let (vx, vy, cxy) = (
                sxx[p] - mx[p] * mx[p],
                syy[p] - my[p] * my[p],
                sxy[p] - mx[p] * my[p],
            );
            let s = ((2.0 * mx[p] * my[p] + c1) * (2.0 * cxy + c2))
                / ((mx[p] * mx[p] + my[p] * my[p] + c1) * (vx + vy + c2));
            total += m * s;
            weight += m;
        }
    }
    if weight == 0.0 {
        f64::NAN
    } else {
        total / weight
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

    #[test]
    fn ssim_of_constant_images_is_the_luminance_term_and_one_for_equal_images() {
        let (w, h) = (16, 12);
        let (ta, tb) = (0.8f64, 0.5f64);
        let a = vec![crate::colour::srgb_to_linear(ta as f32); 3 * w * h];
        let b = vec![crate::colour::srgb_to_linear(tb as f32); 3 * w * h];
        // No variance: SSIM = (2·μa·μb + C1) / (μa² + μb² + C1) at every pixel.
        let c1 = 1e-4;
        let want = (2.0 * ta * tb + c1) / (ta * ta + tb * tb + c1);
        assert!(
            (ssim(&a, &b, w, h, None) - want).abs() < 1e-4,
            "{} vs {want}",
            ssim(&a, &b, w, h, None)
        );
        let noisy: Vec<f32> = (0..3 * w * h)
            .map(|k| ((k * 7919) % 101) as f32 / 100.0)
            .collect();
        assert!((ssim(&noisy, &noisy, w, h, None) - 1.0).abs() < 1e-9);
        let mut other = noisy.clone();
        other[3 * (5 * w + 5)] += 0.5;
        let (full, masked) = (
            ssim(&noisy, &other, w, h, None),
            ssim(&noisy, &other, w, h, Some(&vec![1.0; w * h])),
        );
        assert!(
            full < 1.0
                && (full - masked).abs() < 1e-12
                && (full - ssim(&other, &noisy, w, h, None)).abs() < 1e-12,
            "symmetric, below 1"
        );
        assert!(ssim(&noisy, &other, w, h, Some(&vec![0.0; w * h])).is_nan());
    }
}
