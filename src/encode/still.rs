//! Single-frame writers, chosen by the output's extension: `.exr` is linear RGB (32-bit
//! float, with the `M_err` mask as layer `err.Y`), `.png` is 8-bit sRGB, tone-mapped as
//! `sRGB_OETF(clamp(x))` (docs/design.md "Colour"; the exposure is already in the frame).
//! Both are written atomically.

use crate::atomic::write_atomically;
use crate::colour::linear_to_srgb8_into;
use crate::exrio;
use crate::render::Frame;
use anyhow::{bail, Context, Result};
use std::path::Path;

/// What a still output path's extension asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StillFormat {
    Exr,
    Png,
}

impl StillFormat {
    /// The format named by `path`'s extension, or an error saying what is accepted.
    pub fn from_path(path: &Path) -> Result<Self> {
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase())
            .as_deref()
        {
            Some("exr") => Ok(StillFormat::Exr),
            Some("png") => Ok(StillFormat::Png),
            _ => bail!(
                "{}: expected an output file ending in .exr (linear) or .png (8-bit sRGB)",
                path.display()
            ),
        }
    }
}

/// Interleaved linear RGB → 8-bit sRGB bytes.
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) fn to_srgb8(rgb: &[f32]) -> Vec<u8> {
    let mut out = Vec::with_capacity(rgb.len());
    linear_to_srgb8_into(rgb, &mut out);
    out
}

/// Writes interleaved linear RGB as an 8-bit sRGB PNG at `path` (not atomic; callers wrap).
pub fn write_png_rgb(path: &Path, width: usize, height: usize, rgb: &[f32]) -> Result<()> {
    image::save_buffer_with_format(
        path,
        &to_srgb8(rgb),
        width as u32,
        height as u32,
        image::ExtendedColorType::Rgb8,
        image::ImageFormat::Png,
    )
    .with_context(|| format!("{}: could not write PNG", path.display()))
}

/// Splits interleaved RGB into three planes.
pub fn planes_of(rgb: &[f32]) -> [Vec<f32>; 3] {
    let mut p = [
        Vec::with_capacity(rgb.len() / 3),
        Vec::with_capacity(rgb.len() / 3),
        Vec::with_capacity(rgb.len() / 3),
    ];
    for px in rgb.chunks_exact(3) {
        for c in 0..3 {
            p[c].push(px[c]);
        }
    }
    p
}

/// Writes `frame` to `path` in the format its extension names, atomically.
pub fn write_frame(path: &Path, frame: &Frame) -> Result<()> {
    let format = StillFormat::from_path(path)?;
    write_atomically(path, |tmp| match format {
        StillFormat::Exr => {
            let [r, g, b] = planes_of(&frame.rgb);
            let err: Vec<f32> = frame.err.iter().map(|&e| e as f32).collect();
            exrio::write(
                tmp,
                frame.width,
                frame.height,
                &[("R", &r), ("G", &g), ("B", &b), ("err.Y", &err)],
            )
        }
        StillFormat::Png => write_png_rgb(tmp, frame.width, frame.height, &frame.rgb),
    })
}
