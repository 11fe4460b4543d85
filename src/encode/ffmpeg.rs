//! ffmpeg as a child process (through `ffmpeg-sidecar`, whose download feature is off: tnvs
//! never fetches an ffmpeg, it uses the one beside its executable or on PATH). Frames go in
//! as raw `rgb24` on ffmpeg's stdin; its stderr is drained on a thread of its own (a full
//! pipe would otherwise stall it) and its last lines are quoted when it fails or dies; for a
//! stream output its stdout is copied to the stream on another thread.
//!
//! - MP4: H.264 (libx264 where present), `yuv420p` with BT.709 coefficients; an odd width or
//!   height is padded by repeating the last column or row (4:2:0 needs even sizes; a black
//!   pad would bleed into the edge pixels' shared chroma); `+faststart` for files,
//!   fragmented MP4 for a stream (which cannot be rewound to write the index).
//! - GIF: one palette for the whole clip (palettegen with `stats_mode=full`, then
//!   paletteuse). The usual one-command form (`split` into both filters) makes ffmpeg hold
//!   every frame in memory until the palette exists; here pass 1 (palettegen) runs live on
//!   the piped frames while they are also spooled to a temporary file, and pass 2
//!   (paletteuse) reads the spool at `finish`, so memory stays flat however long the clip.

use super::frame::{ClipFrame, FrameSink};
use super::output::{Output, Stream};
use super::spool::Spool;
use crate::atomic::TempFile;
use anyhow::{anyhow, bail, Context, Result};
use ffmpeg_sidecar::child::FfmpegChild;
use ffmpeg_sidecar::command::FfmpegCommand;
use std::collections::VecDeque;
use std::ffi::{OsStr, OsString};
use std::io::{self, BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};
use std::process::{ChildStdin, ExitStatus, Stdio};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How many of ffmpeg's last stderr lines an error quotes.
const TAIL_LINES: usize = 12;

/// The ffmpeg executable that runs (`ffmpeg -version` succeeds), or `None`.
pub fn locate() -> Option<PathBuf> {
    let path = ffmpeg_sidecar::paths::ffmpeg_path();
    runs(&path).then_some(path)
}

fn runs(path: &Path) -> bool {
    std::process::Command::new(path)
        .arg("-version")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// H.264 encoders in order of preference; hardware ones are left out because their
/// presence in `-encoders` says nothing about a device being there.
const H264_ENCODERS: [&str; 4] = ["libx264", "libopenh264", "h264_videotoolbox", "h264_mf"];

/// The best H.264 encoder `ffmpeg` has.
pub fn h264_encoder(ffmpeg: &Path) -> Result<&'static str> {
    let out = std::process::Command::new(ffmpeg)
        .args(["-hide_banner", "-encoders"])
        .stdin(Stdio::null())
        .stderr(Stdio::null())
        .output()
        .with_context(|| format!("running {} -encoders", ffmpeg.display()))?;
    let text = String::from_utf8_lossy(&out.stdout);
    let have: Vec<&str> = text
        .lines()
        .filter_map(|l| l.split_whitespace().nth(1))
        .collect();
    H264_ENCODERS.into_iter().find(|e| have.contains(e)).with_context(|| {
        format!("{} has no usable H.264 encoder (looked for {}); install an ffmpeg built with libx264", ffmpeg.display(), H264_ENCODERS.join(", "))
    })
}

/// A running ffmpeg.
struct Process {
    child: FfmpegChild,
    stdin: Option<ChildStdin>,
    stderr: Option<JoinHandle<Vec<String>>>,
    copier: Option<JoinHandle<io::Result<()>>>,
    /// What this ffmpeg is doing, for messages ("out.mp4: ffmpeg (H.264 encoder)").
    what: String,
    frames: usize,
    done: bool,
}

impl Process {
    /// Spawns `ffmpeg args…`; its stdout goes to `stream`, or is discarded.
    fn spawn(
        ffmpeg: &Path,
        args: &[OsString],
        stream: Option<Stream>,
        what: String,
    ) -> Result<Process> {
        let mut cmd = FfmpegCommand::new_with_path(ffmpeg);
        // `-y` up front: ffmpeg-sidecar appends `-n` otherwise, after the output, where
        // ffmpeg warns about a trailing option. The outputs are fresh temporary names anyway.
        cmd.args([
            "-hide_banner",
            "-nostats",
            "-loglevel",
            "level+warning",
            "-y",
        ])
        .args(args);
        let mut child = cmd
            .spawn()
            .with_context(|| format!("{what}: cannot start {}", ffmpeg.display()))?;
        // From here on, Drop kills the child if anything below fails.
        super::interrupt::register_child(child.as_inner().id());
        let mut p = Process {
            child,
            stdin: None,
            stderr: None,
            copier: None,
            what,
            frames: 0,
            done: false,
        };
        p.stdin = p.child.take_stdin();
        if let Some(err) = p.child.take_stderr() {
            p.stderr = Some(spawn_named("ffmpeg-stderr", move || tail(err))?);
        }
        if let Some(mut out) = p.child.take_stdout() {
            let mut sink: Stream = stream.unwrap_or_else(|| Box::new(io::sink()));
            p.copier = Some(spawn_named("ffmpeg-stdout", move || {
                io::copy(&mut out, &mut sink).and_then(|_| sink.flush())
            })?);
        }
        Ok(p)
    }

    /// Sends one frame's bytes.
    fn send(&mut self, bytes: &[u8]) -> Result<()> {
        let Some(stdin) = self.stdin.as_mut() else {
            bail!("{}: internal: input already closed", self.what)
        };
        if let Err(e) = stdin.write_all(bytes) {
            return Err(self.failure(e));
        }
        self.frames += 1;
        Ok(())
    }

    /// Closes ffmpeg's input and waits for it; an error quotes what it said.
    fn finish(mut self) -> Result<()> {
        self.stdin.take();
        let status = self
            .child
            .as_inner_mut()
            .wait()
            .with_context(|| format!("{}: waiting for ffmpeg", self.what))?;
        self.reaped();
        let (copied, tail) = self.join_threads();
        copied?;
        if !status.success() {
            bail!(
                "{} {} after {} frame(s){}",
                self.what,
                describe(status),
                self.frames,
                quote(&tail)
            );
        }
        Ok(())
    }

    /// The error for an ffmpeg that stopped taking frames.
    fn failure(&mut self, write_error: io::Error) -> anyhow::Error {
        self.stdin.take();
        // It usually exits by itself right after closing its input; give it a moment so the
        // error shows its own exit status and last words rather than our kill.
        let deadline = Instant::now() + Duration::from_secs(3);
        let child = self.child.as_inner_mut();
        let status = loop {
            match child.try_wait() {
                Ok(Some(s)) => break Some(s),
                Ok(None) if Instant::now() < deadline => {
                    std::thread::sleep(Duration::from_millis(20))
                }
                _ => {
                    let _ = child.kill();
                    break child.wait().ok();
                }
            }
        };
        self.reaped();
        let (copied, tail) = self.join_threads();
        if let Err(e) = copied {
            return e;
        }
        let how = status
            .map(describe)
            .unwrap_or_else(|| "stopped".to_string());
        anyhow!(
            "{} {} while receiving frame {} (writing to it failed: {write_error}){}",
            self.what,
            how,
            self.frames,
            quote(&tail)
        )
    }

    /// Marks the child as waited for.
    fn reaped(&mut self) {
        self.done = true;
        super::interrupt::unregister_child(self.child.as_inner().id());
    }

    /// Joins the stdout copier (a broken stream is [`StdoutClosed`]) and the stderr drain.
    fn join_threads(&mut self) -> (Result<()>, Vec<String>) {
        let copied = match self.copier.take().map(|h| h.join()) {
            None | Some(Ok(Ok(()))) => Ok(()),
            Some(Ok(Err(e))) => Err(super::output::stream_error(e)),
            Some(Err(_)) => Err(anyhow!(
                "{}: the thread copying its output panicked",
                self.what
            )),
        };
        let tail = self
            .stderr
            .take()
            .and_then(|h| h.join().ok())
            .unwrap_or_default();
        (copied, tail)
    }
}

impl Drop for Process {
    fn drop(&mut self) {
        if !self.done {
            self.stdin.take();
            let _ = self.child.kill();
            let _ = self.child.as_inner_mut().wait();
            self.reaped();
            let _ = self.join_threads();
        }
    }
}

fn spawn_named<T: Send + 'static>(
    name: &str,
    f: impl FnOnce() -> T + Send + 'static,
) -> Result<JoinHandle<T>> {
    std::thread::Builder::new()
        .name(name.to_string())
        .spawn(f)
        .with_context(|| format!("starting the {name} thread"))
}

/// Reads ffmpeg's stderr to the end, keeping the last lines (ffmpeg ends some with `\r`).
fn tail(stderr: impl Read) -> Vec<String> {
    let mut last: VecDeque<String> = VecDeque::with_capacity(TAIL_LINES + 1);
    let mut r = BufReader::new(stderr);
    let mut line = Vec::new();
    loop {
        line.clear();
        match r.read_until(b'\n', &mut line) {
            Ok(0) | Err(_) => break,
            Ok(_) => {
                for part in String::from_utf8_lossy(&line).split('\r') {
                    let t = part.trim();
                    if !t.is_empty() {
                        last.push_back(t.to_string());
                        if last.len() > TAIL_LINES {
                            last.pop_front();
                        }
                    }
                }
            }
        }
    }
    last.into()
}

fn quote(tail: &[String]) -> String {
    if tail.is_empty() {
        "; it printed nothing".to_string()
    } else {
        format!("; its last messages:\n    {}", tail.join("\n    "))
    }
}

fn describe(status: ExitStatus) -> String {
    #[cfg(unix)]
    {
        use std::os::unix::process::ExitStatusExt;
        if let Some(sig) = status.signal() {
            let name = match sig {
                2 => " (SIGINT)",
                6 => " (SIGABRT)",
                9 => " (SIGKILL)",
                11 => " (SIGSEGV)",
                13 => " (SIGPIPE)",
                15 => " (SIGTERM)",
                _ => "",
            };
            return format!("was killed by signal {sig}{name}");
        }
    }
    match status.code() {
        Some(c) => format!("exited with status {c}"),
        None => "ended abnormally".to_string(),
    }
}

/// The input options for raw `rgb24` frames of one size and rate.
fn raw_input(width: usize, height: usize, fps: f32, input: impl AsRef<OsStr>) -> Vec<OsString> {
    let mut v: Vec<OsString> = ["-f", "rawvideo", "-pix_fmt", "rgb24", "-s"]
        .map(OsString::from)
        .into();
    v.extend(
        [
            format!("{width}x{height}"),
            "-framerate".into(),
            format!("{fps}"),
            "-i".into(),
        ]
        .map(OsString::from),
    );
    v.push(input.as_ref().to_owned());
    v
}

fn args(list: &[&str]) -> Vec<OsString> {
    list.iter().map(OsString::from).collect()
}

/// Pads interleaved RGB `src` (`width × height`) to even sizes by repeating its last column
/// and row into `out`.
pub fn pad_to_even(src: &[u8], width: usize, height: usize, out: &mut Vec<u8>) {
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
pub struct Mp4Sink {
    output: Option<Output>,
    process: Option<Process>,
    width: usize,
    height: usize,
    buf: Vec<u8>,
    padded: Vec<u8>,
    name: String,
}

impl Mp4Sink {
    pub fn new(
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
            .commit_verified(super::verify::mp4)
    }
}

/// GIF through ffmpeg: palettegen live on the frames, paletteuse on the spool at `finish`.
pub struct GifSink {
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
    pub fn new(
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
        output.commit_verified(super::verify::gif)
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
