//! The one loader of the networks' graphs, in either of their two forms: the ONNX file training
//! exports (the source of truth; read only by builds with the `onnx` feature, `src/infer/onnx.rs`)
//! or tract's NNEF archive converted from it (what the binary embeds, `src/infer/nnef.rs`).
//!
//! [`load`] parses the bytes (the form is recognised by its content), holds the graph to its
//! contract (`src/infer/contract.rs`; the contract test docs/design.md "Networks: the I/O contract" asks for: a graph exported
//! with another input size, a renamed tensor or a missing output is refused at load, naming the
//! graph and what was expected, instead of failing or giving garbage at the first frame), with
//! the input facts fixed to the static shapes, then optimizes and plans it.

use std::sync::Arc;

use anyhow::{Context, Result};
use tract_nnef::prelude::*;

use super::contract::GraphSpec;

/// A runnable, optimized tract plan: what `into_optimized()?.into_runnable()?` gives.
pub(crate) type Plan = Arc<TypedRunnableModel>;

/// Parses, checks, optimizes and plans one graph, ONNX or NNEF. Errors name the graph; the
/// caller adds where the bytes came from.
pub(crate) fn load(
    spec: &GraphSpec,
    bytes: &[u8],
    executor: Option<&multithread::Executor>,
) -> Result<Plan> {
    let mut model = typed(spec, bytes)?;
    // An NNEF archive was decluttered when it was converted (`src/infer/convert.rs`), so only
    // the code generation is left (decluttering the decoder again was 37 of its 100 ms of
    // start-up); an ONNX graph gets both.
    let optimized = if super::nnef::is_nnef(bytes) {
        model.optimize().map(|()| model)
    } else {
        model.into_optimized()
    };
    let optimized =
        optimized.with_context(|| format!("{}: tract could not optimize the graph", spec.file))?;
    let plan = match executor {
        Some(executor) => {
            let options = RunOptions {
                executor: Some(executor.clone()),
                ..RunOptions::default()
            };
            optimized.into_runnable_with_options(&options)
        }
        None => optimized.into_runnable(),
    };
    plan.with_context(|| format!("{}: tract could not plan the graph", spec.file))
}

/// The graph as a typed model, held to its contract: inputs fixed to the contract's static
/// shapes, outputs checked.
pub(crate) fn typed(spec: &GraphSpec, bytes: &[u8]) -> Result<TypedModel> {
    let typed = if super::nnef::is_nnef(bytes) {
        super::nnef::read(spec, bytes)?
    } else {
        read_onnx(spec, bytes)?
    };
    check_output_facts(spec, &typed)?;
    Ok(typed)
}

#[cfg(feature = "onnx")]
fn read_onnx(spec: &GraphSpec, bytes: &[u8]) -> Result<TypedModel> {
    super::onnx::read(spec, bytes)
}

#[cfg(not(feature = "onnx"))]
fn read_onnx(spec: &GraphSpec, _bytes: &[u8]) -> Result<TypedModel> {
    anyhow::bail!(
        "{}: not an NNEF archive (a tar holding graph.nnef), and this build of tnvs reads no ONNX \
         (built without the `onnx` feature): give it a folder of {} and the other NNEF graphs, \
         converted by `cargo run --release -p xtask -- export-nnef ONNX_DIR NNEF_DIR`",
        spec.file,
        spec.nnef
    )
}

/// Output types and shapes, as tract infers them from the static inputs.
fn check_output_facts(spec: &GraphSpec, model: &TypedModel) -> Result<()> {
    for (ix, io) in spec.outputs.iter().enumerate() {
        let fact = model.output_fact(ix)?;
        let shape = fact.shape.as_concrete();
        if fact.datum_type != f32::datum_type() || shape != Some(io.shape) {
            return Err(crate::Error::contract(
                spec.file,
                format!("output `{}` is {fact:?}, expected {io}", io.name),
            )
            .into());
        }
    }
    Ok(())
}
