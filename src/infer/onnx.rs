//! Reading a graph in the ONNX form training exports (`models/train/export.py`): parsed by
//! tract's ONNX front end, its declared names and input types checked against the contract
//! (`src/infer/graphs.rs`), the input facts fixed to the contract's static shapes, typed.
//! Only builds with the `onnx` feature have it: the shipped binary embeds the NNEF form and
//! goes without the front end (a fifth of tract's code, `benches/README.md` §5).

use anyhow::{bail, Context, Result};
use tract_onnx::prelude::*;
use tract_onnx::tract_hir::infer::Factoid;

use super::contract::{check_names, GraphSpec, Io};

/// The ONNX graph in `bytes` as a typed model with the contract's static inputs.
pub(crate) fn read(spec: &GraphSpec, bytes: &[u8]) -> Result<TypedModel> {
    let mut reader = bytes;
    let mut model = tract_onnx::onnx()
        .model_for_read(&mut reader)
        .with_context(|| format!("{}: not a readable ONNX graph", spec.file))?;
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
    check_names(spec, &inputs, &outputs)?;

    // The declared input types must agree with the contract (a symbolic or unknown dimension,
    // such as a dynamic batch, is accepted; a different static size is not); the contract's
    // static fact then replaces the declared one, so every shape downstream is static and tract
    // plans the convolutions for that size.
    for (ix, io) in spec.inputs.iter().enumerate() {
        let declared = model.input_fact(ix)?;
        if !agrees(declared, io) {
            bail!(
                "{}: input `{}` is declared as {}, expected {io}",
                spec.file,
                io.name,
                declared.format_dt_shape()
            );
        }
        model.set_input_fact(ix, InferenceFact::dt_shape(f32::datum_type(), io.shape))?;
    }
    model.into_typed().with_context(|| {
        format!(
            "{}: tract could not type the graph (an operator it does not support?)",
            spec.file
        )
    })
}

/// Whether a declared input fact can hold the contract's tensor: same element type and rank
/// where declared, and every static dimension equal.
fn agrees(declared: &InferenceFact, io: &Io) -> bool {
    let dt = declared
        .datum_type
        .concretize()
        .is_none_or(|dt| dt == f32::datum_type());
    let rank = declared.shape.is_open() || declared.shape.dims().count() == io.shape.len();
    let dims = declared.shape.dims().zip(io.shape).all(|(dim, &want)| {
        dim.concretize()
            .and_then(|d| d.as_i64())
            .is_none_or(|d| d == want as i64)
    });
    dt && rank && dims
}
