//! Row sources for the reduced reader (`stream.rs`) besides OpenEXR's: Radiance `.hdr`
//! decoded scanline by scanline, non-interlaced PNG decoded row by row (the `png` crate,
//! as the `image` crate drives it), and an image already decoded by the `image` crate
//! (JPEG, WebP, interlaced PNG) converted row by row instead of into one linear copy.
//! Every source hands on interleaved linear RGB rows with exactly the values
//! [`crate::decode::decode_linear`] gives the same file, so a map read this way is the map
//! read whole.

use crate::decode::{linear_rgb_row, undecodable, RowSamples, MAX_ALLOC, MAX_SIDE};
use anyhow::{anyhow, bail, ensure, Context, Result};
use std::io::{BufReader, Read};
use std::path::Path;

/// The width and height a file's header declares.
pub(super) type Size = (usize, usize);

/// Checks a declared size against the limits of the whole-image decoder
/// ([`crate::decode::decode_linear`]), so a file one reader refuses the other refuses too.
fn check_side(path: &Path, (w, h): Size) -> Result<()> {
    ensure!(
        w <= MAX_SIDE as usize && h <= MAX_SIDE as usize,
        "{}: {} (it declares {w}×{h})",
        path.display(),
        undecodable()
    );
    ensure!(
        w >= 1 && h >= 1,
        "environment map: expected at least 1×1 texels, got {w}×{h}"
    );
    Ok(())
}

/// Opens a Radiance HDR file and reads its header (the `image` crate's parser, so the same
/// files are accepted), leaving the reader at the first scanline.
fn hdr_open(path: &Path) -> Result<(BufReader<std::fs::File>, Size)> {
    let mut r = BufReader::new(
        std::fs::File::open(path).with_context(|| format!("{}: cannot open", path.display()))?,
    );
    let size = {
        let d = image::codecs::hdr::HdrDecoder::new(&mut r)
            .with_context(|| format!("{}: {}", path.display(), undecodable()))?;
        let m = d.metadata();
        (m.width as usize, m.height as usize)
    };
    Ok((r, size))
}

/// The size a Radiance HDR file declares (its header only).
pub(super) fn hdr_size(path: &Path) -> Result<Size> {
    let (_, size) = hdr_open(path)?;
    check_side(path, size)?;
    Ok(size)
}

/// Calls `each` with every row of the Radiance HDR file at `path`, decoded one scanline at a
/// time (flat and run-length-encoded scanlines, old and new style, as the `image` crate reads
/// them).
pub(super) fn hdr_rows(path: &Path, each: &mut dyn FnMut(&[f32]) -> Result<()>) -> Result<()> {
    let (mut r, (w, h)) = hdr_open(path)?;
    check_side(path, (w, h))?;
    let mut line = vec![[0u8; 4]; w];
    let mut rgb = Vec::with_capacity(3 * w);
    for y in 0..h {
        read_scanline(&mut r, &mut line).map_err(|e| {
            anyhow!(
                "{}: {} (scanline {y} of {h}: {e})",
                path.display(),
                undecodable()
            )
        })?;
        rgb.clear();
        rgb.extend(line.iter().flat_map(|&p| rgbe_to_rgb(p)));
        each(&rgb)?;
    }
    Ok(())
}

/// An RGBE texel in linear RGB, to the bit as the `image` crate converts it: 2^(e−136)·c,
/// with e = 0 black and e = 1 through a subnormal intermediate.
fn rgbe_to_rgb([r, g, b, e]: [u8; 4]) -> [f32; 3] {
    let exp = f32::from_bits(if e > 1 {
        ((e - 1) as u32) << 23
    } else {
        (e as u32) << 22
    }) * 0.003_906_25;
    [exp * r as f32, exp * g as f32, exp * b as f32]
}

fn read4(r: &mut impl Read) -> std::io::Result<[u8; 4]> {
    let mut b = [0u8; 4];
    r.read_exact(&mut b)?;
    Ok(b)
}

fn read1(r: &mut impl Read) -> std::io::Result<u8> {
    let mut b = [0u8];
    r.read_exact(&mut b)?;
    Ok(b[0])
}

/// One scanline of RGBE texels into `buf` (its width).
fn read_scanline(r: &mut impl Read, buf: &mut [[u8; 4]]) -> std::result::Result<(), String> {
    let width = buf.len();
    let first = read4(r).map_err(|e| e.to_string())?;
    if first[0] == 2 && first[1] == 2 && first[2] < 128 {
        // New style: each component run-length encoded on its own.
        for c in 0..4 {
            let mut pos = 0;
            while pos < width {
                let n = read1(r).map_err(|e| e.to_string())? as usize;
                if n <= 128 {
                    if pos + n > width {
                        return Err(format!("a run reaches texel {} of {width}", pos + n));
                    }
                    let mut vals = [0u8; 128];
                    r.read_exact(&mut vals[..n]).map_err(|e| e.to_string())?;
                    for (k, &v) in vals[..n].iter().enumerate() {
                        buf[pos + k][c] = v;
                    }
                    pos += n;
                } else {
                    let n = n - 128;
                    if pos + n > width {
                        return Err(format!("a run reaches texel {} of {width}", pos + n));
                    }
                    let v = read1(r).map_err(|e| e.to_string())?;
                    for t in &mut buf[pos..pos + n] {
                        t[c] = v;
                    }
                    pos += n;
                }
            }
        }
        return Ok(());
    }
    // Old style: flat texels, (1, 1, 1, n) repeating the previous one n·256^k times.
    let marker = |p: [u8; 4]| (p[..3] == [1, 1, 1]).then_some(p[3] as usize);
    if marker(first).is_some() {
        return Err("the scanline starts with a run marker".into());
    }
    buf[0] = first;
    let (mut x, mut mult, mut prev) = (1, 1, first);
    while x < width {
        let p = read4(r).map_err(|e| e.to_string())?;
        if let Some(n) = marker(p) {
            // Consecutive markers multiply by 256 each: saturating, so a long chain in a
            // corrupt file is a run too long for the line rather than an overflow.
            let n = n.saturating_mul(mult);
            mult = mult.saturating_mul(256);
            if n > width - x {
                return Err(format!(
                    "a run of {n} texels from texel {x} passes the end of the line ({width})"
                ));
            }
            buf[x..x + n].fill(prev);
            x += n;
        } else {
            mult = 1;
            prev = p;
            buf[x] = p;
            x += 1;
        }
    }
    Ok(())
}

/// A PNG reader set up as the `image` crate sets it up (8-bit and smaller samples expanded
/// to 8 bits, palettes to RGB(A), 16 bits kept), or `None` for an interlaced file, whose
/// rows come in seven passes.
fn png_open(path: &Path) -> Result<Option<(png::Reader<BufReader<std::fs::File>>, Size)>> {
    let file = BufReader::new(
        std::fs::File::open(path).with_context(|| format!("{}: cannot open", path.display()))?,
    );
    let bytes = usize::try_from(MAX_ALLOC).unwrap_or(usize::MAX);
    let mut d = png::Decoder::new_with_limits(file, png::Limits { bytes });
    // As the `image` crate's decoder reads them, so a file fails here only where it fails there.
    d.set_ignore_text_chunk(false);
    let info = d
        .read_header_info()
        .with_context(|| format!("{}: {}", path.display(), undecodable()))?;
    let size = (info.width as usize, info.height as usize);
    check_side(path, size)?;
    if info.interlaced {
        return Ok(None);
    }
    d.set_transformations(png::Transformations::EXPAND);
    let reader = d
        .read_info()
        .with_context(|| format!("{}: {}", path.display(), undecodable()))?;
    Ok(Some((reader, size)))
}

/// The size of a non-interlaced PNG file (its header only), or `None` when it is interlaced.
pub(super) fn png_size(path: &Path) -> Result<Option<Size>> {
    Ok(png_open(path)?.map(|(_, s)| s))
}

/// Calls `each` with every row of the non-interlaced PNG at `path`, decoded one at a time.
pub(super) fn png_rows(path: &Path, each: &mut dyn FnMut(&[f32]) -> Result<()>) -> Result<()> {
    let Some((mut reader, (w, h))) = png_open(path)? else {
        bail!(
            "{}: an interlaced PNG has no rows to read in order",
            path.display()
        )
    };
    let (colour, depth) = reader.output_color_type();
    let ch = colour.samples();
    let sixteen = match depth {
        png::BitDepth::Eight => false,
        png::BitDepth::Sixteen => true,
        other => bail!(
            "{}: {} ({other:?}-bit samples after expansion)",
            path.display(),
            undecodable()
        ),
    };
    let mut rgb = Vec::with_capacity(3 * w);
    for y in 0..h {
        let row = reader
            .next_row()
            .with_context(|| format!("{}: {} (row {y} of {h})", path.display(), undecodable()))?;
        let Some(row) = row else {
            bail!(
                "{}: {} (it ends at row {y} of {h})",
                path.display(),
                undecodable()
            )
        };
        let data = row.data();
        ensure!(
            data.len() == w * ch * (1 + sixteen as usize),
            "{}: {} (row {y} holds {} bytes)",
            path.display(),
            undecodable(),
            data.len()
        );
        rgb.clear();
        linear_rgb_row(
            if sixteen {
                RowSamples::U16Be(data, ch)
            } else {
                RowSamples::U8(data, ch)
            },
            &mut rgb,
        );
        each(&rgb)?;
    }
    // What the whole-image decoder does after the last row: read to the end of the image data.
    reader
        .next_row()
        .with_context(|| format!("{}: {} (after its last row)", path.display(), undecodable()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::super::{load, load_for_footprint, EnvMap};
    use image::{DynamicImage, ImageFormat};
    use std::f32::consts::TAU;
    use std::path::Path;

    /// The map read reduced for every footprint that drops levels is the whole map with those
    /// levels dropped, to the bit, and says which level it starts at.
    fn reduced_equals_whole(path: &Path) {
        let (whole, report) = load(path).unwrap();
        let w = whole.levels()[0].width;
        for skip in 1..whole.levels().len() {
            let footprint = TAU / (w as f32 / (1u32 << skip) as f32) * 1.0001;
            assert_eq!(
                EnvMap::levels_finer_than(w, footprint),
                skip,
                "{}",
                path.display()
            );
            let (reduced, r2) = load_for_footprint(path, footprint).unwrap();
            assert_eq!(
                report,
                r2,
                "{} skip {skip}: the same texels are reported",
                path.display()
            );
            assert_eq!(
                reduced.first_level(),
                skip,
                "{} skip {skip}",
                path.display()
            );
            let mut expect = whole.clone();
            expect.keep_from_level(skip);
            assert_eq!(
                expect.levels().len(),
                reduced.levels().len(),
                "{} skip {skip}",
                path.display()
            );
            for (a, b) in expect.levels().iter().zip(reduced.levels()) {
                assert_eq!(
                    (a.width, a.height),
                    (b.width, b.height),
                    "{} skip {skip}",
                    path.display()
                );
                assert!(
                    a.texels == b.texels,
                    "{} skip {skip}: texels differ",
                    path.display()
                );
            }
        }
    }

    /// Radiance in [0, 40) with every texel different, odd sides.
    fn radiance(w: usize, h: usize) -> Vec<[f32; 3]> {
        (0..w * h)
            .map(|k| {
                std::array::from_fn(|c| {
                    ((k * 7 + c * 13) % 97) as f32 * 0.41 + (k % 5) as f32 * 0.001
                })
            })
            .collect()
    }

    fn rgbe([r, g, b]: [f32; 3]) -> [u8; 4] {
        let m = r.max(g).max(b);
        if m < 1e-32 {
            return [0; 4];
        }
        let e = m.log2().floor() as i32 + 1;
        let s = 256.0 / 2f32.powi(e);
        [(r * s) as u8, (g * s) as u8, (b * s) as u8, (e + 128) as u8]
    }

    #[test]
    fn hdr_maps_read_by_scanline_are_the_maps_read_whole() {
        let dir = tempfile::tempdir().unwrap();
        for (w, h) in [(203, 101), (64, 32), (37, 18)] {
            // New-style run-length-encoded scanlines, as the `image` crate writes them.
            let px = radiance(w, h);
            let path = dir.path().join(format!("rle{w}.hdr"));
            let rgb: Vec<image::Rgb<f32>> = px.iter().map(|&p| image::Rgb(p)).collect();
            image::codecs::hdr::HdrEncoder::new(std::fs::File::create(&path).unwrap())
                .encode(&rgb, w, h)
                .unwrap();
            reduced_equals_whole(&path);
            // Flat scanlines with old-style run markers (1, 1, 1, n), and exponents 0 and 1.
            let mut bytes =
                format!("#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y {h} +X {w}\n").into_bytes();
            for y in 0..h {
                let mut x = 0;
                while x < w {
                    let t = rgbe(px[y * w + x]);
                    let t = if x % 11 == 3 {
                        [200, 100, 50, 1]
                    } else if x % 13 == 4 {
                        [9, 9, 9, 0]
                    } else {
                        t
                    };
                    bytes.extend_from_slice(&t);
                    if x % 17 == 5 && x + 4 < w {
                        bytes.extend_from_slice(&[1, 1, 1, 3]);
                        x += 3;
                    }
                    x += 1;
                }
            }
            let path = dir.path().join(format!("flat{w}.hdr"));
            std::fs::write(&path, &bytes).unwrap();
            reduced_equals_whole(&path);
            // Cut short, it is an error naming the file, as read whole.
            let cut = dir.path().join(format!("cut{w}.hdr"));
            std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
            let e = format!("{:#}", load_for_footprint(&cut, 1.0).unwrap_err());
            assert!(
                e.contains(&cut.display().to_string()) && e.contains("could not decode"),
                "{e}"
            );
        }
    }

    #[test]
    fn png_jpeg_and_webp_maps_read_reduced_are_the_maps_read_whole() {
        let dir = tempfile::tempdir().unwrap();
        let (w, h) = (203u32, 101u32);
        let v = |x: u32, y: u32, c: u32| ((x * 7 + y * 3 + c * 50) % 256) as u8;
        let rgb8 = DynamicImage::ImageRgb8(image::RgbImage::from_fn(w, h, |x, y| {
            image::Rgb([v(x, y, 0), v(x, y, 1), v(x, y, 2)])
        }));
        let la16 = DynamicImage::ImageLumaA16(image::ImageBuffer::from_fn(w, h, |x, y| {
            image::LumaA([v(x, y, 0) as u16 * 257 + 3, 40000])
        }));
        let rgba8 = DynamicImage::ImageRgba8(image::RgbaImage::from_fn(64, 32, |x, y| {
            image::Rgba([v(x, y, 0), 0, v(x, y, 2), v(x, y, 1)])
        }));
        for (name, img, format) in [
            ("rgb8.png", &rgb8, ImageFormat::Png),
            ("la16.png", &la16, ImageFormat::Png),
            ("rgba8.png", &rgba8, ImageFormat::Png),
            ("rgb8.jpg", &rgb8, ImageFormat::Jpeg),
            ("rgba8.webp", &rgba8, ImageFormat::WebP),
        ] {
            let path = dir.path().join(name);
            img.save_with_format(&path, format).unwrap();
            reduced_equals_whole(&path);
        }
        // Palette and low-bit grey, expanded to 8 bits by the decoder (the `png` crate writes
        // them; it writes no interlaced files, whose path is JPEG's and WebP's above).
        for (name, colour, depth) in [
            ("pal.png", png::ColorType::Indexed, png::BitDepth::Four),
            ("grey2.png", png::ColorType::Grayscale, png::BitDepth::Two),
        ] {
            let path = dir.path().join(name);
            let mut e = png::Encoder::new(
                std::io::BufWriter::new(std::fs::File::create(&path).unwrap()),
                w,
                h,
            );
            e.set_color(colour);
            e.set_depth(depth);
            if colour == png::ColorType::Indexed {
                e.set_palette(
                    (0..16u8)
                        .flat_map(|k| [k * 16, 255 - k * 9, k * 5])
                        .collect::<Vec<u8>>(),
                );
            }
            let line = (w * depth as u32).div_ceil(8) as usize;
            let data: Vec<u8> = (0..line * h as usize)
                .map(|k| (k * 37 % 251) as u8)
                .collect();
            e.write_header().unwrap().write_image_data(&data).unwrap();
            reduced_equals_whole(&path);
        }
    }
}
