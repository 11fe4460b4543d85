//! Reading a graph in tract's NNEF form: the archive (`*.nnef.tar`: `graph.nnef` and one `.dat`
//! file per tensor) that `src/infer/convert.rs` makes once from the ONNX file training exports.
//! The binary embeds this form (`src/infer/embedded.rs`): tract reads it without its ONNX
//! front end, so the shipped build links none (`benches/README.md` §5 has the sizes), and the
//! graph arrives already typed and decluttered, with its inputs at the contract's static shapes.
//!
//! One addition to tract's format keeps the archive as small as the int8w ONNX file: a weight
//! tensor may be stored as `X.q8` instead of `X.dat` — the magic [`Q8_MAGIC`], then little-endian
//! u32 `axis`, u32 `rank`, `rank` u32 dimensions, one f32 scale per index along `axis`, and the
//! row-major int8 values; the tensor is `q · scale`, in f32 (the converter keeps this form only
//! where that gives back every f32 value exactly). [`Q8Loader`] expands it while tract reads the
//! archive.

use anyhow::{bail, ensure, Context, Result};
use std::path::Path;
use std::sync::OnceLock;
use tract_nnef::framework::Nnef;
use tract_nnef::internal::{Resource, ResourceLoader, StaticName};
use tract_nnef::prelude::*;
use tract_nnef::resource::resource_path_to_id;

use super::contract::{check_names, GraphSpec};

/// Whether `bytes` are a tar archive (the POSIX `ustar` magic at offset 257), the NNEF form;
/// anything else is taken for ONNX.
pub(crate) fn is_nnef(bytes: &[u8]) -> bool {
    bytes.get(257..262) == Some(b"ustar")
}

/// The first bytes of a `.q8` tensor file.
pub(crate) const Q8_MAGIC: &[u8; 8] = b"tnvs-q8\n";
/// The extension of an int8 tensor file, in place of `dat`.
pub(crate) const Q8_EXTENSION: &str = "q8";

/// tract's NNEF reader with the `tract_core` operators and [`Q8Loader`] (built once: it parses
/// NNEF's standard fragment library).
pub(crate) fn framework() -> &'static Nnef {
    static NNEF: OnceLock<Nnef> = OnceLock::new();
    NNEF.get_or_init(|| tract_nnef::nnef().with_resource_loader(Q8Loader))
}

/// Reads `X.q8` entries as the f32 tensor `X` (the format is in the module doc).
struct Q8Loader;

impl ResourceLoader for Q8Loader {
    fn name(&self) -> StaticName {
        "tnvs Q8Loader".into()
    }

    fn try_load(
        &self,
        path: &Path,
        reader: &mut dyn std::io::Read,
        _: &Nnef,
    ) -> TractResult<Option<(String, Arc<dyn Resource>)>> {
        if path.extension().is_none_or(|e| e != Q8_EXTENSION) {
            return Ok(None);
        }
        let mut bytes = Vec::new();
        reader.read_to_end(&mut bytes)?;
        let tensor = expand_q8(&bytes)
            .with_context(|| format!("{}: not an int8 tensor file", path.display()))?;
        Ok(Some((resource_path_to_id(path)?, Arc::new(tensor))))
    }
}

/// The f32 tensor of a `.q8` file, every length checked before it is used.
fn expand_q8(bytes: &[u8]) -> TractResult<Tensor> {
    let mut at = 0usize;
    let mut take = |n: usize| -> TractResult<&[u8]> {
        let part = bytes.get(at..at + n).context("file ends early")?;
        at += n;
        Ok(part)
    };
    ensure!(take(8)? == Q8_MAGIC, "no tnvs-q8 magic");
    let mut word =
        || -> TractResult<usize> { Ok(u32::from_le_bytes(take(4)?.try_into()?) as usize) };
    let (axis, rank) = (word()?, word()?);
    ensure!(
        (1..=8).contains(&rank) && axis < rank,
        "rank {rank}, axis {axis}: expected a rank of 1 to 8 and an axis below it"
    );
    let shape = (0..rank)
        .map(|_| word())
        .collect::<TractResult<Vec<usize>>>()?;
    let len = shape
        .iter()
        .try_fold(1usize, |a, &d| a.checked_mul(d))
        .context("dimensions overflow")?;
    let n = shape[axis];
    let scales: Vec<f32> = take(4 * n)?
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    let q = take(len)?;
    ensure!(
        at == bytes.len(),
        "{} bytes after the values",
        bytes.len() - at
    );
    let inner: usize = shape[axis + 1..].iter().product();
    // Slice by slice along `axis`: one scale per run of `inner` values (no division per value,
    // which was most of the archives' read time).
    let mut values: Vec<f32> = Vec::with_capacity(len);
    if inner > 0 {
        for (j, run) in q.chunks_exact(inner).enumerate() {
            let scale = scales[j % n];
            values.extend(run.iter().map(|&v| (v as i8) as f32 * scale));
        }
    }
    Tensor::from_shape(&shape, &values)
}

/// The NNEF archive in `bytes` as a typed model, its names and input shapes checked against the
/// contract (a converted graph carries its static input shapes; they must be the contract's).
pub(crate) fn read(spec: &GraphSpec, bytes: &[u8]) -> Result<TypedModel> {
    let mut reader = bytes;
    let model = framework()
        .model_for_read(&mut reader)
        .with_context(|| format!("{}: not a readable NNEF archive", spec.nnef))?;
    let inputs: Vec<String> = model
        .input_outlets()?
        .iter()
        .map(|o| model.node(o.node).name.clone())
        .collect();
    let outputs: Vec<String> = model
        .output_outlets()?
        .iter()
        .map(|o| {
            model
                .outlet_label(*o)
                .map(str::to_owned)
                .unwrap_or_else(|| model.node(o.node).name.clone())
        })
        .collect();
    check_names(spec, &inputs, &outputs)
        .with_context(|| format!("{}: converted from {}", spec.nnef, spec.file))?;
    for (ix, io) in spec.inputs.iter().enumerate() {
        let fact = model.input_fact(ix)?;
        if fact.datum_type != f32::datum_type() || fact.shape.as_concrete() != Some(io.shape) {
            bail!(
                "{}: input `{}` is {fact:?}, expected {io}",
                spec.nnef,
                io.name
            );
        }
    }
    Ok(model)
}
