//! Decoding image files to linear RGBA f32 (docs/design.md "Colour"): PNG/JPEG/WebP are sRGB and are
//! decoded to linear; Radiance `.hdr` and OpenEXR are already linear. The format is found from
//! the file's first bytes, not its name. Decoder limits bound memory before pixels are read.
//!
//! Its parts: the checks on a file's bytes before a decoder runs (`checks`: the format by its
//! first bytes, a JPEG's segment structure), OpenEXR's colour planes (`openexr`) and the
//! conversion of decoded samples to linear light (`linear`); their public items are
//! re-exported here.

mod checks;
mod linear;
mod openexr;

pub(crate) use checks::check_jpeg;
pub(crate) use linear::{for_each_linear_row, linear_rgb_row, RowSamples};
pub(crate) use openexr::read_exr_rgb;

use crate::error::{Error, IoAction, Result};
use checks::{check_magic, NOT_AN_IMAGE};
use image::DynamicImage;
use linear::from_dynamic;
use openexr::from_exr;
use std::io::Read;
use std::path::Path;

/// An image in linear radiance, RGBA interleaved, row 0 at the top.
#[derive(Debug, Clone)]
pub struct LinearImage {
    pub width: usize,
    pub height: usize,
    /// `width·height·4` values; alpha is 1 where the file has none.
    pub rgba: Vec<f32>,
    /// Whether the file carried an alpha channel.
    pub has_alpha: bool,
}

const EXR_MAGIC: [u8; 4] = [0x76, 0x2f, 0x31, 0x01];

/// Whether the file at `path` starts with the OpenEXR magic number.
pub fn is_exr(path: &Path) -> Result<bool> {
    let mut magic = [0u8; 4];
    let n = std::fs::File::open(path)
        .and_then(|mut f| f.read(&mut magic))
        .map_err(|e| Error::io(path, IoAction::Open, e))?;
    Ok(n == 4 && magic == EXR_MAGIC)
}

/// Whether `bytes` start with the OpenEXR magic number.
pub fn is_exr_bytes(bytes: &[u8]) -> bool {
    bytes.starts_with(&EXR_MAGIC)
}

/// Decodes the image at `path` to linear RGBA.
pub fn decode_linear(path: &Path) -> Result<LinearImage> {
    if is_exr(path)? {
        return from_exr(path);
    }
    Ok(from_dynamic(decode_image(path)?))
}

/// The largest side any decoder here is allowed (and the reduced map readers, `envmap`).
pub(crate) const MAX_SIDE: u32 = 16384;

/// Decodes the PNG, JPEG, WebP or Radiance HDR image at `path` as its decoder gives it
/// (8 or 16 bits a sample, or f32 for HDR), with the checks and limits of [`decode_linear`]:
/// what a caller that converts it row by row ([`linear_rgb_row`]) starts from.
pub(crate) fn decode_image(path: &Path) -> Result<DynamicImage> {
    let mut head = [0u8; 64];
    let n = std::fs::File::open(path)
        .and_then(|mut f| f.read(&mut head))
        .map_err(|e| Error::io(path, IoAction::Open, e))?;
    check_magic(&head[..n], &path.display().to_string())?;
    if image::guess_format(&head[..n]).ok() == Some(image::ImageFormat::Jpeg) {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, IoAction::Read, e))?;
        check_jpeg(&bytes, &path.display().to_string())?;
    }
    let reader = image::ImageReader::open(path)
        .map_err(|e| Error::io(path, IoAction::Open, e))?
        .with_guessed_format()
        .map_err(|e| Error::io(path, IoAction::Read, e))?;
    decode_dynamic_with_limits(reader, &path.display().to_string())
}

/// The width and height the image at `path` declares, read from its header without decoding
/// a pixel; `None` when no header this reads says (the decoder then fails with its own message).
pub fn declared_size(path: &Path) -> Result<Option<(usize, usize)>> {
    if is_exr(path)? {
        let Ok(meta) = exr::meta::MetaData::read_from_file(path, false) else {
            return Ok(None);
        };
        return Ok(meta
            .headers
            .iter()
            .map(|h| (h.layer_size.width(), h.layer_size.height()))
            .max_by_key(|&(w, h)| w.saturating_mul(h)));
    }
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, IoAction::Open, e))?;
    Ok(header_size(std::io::BufReader::new(file)))
}

/// The size in the header of the PNG, JPEG, WebP or HDR image `r` starts with. A PNG's
/// is its first chunk (IHDR): nothing after it need be readable.
fn header_size<R: std::io::BufRead + std::io::Seek>(mut r: R) -> Option<(usize, usize)> {
    let mut head = [0u8; 8];
    let n = r.read(&mut head).ok()?;
    r.seek(std::io::SeekFrom::Start(0)).ok()?;
    if image::guess_format(&head[..n]).ok() == Some(image::ImageFormat::Png) {
        let mut d = png::Decoder::new(r);
        return d
            .read_header_info()
            .ok()
            .map(|i| (i.width as usize, i.height as usize));
    }
    let reader = image::ImageReader::new(r).with_guessed_format().ok()?;
    reader
        .into_dimensions()
        .ok()
        .map(|(w, h)| (w as usize, h as usize))
}

/// [`declared_size`] of an image held in memory.
pub fn declared_size_bytes(bytes: &[u8]) -> Option<(usize, usize)> {
    if is_exr_bytes(bytes) {
        let meta =
            exr::meta::MetaData::read_from_buffered(std::io::Cursor::new(bytes), false).ok()?;
        return meta
            .headers
            .iter()
            .map(|h| (h.layer_size.width(), h.layer_size.height()))
            .max_by_key(|&(w, h)| w.saturating_mul(h));
    }
    header_size(std::io::Cursor::new(bytes))
}

/// [`decode_linear`] of an image held in memory (standard input); `what` names it in errors.
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) fn decode_linear_bytes(bytes: &[u8], what: &str) -> Result<LinearImage> {
    if is_exr_bytes(bytes) {
        // The EXR reader wants a file: a private temporary one, removed whatever happens.
        let dir = tempfile_dir()?;
        let path = dir.join("stdin.exr");
        std::fs::write(&path, bytes).map_err(|e| Error::io(&path, IoAction::Write, e))?;
        // Errors name the spooled file; the caller knows it as `what`.
        let r = from_exr(&path).map_err(|e| match e {
            Error::Decode { detail, source, .. } => Error::Decode {
                name: what.to_string(),
                detail,
                source,
            },
            other => other,
        });
        let _ = std::fs::remove_dir_all(&dir);
        return r;
    }
    Ok(from_dynamic(decode_image_bytes(bytes, what)?))
}

/// [`decode_image`] of a PNG, JPEG, WebP or HDR image held in memory.
fn decode_image_bytes(bytes: &[u8], what: &str) -> Result<DynamicImage> {
    check_magic(&bytes[..bytes.len().min(64)], what)?;
    if image::guess_format(bytes).ok() == Some(image::ImageFormat::Jpeg) {
        check_jpeg(bytes, what)?;
    }
    let reader = image::ImageReader::new(std::io::Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| Error::decode_because(what, "cannot read", e))?;
    decode_dynamic_with_limits(reader, what)
}

/// Where an image is read from: a file, or bytes held in memory (standard input) with the
/// name errors give them.
#[derive(Debug, Clone, Copy)]
pub enum Input<'a> {
    File(&'a Path),
    Bytes(&'a [u8], &'a str),
}

/// Decodes `input` and calls `each(rgb, alpha)` with every row, top first: linear RGB (3
/// values a pixel) and alpha (1 where the file has none), the values [`decode_linear`] gives,
/// without its full-size RGBA copy: a PNG, JPEG, WebP or HDR image is held only as its decoder
/// gives it (8 or 16 bits a sample) while its rows are made, so a caller that keeps what it
/// needs (a photo's RGB, a mask's first channel) holds a fraction of it. Returns the width,
/// the height and whether the file carries alpha.
pub fn decode_linear_rows(
    input: Input<'_>,
    each: &mut dyn FnMut(&[f32], &[f32]),
) -> Result<(usize, usize, bool)> {
    let exr = match input {
        Input::File(path) => is_exr(path)?,
        Input::Bytes(bytes, _) => is_exr_bytes(bytes),
    };
    if exr {
        let img = match input {
            Input::File(path) => from_exr(path)?,
            Input::Bytes(bytes, what) => decode_linear_bytes(bytes, what)?,
        };
        let (mut rgb, mut alpha) = (
            Vec::with_capacity(3 * img.width),
            Vec::with_capacity(img.width),
        );
        for row in img.rgba.chunks_exact(4 * img.width.max(1)) {
            rgb.clear();
            alpha.clear();
            for p in row.chunks_exact(4) {
                rgb.extend_from_slice(&p[..3]);
                alpha.push(p[3]);
            }
            each(&rgb, &alpha);
        }
        return Ok((img.width, img.height, img.has_alpha));
    }
    let img = match input {
        Input::File(path) => decode_image(path)?,
        Input::Bytes(bytes, what) => decode_image_bytes(bytes, what)?,
    };
    let has_alpha = img.color().has_alpha();
    for_each_linear_row(&img, |rgb, alpha| {
        each(rgb, alpha);
        Ok::<(), Error>(())
    })?;
    Ok((img.width() as usize, img.height() as usize, has_alpha))
}

fn tempfile_dir() -> Result<std::path::PathBuf> {
    let dir = std::env::temp_dir().join(format!(
        "tnvs-{}-{}",
        std::process::id(),
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos())
    ));
    std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, IoAction::Write, e))?;
    Ok(dir)
}

fn decode_dynamic_with_limits<R: std::io::BufRead + std::io::Seek>(
    mut reader: image::ImageReader<R>,
    what: &str,
) -> Result<DynamicImage> {
    if reader.format().is_none() {
        return Err(Error::decode(what, NOT_AN_IMAGE));
    }
    let mut limits = image::Limits::default();
    let side = MAX_SIDE;
    limits.max_image_width = Some(side);
    limits.max_image_height = Some(side);
    limits.max_alloc = Some(MAX_ALLOC);
    reader.limits(limits);
    reader
        .decode()
        .map_err(|e| Error::decode_because(what, undecodable(), e))
}

/// The most bytes a decoder may allocate.
pub(crate) const MAX_ALLOC: u64 = 4 << 30;

/// What a decoder's failure is called (the same words for every reader of PNG, JPEG, WebP
/// and HDR files, whole or by rows).
pub(crate) fn undecodable() -> String {
    format!("could not decode the image (corrupt, truncated or larger than {MAX_SIDE}×{MAX_SIDE}?)")
}

#[cfg(test)]
mod tests;
