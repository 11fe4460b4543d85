//! What `-o` (and `--format`) ask for: an [`OutputSpec`]. `OUT` is a `.gif` or `.mp4` file, a
//! frame sequence pattern (`frames/%03d.png` 8-bit sRGB, `frames/%03d.exr` linear), one
//! `.png`/`.exr` file for a clip of one view, or `-`
//! for standard output together with `--format gif|mp4|png` (PNG on standard output is a
//! stream of concatenated PNG files, as ffmpeg's `image2pipe` reads). Parsing validates
//! everything that can be checked before any work: the extension, the pattern's placeholder,
//! and that the output folder exists.

use anyhow::{bail, ensure, Result};
use std::fmt;
use std::path::{Path, PathBuf};

/// What is accepted, quoted by every parse error.
pub const ACCEPTED: &str = "expected a .gif or .mp4 file, a sequence pattern such as frames/%03d.png \
     (8-bit sRGB) or frames/%03d.exr (linear), a .png or .exr file for one view, or - with --format gif|mp4|png for standard output";

/// A format that can be streamed to standard output.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Gif,
    Mp4,
    Png,
}

impl Format {
    /// Parses a `--format` value.
    pub fn parse(s: &str) -> Result<Format> {
        match s.to_ascii_lowercase().as_str() {
            "gif" => Ok(Format::Gif),
            "mp4" => Ok(Format::Mp4),
            "png" => Ok(Format::Png),
            _ => bail!("--format: expected gif, mp4 or png, got {s:?}"),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Format::Gif => "gif",
            Format::Mp4 => "mp4",
            Format::Png => "png",
        }
    }
}

/// The file type of a frame sequence.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SequenceKind {
    /// 8-bit sRGB PNG per frame.
    Png,
    /// Linear 32-bit float OpenEXR per frame.
    Exr,
}

/// A parsed, checked output.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum OutputSpec {
    Gif(PathBuf),
    Mp4(PathBuf),
    /// `pattern` holds exactly one `%d` or `%0Nd` in its file name; frames are numbered from 0.
    Sequence {
        pattern: String,
        kind: SequenceKind,
    },
    /// One frame to one `.png` or `.exr` file (a clip of one view: `-o view.png --angles 5`);
    /// the job refuses it for several frames.
    Still {
        path: PathBuf,
        kind: SequenceKind,
    },
    Stdout(Format),
}

impl OutputSpec {
    /// Parses `-o OUT` and `--format`. `--format` is required with `-` and, with a file,
    /// must agree with its extension.
    pub fn parse(out: &str, format: Option<&str>) -> Result<OutputSpec> {
        let format = format.map(Format::parse).transpose()?;
        if out == "-" {
            let Some(f) = format else {
                bail!("-o -: writing to standard output needs --format gif, mp4 or png");
            };
            return Ok(OutputSpec::Stdout(f));
        }
        ensure!(!out.is_empty(), "-o: the output is empty; {ACCEPTED}");
        let path = Path::new(out);
        ensure!(
            !path.is_dir(),
            "{out}: is a folder; expected an output file, such as {}, or a frame pattern in it, such as {}",
            path.join("clip.gif").display(),
            path.join("%03d.png").display()
        );
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase());
        let spec = match (ext.as_deref(), out.contains('%')) {
            (Some(e @ ("png" | "exr")), true) => {
                crate::encode::pattern::Pattern::parse(out)?;
                let kind = if e == "png" {
                    SequenceKind::Png
                } else {
                    SequenceKind::Exr
                };
                OutputSpec::Sequence {
                    pattern: out.to_string(),
                    kind,
                }
            }
            (Some(e @ ("png" | "exr")), false) => OutputSpec::Still {
                path: path.to_path_buf(),
                kind: if e == "png" {
                    SequenceKind::Png
                } else {
                    SequenceKind::Exr
                },
            },
            (Some("gif"), _) => OutputSpec::Gif(path.to_path_buf()),
            (Some("mp4"), _) => OutputSpec::Mp4(path.to_path_buf()),
            (Some(e), _) => bail!("{out}: unknown output extension .{e}; {ACCEPTED}"),
            (None, _) => bail!("{out}: the output has no extension; {ACCEPTED}"),
        };
        if let Some(f) = format {
            let agrees = matches!(
                (f, &spec),
                (Format::Gif, OutputSpec::Gif(_))
                    | (Format::Mp4, OutputSpec::Mp4(_))
                    | (
                        Format::Png,
                        OutputSpec::Sequence {
                            kind: SequenceKind::Png,
                            ..
                        } | OutputSpec::Still {
                            kind: SequenceKind::Png,
                            ..
                        }
                    )
            );
            ensure!(
                agrees,
                "--format {}: does not match the output {out} (--format is for -o -)",
                f.name()
            );
        }
        spec.check_folder()?;
        // A FIFO, a device or a dangling link is refused before any work.
        if let OutputSpec::Gif(p) | OutputSpec::Mp4(p) | OutputSpec::Still { path: p, .. } = &spec {
            crate::atomic::resolve_target(p)?;
        }
        Ok(spec)
    }

    /// Fails unless the output can hold `frames` frames: a single `.png`/`.exr` file holds one.
    pub fn check_frames(&self, frames: usize) -> Result<()> {
        if let OutputSpec::Still { path, .. } = self {
            let p = path.display().to_string();
            let pattern = path.with_file_name(format!(
                "{}_%03d.{}",
                path.file_stem()
                    .map(|s| s.to_string_lossy())
                    .unwrap_or_default(),
                path.extension()
                    .map(|s| s.to_string_lossy())
                    .unwrap_or_default()
            ));
            ensure!(
                frames == 1,
                "{p}: one file holds one frame, but the clip has {frames}; expected one view (such as --angles 5), or a frame pattern such as {}",
                pattern.display()
            );
        }
        Ok(())
    }

    /// The file or pattern written, for messages ("standard output" for `-`).
    pub fn target(&self) -> String {
        match self {
            OutputSpec::Gif(p) | OutputSpec::Mp4(p) | OutputSpec::Still { path: p, .. } => {
                p.display().to_string()
            }
            OutputSpec::Sequence { pattern, .. } => pattern.clone(),
            OutputSpec::Stdout(_) => "standard output".to_string(),
        }
    }

    /// Fails naming the folder when the output's folder does not exist.
    pub fn check_folder(&self) -> Result<()> {
        let path = match self {
            OutputSpec::Gif(p) | OutputSpec::Mp4(p) | OutputSpec::Still { path: p, .. } => {
                p.as_path()
            }
            OutputSpec::Sequence { pattern, .. } => Path::new(pattern),
            OutputSpec::Stdout(_) => return Ok(()),
        };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            ensure!(
                dir.is_dir(),
                "{}: output folder {} does not exist (tnvs does not create folders)",
                path.display(),
                dir.display()
            );
        }
        Ok(())
    }
}

impl fmt::Display for OutputSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.target())
    }
}
