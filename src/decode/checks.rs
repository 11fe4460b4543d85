//! The checks made on an image's bytes before a decoder sees them: its format, found from its
//! first bytes ([`check_magic`]: not an image, or an image of a format tnvs does not read, each
//! named as such), and a JPEG's segment structure ([`check_jpeg`]: the JPEG decoder fills a
//! cut-short or corrupt scan with grey and returns no error). Apart from the decoding in
//! [`super`] because these read only bytes and decide only whether decoding may start.

use crate::error::{Error, Result};

/// What a file whose first bytes are no image format's is called.
pub(super) const NOT_AN_IMAGE: &str =
    "not an image; expected PNG, JPEG, WebP, Radiance HDR or OpenEXR";

/// The format comes from the content: a file whose first bytes are no image format's is
/// "not an image" (an extension says nothing).
/// An image of a format no decoder here reads (GIF, BMP, TIFF, …) is named as such, not left
/// to fail as "corrupt" (issue "Reliability, second round", item 6).
pub(super) fn check_magic(head: &[u8], what: &str) -> Result<()> {
    use image::ImageFormat as F;
    match image::guess_format(head) {
        Err(_) => Err(Error::decode(what, NOT_AN_IMAGE)),
        Ok(F::Png | F::Jpeg | F::WebP | F::Hdr) => Ok(()),
        Ok(other) => {
            let name = other
                .extensions_str()
                .first()
                .map_or_else(|| format!("{other:?}"), |e| e.to_ascii_uppercase());
            Err(Error::decode(what, format!("a {name} image, which tnvs does not read; expected PNG, JPEG, WebP, Radiance HDR or OpenEXR (convert it, e.g. to PNG)")))
        }
    }
}

/// Fails naming `what` when the JPEG in `bytes` is cut short or its structure is broken
/// (issue "Reliability, second round", item 5): the JPEG decoder fills a truncated or
/// corrupt scan with grey and returns no error, where PNG and EXR decoders fail. The file's
/// segments are walked from the start-of-image marker, each by its declared length, and each
/// scan's entropy-coded data to the marker that ends it, up to the end-of-image marker. A
/// flipped byte inside entropy-coded data that makes no marker is not caught here.
pub(crate) fn check_jpeg(bytes: &[u8], what: &str) -> Result<()> {
    jpeg_structure(bytes)
        .map_err(|why| Error::decode(what, format!("the JPEG is cut short or corrupt: {why}")))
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
