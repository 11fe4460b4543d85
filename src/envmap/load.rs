//! Loading an environment map from a file: OpenEXR (any compression the `exr` crate reads,
//! DWAB included), Radiance `.hdr`, and PNG/JPEG/WebP (sRGB, decoded to linear).

use super::{EnvMap, Sanitized};
use crate::decode::decode_linear;
use anyhow::{Context, Result};
use std::path::Path;

/// Loads, sanitises and builds the mip levels of the environment map at `path`.
pub fn load(path: &Path) -> Result<(EnvMap, Sanitized)> {
    let img = decode_linear(path).with_context(|| format!("reading environment map {}", path.display()))?;
    let rgb: Vec<f32> = img.rgba.chunks_exact(4).flat_map(|p| [p[0], p[1], p[2]]).collect();
    EnvMap::from_rgb(img.width, img.height, &rgb).with_context(|| format!("environment map {}", path.display()))
}
