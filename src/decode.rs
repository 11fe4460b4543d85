//! Decoding image files to linear RGBA f32 (docs/design.md "Colour"): PNG/JPEG/WebP are sRGB and are
//! decoded to linear; Radiance `.hdr` and OpenEXR are already linear. The format is found from
//! the file's first bytes, not its name. Decoder limits bound memory before pixels are read.

use crate::exrio;
use anyhow::{bail, Context, Result};
use image::DynamicImage;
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
        .with_context(|| format!("{}: cannot open", path.display()))?;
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
pub const MAX_SIDE: u32 = 16384;

/// Decodes the PNG, JPEG, WebP or Radiance HDR image at `path` as its decoder gives it
/// (8 or 16 bits a sample, or f32 for HDR), with the checks and limits of [`decode_linear`]:
/// what a caller that converts it row by row ([`linear_rgb_row`]) starts from.
pub fn decode_image(path: &Path) -> Result<DynamicImage> {
    let mut head = [0u8; 64];
    let n = std::fs::File::open(path)
        .and_then(|mut f| f.read(&mut head))
        .with_context(|| format!("{}: cannot open", path.display()))?;
    check_magic(&head[..n], &path.display().to_string())?;
    if image::guess_format(&head[..n]).ok() == Some(image::ImageFormat::Jpeg) {
        let bytes =
            std::fs::read(path).with_context(|| format!("{}: cannot read", path.display()))?;
        check_jpeg(&bytes, &path.display().to_string())?;
    }
    let reader = image::ImageReader::open(path)
        .with_context(|| format!("{}: cannot open", path.display()))?
        .with_guessed_format()
        .with_context(|| format!("{}: cannot read", path.display()))?;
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
    let file =
        std::fs::File::open(path).with_context(|| format!("{}: cannot open", path.display()))?;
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
pub fn decode_linear_bytes(bytes: &[u8], what: &str) -> Result<LinearImage> {
    if is_exr_bytes(bytes) {
        // The EXR reader wants a file: a private temporary one, removed whatever happens.
        let dir = tempfile_dir()?;
        let path = dir.join("stdin.exr");
        std::fs::write(&path, bytes)
            .with_context(|| format!("{what}: cannot spool to {}", path.display()))?;
        let r = from_exr(&path).map_err(|e| anyhow::anyhow!("{what}: {e:#}"));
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
        .with_context(|| format!("{what}: cannot read"))?;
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
        Ok(())
    })?;
    Ok((img.width() as usize, img.height() as usize, has_alpha))
}

/// The format comes from the content: a file whose first bytes are no image format's is
/// "not an image" (an extension says nothing).
/// An image of a format no decoder here reads (GIF, BMP, TIFF, …) is named as such, not left
/// to fail as "corrupt" (issue "Reliability, second round", item 6).
fn check_magic(head: &[u8], what: &str) -> Result<()> {
    use image::ImageFormat as F;
    match image::guess_format(head) {
        Err(_) => bail!("{what}: not an image; expected PNG, JPEG, WebP, Radiance HDR or OpenEXR"),
        Ok(F::Png | F::Jpeg | F::WebP | F::Hdr) => Ok(()),
        Ok(other) => {
            let name = other
                .extensions_str()
                .first()
                .map_or_else(|| format!("{other:?}"), |e| e.to_ascii_uppercase());
            bail!("{what}: a {name} image, which tnvs does not read; expected PNG, JPEG, WebP, Radiance HDR or OpenEXR (convert it, e.g. to PNG)")
        }
    }
}

/// Fails naming `what` when the JPEG in `bytes` is cut short or its structure is broken
/// (issue "Reliability, second round", item 5): the JPEG decoder fills a truncated or
/// corrupt scan with grey and returns no error, where PNG and EXR decoders fail. The file's
/// segments are walked from the start-of-image marker, each by its declared length, and each
/// scan's entropy-coded data to the marker that ends it, up to the end-of-image marker. A
/// flipped byte inside entropy-coded data that makes no marker is not caught here.
pub fn check_jpeg(bytes: &[u8], what: &str) -> Result<()> {
    jpeg_structure(bytes)
        .map_err(|why| anyhow::anyhow!("{what}: the JPEG is cut short or corrupt: {why}"))
}

/// Why the JPEG in `bytes` is not whole, or `Ok`.
fn jpeg_structure(b: &[u8]) -> std::result::Result<(), String> {
    let short = |at: usize| {
        format!("it ends at byte {at} of a segment, without its end-of-image marker (truncated?)")
    };
    if !b.starts_with(&[0xFF, 0xD8]) {
        return Err("no start-of-image marker".into());
    }
    let mut at = 2;
    loop {
        if at + 2 > b.len() {
            return Err(format!(
                "it ends at byte {at} without its end-of-image marker (truncated?)"
            ));
        }
        if b[at] != 0xFF {
            return Err(format!(
                "byte {at} is 0x{:02x} where a marker should start",
                b[at]
            ));
        }
        let marker = b[at + 1];
        match marker {
            // Fill bytes before a marker.
            0xFF => at += 1,
            0xD9 => return Ok(()),
            0x01 | 0xD0..=0xD7 => at += 2,
            0x00 | 0xD8 => {
                return Err(format!(
                    "byte {at} holds marker 0x{marker:02x}, which cannot stand there"
                ))
            }
            _ => {
                if at + 4 > b.len() {
                    return Err(short(b.len()));
                }
                let len = u16::from_be_bytes([b[at + 2], b[at + 3]]) as usize;
                if len < 2 || at + 2 + len > b.len() {
                    return Err(short(b.len()));
                }
                at += 2 + len;
                if marker == 0xDA {
                    at = scan_end(b, at)
                        .ok_or_else(|| format!("its last scan reaches the end of the file (byte {}) without the end-of-image marker (truncated?)", b.len()))?;
                }
            }
        }
    }
}

/// Where the entropy-coded data starting at `at` ends: the first marker other than a stuffed
/// byte (`FF 00`) or a restart marker, or `None` at the end of the data.
fn scan_end(b: &[u8], mut at: usize) -> Option<usize> {
    while at + 1 < b.len() {
        if b[at] == 0xFF
            && b[at + 1] != 0x00
            && !(0xD0..=0xD7).contains(&b[at + 1])
            && b[at + 1] != 0xFF
        {
            return Some(at);
        }
        at += 1;
    }
    None
}

fn tempfile_dir() -> Result<std::path::PathBuf> {
    let dir = std::env::temp_dir().join(format!(
        "tnvs-{}-{}",
        std::process::id(),
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos())
    ));
    std::fs::create_dir_all(&dir)
        .with_context(|| format!("{}: cannot create a temporary folder", dir.display()))?;
    Ok(dir)
}

fn decode_dynamic_with_limits<R: std::io::BufRead + std::io::Seek>(
    mut reader: image::ImageReader<R>,
    what: &str,
) -> Result<DynamicImage> {
    if reader.format().is_none() {
        bail!("{what}: not an image; expected PNG, JPEG, WebP, Radiance HDR or OpenEXR");
    }
    let mut limits = image::Limits::default();
    let side = MAX_SIDE;
    limits.max_image_width = Some(side);
    limits.max_image_height = Some(side);
    limits.max_alloc = Some(MAX_ALLOC);
    reader.limits(limits);
    reader
        .decode()
        .with_context(|| format!("{what}: {}", undecodable()))
}

/// The most bytes a decoder may allocate.
pub const MAX_ALLOC: u64 = 4 << 30;

/// What a decoder's failure is called (the same words for every reader of PNG, JPEG, WebP
/// and HDR files, whole or by rows).
pub fn undecodable() -> String {
    format!("could not decode the image (corrupt, truncated or larger than {MAX_SIDE}×{MAX_SIDE}?)")
}

/// How the samples of one decoded row are laid out, for [`linear_rgb_row`].
#[derive(Debug, Clone, Copy)]
pub enum RowSamples<'a> {
    /// sRGB-encoded 8-bit samples, `channels` (1 grey, 2 grey+alpha, 3 RGB, 4 RGBA) a pixel.
    U8(&'a [u8], usize),
    /// sRGB-encoded 16-bit samples in native byte order.
    U16(&'a [u16], usize),
    /// Big-endian 16-bit samples as bytes (a PNG row).
    U16Be(&'a [u8], usize),
    /// Linear f32 samples, 3 or 4 a pixel.
    F32(&'a [f32], usize),
}

/// Appends to `out` the linear RGB (3 values a pixel) of one decoded row: exactly what
/// [`decode_linear`] makes of those samples (grey is copied to R, G and B; alpha dropped).
pub fn linear_rgb_row(row: RowSamples<'_>, out: &mut Vec<f32>) {
    let grey_or_rgb = |ch: usize, s: &dyn Fn(usize) -> f32, px: usize, out: &mut Vec<f32>| {
        for p in 0..px {
            if ch < 3 {
                let g = s(p * ch);
                out.extend_from_slice(&[g, g, g]);
            } else {
                out.extend_from_slice(&[s(p * ch), s(p * ch + 1), s(p * ch + 2)]);
            }
        }
    };
    match row {
        RowSamples::U8(b, ch) => {
            let lut = crate::colour::srgb8_table();
            grey_or_rgb(ch, &|i| lut[b[i] as usize], b.len() / ch, out)
        }
        RowSamples::U16(b, ch) => grey_or_rgb(
            ch,
            &|i| crate::colour::srgb_to_linear(b[i] as f32 / 65535.0),
            b.len() / ch,
            out,
        ),
        RowSamples::U16Be(b, ch) => grey_or_rgb(
            ch,
            &|i| {
                crate::colour::srgb_to_linear(
                    u16::from_be_bytes([b[2 * i], b[2 * i + 1]]) as f32 / 65535.0,
                )
            },
            b.len() / 2 / ch,
            out,
        ),
        RowSamples::F32(b, ch) => grey_or_rgb(ch, &|i| b[i], b.len() / ch, out),
    }
}

/// Calls `each(rgb, alpha)` with the linear RGB of every row of `img` in order
/// ([`linear_rgb_row`]) and its alpha (1 where the image has none), as [`decode_linear`]
/// makes them.
pub fn for_each_linear_row(
    img: &DynamicImage,
    mut each: impl FnMut(&[f32], &[f32]) -> Result<()>,
) -> Result<()> {
    let converted;
    let img = match img {
        DynamicImage::ImageLuma8(_)
        | DynamicImage::ImageLumaA8(_)
        | DynamicImage::ImageRgb8(_)
        | DynamicImage::ImageRgba8(_)
        | DynamicImage::ImageLuma16(_)
        | DynamicImage::ImageLumaA16(_)
        | DynamicImage::ImageRgb16(_)
        | DynamicImage::ImageRgba16(_)
        | DynamicImage::ImageRgb32F(_)
        | DynamicImage::ImageRgba32F(_) => img,
        other => {
            converted = DynamicImage::ImageRgba8(other.to_rgba8());
            &converted
        }
    };
    let (w, h) = (img.width() as usize, img.height() as usize);
    let ch = img.color().channel_count() as usize;
    // Alpha is the last sample of a grey+alpha or RGBA pixel.
    let alpha_at = (ch == 2 || ch == 4).then_some(ch - 1);
    let (mut row, mut alpha) = (Vec::with_capacity(3 * w), Vec::with_capacity(w));
    for y in 0..h {
        row.clear();
        alpha.clear();
        let span = y * w * ch..(y + 1) * w * ch;
        macro_rules! from {
            ($raw:expr, $kind:ident, $one:expr) => {{
                let raw = &$raw[span];
                linear_rgb_row(RowSamples::$kind(raw, ch), &mut row);
                match alpha_at {
                    Some(a) => alpha.extend(raw.chunks_exact(ch).map(|p| p[a] as f32 / $one)),
                    None => alpha.resize(w, 1.0),
                }
            }};
        }
        match img {
            DynamicImage::ImageLuma16(b) => from!(b.as_raw(), U16, 65535.0),
            DynamicImage::ImageLumaA16(b) => from!(b.as_raw(), U16, 65535.0),
            DynamicImage::ImageRgb16(b) => from!(b.as_raw(), U16, 65535.0),
            DynamicImage::ImageRgba16(b) => from!(b.as_raw(), U16, 65535.0),
            DynamicImage::ImageRgb32F(b) => from!(b.as_raw(), F32, 1.0),
            DynamicImage::ImageRgba32F(b) => from!(b.as_raw(), F32, 1.0),
            _ => from!(img.as_bytes(), U8, 255.0),
        }
        each(&row, &alpha)?;
    }
    Ok(())
}

fn from_dynamic(img: DynamicImage) -> LinearImage {
    let (width, height) = (img.width() as usize, img.height() as usize);
    let has_alpha = img.color().has_alpha();
    let rgba: Vec<f32> = match &img {
        DynamicImage::ImageRgb32F(_) | DynamicImage::ImageRgba32F(_) => img.to_rgba32f().into_raw(),
        DynamicImage::ImageLuma16(_)
        | DynamicImage::ImageLumaA16(_)
        | DynamicImage::ImageRgb16(_)
        | DynamicImage::ImageRgba16(_) => img
            .to_rgba16()
            .into_raw()
            .chunks_exact(4)
            .flat_map(|p| {
                let f = |c: u16| crate::colour::srgb_to_linear(c as f32 / 65535.0);
                [f(p[0]), f(p[1]), f(p[2]), p[3] as f32 / 65535.0]
            })
            .collect(),
        _ => {
            let lut = crate::colour::srgb8_table();
            img.to_rgba8()
                .into_raw()
                .chunks_exact(4)
                .flat_map(|p| {
                    [
                        lut[p[0] as usize],
                        lut[p[1] as usize],
                        lut[p[2] as usize],
                        p[3] as f32 / 255.0,
                    ]
                })
                .collect()
        }
    };
    LinearImage {
        width,
        height,
        rgba,
        has_alpha,
    }
}

/// The R G B planes (or Y as grey) and the alpha plane, if any, of an OpenEXR image.
pub struct ExrRgb {
    pub width: usize,
    pub height: usize,
    pub rgb: [Vec<f32>; 3],
    pub alpha: Option<Vec<f32>>,
}

/// Reads the colour planes of the OpenEXR image at `path`.
pub fn read_exr_rgb(path: &Path) -> Result<ExrRgb> {
    let mut p = exrio::read(path)?;
    let alpha = p.planes.remove("A");
    let rgb = if ["R", "G", "B"].iter().all(|c| p.get(c).is_some()) {
        let [r, g, b]: [Vec<f32>; 3] = p
            .take_all(&["R", "G", "B"], path, "R G B")?
            .try_into()
            .unwrap();
        [r, g, b]
    } else if let Some(y) = p.planes.remove("Y") {
        [y.clone(), y.clone(), y]
    } else {
        p.take_all(
            &["R", "G", "B"],
            path,
            "an RGB image (channels R G B, or Y)",
        )?;
        unreachable!("take_all fails when a channel is missing")
    };
    Ok(ExrRgb {
        width: p.width,
        height: p.height,
        rgb,
        alpha,
    })
}

fn from_exr(path: &Path) -> Result<LinearImage> {
    let ExrRgb {
        width,
        height,
        rgb,
        alpha,
    } = read_exr_rgb(path)?;
    let mut rgba = Vec::with_capacity(width * height * 4);
    for k in 0..width * height {
        rgba.extend_from_slice(&[
            rgb[0][k],
            rgb[1][k],
            rgb[2][k],
            alpha.as_ref().map_or(1.0, |a| a[k]),
        ]);
    }
    Ok(LinearImage {
        width,
        height,
        rgba,
        has_alpha: alpha.is_some(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::ImageFormat;

    /// Row by row, a photo or mask is what [`decode_linear`] makes of it, to the bit, from a
    /// file or from bytes, with alpha 1 where the file has none.
    #[test]
    fn rows_are_the_whole_decode() {
        let dir = tempfile::tempdir().unwrap();
        let (w, h) = (37u32, 19u32);
        let v = |x: u32, y: u32, c: u32| ((x * 7 + y * 3 + c * 50) % 256) as u8;
        let rgb8 = DynamicImage::ImageRgb8(image::RgbImage::from_fn(w, h, |x, y| {
            image::Rgb([v(x, y, 0), v(x, y, 1), v(x, y, 2)])
        }));
        let rgba8 = DynamicImage::ImageRgba8(image::RgbaImage::from_fn(w, h, |x, y| {
            image::Rgba([v(x, y, 0), 9, v(x, y, 2), v(x, y, 1)])
        }));
        let la8 = DynamicImage::ImageLumaA8(image::ImageBuffer::from_fn(w, h, |x, y| {
            image::LumaA([v(x, y, 0), v(x, y, 2)])
        }));
        let rgb16 = DynamicImage::ImageRgb16(image::ImageBuffer::from_fn(w, h, |x, y| {
            image::Rgb([v(x, y, 0) as u16 * 250, 7, 65535])
        }));
        let hdr = DynamicImage::ImageRgb32F(image::ImageBuffer::from_fn(w, h, |x, y| {
            image::Rgb([x as f32 * 0.3, y as f32, 1e-3])
        }));
        let mut paths = Vec::new();
        for (name, img, format) in [
            ("a.png", &rgb8, ImageFormat::Png),
            ("b.png", &rgba8, ImageFormat::Png),
            ("c.png", &la8, ImageFormat::Png),
            ("d.png", &rgb16, ImageFormat::Png),
            ("e.jpg", &rgb8, ImageFormat::Jpeg),
            ("f.webp", &rgba8, ImageFormat::WebP),
            ("g.hdr", &hdr, ImageFormat::Hdr),
        ] {
            let path = dir.path().join(name);
            img.save_with_format(&path, format).unwrap();
            paths.push(path);
        }
        let plane: Vec<f32> = (0..w * h).map(|k| k as f32 / 7.0).collect();
        let exr = dir.path().join("h.exr");
        crate::exrio::write(
            &exr,
            w as usize,
            h as usize,
            &[("R", &plane), ("G", &plane), ("B", &plane), ("A", &plane)],
        )
        .unwrap();
        paths.push(exr);
        for path in &paths {
            let whole = decode_linear(path).unwrap();
            let bytes = std::fs::read(path).unwrap();
            for input in [Input::File(path), Input::Bytes(&bytes, "bytes")] {
                let mut rgba = Vec::new();
                let (rw, rh, alpha) = decode_linear_rows(input, &mut |rgb, a| {
                    assert_eq!(rgb.len(), 3 * a.len());
                    for (p, &a) in rgb.chunks_exact(3).zip(a) {
                        rgba.extend_from_slice(&[p[0], p[1], p[2], a]);
                    }
                })
                .unwrap();
                assert_eq!(
                    (rw, rh, alpha),
                    (whole.width, whole.height, whole.has_alpha),
                    "{}",
                    path.display()
                );
                assert!(
                    rgba == whole.rgba,
                    "{}: rows differ from the whole decode",
                    path.display()
                );
            }
            assert_eq!(
                declared_size(path).unwrap(),
                Some((w as usize, h as usize)),
                "{}",
                path.display()
            );
            assert_eq!(
                declared_size_bytes(&bytes),
                Some((w as usize, h as usize)),
                "{}",
                path.display()
            );
        }
    }
}
