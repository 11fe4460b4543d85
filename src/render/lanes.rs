//! The rendering layer's kernel: `LANES` pixels of a row at a time, structure of arrays.
//!
//! The per-pixel geometry (ray, normalisation, reflection, two refractions, Fresnel,
//! camera → world, direction → (u, v)) is one branch-free loop over fixed-size arrays, which
//! LLVM turns into SIMD code; the environment lookups that follow are scalar gathers, done
//! only for the terms a pixel needs (none of the object terms for background pixels, no
//! background term for fully covered ones, no refracted term when its weight is 0). The
//! kernel is compiled twice, for the baseline target and, on x86-64, with AVX2 enabled, and
//! `select_kernel` picks one at run time. No FMA contraction happens in either, so both
//! give the same bits. The formulas are those of `super::reference`, in the same order.

use super::{MathMode, RenderInputs, TirShading};
use crate::camera::Camera;
use crate::envmap::{EnvLevel, Taps};
use crate::fastmath;
use crate::normals::NormalMaps;
use crate::optics::{cos2_transmitted, fresnel_from_cosines};
use std::f32::consts::FRAC_1_PI;

/// Pixels per lane group: 8 f32 = one AVX register.
pub(crate) const LANES: usize = 32;
type Lane = [f32; LANES];

/// Per-frame constants for the kernel.
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) struct Prepared<'a> {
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
    pub(crate) fn new(inp: &RenderInputs<'a>) -> Self {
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
            eta_in: 1.0 / inp.params.ior(),
            ior: inp.params.ior(),
            exposure: inp.params.exposure(),
            reflect_inside: inp.params.tir() == TirShading::ReflectInside,
        }
    }
}

/// A band kernel: shades the rows starting at `j0` into `rgb` (3 floats a pixel) and `err`.
pub(crate) type Kernel = fn(&Prepared, usize, &mut [f32], &mut [u8]);

/// The fastest kernel this CPU runs, for `math`.
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) fn select_kernel(math: MathMode) -> Kernel {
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
#[cfg(any(test, feature = "internals"))]
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) fn portable_kernel(math: MathMode) -> Kernel {
    match math {
        MathMode::Exact => band::<false>,
        MathMode::Fast => band::<true>,
    }
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::Prepared;

    #[target_feature(enable = "avx2")]
    unsafe fn band_avx2<const FAST: bool>(
        p: &Prepared,
        j0: usize,
        rgb: &mut [f32],
        err: &mut [u8],
    ) {
        super::band_body::<FAST>(p, j0, rgb, err)
    }

    pub(crate) fn band_fast(p: &Prepared, j0: usize, rgb: &mut [f32], err: &mut [u8]) {
        // SAFETY: select_kernel hands this out only after detecting AVX2.
        unsafe { band_avx2::<true>(p, j0, rgb, err) }
    }

    pub(crate) fn band_exact(p: &Prepared, j0: usize, rgb: &mut [f32], err: &mut [u8]) {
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
    for (r, (row_rgb, row_err)) in rgb
        .chunks_exact_mut(3 * w)
        .zip(err.chunks_exact_mut(w))
        .enumerate()
    {
        let j = j0 + r;
        let b = p.camera.ndc_y(j);
        let mut i0 = 0;
        while i0 < w {
            let n = (w - i0).min(LANES);
            lane::<FAST>(
                p,
                j * w + i0,
                i0,
                n,
                b,
                &mut row_rgb[3 * i0..3 * (i0 + n)],
                &mut row_err[i0..i0 + n],
            );
            i0 += LANES;
        }
    }
}

/// Exact or polynomial (u, v) of a direction (need not be unit), yaw added; same formula as
/// [`crate::envmap::EnvMap::dir_to_uv`].
#[inline(always)]
pub(crate) fn dir_uv<const FAST: bool>(x: f32, y: f32, z: f32, yaw_u: f32) -> (f32, f32) {
    let len = (x * x + y * y + z * z).sqrt();
    let len = if len > 1e-30 { len } else { 1e-30 };
    // |yn| ≤ 1 up to rounding; compare-and-select clamps (NaN cannot occur here).
    let yn = y / len;
    let yn = if yn > -1.0 { yn } else { -1.0 };
    let yn = if yn < 1.0 { yn } else { 1.0 };
    let a = if FAST {
        fastmath::atan2(x, -z)
    } else {
        x.atan2(-z)
    };
    let u = a * (0.5 * FRAC_1_PI);
    let u = if u < 0.0 { u + 1.0 } else { u };
    let ac = if FAST { fastmath::acos(yn) } else { yn.acos() };
    (u + yaw_u, ac * FRAC_1_PI)
}

#[inline(always)]
fn to_world(m: &[f32; 9], x: f32, y: f32, z: f32) -> (f32, f32, f32) {
    (
        m[0] * x + m[3] * y + m[6] * z,
        m[1] * x + m[4] * y + m[7] * z,
        m[2] * x + m[5] * y + m[8] * z,
    )
}

/// `n` values of `src` from `k`, zero-padded to a lane; a whole lane is a fixed-size copy
/// (a variable-length one would be a `memmove` call per plane per lane).
#[inline(always)]
fn load(src: &[f32], k: usize, n: usize) -> Lane {
    if n == LANES {
        src[k..k + LANES].try_into().unwrap()
    } else {
        let mut a = [0.0; LANES];
        a[..n].copy_from_slice(&src[k..k + n]);
        a
    }
}

#[inline(always)]
fn finite_out(x: f32) -> f32 {
    // NaN → 0, +Inf → f32::MAX.
    fastmath::clamp_nan_low(x, 0.0, f32::MAX)
}

/// Bilinear taps of a lane of directions, structure of arrays (see [`Taps`]).
#[derive(Default)]
struct LaneTaps {
    i00: [u32; LANES],
    i01: [u32; LANES],
    i10: [u32; LANES],
    i11: [u32; LANES],
    fx: Lane,
    fy: Lane,
}

impl LaneTaps {
    #[inline(always)]
    fn set(&mut self, l: usize, t: Taps) {
        self.i00[l] = t.i00;
        self.i01[l] = t.i01;
        self.i10[l] = t.i10;
        self.i11[l] = t.i11;
        self.fx[l] = t.fx;
        self.fy[l] = t.fy;
    }

    #[inline(always)]
    fn get(&self, l: usize) -> Taps {
        Taps {
            i00: self.i00[l],
            i01: self.i01[l],
            i10: self.i10[l],
            i11: self.i11[l],
            fx: self.fx[l],
            fy: self.fy[l],
        }
    }
}

/// The background taps of a lane of camera rays, computed only when some pixel of the lane
/// shows background. A function inlined into the kernel, not a closure: the closure it was
/// stayed out of line, compiled without AVX2 (its floors libm calls, its math scalar), about
/// a twelfth of a frame's time.
#[inline(always)]
fn background_taps<const FAST: bool>(
    p: &Prepared,
    dx: &Lane,
    dy: &Lane,
    dz: &Lane,
    bg: &mut LaneTaps,
) {
    let (mut u, mut v) = ([0.0; LANES], [0.0; LANES]);
    for l in 0..LANES {
        let (wx, wy, wz) = to_world(&p.m, dx[l], dy[l], dz[l]);
        (u[l], v[l]) = dir_uv::<FAST>(wx, wy, wz, p.yaw_u);
    }
    for l in 0..LANES {
        bg.set(l, p.env.taps(u[l], v[l]));
    }
}

/// Shades `n ≤ LANES` pixels starting at plane index `k` (column `i0`, row ray y `b`).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn lane<const FAST: bool>(
    p: &Prepared,
    k: usize,
    i0: usize,
    n: usize,
    b: f32,
    out: &mut [f32],
    err: &mut [u8],
) {
    let nm = p.normals;
    let env = p.env;
    let mut cov = load(&nm.mask, k, n);
    let ax: &Lane = p.ndc_x[i0..i0 + LANES].try_into().unwrap();
    let yaw = p.yaw_u;
    let m = &p.m;

    // Camera rays, and coverage in [0, 1] with NaN → 0.
    let (mut dx, mut dy, mut dz) = ([0.0; LANES], [0.0; LANES], [0.0; LANES]);
    for l in 0..LANES {
        let inv = 1.0 / (ax[l] * ax[l] + b * b + 1.0).sqrt();
        dx[l] = ax[l] * inv;
        dy[l] = b * inv;
        dz[l] = -inv;
        let c = if cov[l] > 0.0 { cov[l] } else { 0.0 };
        cov[l] = if c < 1.0 { c } else { 1.0 };
    }
    let mut bg = LaneTaps::default();
    // Reductions in loops of their own: folded into the loops above they keep them scalar.
    if !cov.iter().any(|&c| c > 0.0) {
        background_taps::<FAST>(p, &dx, &dy, &dz, &mut bg);
        for l in 0..n {
            let s = env.gather(&bg.get(l));
            for c in 0..3 {
                out[3 * l + c] = finite_out(s[c] * p.exposure);
            }
            err[l] = 0;
        }
        return;
    }

    let (n1x, n1y, n1z) = (
        load(&nm.n1[0], k, n),
        load(&nm.n1[1], k, n),
        load(&nm.n1[2], k, n),
    );
    let (n2x, n2y, n2z) = (
        load(&nm.n2[0], k, n),
        load(&nm.n2[1], k, n),
        load(&nm.n2[2], k, n),
    );

    let (mut wr, mut wt, mut tir) = ([0.0; LANES], [0.0; LANES], [0.0; LANES]);
    let (mut ur, mut vr, mut ut, mut vt) = ([0.0; LANES], [0.0; LANES], [0.0; LANES], [0.0; LANES]);
    // World-space reflected (r) and exit (e) directions.
    let (mut rx, mut ry, mut rz) = ([0.0; LANES], [0.0; LANES], [0.0; LANES]);
    let (mut ex, mut ey, mut ez) = ([0.0; LANES], [0.0; LANES], [0.0; LANES]);
    // Camera-space direction inside the object.
    let (mut tx, mut ty, mut tz) = ([0.0; LANES], [0.0; LANES], [0.0; LANES]);
    let (eta, ior, reflect_inside) = (p.eta_in, p.ior, p.reflect_inside);
    // Validate and renormalise; an invalid pixel gets coverage 0 (background).
    let (mut ax_, mut ay_, mut az_) = ([0.0; LANES], [0.0; LANES], [0.0; LANES]);
    let (mut bx_, mut by_, mut bz_) = ([0.0; LANES], [0.0; LANES], [0.0; LANES]);
    for l in 0..LANES {
        let l1 = n1x[l] * n1x[l] + n1y[l] * n1y[l] + n1z[l] * n1z[l];
        let l2 = n2x[l] * n2x[l] + n2y[l] * n2y[l] + n2z[l] * n2z[l];
        // `&`, not `&&`: short-circuits are branches, and branches stop vectorisation.
        let ok = (l1 > 1e-12) & (l1 <= f32::MAX) & (l2 > 1e-12) & (l2 <= f32::MAX);
        cov[l] = if ok { cov[l] } else { 0.0 };
        let i1 = 1.0 / (if ok { l1 } else { 1.0 }).sqrt();
        let i2 = 1.0 / (if ok { l2 } else { 1.0 }).sqrt();
        (ax_[l], ay_[l], az_[l]) = if ok {
            (n1x[l] * i1, n1y[l] * i1, n1z[l] * i1)
        } else {
            (0.0, 0.0, 1.0)
        };
        (bx_[l], by_[l], bz_[l]) = if ok {
            (n2x[l] * i2, n2y[l] * i2, n2z[l] * i2)
        } else {
            (0.0, 0.0, 1.0)
        };
    }
    for l in 0..LANES {
        let (d0, d1, d2) = (dx[l], dy[l], dz[l]);
        let (a0, a1, a2) = (ax_[l], ay_[l], az_[l]);

        // First interface: face the camera.
        let c1 = -(d0 * a0 + d1 * a1 + d2 * a2);
        let s1 = if c1 < 0.0 { -1.0 } else { 1.0 };
        let (a0, a1, a2) = (a0 * s1, a1 * s1, a2 * s1);
        let c1 = c1 * s1;
        let (r0, r1, r2) = (d0 + 2.0 * c1 * a0, d1 + 2.0 * c1 * a1, d2 + 2.0 * c1 * a2);
        let k1 = cos2_transmitted(c1, eta);
        let tir1 = k1 < 0.0;
        let ct1 = (if tir1 { 0.0 } else { k1 }).sqrt();
        let g1 = eta * c1 - ct1;
        let (t0, t1, t2) = (eta * d0 + g1 * a0, eta * d1 + g1 * a1, eta * d2 + g1 * a2);
        let f1 = if tir1 {
            1.0
        } else {
            fresnel_from_cosines(c1, ct1, eta)
        };
        wr[l] = f1;
        tir[l] = if tir1 { 1.0 } else { 0.0 };
        (rx[l], ry[l], rz[l]) = to_world(m, r0, r1, r2);
        (tx[l], ty[l], tz[l]) = (t0, t1, t2);
    }
    for l in 0..LANES {
        let (t0, t1, t2) = (tx[l], ty[l], tz[l]);
        let (b0, b1, b2) = (bx_[l], by_[l], bz_[l]);
        // Second interface: face against the ray inside.
        let c2 = -(t0 * b0 + t1 * b1 + t2 * b2);
        let s2 = if c2 < 0.0 { -1.0 } else { 1.0 };
        let (b0, b1, b2) = (b0 * s2, b1 * s2, b2 * s2);
        let c2 = c2 * s2;
        let k2 = cos2_transmitted(c2, ior);
        let tir2 = k2 < 0.0;
        let ct2 = (if tir2 { 0.0 } else { k2 }).sqrt();
        let g2 = ior * c2 - ct2;
        let f2 = if tir2 {
            1.0
        } else {
            fresnel_from_cosines(c2, ct2, ior)
        };
        let inside = tir2 & reflect_inside;
        let e0 = if inside {
            t0 + 2.0 * c2 * b0
        } else {
            ior * t0 + g2 * b0
        };
        let e1 = if inside {
            t1 + 2.0 * c2 * b1
        } else {
            ior * t1 + g2 * b1
        };
        let e2 = if inside {
            t2 + 2.0 * c2 * b2
        } else {
            ior * t2 + g2 * b2
        };
        let f2 = if inside { 0.0 } else { f2 };

        wt[l] = (1.0 - wr[l]) * (1.0 - f2);
        tir[l] = if tir2 { 1.0 } else { tir[l] };
        (ex[l], ey[l], ez[l]) = to_world(m, e0, e1, e2);
    }
    // The mapping to (u, v) and the taps in loops of their own. One big loop has so many
    // live values that LLVM's cost model settles for 4-wide vectors; smaller loops get
    // 8-wide AVX2 ones (measured: 8-wide is about 1.6× faster, see the render bench).
    for l in 0..LANES {
        (ur[l], vr[l]) = dir_uv::<FAST>(rx[l], ry[l], rz[l], yaw);
    }
    for l in 0..LANES {
        (ut[l], vt[l]) = dir_uv::<FAST>(ex[l], ey[l], ez[l], yaw);
    }
    let (mut tr, mut tt) = (LaneTaps::default(), LaneTaps::default());
    for l in 0..LANES {
        tr.set(l, env.taps(ur[l], vr[l]));
    }
    for l in 0..LANES {
        tt.set(l, env.taps(ut[l], vt[l]));
    }
    if cov[..n].iter().any(|&c| c < 1.0) {
        background_taps::<FAST>(p, &dx, &dy, &dz, &mut bg);
    }

    for l in 0..n {
        let c = cov[l];
        let mut px = [0.0_f32; 3];
        if c > 0.0 {
            if wr[l] > 0.0 {
                let s = env.gather(&tr.get(l));
                for ch in 0..3 {
                    px[ch] = wr[l] * s[ch];
                }
            }
            if wt[l] > 0.0 {
                let s = env.gather(&tt.get(l));
                for ch in 0..3 {
                    px[ch] += wt[l] * s[ch];
                }
            }
            for v in &mut px {
                *v *= c;
            }
        }
        if c < 1.0 {
            let s = env.gather(&bg.get(l));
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
