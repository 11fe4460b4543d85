//! Loading an environment map from a file: OpenEXR (any compression the `exr` crate reads,
//! DWAB included), Radiance `.hdr`, and PNG/JPEG/WebP (sRGB, decoded to linear).

use super::{EnvMap, Sanitized};
use crate::decode::{decode_linear, is_exr, read_exr_rgb};
use anyhow::{Context, Result};
use std::path::Path;

/// Loads, sanitises and builds the mip levels of the environment map at `path`.
pub fn load(path: &Path) -> Result<(EnvMap, Sanitized)> {
    let built = if is_exr(path).context("reading environment map")? {
        // Straight from the planes: no interleaved copy of a possibly large map.
        let e = read_exr_rgb(path).context("reading environment map")?;
        EnvMap::from_planes(e.width, e.height, [&e.rgb[0], &e.rgb[1], &e.rgb[2]])
    } else {
        let img = decode_linear(path).context("reading environment map")?;
        EnvMap::from_interleaved(img.width, img.height, &img.rgba, 4)
    };
    built.with_context(|| format!("reading environment map: {}", path.display()))
}
