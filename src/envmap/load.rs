//! Loading an environment map from a file: OpenEXR (any compression the `exr` crate reads,
//! DWAB included), Radiance `.hdr`, and PNG/JPEG/WebP (sRGB, decoded to linear). A caller that
//! knows the finest footprint its lookups take ([`load_for_footprint`]) gets the map without
//! the levels it would never read; an OpenEXR map is then never held at full resolution.

use super::{stream, EnvMap, Sanitized};
use crate::decode::{decode_linear, is_exr, read_exr_rgb};
use anyhow::{bail, Context, Result};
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
    let (env, sanitized) = built.with_context(|| format!("reading environment map: {}", path.display()))?;
    check_light(path, env, sanitized)
}

/// [`load`] for lookups no finer than `footprint_rad` (radians per output pixel, the least
/// of every camera that reads the map): the same map with the mip levels finer than that
/// dropped, and for OpenEXR never read at full resolution (`stream.rs`), so memory follows
/// the output's size rather than the file's. Other formats are decoded whole, then reduced.
pub fn load_for_footprint(path: &Path, footprint_rad: f32) -> Result<(EnvMap, Sanitized)> {
    if is_exr(path).context("reading environment map")? {
        let meta = exr::meta::MetaData::read_from_file(path, false)
            .with_context(|| format!("reading environment map: {}: not a readable OpenEXR file", path.display()))?;
        let width = meta.headers.iter().map(|h| h.layer_size.width()).max().unwrap_or(0);
        let skip = EnvMap::levels_finer_than(width, footprint_rad);
        if skip > 0 {
            if let Some((env, sanitized)) = stream::load_reduced(path, skip).context("reading environment map")? {
                return check_light(path, env, sanitized);
            }
        }
    }
    let (mut env, sanitized) = load(path)?;
    env.keep_from_level(env.level_for_footprint(footprint_rad));
    Ok((env, sanitized))
}

/// A map without light renders every frame black: say so instead of writing them, naming
/// what made it so when its values were not light to begin with (issue "Reliability, second
/// round", item 6): negative values, NaN or +Inf, all replaced by 0 when nothing finite and
/// positive is left to replace them with.
fn check_light(path: &Path, env: EnvMap, sanitized: Sanitized) -> Result<(EnvMap, Sanitized)> {
    if env.is_black() {
        bail!("{}: the environment map is black ({}); expected a map with light in it", path.display(), why_black(&sanitized));
    }
    Ok((env, sanitized))
}

/// What a black map's samples were, for [`check_light`].
fn why_black(s: &Sanitized) -> String {
    let mut parts = Vec::new();
    if s.negative > 0 {
        parts.push(format!("{} negative sample(s), which are no light and were made 0", s.negative));
    }
    if s.nan > 0 {
        parts.push(format!("{} NaN sample(s), non-finite, made 0", s.nan));
    }
    if s.pos_inf > 0 {
        parts.push(format!("{} +Inf sample(s), non-finite, with no finite light to replace them with", s.pos_inf));
    }
    if parts.is_empty() {
        "every texel is 0".to_string()
    } else {
        format!("no positive finite value: it has {}", parts.join("; "))
    }
}
