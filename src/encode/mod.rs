//! Writing results. Single frames ([`still`]: linear EXR, tone-mapped 8-bit PNG) and clips
//! ([`clip`]: GIF, MP4, PNG/EXR sequences, or a stream on standard output, chosen by an
//! [`OutputSpec`] parsed from `-o`/`--format` in [`spec`]). Every file is written atomically
//! (`crate::atomic`): under a temporary name beside the target, renamed on success, deleted on
//! failure or interrupt ([`interrupt`]). Clip encoders: ffmpeg ([`ffmpeg`]) when it is on
//! PATH, else pure Rust ([`gif`], `sequence`); frames that must be seen twice are spooled
//! to disk (`spool`) so memory does not grow with the clip's length. A file ffmpeg wrote is
//! checked whole (`verify`) before it is renamed, since ffmpeg's exit status does not say.

pub mod clip;
pub mod ffmpeg;
pub mod frame;
pub mod gif;
pub mod interrupt;
pub mod output;
pub mod pattern;
pub mod quantize;
pub(crate) mod sequence;
pub mod spec;
pub(crate) mod spool;
pub mod still;
pub(crate) mod verify;

pub use clip::{open_sink, open_sink_with, open_stream_sink, Encoders};
pub use frame::{ClipFrame, FrameSink};
pub use output::is_stdout_closed;
pub use spec::{Format, OutputSpec, SequenceKind};
