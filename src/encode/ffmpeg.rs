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
//!
//! Its parts: one running ffmpeg (`process`: spawning, feeding, waiting, quoting its last
//! words) and the two sinks built on it, `Mp4Sink` (`mp4`) and `GifSink` (`gif`); what
//! both need to find and call ffmpeg is here.

mod gif;
mod mp4;
mod process;

pub(crate) use gif::GifSink;
pub(crate) use mp4::Mp4Sink;

use anyhow::{Context, Result};
use std::ffi::{OsStr, OsString};
use std::path::{Path, PathBuf};
use std::process::Stdio;

/// The ffmpeg executable that runs (`ffmpeg -version` succeeds), or `None`.
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) fn locate() -> Option<PathBuf> {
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
pub(crate) fn h264_encoder(ffmpeg: &Path) -> Result<&'static str> {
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
