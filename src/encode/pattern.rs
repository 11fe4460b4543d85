//! Frame-sequence patterns: a printf-style file name with exactly one `%d` or `%0Nd`
//! (`frames/%03d.png` → `frames/000.png`, `frames/001.png`, …; numbered from 0, `%%` is a
//! literal `%`). Parsed here, with no other dependency, for both the output spec (which checks
//! `-o` before any work) and the sequence writer.

use anyhow::{ensure, Context, Result};
use std::path::{Path, PathBuf};

/// A parsed sequence pattern.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Pattern {
    dir: PathBuf,
    prefix: String,
    suffix: String,
    /// Zero-padded width (`%03d` → 3; `%d` → 0).
    width: usize,
}

impl Pattern {
    pub fn parse(pattern: &str) -> Result<Pattern> {
        let path = Path::new(pattern);
        let name = path.file_name().and_then(|n| n.to_str()).with_context(|| {
            format!("{pattern}: expected a file name pattern such as frames/%03d.png")
        })?;
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        ensure!(!dir.to_string_lossy().contains('%'), "{pattern}: the frame number must be in the file name, not in a folder name (e.g. frames/%03d.png)");
        let (mut prefix, mut suffix, mut width, mut found) =
            (String::new(), String::new(), 0, false);
        let mut chars = name.chars().peekable();
        while let Some(c) = chars.next() {
            let out = if found { &mut suffix } else { &mut prefix };
            if c != '%' {
                out.push(c);
                continue;
            }
            if chars.peek() == Some(&'%') {
                chars.next();
                out.push('%');
                continue;
            }
            let mut digits = String::new();
            while let Some(d) = chars.peek().copied().filter(char::is_ascii_digit) {
                digits.push(d);
                chars.next();
            }
            let ok = chars.next() == Some('d')
                && (digits.is_empty() || (digits.starts_with('0') && digits.len() <= 3));
            ensure!(ok, "{pattern}: expected a frame-number placeholder %d or %0Nd (such as %03d); use %% for a literal %");
            ensure!(
                !found,
                "{pattern}: has more than one frame-number placeholder; expected exactly one"
            );
            width = if digits.is_empty() {
                0
            } else {
                digits.parse().unwrap_or(0)
            };
            found = true;
        }
        ensure!(
            found,
            "{pattern}: expected a frame-number placeholder %d or %0Nd (such as %03d)"
        );
        Ok(Pattern {
            dir,
            prefix,
            suffix,
            width,
        })
    }

    /// The file name of frame `index`.
    pub fn path(&self, index: usize) -> PathBuf {
        self.dir.join(format!(
            "{}{:0w$}{}",
            self.prefix,
            index,
            self.suffix,
            w = self.width
        ))
    }

    /// Whether a file name is one this pattern produces.
    pub(crate) fn matches(&self, name: &str) -> bool {
        let Some(mid) = name
            .strip_prefix(&self.prefix)
            .and_then(|r| r.strip_suffix(&self.suffix))
        else {
            return false;
        };
        !mid.is_empty() && mid.len() >= self.width && mid.bytes().all(|b| b.is_ascii_digit())
    }

    /// The first existing file in the pattern's folder that the pattern could produce.
    pub(crate) fn first_existing(&self) -> Result<Option<PathBuf>> {
        let dir = if self.dir.as_os_str().is_empty() {
            Path::new(".")
        } else {
            self.dir.as_path()
        };
        let mut found: Vec<PathBuf> = Vec::new();
        for entry in std::fs::read_dir(dir)
            .with_context(|| format!("{}: cannot list the output folder", dir.display()))?
        {
            let entry = entry
                .with_context(|| format!("{}: cannot list the output folder", dir.display()))?;
            if entry.file_name().to_str().is_some_and(|n| self.matches(n)) {
                found.push(self.dir.join(entry.file_name()));
            }
        }
        found.sort();
        Ok(found.into_iter().next())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn patterns_name_frames() {
        let p = Pattern::parse("frames/f_%03d.png").unwrap();
        assert_eq!(p.path(7), Path::new("frames/f_007.png"));
        assert_eq!(p.path(1234), Path::new("frames/f_1234.png"));
        assert!(p.matches("f_000.png") && p.matches("f_1234.png"));
        assert!(!p.matches("f_01.png") && !p.matches("f_abc.png") && !p.matches("g_000.png"));
        let q = Pattern::parse("100%%_%d.exr").unwrap();
        assert_eq!(q.path(3), Path::new("100%_3.exr"));
    }

    #[test]
    fn bad_patterns_say_what_is_expected() {
        for bad in [
            "a_%s.png",
            "%d_%d.png",
            "%3d.png",
            "x%/%03d.png",
            "plain.png",
        ] {
            let e = Pattern::parse(bad).unwrap_err();
            assert!(format!("{e:#}").contains(bad), "{bad}: {e:#}");
        }
    }
}
