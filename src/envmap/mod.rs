//! Environment maps (docs/design.md "Environment maps"): equirectangular, linear radiance, row 0
//! straight up (+Y). A world direction `d` maps to `u = atan2(d.x, −d.z)/2π (mod 1)`,
//! `v = acos(d.y)/π`; texel (x, y) has its centre at `((x+0.5)/W, (y+0.5)/H)`, so +Z is the
//! middle column and +X is at u = 0.25. Sampling is bilinear, wrapping horizontally (the seam
//! at u = 0 is continuous) and clamping vertically (the poles are finite).
//!
//! **Yaw** ψ rotates the map about +Y: the radiance arriving from `d` is the unrotated map's
//! radiance from `R_y(−ψ)·d`, which is a shift of `u` by `+ψ/360`.
//!
//! **Sanitising**: NaN texels become 0, +Inf texels the largest finite value of their channel,
//! negative texels (−Inf included) 0, and pure-blue sun texels (a DWAB decoding artefact of
//! some Poly Haven maps, see `Sanitized::blue_sun`) grey; the counts are returned so the
//! caller warns once.
//!
//! **Mip levels**: level 0 is the map; each next level halves both sides with a 2×2 box
//! filter. [`EnvMap::level_for_footprint`] picks the coarsest level whose texels are still no
//! larger than an output pixel's footprint: a small output reads a coarse level instead of
//! aliasing a large map, and nothing is blurred beyond the pixel.

pub mod align;
mod fill;
mod load;
pub mod photo;
pub mod procedural;
mod rows;
mod sanitise;
mod stream;

pub use load::{load, load_for_footprint};
pub(crate) use sanitise::Sanitized;

use anyhow::{ensure, Result};
use glam::Vec3;
use sanitise::Survey;
use std::f32::consts::{FRAC_1_PI, TAU};

/// The four texels a bilinear sample reads (row-major indices: `i01` is right of `i00`,
/// `i10` below it) and the horizontal and vertical blend weights.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct Taps {
    pub i00: u32,
    pub i01: u32,
    pub i10: u32,
    pub i11: u32,
    pub fx: f32,
    pub fy: f32,
}

/// One resolution of the map: RGB texels padded to four floats so a texel is one aligned load.
#[cfg_attr(feature = "internals", visibility::make(pub))]
#[derive(Debug, Clone)]
pub(crate) struct EnvLevel {
    pub width: usize,
    pub height: usize,
    texels: Vec<[f32; 4]>,
}

/// The Catmull-Rom weights of the four taps around a position `t` (0 to 1) past the second:
/// the cubic that passes through the samples, with the slopes of their neighbours.
pub(crate) fn catmull_rom(t: f32) -> [f32; 4] {
    let (t2, t3) = (t * t, t * t * t);
    [
        (-t3 + 2.0 * t2 - t) * 0.5,
        (3.0 * t3 - 5.0 * t2 + 2.0) * 0.5,
        (-3.0 * t3 + 4.0 * t2 + t) * 0.5,
        (t3 - t2) * 0.5,
    ]
}

/// `x.floor()` for finite |x| < 1e6 (what [`EnvLevel::taps`] feeds it: a guarded u and pixel
/// positions inside the map), through a truncating integer conversion; equal to `floor` but for
/// the sign of a zero result, which the callers only subtract.
#[inline(always)]
fn floor_small(x: f32) -> f32 {
    // SAFETY: |x| < 1e6 is finite and far inside i32 (the callers' ranges, see above).
    let t = unsafe { x.to_int_unchecked::<i32>() } as f32;
    if t > x {
        t - 1.0
    } else {
        t
    }
}

impl EnvLevel {
    /// The texel at column `x`, row `y` (RGB, linear).
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn texel(&self, x: usize, y: usize) -> [f32; 3] {
        let t = self.texels[y * self.width + x];
        [t[0], t[1], t[2]]
    }

    /// Bilinear sample at (u, v) with horizontal wrap and vertical clamp. Coordinates that
    /// are not finite (or absurdly large) are read as 0, so a lookup never returns NaN.
    #[inline(always)]
    pub(crate) fn sample(&self, u: f32, v: f32) -> [f32; 3] {
        self.gather(&self.taps(u, v))
    }

    /// Catmull-Rom at (u, v) (horizontal wrap, vertical clamp; negative lobes clamped at 0):
    /// for a map resampled once to be read bilinearly again, where two bilinear passes would
    /// blur it twice ([`align::Rotation::apply`]).
    pub(crate) fn sample_cubic(&self, u: f32, v: f32) -> [f32; 3] {
        let u = if u.is_finite() {
            u.rem_euclid(1.0)
        } else {
            0.0
        };
        let v = if v.is_finite() {
            v.clamp(0.0, 1.0)
        } else {
            0.0
        };
        let (w, h) = (self.width as i64, self.height as i64);
        let (x, y) = (u * self.width as f32 - 0.5, v * self.height as f32 - 0.5);
        let (x0, y0) = (x.floor(), y.floor());
        let (wx, wy) = (catmull_rom(x - x0), catmull_rom(y - y0));
        let mut c = [0.0f32; 3];
        for (b, wyb) in wy.iter().enumerate() {
            let j = (y0 as i64 + b as i64 - 1).clamp(0, h - 1);
            for (a, wxa) in wx.iter().enumerate() {
                let i = (x0 as i64 + a as i64 - 1).rem_euclid(w);
                let t = self.texels[(j * w + i) as usize];
                for (ch, v) in c.iter_mut().enumerate() {
                    *v += wyb * wxa * t[ch];
                }
            }
        }
        c.map(|v| v.max(0.0))
    }

    /// Where the bilinear sample at (u, v) reads. Branch-free, so the render kernel computes
    /// a lane of these in SIMD and is left with only the loads in its scalar loop.
    #[inline(always)]
    pub(crate) fn taps(&self, u: f32, v: f32) -> Taps {
        self.taps_with::<false>(u, v)
    }

    /// [`Self::taps`]; with `INT_FLOOR` the floors are taken through an integer conversion
    /// ([`floor_small`]: the same values) instead of `f32::floor`, which is one instruction in
    /// the AVX2 kernel but a libm call in scalar code such as the path tracer's lookups.
    #[inline(always)]
    fn taps_with<const INT_FLOOR: bool>(&self, u: f32, v: f32) -> Taps {
        let floor = |x: f32| if INT_FLOOR { floor_small(x) } else { x.floor() };
        // NaN fails the comparison too.
        let u = if u.abs() < 1e6 { u } else { 0.0 };
        // Into [0, 1]; exact for u in [−1, 2), the range yaw-shifted lookups use.
        let u = u - floor(u);
        // Clamping v is the vertical clamp: beyond the edge rows both taps are the edge row.
        // Compare-and-select rather than max/min: NaN → 0 falls out of the first compare.
        let v = if v > 0.0 { v } else { 0.0 };
        let v = if v < 1.0 { v } else { 1.0 };
        let (w, h) = (self.width as i32, self.height as i32);
        let x = u * self.width as f32 - 0.5;
        let y = v * self.height as f32 - 0.5;
        // `floor` is one instruction in the AVX2 kernel (SSE4.1 `round`), a libm call elsewhere.
        let (xf, yf) = (floor(x), floor(y));
        // SAFETY (both conversions): u ∈ [0, 1] and v ∈ [0, 1] here, so xf ∈ [−1, w] and
        // yf ∈ [−1, h], finite and far inside i32. The unchecked form is a plain conversion
        // that vectorises; `as` adds NaN and overflow fix-ups that keep this loop scalar.
        let xi: i32 = unsafe { xf.to_int_unchecked() };
        // xi ∈ [−1, w]: one conditional add or subtract wraps it.
        let x0 = if xi < 0 { xi + w } else { xi };
        let x0 = if x0 >= w { x0 - w } else { x0 };
        let x1 = if x0 + 1 >= w { 0 } else { x0 + 1 };
        let yi: i32 = unsafe { yf.to_int_unchecked() };
        let y0 = if yi > 0 { yi } else { 0 };
        let y1 = if yi + 1 < h { yi + 1 } else { h - 1 };
        let (r0, r1) = (y0 * w, y1 * w);
        Taps {
            i00: (r0 + x0) as u32,
            i01: (r0 + x1) as u32,
            i10: (r1 + x0) as u32,
            i11: (r1 + x1) as u32,
            fx: x - xf,
            fy: y - yf,
        }
    }

    /// The bilinear blend of the four texels `t` names.
    #[inline(always)]
    pub(crate) fn gather(&self, t: &Taps) -> [f32; 3] {
        let (a, b) = (self.texels[t.i00 as usize], self.texels[t.i01 as usize]);
        let (c, d) = (self.texels[t.i10 as usize], self.texels[t.i11 as usize]);
        // All four lanes of the padded texels, so the compiler emits one 128-bit operation
        // per step instead of three scalar ones.
        let mut out = [0.0; 4];
        for k in 0..4 {
            let top = a[k] + (b[k] - a[k]) * t.fx;
            let bot = c[k] + (d[k] - c[k]) * t.fx;
            out[k] = top + (bot - top) * t.fy;
        }
        [out[0], out[1], out[2]]
    }

    fn downsample(&self) -> EnvLevel {
        let height = self.height.div_ceil(2).max(1);
        let mut texels = Vec::with_capacity(self.width.div_ceil(2) * height);
        let row = |y: usize| &self.texels[y * self.width..(y + 1) * self.width];
        for y in 0..height {
            halve_rows(
                row(2 * y),
                row((2 * y + 1).min(self.height - 1)),
                &mut texels,
            );
        }
        EnvLevel {
            width: self.width.div_ceil(2).max(1),
            height,
            texels,
        }
    }
}

/// One row of the next mip level from two rows of this one (`bottom` is `top` again at the
/// last row of an odd height): 2×2 box filter, the last column repeated at an odd width.
/// The one place the filter is written, so that a map reduced while it is read
/// (`stream.rs`) has exactly the texels of the mip level it stands for.
fn halve_rows(top: &[[f32; 4]], bottom: &[[f32; 4]], out: &mut Vec<[f32; 4]>) {
    let w = top.len();
    for x in 0..w.div_ceil(2).max(1) {
        let (xa, xb) = (2 * x, (2 * x + 1).min(w - 1));
        let mut t = [0.0; 4];
        for s in [top[xa], top[xb], bottom[xa], bottom[xb]] {
            for k in 0..3 {
                t[k] += 0.25 * s[k];
            }
        }
        out.push(t);
    }
}

/// A sanitised equirectangular environment map with its mip levels and yaw.
#[derive(Debug, Clone)]
pub struct EnvMap {
    levels: Vec<EnvLevel>,
    /// Yaw as a shift of `u` (ψ / 360°).
    yaw_u: f32,
    /// Which mip level of the file's map `levels[0]` is: the finer ones were dropped
    /// ([`EnvMap::keep_from_level`]) or never held (a reduced reader, `stream.rs`).
    first_level: usize,
}

/// Coarsest level kept: 8 texels around is already 45° per texel.
const MIN_MIP_WIDTH: usize = 8;

impl EnvMap {
    /// Builds a map from interleaved linear RGB (`width·height·3` values), sanitising it.
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn from_rgb(
        width: usize,
        height: usize,
        rgb: &[f32],
    ) -> Result<(EnvMap, Sanitized)> {
        Self::from_interleaved(width, height, rgb, 3)
    }

    /// Builds a map from interleaved pixels of `stride` ≥ 3 values whose first three are
    /// linear RGB (so a decoded RGBA image needs no copy), sanitising it.
    pub(crate) fn from_interleaved(
        width: usize,
        height: usize,
        px: &[f32],
        stride: usize,
    ) -> Result<(EnvMap, Sanitized)> {
        ensure!(
            stride >= 3,
            "environment map: pixels of {stride} values cannot hold RGB"
        );
        ensure!(
            px.len() == width * height * stride,
            "environment map: {} values for {width}×{height} pixels of {stride}",
            px.len()
        );
        Self::build(width, height, |k| {
            [px[k * stride], px[k * stride + 1], px[k * stride + 2]]
        })
    }

    /// Builds a map from three row-major planes (R, G, B), sanitising it: the OpenEXR path,
    /// which then needs no interleaved copy.
    pub(crate) fn from_planes(
        width: usize,
        height: usize,
        rgb: [&[f32]; 3],
    ) -> Result<(EnvMap, Sanitized)> {
        ensure!(
            rgb.iter().all(|p| p.len() == width * height),
            "environment map: planes do not hold {width}×{height} values"
        );
        Self::build(width, height, |k| [rgb[0][k], rgb[1][k], rgb[2][k]])
    }

    fn build(
        width: usize,
        height: usize,
        pixel: impl Fn(usize) -> [f32; 3],
    ) -> Result<(EnvMap, Sanitized)> {
        ensure!(
            width >= 1 && height >= 1,
            "environment map: expected at least 1×1 texels, got {width}×{height}"
        );
        let n = width * height;
        // Two passes: count and find each channel's largest finite value, then replace.
        let mut survey = Survey::default();
        (0..n).for_each(|k| survey.add(pixel(k)));
        let mut sanitiser = survey.sanitiser();
        let texels = (0..n).map(|k| sanitiser.texel(pixel(k))).collect();
        Ok((
            EnvMap::from_level(EnvLevel {
                width,
                height,
                texels,
            }),
            sanitiser.report,
        ))
    }

    /// A map whose finest level is `level`, with the coarser ones made from it.
    fn from_level(level: EnvLevel) -> EnvMap {
        let mut levels = vec![level];
        while levels.last().unwrap().width > MIN_MIP_WIDTH {
            let next = levels.last().unwrap().downsample();
            levels.push(next);
        }
        EnvMap {
            levels,
            yaw_u: 0.0,
            first_level: 0,
        }
    }

    /// Which mip level of the map as built from the whole file the first level held is: 0
    /// unless finer levels were dropped or never read (what `tnvs shade` reports).
    pub fn first_level(&self) -> usize {
        self.first_level
    }

    /// How many mip levels of a `width`-texel-wide map are finer than any lookup at
    /// `footprint_rad` reads (the level [`EnvMap::level_for_footprint`] would pick): a loader
    /// can skip them ([`load_for_footprint`]).
    pub(crate) fn levels_finer_than(width: usize, footprint_rad: f32) -> usize {
        let (mut w, mut level, mut best) = (width, 0, 0);
        loop {
            if TAU / w as f32 <= footprint_rad {
                best = level;
            }
            if w <= MIN_MIP_WIDTH {
                return best;
            }
            w = w.div_ceil(2).max(1);
            level += 1;
        }
    }

    /// Sets the yaw (degrees) that rotates the map about +Y.
    pub fn with_yaw(mut self, yaw_deg: f32) -> Result<Self> {
        ensure!(
            yaw_deg.is_finite(),
            "expected a finite yaw in degrees (the map's turn about +Y), got {yaw_deg}"
        );
        self.yaw_u = (yaw_deg / 360.0).rem_euclid(1.0);
        Ok(self)
    }

    /// The yaw as a shift of `u` in [0, 1).
    pub(crate) fn yaw_u(&self) -> f32 {
        self.yaw_u
    }

    #[cfg(any(test, feature = "internals"))]
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn levels(&self) -> &[EnvLevel] {
        &self.levels
    }

    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn level(&self, i: usize) -> &EnvLevel {
        &self.levels[i.min(self.levels.len() - 1)]
    }

    /// Mean radiance (of the three channels) over the coarsest level's texels: the map's
    /// brightness, for choosing an exposure (the reports expose so that it reads 0.18).
    #[cfg(any(test, feature = "internals"))]
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn mean_radiance(&self) -> f32 {
        let l = self
            .levels
            .last()
            .expect("an environment map has at least one level");
        let mut s = 0.0;
        for y in 0..l.height {
            for x in 0..l.width {
                let t = l.texel(x, y);
                s += (t[0] + t[1] + t[2]) / 3.0;
            }
        }
        s / (l.width * l.height) as f32
    }

    /// Whether every texel of the full-resolution map is 0 (no light at all).
    pub(crate) fn is_black(&self) -> bool {
        self.levels[0]
            .texels
            .iter()
            .all(|t| t[0] == 0.0 && t[1] == 0.0 && t[2] == 0.0)
    }

    /// The coarsest level whose texel angle (2π / width) is at most `footprint_rad`; level 0
    /// when even the map's own texels are larger than the footprint.
    pub fn level_for_footprint(&self, footprint_rad: f32) -> usize {
        let mut best = 0;
        for (i, l) in self.levels.iter().enumerate() {
            if TAU / l.width as f32 <= footprint_rad {
                best = i;
            }
        }
        best
    }

    /// Drops levels finer than `level`, for a caller that knows the output never reads them.
    pub(crate) fn keep_from_level(&mut self, level: usize) {
        let level = level.min(self.levels.len() - 1);
        self.levels.drain(..level);
        self.first_level += level;
    }

    /// Exact (u, v) of a world direction, before yaw; `d` need not be unit length.
    pub(crate) fn dir_to_uv(d: Vec3) -> (f32, f32) {
        let len = d.length();
        // Multiplying by 1/2π, 1/π (not dividing): the kernel does the same, and a division by
        // a constant stays a division in IEEE arithmetic.
        let u = d.x.atan2(-d.z) * (0.5 * FRAC_1_PI);
        let u = if u < 0.0 { u + 1.0 } else { u };
        let v = (d.y / len).clamp(-1.0, 1.0).acos() * FRAC_1_PI;
        (u, v)
    }

    /// Radiance arriving from world direction `d`, bilinear at mip `level` (exact math).
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn lookup(&self, level: usize, d: Vec3) -> [f32; 3] {
        let (u, v) = Self::dir_to_uv(d);
        self.level(level).sample(u + self.yaw_u, v)
    }

    /// [`EnvMap::lookup`] with the polynomial `atan2`/`acos` of [`crate::fastmath`] (≤ 6e-7 rad
    /// from libm's, about 1/20 000 of a texel of a 512-wide map) instead of libm's calls,
    /// which were two fifths of a lookup's time in the path tracer, and floors without libm; `d`
    /// need not be unit.
    pub(crate) fn lookup_fast(&self, level: usize, d: Vec3) -> [f32; 3] {
        let len = d.length();
        let u = crate::fastmath::atan2(d.x, -d.z) * (0.5 * FRAC_1_PI);
        let u = if u < 0.0 { u + 1.0 } else { u };
        let v = crate::fastmath::acos(d.y / len) * FRAC_1_PI;
        let l = self.level(level);
        l.gather(&l.taps_with::<true>(u + self.yaw_u, v))
    }
}

#[cfg(test)]
mod tests;
