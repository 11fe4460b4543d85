//! Atomic output (docs/design.md "Output and atomic writes"): a result is written to a temporary file
//! beside the target and renamed over it only once complete, so a failed or interrupted run
//! never leaves a truncated file at the output path and never destroys the file already there.
//! The temporary file sits in the target's own folder because `rename` is atomic only within
//! one file system. Live temporary paths are registered so that an interrupt handler can
//! delete them (`remove_all_temporaries`, installed by [`crate::encode::interrupt`]); a run killed
//! with SIGKILL cannot clean up and leaves a hidden `.NAME.tnvs-HOST-PID-N.EXT` beside the
//! target, but never a truncated file at the target itself. The next run that writes into
//! that folder removes it (`remove_stale`): a temporary is stale when it was made on this
//! host (the name says which: a folder shared between machines holds other hosts' live
//! temporaries, which are left alone) by a process that no longer runs.
//!
//! A temporary is renamed only once it is checked complete (issue "Reliability, second round",
//! item 1): its bytes are synced to the disk first, so a full disk that the writer's buffered
//! writes did not see fails the sync instead of leaving a short file in place; a file that
//! another program wrote (ffmpeg, whose exit status says nothing about its last write) is also
//! checked by its format (`TempFile::persist_verified`). A failure keeps the old file.

use anyhow::{bail, Context, Result};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;

/// Every temporary path alive in this process, so that an interrupt handler
/// ([`remove_all_temporaries`]) can delete them before the process exits: a run stopped by
/// Ctrl-C leaves neither a partial file at the target nor a hidden one beside it.
static LIVE: Mutex<BTreeSet<PathBuf>> = Mutex::new(BTreeSet::new());

fn live() -> std::sync::MutexGuard<'static, BTreeSet<PathBuf>> {
    // A panic while holding the lock leaves the set itself intact, so poisoning is ignored.
    LIVE.lock().unwrap_or_else(|p| p.into_inner())
}

/// A check of a finished file by its format ([`crate::encode::verify`]): why it is not whole.
pub(crate) type Verify = fn(&Path) -> std::result::Result<(), String>;

/// A temporary file path beside a target, owned: dropping it deletes the file (if one was
/// written there), [`TempFile::persist`] renames it onto the target. The file itself is
/// created by whoever writes it (`File::create`, ffmpeg, the EXR writer).
#[derive(Debug)]
pub(crate) struct TempFile {
    path: PathBuf,
}

impl TempFile {
    /// A fresh temporary path beside `target` (same folder, so the final rename is atomic).
    /// Fails naming the folder when it does not exist.
    pub(crate) fn beside(target: &Path) -> Result<TempFile> {
        Self::beside_with_suffix(target, "tmp")
    }

    /// As [`TempFile::beside`], with the given extension: ffmpeg picks formats by extension.
    pub(crate) fn beside_with_suffix(target: &Path, suffix: &str) -> Result<TempFile> {
        check_folder(target)?;
        let path = temp_path_for(target).with_extension(suffix);
        sweep_once(&path);
        Ok(Self::register(path))
    }

    /// A fresh temporary path in `dir` (e.g. the system's temporary folder for a spool that has
    /// no target file, as when writing to standard output).
    pub(crate) fn in_dir(dir: &Path, stem: &str, suffix: &str) -> TempFile {
        let path = temp_path_for(&dir.join(stem)).with_extension(suffix);
        sweep_once(&path);
        Self::register(path)
    }

    fn register(path: PathBuf) -> TempFile {
        live().insert(path.clone());
        TempFile { path }
    }

    pub(crate) fn path(&self) -> &Path {
        &self.path
    }

    /// Renames the finished file onto `target`, replacing what is there, once its bytes are
    /// synced to the disk.
    pub(crate) fn persist(self, target: &Path) -> Result<()> {
        self.persist_impl(target, true, None)
    }

    /// [`TempFile::persist`] for a file another program wrote: `verify` must also find it
    /// whole (its reason otherwise, as "box 'mdat' … cut short"). Under `write@finish` the
    /// file is first cut short, as ffmpeg leaves it when its last write fails and it exits 0
    /// all the same, so that `verify` is what catches it.
    pub(crate) fn persist_verified(self, target: &Path, verify: Verify) -> Result<()> {
        self.persist_impl(target, true, Some(verify))
    }

    /// Syncs the written file to the disk: a full disk that buffered writes did not report
    /// fails here (`write@finish` fails here too). [`TempFile::persist`] does it again, which
    /// costs nothing for a file already synced; a sequence syncs every frame before it
    /// renames any.
    pub(crate) fn sync(&self) -> Result<()> {
        crate::fault::check_finish()?;
        sync_path(&self.path)
    }

    /// Renames the finished file onto `target`, refusing (and deleting the temporary) if
    /// `target` exists. The check and the rename are two steps, so two writers racing for one
    /// name are not excluded; one tnvs run never writes a name twice.
    pub(crate) fn persist_new(self, target: &Path) -> Result<()> {
        self.persist_impl(target, false, None)
    }

    fn persist_impl(self, target: &Path, replace: bool, verify: Option<Verify>) -> Result<()> {
        let complete = match verify {
            None => self.sync(),
            Some(verify) => {
                if crate::fault::finish_armed() {
                    cut_short(&self.path);
                }
                sync_path(&self.path).and_then(|()| verify(&self.path).map_err(anyhow::Error::msg))
            }
        };
        complete.map_err(|e| incomplete(target, e))?;
        // The lock is held across the rename so the interrupt handler sees the file either
        // still temporary (and deletes it) or already in place (and leaves it).
        let mut set = live();
        if !replace && target.exists() {
            drop(set);
            bail!(
                "{}: already exists; tnvs does not overwrite it",
                target.display()
            );
        }
        std::fs::rename(&self.path, target).with_context(|| {
            format!(
                "moving the finished file into place at {}",
                target.display()
            )
        })?;
        set.remove(&self.path);
        drop(set);
        std::mem::forget(self);
        sync_folder(target);
        Ok(())
    }
}

impl Drop for TempFile {
    fn drop(&mut self) {
        let mut set = live();
        let _ = std::fs::remove_file(&self.path);
        set.remove(&self.path);
    }
}

/// Syncs the file at `path` to the disk (through a handle of its own: the writer may have
/// been another program, or a library that closed its file).
fn sync_path(path: &Path) -> Result<()> {
    // Opened for writing (nothing is truncated): some systems sync only writable handles.
    std::fs::OpenOptions::new()
        .write(true)
        .open(path)
        .and_then(|f| f.sync_all())
        .map_err(anyhow::Error::new)
}

/// Syncs `target`'s folder after the rename, so the new name is durable too. Best effort: a
/// folder that cannot be opened or synced (some file systems refuse) leaves the file in place.
fn sync_folder(target: &Path) {
    let dir = target
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    if let Ok(d) = std::fs::File::open(dir) {
        let _ = d.sync_all();
    }
}

/// The error for a finished file that is not complete: it names the output and the likely
/// cause, and says what became of the file already there.
fn incomplete(target: &Path, e: anyhow::Error) -> anyhow::Error {
    let kept = if target.exists() {
        "the file already there is unchanged"
    } else {
        "nothing was written there"
    };
    e.context(format!("{}: the file could not be completed (the disk may be full), so it was not moved into place; {kept}", target.display()))
}

/// `write@finish` for a file another program wrote: its last third lost, as to a disk that
/// filled up at its trailer.
fn cut_short(path: &Path) {
    if let Ok(f) = std::fs::OpenOptions::new().write(true).open(path) {
        let len = f.metadata().map_or(0, |m| m.len());
        let _ = f.set_len(len * 2 / 3);
    }
}

/// Deletes every live temporary file and keeps the registry locked, so nothing is renamed
/// into place afterwards. For an interrupt handler that exits the process right after.
pub(crate) fn remove_all_temporaries() {
    let set = live();
    for p in set.iter() {
        let _ = std::fs::remove_file(p);
    }
    // The guard is leaked on purpose: the process is about to exit, and any thread still
    // finishing must block rather than move a file into place.
    std::mem::forget(set);
}

/// Where an output named `target` is written (issue "Reliability, second round", item 5): a
/// regular file or a new name is itself; a symbolic link is followed, so the file it points
/// to is replaced and the link kept; a FIFO, a device or a socket is refused, since renaming a
/// finished file over it would replace it with a regular file and write nothing into it.
pub(crate) fn resolve_target(target: &Path) -> Result<PathBuf> {
    let Ok(meta) = std::fs::symlink_metadata(target) else {
        return Ok(target.to_path_buf());
    };
    let real = if meta.file_type().is_symlink() {
        std::fs::canonicalize(target).with_context(|| {
            format!("{}: is a symbolic link to a missing file or folder; expected a link to an existing file, or a plain name", target.display())
        })?
    } else {
        target.to_path_buf()
    };
    let kind = std::fs::metadata(&real)
        .map(|m| special_kind(&m.file_type()))
        .unwrap_or(None);
    if let Some(kind) = kind {
        bail!(
            "{}: is {kind}; outputs are written to a temporary file and renamed over the target, which would replace it: \
             expected a regular file, or write the clip to standard output and redirect that into it",
            target.display()
        );
    }
    Ok(real)
}

/// What a file that is not a regular file or a folder is, for [`resolve_target`].
fn special_kind(t: &std::fs::FileType) -> Option<&'static str> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_fifo() {
            return Some("a FIFO (named pipe)");
        }
        if t.is_char_device() {
            return Some("a character device");
        }
        if t.is_block_device() {
            return Some("a block device");
        }
        if t.is_socket() {
            return Some("a socket");
        }
    }
    let _ = t;
    None
}

/// Fails naming the folder when `target`'s folder does not exist.
pub(crate) fn check_folder(target: &Path) -> Result<()> {
    if let Some(dir) = target.parent().filter(|d| !d.as_os_str().is_empty()) {
        anyhow::ensure!(
            dir.is_dir(),
            "{}: cannot write there: folder {} does not exist",
            target.display(),
            dir.display()
        );
    }
    Ok(())
}

/// The temporary path used for `target`: hidden, unique per host, process and call
/// (`.NAME.tnvs-HOST-PID-N.tmp`).
pub(crate) fn temp_path_for(target: &Path) -> PathBuf {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let name = target
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tail = format!(".tnvs-{}-{}-{n}.tmp", host(), std::process::id());
    let tmp = format!(
        ".{}{tail}",
        shortened(&name, NAME_MAX - 1 - tail.len() - SUFFIX_ROOM)
    );
    match target.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => dir.join(tmp),
        _ => PathBuf::from(tmp),
    }
}

/// The longest file name most file systems take, in bytes.
const NAME_MAX: usize = 255;

/// Room kept for an extension longer than `tmp` ([`TempFile::beside_with_suffix`]).
const SUFFIX_ROOM: usize = 4;

/// `name`'s first bytes, at most `max` of them (on a character boundary): a temporary's name
/// is longer than its target's, and a target name that the file system takes must not fail
/// for the temporary's (issue "Reliability, second round", item 6: a 244-character output).
fn shortened(name: &str, max: usize) -> &str {
    let mut end = name.len().min(max);
    while !name.is_char_boundary(end) {
        end -= 1;
    }
    &name[..end]
}

/// This machine's name as it appears in temporary names: letters, digits, `_` and `-` only
/// (other characters become `_`), at most 32 of them; `localhost` where it has none.
fn host() -> &'static str {
    static HOST: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    HOST.get_or_init(|| {
        let raw = hostname().unwrap_or_default();
        let clean: String = raw
            .chars()
            .take(32)
            .map(|c| {
                if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                    c
                } else {
                    '_'
                }
            })
            .collect();
        if clean.is_empty() {
            "localhost".to_string()
        } else {
            clean
        }
    })
}

#[cfg(unix)]
fn hostname() -> Option<String> {
    let mut buf = [0u8; 256];
    // SAFETY: the buffer is valid for its length; gethostname NUL-terminates within it when it fits.
    let r = unsafe { libc::gethostname(buf.as_mut_ptr().cast(), buf.len()) };
    (r == 0).then(|| {
        String::from_utf8_lossy(&buf[..buf.iter().position(|&b| b == 0).unwrap_or(buf.len())])
            .into_owned()
    })
}

#[cfg(not(unix))]
fn hostname() -> Option<String> {
    std::env::var("COMPUTERNAME").ok()
}

/// The process id in a temporary's file name, if the name is one of this host's
/// (`.NAME.tnvs-HOST-PID-N.EXT`, HOST being [`host`]).
fn temporary_pid(file_name: &str) -> Option<u32> {
    let rest = &file_name[file_name.strip_prefix('.')?.rfind(".tnvs-")? + 1 + ".tnvs-".len()..];
    let (rest, ext) = rest.rsplit_once('.')?;
    let (rest, n) = rest.rsplit_once('-')?;
    let (h, pid) = rest.rsplit_once('-')?;
    let digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    (h == host() && digits(n) && digits(pid) && !ext.is_empty())
        .then(|| pid.parse().ok())
        .flatten()
}

/// Whether a process with this id runs on this host (it may be another program that got the
/// id later: then the file is kept, which is the safe mistake).
fn process_runs(pid: u32) -> bool {
    #[cfg(unix)]
    {
        // SAFETY: kill(2) with signal 0 sends nothing; it only checks that the process exists.
        let r = unsafe { libc::kill(pid as libc::pid_t, 0) };
        r == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM)
    }
    #[cfg(not(unix))]
    {
        let _ = pid;
        true
    }
}

/// Removes the stale temporaries in `dir`: this host's `.NAME.tnvs-HOST-PID-N.EXT` files whose
/// process no longer runs (a run killed with SIGKILL). Returns how many were removed.
pub(crate) fn remove_stale(dir: &Path) -> usize {
    let Ok(entries) = std::fs::read_dir(if dir.as_os_str().is_empty() {
        Path::new(".")
    } else {
        dir
    }) else {
        return 0;
    };
    let me = std::process::id();
    let mut removed = 0;
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(pid) = name.to_str().and_then(temporary_pid) else {
            continue;
        };
        if pid != me
            && !process_runs(pid)
            && entry.file_type().is_ok_and(|t| t.is_file())
            && std::fs::remove_file(entry.path()).is_ok()
        {
            removed += 1;
        }
    }
    removed
}

/// [`remove_stale`] in the folder of `temp`, the first time this process makes a temporary
/// there.
fn sweep_once(temp: &Path) {
    static SWEPT: Mutex<BTreeSet<PathBuf>> = Mutex::new(BTreeSet::new());
    let dir = temp.parent().map(Path::to_path_buf).unwrap_or_default();
    if SWEPT
        .lock()
        .unwrap_or_else(|p| p.into_inner())
        .insert(dir.clone())
    {
        remove_stale(&dir);
    }
}

/// Runs `write` on a temporary path beside `target`, then renames it to `target`.
/// On any error the temporary file is removed and `target` is left as it was.
/// A symbolic link at `target` is followed, a FIFO or device refused ([`resolve_target`]).
pub(crate) fn write_atomically<T>(
    target: &Path,
    write: impl FnOnce(&Path) -> Result<T>,
) -> Result<T> {
    let real = resolve_target(target)?;
    let tmp = TempFile::beside(&real)?;
    let value = write(tmp.path()).with_context(|| format!("writing {}", target.display()))?;
    tmp.persist(&real)?;
    Ok(value)
}

#[cfg(test)]
mod tests;
