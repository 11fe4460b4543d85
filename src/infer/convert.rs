//! ONNX → NNEF, once, at export time (`cargo run --release -p xtask -- export-nnef`): the graph
//! read and checked as `--models DIR` reads it (`src/infer/onnx.rs`), decluttered, written by
//! tract as an NNEF archive with fixed file times (the same ONNX file always gives the same
//! bytes: `tests/models.rs` holds the embedded archives to what this makes from
//! `models/int8w/`), then its int8 weights stored as int8 again.
//!
//! Why that last step: tract folds each `DequantizeLinear` of a constant into an f32 tensor
//! while typing, and its NNEF writer folds constants again before writing, so the archive
//! carries the weights in f32, four times the int8w file. Each tensor file (`X.dat`) that
//! holds an f32 tensor whose every slice along its first or second axis is an int8 multiple of
//! one scale (what `export.py` made) is replaced by `X.q8` (`src/infer/nnef.rs` has the
//! format), kept only where expanding it gives back every value to the bit — checked here —
//! so the graph tract builds is the same either way.

use anyhow::{Context, Result};
use std::io::Read;
use tract_nnef::prelude::*;

use super::contract::GraphSpec;
use super::graphs;
use super::nnef::{Q8_EXTENSION, Q8_MAGIC};

/// The NNEF archive of the ONNX graph `onnx` of `spec`.
pub(crate) fn onnx_to_nnef(spec: &GraphSpec, onnx: &[u8]) -> Result<Vec<u8>> {
    let typed = graphs::typed(spec, onnx)?;
    let model = typed
        .into_decluttered()
        .with_context(|| format!("{}: tract could not declutter the graph", spec.file))?;
    let tar = super::nnef::framework()
        .write_to_tar_with_config(&model, Vec::new(), false, true)
        .with_context(|| format!("{}: writing NNEF", spec.file))?;
    with_int8_weights(&tar).with_context(|| format!("{}: storing the int8 weights", spec.file))
}

/// The archive with every int8-valued f32 tensor file replaced by its `.q8` form, headers
/// (times, modes) and order kept.
fn with_int8_weights(tar: &[u8]) -> Result<Vec<u8>> {
    let mut out = tar::Builder::new(Vec::new());
    for entry in tar::Archive::new(tar).entries()? {
        let mut entry = entry?;
        let path = entry.path()?.into_owned();
        let mut header = entry.header().clone();
        let mut data = Vec::new();
        entry.read_to_end(&mut data)?;
        let q8 = if path.extension().is_some_and(|e| e == "dat") {
            let tensor = tract_nnef::tensors::read_tensor(&data[..])
                .with_context(|| format!("reading {}", path.display()))?;
            q8_bytes(&tensor)
        } else {
            None
        };
        match q8 {
            Some(q8) => {
                header.set_size(q8.len() as u64);
                header.set_cksum();
                out.append_data(&mut header, path.with_extension(Q8_EXTENSION), &q8[..])?;
            }
            None => out.append_data(&mut header, &path, &data[..])?,
        }
    }
    Ok(out.into_inner()?)
}

/// The `.q8` bytes of `w` (see `src/infer/nnef.rs`), or `None` if it is not exactly int8 times a
/// scale per slice along axis 0 or 1.
fn q8_bytes(w: &Tensor) -> Option<Vec<u8>> {
    if w.datum_type() != f32::datum_type() || w.rank() < 2 || w.len() < 64 {
        return None;
    }
    let data = w.try_as_plain_ram().ok()?.as_slice::<f32>().ok()?;
    let shape = w.shape();
    let (axis, (q, scales)) =
        (0..2).find_map(|axis| int8_along(data, shape, axis).map(|f| (axis, f)))?;
    let mut bytes = Q8_MAGIC.to_vec();
    bytes.extend((axis as u32).to_le_bytes());
    bytes.extend((shape.len() as u32).to_le_bytes());
    for &d in shape {
        bytes.extend((d as u32).to_le_bytes());
    }
    for s in scales {
        bytes.extend(s.to_le_bytes());
    }
    bytes.extend(q.iter().map(|&v| v as u8));
    Some(bytes)
}

/// `q` and one scale per slice along `axis` with `q · scale == w` for every value, to the bit.
fn int8_along(w: &[f32], shape: &[usize], axis: usize) -> Option<(Vec<i8>, Vec<f32>)> {
    let (outer, n) = (shape[..axis].iter().product::<usize>(), shape[axis]);
    let inner: usize = shape[axis + 1..].iter().product();
    let slice =
        |c: usize| (0..outer).flat_map(move |o| (0..inner).map(move |i| (o * n + c) * inner + i));
    let mut q = vec![0i8; w.len()];
    let mut scales = Vec::with_capacity(n);
    for c in 0..n {
        let max = slice(c).fold(0f32, |m, k| m.max(w[k].abs()));
        // export.py's scale was max|w| / 127 before the product q · scale was rounded; the f32
        // quotient here can be an ulp or two off it, so the neighbours are tried too.
        let guess = max / 127.0;
        let exact = (0..=8)
            .map(|k| if k % 2 == 0 { k / 2 } else { -(k + 1) / 2 })
            .find_map(|step: i32| {
                let s = f32::from_bits((guess.to_bits() as i64 + step as i64) as u32);
                slice(c)
                    .all(|k| {
                        let r = (w[k] / s).round();
                        r.abs() <= 127.0 && r * s == w[k]
                    })
                    .then_some(s)
            })?;
        for k in slice(c) {
            q[k] = (w[k] / exact).round() as i8;
        }
        scales.push(exact);
    }
    Some((q, scales))
}
