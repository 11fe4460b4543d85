//! H.264 MP4 through ffmpeg ([`Mp4Sink`]) and the padding of odd-sized frames to even sizes
//! that 4:2:0 needs ([`pad_to_even`]). Apart from the GIF sink and from the process handling
//! ([`super::process`]): this owns only the MP4 encoder's arguments and how frames reach it.

use super::process::Process;
use super::{args, h264_encoder, raw_input};
use crate::encode::frame::{ClipFrame, FrameSink};
use crate::encode::output::Output;
use anyhow::{Context, Result};
use std::path::Path;

/// Pads interleaved RGB `src` (`width × height`) to even sizes by repeating its last column
/// and row into `out`.
pub(crate) fn pad_to_even(src: &[u8], width: usize, height: usize, out: &mut Vec<u8>) {
    let (ew, eh) = (width + width % 2, height + height % 2);
    out.clear();
    out.reserve(ew * eh * 3);
    for y in 0..eh {
        let row = &src[3 * width * y.min(height - 1)..][..3 * width];
        out.extend_from_slice(row);
        if ew > width {
            out.extend_from_slice(&row[3 * (width - 1)..]);
        }
    }
}

/// H.264 MP4 through ffmpeg.
pub(crate) struct Mp4Sink {
    output: Option<Output>,
    process: Option<Process>,
    width: usize,
    height: usize,
    buf: Vec<u8>,
    padded: Vec<u8>,
    name: String,
}

impl Mp4Sink {
    pub(crate) fn new(
        ffmpeg: &Path,
        mut output: Output,
        width: usize,
        height: usize,
        fps: f32,
    ) -> Result<Mp4Sink> {
        let name = output.name();
        let encoder = h264_encoder(ffmpeg).with_context(|| format!("{name}: cannot write MP4"))?;
        // Frames arrive padded to even sizes (`pad_to_even`: padding, not scaling, keeps pixels
        // where the renderer put them). BT.709 coefficients, limited range, tagged, so players
        // decode the colours that went in.
        let mut a = raw_input(width + width % 2, height + height % 2, fps, "pipe:0");
        a.extend(args(&[
            "-vf",
            "scale=out_color_matrix=bt709:out_range=tv,format=yuv420p",
            "-c:v",
            encoder,
        ]));
        if encoder == "libx264" {
            a.extend(args(&["-preset", "medium", "-crf", "18"]));
        }
        a.extend(args(&[
            "-pix_fmt",
            "yuv420p",
            "-colorspace",
            "bt709",
            "-color_primaries",
            "bt709",
            "-color_trc",
            "iec61966-2-1",
            "-color_range",
            "tv",
        ]));
        let flags = if output.is_stream() {
            "frag_keyframe+empty_moov+default_base_moof"
        } else {
            "+faststart"
        };
        a.extend(args(&["-movflags", flags, "-f", "mp4"]));
        a.push(output.ffmpeg_arg());
        let process = Process::spawn(
            ffmpeg,
            &a,
            output.take_stream(),
            format!("{name}: ffmpeg (H.264 encoder)"),
        )?;
        Ok(Mp4Sink {
            output: Some(output),
            process: Some(process),
            width,
            height,
            buf: Vec::new(),
            padded: Vec::new(),
            name,
        })
    }
}

impl FrameSink for Mp4Sink {
    fn push(&mut self, frame: &ClipFrame<'_>) -> Result<()> {
        frame.check(self.width, self.height, &self.name)?;
        frame.srgb8_into(&mut self.buf);
        let bytes = if self.width % 2 == 1 || self.height % 2 == 1 {
            pad_to_even(&self.buf, self.width, self.height, &mut self.padded);
            &self.padded
        } else {
            &self.buf
        };
        let process = self
            .process
            .as_mut()
            .context("internal: MP4 encoder already finished")?;
        crate::fault::check_write(process.frames).with_context(|| {
            format!("{}: writing frame {} to ffmpeg", self.name, process.frames)
        })?;
        process.send(bytes)
    }

    fn finish(mut self: Box<Self>) -> Result<()> {
        let p = self
            .process
            .take()
            .context("internal: MP4 encoder already finished")?;
        anyhow::ensure!(p.frames > 0, "{}: no frames to write", self.name);
        p.finish()?;
        // ffmpeg's exit status does not say its last write reached the disk: the file is
        // checked whole first.
        self.output
            .take()
            .context("internal: MP4 output already committed")?
            .commit_verified(crate::encode::verify::mp4)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn odd_sizes_are_padded_by_repeating_the_edge() {
        // 3×1 → 4×2.
        let src = [1, 1, 1, 2, 2, 2, 3, 3, 3];
        let mut out = Vec::new();
        pad_to_even(&src, 3, 1, &mut out);
        let row = [1, 1, 1, 2, 2, 2, 3, 3, 3, 3, 3, 3];
        assert_eq!(out, [row, row].concat());
        pad_to_even(&[5, 6, 7, 8, 9, 10], 2, 1, &mut out);
        assert_eq!(out, [5, 6, 7, 8, 9, 10, 5, 6, 7, 8, 9, 10]);
    }
}
