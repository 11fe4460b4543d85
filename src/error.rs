//! The library's failures as a type ([`Error`]), and how an error reaches the user
//! ([`chain_text`]).
//!
//! A caller that needs to act on a failure matches a variant: a value out of its range
//! ([`Error::Invalid`], naming the [`Quantity`], so the CLI can name the flag it came from),
//! a file that could not be opened, read or written ([`Error::Io`], with its path), a file that
//! is not what it should be ([`Error::Decode`]), a network that breaks the model I/O contract
//! ([`Error::ModelContract`]), or standard output closed by its reader
//! ([`Error::StdoutClosed`], which `tnvs` turns into a quiet exit). Messages say what was
//! expected and what came, and never name a command-line flag: the library has none.
//!
//! Much of the library's inner work still returns `anyhow::Error` with context (a failure deep
//! in a trace or a network run is reported, not matched on); an [`Error`] travels through it
//! unchanged, and `Error::find` takes it back out of such a chain.

use std::fmt;
use std::io;
use std::path::PathBuf;

/// A validated quantity, named in [`Error::Invalid`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Quantity {
    /// A refractive index ([`crate::quantity::Ior`]).
    Ior,
    /// A linear exposure factor ([`crate::quantity::Exposure`]).
    Exposure,
    /// A horizontal field of view ([`crate::quantity::FieldOfView`]).
    FieldOfView,
    /// Samples per pixel of a traced frame ([`crate::quantity::SamplesPerPixel`]).
    SamplesPerPixel,
    /// The camera's elevation above the object's centre ([`crate::camera::Elevation`]).
    Elevation,
    /// A view angle on the orbit, degrees ([`crate::Camera::orbit`]).
    ViewAngle,
    /// An image's width and height in pixels.
    ImageSize,
    /// A camera's pose: where it looks from, at and which way is up (`crate::Camera::look_at`).
    CameraPose,
}

/// What a file operation was doing when it failed ([`Error::Io`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IoAction {
    Open,
    Read,
    Write,
}

impl IoAction {
    fn verb(self) -> &'static str {
        match self {
            IoAction::Open => "open",
            IoAction::Read => "read",
            IoAction::Write => "write",
        }
    }
}

/// A failure of the library that a caller may act on.
#[derive(Debug)]
#[non_exhaustive]
pub enum Error {
    /// `got` is not a valid `what`; `expected` says what would be, in words
    /// (`"a refractive index in [1, 5] (glass ≈ 1.5)"`).
    Invalid {
        what: Quantity,
        expected: String,
        got: String,
    },
    /// The file at `path` could not be opened, read or written.
    Io {
        path: PathBuf,
        action: IoAction,
        source: io::Error,
    },
    /// `name` (a file's path, or "standard input") is not what it should be: `detail` says
    /// what was expected and what it holds; `source`, the decoder's own error where one spoke.
    Decode {
        name: String,
        detail: String,
        source: Option<Box<dyn std::error::Error + Send + Sync>>,
    },
    /// The network `model` (a file name, or the embedded graph's) does not keep the model I/O
    /// contract (`docs/design.md`, "Model I/O").
    ModelContract { model: String, detail: String },
    /// The reader of standard output closed it before the output was complete.
    StdoutClosed,
}

/// A result whose failure is an [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// An [`Error::Invalid`].
    pub(crate) fn invalid(
        what: Quantity,
        expected: impl Into<String>,
        got: impl fmt::Display,
    ) -> Error {
        Error::Invalid {
            what,
            expected: expected.into(),
            got: got.to_string(),
        }
    }

    /// An [`Error::Io`] on `path`.
    pub(crate) fn io(path: impl Into<PathBuf>, action: IoAction, source: io::Error) -> Error {
        Error::Io {
            path: path.into(),
            action,
            source,
        }
    }

    /// An [`Error::Decode`] of `name`, with no decoder error beneath.
    pub(crate) fn decode(name: impl fmt::Display, detail: impl Into<String>) -> Error {
        Error::Decode {
            name: name.to_string(),
            detail: detail.into(),
            source: None,
        }
    }

    /// An [`Error::Decode`] of `name` caused by the decoder's error `source`.
    pub(crate) fn decode_because(
        name: impl fmt::Display,
        detail: impl Into<String>,
        source: impl Into<Box<dyn std::error::Error + Send + Sync>>,
    ) -> Error {
        Error::Decode {
            name: name.to_string(),
            detail: detail.into(),
            source: Some(source.into()),
        }
    }

    /// An [`Error::ModelContract`]: the graph `model` (its file name) breaks the I/O contract.
    pub(crate) fn contract(model: impl fmt::Display, detail: impl Into<String>) -> Error {
        Error::ModelContract {
            model: model.to_string(),
            detail: detail.into(),
        }
    }

    /// The first [`Error`] in an `anyhow` chain (the library's inner work wraps them in
    /// context), if there is one.
    pub(crate) fn find(e: &anyhow::Error) -> Option<&Error> {
        e.chain().find_map(|c| c.downcast_ref::<Error>())
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Invalid { expected, got, .. } => write!(f, "expected {expected}, got {got}"),
            Error::Io { path, action, .. } => {
                write!(f, "{}: cannot {}", path.display(), action.verb())
            }
            Error::Decode { name, detail, .. } => write!(f, "{name}: {detail}"),
            Error::ModelContract { model, detail } => write!(f, "{model}: {detail}"),
            Error::StdoutClosed => {
                f.write_str("standard output was closed by its reader before the clip was complete")
            }
        }
    }
}

impl std::error::Error for Error {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Error::Io { source, .. } => Some(source),
            Error::Decode {
                source: Some(s), ..
            } => Some(s.as_ref()),
            _ => None,
        }
    }
}

/// The error's causes, each once, joined by `": "`, outermost first, as anyhow's `{:#}` does.
/// Decoders wrap an I/O error in their own error type whose text *is* the I/O error's, and
/// anyhow then prints both (`… No space left on device (os error 28): No space left on device
/// (os error 28)`); a cause whose text the previous message already ends with is dropped.
pub fn chain_text(e: &anyhow::Error) -> String {
    let mut out = String::new();
    let mut last = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if !last.is_empty() && last.ends_with(&text) {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(&text);
        last = text;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cause_repeated_by_its_wrapper_is_printed_once() {
        let io = std::io::Error::from_raw_os_error(libc::ENOSPC);
        let wrapped = image::ImageError::IoError(io);
        let e = anyhow::Error::new(wrapped).context("writing out.png");
        let text = chain_text(&e);
        assert_eq!(text.matches("os error 28").count(), 1, "{text}");
        assert!(text.starts_with("writing out.png: "), "{text}");
        // Distinct causes are all kept, in order.
        let e = anyhow::anyhow!("inner").context("middle").context("outer");
        assert_eq!(chain_text(&e), "outer: middle: inner");
    }

    #[test]
    fn an_error_is_found_under_context_and_prints_its_cause() {
        let source = io::Error::from(io::ErrorKind::NotFound);
        let e =
            anyhow::Error::new(Error::io("a/b.png", IoAction::Open, source)).context("the photo");
        match Error::find(&e) {
            Some(Error::Io { path, .. }) => assert_eq!(path, &PathBuf::from("a/b.png")),
            other => panic!("{other:?}"),
        }
        assert!(chain_text(&e).starts_with("the photo: a/b.png: cannot open: "));
        let e = anyhow::Error::new(Error::invalid(Quantity::Ior, "a refractive index", 7));
        assert_eq!(chain_text(&e), "expected a refractive index, got 7");
        assert!(Error::find(&anyhow::anyhow!("plain")).is_none());
    }
}
