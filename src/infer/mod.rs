//! The two networks, run with tract: **S1** (photo crop + mask → `N1`, `N2`) and **S2** split
//! in two, an **encoder** (source `N1`, `N2` + mask → five skip tensors, [`S2Features`]) that runs
//! once per input and a **decoder** (features + view change `Δθ` → target `tN1`, `tN2` and
//! coverage mask) that runs once per target angle (docs/design.md "Pipeline": only the view-dependent work is
//! repeated).
//!
//! Terms. A *crop* is the S×S square (`SIZE`) the networks see, resized from the frame around
//! the mask. Tensors cross this API as plain planar f32 slices in row-major order, batch 1:
//! an image is `3·S·S` (linear RGB planes, ≥ 0), a mask `S·S` (coverage in [0, 1]), a normal map
//! `6·S·S` (N1 x, y, z then N2 x, y, z planes; unit vectors in the source camera space, docs/design.md
//! "Normals"; zero off the object). `Δθ` is the orbit angle target − source in degrees. A *variant* is
//! one folder of the three graphs (`f32/`, `int8w/`, `int8/`, see `models/train/export.py`,
//! whose docstring is the I/O contract; `Networks::from_dir` checks every graph against it).
//!
//! Each graph is parsed, checked, optimized and planned once: S1 and the S2 halves when the
//! networks are loaded (`Networks::from_bytes`; or on first use, [`Options::two_bounce`]),
//! the optional graphs on first use; a call then only builds input tensors and runs the plan.
//! [`Networks`] is `Send + Sync`, so pipeline stages on different threads can share one (each
//! call makes its own tract state).
//!
//! Threads: tract runs a plan on the calling thread unless the plan is given a thread pool;
//! [`Options::threads`] > 1 gives all three plans one pool of that many threads for their
//! matrix products (tract's `multithread-mm`). The default is 1: on two cores the pipeline's
//! other stages (rendering, encoding) run beside the networks.

mod appearance;
mod contract;
#[cfg(all(feature = "onnx", any(test, feature = "internals")))]
mod convert;
mod embedded;
mod fixed;
mod graphs;
mod layered;
mod lazy;
mod nnef;
#[cfg(feature = "onnx")]
mod onnx;

use std::borrow::Cow;
use std::path::Path;
use std::sync::Arc;

use anyhow::{anyhow, ensure, Context, Result};
use tract_nnef::prelude::*;

use appearance::APPEARANCE;
use contract::{GraphSpec, Io, DECODER, DTHETA, ENCODER, IMAGE, MASK, NORMALS, S1};
pub use fixed::{fixed_inputs, FixedInputs};
use graphs::Plan;
use layered::S1_LAYERS;
use lazy::LazyGraph;

/// What S1 and the S2 halves are needed by (for [`LazyGraph`]'s error; their bytes are never
/// absent).
const TWO_BOUNCE: &str = "the two-bounce model (`paper`) runs it";

/// Side of the square crop every network takes and returns (`nets.SIZE`).
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) const SIZE: usize = 128;

/// The file names of one variant folder, in [`Networks::from_bytes`] order.
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) const FILES: [&str; 3] = [S1.file, ENCODER.file, DECODER.file];

/// The same graphs converted to NNEF ([`onnx_to_nnef`]): a folder holding these is read instead.
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) const NNEF_FILES: [&str; 3] = [S1.nnef, ENCODER.nnef, DECODER.nnef];

/// Every graph of a variant folder, the two optional ones (appearance network, layered S1)
/// last: (ONNX name, NNEF name).
#[cfg(any(test, feature = "internals"))]
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) const GRAPH_FILES: [(&str, &str); 5] = [
    (S1.file, S1.nnef),
    (ENCODER.file, ENCODER.nnef),
    (DECODER.file, DECODER.nnef),
    (APPEARANCE.file, APPEARANCE.nnef),
    (S1_LAYERS.file, S1_LAYERS.nnef),
];

/// The NNEF archive of one of the [`GRAPH_FILES`] given by its ONNX name, converted from its
/// ONNX bytes (checked against the contract first); the same bytes every time.
#[cfg(any(test, feature = "internals"))]
#[cfg_attr(feature = "internals", visibility::make(pub))]
#[cfg(feature = "onnx")]
pub(crate) fn onnx_to_nnef(onnx_file: &str, onnx: &[u8]) -> Result<Vec<u8>> {
    let spec = [S1, ENCODER, DECODER, APPEARANCE, S1_LAYERS]
        .into_iter()
        .find(|s| s.file == onnx_file)
        .with_context(|| {
            format!(
                "{onnx_file}: not a graph of the contract (expected one of {:?})",
                GRAPH_FILES.map(|g| g.0)
            )
        })?;
    convert::onnx_to_nnef(&spec, onnx)
}

/// How the plans are built.
#[derive(Debug, Clone)]
pub struct Options {
    /// Threads for tract's matrix products, shared by the three plans; 1 runs on the caller's
    /// thread.
    pub threads: usize,
    /// Load S1 and the two S2 halves at once (the default: a two-bounce clip needs all three,
    /// and a broken graph is then reported before any work). `false` leaves each to its first
    /// use, for the scene models that run none of them (`--bounces all`, `--bounces layers`):
    /// their clips then parse only their own graph.
    pub two_bounce: bool,
    /// With `two_bounce`: S1 is planned at once and the two S2 halves on a thread of their
    /// own, which the first S2 call waits for if it gets there first, so that they load
    /// while a clip reads its inputs and runs S1 (about 20 ms of a 0.36 s clip,
    /// `benches/README.md` §5). A broken S2 graph is then reported by that first call, inside
    /// the clip, not at load; off by default, so a library caller gets every error at load.
    /// `tnvs` turns it on for the embedded networks, which the tests hold to their contract.
    pub s2_in_background: bool,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            threads: 1,
            two_bounce: true,
            s2_in_background: false,
        }
    }
}

/// S1, the S2 encoder and the S2 decoder (loaded at once unless [`Options::two_bounce`] is
/// off); and the appearance network and the layered S1, each loaded when first used.
#[derive(Debug, Clone)]
pub struct Networks {
    s1: Arc<LazyGraph>,
    enc: Arc<LazyGraph>,
    dec: Arc<LazyGraph>,
    app: Arc<LazyGraph>,
    s1l: Arc<LazyGraph>,
    executor: Option<multithread::Executor>,
}

/// The S2 encoder's output for one input view: the five skip tensors the decoder takes at every
/// target angle. Cloning is cheap (the tensors are shared).
#[derive(Debug, Clone)]
pub struct S2Features {
    skips: [TValue; 5],
}

impl Networks {
    /// Loads the three graphs from their bytes (S1, S2 encoder, S2 decoder; each ONNX or NNEF)
    /// with default [`Options`].
    #[cfg(any(test, feature = "internals"))]
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn from_bytes(s1: &[u8], enc: &[u8], dec: &[u8]) -> Result<Networks> {
        Self::from_bytes_with(s1, enc, dec, &Options::default())
    }

    /// Loads the three graphs from their bytes with the given options.
    #[cfg(any(test, feature = "internals"))]
    pub(crate) fn from_bytes_with(
        s1: &[u8],
        enc: &[u8],
        dec: &[u8],
        options: &Options,
    ) -> Result<Networks> {
        Self::from_cows(
            [s1, enc, dec].map(|b| Cow::Owned(b.to_vec())),
            "these networks",
            options,
        )
    }

    /// The three graphs' bytes as lazy graphs (`origin` names them in errors), loaded now
    /// with [`Options::two_bounce`].
    fn from_cows(
        bytes: [Cow<'static, [u8]>; 3],
        origin: &str,
        options: &Options,
    ) -> Result<Networks> {
        ensure!(options.threads >= 1, "threads: must be at least 1, got 0");
        // One pool for the three plans, so stages that run S1 and S2 at the same time share its
        // threads instead of each bringing its own and oversubscribing two cores.
        let executor = executor(options.threads)?;
        let [s1, enc, dec] = bytes;
        let graph = |spec: &'static GraphSpec, bytes| {
            Arc::new(LazyGraph::new(
                spec,
                TWO_BOUNCE,
                Some(bytes),
                origin.to_owned(),
                executor.clone(),
            ))
        };
        let app = Arc::new(LazyGraph::new(
            &APPEARANCE,
            appearance::NEEDED_BY,
            None,
            "these networks".into(),
            None,
        ));
        let s1l = Arc::new(LazyGraph::new(
            &S1_LAYERS,
            layered::NEEDED_BY,
            None,
            "these networks".into(),
            None,
        ));
        let nets = Networks {
            s1: graph(&S1, s1),
            enc: graph(&ENCODER, enc),
            dec: graph(&DECODER, dec),
            app,
            s1l,
            executor,
        };
        if options.two_bounce && options.s2_in_background {
            let (enc, dec) = (nets.enc.clone(), nets.dec.clone());
            // The decoder first: the encoder is quick and needed later. A failure is kept by
            // each graph and reported when a call asks for it; if the thread cannot start,
            // the first calls plan them.
            let _ = std::thread::Builder::new()
                .name("load".into())
                .spawn(move || {
                    let _ = dec.plan();
                    let _ = enc.plan();
                });
            nets.s1.plan()?;
        } else if options.two_bounce {
            // The decoder takes longest to plan (about 67 ms: 43 reading the archive, 24
            // generating code; S1 51, the encoder 12; release build), so it is planned on a
            // second thread while this one plans the other two: at start-up the second core
            // has nothing else to do.
            std::thread::scope(|s| -> Result<()> {
                let dec = std::thread::Builder::new()
                    .name("load".into())
                    .spawn_scoped(s, || nets.dec.plan().map(|_| ()));
                nets.s1.plan()?;
                nets.enc.plan()?;
                match dec {
                    Ok(h) => h.join().map_err(|_| {
                        anyhow!("internal: the thread loading the S2 decoder panicked")
                    })?,
                    // No thread: plan it here.
                    Err(_) => nets.dec.plan().map(|_| ()),
                }
            })?;
        }
        Ok(nets)
    }

    /// These networks with the appearance graph's bytes (parsed when first used; `origin`
    /// names them in errors).
    pub(crate) fn with_appearance(mut self, bytes: Cow<'static, [u8]>, origin: &str) -> Networks {
        self.app = Arc::new(LazyGraph::new(
            &APPEARANCE,
            appearance::NEEDED_BY,
            Some(bytes),
            origin.to_owned(),
            self.executor.clone(),
        ));
        self
    }

    /// These networks with the layered S1's bytes (parsed when first used; `origin` names
    /// them in errors).
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn with_layers(mut self, bytes: Cow<'static, [u8]>, origin: &str) -> Networks {
        self.s1l = Arc::new(LazyGraph::new(
            &S1_LAYERS,
            layered::NEEDED_BY,
            Some(bytes),
            origin.to_owned(),
            self.executor.clone(),
        ));
        self
    }

    /// Whether an appearance graph was given (it may still fail to load).
    pub fn has_appearance(&self) -> bool {
        self.app.is_present()
    }

    /// Whether a layered S1 was given (it may still fail to load).
    pub fn has_layers(&self) -> bool {
        self.s1l.is_present()
    }

    /// Loads `s1.onnx`, `s2_encoder.onnx` and `s2_decoder.onnx` from a variant folder, or their
    /// NNEF archives ([`NNEF_FILES`]) where the folder holds all three.
    #[cfg(any(test, feature = "internals"))]
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn from_dir(dir: &Path) -> Result<Networks> {
        Self::from_dir_with(dir, &Options::default())
    }

    /// `Networks::from_dir` with the given options.
    pub fn from_dir_with(dir: &Path, options: &Options) -> Result<Networks> {
        let nnef = NNEF_FILES.iter().all(|f| dir.join(f).is_file());
        let read = |name: &str| {
            let path = dir.join(name);
            std::fs::read(&path).with_context(|| {
                format!(
                    "reading {}: a model folder holds {} (or {})",
                    path.display(),
                    FILES.join(", "),
                    NNEF_FILES.join(", ")
                )
            })
        };
        let [s1, enc, dec] = if nnef { NNEF_FILES } else { FILES }.map(read);
        let origin = format!("the networks in {}", dir.display());
        let mut nets = Self::from_cows(
            [Cow::Owned(s1?), Cow::Owned(enc?), Cow::Owned(dec?)],
            &origin,
            options,
        )?;
        // The optional graphs: read if the folder has them, else an error naming the folder
        // when a clip asks for one.
        for (spec, needed_by) in [
            (&APPEARANCE, appearance::NEEDED_BY),
            (&S1_LAYERS, layered::NEEDED_BY),
        ] {
            let path = dir.join(if nnef { spec.nnef } else { spec.file });
            let bytes = match path.exists() {
                true => Some(Cow::Owned(
                    std::fs::read(&path).with_context(|| format!("reading {}", path.display()))?,
                )),
                false => None,
            };
            let graph = Arc::new(LazyGraph::new(
                spec,
                needed_by,
                bytes,
                origin.clone(),
                nets.executor.clone(),
            ));
            if spec.file == APPEARANCE.file {
                nets.app = graph;
            } else {
                nets.s1l = graph;
            }
        }
        Ok(nets)
    }

    /// The networks compiled into the binary (docs/design.md "Networks: the I/O contract").
    pub fn embedded() -> Result<Networks> {
        Self::embedded_with(&Options::default())
    }

    /// [`Networks::embedded`] with other plan options.
    pub fn embedded_with(options: &Options) -> Result<Networks> {
        let [s1, enc, dec] = embedded::models().context(
            "this build of tnvs has no embedded networks: point it to a model folder (s1.nnef.tar, \
             s2_encoder.nnef.tar, s2_decoder.nnef.tar, or their ONNX files)",
        )?;
        let nets = Self::from_cows(
            [s1, enc, dec].map(Cow::Borrowed),
            "the embedded networks",
            options,
        )?;
        Ok(nets
            .with_appearance(
                Cow::Borrowed(embedded::appearance()),
                "the embedded networks",
            )
            .with_layers(Cow::Borrowed(embedded::layers()), "the embedded networks"))
    }

    /// S1: an image crop (`3·S·S`, linear RGB) and its mask (`S·S`) → `N1`, `N2` (`6·S·S`).
    pub fn s1(&self, image: &[f32], mask: &[f32]) -> Result<Vec<f32>> {
        let out = run(
            &self.s1.plan()?,
            &S1,
            &[tensor(&S1, &IMAGE, image)?, tensor(&S1, &MASK, mask)?],
        )?;
        to_vec(&S1, &NORMALS, &out[0])
    }

    /// The view-independent half of S2: source normals (`6·S·S`) and mask (`S·S`) → features.
    pub fn s2_encode(&self, normals: &[f32], mask: &[f32]) -> Result<S2Features> {
        let out = run(
            &self.enc.plan()?,
            &ENCODER,
            &[
                tensor(&ENCODER, &NORMALS, normals)?,
                tensor(&ENCODER, &MASK, mask)?,
            ],
        )?;
        let skips: [TValue; 5] =
            out.into_iter()
                .collect::<Vec<_>>()
                .try_into()
                .map_err(|v: Vec<TValue>| {
                    anyhow::anyhow!("{}: gave {} outputs, expected 5", ENCODER.file, v.len())
                })?;
        Ok(S2Features { skips })
    }

    /// The per-angle half of S2: features and `Δθ` (degrees, target − source) → the target
    /// view's `tN1`, `tN2` (`6·S·S`) and coverage mask (`S·S`, in [0, 1]).
    pub fn s2_decode(
        &self,
        features: &S2Features,
        dtheta_deg: f32,
    ) -> Result<(Vec<f32>, Vec<f32>)> {
        check_angle(&DECODER, dtheta_deg)?;
        let mut inputs: Vec<TValue> = features.skips.to_vec();
        inputs.push(tensor(&DECODER, &DTHETA, &[dtheta_deg])?);
        let out = run(&self.dec.plan()?, &DECODER, &inputs)?;
        Ok((
            to_vec(&DECODER, &NORMALS, &out[0])?,
            to_vec(&DECODER, &MASK, &out[1])?,
        ))
    }
}

/// The thread pool of `threads` > 1 threads for tract's matrix products, or none for 1.
#[cfg(feature = "infer-threads")]
fn executor(threads: usize) -> Result<Option<multithread::Executor>> {
    Ok((threads > 1).then(|| multithread::Executor::multithread_with_name(threads, "tnvs-infer")))
}

/// One thread only: this build has no thread pool for the networks.
#[cfg(not(feature = "infer-threads"))]
fn executor(threads: usize) -> Result<Option<multithread::Executor>> {
    ensure!(
        threads == 1,
        "{threads} threads for the networks: this build of tnvs runs them on one thread (built without the \
         `infer-threads` feature; more measured no faster on two cores); use 1"
    );
    Ok(None)
}

/// The `dtheta` input of `spec` must be a finite angle (a NaN would run and give NaN normals).
fn check_angle(spec: &GraphSpec, dtheta_deg: f32) -> Result<()> {
    ensure!(
        dtheta_deg.is_finite(),
        "{} input `dtheta`: expected a finite angle in degrees, got {dtheta_deg}",
        spec.file
    );
    Ok(())
}

/// A batch-1 tensor of the contract shape from a planar slice, refusing a wrong length.
fn tensor(spec: &GraphSpec, io: &Io, data: &[f32]) -> Result<TValue> {
    ensure!(
        data.len() == io.len(),
        "{} input `{}`: expected {} values ({:?} planar f32), got {}",
        spec.file,
        io.name,
        io.len(),
        io.shape,
        data.len()
    );
    Ok(Tensor::from_shape(io.shape, data)?.into())
}

fn run(plan: &Plan, spec: &GraphSpec, inputs: &[TValue]) -> Result<TVec<TValue>> {
    let out = plan
        .run(inputs.iter().cloned().collect())
        .with_context(|| format!("running {}", spec.file))?;
    if out.len() != spec.outputs.len() {
        let detail = format!(
            "gave {} outputs, expected {}",
            out.len(),
            spec.outputs.len()
        );
        return Err(crate::Error::contract(spec.file, detail).into());
    }
    Ok(out)
}

fn to_vec(spec: &GraphSpec, io: &Io, value: &TValue) -> Result<Vec<f32>> {
    let view = value
        .try_as_plain_ram()
        .with_context(|| format!("{}: reading output `{}`", spec.file, io.name))?;
    let data = view
        .as_slice::<f32>()
        .with_context(|| format!("{}: output `{}` is not f32", spec.file, io.name))?;
    if data.len() != io.len() {
        let detail = format!(
            "output `{}` has {} values, expected {} ({:?})",
            io.name,
            data.len(),
            io.len(),
            io.shape
        );
        return Err(crate::Error::contract(spec.file, detail).into());
    }
    Ok(data.to_vec())
}
