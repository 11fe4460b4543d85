//! Loading an environment map from a file: OpenEXR (any compression the `exr` crate reads,
//! DWAB included), Radiance `.hdr`, and PNG/JPEG/WebP (sRGB, decoded to linear).

use super::{EnvMap, Sanitized};
use crate::decode::decode_linear;
use anyhow::{Context, Result};
use std::path::Path;

/// Loads, sanitises and builds the mip levels of the environment map at `path`.
pub fn load(path: &Path) -> Result<(EnvMap, Sanitized)> {
    let img = decode_linear(path).context("reading environment map")?;
    EnvMap::from_interleaved(img.width, img.height, &img.rgba, 4).with_context(|| format!("reading environment map: {}", path.display()))
}
