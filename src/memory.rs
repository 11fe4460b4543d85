//! Handing memory the process has freed back to the system. glibc's allocator keeps freed
//! blocks for reuse, and after a run of large frees (a network's plan and its scratch) it
//! raises its threshold for mapping large blocks separately, so the pages stay in the
//! process's resident set although nothing uses them; `malloc_trim` returns them, in every
//! thread's arena. A peak-memory figure is what a user of a small box sees, so the one place
//! that frees a lot mid-clip (`infer::Networks::release_layers`) calls this.

/// Returns freed heap pages to the system where the allocator can (glibc); elsewhere nothing
/// to do (other allocators return large blocks themselves, or keep them by design).
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) fn return_freed() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: malloc_trim only walks the allocator's own free lists; it takes no pointers
    // of ours and is safe to call from any thread at any time.
    unsafe {
        libc::malloc_trim(0);
    }
}
