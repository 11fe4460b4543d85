//! Failures injected on purpose, so that the error path of every stage can be tested from
//! outside the process (`cli/tests/reliability.rs`): a run whose environment has
//! `TNVS_FAULT=STAGE@FRAME` fails in `STAGE` when that stage reaches frame `FRAME` (0-based),
//! exactly as a real error there would (same `Result` path, same cleanup). Without the
//! variable nothing changes; it is read once per process.
//!
//! Stages: `decode` (reading the photo; before any frame), `s1` (the one S1 call, frame 0;
//! the layered S1 and the revolution model's one trace too; both refuse a later frame),
//! `s2` (the per-angle stage at frame k, whether or not it calls a network for it), `render`,
//! `encode` (the encoder given frame k) and `write` (the encoder's bytes for frame k hitting the
//! disk or the pipe: an `ENOSPC` error, as from a full disk). `write@finish` is the last write
//! of every sink, after its last frame: the final flush and sync of a file (or the flush of a
//! stream) fail with `ENOSPC`, and a file that ffmpeg wrote is cut short as ffmpeg 5.1 leaves
//! it when its trailer does not fit, exiting 0 all the same (issue "Reliability, second
//! round", item 1), so that the check of the finished file is what must catch it.

use anyhow::{bail, Result};
use std::sync::OnceLock;

/// The environment variable that arms a fault.
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) const VAR: &str = "TNVS_FAULT";

/// Where a fault can be injected.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    Decode,
    S1,
    S2,
    Render,
    Encode,
    Write,
}

impl Stage {
    const ALL: [(Stage, &'static str); 6] = [
        (Stage::Decode, "decode"),
        (Stage::S1, "s1"),
        (Stage::S2, "s2"),
        (Stage::Render, "render"),
        (Stage::Encode, "encode"),
        (Stage::Write, "write"),
    ];

    pub(crate) fn name(self) -> &'static str {
        Self::ALL
            .iter()
            .find(|(s, _)| *s == self)
            .map_or("?", |(_, n)| n)
    }
}

/// The frame number of `write@finish`: after every frame.
pub(crate) const FINISH: usize = usize::MAX;

/// An armed fault: `stage` fails at `frame` ([`FINISH`]: at the sink's last write).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Fault {
    pub stage: Stage,
    pub frame: usize,
}

impl Fault {
    /// Parses `STAGE@FRAME` (or `STAGE`, frame 0).
    pub(crate) fn parse(s: &str) -> Result<Fault> {
        let (name, frame) = s.split_once('@').unwrap_or((s, "0"));
        let stage = Stage::ALL
            .iter()
            .find(|(_, n)| *n == name.trim())
            .map(|(s, _)| *s);
        if frame.trim() == "finish" {
            return match stage {
                Some(Stage::Write) => Ok(Fault { stage: Stage::Write, frame: FINISH }),
                _ => bail!("{VAR}: only write has a finish (write@finish, the last write after every frame); got {s:?}"),
            };
        }
        match (stage, frame.trim().parse::<usize>()) {
            // A stage that runs once has no frame past the first: such a fault would never
            // fire and the run it was meant to break would pass (issue "Reliability, second
            // round", item 7).
            (Some(stage @ (Stage::Decode | Stage::S1)), Ok(frame)) if frame > 0 => {
                bail!("{VAR}: {} runs once, at frame 0; expected {}@0, got {s:?}", stage.name(), stage.name())
            }
            (Some(stage), Ok(frame)) => Ok(Fault { stage, frame }),
            _ => bail!("{VAR}: expected STAGE@FRAME with STAGE one of decode, s1, s2, render, encode, write, or write@finish; got {s:?}"),
        }
    }
}

fn armed() -> Option<Fault> {
    static ARMED: OnceLock<Option<Fault>> = OnceLock::new();
    *ARMED.get_or_init(|| {
        let v = std::env::var(VAR).ok()?;
        // A malformed value is a mistake in a test, not something to run past silently.
        Some(Fault::parse(&v).unwrap_or_else(|e| panic!("{e:#}")))
    })
}

/// Fails with an "injected failure" error when the armed fault is `stage` at `frame`.
pub fn check(stage: Stage, frame: usize) -> Result<()> {
    match armed() {
        Some(f) if f.stage == stage && f.frame == frame => bail!(
            "injected failure ({VAR}): {} at frame {frame}",
            stage.name()
        ),
        _ => Ok(()),
    }
}

/// For a writer about to write frame `frame`'s bytes: the I/O error a full disk gives when
/// the armed fault is `write` at that frame.
pub(crate) fn check_write(frame: usize) -> std::io::Result<()> {
    match armed() {
        Some(f) if f.stage == Stage::Write && f.frame == frame => {
            Err(std::io::Error::from_raw_os_error(libc::ENOSPC))
        }
        _ => Ok(()),
    }
}

/// Whether `write@finish` is armed: a sink whose last write is ffmpeg's simulates it by
/// cutting ffmpeg's file short ([`crate::atomic::TempFile::persist_verified`]).
pub(crate) fn finish_armed() -> bool {
    armed()
        == Some(Fault {
            stage: Stage::Write,
            frame: FINISH,
        })
}

/// For a sink's last write (the final flush and sync): the I/O error a full disk gives when
/// `write@finish` is armed.
pub(crate) fn check_finish() -> std::io::Result<()> {
    if finish_armed() {
        return Err(std::io::Error::from_raw_os_error(libc::ENOSPC));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn faults_parse_and_bad_ones_are_refused() {
        assert_eq!(
            Fault::parse("render@5").unwrap(),
            Fault {
                stage: Stage::Render,
                frame: 5
            }
        );
        assert_eq!(
            Fault::parse("s1").unwrap(),
            Fault {
                stage: Stage::S1,
                frame: 0
            }
        );
        assert_eq!(
            Fault::parse("write@finish").unwrap(),
            Fault {
                stage: Stage::Write,
                frame: FINISH
            }
        );
        for bad in [
            "",
            "paint@1",
            "render@x",
            "render@-1",
            "decode@9",
            "s1@1",
            "render@finish",
            "finish",
        ] {
            assert!(Fault::parse(bad).is_err(), "{bad:?} was accepted");
        }
        for (s, n) in Stage::ALL {
            assert_eq!(s.name(), n);
        }
    }
}
