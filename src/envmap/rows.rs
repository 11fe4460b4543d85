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
    ensure!(w <= MAX_SIDE as usize && h <= MAX_SIDE as usize, "{}: {} (it declares {w}×{h})", path.display(), undecodable());
    ensure!(w >= 1 && h >= 1, "environment map: expected at least 1×1 texels, got {w}×{h}");
    Ok(())
}

/// Opens a Radiance HDR file and reads its header (the `image` crate's parser, so the same
/// files are accepted), leaving the reader at the first scanline.
fn hdr_open(path: &Path) -> Result<(BufReader<std::fs::File>, Size)> {
    let mut r = BufReader::new(std::fs::File::open(path).with_context(|| format!("{}: cannot open", path.display()))?);
    let size = {
        let d = image::codecs::hdr::HdrDecoder::new(&mut r).with_context(|| format!("{}: {}", path.display(), undecodable()))?;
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
        read_scanline(&mut r, &mut line).map_err(|e| anyhow!("{}: {} (scanline {y} of {h}: {e})", path.display(), undecodable()))?;
        rgb.clear();
        rgb.extend(line.iter().flat_map(|&p| rgbe_to_rgb(p)));
        each(&rgb)?;
    }
    Ok(())
}

/// An RGBE texel in linear RGB, to the bit as the `image` crate converts it: 2^(e−136)·c,
/// with e = 0 black and e = 1 through a subnormal intermediate.
fn rgbe_to_rgb([r, g, b, e]: [u8; 4]) -> [f32; 3] {
    let exp = f32::from_bits(if e > 1 { ((e - 1) as u32) << 23 } else { (e as u32) << 22 }) * 0.003_906_25;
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
            let n = n * mult;
            mult *= 256;
            if x + n > width {
                return Err(format!("a run reaches texel {} of {width}", x + n));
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
    let file = BufReader::new(std::fs::File::open(path).with_context(|| format!("{}: cannot open", path.display()))?);
    let bytes = usize::try_from(MAX_ALLOC).unwrap_or(usize::MAX);
    let mut d = png::Decoder::new_with_limits(file, png::Limits { bytes });
    let info = d.read_header_info().with_context(|| format!("{}: {}", path.display(), undecodable()))?;
    let size = (info.width as usize, info.height as usize);
    check_side(path, size)?;
    if info.interlaced {
        return Ok(None);
    }
    d.set_transformations(png::Transformations::EXPAND);
    let reader = d.read_info().with_context(|| format!("{}: {}", path.display(), undecodable()))?;
    Ok(Some((reader, size)))
}

/// The size of a non-interlaced PNG file (its header only), or `None` when it is interlaced.
pub(super) fn png_size(path: &Path) -> Result<Option<Size>> {
    Ok(png_open(path)?.map(|(_, s)| s))
}

/// Calls `each` with every row of the non-interlaced PNG at `path`, decoded one at a time.
pub(super) fn png_rows(path: &Path, each: &mut dyn FnMut(&[f32]) -> Result<()>) -> Result<()> {
    let Some((mut reader, (w, h))) = png_open(path)? else { bail!("{}: an interlaced PNG has no rows to read in order", path.display()) };
    let (colour, depth) = reader.output_color_type();
    let ch = colour.samples();
    let sixteen = match depth {
        png::BitDepth::Eight => false,
        png::BitDepth::Sixteen => true,
        other => bail!("{}: {} ({other:?}-bit samples after expansion)", path.display(), undecodable()),
    };
    let mut rgb = Vec::with_capacity(3 * w);
    for y in 0..h {
        let row = reader.next_row().with_context(|| format!("{}: {} (row {y} of {h})", path.display(), undecodable()))?;
        let Some(row) = row else { bail!("{}: {} (it ends at row {y} of {h})", path.display(), undecodable()) };
        let data = row.data();
        ensure!(data.len() == w * ch * (1 + sixteen as usize), "{}: {} (row {y} holds {} bytes)", path.display(), undecodable(), data.len());
        rgb.clear();
        linear_rgb_row(if sixteen { RowSamples::U16Be(data, ch) } else { RowSamples::U8(data, ch) }, &mut rgb);
        each(&rgb)?;
    }
    // What the whole-image decoder does after the last row: read to the end of the image data.
    reader.next_row().with_context(|| format!("{}: {} (after its last row)", path.display(), undecodable()))?;
    Ok(())
}
