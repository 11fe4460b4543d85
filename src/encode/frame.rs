//! What flows from the pipeline into an encoder: a [`ClipFrame`], a borrowed view of one
//! rendered frame (linear RGB, f32, interleaved; exposure already applied), and the
//! [`FrameSink`] every encoder implements. EXR outputs keep the frame linear, every 8-bit
//! output (GIF, MP4, PNG) gets `sRGB_OETF(clamp(x))` (docs/design.md "Colour"). Its own file so
//! that the encoders (`gif.rs`, `ffmpeg.rs`, `sequence.rs`) and the module that opens them
//! (`clip.rs`) depend on it and not on each other.

use crate::render::Frame;
use anyhow::{ensure, Result};

/// One frame of a clip, borrowed from the renderer.
#[derive(Debug, Clone, Copy)]
pub struct ClipFrame<'a> {
    pub width: usize,
    pub height: usize,
    /// Linear RGB, interleaved, row 0 at the top: `width · height · 3` values.
    pub rgb: &'a [f32],
    /// `M_err` (1 = total internal reflection), written as the `err.Y` layer of EXR frames.
    pub err: Option<&'a [u8]>,
}

impl<'a> ClipFrame<'a> {
    #[cfg(any(test, feature = "internals"))]
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn new(width: usize, height: usize, rgb: &'a [f32]) -> ClipFrame<'a> {
        ClipFrame {
            width,
            height,
            rgb,
            err: None,
        }
    }

    /// 8-bit sRGB, interleaved RGB, into `out` (resized), so a sink reuses one buffer.
    pub(crate) fn srgb8_into(&self, out: &mut Vec<u8>) {
        out.clear();
        crate::colour::linear_to_srgb8_into(self.rgb, out);
    }

    /// 8-bit sRGB, interleaved RGB.
    #[cfg(any(test, feature = "internals"))]
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn srgb8(&self) -> Vec<u8> {
        let mut v = Vec::with_capacity(self.rgb.len());
        self.srgb8_into(&mut v);
        v
    }

    /// Fails unless the frame is `width × height` with buffers of matching lengths.
    pub(crate) fn check(&self, width: usize, height: usize, target: &str) -> Result<()> {
        ensure!(
            (self.width, self.height) == (width, height),
            "{target}: frame is {}×{}, but the clip was opened at {width}×{height}; expected every frame at one size",
            self.width,
            self.height
        );
        ensure!(
            self.rgb.len() == width * height * 3,
            "{target}: frame holds {} RGB values, expected {}",
            self.rgb.len(),
            width * height * 3
        );
        if let Some(err) = self.err {
            ensure!(
                err.len() == width * height,
                "{target}: frame mask holds {} values, expected {}",
                err.len(),
                width * height
            );
        }
        Ok(())
    }
}

impl<'a> From<&'a Frame> for ClipFrame<'a> {
    fn from(f: &'a Frame) -> ClipFrame<'a> {
        ClipFrame {
            width: f.width,
            height: f.height,
            rgb: &f.rgb,
            err: Some(&f.err),
        }
    }
}

/// A clip encoder. Frames arrive in order; `finish` completes the output and moves it into
/// place. Dropping a sink without `finish` (an error upstream, a panic) removes its files.
pub trait FrameSink: Send {
    fn push(&mut self, frame: &ClipFrame<'_>) -> Result<()>;
    fn finish(self: Box<Self>) -> Result<()>;
}
