//! The clip pipeline (docs/design.md "Pipeline"): S1 once, then per frame S2 → tiled render → encode, each
//! stage on its own named thread, joined by bounded channels so that memory does not grow with
//! the number of frames and frames leave in order.
//!
//! ```text
//!  caller: decode, crop ──▶ "s2": S1 once, S2 encoder once, decoder per angle   (normals_stage)
//!                               │ bounded(2): crop normals + coverage per frame
//!                               ▼
//!                           "render": paste into the frame, rendering layer      (render_stage)
//!                               │ bounded(2): linear RGB frames
//!                               ▼
//!  caller thread: encode (the sink: GIF, MP4, sequence, stdout)                  (encode_stage)
//! ```
//!
//! With [`Bounces::All`] the "s2" stage runs the appearance network instead of S1 and S2
//! (`appearance_stage`: the photo's own pixels, moved to each view), and the renderer draws
//! only the background under them. With [`Bounces::Layers`] it runs the layered S1 once and
//! meshes its layers (`layers_stage`), and the renderer traces every frame through that mesh
//! (`src/trace/view.rs`), background included. With [`Bounces::Revolution`] it traces the
//! fitted solid's exits once per IoR (`revolution_stage`, `src/revolution/lookup.rs`), and the
//! renderer looks them up in each frame's turned map. The per-pixel work is `src/scene.rs`; this file
//! is the thread plan, and its stages live beside it: `normals.rs` (the paper's S1 and S2),
//! `models.rs` (the other models' one-time steps), `render.rs` (the render stage).
//!
//! **Stopping.** Each stage owns its channel ends *by value*, so whatever way a stage returns
//! (done, error, panic) its ends are dropped: a stage upstream of it then fails to send and
//! stops, a stage downstream sees the channel end and stops. No send can block on a receiver
//! that is gone, and nothing waits on a stage that has stopped. [`run_clip`] joins them all
//! and reports the first *real* error: a stage that stopped because its neighbour's channel
//! closed returns `Ok`, so the error left is the cause, not a consequence.

use crate::camera::Camera;
use crate::crop::CropWindow;
use crate::encode::frame::{ClipFrame, FrameSink};
use crate::envmap::EnvMap;
use crate::fault::{self, Stage};
use crate::infer::{Networks, SIZE};
use crate::key_angles::{self, KeySource, KeyStep};
use crate::layers::mesh::mesh_crop_layers;
use crate::normals::NormalMaps;
use crate::quantity::{FieldOfView, Ior, SamplesPerPixel};
use crate::render::{render, Frame, RenderInputs, ShadeParams};
use crate::revolution::lookup::{ExitTable, Samples};
use crate::scene::{crop_background, crop_copy, output_geometry, paste, transfer, Scene};
use crate::trace::bvh::MeshShape;
use crate::trace::path::{Faint, TraceParams};
use crate::trace::view::render_radiance_over;
use anyhow::{anyhow, Context, Result};
use crossbeam_channel::{bounded, Receiver, Sender};
use glam::Vec3;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// What one output frame shows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FramePlan {
    /// Orbit angle from the photo's view, degrees.
    pub angle: f32,
    /// Refractive index.
    pub ior: Ior,
    /// Index into the clip's environment maps.
    pub env: usize,
}

/// What light a clip shows inside the object (`--bounces`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Bounces {
    /// The paper's rendering layer on S1 + S2's normals: two refractions and a reflection, in
    /// any environment.
    #[default]
    Two,
    /// The photo's own appearance at each view: *copy* (its object pixels over the view's
    /// background) plus the appearance network's residual; every bounce the photo holds, right
    /// when the environment is the one the photo was taken in (issue "beyond two bounces").
    All,
    /// The layered scene model (issue "Layered scene model"): the layered S1's interfaces of
    /// every crop pixel, meshed once and traced in each frame with every bounce a path needs
    /// (Fresnel at each interface, TIR included), in any environment.
    Layers,
    /// A solid of revolution fitted to the photo (`src/revolution/`, issue "Glassware
    /// exactly", [`ClipConfig::revolution`]): each pixel's paths traced once per IoR at the
    /// source view, every frame environment lookups along their exits, turned to its angle.
    Revolution,
    /// *Copy*: the photo's object pixels over each view's background, nothing moved or
    /// relit; no network runs. Right only in the photo's own environment, and where no scene
    /// model measures better (`docs/revolution.md`, "Choosing a model").
    Copy,
}

impl Bounces {
    /// Whether frames are the photo's pixels over the rendered background (copy, with the
    /// appearance network's residual for [`Bounces::All`]).
    pub(crate) fn moves_the_photo(self) -> bool {
        matches!(self, Bounces::All | Bounces::Copy)
    }
}

/// Everything but the scene, the networks and the maps.
#[derive(Debug, Clone)]
pub struct ClipConfig {
    pub frames: Vec<FramePlan>,
    pub fov: FieldOfView,
    /// Exposure and TIR shading of every frame; each frame's [`FramePlan::ior`] takes the
    /// place of the one in it.
    pub params: ShadeParams,
    /// Output size (the scene is scaled about its centre to it, keeping the field of view).
    pub width: usize,
    pub height: usize,
    /// Threads for the rendering layer (0 = all cores).
    pub threads: usize,
    pub bounces: Bounces,
    /// Samples in each silhouette pixel of a traced frame ([`Bounces::Layers`]; ≥ 1).
    pub spp: SamplesPerPixel,
    /// [`Bounces::Two`]: the S2 decoder at key angles this far apart, the frames between
    /// blended (`src/key_angles.rs`); `None`: at every frame's angle.
    pub s2_step: Option<KeyStep>,
    /// [`Bounces::Revolution`]: the fitted solid (its axis is the orbit's pivot), and the
    /// exits kept per pixel.
    pub revolution: Option<(Arc<crate::revolution::Solid>, usize)>,
}

/// Time spent in each stage, summed over frames.
#[derive(Debug, Clone, Default)]
pub struct Timings {
    pub s1: Duration,
    pub s2: Duration,
    /// The appearance network ([`Bounces::All`]), with the crop backgrounds it takes.
    pub appearance: Duration,
    /// Tracing the fitted solid's exits ([`Bounces::Revolution`]).
    pub trace: Duration,
    pub render: Duration,
    pub encode: Duration,
    /// From the start of [`run_clip`] to the first frame handed to the encoder.
    pub first_frame: Duration,
    pub total: Duration,
}

/// What the "s2" stage hands the renderer for one frame.
#[derive(Clone)]
struct CropFrame {
    plan: FramePlan,
    /// S2's (or at the source view S1's) normals and coverage; empty with [`Bounces::All`].
    normals: Arc<Vec<f32>>,
    mask: Arc<Vec<f32>>,
    source: bool,
    /// The appearance network's residual ([`Bounces::All`], not at the source view).
    residual: Option<Arc<Vec<f32>>>,
    /// The layered S1's layers as a mesh in the source view's world ([`Bounces::Layers`]).
    mesh: Option<Arc<MeshShape>>,
    /// The fitted solid's exits at the frame's IoR ([`Bounces::Revolution`]).
    table: Option<Arc<ExitTable>>,
}

/// Times of the "s2" stage.
#[derive(Debug, Default)]
struct S2Times {
    s1: Duration,
    s2: Duration,
    appearance: Duration,
    trace: Duration,
}

/// The photo's crop, as the "s2" stage reads it.
struct Crop<'a> {
    image: &'a [f32],
    mask: &'a [f32],
}

mod models;
mod normals;
mod render;

use models::{appearance_stage, layers_stage, revolution_stage};
use normals::normals_stage;
use render::render_stage;

/// How a clip's frames trace the layers: branches under 0.2 of the path's weight, and paths
/// past 4 interfaces, read the environment along their direction instead of being followed
/// (`Faint::Environment`). Measured on the predicted layers it costs nothing (one object per
/// family and the 6 mesh files, `layer_ceiling --predicted --layer-trace …`: 14.59 dB at
/// |θ| ≥ 3° against 14.60 with the ground truth's 0.01 and 32, at 13.1 rays per object pixel
/// instead of 22.8), and it is what makes the traced clip fit its budget; on *true* layers
/// it gives up about 2.5 dB (`docs/experiments/2026-12-layered-scene-model.md`, "What a layered frame costs"), the next thing to buy
/// back once the networks' layers are good enough for it to show.
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) const CLIP_TRACE_MIN_WEIGHT: f32 = 0.2;
/// See [`CLIP_TRACE_MIN_WEIGHT`].
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) const CLIP_TRACE_DEPTH: u32 = 4;

/// The scene's geometry at the output size, shared by every frame of the renderer.
struct OutputGeometry {
    window: CropWindow,
    /// The photo's coverage at output size.
    mask: Vec<f32>,
    /// The photo at output size (interleaved RGB; [`Bounces::All`] only, else empty).
    photo: Vec<f32>,
    pivot: Vec3,
    /// The source view's camera at output size (the photo's, at its elevation).
    source: Camera,
    /// Frame k's camera, made (and so checked) once for the clip.
    cameras: Vec<Camera>,
}

/// The "encode" stage, on the caller's thread: every frame into `sink` in order,
/// `progress(k)` after frame k. Returns the time spent and when the first frame arrived
/// (measured from `t0`). An error returns at once, dropping `rx`, which stops the renderer.
fn encode_stage(
    rx: Receiver<Frame>,
    sink: &mut dyn FrameSink,
    progress: &(dyn Fn(usize) + Sync),
    t0: Instant,
) -> Result<(Duration, Duration)> {
    let mut spent = Duration::ZERO;
    let mut first = None;
    for (k, frame) in rx.iter().enumerate() {
        first.get_or_insert_with(|| t0.elapsed());
        let t = Instant::now();
        fault::check(Stage::Encode, k)?;
        sink.push(&ClipFrame::from(&frame))?;
        spent += t.elapsed();
        progress(k);
    }
    Ok((spent, first.unwrap_or_default()))
}

/// A stage thread's result: its own, or why it never ran or did not finish.
fn joined<T>(
    handle: std::io::Result<std::thread::ScopedJoinHandle<'_, Result<T>>>,
    name: &str,
) -> Result<T> {
    handle
        .with_context(|| format!("cannot start the {name} thread"))?
        .join()
        .map_err(|_| anyhow!("the {name} thread panicked"))?
}

/// Runs the clip: S1 once, S2 per distinct angle, the rendering layer per frame, every frame
/// into `sink` in order; `progress(k)` after frame k is encoded. `finish`es the sink on
/// success (an error drops it, which removes its temporary output).
pub fn run_clip(
    scene: &Scene,
    envs: &[EnvMap],
    nets: &Networks,
    cfg: &ClipConfig,
    mut sink: Box<dyn FrameSink>,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<Timings> {
    let t0 = Instant::now();
    let all = cfg.bounces.moves_the_photo();
    // The photo at the output size: copy moves it, the revolution model corrects by it.
    let with_photo = all || cfg.bounces == Bounces::Revolution;
    let (window, mask, photo) = output_geometry(scene, cfg.width, cfg.height, with_photo);
    // A solid of revolution turns about its own axis: on it, every view sees the same glass.
    let pivot = match (&cfg.revolution, cfg.bounces) {
        (Some((solid, _)), Bounces::Revolution) => {
            Vec3::new(solid.profile.axis.x, 0.0, solid.profile.axis.y)
        }
        _ => scene.pivot(cfg.fov.degrees())?,
    };
    let cameras = cfg
        .frames
        .iter()
        .map(|f| scene.view(pivot, f.angle, cfg.width, cfg.height, cfg.fov.degrees()))
        .collect::<crate::Result<_>>()?;
    let geo = OutputGeometry {
        window,
        mask,
        photo,
        pivot,
        source: scene.view(pivot, 0.0, cfg.width, cfg.height, cfg.fov.degrees())?,
        cameras,
    };
    let (crop_image, crop_mask) = scene.crop();
    let crop = Crop {
        image: &crop_image,
        mask: &crop_mask,
    };
    let (crop_tx, crop_rx) = bounded::<CropFrame>(2);
    let (frame_tx, frame_rx) = bounded::<Frame>(2);

    let (s2_res, render_res, encode_res) = std::thread::scope(|s| {
        // Each stage gets its channel ends moved in (see "Stopping" above).
        let s2 = std::thread::Builder::new()
            .name("s2".into())
            .spawn_scoped(s, || match cfg.bounces {
                Bounces::All | Bounces::Copy => {
                    appearance_stage(scene, envs, nets, cfg, geo.pivot, &crop, crop_tx)
                }
                Bounces::Layers => layers_stage(nets, cfg, &geo, &crop, crop_tx),
                Bounces::Revolution => revolution_stage(cfg, &geo, crop_tx),
                Bounces::Two => normals_stage(nets, cfg, &crop, crop_tx),
            });
        let renderer = std::thread::Builder::new()
            .name("render".into())
            .spawn_scoped(s, || render_stage(envs, cfg, &geo, crop_rx, frame_tx));
        // A stage that could not start has dropped its channel ends with its closure, so the
        // others stop by themselves; `encode_stage` then sees an empty channel.
        let encoded = encode_stage(frame_rx, sink.as_mut(), progress, t0);
        (joined(s2, "S2"), joined(renderer, "render"), encoded)
    });
    // The first real error: the stage that failed, not the ones that saw a closed channel.
    let s2_times = s2_res?;
    let t_render = render_res?;
    let (t_encode, first_frame) = encode_res?;
    let t = Instant::now();
    sink.finish()?;
    Ok(Timings {
        s1: s2_times.s1,
        s2: s2_times.s2,
        appearance: s2_times.appearance,
        trace: s2_times.trace,
        render: t_render,
        encode: t_encode + t.elapsed(),
        first_frame,
        total: t0.elapsed(),
    })
}
