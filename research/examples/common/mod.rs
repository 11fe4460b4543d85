//! What the measuring examples share (`infer_speed.rs`, `size_speed.rs`, `tract_profile.rs`):
//! a numeric flag value, and loading an ONNX graph with tract at the static input shapes it
//! declares. The library's loader (`src/infer/graphs.rs`) checks the 128² contract; these
//! examples also time graphs exported at other sizes and walk the optimised plan, so they load
//! any static graph. Not an example itself (no `main`): each example includes it with `mod`.

#![allow(dead_code)] // each example uses part of it

use anyhow::{Context, Result};
use std::path::Path;
use tract_onnx::prelude::*;
use tract_onnx::tract_hir::infer::Factoid;

/// The value after `flag` as a number.
pub fn number(args: &mut impl Iterator<Item = String>, flag: &str) -> Result<usize> {
    let n = args
        .next()
        .with_context(|| format!("{flag}: expected a number"))?;
    n.parse()
        .with_context(|| format!("{flag}: expected a number, got {n:?}"))
}

/// Parses one graph, fixes its declared static input shapes as facts, optimizes and plans it
/// (on `executor`'s threads when given); also returns those shapes.
pub fn load_static(
    path: &Path,
    executor: Option<&multithread::Executor>,
) -> Result<(Arc<TypedSimplePlan>, Vec<Vec<usize>>)> {
    let mut model = tract_onnx::onnx()
        .model_for_path(path)
        .with_context(|| format!("reading {}", path.display()))?;
    let mut shapes = Vec::new();
    for ix in 0..model.inputs.len() {
        let fact = model.input_fact(ix)?.clone();
        let shape: Vec<usize> = fact
            .shape
            .dims()
            .map(|d| d.concretize().and_then(|d| d.as_i64()).map(|d| d as usize))
            .collect::<Option<_>>()
            .with_context(|| format!("{}: input {ix} has no static shape", path.display()))?;
        model.set_input_fact(
            ix,
            InferenceFact::dt_shape(f32::datum_type(), shape.clone()),
        )?;
        shapes.push(shape);
    }
    let optimized = model.into_typed()?.into_optimized()?;
    let options = RunOptions {
        executor: executor.cloned(),
        ..RunOptions::default()
    };
    Ok((optimized.into_runnable_with_options(&options)?, shapes))
}
