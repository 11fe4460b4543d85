//! One running ffmpeg ([`Process`]): spawned with its stderr drained on a thread of its own
//! (its last lines kept, to quote when it fails or dies) and its stdout copied to a stream on
//! another, fed frames on its stdin, waited for, and killed and reaped when dropped
//! unfinished. Apart from the sinks ([`super::mp4`], [`super::gif`]), which decide what ffmpeg
//! is asked to do, because every pass of both runs through it the same way.

use crate::encode::output::Stream;
use anyhow::{anyhow, bail, Context, Result};
use ffmpeg_sidecar::child::FfmpegChild;
use ffmpeg_sidecar::command::FfmpegCommand;
use std::collections::VecDeque;
use std::ffi::OsString;
use std::io::{self, BufRead, BufReader, Read, Write};
use std::path::Path;
use std::process::{ChildStdin, ExitStatus};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How many of ffmpeg's last stderr lines an error quotes.
const TAIL_LINES: usize = 12;

/// A running ffmpeg.
pub(super) struct Process {
    child: FfmpegChild,
    stdin: Option<ChildStdin>,
    stderr: Option<JoinHandle<Vec<String>>>,
    copier: Option<JoinHandle<io::Result<()>>>,
    /// What this ffmpeg is doing, for messages ("out.mp4: ffmpeg (H.264 encoder)").
    what: String,
    pub(super) frames: usize,
    done: bool,
}

impl Process {
    /// Spawns `ffmpeg args…`; its stdout goes to `stream`, or is discarded.
    pub(super) fn spawn(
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
        crate::encode::interrupt::register_child(child.as_inner().id());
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
    pub(super) fn send(&mut self, bytes: &[u8]) -> Result<()> {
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
    pub(super) fn finish(mut self) -> Result<()> {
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
        crate::encode::interrupt::unregister_child(self.child.as_inner().id());
    }

    /// Joins the stdout copier (a broken stream is [`StdoutClosed`]) and the stderr drain.
    ///
    /// [`StdoutClosed`]: crate::Error::StdoutClosed
    fn join_threads(&mut self) -> (Result<()>, Vec<String>) {
        let copied = match self.copier.take().map(|h| h.join()) {
            None | Some(Ok(Ok(()))) => Ok(()),
            Some(Ok(Err(e))) => Err(crate::encode::output::stream_error(e)),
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
