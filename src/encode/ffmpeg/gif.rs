//! GIF through ffmpeg ([`GifSink`]; the built-in encoder is [`crate::encode::gif`]) in two
//! passes: palettegen live on the piped frames while they are spooled to disk, paletteuse on
//! the spool at `finish`. Apart from the MP4 sink and from the process handling
//! ([`super::process`]): this owns only the two passes' arguments and the spool between them.

use super::process::Process;
use super::{args, raw_input};
use crate::atomic::TempFile;
use crate::encode::frame::{ClipFrame, FrameSink};
use crate::encode::output::Output;
use crate::encode::spool::Spool;
use anyhow::{Context, Result};
use std::ffi::OsString;
use std::path::{Path, PathBuf};

/// GIF through ffmpeg: palettegen live on the frames, paletteuse on the spool at `finish`.
pub(crate) struct GifSink {
    ffmpeg: PathBuf,
    output: Output,
    spool: Spool,
    palette: TempFile,
    pass1: Option<Process>,
    width: usize,
    height: usize,
    fps: f32,
    buf: Vec<u8>,
    name: String,
}

impl GifSink {
    pub(crate) fn new(
        ffmpeg: &Path,
        output: Output,
        width: usize,
        height: usize,
        fps: f32,
    ) -> Result<GifSink> {
        let name = output.name();
        let spool = Spool::create(output.temp_file("rgb")?, width * height * 3)?;
        let palette = output.temp_file("png")?;
        let mut a = raw_input(width, height, fps, "pipe:0");
        a.extend(args(&[
            "-vf",
            "palettegen=stats_mode=full",
            "-frames:v",
            "1",
            "-update",
            "1",
            "-f",
            "image2",
            "-c:v",
            "png",
        ]));
        a.push(palette.path().as_os_str().to_owned());
        let pass1 = Process::spawn(
            ffmpeg,
            &a,
            None,
            format!("{name}: ffmpeg (GIF palette pass)"),
        )?;
        Ok(GifSink {
            ffmpeg: ffmpeg.to_path_buf(),
            output,
            spool,
            palette,
            pass1: Some(pass1),
            width,
            height,
            fps,
            buf: Vec::new(),
            name,
        })
    }
}

impl FrameSink for GifSink {
    fn push(&mut self, frame: &ClipFrame<'_>) -> Result<()> {
        frame.check(self.width, self.height, &self.name)?;
        frame.srgb8_into(&mut self.buf);
        self.spool.push(&self.buf)?;
        self.pass1
            .as_mut()
            .context("internal: GIF palette pass already finished")?
            .send(&self.buf)
    }

    fn finish(mut self: Box<Self>) -> Result<()> {
        anyhow::ensure!(self.spool.frames() > 0, "{}: no frames to write", self.name);
        self.pass1
            .take()
            .context("internal: GIF palette pass already finished")?
            .finish()?;
        self.spool.close()?;
        let mut a = vec![OsString::from("-nostdin")];
        a.extend(raw_input(
            self.width,
            self.height,
            self.fps,
            self.spool.path(),
        ));
        a.extend(args(&["-i"]));
        a.push(self.palette.path().as_os_str().to_owned());
        a.extend(args(&[
            "-filter_complex",
            "[0:v][1:v]paletteuse=dither=sierra2_4a",
            "-loop",
            "0",
            "-f",
            "gif",
        ]));
        a.push(self.output.ffmpeg_arg());
        let stream = self.output.take_stream();
        let mut pass2 = Process::spawn(
            &self.ffmpeg,
            &a,
            stream,
            format!("{}: ffmpeg (GIF encoding pass)", self.name),
        )?;
        // For its messages: pass 2 reads every spooled frame.
        pass2.frames = self.spool.frames();
        pass2.finish()?;
        let GifSink { output, .. } = *self;
        output.commit_verified(crate::encode::verify::gif)
    }
}
