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
//! some Poly Haven maps, see [`Sanitized::blue_sun`]) grey; the counts are returned so the
//! caller warns once.
//!
//! **Mip levels**: level 0 is the map; each next level halves both sides with a 2×2 box
//! filter. [`EnvMap::level_for_footprint`] picks the coarsest level whose texels are still no
//! larger than an output pixel's footprint: a small output reads a coarse level instead of
//! aliasing a large map, and nothing is blurred beyond the pixel.

pub mod align;
mod load;
pub mod photo;
pub mod procedural;
mod rows;
mod stream;

pub use load::{load, load_for_footprint};

use anyhow::{ensure, Result};
use glam::Vec3;
use std::f32::consts::{FRAC_1_PI, TAU};

/// The four texels a bilinear sample reads (row-major indices: `i01` is right of `i00`,
/// `i10` below it) and the horizontal and vertical blend weights.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Taps {
    pub i00: u32,
    pub i01: u32,
    pub i10: u32,
    pub i11: u32,
    pub fx: f32,
    pub fy: f32,
}

/// One resolution of the map: RGB texels padded to four floats so a texel is one aligned load.
#[derive(Debug, Clone)]
pub struct EnvLevel {
    pub width: usize,
    pub height: usize,
    texels: Vec<[f32; 4]>,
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
    pub fn texel(&self, x: usize, y: usize) -> [f32; 3] {
        let t = self.texels[y * self.width + x];
        [t[0], t[1], t[2]]
    }

    /// Bilinear sample at (u, v) with horizontal wrap and vertical clamp. Coordinates that
    /// are not finite (or absurdly large) are read as 0, so a lookup never returns NaN.
    #[inline(always)]
    pub fn sample(&self, u: f32, v: f32) -> [f32; 3] {
        self.gather(&self.taps(u, v))
    }

    /// Where the bilinear sample at (u, v) reads. Branch-free, so the render kernel computes
    /// a lane of these in SIMD and is left with only the loads in its scalar loop.
    #[inline(always)]
    pub fn taps(&self, u: f32, v: f32) -> Taps {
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
    pub fn gather(&self, t: &Taps) -> [f32; 3] {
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

/// What sanitising learns from a first look at every texel: the counts, each channel's
/// largest finite value and the map's mean blue (for the blue-sun threshold).
#[derive(Debug, Default)]
struct Survey {
    report: Sanitized,
    max_finite: [f32; 3],
    blue_sum: f64,
    texels: usize,
}

impl Survey {
    fn add(&mut self, p: [f32; 3]) {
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

    fn sanitiser(self) -> Sanitiser {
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
struct Sanitiser {
    report: Sanitized,
    max_finite: [f32; 3],
    blue_sun: f32,
}

impl Sanitiser {
    fn texel(&mut self, p: [f32; 3]) -> [f32; 4] {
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
    pub fn total(&self) -> usize {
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
    pub fn from_rgb(width: usize, height: usize, rgb: &[f32]) -> Result<(EnvMap, Sanitized)> {
        Self::from_interleaved(width, height, rgb, 3)
    }

    /// Builds a map from interleaved pixels of `stride` ≥ 3 values whose first three are
    /// linear RGB (so a decoded RGBA image needs no copy), sanitising it.
    pub fn from_interleaved(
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
    pub fn from_planes(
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
    pub fn levels_finer_than(width: usize, footprint_rad: f32) -> usize {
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
    pub fn yaw_u(&self) -> f32 {
        self.yaw_u
    }

    pub fn levels(&self) -> &[EnvLevel] {
        &self.levels
    }

    pub fn level(&self, i: usize) -> &EnvLevel {
        &self.levels[i.min(self.levels.len() - 1)]
    }

    /// Mean radiance (of the three channels) over the coarsest level's texels: the map's
    /// brightness, for choosing an exposure (the reports expose so that it reads 0.18).
    pub fn mean_radiance(&self) -> f32 {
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
    pub fn is_black(&self) -> bool {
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
    pub fn keep_from_level(&mut self, level: usize) {
        let level = level.min(self.levels.len() - 1);
        self.levels.drain(..level);
        self.first_level += level;
    }

    /// Exact (u, v) of a world direction, before yaw; `d` need not be unit length.
    pub fn dir_to_uv(d: Vec3) -> (f32, f32) {
        let len = d.length();
        // Multiplying by 1/2π, 1/π (not dividing): the kernel does the same, and a division by
        // a constant stays a division in IEEE arithmetic.
        let u = d.x.atan2(-d.z) * (0.5 * FRAC_1_PI);
        let u = if u < 0.0 { u + 1.0 } else { u };
        let v = (d.y / len).clamp(-1.0, 1.0).acos() * FRAC_1_PI;
        (u, v)
    }

    /// Radiance arriving from world direction `d`, bilinear at mip `level` (exact math).
    pub fn lookup(&self, level: usize, d: Vec3) -> [f32; 3] {
        let (u, v) = Self::dir_to_uv(d);
        self.level(level).sample(u + self.yaw_u, v)
    }

    /// [`EnvMap::lookup`] with the polynomial `atan2`/`acos` of [`crate::fastmath`] (≤ 6e-7 rad
    /// from libm's, about 1/20 000 of a texel of a 512-wide map) instead of libm's calls,
    /// which were two fifths of a lookup's time in the path tracer, and floors without libm; `d`
    /// need not be unit.
    pub fn lookup_fast(&self, level: usize, d: Vec3) -> [f32; 3] {
        let len = d.length();
        let u = crate::fastmath::atan2(d.x, -d.z) * (0.5 * FRAC_1_PI);
        let u = if u < 0.0 { u + 1.0 } else { u };
        let v = crate::fastmath::acos(d.y / len) * FRAC_1_PI;
        let l = self.level(level);
        l.gather(&l.taps_with::<true>(u + self.yaw_u, v))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A map whose texel (x, y) holds (x, y, 1): a lookup reads back continuous coordinates.
    fn coordinate_map(w: usize, h: usize) -> EnvMap {
        let rgb: Vec<f32> = (0..h)
            .flat_map(|y| (0..w).flat_map(move |x| [x as f32, y as f32, 1.0]))
            .collect();
        EnvMap::from_rgb(w, h, &rgb).unwrap().0
    }

    #[test]
    fn axes_land_where_the_design_says() {
        let (u, v) = EnvMap::dir_to_uv(Vec3::Z);
        assert!(
            (u - 0.5).abs() < 1e-6 && (v - 0.5).abs() < 1e-6,
            "+Z → middle: {u} {v}"
        );
        let (u, _) = EnvMap::dir_to_uv(Vec3::X);
        assert!((u - 0.25).abs() < 1e-6, "+X → u=0.25: {u}");
        let (u, _) = EnvMap::dir_to_uv(Vec3::NEG_X);
        assert!((u - 0.75).abs() < 1e-6, "−X → u=0.75: {u}");
        let (_, v) = EnvMap::dir_to_uv(Vec3::Y);
        assert!(v.abs() < 1e-6, "+Y → top row: {v}");
        let (_, v) = EnvMap::dir_to_uv(Vec3::NEG_Y);
        assert!((v - 1.0).abs() < 1e-6);
        // Middle column of a 64×32 map is x = 31.5 at u = 0.5: halfway between texels 31, 32.
        let m = coordinate_map(64, 32);
        let s = m.lookup(0, Vec3::Z);
        assert!(
            (s[0] - 31.5).abs() < 1e-3 && (s[1] - 15.5).abs() < 1e-3,
            "{s:?}"
        );
        let s = m.lookup(0, Vec3::Y);
        assert_eq!(s[1], 0.0, "top row");
    }

    #[test]
    fn the_integer_floor_is_floor() {
        let mut xs = vec![
            0.0f32,
            -0.0,
            1.0,
            -1.0,
            0.5,
            -0.5,
            1e-30,
            -1e-30,
            999_999.5,
            -999_999.5,
            8_388_607.5,
        ];
        xs.extend((0..20_000).map(|k| (k as f32 - 10_000.0) * 0.013_7));
        xs.extend(
            [1.0f32, -1.0, 2.0, 511.0]
                .iter()
                .flat_map(|&x| [x.next_up(), x.next_down()]),
        );
        for x in xs {
            assert_eq!(floor_small(x), x.floor(), "{x}");
        }
    }

    #[test]
    fn the_fast_lookup_reads_where_the_exact_one_does() {
        // On the coordinate map a lookup returns its continuous texel position, so the two
        // agree to within the polynomials' angle error times texels per radian.
        let (w, h) = (512, 256);
        let m = coordinate_map(w, h);
        let mut worst = 0.0f32;
        for k in 0..20_000u32 {
            let a = k as f32 * 2.399_963; // golden angle: directions spread over the sphere
            let y = 1.0 - 2.0 * (k as f32 + 0.5) / 20_000.0;
            let r = (1.0 - y * y).sqrt();
            let d = Vec3::new(r * a.cos(), y, r * a.sin()) * (0.5 + (k % 7) as f32);
            let (e, f) = (m.lookup(0, d), m.lookup_fast(0, d));
            // Within two texels of the seam the bilinear value jumps across the whole row.
            let u = EnvMap::dir_to_uv(d).0 * w as f32;
            if u > 2.0 && u < w as f32 - 2.0 {
                worst = worst.max((e[0] - f[0]).abs()).max((e[1] - f[1]).abs());
            }
        }
        // 6e-7 rad is 5e-5 texels of a 512-wide map, and f32 rounding of a position near 500
        // is 3e-5 (measured worst: 6.1e-5).
        assert!(
            worst < 2e-4,
            "fast and exact lookups differ by {worst} texels"
        );
    }

    #[test]
    fn the_seam_is_continuous() {
        // Either side of −Z (u = 0 ≡ 1) the bilinear value of a smooth map agrees.
        let w = 64;
        let rgb: Vec<f32> = (0..32)
            .flat_map(|_| (0..w).flat_map(move |x| [((x as f32 + 0.5) / w as f32 * TAU).cos(); 3]))
            .collect();
        let m = EnvMap::from_rgb(w, 32, &rgb).unwrap().0;
        let eps = 1e-4;
        let a = m.lookup(0, Vec3::new(eps, 0.1, -1.0));
        let b = m.lookup(0, Vec3::new(-eps, 0.1, -1.0));
        assert!((a[0] - b[0]).abs() < 1e-3, "{a:?} {b:?}");
        // Exactly at the seam the sample blends the last and first columns.
        let s = coordinate_map(w, 32).level(0).sample(0.0, 0.5);
        assert!(
            (s[0] - 31.5).abs() < 1e-4,
            "u=0 is half way between column 63 and column 0: {s:?}"
        );
    }

    #[test]
    fn poles_and_odd_directions_are_finite() {
        let m = coordinate_map(16, 8);
        for d in [
            Vec3::Y,
            Vec3::NEG_Y,
            Vec3::new(0.0, 1.0, -0.0),
            Vec3::new(1e-30, 1.0, 0.0),
            Vec3::ZERO,
            Vec3::splat(f32::NAN),
        ] {
            let s = m.lookup(0, d);
            assert!(s.iter().all(|c| c.is_finite()), "{d} → {s:?}");
            let s = m.lookup_fast(0, d);
            assert!(s.iter().all(|c| c.is_finite()), "fast: {d} → {s:?}");
        }
        for (u, v) in [
            (f32::NAN, 0.5),
            (0.5, f32::INFINITY),
            (1e30, -1e30),
            (-3.7, 2.0),
        ] {
            assert!(m.level(0).sample(u, v).iter().all(|c| c.is_finite()));
        }
    }

    #[test]
    fn yaw_rotates_the_map_about_up() {
        let m = coordinate_map(64, 32);
        let turned = m.clone().with_yaw(90.0).unwrap();
        // Rotating the map by +90° about +Y brings what was at −X to +Z: R_y(−90°)·(+Z) = −X.
        let a = turned.lookup(0, Vec3::Z);
        let b = m.lookup(0, Vec3::NEG_X);
        assert!(
            (a[0] - b[0]).abs() < 1e-3 && (a[1] - b[1]).abs() < 1e-3,
            "{a:?} {b:?}"
        );
        let e = m.clone().with_yaw(f32::NAN).unwrap_err().to_string();
        assert!(e.starts_with("expected a finite yaw in degrees"), "{e}");
    }

    #[test]
    fn bad_texels_are_sanitised_and_counted() {
        let rgb = [
            f32::NAN,
            1.0,
            2.0,
            f32::INFINITY,
            -5.0,
            f32::NEG_INFINITY,
            4.0,
            0.5,
            3.0,
            0.0,
            0.0,
            0.0,
        ];
        let (m, r) = EnvMap::from_rgb(4, 1, &rgb).unwrap();
        assert_eq!(
            r,
            Sanitized {
                nan: 1,
                pos_inf: 1,
                negative: 2,
                blue_sun: 0
            }
        );
        assert_eq!(m.level(0).texel(0, 0), [0.0, 1.0, 2.0]);
        assert_eq!(
            m.level(0).texel(1, 0),
            [4.0, 0.0, 0.0],
            "+Inf → channel max"
        );
        assert!(r.warning("x.exr").unwrap().contains("1 NaN"));
    }

    #[test]
    fn pure_blue_sun_texels_are_made_grey() {
        let mut rgb = vec![0.5_f32; 64 * 3];
        rgb[30 * 3..30 * 3 + 3].copy_from_slice(&[0.0, 1e-6, 500.0]);
        // A merely blue sky texel stays as it is.
        rgb[5 * 3..5 * 3 + 3].copy_from_slice(&[0.1, 0.2, 0.9]);
        let (m, r) = EnvMap::from_rgb(8, 8, &rgb).unwrap();
        assert_eq!(r.blue_sun, 1);
        assert_eq!(m.level(0).texel(6, 3), [500.0, 500.0, 500.0]);
        assert_eq!(m.level(0).texel(5, 0), [0.1, 0.2, 0.9]);
    }

    #[test]
    fn mip_levels_halve_and_preserve_the_mean() {
        let m = coordinate_map(64, 32);
        let widths: Vec<usize> = m.levels().iter().map(|l| l.width).collect();
        assert_eq!(widths, vec![64, 32, 16, 8]);
        let mean = |l: &EnvLevel| {
            l.texels.iter().map(|t| t[0] as f64).sum::<f64>() / l.texels.len() as f64
        };
        assert!((mean(m.level(0)) - mean(m.level(3))).abs() < 1e-4);
        // A 480-wide 63° view has ~0.0026 rad pixels: finer than a 64-wide map → level 0.
        assert_eq!(m.level_for_footprint(0.0026), 0);
        // A 1-pixel-per-16-texels footprint reads level 2 (4 texels), not level 4.
        assert_eq!(m.level_for_footprint(TAU / 16.0), 2);
        assert_eq!(m.level_for_footprint(10.0), 3);
    }
}
