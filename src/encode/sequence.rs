//! Frame sequences: one file per frame, named by a printf-style pattern with exactly one
//! `%d` or `%0Nd` (`frames/%03d.png` → `frames/000.png`, `frames/001.png`, …; numbered from 0,
//! `%%` is a literal `%`). PNG frames are 8-bit sRGB, EXR frames linear float RGB with `M_err`
//! as `err.Y` when the frame carries it. Each frame is written to a temporary file beside its
//! name and all are renamed at `finish`, so a failed run leaves none. Existing frames are
//! never overwritten: a folder that already holds a file the pattern could name is refused
//! before any work, since mixing two runs' frames would be silently wrong.
//!
//! `PngStreamSink` writes the PNG frames back to back to a stream instead (`-o - --format
//! png`), as ffmpeg's `image2pipe` demuxer reads them.

use super::frame::{ClipFrame, FrameSink};
use super::output::{stream_error, Output, PipeWatch, Stream};
use super::pattern::Pattern;
use super::spec::SequenceKind;
use super::still::{planes_of, write_png_rgb};
use crate::atomic::TempFile;
use anyhow::{bail, ensure, Context, Result};
use image::ImageEncoder;
use std::io::Write;
use std::path::{Path, PathBuf};

/// PNG or EXR frames, one file each.
pub(crate) struct SequenceSink {
    pattern: Pattern,
    source: String,
    kind: SequenceKind,
    width: usize,
    height: usize,
    written: Vec<(PathBuf, TempFile)>,
}

impl SequenceSink {
    pub(crate) fn new(
        pattern: &str,
        kind: SequenceKind,
        width: usize,
        height: usize,
    ) -> Result<SequenceSink> {
        let p = Pattern::parse(pattern)?;
        crate::atomic::check_folder(&p.path(0))?;
        if let Some(existing) = p.first_existing()? {
            bail!("{pattern}: {} already exists; tnvs does not overwrite sequence frames: remove them or choose another pattern", existing.display());
        }
        Ok(SequenceSink {
            pattern: p,
            source: pattern.to_string(),
            kind,
            width,
            height,
            written: Vec::new(),
        })
    }
}

impl FrameSink for SequenceSink {
    fn push(&mut self, frame: &ClipFrame<'_>) -> Result<()> {
        frame.check(self.width, self.height, &self.source)?;
        let path = self.pattern.path(self.written.len());
        ensure!(
            !path.exists(),
            "{}: already exists; tnvs does not overwrite sequence frames",
            path.display()
        );
        let temp = write_frame(&path, self.kind, frame, self.written.len())?;
        self.written.push((path, temp));
        Ok(())
    }

    fn finish(self: Box<Self>) -> Result<()> {
        ensure!(
            !self.written.is_empty(),
            "{}: no frames to write",
            self.source
        );
        // Every frame is on the disk before any is renamed: a sync that fails (a full disk)
        // leaves no frame of this run in the folder.
        for (path, temp) in &self.written {
            temp.sync().with_context(|| format!("{}: the frame could not be completed (the disk may be full); no frame was written", path.display()))?;
        }
        for (path, temp) in self.written {
            temp.persist_new(&path)?;
        }
        Ok(())
    }
}

/// Writes `frame` (number `index` of its clip) as a `kind` file under a temporary name
/// beside `path`, to be renamed onto it by the caller.
fn write_frame(
    path: &Path,
    kind: SequenceKind,
    frame: &ClipFrame<'_>,
    index: usize,
) -> Result<TempFile> {
    let temp = TempFile::beside(path)?;
    match kind {
        SequenceKind::Png => write_png_rgb(temp.path(), frame.width, frame.height, frame.rgb),
        SequenceKind::Exr => {
            let [r, g, b] = planes_of(frame.rgb);
            let err: Option<Vec<f32>> = frame.err.map(|e| e.iter().map(|&v| v as f32).collect());
            let mut ch: Vec<(&str, &[f32])> = vec![("R", &r), ("G", &g), ("B", &b)];
            if let Some(e) = &err {
                ch.push(("err.Y", e));
            }
            crate::exrio::write(temp.path(), frame.width, frame.height, &ch)
        }
    }
    .and_then(|()| Ok(crate::fault::check_write(index)?))
    .with_context(|| format!("writing {}", path.display()))?;
    Ok(temp)
}

/// One frame to one file (`-o view.png`), replacing what is there once it is complete.
pub(crate) struct StillSink {
    path: PathBuf,
    kind: SequenceKind,
    width: usize,
    height: usize,
    written: Option<TempFile>,
}

impl StillSink {
    pub(crate) fn new(
        path: &Path,
        kind: SequenceKind,
        width: usize,
        height: usize,
    ) -> Result<StillSink> {
        crate::atomic::check_folder(path)?;
        let path = crate::atomic::resolve_target(path)?;
        Ok(StillSink {
            path,
            kind,
            width,
            height,
            written: None,
        })
    }
}

impl FrameSink for StillSink {
    fn push(&mut self, frame: &ClipFrame<'_>) -> Result<()> {
        frame.check(self.width, self.height, &self.path.display().to_string())?;
        ensure!(
            self.written.is_none(),
            "{}: one file holds one frame; a second one arrived",
            self.path.display()
        );
        self.written = Some(write_frame(&self.path, self.kind, frame, 0)?);
        Ok(())
    }

    fn finish(self: Box<Self>) -> Result<()> {
        let temp = self
            .written
            .with_context(|| format!("{}: no frame to write", self.path.display()))?;
        temp.persist(&self.path)
    }
}

/// Concatenated PNG frames on a stream.
pub(crate) struct PngStreamSink {
    out: Stream,
    width: usize,
    height: usize,
    buf: Vec<u8>,
    frames: usize,
}

impl PngStreamSink {
    pub(crate) fn new(mut output: Output, width: usize, height: usize) -> Result<PngStreamSink> {
        let out = output
            .take_stream()
            .context("internal: the PNG stream needs a stream output")?;
        Ok(PngStreamSink {
            out,
            width,
            height,
            buf: Vec::new(),
            frames: 0,
        })
    }
}

impl FrameSink for PngStreamSink {
    fn push(&mut self, frame: &ClipFrame<'_>) -> Result<()> {
        frame.check(self.width, self.height, "standard output")?;
        frame.srgb8_into(&mut self.buf);
        crate::fault::check_write(self.frames).map_err(stream_error)?;
        let mut watch = PipeWatch {
            inner: &mut *self.out,
            broken: false,
        };
        let r = image::codecs::png::PngEncoder::new(&mut watch).write_image(
            &self.buf,
            self.width as u32,
            self.height as u32,
            image::ExtendedColorType::Rgb8,
        );
        if watch.broken {
            return Err(crate::Error::StdoutClosed.into());
        }
        r.with_context(|| format!("writing PNG frame {} to standard output", self.frames))?;
        self.frames += 1;
        Ok(())
    }

    fn finish(mut self: Box<Self>) -> Result<()> {
        ensure!(self.frames > 0, "standard output: no frames to write");
        crate::fault::check_finish()
            .and_then(|()| self.out.flush())
            .map_err(stream_error)
    }
}
