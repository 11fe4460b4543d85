//! The layered S1 (`models/train/layers.py::S1Layers`, issue "Networks that predict the
//! layers"): from the photo crop, its mask and the balloon prior of the mask, every interface
//! the straight ray of each crop pixel crosses — whether it exists, its distance from the eye
//! and its outward normal — for K = [`K`] layers. What the layers mean, and how they become a
//! layer stack the tracer can mesh, is `src/layers/predicted.rs`; this file is the graph's
//! interface.
//!
//! The prior is computed here from the mask and the crop's camera rays (`src/layers/prior.rs`,
//! the functions training's `models/train/prior.py` mirrors), so callers pass what S1 takes.

use super::contract::{GraphSpec, Io, IMAGE, MASK};
use super::SIZE;
pub use crate::layers::predicted::LayerPrediction;

const S: usize = SIZE;

/// Layers the graph predicts per pixel (`layers.K`, what the dataset keeps).
pub const K: usize = 6;

/// The balloon prior's N1 and N2 (6 planes, `prior::prior_n1n2`), then, for a network trained
/// with it (`train.py --revolution`), the surface-of-revolution prior's (6 more,
/// `prior::revolution_n1n2`).
pub(crate) const PRIOR: Io = Io {
    name: "prior",
    shape: &[1, 12, S, S],
};

/// Whether the layered S1 takes the surface-of-revolution prior beside the balloon.
const WITH_REVOLUTION: bool = PRIOR.shape[1] == 12;

/// The graph's `prior` input for a crop's `mask` (`S·S`) seen along its camera-space pixel
/// rays (`S·S`, `CropWindow::rays`): what training's `layers.prior_input` feeds it.
pub(crate) fn prior_input(mask: &[f32], rays: &[glam::Vec3]) -> Vec<f32> {
    let mut p = crate::layers::prior::prior_n1n2(mask, S, S);
    if WITH_REVOLUTION {
        p.extend(crate::layers::prior::revolution_n1n2(mask, rays, S, S));
    }
    p
}
/// Per layer the existence logit (> 0: the layer exists).
pub(crate) const EXIST: Io = Io {
    name: "exist",
    shape: &[1, K, S, S],
};
/// Per layer the distance from the eye along the crop pixel's ray, world units.
pub(crate) const DEPTH: Io = Io {
    name: "depth",
    shape: &[1, K, S, S],
};
/// Per layer the outward unit normal, x y z planes layer after layer.
pub(crate) const NORMAL: Io = Io {
    name: "normal",
    shape: &[1, 3 * K, S, S],
};

pub(crate) const S1_LAYERS: GraphSpec = GraphSpec {
    file: "s1l.onnx",
    nnef: "s1l.nnef.tar",
    inputs: &[IMAGE, MASK, PRIOR],
    outputs: &[EXIST, DEPTH, NORMAL],
};

/// What the layered S1 is for, in the error when a models folder lacks it.
pub(crate) const NEEDED_BY: &str = "the layered S1, which the `layers` model runs";
