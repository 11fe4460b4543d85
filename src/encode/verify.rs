//! Checking a file that ffmpeg wrote before it is moved into place (issue "Reliability, second
//! round", item 1). ffmpeg 5.1 exits 0 when its final write fails — a full disk at the MP4's
//! index or the GIF's last frames — so its exit status does not say the file is whole. These
//! walk the container's structure from its headers alone (no pixel is decoded, so the check
//! costs a few reads however long the clip) and give the reason a file is not whole:
//!
//! - MP4: the top-level boxes (32-bit size and type, a 64-bit `largesize` when the size is 1,
//!   a size of 0 reaching to the end of the file) must tile the file exactly, and an `ftyp` and
//!   a `moov` (the index, written last) must be among them.
//! - GIF: the header, the global colour table, then extension and image blocks with their
//!   sub-blocks, up to the trailer byte, which must be the file's last.

use std::fs::File;
use std::io::{self, BufReader, Read, Seek, SeekFrom};
use std::path::Path;

/// Why the MP4 at `path` is not whole, or `Ok`.
pub(crate) fn mp4(path: &Path) -> Result<(), String> {
    let mut f = File::open(path).map_err(|e| format!("cannot read it back: {e}"))?;
    let len = f
        .metadata()
        .map_err(|e| format!("cannot read it back: {e}"))?
        .len();
    mp4_boxes(&mut f, len)
}

/// [`mp4`] on any seekable reader of `len` bytes.
pub(crate) fn mp4_boxes(r: &mut (impl Read + Seek), len: u64) -> Result<(), String> {
    let io = |e: io::Error| format!("cannot read it back: {e}");
    if len == 0 {
        return Err("the MP4 file is empty".to_string());
    }
    let (mut at, mut ftyp, mut moov) = (0u64, false, false);
    while at < len {
        let left = len - at;
        if left < 8 {
            return Err(format!(
                "{left} byte(s) after the last MP4 box at offset {at}, too few for a box header"
            ));
        }
        r.seek(SeekFrom::Start(at)).map_err(io)?;
        let mut h = [0u8; 8];
        r.read_exact(&mut h).map_err(io)?;
        let kind = String::from_utf8_lossy(&h[4..]).into_owned();
        let (size, header) = match u32::from_be_bytes([h[0], h[1], h[2], h[3]]) {
            0 => (left, 8),
            1 => {
                if left < 16 {
                    return Err(format!(
                        "MP4 box '{kind}' at offset {at} is cut short in its 64-bit size"
                    ));
                }
                let mut big = [0u8; 8];
                r.read_exact(&mut big).map_err(io)?;
                (u64::from_be_bytes(big), 16)
            }
            n => (n as u64, 8),
        };
        if size < header {
            return Err(format!(
                "MP4 box '{kind}' at offset {at} declares {size} bytes, less than its own header"
            ));
        }
        if size > left {
            return Err(format!("MP4 box '{kind}' at offset {at} declares {size} bytes but only {left} remain: the file is cut short"));
        }
        ftyp |= kind == "ftyp";
        moov |= kind == "moov";
        at += size;
    }
    match (ftyp, moov) {
        (true, true) => Ok(()),
        (false, _) => Err("the MP4 file has no 'ftyp' box".to_string()),
        (true, false) => {
            Err("the MP4 file has no 'moov' box (its index, written last)".to_string())
        }
    }
}

/// Why the GIF at `path` is not whole, or `Ok`.
pub(crate) fn gif(path: &Path) -> Result<(), String> {
    let f = File::open(path).map_err(|e| format!("cannot read it back: {e}"))?;
    let len = f
        .metadata()
        .map_err(|e| format!("cannot read it back: {e}"))?
        .len();
    gif_blocks(&mut BufReader::new(f), len)
}

/// [`gif()`] on any reader of `len` bytes.
pub(crate) fn gif_blocks(r: &mut impl Read, len: u64) -> Result<(), String> {
    let mut g = Counted { r, at: 0 };
    let short =
        |at: u64| format!("the GIF file ends at byte {at}, inside a block: it is cut short");
    let mut head = [0u8; 13];
    g.read(&mut head).map_err(|_| short(g.at))?;
    if &head[..6] != b"GIF89a" && &head[..6] != b"GIF87a" {
        return Err("the file does not start with a GIF header".to_string());
    }
    g.skip(colour_table(head[10])).map_err(|_| short(g.at))?;
    loop {
        let mut b = [0u8; 1];
        g.read(&mut b).map_err(|_| {
            format!(
                "the GIF file ends at byte {} without its trailer: it is cut short",
                g.at
            )
        })?;
        match b[0] {
            0x21 => {
                g.skip(1).map_err(|_| short(g.at))?;
                g.sub_blocks().map_err(|_| short(g.at))?;
            }
            0x2C => {
                let mut d = [0u8; 9];
                g.read(&mut d).map_err(|_| short(g.at))?;
                // The local colour table, then the LZW code size.
                g.skip(colour_table(d[8]) + 1).map_err(|_| short(g.at))?;
                g.sub_blocks().map_err(|_| short(g.at))?;
            }
            0x3B if g.at == len => return Ok(()),
            0x3B => return Err(format!("the GIF trailer is at byte {} of {len}", g.at - 1)),
            other => {
                return Err(format!(
                    "byte {} of the GIF file is 0x{other:02x}, not a block",
                    g.at - 1
                ))
            }
        }
    }
}

/// The size of the colour table a GIF flags byte declares (0 without one).
fn colour_table(flags: u8) -> u64 {
    if flags & 0x80 != 0 {
        3 << ((flags & 7) + 1)
    } else {
        0
    }
}

/// A reader that counts its position.
struct Counted<'a, R: Read> {
    r: &'a mut R,
    at: u64,
}

impl<R: Read> Counted<'_, R> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<()> {
        self.r.read_exact(buf)?;
        self.at += buf.len() as u64;
        Ok(())
    }

    fn skip(&mut self, n: u64) -> io::Result<()> {
        let got = io::copy(&mut self.r.take(n), &mut io::sink())?;
        self.at += got;
        if got < n {
            return Err(io::ErrorKind::UnexpectedEof.into());
        }
        Ok(())
    }

    /// Data sub-blocks up to their terminator.
    fn sub_blocks(&mut self) -> io::Result<()> {
        loop {
            let mut n = [0u8; 1];
            self.read(&mut n)?;
            if n[0] == 0 {
                return Ok(());
            }
            self.skip(n[0] as u64)?;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Cursor;

    fn boxed(kind: &[u8; 4], body: usize) -> Vec<u8> {
        let mut b = ((body + 8) as u32).to_be_bytes().to_vec();
        b.extend_from_slice(kind);
        b.resize(body + 8, 0);
        b
    }

    fn check_mp4(bytes: &[u8]) -> Result<(), String> {
        mp4_boxes(&mut Cursor::new(bytes), bytes.len() as u64)
    }

    #[test]
    fn mp4_boxes_must_tile_the_file_and_hold_ftyp_and_moov() {
        let whole = [boxed(b"ftyp", 16), boxed(b"moov", 40), boxed(b"mdat", 100)].concat();
        assert_eq!(check_mp4(&whole), Ok(()));
        let e = check_mp4(&whole[..whole.len() - 10]).unwrap_err();
        assert!(e.contains("'mdat'") && e.contains("cut short"), "{e}");
        let e = check_mp4(&[boxed(b"ftyp", 16), boxed(b"mdat", 100)].concat()).unwrap_err();
        assert!(e.contains("'moov'"), "{e}");
        assert!(check_mp4(&[whole.clone(), vec![0, 0, 0]].concat())
            .unwrap_err()
            .contains("too few"));
        assert!(check_mp4(&[]).unwrap_err().contains("empty"));
        // A 64-bit size, and a last box of size 0 (to the end of the file).
        let mut large = vec![0, 0, 0, 1];
        large.extend_from_slice(b"mdat");
        large.extend_from_slice(&116u64.to_be_bytes());
        large.resize(116, 0);
        assert_eq!(
            check_mp4(&[boxed(b"ftyp", 16), boxed(b"moov", 8), large.clone()].concat()),
            Ok(())
        );
        let mut to_end = boxed(b"mdat", 50);
        to_end[..4].copy_from_slice(&[0, 0, 0, 0]);
        assert_eq!(
            check_mp4(&[boxed(b"ftyp", 16), boxed(b"moov", 8), to_end].concat()),
            Ok(())
        );
        let mut tiny = boxed(b"free", 0);
        tiny[..4].copy_from_slice(&4u32.to_be_bytes());
        assert!(check_mp4(&[boxed(b"ftyp", 16), tiny].concat())
            .unwrap_err()
            .contains("less than its own header"));
    }

    #[test]
    fn a_gif_must_end_with_its_trailer_after_whole_blocks() {
        let mut gif = Vec::new();
        {
            let mut e = ::gif::Encoder::new(&mut gif, 2, 2, &[0, 0, 0, 255, 255, 255]).unwrap();
            e.set_repeat(::gif::Repeat::Infinite).unwrap();
            for _ in 0..3 {
                e.write_frame(&::gif::Frame {
                    width: 2,
                    height: 2,
                    buffer: std::borrow::Cow::Owned(vec![0, 1, 1, 0]),
                    ..Default::default()
                })
                .unwrap();
            }
        }
        let check = |b: &[u8]| gif_blocks(&mut Cursor::new(b), b.len() as u64);
        assert_eq!(check(&gif), Ok(()));
        for cut in [gif.len() - 1, gif.len() * 2 / 3, 20, 5] {
            let e = check(&gif[..cut]).unwrap_err();
            assert!(
                e.contains("cut short") || e.contains("header"),
                "{cut}: {e}"
            );
        }
        assert!(check(&[gif.clone(), vec![0]].concat())
            .unwrap_err()
            .contains("trailer is at byte"));
    }
}
