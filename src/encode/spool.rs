//! A spool: the clip's frames as raw 8-bit sRGB (3 bytes a pixel), appended to a temporary
//! file while they arrive and read back once all are in. A GIF with one palette for the whole
//! clip can be written only after every frame has been seen, and the spool keeps that second
//! pass off the heap, so memory does not grow with the number of frames. The file is deleted
//! when the spool is dropped.

use crate::atomic::TempFile;
use anyhow::{ensure, Context, Result};
use std::fs::File;
use std::io::{BufReader, BufWriter, Read, Write};
use std::path::Path;

pub(crate) struct Spool {
    temp: TempFile,
    writer: Option<BufWriter<File>>,
    frame_bytes: usize,
    frames: usize,
}

impl Spool {
    /// An empty spool of frames `frame_bytes` long, in the file `temp`.
    pub(crate) fn create(temp: TempFile, frame_bytes: usize) -> Result<Spool> {
        let file = File::create(temp.path()).with_context(|| {
            format!(
                "{}: cannot create the temporary frame spool",
                temp.path().display()
            )
        })?;
        Ok(Spool {
            temp,
            writer: Some(BufWriter::with_capacity(1 << 20, file)),
            frame_bytes,
            frames: 0,
        })
    }

    pub(crate) fn path(&self) -> &Path {
        self.temp.path()
    }

    pub(crate) fn frames(&self) -> usize {
        self.frames
    }

    /// Appends one frame.
    pub(crate) fn push(&mut self, rgb8: &[u8]) -> Result<()> {
        ensure!(
            rgb8.len() == self.frame_bytes,
            "internal: spool frame of {} bytes, expected {}",
            rgb8.len(),
            self.frame_bytes
        );
        let w = self
            .writer
            .as_mut()
            .context("internal: spool already closed for writing")?;
        crate::fault::check_write(self.frames)
            .and_then(|()| w.write_all(rgb8))
            .with_context(|| {
                format!(
                    "{}: cannot write the temporary frame spool",
                    self.temp.path().display()
                )
            })?;
        self.frames += 1;
        Ok(())
    }

    /// Flushes and closes the writing side; the file stays until the spool is dropped.
    pub(crate) fn close(&mut self) -> Result<()> {
        if let Some(w) = self.writer.take() {
            w.into_inner()
                .map_err(|e| e.into_error())
                .with_context(|| {
                    format!(
                        "{}: cannot write the temporary frame spool",
                        self.temp.path().display()
                    )
                })?;
        }
        Ok(())
    }

    /// Closes the spool for writing and calls `each` on every frame in order.
    pub(crate) fn for_each(&mut self, mut each: impl FnMut(&[u8]) -> Result<()>) -> Result<()> {
        self.close()?;
        let file = File::open(self.temp.path()).with_context(|| {
            format!(
                "{}: cannot reopen the temporary frame spool",
                self.temp.path().display()
            )
        })?;
        let mut r = BufReader::with_capacity(1 << 20, file);
        let mut buf = vec![0u8; self.frame_bytes];
        for _ in 0..self.frames {
            r.read_exact(&mut buf).with_context(|| {
                format!(
                    "{}: the temporary frame spool is short",
                    self.temp.path().display()
                )
            })?;
            each(&buf)?;
        }
        Ok(())
    }
}
