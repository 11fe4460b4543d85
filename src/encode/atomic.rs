//! Atomic output (DESIGN §3 "Writing is atomic"): a result is written to a temporary file
//! beside the target and renamed over it only once complete, so a failed or interrupted run
//! never leaves a truncated file at the output path and never destroys the file already there.
//! The temporary file sits in the target's own folder because `rename` is atomic only within
//! one file system. Live temporary paths are registered so that an interrupt handler can
//! delete them ([`remove_all_temporaries`], installed by [`super::interrupt`]); a run killed
//! with SIGKILL cannot clean up and may leave a hidden `.NAME.tnvs-PID-N.tmp` beside the
//! target, but never a truncated file at the target itself.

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

/// A temporary file path beside a target, owned: dropping it deletes the file (if one was
/// written there), [`TempFile::persist`] renames it onto the target. The file itself is
/// created by whoever writes it (`File::create`, ffmpeg, the EXR writer).
#[derive(Debug)]
pub struct TempFile {
    path: PathBuf,
}

impl TempFile {
    /// A fresh temporary path beside `target` (same folder, so the final rename is atomic).
    /// Fails naming the folder when it does not exist.
    pub fn beside(target: &Path) -> Result<TempFile> {
        Self::beside_with_suffix(target, "tmp")
    }

    /// As [`TempFile::beside`], with the given extension: ffmpeg picks formats by extension.
    pub fn beside_with_suffix(target: &Path, suffix: &str) -> Result<TempFile> {
        check_folder(target)?;
        Ok(Self::register(temp_path_for(target).with_extension(suffix)))
    }

    /// A fresh temporary path in `dir` (e.g. the system's temporary folder for a spool that has
    /// no target file, as when writing to standard output).
    pub fn in_dir(dir: &Path, stem: &str, suffix: &str) -> TempFile {
        Self::register(temp_path_for(&dir.join(stem)).with_extension(suffix))
    }

    fn register(path: PathBuf) -> TempFile {
        live().insert(path.clone());
        TempFile { path }
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Renames the finished file onto `target`, replacing what is there.
    pub fn persist(self, target: &Path) -> Result<()> {
        self.persist_impl(target, true)
    }

    /// Renames the finished file onto `target`, refusing (and deleting the temporary) if
    /// `target` exists. The check and the rename are two steps, so two writers racing for one
    /// name are not excluded; one tnvs run never writes a name twice.
    pub fn persist_new(self, target: &Path) -> Result<()> {
        self.persist_impl(target, false)
    }

    fn persist_impl(self, target: &Path, replace: bool) -> Result<()> {
        // The lock is held across the rename so the interrupt handler sees the file either
        // still temporary (and deletes it) or already in place (and leaves it).
        let mut set = live();
        if !replace && target.exists() {
            drop(set);
            bail!("{}: already exists; tnvs does not overwrite it", target.display());
        }
        std::fs::rename(&self.path, target)
            .with_context(|| format!("moving the finished file into place at {}", target.display()))?;
        set.remove(&self.path);
        drop(set);
        std::mem::forget(self);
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

/// Deletes every live temporary file and keeps the registry locked, so nothing is renamed
/// into place afterwards. For an interrupt handler that exits the process right after.
pub fn remove_all_temporaries() {
    let set = live();
    for p in set.iter() {
        let _ = std::fs::remove_file(p);
    }
    // The guard is leaked on purpose: the process is about to exit, and any thread still
    // finishing must block rather than move a file into place.
    std::mem::forget(set);
}

/// Fails naming the folder when `target`'s folder does not exist.
pub fn check_folder(target: &Path) -> Result<()> {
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

/// The temporary path used for `target`: hidden, unique per process and call.
pub fn temp_path_for(target: &Path) -> PathBuf {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let name = target.file_name().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = format!(".{name}.tnvs-{}-{n}.tmp", std::process::id());
    match target.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => dir.join(tmp),
        _ => PathBuf::from(tmp),
    }
}

/// Runs `write` on a temporary path beside `target`, then renames it to `target`.
/// On any error the temporary file is removed and `target` is left as it was.
pub fn write_atomically<T>(target: &Path, write: impl FnOnce(&Path) -> Result<T>) -> Result<T> {
    let tmp = TempFile::beside(target)?;
    let value = write(tmp.path()).with_context(|| format!("writing {}", target.display()))?;
    tmp.persist(target)?;
    Ok(value)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_failed_write_keeps_the_old_file_and_leaves_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("out.png");
        std::fs::write(&target, b"old").unwrap();
        let r: Result<()> = write_atomically(&target, |tmp| {
            std::fs::write(tmp, b"half")?;
            anyhow::bail!("encoder failed")
        });
        assert!(r.is_err());
        assert_eq!(std::fs::read(&target).unwrap(), b"old");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn a_successful_write_replaces_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("out.png");
        std::fs::write(&target, b"old").unwrap();
        write_atomically(&target, |tmp| Ok(std::fs::write(tmp, b"new")?)).unwrap();
        assert_eq!(std::fs::read(&target).unwrap(), b"new");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn a_missing_folder_is_named() {
        let e = write_atomically(Path::new("/nonexistent-tnvs-dir/x.png"), |_| Ok(())).unwrap_err();
        assert!(format!("{e:#}").contains("does not exist"), "{e:#}");
    }

    #[test]
    fn persist_new_refuses_an_existing_target_and_cleans_up() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("000.png");
        std::fs::write(&target, b"old").unwrap();
        let tmp = TempFile::beside(&target).unwrap();
        std::fs::write(tmp.path(), b"new").unwrap();
        let e = tmp.persist_new(&target).unwrap_err();
        assert!(format!("{e:#}").contains("000.png: already exists"), "{e:#}");
        assert_eq!(std::fs::read(&target).unwrap(), b"old");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn a_dropped_temporary_is_deleted_and_unregistered() {
        let dir = tempfile::tempdir().unwrap();
        let tmp = TempFile::beside_with_suffix(&dir.path().join("a.gif"), "png").unwrap();
        let p = tmp.path().to_path_buf();
        assert_eq!(p.extension().unwrap(), "png");
        std::fs::write(&p, b"x").unwrap();
        assert!(live().contains(&p));
        drop(tmp);
        assert!(!p.exists());
        assert!(!live().contains(&p));
    }
}
