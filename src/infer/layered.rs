//! The layered S1 (`models/train/layers.py::S1Layers`, issue "Networks that predict the
//! layers"): from the photo crop, its mask and the balloon prior of the mask, every interface
//! the straight ray of each crop pixel crosses — whether it exists, its distance from the eye
//! and its outward normal — for K = [`K`] layers. What the layers mean, and how they become a
//! layer stack the tracer can mesh, is `src/layers/predicted.rs`; this file is the graph's
//! interface: its inputs and outputs, and its runs ([`Networks::s1_layers`], the mirrored mean
//! `--bounces layers` runs, the plan prepared early and let go).
//!
//! The prior is computed here from the mask and the crop's camera rays (`src/layers/prior.rs`,
//! the functions training's `models/train/prior.py` mirrors), so callers pass what S1 takes.

use super::contract::{GraphSpec, Io, IMAGE, MASK};
use super::{run, tensor, to_vec, Networks, SIZE};
pub(crate) use crate::layers::predicted::LayerPrediction;
use anyhow::{anyhow, ensure, Context, Result};

const S: usize = SIZE;

/// Layers the graph predicts per pixel (`layers.K`, what the dataset keeps).
pub(crate) const K: usize = 6;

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

impl Networks {
    /// Parses and optimizes the layered S1 now (about 55 ms), so that a caller with other work
    /// to do first (reading the photo) can do it meanwhile on another thread. A failure is
    /// kept and reported by the first `Networks::s1_layers`.
    pub fn prepare_layers(&self) {
        let _ = self.s1l.plan();
    }

    /// Lets the layered S1's plan go until it is next asked for, and hands the memory freed
    /// back to the system: a layered clip runs the network once (twice, mirrored), then
    /// traces for a second with nothing more to ask of it, and its plan and the runs' scratch
    /// were about 30 MB of that clip's peak (`benches/README.md`). A later call parses it
    /// again (about 55 ms).
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn release_layers(&self) {
        self.s1l.release();
        crate::memory::return_freed();
    }

    /// The layered S1: an image crop (`3·S·S`, linear RGB), its mask (`S·S`) and its pixels'
    /// camera-space rays (`S·S`, [`crate::crop::CropWindow::rays`]) → every layer's existence
    /// logit, depth and normal ([`LayerPrediction`]); the prior it also takes is made here from
    /// the mask and the rays.
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn s1_layers(
        &self,
        image: &[f32],
        mask: &[f32],
        rays: &[glam::Vec3],
    ) -> Result<LayerPrediction> {
        ensure!(
            mask.len() == MASK.len(),
            "{} input `mask`: expected {} values, got {}",
            S1_LAYERS.file,
            MASK.len(),
            mask.len()
        );
        ensure!(
            rays.len() == MASK.len(),
            "{}: expected {} crop rays, got {}",
            S1_LAYERS.file,
            MASK.len(),
            rays.len()
        );
        self.s1_layers_with_prior(image, mask, &prior_input(mask, rays))
    }

    /// The `prior` input [`Networks::s1_layers`] gives the graph for `mask` seen along `rays`
    /// (the balloon's N1/N2, and the surface of revolution's where the graph takes it): what
    /// `tests/models.rs` holds against training's.
    #[cfg(any(test, feature = "internals"))]
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn s1_layers_prior(mask: &[f32], rays: &[glam::Vec3]) -> Vec<f32> {
        prior_input(mask, rays)
    }

    /// [`Networks::s1_layers`] averaged with the layers of the mirrored crop, mirrored back
    /// (`LayerPrediction::mean`): the network run twice, a test-time ensemble of the
    /// mirroring it was trained with (`docs/experiments/2026-12-layered-s1.md`, "Mirrored and
    /// averaged at test time": 0.3° better first-layer normals on the test split). What
    /// `--bounces layers` runs.
    ///
    /// The two runs go on two threads (each is one thread of tract's): nothing else of a
    /// layered clip can start before its layers, so the second core would otherwise wait.
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn s1_layers_mirror_mean(
        &self,
        image: &[f32],
        mask: &[f32],
        rays: &[glam::Vec3],
    ) -> Result<LayerPrediction> {
        use crate::layers::predicted::mirror_planes;
        // Parsed once here, before two threads ask for it (the second would wait anyway).
        self.s1l.plan()?;
        let (m_image, m_mask) = (mirror_planes(image, SIZE), mirror_planes(mask, SIZE));
        // The mirrored crop's rays: columns reversed, x negated (training's mirroring).
        let m_rays: Vec<glam::Vec3> = (0..rays.len())
            .map(|p| rays[p - p % SIZE + (SIZE - 1 - p % SIZE)] * glam::Vec3::new(-1.0, 1.0, 1.0))
            .collect();
        let (direct, mirrored) = std::thread::scope(|s| {
            let mirrored = std::thread::Builder::new()
                .name("s1-mirror".into())
                .spawn_scoped(s, || self.s1_layers(&m_image, &m_mask, &m_rays));
            let direct = self.s1_layers(image, mask, rays);
            (direct, mirrored.map(|h| h.join()))
        });
        let mirrored = mirrored
            .context("cannot start the mirrored layered S1's thread")?
            .map_err(|_| anyhow!("the mirrored layered S1's thread panicked"))??;
        Ok(direct?.mean(&mirrored.mirrored(SIZE)))
    }

    /// [`Networks::s1_layers`] with the prior given (the graph's raw interface).
    fn s1_layers_with_prior(
        &self,
        image: &[f32],
        mask: &[f32],
        prior: &[f32],
    ) -> Result<LayerPrediction> {
        let plan = self.s1l.plan()?;
        let spec = &S1_LAYERS;
        let out = run(
            &plan,
            spec,
            &[
                tensor(spec, &IMAGE, image)?,
                tensor(spec, &MASK, mask)?,
                tensor(spec, &PRIOR, prior)?,
            ],
        )?;
        Ok(LayerPrediction {
            exist: to_vec(spec, &EXIST, &out[0])?,
            depth: to_vec(spec, &DEPTH, &out[1])?,
            normal: to_vec(spec, &NORMAL, &out[2])?,
        })
    }
}
