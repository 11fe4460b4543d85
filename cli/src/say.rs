//! Messages on standard error that never panic (issue "Reliability, second round", item 3):
//! `eprintln!` panics when stderr cannot be written — closed (`2>&-`), full (`2>/dev/full`),
//! or a reader that went away (`2>&1 | head -2`) — which ended runs and batches with exit 101
//! half-way. A message that cannot be written is lost; the run goes on and its exit code says
//! how it went.

/// `eprintln!` that ignores a failed write.
#[macro_export]
macro_rules! say {
    () => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr());
    }};
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr(), $($arg)*);
    }};
}

/// `eprint!` that ignores a failed write (the progress line, redrawn in place).
#[macro_export]
macro_rules! say_inline {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let mut e = std::io::stderr();
        let _ = write!(e, $($arg)*);
        let _ = e.flush();
    }};
}
