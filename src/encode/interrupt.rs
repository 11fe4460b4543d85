//! Interrupts (Ctrl-C, SIGTERM, SIGHUP): by default they end the process at once, which would
//! leave the hidden temporary files of an unfinished clip beside its target. [`install`] runs
//! a handler instead that deletes every live temporary (`crate::atomic`) and exits with the
//! conventional status 128 + SIGINT = 130. Running ffmpeg children are killed first: a
//! Ctrl-C reaches them too, but a signal sent to tnvs alone does not, and an ffmpeg that saw
//! its input end would go on to finish (and create) its temporary output after tnvs is gone.

use anyhow::{Context, Result};
use std::collections::BTreeSet;
use std::sync::{Mutex, MutexGuard};

/// Process ids of the running ffmpeg children.
static CHILDREN: Mutex<BTreeSet<u32>> = Mutex::new(BTreeSet::new());

fn children() -> MutexGuard<'static, BTreeSet<u32>> {
    CHILDREN.lock().unwrap_or_else(|p| p.into_inner())
}

/// Records a child to kill on interrupt.
pub(crate) fn register_child(pid: u32) {
    children().insert(pid);
}

/// Forgets a child once it has been waited for (its pid may be reused after that).
pub(crate) fn unregister_child(pid: u32) {
    children().remove(&pid);
}

fn kill_children() {
    let set = children();
    #[cfg(unix)]
    for &pid in set.iter() {
        // SAFETY: kill(2) has no memory-safety preconditions; the pid is a child not yet reaped.
        unsafe {
            libc::kill(pid as libc::pid_t, libc::SIGKILL);
        }
    }
    // Kept locked: the process exits right after, and no new child may start meanwhile.
    std::mem::forget(set);
}

/// Exit status after an interrupt.
pub(crate) const INTERRUPTED_EXIT: i32 = 130;

/// Installs the cleanup handler; call once, early in `main`. The handler runs on its own
/// thread (the `ctrlc` crate's), where deleting files is safe, unlike in a signal handler.
/// Where panics abort (the `dist` profile of the shipped binary), no destructor runs after a
/// panic, so a panic hook does the same cleanup after printing the panic message.
pub fn install() -> Result<()> {
    #[cfg(panic = "abort")]
    {
        let report = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            report(info);
            kill_children();
            crate::atomic::remove_all_temporaries();
        }));
    }
    ctrlc::set_handler(|| {
        kill_children();
        crate::atomic::remove_all_temporaries();
        eprintln!("tnvs: interrupted; unfinished output removed");
        std::process::exit(INTERRUPTED_EXIT);
    })
    .context("installing the Ctrl-C handler that removes unfinished output")
}
