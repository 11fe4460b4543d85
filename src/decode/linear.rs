//! Decoded samples to linear light: one row of sRGB 8- or 16-bit or linear f32 samples to
//! linear RGB ([`linear_rgb_row`], every row of an image: [`for_each_linear_row`]) and a whole
//! decoded image to a [`LinearImage`] (`from_dynamic`). Apart from [`super`], which finds the
//! format, checks the bytes and bounds the decoder, because this is arithmetic on what a
//! decoder gave, shared by the whole decode, the row-by-row one and the map readers
//! (`crate::envmap`).

use super::LinearImage;
use image::DynamicImage;

/// How the samples of one decoded row are laid out, for [`linear_rgb_row`].
#[derive(Debug, Clone, Copy)]
pub(crate) enum RowSamples<'a> {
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
///
/// [`decode_linear`]: super::decode_linear
pub(crate) fn linear_rgb_row(row: RowSamples<'_>, out: &mut Vec<f32>) {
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
///
/// [`decode_linear`]: super::decode_linear
pub(crate) fn for_each_linear_row<E>(
    img: &DynamicImage,
    mut each: impl FnMut(&[f32], &[f32]) -> Result<(), E>,
) -> Result<(), E> {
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

pub(super) fn from_dynamic(img: DynamicImage) -> LinearImage {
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
