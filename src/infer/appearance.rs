//! The appearance network (`models/train/nets.py::Appearance`, issue "beyond two bounces"): the
//! learned residual that moves the photo's own appearance to a new view. Its input is *copy* —
//! the photo's object pixels over the target view's background — with that background and the
//! photo's mask; its output is what to add to copy so that it looks like the target view
//! (every bounce of light, not only the two the rendering layer follows).
//!
//! The graph is loaded the first time a clip asks for it (`src/infer/lazy.rs`), so a
//! two-bounce clip never parses it, and a models folder without `appearance.onnx` (or
//! `appearance.nnef.tar`) still serves `--bounces 2`.
//!
//! This file is the graph's interface: its inputs and outputs, and the run
//! ([`Networks::appearance`]).

use super::contract::{GraphSpec, Io, DTHETA, MASK};
use super::{check_angle, run, tensor, to_vec, Networks, SIZE};
use anyhow::Result;

const S: usize = SIZE;

/// Linear RGB of the source object over the target background, 3 planes.
pub(crate) const COPY: Io = Io {
    name: "copy",
    shape: &[1, 3, S, S],
};
/// Linear RGB of the environment behind every crop pixel at the target view, 3 planes.
pub(crate) const BACKGROUND: Io = Io {
    name: "bg",
    shape: &[1, 3, S, S],
};
/// What to add to `copy`, linear RGB, 3 planes.
pub(crate) const RESIDUAL: Io = Io {
    name: "residual",
    shape: &[1, 3, S, S],
};

pub(crate) const APPEARANCE: GraphSpec = GraphSpec {
    file: "appearance.onnx",
    nnef: "appearance.nnef.tar",
    inputs: &[COPY, BACKGROUND, MASK, DTHETA],
    outputs: &[RESIDUAL],
};

/// What the appearance network is for, in the error when a models folder lacks it.
pub(crate) const NEEDED_BY: &str = "the appearance network, which the `photo` model runs";

impl Networks {
    /// The appearance network: `copy` (`3·S·S`, linear RGB: the photo's object pixels over the
    /// target view's background), that background `bg` (`3·S·S`), the photo's mask (`S·S`)
    /// and `Δθ` (degrees) → the residual to add to `copy` (`3·S·S`, linear RGB).
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn appearance(
        &self,
        copy: &[f32],
        bg: &[f32],
        mask: &[f32],
        dtheta_deg: f32,
    ) -> Result<Vec<f32>> {
        check_angle(&APPEARANCE, dtheta_deg)?;
        let plan = self.app.plan()?;
        let spec = &APPEARANCE;
        let inputs = [
            tensor(spec, &COPY, copy)?,
            tensor(spec, &BACKGROUND, bg)?,
            tensor(spec, &MASK, mask)?,
            tensor(spec, &DTHETA, &[dtheta_deg])?,
        ];
        let out = run(&plan, spec, &inputs)?;
        to_vec(spec, &RESIDUAL, &out[0])
    }
}
