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
pub(crate) const ACCEPTED: &str = "expected a .gif or .mp4 file, a sequence pattern such as frames/%03d.png \
     (8-bit sRGB) or frames/%03d.exr (linear), a .png or .exr file for one view, or - for standard output, with an output format (gif, mp4 or png)";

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
            _ => bail!("output format: expected gif, mp4 or png, got {s:?}"),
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
    #[cfg(any(test, feature = "internals"))]
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn parse(out: &str, format: Option<&str>) -> Result<OutputSpec> {
        let format = format.map(Format::parse).transpose()?;
        Self::parse_as(out, format)
    }

    /// [`OutputSpec::parse`] with the format already parsed: [`OutputSpec::from_name`], then
    /// [`OutputSpec::agrees_with`] the format, then [`OutputSpec::check_target`], in that
    /// order (a caller that names where each value came from runs the three itself).
    #[cfg(any(test, feature = "internals"))]
    pub(crate) fn parse_as(out: &str, format: Option<Format>) -> Result<OutputSpec> {
        let spec = Self::from_name(out, format)?;
        if let Some(f) = format {
            ensure!(
                spec.agrees_with(f),
                "output format {}: does not match the output {out} (a format is given for \
                 standard output, -; a file's comes from its extension)",
                f.name()
            );
        }
        spec.check_target()?;
        Ok(spec)
    }

    /// What `out` names: standard output in `format` for `-` (which needs one), else the file
    /// type its extension (and a `%d` placeholder) gives. Checks the name and that it is not a
    /// folder; not whether `format` agrees, nor the folder it is in.
    pub fn from_name(out: &str, format: Option<Format>) -> Result<OutputSpec> {
        if out == "-" {
            let Some(f) = format else {
                bail!("writing to standard output needs an output format (gif, mp4 or png)");
            };
            return Ok(OutputSpec::Stdout(f));
        }
        ensure!(!out.is_empty(), "the output is empty; {ACCEPTED}");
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
        Ok(match (ext.as_deref(), out.contains('%')) {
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
        })
    }

    /// Whether this output can be written in `format`: standard output in that format, or a
    /// file whose extension is that format's (a `.png` file or pattern for `png`).
    pub fn agrees_with(&self, format: Format) -> bool {
        matches!(
            (format, self),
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
        ) || *self == OutputSpec::Stdout(format)
    }

    /// Fails unless the output's folder exists (`OutputSpec::check_folder`) and a file output
    /// is no FIFO, device or dangling link: checked before any work.
    pub fn check_target(&self) -> Result<()> {
        self.check_folder()?;
        if let OutputSpec::Gif(p) | OutputSpec::Mp4(p) | OutputSpec::Still { path: p, .. } = self {
            crate::atomic::resolve_target(p)?;
        }
        Ok(())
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
                "{p}: one file holds one frame, but the clip has {frames}; expected one view (a single angle), or a frame pattern such as {}",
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
    pub(crate) fn check_folder(&self) -> Result<()> {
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
