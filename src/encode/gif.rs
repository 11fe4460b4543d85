//! The pure-Rust GIF encoder, used when ffmpeg is absent (or not preferred): one global
//! palette for the whole clip, looping forever. A GIF's palette precedes its frames, so the
//! clip is encoded in two passes: frames are spooled as 8-bit sRGB to a temporary file
//! ([`Spool`]) while a bounded, evenly strided sample of their pixels is kept in memory
//! ([`Sampler`], at most [`SAMPLE_CAP`] pixels); at `finish` the palette is built from the
//! sample and the spool is read back and mapped to it. Memory is therefore constant in the
//! number of frames. A clip with at most 256 colours, all seen, keeps them exactly; otherwise
//! NeuQuant (the `color_quant` crate) picks 256, refined by a few k-means rounds, and frames
//! are mapped to it with Floyd–Steinberg dithering (as ffmpeg's paletteuse dithers with
//! sierra2_4a), since rendered backgrounds are smooth gradients that would otherwise band.

use super::frame::{ClipFrame, FrameSink};
use super::output::Output;
use super::spool::Spool;
use anyhow::{ensure, Context, Result};
use color_quant::NeuQuant;
use std::borrow::Cow;
use std::collections::HashMap;
use std::io::Write;

/// Most pixels kept for building the palette (4 MiB of RGBA).
pub const SAMPLE_CAP: usize = 1 << 20;

/// NeuQuant's sampling factor: 1 is best and slowest, 10 its authors' compromise.
const NEUQUANT_SAMPLEFAC: i32 = 10;

/// Per-frame GIF delays in centiseconds for `fps`: rounded from the exact frame times so the
/// clip keeps its average rate (30 fps gives 3, 4, 3, 3, 4, 3 …), at least 2 because
/// browsers slow shorter delays down to 10.
pub fn delay_cs(index: usize, fps: f32) -> u16 {
    let t = |i: usize| (i as f64 * 100.0 / fps as f64).round();
    (t(index + 1) - t(index)).clamp(2.0, u16::MAX as f64) as u16
}

/// A bounded, evenly strided sample of the clip's pixels. When it fills up, every other
/// sample is dropped and the stride doubles, so the sample stays spread over all frames.
#[derive(Debug, Default)]
pub struct Sampler {
    rgba: Vec<u8>,
    stride: usize,
    next: usize,
}

impl Sampler {
    pub fn new() -> Sampler {
        Sampler { rgba: Vec::new(), stride: 1, next: 0 }
    }

    /// Adds the pixels of one RGB frame at the current stride.
    pub fn add(&mut self, rgb8: &[u8]) {
        let n = rgb8.len() / 3;
        // `next` carries the phase across frames so consecutive frames sample different pixels.
        while self.next < n {
            let p = &rgb8[3 * self.next..3 * self.next + 3];
            self.rgba.extend_from_slice(&[p[0], p[1], p[2], 255]);
            self.next += self.stride;
            if self.rgba.len() / 4 >= SAMPLE_CAP {
                self.halve();
            }
        }
        self.next -= n;
    }

    fn halve(&mut self) {
        let kept: Vec<u8> = self.rgba.chunks_exact(4).step_by(2).flatten().copied().collect();
        self.rgba = kept;
        self.stride *= 2;
    }

    /// Whether every pixel so far is in the sample.
    pub fn complete(&self) -> bool {
        self.stride == 1
    }

    pub fn pixels(&self) -> &[u8] {
        &self.rgba
    }
}

/// Rounds of k-means (Lloyd) refinement of NeuQuant's palette over the sample: NeuQuant's
/// network is a good start but leaves entries off their clusters' centres (on a 4096-colour
/// gradient, mean 8.7 → 6.1 levels and worst 28 → 16, see the unit test).
const REFINE_ROUNDS: usize = 3;

/// The clip's palette and the map from colours to palette indices. Cloned once per encoding
/// thread: a clone's cache fills on its own, and since each cached entry depends only on its
/// cell, every clone maps a colour to the same index.
#[derive(Clone)]
pub enum Palette {
    /// Every colour of the clip, exactly.
    Exact { rgb: Vec<u8>, index: HashMap<[u8; 3], u8> },
    /// 256 representative colours, with a nearest-entry cache.
    Quantized(Nearest),
}

/// Nearest palette entry (squared RGB distance) per 6-bit-per-channel colour cell, computed
/// on first use: at most 2^18 searches of 256 entries however many pixels the clip has, at
/// the cost of deciding for the cell's centre (at most 2 levels per channel away).
#[derive(Clone)]
pub struct Nearest {
    rgb: Vec<u8>,
    cache: Vec<u16>,
}

impl Nearest {
    const EMPTY: u16 = u16::MAX;

    pub fn new(rgb: Vec<u8>) -> Nearest {
        Nearest { rgb, cache: vec![Self::EMPTY; 1 << 18] }
    }

    pub fn index_of(&mut self, p: &[u8]) -> u8 {
        let key = ((p[0] as usize >> 2) << 12) | ((p[1] as usize >> 2) << 6) | (p[2] as usize >> 2);
        if self.cache[key] == Self::EMPTY {
            let c = [p[0] & !3 | 2, p[1] & !3 | 2, p[2] & !3 | 2];
            let (best, _) = self.rgb.chunks_exact(3).enumerate().fold((0, i32::MAX), |(bi, bd), (i, e)| {
                let d: i32 = (0..3).map(|j| (e[j] as i32 - c[j] as i32).pow(2)).sum();
                if d < bd {
                    (i, d)
                } else {
                    (bi, bd)
                }
            });
            self.cache[key] = best as u16;
        }
        self.cache[key] as u8
    }
}

impl Palette {
    pub fn from_sample(s: &Sampler) -> Palette {
        if s.complete() {
            let mut index = HashMap::new();
            let mut rgb = Vec::new();
            for p in s.pixels().chunks_exact(4) {
                let c = [p[0], p[1], p[2]];
                if !index.contains_key(&c) {
                    if index.len() == 256 {
                        return Palette::neural(s.pixels());
                    }
                    index.insert(c, index.len() as u8);
                    rgb.extend_from_slice(&c);
                }
            }
            return Palette::Exact { rgb, index };
        }
        Palette::neural(s.pixels())
    }

    fn neural(pixels: &[u8]) -> Palette {
        // NeuQuant learns from pixels/samplefac of its input; repeat a small sample so it
        // gets enough steps to converge (a few-pixel clip otherwise keeps its initial greys).
        let min = 256 * 4 * NEUQUANT_SAMPLEFAC as usize * 16;
        let data: Cow<[u8]> = if pixels.len() < min {
            Cow::Owned(pixels.iter().copied().cycle().take(min.div_ceil(pixels.len()) * pixels.len()).collect())
        } else {
            Cow::Borrowed(pixels)
        };
        let mut rgb = NeuQuant::new(NEUQUANT_SAMPLEFAC, 256, &data).color_map_rgb();
        for _ in 0..REFINE_ROUNDS {
            let mut near = Nearest::new(rgb);
            let mut sum = vec![[0u64; 4]; 256];
            for p in pixels.chunks_exact(4) {
                let s = &mut sum[near.index_of(p) as usize];
                for j in 0..3 {
                    s[j] += p[j] as u64;
                }
                s[3] += 1;
            }
            rgb = near.rgb;
            for (i, s) in sum.iter().enumerate().filter(|(_, s)| s[3] > 0) {
                for j in 0..3 {
                    rgb[3 * i + j] = ((s[j] + s[3] / 2) / s[3]) as u8;
                }
            }
        }
        Palette::Quantized(Nearest::new(rgb))
    }

    /// The palette as RGB triples (at most 256; a GIF pads it to a power of two).
    pub fn rgb(&self) -> Vec<u8> {
        match self {
            Palette::Exact { rgb, .. } => rgb.clone(),
            Palette::Quantized(n) => n.rgb.clone(),
        }
    }

    /// Maps RGB pixels to palette indices.
    pub fn indices_into(&mut self, rgb8: &[u8], out: &mut Vec<u8>) {
        out.clear();
        match self {
            Palette::Exact { index, .. } => {
                // A colour missing here would be a bug in the sampler; index 0 keeps going.
                out.extend(rgb8.chunks_exact(3).map(|p| index.get(&[p[0], p[1], p[2]]).copied().unwrap_or(0)));
            }
            Palette::Quantized(n) => out.extend(rgb8.chunks_exact(3).map(|p| n.index_of(p))),
        }
    }

    /// Maps a `width`-pixel-wide RGB image to palette indices with Floyd–Steinberg error
    /// diffusion, so smooth gradients (sky, walls) do not turn into flat bands. An exact
    /// palette has no error to diffuse and maps plainly.
    pub fn dithered_indices_into(&mut self, rgb8: &[u8], width: usize, out: &mut Vec<u8>) {
        let Palette::Quantized(n) = self else { return self.indices_into(rgb8, out) };
        out.clear();
        // Error carried to this row and the next, per channel, with one guard cell each side.
        let mut cur = vec![[0i32; 3]; width + 2];
        let mut next = vec![[0i32; 3]; width + 2];
        for row in rgb8.chunks_exact(3 * width) {
            for (x, p) in row.chunks_exact(3).enumerate() {
                // Errors are kept in 1/16 steps; `want` is the pixel plus what it inherited.
                let want: [u8; 3] = std::array::from_fn(|c| (p[c] as i32 + cur[x + 1][c] / 16).clamp(0, 255) as u8);
                let k = n.index_of(&want);
                out.push(k);
                for c in 0..3 {
                    let e = want[c] as i32 - n.rgb[3 * k as usize + c] as i32;
                    cur[x + 2][c] += 7 * e;
                    next[x][c] += 3 * e;
                    next[x + 1][c] += 5 * e;
                    next[x + 2][c] += e;
                }
            }
            std::mem::swap(&mut cur, &mut next);
            next.iter_mut().for_each(|e| *e = [0; 3]);
        }
    }
}

/// The pure-Rust GIF sink.
pub struct GifSink {
    output: Output,
    spool: Spool,
    sampler: Sampler,
    width: usize,
    height: usize,
    fps: f32,
    buf: Vec<u8>,
}

impl GifSink {
    pub fn new(output: Output, width: usize, height: usize, fps: f32) -> Result<GifSink> {
        let name = output.name();
        ensure!(width <= u16::MAX as usize && height <= u16::MAX as usize, "{name}: a GIF is at most 65535×65535 pixels, got {width}×{height}");
        let spool = Spool::create(output.temp_file("rgb")?, width * height * 3)?;
        Ok(GifSink { output, spool, sampler: Sampler::new(), width, height, fps, buf: Vec::new() })
    }
}

impl FrameSink for GifSink {
    fn push(&mut self, frame: &ClipFrame<'_>) -> Result<()> {
        frame.check(self.width, self.height, &self.output.name())?;
        frame.srgb8_into(&mut self.buf);
        self.sampler.add(&self.buf);
        self.spool.push(&self.buf)
    }

    fn finish(self: Box<Self>) -> Result<()> {
        let GifSink { output, mut spool, sampler, width, height, fps, .. } = *self;
        let name = output.name();
        ensure!(spool.frames() > 0, "{name}: no frames to write");
        let palette = Palette::from_sample(&sampler);
        // Mapping and LZW are independent per frame (the palette is global), so they run on
        // every core, a batch of frames at a time; frames are written in order. Memory: a
        // batch of frames, not the clip.
        let threads = std::thread::available_parallelism().map_or(1, |n| n.get()).clamp(1, MAX_ENCODE_THREADS);
        let mut workers: Vec<Palette> = vec![palette.clone(); threads];
        output.write_with(|w: &mut dyn Write| {
            let mut enc = gif::Encoder::new(w, width as u16, height as u16, &palette.rgb()).with_context(|| format!("writing {name}"))?;
            enc.set_repeat(gif::Repeat::Infinite).with_context(|| format!("writing {name}"))?;
            let mut batch: Vec<Vec<u8>> = Vec::with_capacity(threads);
            let mut written = 0;
            let mut flush = |batch: &mut Vec<Vec<u8>>| -> Result<()> {
                let encoded = encode_batch(batch, &mut workers, width, height)?;
                for lzw in encoded {
                    let frame = gif::Frame {
                        width: width as u16,
                        height: height as u16,
                        delay: delay_cs(written, fps),
                        buffer: Cow::Owned(lzw),
                        ..gif::Frame::default()
                    };
                    enc.write_lzw_pre_encoded_frame(&frame).with_context(|| format!("writing {name}: frame {written}"))?;
                    written += 1;
                }
                batch.clear();
                Ok(())
            };
            spool.for_each(|rgb8| {
                batch.push(rgb8.to_vec());
                if batch.len() == threads {
                    flush(&mut batch)?;
                }
                Ok(())
            })?;
            flush(&mut batch)?;
            enc.into_inner().with_context(|| format!("writing {name}"))?;
            Ok(())
        })
    }
}

/// Most threads mapping and compressing frames at once.
const MAX_ENCODE_THREADS: usize = 8;

/// One frame's pixels mapped to `palette` (dithered) and LZW-compressed, as GIF image data.
pub fn encode_frame(palette: &mut Palette, rgb8: &[u8], width: usize, height: usize) -> Vec<u8> {
    let mut indices = Vec::with_capacity(width * height);
    palette.dithered_indices_into(rgb8, width, &mut indices);
    let mut frame = gif::Frame { width: width as u16, height: height as u16, buffer: Cow::Owned(indices), ..gif::Frame::default() };
    frame.make_lzw_pre_encoded();
    frame.buffer.into_owned()
}

/// `frames` encoded by [`encode_frame`] on one thread each (`workers` holds a palette per
/// thread), in order.
fn encode_batch(frames: &[Vec<u8>], workers: &mut [Palette], width: usize, height: usize) -> Result<Vec<Vec<u8>>> {
    if frames.len() <= 1 {
        return Ok(frames.iter().map(|f| encode_frame(&mut workers[0], f, width, height)).collect());
    }
    std::thread::scope(|s| {
        let handles: Vec<_> = frames.iter().zip(workers.iter_mut()).map(|(f, p)| s.spawn(move || encode_frame(p, f, width, height))).collect();
        handles.into_iter().map(|h| h.join().map_err(|_| anyhow::anyhow!("internal: a GIF encoding thread panicked"))).collect()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn delays_keep_the_average_rate() {
        let d: Vec<u16> = (0..6).map(|i| delay_cs(i, 30.0)).collect();
        assert_eq!(d.iter().map(|&x| x as u32).sum::<u32>(), 20);
        assert!(d.iter().all(|&x| x == 3 || x == 4), "{d:?}");
        assert!((0..10).all(|i| delay_cs(i, 10.0) == 10));
        assert_eq!(delay_cs(0, 100.0), 2);
    }

    #[test]
    fn the_sampler_stays_bounded_and_spread() {
        let mut s = Sampler::new();
        let frame = vec![7u8; 3 * 700_000];
        for _ in 0..5 {
            s.add(&frame);
        }
        let n = s.pixels().len() / 4;
        assert!(n < SAMPLE_CAP && n > SAMPLE_CAP / 4, "{n}");
        assert!(!s.complete());
    }

    #[test]
    fn few_colours_are_kept_exactly() {
        let mut s = Sampler::new();
        let rgb = [255, 0, 0, 0, 255, 0, 0, 0, 255, 255, 0, 0];
        s.add(&rgb);
        let mut p = Palette::from_sample(&s);
        assert_eq!(p.rgb(), vec![255, 0, 0, 0, 255, 0, 0, 0, 255]);
        let mut idx = Vec::new();
        p.indices_into(&rgb, &mut idx);
        assert_eq!(idx, vec![0, 1, 2, 0]);
    }

    #[test]
    fn frames_encoded_on_threads_equal_frames_encoded_in_turn() {
        // Colourful frames (more than 256 colours: a quantised palette and dithering).
        let (w, h) = (40, 30);
        let frames: Vec<Vec<u8>> =
            (0..5u32).map(|f| (0..w * h).flat_map(|i| [(i * 7 + f * 31) as u8, (i / 3 + f * 5) as u8, (i * i + f) as u8]).collect()).collect();
        let mut s = Sampler::new();
        frames.iter().for_each(|f| s.add(f));
        let mut one = Palette::from_sample(&s);
        assert!(matches!(one, Palette::Quantized(_)));
        let in_turn: Vec<Vec<u8>> = frames.iter().map(|f| encode_frame(&mut one, f, w as usize, h as usize)).collect();
        let mut workers = vec![Palette::from_sample(&s); 3];
        let mut threaded = encode_batch(&frames[..3], &mut workers, w as usize, h as usize).unwrap();
        threaded.extend(encode_batch(&frames[3..], &mut workers, w as usize, h as usize).unwrap());
        assert_eq!(threaded, in_turn);
    }

    #[test]
    fn many_colours_are_approximated_closely() {
        let mut s = Sampler::new();
        let rgb: Vec<u8> = (0..64 * 64).flat_map(|i| [(i % 64 * 4) as u8, (i / 64 * 4) as u8, 128]).collect();
        s.add(&rgb);
        let mut p = Palette::from_sample(&s);
        let pal = p.rgb();
        let mut idx = Vec::new();
        p.indices_into(&rgb, &mut idx);
        let errs: Vec<i32> =
            rgb.chunks_exact(3).zip(&idx).map(|(c, &k)| (0..3).map(|j| (c[j] as i32 - pal[3 * k as usize + j] as i32).abs()).max().unwrap()).collect();
        let worst = *errs.iter().max().unwrap();
        let mean = errs.iter().sum::<i32>() as f64 / errs.len() as f64;
        // 4096 colours in 256 entries: a perfect 16×16 grid would be off by up to 8.
        assert!(worst <= 20 && mean <= 7.0, "worst channel error {worst}, mean {mean}");
    }

    #[test]
    fn dithering_keeps_the_local_mean_of_a_gradient() {
        let (w, h) = (256, 32);
        // A slow ramp in red over more levels than a sparse palette can hold flat.
        let rgb: Vec<u8> = (0..w * h).flat_map(|i| [(i % w) as u8, 60, 90]).collect();
        let mut s = Sampler::new();
        s.add(&rgb);
        let many: Vec<u8> = (0..64 * 64).flat_map(|i| [(i % 64 * 4) as u8, (i / 64 * 4) as u8, 200]).collect();
        s.add(&many); // more than 256 colours: quantized
        let mut p = Palette::from_sample(&s);
        let pal = p.rgb();
        let (mut plain, mut dith) = (Vec::new(), Vec::new());
        p.indices_into(&rgb, &mut plain);
        p.dithered_indices_into(&rgb, w, &mut dith);
        // Mean red over 16×16 blocks against the original's.
        let block_err = |idx: &[u8]| {
            let mut worst: f64 = 0.0;
            for bx in (0..w).step_by(16) {
                let (mut got, mut want) = (0.0, 0.0);
                for y in 0..16 {
                    for x in bx..bx + 16 {
                        got += pal[3 * idx[y * w + x] as usize] as f64;
                        want += rgb[3 * (y * w + x)] as f64;
                    }
                }
                worst = worst.max((got - want).abs() / 256.0);
            }
            worst
        };
        let (e_plain, e_dith) = (block_err(&plain), block_err(&dith));
        assert!(e_dith < 1.5 && e_dith <= e_plain, "dithered {e_dith}, plain {e_plain}");
    }
}
