//! The I/O contract of the networks' graphs (`models/train/export.py`, docs/design.md "Networks: the I/O contract"): a
//! [`GraphSpec`] names a graph's files and lists its inputs and outputs in the order the graph
//! declares them — name, element type f32, static shape. Both readers (`src/infer/onnx.rs`,
//! `src/infer/nnef.rs`) hold a graph to it, and the loader (`src/infer/graphs.rs`) checks what
//! tract infers from it.

use std::fmt;

use crate::Error;

use super::SIZE;

/// One named f32 tensor of a graph's interface, with its static shape.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Io {
    pub name: &'static str,
    pub shape: &'static [usize],
}

impl Io {
    pub(crate) fn len(&self) -> usize {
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
    /// The ONNX file name inside a variant folder, also used to name the graph in errors.
    pub file: &'static str,
    /// The NNEF archive's name inside a folder of converted graphs.
    pub nnef: &'static str,
    pub inputs: &'static [Io],
    pub outputs: &'static [Io],
}

const S: usize = SIZE;

pub(crate) const IMAGE: Io = Io {
    name: "image",
    shape: &[1, 3, S, S],
};
pub(crate) const MASK: Io = Io {
    name: "mask",
    shape: &[1, 1, S, S],
};
pub(crate) const NORMALS: Io = Io {
    name: "normals",
    shape: &[1, 6, S, S],
};
pub(crate) const DTHETA: Io = Io {
    name: "dtheta",
    shape: &[1],
};
/// S2's encoder features, finest first (`nets.WIDTHS` channels at S, S/2, … S/16).
pub(crate) const SKIPS: [Io; 5] = [
    Io {
        name: "skip0",
        shape: &[1, 16, S, S],
    },
    Io {
        name: "skip1",
        shape: &[1, 32, S / 2, S / 2],
    },
    Io {
        name: "skip2",
        shape: &[1, 64, S / 4, S / 4],
    },
    Io {
        name: "skip3",
        shape: &[1, 96, S / 8, S / 8],
    },
    Io {
        name: "skip4",
        shape: &[1, 128, S / 16, S / 16],
    },
];

pub(crate) const S1: GraphSpec = GraphSpec {
    file: "s1.onnx",
    nnef: "s1.nnef.tar",
    inputs: &[IMAGE, MASK],
    outputs: &[NORMALS],
};
pub(crate) const ENCODER: GraphSpec = GraphSpec {
    file: "s2_encoder.onnx",
    nnef: "s2_encoder.nnef.tar",
    inputs: &[NORMALS, MASK],
    outputs: &SKIPS,
};
pub(crate) const DECODER: GraphSpec = GraphSpec {
    file: "s2_decoder.onnx",
    nnef: "s2_decoder.nnef.tar",
    inputs: &[SKIPS[0], SKIPS[1], SKIPS[2], SKIPS[3], SKIPS[4], DTHETA],
    outputs: &[NORMALS, MASK],
};

pub(crate) fn list(ios: &[Io]) -> String {
    ios.iter()
        .map(|io| io.to_string())
        .collect::<Vec<_>>()
        .join(", ")
}

/// Input and output names, in order: inputs are fed and outputs read by position.
pub(crate) fn check_names(
    spec: &GraphSpec,
    inputs: &[String],
    outputs: &[String],
) -> crate::Result<()> {
    let want_in: Vec<&str> = spec.inputs.iter().map(|io| io.name).collect();
    let want_out: Vec<&str> = spec.outputs.iter().map(|io| io.name).collect();
    if inputs != want_in {
        return Err(Error::contract(
            spec.file,
            format!(
                "graph inputs are {inputs:?}, expected {} (in this order)",
                list(spec.inputs)
            ),
        ));
    }
    if outputs != want_out {
        return Err(Error::contract(
            spec.file,
            format!(
                "graph outputs are {outputs:?}, expected {} (in this order)",
                list(spec.outputs)
            ),
        ));
    }
    Ok(())
}
