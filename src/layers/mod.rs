//! The layered scene model (issue "Layered scene model"): every interface the straight
//! camera ray of each pixel crosses, with its distance and normal, in the source camera's
//! pixel grid. A new view is the same geometry seen from elsewhere: [`mesh`] turns the layers
//! into a closed triangle mesh that the synthesizer's path tracer renders in any view and any
//! environment, with as many bounces as each path needs.
//!
//! **The layer file** (a project convention beside the normal-map file): one OpenEXR in the
//! source camera's pixel grid (orbit angle 0°, docs/design.md "Camera") with 32-bit float channels
//!
//! - `mask.Y`: coverage in [0, 1];
//! - for k = 1…K: `Lk.Z`, the distance from the eye along the pixel-centre ray to the k-th
//!   interface the straight ray crosses (world units: the object inside the unit sphere, the
//!   eye at distance 3), `0` where the ray crosses fewer than k; `Lk.NX Lk.NY Lk.NZ`, the
//!   outward unit surface normal there, in the source view's camera space (`0` where absent).
//!
//! K is as the scene needs; odd layers enter the object, even ones leave it. A file is
//! recognised by its `L1.Z` channel. [`Layers::read_exr`] checks it once: missing channels
//! are listed, non-finite or negative depths, a layer present after a missing one, depths that
//! do not increase along the ray and zero or non-finite normals are errors naming the first
//! pixel; a pixel with an odd count (a closed object is crossed an even number of times; a
//! grazing ray can touch a surface once) is *repaired* by dropping its last layer, counted in
//! [`Repairs`] so the caller can say so.

pub mod mesh;
pub mod peel;
pub mod predicted;
pub mod prior;

use crate::atomic::write_atomically;
use crate::exrio;
use anyhow::{bail, ensure, Context, Result};
use glam::Vec3;
use std::path::Path;

/// The most layers a file may hold.
pub(crate) const MAX_LAYERS: usize = 32;

/// The interfaces along every pixel's straight ray, row-major planes.
#[derive(Debug, Clone, PartialEq)]
pub struct Layers {
    pub width: usize,
    pub height: usize,
    /// Coverage in [0, 1].
    pub mask: Vec<f32>,
    /// `depth[k][p]`: distance to the (k+1)-th interface of pixel p, 0 where absent.
    pub depth: Vec<Vec<f32>>,
    /// `normal[k][p]`: its outward unit normal in camera space, zero where absent.
    pub normal: Vec<Vec<Vec3>>,
}

/// What [`Layers::read_exr`] repaired.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Repairs {
    /// Pixels with an odd number of layers, whose last layer was dropped.
    pub odd_pixels: usize,
}

impl Repairs {
    /// The one-line warning to print, or `None` when nothing was repaired.
    pub fn warning(&self, what: &str) -> Option<String> {
        (self.odd_pixels > 0)
            .then(|| format!("warning: {what}: {} pixel(s) crossed an odd number of interfaces; their last layer was dropped", self.odd_pixels))
    }
}

/// Channel names of layer `k` (1-based): Z, NX, NY, NZ.
pub(crate) fn channels(k: usize) -> [String; 4] {
    [
        format!("L{k}.Z"),
        format!("L{k}.NX"),
        format!("L{k}.NY"),
        format!("L{k}.NZ"),
    ]
}

/// Whether an EXR with these channel names is a layer file.
pub fn is_layer_file(names: impl IntoIterator<Item = impl AsRef<str>>) -> bool {
    names.into_iter().any(|n| n.as_ref() == "L1.Z")
}

impl Layers {
    /// No layers: `k` empty planes of `width × height`.
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn empty(width: usize, height: usize, k: usize) -> Layers {
        let n = width * height;
        Layers {
            width,
            height,
            mask: vec![0.0; n],
            depth: vec![vec![0.0; n]; k],
            normal: vec![vec![Vec3::ZERO; n]; k],
        }
    }

    /// How many layers pixel `p` has.
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn count(&self, p: usize) -> usize {
        self.depth.iter().take_while(|d| d[p] > 0.0).count()
    }

    /// Checks the invariants of the module doc, repairing odd counts; `what` names the
    /// source in errors.
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn validate(&mut self, what: &str) -> Result<Repairs> {
        let n = self.width * self.height;
        let mut repairs = Repairs::default();
        for p in 0..n {
            let (x, y) = (p % self.width, p / self.width);
            ensure!(
                self.mask[p].is_finite(),
                "{what}: mask.Y at pixel ({x}, {y}) is {}; expected coverage in [0, 1]",
                self.mask[p]
            );
            let mut count = 0;
            let mut last = 0.0f32;
            for k in 0..self.depth.len() {
                let z = self.depth[k][p];
                ensure!(
                    z.is_finite() && z >= 0.0,
                    "{what}: L{}.Z at pixel ({x}, {y}) is {z}; expected a distance ≥ 0 (0 where the ray crosses fewer interfaces)",
                    k + 1
                );
                if z == 0.0 {
                    continue;
                }
                ensure!(count == k, "{what}: pixel ({x}, {y}) has L{}.Z but no L{}.Z; expected the layers in order, without gaps", k + 1, count + 1);
                ensure!(z > last, "{what}: at pixel ({x}, {y}) L{}.Z = {z} is not beyond L{}.Z = {last}; expected depths increasing along the ray", k + 1, k);
                let nrm = self.normal[k][p];
                ensure!(
                    nrm.is_finite() && nrm.length_squared() > 1e-12,
                    "{what}: L{} normal at pixel ({x}, {y}) is {nrm}; expected a unit vector where the layer exists",
                    k + 1
                );
                self.normal[k][p] = nrm.normalize();
                count += 1;
                last = z;
            }
            if count % 2 == 1 {
                self.depth[count - 1][p] = 0.0;
                self.normal[count - 1][p] = Vec3::ZERO;
                repairs.odd_pixels += 1;
            }
        }
        Ok(repairs)
    }

    /// Reads and validates a layer file.
    pub fn read_exr(path: &Path) -> Result<(Layers, Repairs)> {
        let mut planes = exrio::read(path)?;
        let what = path.display().to_string();
        let mut k_max = 0;
        for name in planes.planes.keys() {
            if let Some(k) = name
                .strip_prefix('L')
                .and_then(|r| r.split_once('.'))
                .and_then(|(k, _)| k.parse::<usize>().ok())
            {
                k_max = k_max.max(k);
            }
        }
        ensure!(k_max >= 1, "{what}: no layer channels; expected a tnvs layer file (mask.Y, L1.Z L1.NX L1.NY L1.NZ, …)");
        ensure!(
            k_max <= MAX_LAYERS,
            "{what}: layer L{k_max}; expected at most {MAX_LAYERS} layers"
        );
        let mut names = vec!["mask.Y".to_string()];
        for k in 1..=k_max {
            names.extend(channels(k));
        }
        let refs: Vec<&str> = names.iter().map(String::as_str).collect();
        let mut v = planes.take_all(
            &refs,
            path,
            "a tnvs layer file: mask.Y and for each k up to the last layer Lk.Z Lk.NX Lk.NY Lk.NZ",
        )?;
        let (width, height) = (planes.width, planes.height);
        let mask = v.remove(0);
        let mut layers = Layers::empty(width, height, k_max);
        layers.mask = mask;
        for k in 0..k_max {
            let [z, nx, ny, nz]: [Vec<f32>; 4] = v
                .drain(..4)
                .collect::<Vec<_>>()
                .try_into()
                .map_err(|_| anyhow::anyhow!("internal: layer planes"))?;
            layers.depth[k] = z;
            layers.normal[k] = (0..width * height)
                .map(|p| Vec3::new(nx[p], ny[p], nz[p]))
                .collect();
        }
        let repairs = layers.validate(&what)?;
        Ok((layers, repairs))
    }

    /// The layer channels (not `mask.Y`) by name, K = the most layers any pixel has (at
    /// least 1): what a file holds beside its mask.
    pub fn layer_planes(&self) -> Vec<(String, Vec<f32>)> {
        let n = self.width * self.height;
        let k = (0..n)
            .map(|p| self.count(p))
            .max()
            .unwrap_or(0)
            .max(1)
            .min(self.depth.len());
        let mut out = Vec::with_capacity(4 * k);
        for l in 0..k {
            let [z, nx, ny, nz] = channels(l + 1);
            out.push((z, self.depth[l].clone()));
            for (c, name) in [nx, ny, nz].into_iter().enumerate() {
                out.push((name, self.normal[l].iter().map(|v| v[c]).collect()));
            }
        }
        out
    }

    /// Writes the layer file atomically, plus `extra` planes of the same size.
    pub fn write_exr(&self, path: &Path, extra: &[(&str, &[f32])]) -> Result<()> {
        let n = self.width * self.height;
        if self.depth.is_empty() {
            bail!("{}: no layers to write", path.display());
        }
        let planes = self.layer_planes();
        let mut ch: Vec<(&str, &[f32])> = vec![("mask.Y", &self.mask)];
        ch.extend(planes.iter().map(|(name, v)| (name.as_str(), v.as_slice())));
        for (name, data) in extra {
            ensure!(
                data.len() == n,
                "layer {name}: size does not match the layer file"
            );
            ch.push((name, data));
        }
        write_atomically(path, |tmp| exrio::write(tmp, self.width, self.height, &ch))
            .with_context(|| format!("writing layers {}", path.display()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two_layers() -> Layers {
        let mut l = Layers::empty(2, 1, 3);
        l.mask = vec![1.0, 0.0];
        l.depth[0][0] = 2.0;
        l.depth[1][0] = 3.5;
        l.normal[0][0] = Vec3::Z;
        l.normal[1][0] = -Vec3::Z;
        l
    }

    #[test]
    fn round_trips_with_as_many_layers_as_the_scene_needs() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("l.exr");
        let l = two_layers();
        l.write_exr(&path, &[("R", &[0.5, 0.5])]).unwrap();
        let p = exrio::read(&path).unwrap();
        assert!(
            p.get("L2.Z").is_some() && p.get("L3.Z").is_none(),
            "K is the most any pixel has"
        );
        assert!(is_layer_file(p.planes.keys()));
        let (back, repairs) = Layers::read_exr(&path).unwrap();
        assert_eq!(repairs, Repairs::default());
        assert_eq!(back.depth[..2], l.depth[..2]);
        assert_eq!(back.normal[1][0], -Vec3::Z);
    }

    #[test]
    fn malformed_files_are_errors_or_documented_repairs() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bad.exr");
        let z = [2.0f32, 0.0];
        let one = [1.0f32, 0.0];
        let zero = [0.0f32; 2];
        // A missing channel is listed.
        exrio::write(
            &path,
            2,
            1,
            &[("mask.Y", &one), ("L1.Z", &z), ("L1.NX", &zero)],
        )
        .unwrap();
        let e = format!("{:#}", Layers::read_exr(&path).unwrap_err());
        assert!(
            e.contains("bad.exr") && e.contains("L1.NY") && e.contains("L1.NZ"),
            "{e}"
        );
        // A NaN depth names its pixel.
        exrio::write(
            &path,
            2,
            1,
            &[
                ("mask.Y", &one),
                ("L1.Z", &[f32::NAN, 0.0]),
                ("L1.NX", &zero),
                ("L1.NY", &zero),
                ("L1.NZ", &one),
            ],
        )
        .unwrap();
        let e = format!("{:#}", Layers::read_exr(&path).unwrap_err());
        assert!(e.contains("L1.Z at pixel (0, 0) is NaN"), "{e}");
        // Depths that go backwards.
        exrio::write(
            &path,
            2,
            1,
            &[
                ("mask.Y", &one),
                ("L1.Z", &[3.0, 0.0]),
                ("L1.NX", &zero),
                ("L1.NY", &zero),
                ("L1.NZ", &one),
                ("L2.Z", &[2.0, 0.0]),
                ("L2.NX", &zero),
                ("L2.NY", &zero),
                ("L2.NZ", &one),
            ],
        )
        .unwrap();
        let e = format!("{:#}", Layers::read_exr(&path).unwrap_err());
        assert!(e.contains("increasing"), "{e}");
        // An odd count is repaired and counted.
        exrio::write(
            &path,
            2,
            1,
            &[
                ("mask.Y", &one),
                ("L1.Z", &z),
                ("L1.NX", &zero),
                ("L1.NY", &zero),
                ("L1.NZ", &one),
            ],
        )
        .unwrap();
        let (l, r) = Layers::read_exr(&path).unwrap();
        assert_eq!(r.odd_pixels, 1);
        assert_eq!(l.count(0), 0);
        assert!(r.warning("bad.exr").unwrap().contains("1 pixel(s)"));
        // A zero normal where a layer exists.
        exrio::write(
            &path,
            2,
            1,
            &[
                ("mask.Y", &one),
                ("L1.Z", &z),
                ("L1.NX", &zero),
                ("L1.NY", &zero),
                ("L1.NZ", &zero),
            ],
        )
        .unwrap();
        assert!(format!("{:#}", Layers::read_exr(&path).unwrap_err()).contains("unit vector"));
    }
}
