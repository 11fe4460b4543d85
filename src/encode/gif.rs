//! The pure-Rust GIF encoder, used when ffmpeg is absent (or not preferred): one global
//! palette for the whole clip, looping forever. A GIF's palette precedes its frames, so the
//! clip is encoded in two passes: frames are spooled as 8-bit sRGB to a temporary file
//! (`Spool`) while every pixel is counted in a fixed-size colour histogram
//! (`Histogram`, `quantize.rs`); at `finish` the palette is chosen from the histogram and
//! the spool is read back and mapped to it. Memory is therefore constant in the number of
//! frames. A clip with at most 256 colours keeps them exactly; otherwise median cut and
//! k-means over the histogram pick 256, and frames are mapped to them with Floyd–Steinberg
//! dithering (as ffmpeg's paletteuse dithers with
//! sierra2_4a), since rendered backgrounds are smooth gradients that would otherwise band.

use super::frame::{ClipFrame, FrameSink};
use super::output::Output;
use super::quantize::Histogram;
use super::spool::Spool;
use anyhow::{anyhow, ensure, Context, Result};
use crossbeam_channel::bounded;
use std::borrow::Cow;
use std::collections::{BTreeMap, HashMap};
use std::io::Write;

/// Per-frame GIF delays in centiseconds for `fps`: rounded from the exact frame times so the
/// clip keeps its average rate (30 fps gives 3, 4, 3, 3, 4, 3 …), at least 2 because
/// browsers slow shorter delays down to 10.
pub(crate) fn delay_cs(index: usize, fps: f32) -> u16 {
    let t = |i: usize| (i as f64 * 100.0 / fps as f64).round();
    (t(index + 1) - t(index)).clamp(2.0, u16::MAX as f64) as u16
}

/// The clip's palette and the map from colours to palette indices. Cloned once per encoding
/// thread: a clone's cache fills on its own, and since each cached entry depends only on its
/// cell, every clone maps a colour to the same index.
#[cfg_attr(feature = "internals", visibility::make(pub))]
#[derive(Clone)]
pub(crate) enum Palette {
    /// Every colour of the clip, exactly.
    Exact {
        rgb: Vec<u8>,
        index: HashMap<[u8; 3], u8>,
    },
    /// 256 representative colours, with a nearest-entry cache.
    Quantized(Nearest),
}

/// Nearest palette entry (squared RGB distance) per 6-bit-per-channel colour cell, computed
/// on first use: at most 2^18 searches of 256 entries however many pixels the clip has, at
/// the cost of deciding for the cell's centre (at most 2 levels per channel away).
#[cfg_attr(feature = "internals", visibility::make(pub))]
#[derive(Clone)]
pub(crate) struct Nearest {
    rgb: Vec<u8>,
    /// The entries channel by channel, padded to 256 with entries no colour is near, so a
    /// search is three fixed-length loops the compiler vectorises (a cache miss was a fifth
    /// of the GIF's mapping time as a scalar loop over the triples).
    planes: Box<[[i32; 256]; 3]>,
    cache: Vec<u16>,
}

impl Nearest {
    const EMPTY: u16 = u16::MAX;
    /// A padding entry's channels: far from every colour, and its squared distance (at most
    /// 3 · 16384² ≈ 8e8) still fits an i32.
    const FAR: i32 = 1 << 14;

    /// At most 256 entries (RGB triples; more are ignored).
    pub(crate) fn new(rgb: Vec<u8>) -> Nearest {
        let mut planes = Box::new([[Self::FAR; 256]; 3]);
        for (i, e) in rgb.chunks_exact(3).take(256).enumerate() {
            for c in 0..3 {
                planes[c][i] = e[c] as i32;
            }
        }
        Nearest {
            rgb,
            planes,
            cache: vec![Self::EMPTY; 1 << 18],
        }
    }

    pub(crate) fn index_of(&mut self, p: &[u8]) -> u8 {
        let key = ((p[0] as usize >> 2) << 12) | ((p[1] as usize >> 2) << 6) | (p[2] as usize >> 2);
        if self.cache[key] == Self::EMPTY {
            let c = [p[0] & !3 | 2, p[1] & !3 | 2, p[2] & !3 | 2].map(|v| v as i32);
            self.cache[key] = self.search(c);
        }
        self.cache[key] as u8
    }

    /// The first entry nearest `c`.
    fn search(&self, c: [i32; 3]) -> u16 {
        let mut d = [0i32; 256];
        for (c, plane) in c.iter().zip(self.planes.iter()) {
            for (d, &e) in d.iter_mut().zip(plane) {
                *d += (e - c) * (e - c);
            }
        }
        let min = d.iter().copied().min().unwrap_or(0);
        d.iter().position(|&v| v == min).unwrap_or(0) as u16
    }
}

impl Palette {
    /// The clip's palette from every pixel of it: its colours exactly where there are at most
    /// 256, else 256 chosen by `Histogram::palette`.
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn for_clip(histogram: &Histogram) -> Palette {
        match histogram.exact_colours(256) {
            Some(colours) => {
                let index = colours
                    .iter()
                    .enumerate()
                    .map(|(i, &c)| (c, i as u8))
                    .collect();
                Palette::Exact {
                    rgb: colours.concat(),
                    index,
                }
            }
            None => Palette::Quantized(Nearest::new(histogram.palette(256))),
        }
    }

    /// The palette as RGB triples (at most 256; a GIF pads it to a power of two).
    pub(crate) fn rgb(&self) -> Vec<u8> {
        match self {
            Palette::Exact { rgb, .. } => rgb.clone(),
            Palette::Quantized(n) => n.rgb.clone(),
        }
    }

    /// Maps RGB pixels to palette indices.
    pub(crate) fn indices_into(&mut self, rgb8: &[u8], out: &mut Vec<u8>) {
        out.clear();
        match self {
            Palette::Exact { index, .. } => {
                // A colour missing here would be a bug in the sampler; index 0 keeps going.
                out.extend(
                    rgb8.chunks_exact(3)
                        .map(|p| index.get(&[p[0], p[1], p[2]]).copied().unwrap_or(0)),
                );
            }
            Palette::Quantized(n) => out.extend(rgb8.chunks_exact(3).map(|p| n.index_of(p))),
        }
    }

    /// Maps a `width`-pixel-wide RGB image to palette indices with Floyd–Steinberg error
    /// diffusion, so smooth gradients (sky, walls) do not turn into flat bands. An exact
    /// palette has no error to diffuse and maps plainly.
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn dithered_indices_into(&mut self, rgb8: &[u8], width: usize, out: &mut Vec<u8>) {
        let Palette::Quantized(n) = self else {
            return self.indices_into(rgb8, out);
        };
        out.clear();
        out.reserve(rgb8.len() / 3);
        // The palette as i32 triples, read once per pixel for the error.
        let entries: Vec<[i32; 3]> = n
            .rgb
            .chunks_exact(3)
            .map(|e| [e[0] as i32, e[1] as i32, e[2] as i32])
            .collect();
        // Error from the row above for this row and from this row for the next, per channel,
        // in 1/16 steps, with one guard cell each side; the error carried to the right
        // neighbour stays in `right`.
        let mut above = vec![[0i32; 3]; width + 2];
        let mut below = vec![[0i32; 3]; width + 2];
        for row in rgb8.chunks_exact(3 * width) {
            let mut right = [0i32; 3];
            for (x, p) in row.chunks_exact(3).enumerate() {
                // `want` is the pixel plus what it inherited.
                let inherited = above[x + 1];
                let want = [0, 1, 2]
                    .map(|c| (p[c] as i32 + (inherited[c] + right[c]) / 16).clamp(0, 255) as u8);
                let k = n.index_of(&want);
                out.push(k);
                let e = entries.get(k as usize).copied().unwrap_or_default();
                for c in 0..3 {
                    let err = want[c] as i32 - e[c];
                    right[c] = 7 * err;
                    below[x][c] += 3 * err;
                    below[x + 1][c] += 5 * err;
                    below[x + 2][c] += err;
                }
            }
            std::mem::swap(&mut above, &mut below);
            below.iter_mut().for_each(|e| *e = [0; 3]);
        }
    }
}

/// The pure-Rust GIF sink.
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) struct GifSink {
    output: Output,
    spool: Spool,
    histogram: Histogram,
    width: usize,
    height: usize,
    fps: f32,
    buf: Vec<u8>,
}

impl GifSink {
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn new(output: Output, width: usize, height: usize, fps: f32) -> Result<GifSink> {
        let name = output.name();
        ensure!(
            width <= u16::MAX as usize && height <= u16::MAX as usize,
            "{name}: a GIF is at most 65535×65535 pixels, got {width}×{height}"
        );
        let spool = Spool::create(output.temp_file("rgb")?, width * height * 3)?;
        Ok(GifSink {
            output,
            spool,
            histogram: Histogram::new(),
            width,
            height,
            fps,
            buf: Vec::new(),
        })
    }
}

impl FrameSink for GifSink {
    fn push(&mut self, frame: &ClipFrame<'_>) -> Result<()> {
        frame.check(self.width, self.height, &self.output.name())?;
        frame.srgb8_into(&mut self.buf);
        self.histogram.add(&self.buf);
        self.spool.push(&self.buf)
    }

    fn finish(self: Box<Self>) -> Result<()> {
        let GifSink {
            output,
            mut spool,
            histogram,
            width,
            height,
            fps,
            ..
        } = *self;
        let name = output.name();
        ensure!(spool.frames() > 0, "{name}: no frames to write");
        let palette = Palette::for_clip(&histogram);
        // Mapping and LZW are independent per frame (the palette is global), so they run on
        // every core while a thread reads the spool and this one writes the frames in order.
        // Memory: a few frames, not the clip.
        let threads = std::thread::available_parallelism()
            .map_or(1, |n| n.get())
            .clamp(1, MAX_ENCODE_THREADS);
        let mut workers: Vec<Palette> = vec![palette.clone(); threads];
        output.write_with(|w: &mut dyn Write| {
            let mut enc = gif::Encoder::new(w, width as u16, height as u16, &palette.rgb())
                .with_context(|| format!("writing {name}"))?;
            enc.set_repeat(gif::Repeat::Infinite)
                .with_context(|| format!("writing {name}"))?;
            let feed = move |send: &mut dyn FnMut(Vec<u8>) -> Result<()>| {
                spool.for_each(|rgb8| send(rgb8.to_vec()))
            };
            encode_on_threads(&mut workers, width, height, feed, |k, lzw| {
                let frame = gif::Frame {
                    width: width as u16,
                    height: height as u16,
                    delay: delay_cs(k, fps),
                    buffer: Cow::Owned(lzw),
                    ..gif::Frame::default()
                };
                enc.write_lzw_pre_encoded_frame(&frame)
                    .with_context(|| format!("writing {name}: frame {k}"))
            })?;
            enc.into_inner()
                .with_context(|| format!("writing {name}"))?;
            Ok(())
        })
    }
}

/// Most threads mapping and compressing frames at once.
const MAX_ENCODE_THREADS: usize = 8;

/// One frame's pixels mapped to `palette` (dithered) and LZW-compressed, as GIF image data.
pub(crate) fn encode_frame(
    palette: &mut Palette,
    rgb8: &[u8],
    width: usize,
    height: usize,
) -> Vec<u8> {
    let mut indices = Vec::with_capacity(width * height);
    palette.dithered_indices_into(rgb8, width, &mut indices);
    let mut frame = gif::Frame {
        width: width as u16,
        height: height as u16,
        buffer: Cow::Owned(indices),
        ..gif::Frame::default()
    };
    frame.make_lzw_pre_encoded();
    frame.buffer.into_owned()
}

/// The frames `feed` hands over (on a thread of its own), each mapped and compressed by
/// [`encode_frame`] on one of `workers.len()` threads (each with its palette) and given to
/// `write` with its index, in order. Returns how many were written. An error anywhere stops
/// the others: every channel end is owned by one thread, so a thread that stops closes its
/// ends and the threads beside it see them closed.
fn encode_on_threads(
    workers: &mut [Palette],
    width: usize,
    height: usize,
    feed: impl FnOnce(&mut dyn FnMut(Vec<u8>) -> Result<()>) -> Result<()> + Send,
    mut write: impl FnMut(usize, Vec<u8>) -> Result<()>,
) -> Result<usize> {
    let n = workers.len().max(1);
    std::thread::scope(|s| {
        let (job_tx, job_rx) = bounded::<(usize, Vec<u8>)>(n);
        let (done_tx, done_rx) = bounded::<(usize, Vec<u8>)>(n);
        let mut handles = Vec::new();
        for palette in workers.iter_mut() {
            let (jobs, done) = (job_rx.clone(), done_tx.clone());
            handles.push(s.spawn(move || {
                for (k, rgb8) in jobs {
                    if done
                        .send((k, encode_frame(palette, &rgb8, width, height)))
                        .is_err()
                    {
                        break; // the writer stopped; its error is the one to report
                    }
                }
            }));
        }
        drop((job_rx, done_tx));
        let feeder = s.spawn(move || {
            let mut k = 0;
            feed(&mut |rgb8| {
                job_tx
                    .send((k, rgb8))
                    .map_err(|_| anyhow!("internal: the GIF encoding threads stopped"))?;
                k += 1;
                Ok(())
            })
        });
        // Frames finish out of order; each waits here until the ones before it are written.
        let mut pending = BTreeMap::new();
        let mut next = 0;
        for (k, lzw) in done_rx {
            pending.insert(k, lzw);
            while let Some(lzw) = pending.remove(&next) {
                write(next, lzw)?;
                next += 1;
            }
        }
        feeder
            .join()
            .map_err(|_| anyhow!("internal: the GIF spool reader panicked"))??;
        for h in handles {
            h.join()
                .map_err(|_| anyhow!("internal: a GIF encoding thread panicked"))?;
        }
        ensure!(
            pending.is_empty(),
            "internal: {} GIF frames encoded but not written",
            pending.len()
        );
        Ok(next)
    })
}

#[cfg(test)]
mod tests;
