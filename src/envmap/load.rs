//! Loading an environment map from a file: OpenEXR (any compression the `exr` crate reads,
//! DWAB included), Radiance `.hdr`, and PNG/JPEG/WebP (sRGB, decoded to linear). A caller that
//! knows the finest footprint its lookups take ([`load_for_footprint`]) gets the map without
//! the levels it would never read; an OpenEXR, Radiance HDR or PNG map is then never held at
//! full resolution.

use super::{rows, stream, EnvMap, Sanitized};
use crate::decode::{decode_image, decode_linear, is_exr, read_exr_rgb};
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
    let (env, sanitized) =
        built.with_context(|| format!("reading environment map: {}", path.display()))?;
    check_light(path, env, sanitized)
}

/// [`load`] for lookups no finer than `footprint_rad` (radians per output pixel, the least
/// of every camera that reads the map): the same map with the mip levels finer than that
/// dropped, and never held at full resolution, so memory follows the output's size rather
/// than the file's: OpenEXR is decoded block by block (`stream.rs`), Radiance HDR scanline
/// by scanline and non-interlaced PNG row by row (`rows.rs`), each row reduced as it
/// arrives. JPEG, WebP and interlaced PNG are decoded whole at their own 8 or 16 bits a
/// sample, then reduced row by row (no full-size linear copy, no full-size mip level).
pub fn load_for_footprint(path: &Path, footprint_rad: f32) -> Result<(EnvMap, Sanitized)> {
    let reduced = if is_exr(path).context("reading environment map")? {
        let meta = exr::meta::MetaData::read_from_file(path, false).with_context(|| {
            format!(
                "reading environment map: {}: not a readable OpenEXR file",
                path.display()
            )
        })?;
        let width = meta
            .headers
            .iter()
            .map(|h| h.layer_size.width())
            .max()
            .unwrap_or(0);
        let skip = EnvMap::levels_finer_than(width, footprint_rad);
        if skip > 0 {
            stream::load_reduced(path, skip).context("reading environment map")?
        } else {
            None
        }
    } else {
        load_other_reduced(path, footprint_rad).context("reading environment map")?
    };
    if let Some((env, sanitized)) = reduced {
        return check_light(path, env, sanitized);
    }
    let (mut env, sanitized) = load(path)?;
    env.keep_from_level(env.level_for_footprint(footprint_rad));
    Ok((env, sanitized))
}

/// A PNG, JPEG, WebP or HDR map reduced by the levels `footprint_rad` never reads, or `None`
/// when it reads level 0 (or the file is no image these read: `load` then says why).
fn load_other_reduced(path: &Path, footprint_rad: f32) -> Result<Option<(EnvMap, Sanitized)>> {
    let mut head = [0u8; 16];
    let n = std::fs::File::open(path)
        .and_then(|mut f| std::io::Read::read(&mut f, &mut head))
        .with_context(|| format!("{}: cannot open", path.display()))?;
    let skip_for = |(w, _): rows::Size| EnvMap::levels_finer_than(w, footprint_rad);
    match image::guess_format(&head[..n]) {
        Ok(image::ImageFormat::Hdr) => {
            let size = rows::hdr_size(path)?;
            let skip = skip_for(size);
            (skip > 0)
                .then(|| stream::reduce_rows(skip, |each| rows::hdr_rows(path, each)))
                .transpose()
        }
        // A PNG without interlacing: row by row.
        Ok(image::ImageFormat::Png) if rows::png_size(path)?.is_some() => {
            let skip = rows::png_size(path)?.map_or(0, skip_for);
            (skip > 0)
                .then(|| stream::reduce_rows(skip, |each| rows::png_rows(path, each)))
                .transpose()
        }
        // Interlaced PNG, JPEG, WebP: decoded whole, but at their own bits a sample.
        Ok(image::ImageFormat::Png | image::ImageFormat::Jpeg | image::ImageFormat::WebP) => {
            let Some(size) = crate::decode::declared_size(path)? else {
                return Ok(None);
            };
            let skip = skip_for(size);
            if skip == 0 {
                return Ok(None);
            }
            let img = decode_image(path)?;
            stream::reduce_rows(skip, |each| {
                crate::decode::for_each_linear_row(&img, |rgb, _| each(rgb))
            })
            .map(Some)
        }
        _ => Ok(None),
    }
}

/// A map without light renders every frame black: say so instead of writing them, naming
/// what made it so when its values were not light to begin with (issue "Reliability, second
/// round", item 6): negative values, NaN or +Inf, all replaced by 0 when nothing finite and
/// positive is left to replace them with.
fn check_light(path: &Path, env: EnvMap, sanitized: Sanitized) -> Result<(EnvMap, Sanitized)> {
    if env.is_black() {
        bail!(
            "{}: the environment map is black ({}); expected a map with light in it",
            path.display(),
            why_black(&sanitized)
        );
    }
    Ok((env, sanitized))
}

/// What a black map's samples were, for [`check_light`].
fn why_black(s: &Sanitized) -> String {
    let mut parts = Vec::new();
    if s.negative > 0 {
        parts.push(format!(
            "{} negative sample(s), which are no light and were made 0",
            s.negative
        ));
    }
    if s.nan > 0 {
        parts.push(format!("{} NaN sample(s), non-finite, made 0", s.nan));
    }
    if s.pos_inf > 0 {
        parts.push(format!(
            "{} +Inf sample(s), non-finite, with no finite light to replace them with",
            s.pos_inf
        ));
    }
    if parts.is_empty() {
        "every texel is 0".to_string()
    } else {
        format!("no positive finite value: it has {}", parts.join("; "))
    }
}
