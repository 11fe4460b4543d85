//! The I/O contract of the three ONNX graphs (`models/train/export.py`, DESIGN §4) and the one
//! loader that holds each graph to it.
//!
//! A [`GraphSpec`] names a graph's file and lists its inputs and outputs in the order the graph
//! declares them: name, element type f32, static shape. [`load`] parses the bytes with tract,
//! checks the declared names and shapes against the spec (the contract test DESIGN §4 asks for:
//! a graph exported with another input size, a renamed tensor or a missing output is refused at
//! load, naming the graph and what was expected, instead of failing or giving garbage at the
//! first frame), fixes the input facts to the static shapes, optimizes and plans it.

use std::fmt;
use std::sync::Arc;

use anyhow::{bail, Context, Result};
use tract_onnx::prelude::*;
use tract_onnx::tract_hir::infer::Factoid;

use super::SIZE;

/// A runnable, optimized tract plan: what `into_optimized()?.into_runnable()?` gives.
pub(crate) type Plan = Arc<TypedRunnableModel>;

/// One named f32 tensor of a graph's interface, with its static shape.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Io {
    pub name: &'static str,
    pub shape: &'static [usize],
}

impl Io {
    pub fn len(&self) -> usize {
        self.shape.iter().product()
    }
}

impl fmt::Display for Io {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} f32 {:?}", self.name, self.shape)
    }
}

/// What one graph file must look like.
#[derive(Debug, Clone, Copy)]
pub(crate) struct GraphSpec {
    /// The file name inside a variant folder, also used to name the graph in errors.
    pub file: &'static str,
    pub inputs: &'static [Io],
    pub outputs: &'static [Io],
}

const S: usize = SIZE;

pub(crate) const IMAGE: Io = Io { name: "image", shape: &[1, 3, S, S] };
pub(crate) const MASK: Io = Io { name: "mask", shape: &[1, 1, S, S] };
pub(crate) const NORMALS: Io = Io { name: "normals", shape: &[1, 6, S, S] };
pub(crate) const DTHETA: Io = Io { name: "dtheta", shape: &[1] };
/// S2's encoder features, finest first (`nets.WIDTHS` channels at S, S/2, … S/16).
pub(crate) const SKIPS: [Io; 5] = [
    Io { name: "skip0", shape: &[1, 16, S, S] },
    Io { name: "skip1", shape: &[1, 32, S / 2, S / 2] },
    Io { name: "skip2", shape: &[1, 64, S / 4, S / 4] },
    Io { name: "skip3", shape: &[1, 96, S / 8, S / 8] },
    Io { name: "skip4", shape: &[1, 128, S / 16, S / 16] },
];

pub(crate) const S1: GraphSpec = GraphSpec { file: "s1.onnx", inputs: &[IMAGE, MASK], outputs: &[NORMALS] };
pub(crate) const ENCODER: GraphSpec = GraphSpec { file: "s2_encoder.onnx", inputs: &[NORMALS, MASK], outputs: &SKIPS };
pub(crate) const DECODER: GraphSpec =
    GraphSpec { file: "s2_decoder.onnx", inputs: &[SKIPS[0], SKIPS[1], SKIPS[2], SKIPS[3], SKIPS[4], DTHETA], outputs: &[NORMALS, MASK] };

fn list(ios: &[Io]) -> String {
    ios.iter().map(|io| io.to_string()).collect::<Vec<_>>().join(", ")
}

/// Parses, checks, optimizes and plans one graph. Errors name the graph (`spec.file`); the
/// caller adds where the bytes came from.
pub(crate) fn load(spec: &GraphSpec, bytes: &[u8], executor: Option<&multithread::Executor>) -> Result<Plan> {
    let mut reader = bytes;
    let mut model = tract_onnx::onnx().model_for_read(&mut reader).with_context(|| format!("{}: not a readable ONNX graph", spec.file))?;
    check_names(spec, &model)?;

    // The declared input types must agree with the contract (a symbolic or unknown dimension,
    // such as a dynamic batch, is accepted; a different static size is not); the contract's
    // static fact then replaces the declared one, so every shape downstream is static and tract
    // plans the convolutions for that size.
    for (ix, io) in spec.inputs.iter().enumerate() {
        let declared = model.input_fact(ix)?;
        if !agrees(declared, io) {
            bail!("{}: input `{}` is declared as {}, expected {io}", spec.file, io.name, declared.format_dt_shape());
        }
        model.set_input_fact(ix, InferenceFact::dt_shape(f32::datum_type(), io.shape))?;
    }

    let typed = model.into_typed().with_context(|| format!("{}: tract could not type the graph (an operator it does not support?)", spec.file))?;
    check_output_facts(spec, &typed)?;
    let optimized = typed.into_optimized().with_context(|| format!("{}: tract could not optimize the graph", spec.file))?;
    let plan = match executor {
        Some(executor) => {
            let options = RunOptions { executor: Some(executor.clone()), ..RunOptions::default() };
            optimized.into_runnable_with_options(&options)
        }
        None => optimized.into_runnable(),
    };
    plan.with_context(|| format!("{}: tract could not plan the graph", spec.file))
}

/// Whether a declared input fact can hold the contract's tensor: same element type and rank
/// where declared, and every static dimension equal.
fn agrees(declared: &InferenceFact, io: &Io) -> bool {
    let dt = declared.datum_type.concretize().is_none_or(|dt| dt == f32::datum_type());
    let rank = declared.shape.is_open() || declared.shape.dims().count() == io.shape.len();
    let dims = declared.shape.dims().zip(io.shape).all(|(dim, &want)| dim.concretize().and_then(|d| d.as_i64()).is_none_or(|d| d == want as i64));
    dt && rank && dims
}

/// Input and output names, in order: inputs are fed and outputs read by position.
fn check_names(spec: &GraphSpec, model: &InferenceModel) -> Result<()> {
    let inputs: Vec<String> = model.input_outlets()?.iter().map(|o| model.node(o.node).name.clone()).collect();
    let outputs: Vec<String> =
        model.output_outlets()?.iter().map(|o| model.outlet_label(*o).map(str::to_owned).unwrap_or_else(|| model.node(o.node).name.clone())).collect();
    let want_in: Vec<&str> = spec.inputs.iter().map(|io| io.name).collect();
    let want_out: Vec<&str> = spec.outputs.iter().map(|io| io.name).collect();
    if inputs != want_in {
        bail!("{}: graph inputs are {inputs:?}, expected {} (in this order)", spec.file, list(spec.inputs));
    }
    if outputs != want_out {
        bail!("{}: graph outputs are {outputs:?}, expected {} (in this order)", spec.file, list(spec.outputs));
    }
    Ok(())
}

/// Output types and shapes, as tract infers them from the static inputs.
fn check_output_facts(spec: &GraphSpec, model: &TypedModel) -> Result<()> {
    for (ix, io) in spec.outputs.iter().enumerate() {
        let fact = model.output_fact(ix)?;
        let shape = fact.shape.as_concrete();
        if fact.datum_type != f32::datum_type() || shape != Some(io.shape) {
            bail!("{}: output `{}` is {fact:?}, expected {io}", spec.file, io.name);
        }
    }
    Ok(())
}
