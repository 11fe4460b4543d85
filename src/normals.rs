//! Normal maps and their file format, used everywhere in the project (docs/design.md "Normals").
//!
//! `N1`: unit normal at the first surface the camera ray hits, facing the camera
//! (`N1·d < 0`). `N2`: unit normal where the refracted ray leaves, facing against the ray
//! inside (`N2·d_inside < 0`, the inward normal of the exit surface). Both are in the camera
//! space of the view they belong to; background pixels are (0, 0, 0). `mask` is coverage in
//! [0, 1].
//!
//! File: one OpenEXR with 32-bit float channels `N1.X N1.Y N1.Z N2.X N2.Y N2.Z mask.Y`
//! (row 0 at the top); other layers may follow (the synthesizer adds `R G B`, `twobounce.*`,
//! `tir.Y`), and readers ignore what they do not need.

use crate::atomic::write_atomically;
use crate::exrio::{self, Planes};
use anyhow::{ensure, Context, Result};
use glam::Vec3;
use std::path::Path;

/// The channels every normal-map file has, in this order.
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) const CHANNELS: [&str; 7] = ["N1.X", "N1.Y", "N1.Z", "N2.X", "N2.Y", "N2.Z", "mask.Y"];

/// Two normal maps and a coverage mask as planes (structure of arrays, row-major).
#[derive(Debug, Clone, PartialEq)]
pub struct NormalMaps {
    pub width: usize,
    pub height: usize,
    pub n1: [Vec<f32>; 3],
    pub n2: [Vec<f32>; 3],
    pub mask: Vec<f32>,
}

impl NormalMaps {
    /// All background: zero normals, zero coverage.
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn background(width: usize, height: usize) -> Self {
        let z = vec![0.0; width * height];
        NormalMaps {
            width,
            height,
            n1: [z.clone(), z.clone(), z.clone()],
            n2: [z.clone(), z.clone(), z.clone()],
            mask: z,
        }
    }

    /// Sets pixel (i, j).
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn set(&mut self, i: usize, j: usize, n1: Vec3, n2: Vec3, coverage: f32) {
        let k = j * self.width + i;
        for c in 0..3 {
            self.n1[c][k] = n1[c];
            self.n2[c][k] = n2[c];
        }
        self.mask[k] = coverage;
    }

    #[cfg(any(test, feature = "internals"))]
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn n1_at(&self, k: usize) -> Vec3 {
        Vec3::new(self.n1[0][k], self.n1[1][k], self.n1[2][k])
    }

    #[cfg(any(test, feature = "internals"))]
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn n2_at(&self, k: usize) -> Vec3 {
        Vec3::new(self.n2[0][k], self.n2[1][k], self.n2[2][k])
    }

    /// The seven planes in [`CHANNELS`] order.
    pub(crate) fn planes(&self) -> [&[f32]; 7] {
        [
            &self.n1[0],
            &self.n1[1],
            &self.n1[2],
            &self.n2[0],
            &self.n2[1],
            &self.n2[2],
            &self.mask,
        ]
    }

    /// Reads a normal-map file; returns the maps and the file's other planes.
    pub fn read_exr(path: &Path) -> crate::Result<(NormalMaps, Planes)> {
        let mut p = exrio::read(path)?;
        let mut v = p.take_all(
            &CHANNELS,
            path,
            "a tnvs normal-map EXR with channels N1.X N1.Y N1.Z N2.X N2.Y N2.Z mask.Y",
        )?;
        let mask = v.pop().unwrap();
        let n2 = [v.remove(3), v.remove(3), v.remove(3)];
        let n1 = [v.remove(0), v.remove(0), v.remove(0)];
        Ok((
            NormalMaps {
                width: p.width,
                height: p.height,
                n1,
                n2,
                mask,
            },
            p,
        ))
    }

    /// Writes the maps plus `extra` planes (same size) atomically to `path`.
    pub fn write_exr(&self, path: &Path, extra: &[(&str, &[f32])]) -> Result<()> {
        let mut ch: Vec<(&str, &[f32])> = CHANNELS.iter().copied().zip(self.planes()).collect();
        for (name, data) in extra {
            ensure!(
                data.len() == self.width * self.height,
                "layer {name}: size does not match the normal maps"
            );
            ch.push((name, data));
        }
        write_atomically(path, |tmp| exrio::write(tmp, self.width, self.height, &ch))
            .with_context(|| format!("writing normal maps {}", path.display()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_through_a_file_with_extra_layers() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("n.exr");
        let mut m = NormalMaps::background(3, 2);
        m.set(
            1,
            1,
            Vec3::new(0.0, 0.6, 0.8),
            Vec3::new(0.0, -0.6, 0.8),
            0.5,
        );
        m.write_exr(&path, &[("tir.Y", &[0.0, 0.0, 0.0, 0.0, 1.0, 0.0])])
            .unwrap();
        let (back, rest) = NormalMaps::read_exr(&path).unwrap();
        assert_eq!(back, m);
        assert_eq!(rest.get("tir.Y").unwrap()[4], 1.0);
    }

    #[test]
    fn a_missing_layer_is_named_with_what_was_expected() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("rgb.exr");
        exrio::write(&path, 2, 2, &[("R", &[0.0; 4]), ("N1.X", &[0.0; 4])]).unwrap();
        let e = format!("{:#}", NormalMaps::read_exr(&path).unwrap_err());
        assert!(
            e.contains("rgb.exr") && e.contains("missing channel(s) N1.Y") && e.contains("mask.Y"),
            "{e}"
        );
    }
}
