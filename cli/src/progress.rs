//! The one-line progress display of a clip on stderr: frame k of N, the time so far and an
//! estimate of what is left. Shown only where a person is watching — stderr a terminal and no
//! `--quiet` — so logs of cron jobs and pipes never fill with carriage returns; batch runs log
//! a line per job instead (`batch.rs`).

use std::io::IsTerminal;
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// The text of the line after `done` of `total` frames in `elapsed`: the rest is estimated
/// from the mean time per frame so far (frames cost about the same; the first includes S1).
pub fn line(done: usize, total: usize, elapsed: Duration) -> String {
    let s = elapsed.as_secs_f64();
    let left = if done > 0 && done < total {
        format!(
            ", about {:.0} s left",
            s / done as f64 * (total - done) as f64
        )
    } else {
        String::new()
    };
    format!("tnvs: frame {done}/{total} ({s:.1} s{left})")
}

/// A callback for `clip::run`: called with each frame index as it is written.
pub fn reporter(total: usize, quiet: bool) -> impl Fn(usize) + Sync {
    let show = !quiet && std::io::stderr().is_terminal();
    let start = Instant::now();
    // The widest line so far, so a shorter one overwrites it completely.
    let width = Mutex::new(0usize);
    move |k| {
        if show {
            let text = line(k + 1, total, start.elapsed());
            let mut w = width.lock().unwrap_or_else(|p| p.into_inner());
            let pad = w.saturating_sub(text.chars().count());
            *w = (*w).max(text.chars().count());
            crate::say_inline!("\r{text}{:pad$}", "");
            if k + 1 == total {
                crate::say!();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_estimate_follows_the_mean_frame_time() {
        assert_eq!(
            line(10, 40, Duration::from_secs(5)),
            "tnvs: frame 10/40 (5.0 s, about 15 s left)"
        );
        assert_eq!(
            line(40, 40, Duration::from_millis(20_250)),
            "tnvs: frame 40/40 (20.2 s)"
        );
    }
}
