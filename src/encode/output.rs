//! Where an encoder's bytes go: a file (written under a `TempFile` beside the target and
//! renamed onto it only by `Output::commit`) or a stream (standard output, or any writer in
//! tests). A stream whose reader has gone away (`tnvs … -o - | head -c 100`) is not a failure
//! of tnvs: writers report it as [`Error::StdoutClosed`], which `main` turns into a quiet exit.

use crate::atomic::TempFile;
use crate::error::Error;
use anyhow::{Context, Result};
use std::ffi::OsString;
use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

/// Whether `e` (or any error in its chain) is an [`Error::StdoutClosed`].
pub fn is_stdout_closed(e: &anyhow::Error) -> bool {
    matches!(Error::find(e), Some(Error::StdoutClosed))
}

/// A writer for a stream destination.
pub(crate) type Stream = Box<dyn Write + Send>;

enum Target {
    File { path: PathBuf, temp: TempFile },
    Stream(Option<Stream>),
}

/// One encoder's destination.
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) struct Output {
    target: Target,
}

impl Output {
    /// A file output at `path` (its folder must exist); nothing is created yet. A symbolic
    /// link is followed (the file it points to is replaced), a FIFO or device refused
    /// (`crate::atomic::resolve_target`).
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn file(path: &Path) -> Result<Output> {
        let real = crate::atomic::resolve_target(path)?;
        Ok(Output {
            target: Target::File {
                temp: TempFile::beside(&real)?,
                path: real,
            },
        })
    }

    /// A stream output.
    pub(crate) fn stream(w: Stream) -> Output {
        Output {
            target: Target::Stream(Some(w)),
        }
    }

    /// The target's name for messages.
    pub(crate) fn name(&self) -> String {
        match &self.target {
            Target::File { path, .. } => path.display().to_string(),
            Target::Stream(_) => "standard output".to_string(),
        }
    }

    /// A scratch file (a frame spool, a palette) with extension `suffix`: beside the target
    /// file, or in the system's temporary folder for a stream.
    pub(crate) fn temp_file(&self, suffix: &str) -> Result<TempFile> {
        match &self.target {
            Target::File { path, .. } => TempFile::beside_with_suffix(path, suffix),
            Target::Stream(_) => Ok(TempFile::in_dir(
                &std::env::temp_dir(),
                "tnvs-scratch",
                suffix,
            )),
        }
    }

    /// The output argument for ffmpeg: the temporary file, or `pipe:1` for a stream (whose
    /// bytes the caller copies from ffmpeg's stdout to [`Output::take_stream`]).
    pub(crate) fn ffmpeg_arg(&self) -> OsString {
        match &self.target {
            Target::File { temp, .. } => temp.path().as_os_str().to_owned(),
            Target::Stream(_) => OsString::from("pipe:1"),
        }
    }

    pub(crate) fn is_stream(&self) -> bool {
        matches!(self.target, Target::Stream(_))
    }

    /// The stream writer, once (`None` for a file).
    pub(crate) fn take_stream(&mut self) -> Option<Stream> {
        match &mut self.target {
            Target::Stream(w) => w.take(),
            Target::File { .. } => None,
        }
    }

    /// Runs `write` on a writer to the output and commits it. A broken pipe seen by the
    /// stream while `write` ran becomes [`Error::StdoutClosed`], whatever `write` made of it.
    pub(crate) fn write_with(
        mut self,
        write: impl FnOnce(&mut dyn Write) -> Result<()>,
    ) -> Result<()> {
        let name = self.name();
        match &mut self.target {
            Target::File { temp, .. } => {
                let file = File::create(temp.path())
                    .with_context(|| format!("{name}: cannot create its temporary file"))?;
                let mut w = BufWriter::new(file);
                write(&mut w)?;
                let file = w
                    .into_inner()
                    .map_err(|e| e.into_error())
                    .with_context(|| format!("writing {name}"))?;
                // Durable before the rename, so a crash cannot leave an empty file in place.
                file.sync_all().with_context(|| format!("writing {name}"))?;
            }
            Target::Stream(w) => {
                let inner = w
                    .as_mut()
                    .context("internal: the output stream was already taken")?;
                let mut watch = PipeWatch {
                    inner,
                    broken: false,
                };
                let r = write(&mut watch).and_then(|()| {
                    crate::fault::check_finish()
                        .and_then(|()| watch.flush())
                        .map_err(|e| anyhow::Error::new(e).context("writing standard output"))
                });
                if watch.broken {
                    return Err(Error::StdoutClosed.into());
                }
                r?;
            }
        }
        self.commit()
    }

    /// Moves a finished file into place once it is synced to the disk. For a stream, whose
    /// bytes are already out, only `write@finish` can fail it (`crate::fault`).
    pub(crate) fn commit(self) -> Result<()> {
        match self.target {
            Target::File { path, temp } => temp.persist(&path),
            Target::Stream(_) => crate::fault::check_finish().map_err(stream_error),
        }
    }

    /// [`Output::commit`] for a file another program wrote (ffmpeg): `verify` (from
    /// [`super::verify`]) must find it whole before it is moved into place.
    pub(crate) fn commit_verified(self, verify: crate::atomic::Verify) -> Result<()> {
        match self.target {
            Target::File { path, temp } => temp.persist_verified(&path, verify),
            Target::Stream(_) => crate::fault::check_finish().map_err(stream_error),
        }
    }
}

/// Whether the reader of standard output has closed it. For a run that has written
/// everything: bytes still in a pipe's buffer when its reader left (`| head -c 100` on a
/// clip smaller than the buffer) were never read, so the run is not a complete write and is
/// reported as [`Error::StdoutClosed`]. A reader that leaves after this check has read what it wanted.
pub fn stdout_reader_gone() -> bool {
    #[cfg(unix)]
    {
        let mut fd = libc::pollfd {
            fd: libc::STDOUT_FILENO,
            events: libc::POLLOUT,
            revents: 0,
        };
        // SAFETY: poll(2) on one valid pollfd, no timeout; it only writes `revents`.
        let n = unsafe { libc::poll(&mut fd, 1, 0) };
        n == 1 && fd.revents & libc::POLLERR != 0
    }
    #[cfg(not(unix))]
    {
        false
    }
}

/// Whether standard output was closed when the program started (`>&-`). Rust's runtime
/// gives a closed standard stream a handle on the null device before `main` (so no file opened
/// later takes its descriptor), and a clip streamed there would be "written" with nothing to
/// read it (issue "Reliability, second round", item 5). That handle is told from a user's own
/// `>/dev/null` by its mode: the runtime opens the null device for reading and writing, a
/// shell's `>` for writing only. The caller refuses a stream output when this is true.
pub fn stdout_was_closed() -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        let Ok(null) = std::fs::metadata("/dev/null") else {
            return false;
        };
        // SAFETY: fstat and fcntl(F_GETFL) only query descriptor 1, into a zeroed stat.
        let (st, flags) = unsafe {
            let mut st: libc::stat = std::mem::zeroed();
            (
                if libc::fstat(libc::STDOUT_FILENO, &mut st) == 0 {
                    Some(st)
                } else {
                    None
                },
                libc::fcntl(libc::STDOUT_FILENO, libc::F_GETFL),
            )
        };
        let Some(st) = st else { return true };
        st.st_mode & libc::S_IFMT == libc::S_IFCHR
            && st.st_rdev == null.rdev()
            && flags != -1
            && flags & libc::O_ACCMODE == libc::O_RDWR
    }
    #[cfg(not(unix))]
    {
        false
    }
}

/// Maps an error writing to a stream: a broken pipe is [`Error::StdoutClosed`].
pub(crate) fn stream_error(e: io::Error) -> anyhow::Error {
    if e.kind() == io::ErrorKind::BrokenPipe {
        Error::StdoutClosed.into()
    } else {
        anyhow::Error::new(e).context("writing standard output")
    }
}

/// Remembers whether the writer beneath ever reported a broken pipe, because encoders (the
/// `gif` crate's, `image`'s) wrap I/O errors in their own types.
pub(crate) struct PipeWatch<'a> {
    pub inner: &'a mut (dyn Write + Send),
    pub broken: bool,
}

impl Write for PipeWatch<'_> {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.inner
            .write(buf)
            .inspect_err(|e| self.broken |= e.kind() == io::ErrorKind::BrokenPipe)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.inner
            .flush()
            .inspect_err(|e| self.broken |= e.kind() == io::ErrorKind::BrokenPipe)
    }
}
