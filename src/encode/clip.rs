//! Clip output: frames go one by one into a [`FrameSink`] (`frame.rs`) opened here for an
//! [`OutputSpec`].
//!
//! Which encoder serves which output ([`Encoders`]): with ffmpeg on PATH, GIF (palettegen /
//! paletteuse) and MP4 (H.264, yuv420p) go through ffmpeg; without it GIF is written in pure
//! Rust and MP4 fails saying how to install ffmpeg. PNG/EXR sequences and the PNG stream are
//! always pure Rust. Nothing appears at the output until [`FrameSink::finish`] succeeds;
//! dropping a sink unfinished deletes everything it wrote.

use super::frame::FrameSink;
use super::output::{Output, Stream};
use super::spec::{Format, OutputSpec};
use super::{ffmpeg, gif, sequence};
use anyhow::{bail, ensure, Result};
use std::io::BufWriter;
use std::path::PathBuf;

/// The encoders available to [`open_sink_with`].
#[derive(Debug, Clone, Default)]
pub struct Encoders {
    /// The ffmpeg executable, if one runs.
    pub ffmpeg: Option<PathBuf>,
    /// Use ffmpeg for GIF when it is there (else the pure-Rust encoder). MP4 always needs it.
    pub prefer_ffmpeg: bool,
    /// The caller said not to run ffmpeg ([`Encoders::declined`]): an MP4 is refused for
    /// that, not for ffmpeg being missing.
    pub declined: bool,
}

impl Encoders {
    /// Looks for ffmpeg (beside the tnvs executable, then on PATH) without downloading it.
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn detect(prefer_ffmpeg: bool) -> Encoders {
        Encoders {
            ffmpeg: ffmpeg::locate(),
            prefer_ffmpeg,
            declined: false,
        }
    }

    /// What `spec` can use: ffmpeg is looked for only where it would be run (MP4, or GIF
    /// with `prefer_ffmpeg`). Looking runs `ffmpeg -version`, 70 ms of a 0.7 s clip on two
    /// cores (`benches/README.md`, "Speed"), which a GIF, PNG or EXR output never needs.
    pub fn for_output(spec: &OutputSpec, prefer_ffmpeg: bool) -> Encoders {
        let needs = match spec {
            OutputSpec::Mp4(_) | OutputSpec::Stdout(Format::Mp4) => true,
            OutputSpec::Gif(_) | OutputSpec::Stdout(Format::Gif) => prefer_ffmpeg,
            OutputSpec::Sequence { .. }
            | OutputSpec::Still { .. }
            | OutputSpec::Stdout(Format::Png) => false,
        };
        if needs {
            Encoders::detect(prefer_ffmpeg)
        } else {
            Encoders::without_ffmpeg()
        }
    }

    /// Pure Rust only, as on a machine without ffmpeg.
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn without_ffmpeg() -> Encoders {
        Encoders {
            ffmpeg: None,
            prefer_ffmpeg: false,
            declined: false,
        }
    }

    /// Pure Rust only because the caller said so, whether or not ffmpeg is installed.
    pub fn declined() -> Encoders {
        Encoders {
            declined: true,
            ..Encoders::without_ffmpeg()
        }
    }

    fn ffmpeg_for_gif(&self) -> Option<&PathBuf> {
        self.ffmpeg.as_ref().filter(|_| self.prefer_ffmpeg)
    }

    fn ffmpeg_for_mp4(&self, target: &str) -> Result<&PathBuf> {
        match &self.ffmpeg {
            Some(p) => Ok(p),
            None if self.declined => bail!(
                "{target}: writing MP4 needs ffmpeg, and this run was told not to use it; let it run ffmpeg, \
                 or write a .gif or a PNG/EXR sequence, which need no ffmpeg"
            ),
            None => bail!(
                "{target}: writing MP4 needs ffmpeg, which was not found on PATH. Install it \
                 (Debian/Ubuntu: apt-get install ffmpeg; Fedora: dnf install ffmpeg; macOS: brew install ffmpeg; \
                 Windows: winget install ffmpeg) or write a .gif or a PNG/EXR sequence, which work without ffmpeg"
            ),
        }
    }
}

/// Opens a sink for `spec`, detecting ffmpeg where it needs it. `prefer_ffmpeg` picks ffmpeg over the pure-Rust
/// GIF encoder when both are available.
pub fn open_sink(
    spec: &OutputSpec,
    width: usize,
    height: usize,
    fps: f32,
    prefer_ffmpeg: bool,
) -> Result<Box<dyn FrameSink>> {
    open_sink_with(
        spec,
        width,
        height,
        fps,
        &Encoders::for_output(spec, prefer_ffmpeg),
    )
}

/// Opens a sink for `spec` with the given encoders.
pub fn open_sink_with(
    spec: &OutputSpec,
    width: usize,
    height: usize,
    fps: f32,
    enc: &Encoders,
) -> Result<Box<dyn FrameSink>> {
    let target = spec.target();
    check_clip(&target, width, height, fps)?;
    spec.check_folder()?;
    Ok(match spec {
        OutputSpec::Gif(path) => {
            if let Some(ff) = enc.ffmpeg_for_gif() {
                Box::new(ffmpeg::GifSink::new(
                    ff,
                    Output::file(path)?,
                    width,
                    height,
                    fps,
                )?)
            } else {
                Box::new(gif::GifSink::new(Output::file(path)?, width, height, fps)?)
            }
        }
        OutputSpec::Mp4(path) => Box::new(ffmpeg::Mp4Sink::new(
            enc.ffmpeg_for_mp4(&target)?,
            Output::file(path)?,
            width,
            height,
            fps,
        )?),
        OutputSpec::Sequence { pattern, kind } => {
            Box::new(sequence::SequenceSink::new(pattern, *kind, width, height)?)
        }
        OutputSpec::Still { path, kind } => {
            Box::new(sequence::StillSink::new(path, *kind, width, height)?)
        }
        OutputSpec::Stdout(format) => {
            let out = BufWriter::with_capacity(1 << 16, std::io::stdout());
            return open_stream_sink(*format, Box::new(out), width, height, fps, enc);
        }
    })
}

/// Opens a sink that streams `format` to `out` (standard output in the program, any writer in
/// tests). A reader that closes early makes `push`/`finish` fail with
/// [`StdoutClosed`](crate::Error::StdoutClosed).
pub fn open_stream_sink(
    format: Format,
    out: Stream,
    width: usize,
    height: usize,
    fps: f32,
    enc: &Encoders,
) -> Result<Box<dyn FrameSink>> {
    check_clip("standard output", width, height, fps)?;
    let output = Output::stream(out);
    Ok(match format {
        Format::Gif => match enc.ffmpeg_for_gif() {
            Some(ff) => Box::new(ffmpeg::GifSink::new(ff, output, width, height, fps)?),
            None => Box::new(gif::GifSink::new(output, width, height, fps)?),
        },
        Format::Mp4 => Box::new(ffmpeg::Mp4Sink::new(
            enc.ffmpeg_for_mp4("standard output")?,
            output,
            width,
            height,
            fps,
        )?),
        Format::Png => Box::new(sequence::PngStreamSink::new(output, width, height)?),
    })
}

fn check_clip(target: &str, width: usize, height: usize, fps: f32) -> Result<()> {
    ensure!(
        width > 0 && height > 0,
        "{target}: frame size must be at least 1×1, got {width}×{height}"
    );
    ensure!(
        fps.is_finite() && fps > 0.0,
        "{target}: frame rate must be > 0, got {fps}"
    );
    Ok(())
}
