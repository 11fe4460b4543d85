//! Branch-free polynomial `atan2` and `acos` for the renderer's lanes.
//!
//! libm's `atan2f`/`acosf` are calls the compiler cannot vectorise; these are plain
//! arithmetic and selects, so a loop over a lane of pixels becomes SIMD code. Coefficients are
//! minimax fits (Lawson's algorithm on 20 001 Chebyshev nodes, degree 13 odd for atan on
//! [0, 1], degree 6 times `sqrt(1 − x)` for acos on [0, 1]). Measured maximum errors in f32
//! (test `max_errors_are_as_documented`, against f64): atan2 ≤ 6e-7 rad (f32 spacing near π is
//! 2.4e-7), acos ≤ 5e-7 rad — about 1/20 000
//! of a texel of a 512-wide environment map.

use std::f32::consts::{FRAC_PI_2, PI};

/// Documented bound on `|atan2(y, x) − std atan2|`, radians.
#[cfg(test)]
pub(crate) const ATAN2_MAX_ERR: f32 = 6e-7;
/// Documented bound on `|acos(x) − std acos|`, radians.
#[cfg(test)]
pub(crate) const ACOS_MAX_ERR: f32 = 5e-7;

#[allow(clippy::excessive_precision)] // the fitted values; f32 rounds them
const ATAN: [f32; 7] = [
    0.999_996_36,
    -0.333_178_03,
    0.198_102_91,
    -0.132_397_49,
    0.079_706_99,
    -0.033_657_267,
    0.006_824_931,
];

#[allow(clippy::excessive_precision)]
const ACOS: [f32; 7] = [
    1.570_796_2,
    -0.214_590_58,
    0.088_828_98,
    -0.049_164_097,
    0.027_691_143,
    -0.011_932_964,
    0.002_586_033,
];

/// `x` clamped to [lo, hi] with NaN mapped to `lo` (`f32::clamp` would keep the NaN):
/// `max` returns its non-NaN operand.
#[inline(always)]
#[allow(clippy::manual_clamp)]
pub(crate) fn clamp_nan_low(x: f32, lo: f32, hi: f32) -> f32 {
    x.max(lo).min(hi)
}

/// `c[0] + c[1]·x + … + c[N−1]·x^(N−1)` by Horner's rule (a constant-length loop, unrolled
/// by the compiler).
#[inline(always)]
fn horner<const N: usize>(c: &[f32; N], x: f32) -> f32 {
    let mut p = c[N - 1];
    for k in (0..N - 1).rev() {
        p = p * x + c[k];
    }
    p
}

/// `atan2(y, x)` in (−π, π]; finite for every finite input including (0, 0), which gives 0
/// or ±π like libm's signed-zero rules would, up to the sign of zero.
#[cfg_attr(feature = "internals", visibility::make(pub))]
#[inline(always)]
pub(crate) fn atan2(y: f32, x: f32) -> f32 {
    let ax = x.abs();
    let ay = y.abs();
    let hi = ax.max(ay);
    let lo = ax.min(ay);
    // hi = 0 only at the origin; any finite quotient works there since lo = 0.
    let a = lo / hi.max(f32::MIN_POSITIVE);
    let r = horner(&ATAN, a * a) * a;
    let r = if ay > ax { FRAC_PI_2 - r } else { r };
    let r = if x < 0.0 { PI - r } else { r };
    if y < 0.0 {
        -r
    } else {
        r
    }
}

/// `acos(x)` for x in [−1, 1]; inputs outside are clamped and NaN gives π, so it never
/// returns NaN.
#[cfg_attr(feature = "internals", visibility::make(pub))]
#[inline(always)]
pub(crate) fn acos(x: f32) -> f32 {
    let x = clamp_nan_low(x, -1.0, 1.0);
    let a = x.abs();
    let r = horner(&ACOS, a) * (1.0 - a).sqrt();
    if x < 0.0 {
        PI - r
    } else {
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn max_errors_are_as_documented() {
        let mut worst_atan = 0.0_f64;
        let n = 200_000;
        for k in 0..n {
            let phi = (k as f64 / n as f64) * 2.0 * std::f64::consts::PI - std::f64::consts::PI;
            for r in [1e-3_f32, 1.0, 7.5] {
                let (y, x) = ((phi.sin() as f32) * r, (phi.cos() as f32) * r);
                let want = (y as f64).atan2(x as f64);
                let mut e = (atan2(y, x) as f64 - want).abs();
                // ±π are the same direction.
                e = e.min((e - 2.0 * std::f64::consts::PI).abs());
                worst_atan = worst_atan.max(e);
            }
        }
        let mut worst_acos = 0.0_f64;
        for k in 0..=n {
            let x = -1.0 + 2.0 * k as f32 / n as f32;
            worst_acos = worst_acos.max((acos(x) as f64 - (x as f64).acos()).abs());
        }
        assert!(
            worst_atan <= ATAN2_MAX_ERR as f64,
            "atan2 max error {worst_atan:e}"
        );
        assert!(
            worst_acos <= ACOS_MAX_ERR as f64,
            "acos max error {worst_acos:e}"
        );
    }

    #[test]
    fn special_values_are_finite() {
        assert_eq!(atan2(0.0, 0.0), 0.0);
        assert!((atan2(0.0, -1.0) - PI).abs() < 1e-6);
        assert!((atan2(1.0, 0.0) - FRAC_PI_2).abs() < 1e-6);
        assert!((atan2(-1.0, 0.0) + FRAC_PI_2).abs() < 1e-6);
        assert_eq!(acos(1.0), 0.0);
        assert!((acos(-1.0) - PI).abs() < 1e-6);
        assert!(acos(f32::NAN).is_finite());
        assert!(acos(1.5).is_finite() && acos(-1.5).is_finite());
    }
}
