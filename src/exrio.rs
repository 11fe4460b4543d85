//! OpenEXR reading and writing of named f32 channels, shared by the normal-map format, the
//! environment-map loader and the frame writers.
//!
//! A file's channels are gathered from all its parts into one name → plane map; a part with
//! a layer name contributes `layer.channel` names. Every plane has the same width × height
//! (row-major, row 0 at the top) or reading fails naming the sizes. Headers are read before
//! any pixel so a huge declared size is refused without allocating it.

use crate::error::{Error, IoAction};
use anyhow::{ensure, Context, Result};
use exr::prelude::*;
use std::collections::BTreeMap;
use std::path::Path;

/// Largest image this project decodes, in pixels (a 16k × 16k environment map fits).
pub(crate) const MAX_PIXELS: usize = 16384 * 16384;

/// Named planes of one size.
#[derive(Debug, Clone)]
pub struct Planes {
    pub width: usize,
    pub height: usize,
    pub planes: BTreeMap<String, Vec<f32>>,
}

impl Planes {
    /// The plane called `name`, if present.
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn get(&self, name: &str) -> Option<&[f32]> {
        self.planes.get(name).map(|v| v.as_slice())
    }

    /// Takes the planes called `names`, or fails listing every missing one.
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn take_all(
        &mut self,
        names: &[&str],
        path: &Path,
        expected: &str,
    ) -> crate::Result<Vec<Vec<f32>>> {
        let missing: Vec<&str> = names
            .iter()
            .copied()
            .filter(|n| !self.planes.contains_key(*n))
            .collect();
        if !missing.is_empty() {
            let have: Vec<&str> = self.planes.keys().map(|s| s.as_str()).collect();
            return Err(Error::decode(
                path.display(),
                format!(
                    "missing channel(s) {}; expected {expected} (the file has: {})",
                    missing.join(" "),
                    if have.is_empty() {
                        "none".to_string()
                    } else {
                        have.join(" ")
                    }
                ),
            ));
        }
        Ok(names
            .iter()
            .map(|n| self.planes.remove(*n).unwrap())
            .collect())
    }
}

/// The channel names of every part of the EXR at `path` (`layer.channel` for a part with a
/// layer name), from its header alone.
pub fn channel_names(path: &Path) -> crate::Result<Vec<String>> {
    let meta = read_meta(path)?;
    Ok(meta
        .headers
        .iter()
        .flat_map(|h| {
            let prefix = h
                .own_attributes
                .layer_name
                .as_ref()
                .map(|t| format!("{t}."));
            h.channels
                .list
                .iter()
                .map(move |c| format!("{}{}", prefix.as_deref().unwrap_or(""), c.name))
        })
        .collect())
}

/// Refuses a file whose parts declare more than [`MAX_PIXELS`] pixels, from the header alone:
/// every reader checks this before a block is decompressed (a decompressor sizes its buffer
/// from the declared size).
pub(crate) fn check_declared_sizes(meta: &exr::meta::MetaData, path: &Path) -> crate::Result<()> {
    for h in meta.headers.iter() {
        let (w, hh) = (h.layer_size.width(), h.layer_size.height());
        if w.checked_mul(hh).is_none_or(|p| p > MAX_PIXELS) {
            return Err(Error::decode(
                path.display(),
                format!("declared size {w}×{hh} is larger than the {MAX_PIXELS}-pixel limit"),
            ));
        }
    }
    Ok(())
}

/// The header of the EXR at `path`; opened first so that a missing file reads "cannot open:
/// <the OS's reason>" once.
fn read_meta(path: &Path) -> crate::Result<exr::meta::MetaData> {
    std::fs::File::open(path).map_err(|e| Error::io(path, IoAction::Open, e))?;
    exr::meta::MetaData::read_from_file(path, false)
        .map_err(|e| Error::decode_because(path.display(), "not a readable OpenEXR file", e))
}

/// Reads every channel of every part of the EXR at `path` as f32 planes.
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) fn read(path: &Path) -> crate::Result<Planes> {
    let meta = read_meta(path)?;
    check_declared_sizes(&meta, path)?;
    let image = read_all_flat_layers_from_file(path).map_err(|e| {
        Error::decode_because(path.display(), "could not decode the OpenEXR pixels", e)
    })?;
    let mut size: Option<(usize, usize, String)> = None;
    let mut planes = BTreeMap::new();
    for layer in image.layer_data {
        let (w, h) = (layer.size.width(), layer.size.height());
        let prefix = layer
            .attributes
            .layer_name
            .as_ref()
            .map(|t| format!("{t}."));
        for ch in layer.channel_data.list {
            let name = format!("{}{}", prefix.as_deref().unwrap_or(""), ch.name);
            match &size {
                None => size = Some((w, h, name.clone())),
                Some((w0, h0, first)) => {
                    if (*w0, *h0) != (w, h) {
                        return Err(Error::decode(path.display(), format!("mismatched sizes: channel {first} is {w0}×{h0} but {name} is {w}×{h}; expected every channel at one size")));
                    }
                }
            }
            planes.insert(name, ch.sample_data.values_as_f32().collect());
        }
    }
    let Some((width, height, _)) = size else {
        return Err(Error::decode(
            path.display(),
            "the OpenEXR file has no channels",
        ));
    };
    Ok(Planes {
        width,
        height,
        planes,
    })
}

/// Writes `channels` (name, row-major plane) as one scanline part, 32-bit float, ZIP
/// compressed, to `path` directly (callers wrap this in `crate::atomic`).
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) fn write(
    path: &Path,
    width: usize,
    height: usize,
    channels: &[(&str, &[f32])],
) -> Result<()> {
    write_compressed(path, width, height, channels, Compression::ZIP16)
}

/// Like [`write()`] with a chosen compression (the DWAB bench fixture uses this).
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) fn write_compressed(
    path: &Path,
    width: usize,
    height: usize,
    channels: &[(&str, &[f32])],
    compression: Compression,
) -> Result<()> {
    write_as(path, width, height, channels, compression, false)
}

/// Like [`write()`] with a chosen compression, storing 16-bit half floats when `half` (the
/// dataset's views: half the size, 11 bits of mantissa).
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) fn write_as(
    path: &Path,
    width: usize,
    height: usize,
    channels: &[(&str, &[f32])],
    compression: Compression,
    half: bool,
) -> Result<()> {
    ensure!(!channels.is_empty(), "{}: nothing to write", path.display());
    let list: Vec<AnyChannel<FlatSamples>> = channels
        .iter()
        .map(|(name, data)| {
            ensure!(
                data.len() == width * height,
                "channel {name}: {} values for a {width}×{height} image",
                data.len()
            );
            let samples = if half {
                FlatSamples::F16(
                    data.iter()
                        .map(|&v| exr::prelude::f16::from_f32(v))
                        .collect(),
                )
            } else {
                FlatSamples::F32(data.to_vec())
            };
            Ok(AnyChannel::new(*name, samples))
        })
        .collect::<Result<_>>()?;
    let encoding = Encoding {
        compression,
        blocks: Blocks::ScanLines,
        line_order: LineOrder::Increasing,
    };
    let layer = Layer::new(
        (width, height),
        LayerAttributes::default(),
        encoding,
        AnyChannels::sort(SmallVec::from_vec(list)),
    );
    Image::from_layer(layer)
        .write()
        .to_file(path)
        .with_context(|| format!("{}: could not write OpenEXR", path.display()))
}
