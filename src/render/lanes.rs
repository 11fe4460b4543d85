//! The rendering layer's kernel: [`LANES`] pixels of a row at a time, structure of arrays.
//!
//! The per-pixel geometry (ray, normalisation, reflection, two refractions, Fresnel,
//! camera → world, direction → (u, v)) is one branch-free loop over fixed-size arrays, which
//! LLVM turns into SIMD code; the environment lookups that follow are scalar gathers, done
//! only for the terms a pixel needs (none of the object terms for background pixels, no
//! background term for fully covered ones, no refracted term when its weight is 0). The
//! kernel is compiled twice, for the baseline target and, on x86-64, with AVX2 enabled, and
//! [`select_kernel`] picks one at run time. No FMA contraction happens in either, so both
//! give the same bits. The formulas are those of [`super::reference`], in the same order.

use super::{MathMode, RenderInputs, TirShading};
use crate::camera::Camera;
use crate::envmap::EnvLevel;
use crate::fastmath;
use crate::normals::NormalMaps;
use crate::optics::fresnel_from_cosines;
use std::f32::consts::{PI, TAU};

/// Pixels per lane group: 8 f32 = one AVX register.
pub const LANES: usize = 8;
type Lane = [f32; LANES];

/// Per-frame constants for the kernel.
pub struct Prepared<'a> {
    normals: &'a NormalMaps,
    camera: &'a Camera,
    env: &'a EnvLevel,
    yaw_u: f32,
    /// Camera-to-world matrix, column-major (x axis, y axis, z axis).
    m: [f32; 9],
    /// `a_i` of every column, padded with zeros to a whole number of lanes.
    ndc_x: Vec<f32>,
    eta_in: f32,
    ior: f32,
    exposure: f32,
    reflect_inside: bool,
}

impl<'a> Prepared<'a> {
    pub fn new(inp: &RenderInputs<'a>) -> Self {
        let w = inp.camera.width;
        let mut ndc_x = vec![0.0; w.div_ceil(LANES) * LANES];
        for (i, a) in ndc_x.iter_mut().enumerate().take(w) {
            *a = inp.camera.ndc_x(i);
        }
        Prepared {
            normals: inp.normals,
            camera: inp.camera,
            env: inp.env.level(inp.level),
            yaw_u: inp.env.yaw_u(),
            m: inp.camera.to_world.to_cols_array(),
            ndc_x,
            eta_in: 1.0 / inp.params.ior,
            ior: inp.params.ior,
            exposure: inp.params.exposure,
            reflect_inside: inp.params.tir == TirShading::ReflectInside,
        }
    }
}

/// A band kernel: shades the rows starting at `j0` into `rgb` (3 floats a pixel) and `err`.
pub type Kernel = fn(&Prepared, usize, &mut [f32], &mut [u8]);

/// The fastest kernel this CPU runs, for `math`.
pub fn select_kernel(math: MathMode) -> Kernel {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        return match math {
            MathMode::Exact => avx2::band_exact,
            MathMode::Fast => avx2::band_fast,
        };
    }
    match math {
        MathMode::Exact => band::<false>,
        MathMode::Fast => band::<true>,
    }
}

/// The portable kernel, exposed so benches and tests can compare it with the dispatched one.
pub fn portable_kernel(math: MathMode) -> Kernel {
    match math {
        MathMode::Exact => band::<false>,
        MathMode::Fast => band::<true>,
    }
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::Prepared;

    #[target_feature(enable = "avx2")]
    unsafe fn band_avx2<const FAST: bool>(p: &Prepared, j0: usize, rgb: &mut [f32], err: &mut [u8]) {
        super::band_body::<FAST>(p, j0, rgb, err)
    }

    pub fn band_fast(p: &Prepared, j0: usize, rgb: &mut [f32], err: &mut [u8]) {
        // SAFETY: select_kernel hands this out only after detecting AVX2.
        unsafe { band_avx2::<true>(p, j0, rgb, err) }
    }

    pub fn band_exact(p: &Prepared, j0: usize, rgb: &mut [f32], err: &mut [u8]) {
        // SAFETY: as above.
        unsafe { band_avx2::<false>(p, j0, rgb, err) }
    }
}

fn band<const FAST: bool>(p: &Prepared, j0: usize, rgb: &mut [f32], err: &mut [u8]) {
    band_body::<FAST>(p, j0, rgb, err)
}

#[inline(always)]
fn band_body<const FAST: bool>(p: &Prepared, j0: usize, rgb: &mut [f32], err: &mut [u8]) {
    let w = p.normals.width;
    for (r, (row_rgb, row_err)) in rgb.chunks_exact_mut(3 * w).zip(err.chunks_exact_mut(w)).enumerate() {
        let j = j0 + r;
        let b = p.camera.ndc_y(j);
        let mut i0 = 0;
        while i0 < w {
            let n = (w - i0).min(LANES);
            lane::<FAST>(p, j * w + i0, i0, n, b, &mut row_rgb[3 * i0..3 * (i0 + n)], &mut row_err[i0..i0 + n]);
            i0 += LANES;
        }
    }
}

/// Exact or polynomial (u, v) of a direction (need not be unit), yaw added; same formula as
/// [`crate::envmap::EnvMap::dir_to_uv`].
#[inline(always)]
fn dir_uv<const FAST: bool>(x: f32, y: f32, z: f32, yaw_u: f32) -> (f32, f32) {
    let len = (x * x + y * y + z * z).sqrt().max(1e-30);
    let yn = (y / len).max(-1.0).min(1.0);
    let a = if FAST { fastmath::atan2(x, -z) } else { x.atan2(-z) };
    let u = a / TAU;
    let u = if u < 0.0 { u + 1.0 } else { u };
    let ac = if FAST { fastmath::acos(yn) } else { yn.acos() };
    (u + yaw_u, ac / PI)
}

#[inline(always)]
fn to_world(m: &[f32; 9], x: f32, y: f32, z: f32) -> (f32, f32, f32) {
    (m[0] * x + m[3] * y + m[6] * z, m[1] * x + m[4] * y + m[7] * z, m[2] * x + m[5] * y + m[8] * z)
}

#[inline(always)]
fn finite_out(x: f32) -> f32 {
    // `max` drops NaN; `min` caps +Inf.
    x.max(0.0).min(f32::MAX)
}

/// Shades `n ≤ LANES` pixels starting at plane index `k` (column `i0`, row ray y `b`).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn lane<const FAST: bool>(p: &Prepared, k: usize, i0: usize, n: usize, b: f32, out: &mut [f32], err: &mut [u8]) {
    let nm = p.normals;
    let mut cov: Lane = [0.0; LANES];
    cov[..n].copy_from_slice(&nm.mask[k..k + n]);
    let ax: &Lane = p.ndc_x[i0..i0 + LANES].try_into().unwrap();
    let yaw = p.yaw_u;
    let m = &p.m;

    // Camera rays and their background (u, v), for every pixel.
    let (mut dx, mut dy, mut dz) = ([0.0; LANES], [0.0; LANES], [0.0; LANES]);
    let (mut ub, mut vb) = ([0.0; LANES], [0.0; LANES]);
    let mut any = false;
    for l in 0..LANES {
        let inv = 1.0 / (ax[l] * ax[l] + b * b + 1.0).sqrt();
        dx[l] = ax[l] * inv;
        dy[l] = b * inv;
        dz[l] = -inv;
        let (wx, wy, wz) = to_world(m, dx[l], dy[l], dz[l]);
        (ub[l], vb[l]) = dir_uv::<FAST>(wx, wy, wz, yaw);
        // Coverage in [0, 1]; NaN → 0.
        cov[l] = cov[l].max(0.0).min(1.0);
        any |= cov[l] > 0.0;
    }
    if !any {
        for l in 0..n {
            let s = p.env.sample(ub[l], vb[l]);
            for c in 0..3 {
                out[3 * l + c] = finite_out(s[c] * p.exposure);
            }
            err[l] = 0;
        }
        return;
    }

    let (mut n1x, mut n1y, mut n1z) = ([0.0; LANES], [0.0; LANES], [0.0; LANES]);
    let (mut n2x, mut n2y, mut n2z) = ([0.0; LANES], [0.0; LANES], [0.0; LANES]);
    n1x[..n].copy_from_slice(&nm.n1[0][k..k + n]);
    n1y[..n].copy_from_slice(&nm.n1[1][k..k + n]);
    n1z[..n].copy_from_slice(&nm.n1[2][k..k + n]);
    n2x[..n].copy_from_slice(&nm.n2[0][k..k + n]);
    n2y[..n].copy_from_slice(&nm.n2[1][k..k + n]);
    n2z[..n].copy_from_slice(&nm.n2[2][k..k + n]);

    let (mut wr, mut wt, mut tir) = ([0.0; LANES], [0.0; LANES], [0.0; LANES]);
    let (mut ur, mut vr, mut ut, mut vt) = ([0.0; LANES], [0.0; LANES], [0.0; LANES], [0.0; LANES]);
    let (eta, ior) = (p.eta_in, p.ior);
    for l in 0..LANES {
        let (d0, d1, d2) = (dx[l], dy[l], dz[l]);
        // Validate and renormalise; an invalid pixel gets coverage 0 (background).
        let l1 = n1x[l] * n1x[l] + n1y[l] * n1y[l] + n1z[l] * n1z[l];
        let l2 = n2x[l] * n2x[l] + n2y[l] * n2y[l] + n2z[l] * n2z[l];
        let ok = l1 > 1e-12 && l1 <= f32::MAX && l2 > 1e-12 && l2 <= f32::MAX;
        cov[l] = if ok { cov[l] } else { 0.0 };
        let i1 = 1.0 / (if ok { l1 } else { 1.0 }).sqrt();
        let i2 = 1.0 / (if ok { l2 } else { 1.0 }).sqrt();
        let (a0, a1, a2) = if ok { (n1x[l] * i1, n1y[l] * i1, n1z[l] * i1) } else { (0.0, 0.0, 1.0) };
        let (b0, b1, b2) = if ok { (n2x[l] * i2, n2y[l] * i2, n2z[l] * i2) } else { (0.0, 0.0, 1.0) };

        // First interface: face the camera.
        let c1 = -(d0 * a0 + d1 * a1 + d2 * a2);
        let s1 = if c1 < 0.0 { -1.0 } else { 1.0 };
        let (a0, a1, a2) = (a0 * s1, a1 * s1, a2 * s1);
        let c1 = c1 * s1;
        let (r0, r1, r2) = (d0 + 2.0 * c1 * a0, d1 + 2.0 * c1 * a1, d2 + 2.0 * c1 * a2);
        let k1 = 1.0 - eta * eta * (1.0 - c1 * c1).max(0.0);
        let tir1 = k1 < 0.0;
        let ct1 = k1.max(0.0).sqrt();
        let g1 = eta * c1 - ct1;
        let (t0, t1, t2) = (eta * d0 + g1 * a0, eta * d1 + g1 * a1, eta * d2 + g1 * a2);
        let f1 = if tir1 { 1.0 } else { fresnel_from_cosines(c1, ct1, eta) };

        // Second interface: face against the ray inside.
        let c2 = -(t0 * b0 + t1 * b1 + t2 * b2);
        let s2 = if c2 < 0.0 { -1.0 } else { 1.0 };
        let (b0, b1, b2) = (b0 * s2, b1 * s2, b2 * s2);
        let c2 = c2 * s2;
        let k2 = 1.0 - ior * ior * (1.0 - c2 * c2).max(0.0);
        let tir2 = k2 < 0.0;
        let ct2 = k2.max(0.0).sqrt();
        let g2 = ior * c2 - ct2;
        let (mut e0, mut e1, mut e2) = (ior * t0 + g2 * b0, ior * t1 + g2 * b1, ior * t2 + g2 * b2);
        let mut f2 = if tir2 { 1.0 } else { fresnel_from_cosines(c2, ct2, ior) };
        if tir2 && p.reflect_inside {
            (e0, e1, e2) = (t0 + 2.0 * c2 * b0, t1 + 2.0 * c2 * b1, t2 + 2.0 * c2 * b2);
            f2 = 0.0;
        }

        wr[l] = f1;
        wt[l] = (1.0 - f1) * (1.0 - f2);
        tir[l] = if tir1 || tir2 { 1.0 } else { 0.0 };
        let (x, y, z) = to_world(m, r0, r1, r2);
        (ur[l], vr[l]) = dir_uv::<FAST>(x, y, z, yaw);
        let (x, y, z) = to_world(m, e0, e1, e2);
        (ut[l], vt[l]) = dir_uv::<FAST>(x, y, z, yaw);
    }

    for l in 0..n {
        let c = cov[l];
        let mut px = [0.0_f32; 3];
        if c > 0.0 {
            if wr[l] > 0.0 {
                let s = p.env.sample(ur[l], vr[l]);
                for ch in 0..3 {
                    px[ch] = wr[l] * s[ch];
                }
            }
            if wt[l] > 0.0 {
                let s = p.env.sample(ut[l], vt[l]);
                for ch in 0..3 {
                    px[ch] += wt[l] * s[ch];
                }
            }
            for v in &mut px {
                *v *= c;
            }
        }
        if c < 1.0 {
            let s = p.env.sample(ub[l], vb[l]);
            for ch in 0..3 {
                px[ch] += (1.0 - c) * s[ch];
            }
        }
        for ch in 0..3 {
            out[3 * l + ch] = finite_out(px[ch] * p.exposure);
        }
        err[l] = (c > 0.0 && tir[l] != 0.0) as u8;
    }
}
