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
//! is the thread plan.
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
    /// Refractive index (checked when the job was made).
    pub ior: f32,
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
    pub fn moves_the_photo(self) -> bool {
        matches!(self, Bounces::All | Bounces::Copy)
    }
}

/// Everything but the scene, the networks and the maps.
#[derive(Debug, Clone)]
pub struct ClipConfig {
    pub frames: Vec<FramePlan>,
    pub fov: f32,
    /// Exposure and TIR shading of every frame, validated once for the clip; each frame's
    /// [`FramePlan::ior`] takes the place of `params.ior`.
    pub params: ShadeParams,
    /// Output size (the scene is scaled about its centre to it, keeping the field of view).
    pub width: usize,
    pub height: usize,
    /// Threads for the rendering layer (0 = all cores).
    pub threads: usize,
    pub bounces: Bounces,
    /// Samples in each silhouette pixel of a traced frame ([`Bounces::Layers`]; ≥ 1).
    pub spp: usize,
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

/// The S2 decoder's normals and coverage at one angle, shared by the frames that use them.
type Decoded = (Arc<Vec<f32>>, Arc<Vec<f32>>);

/// Decoded key angles kept for the frames between them: the last few, as a clip's frames
/// move along the orbit.
struct DecodedKeys(Vec<(f32, Decoded)>);

impl DecodedKeys {
    const KEPT: usize = 4;

    /// The decoder's normals and coverage at `angle`, decoded by `decode` unless kept.
    fn get(&mut self, angle: f32, decode: impl FnOnce() -> Result<Decoded>) -> Result<Decoded> {
        if let Some((_, d)) = self.0.iter().find(|k| k.0 == angle) {
            return Ok(d.clone());
        }
        let d = decode()?;
        if self.0.len() == Self::KEPT {
            self.0.remove(0);
        }
        self.0.push((angle, d.clone()));
        Ok(d)
    }
}

/// The angles whose decoded normals a frame at `theta` (not the source view) is made from:
/// its own, or the two keys around it, in the order [`normals_stage`] asks for them.
fn frame_keys(step: Option<KeyStep>, theta: f32) -> Vec<f32> {
    match step.map(|s| s.source(theta)) {
        None | Some(KeySource::Exact) => vec![theta],
        Some(KeySource::Between { a, b, .. }) => vec![a, b],
    }
}

/// The S2 decoder calls of a clip, in the order [`normals_stage`] makes them: the same walk
/// over the frames and the same [`DecodedKeys`] rule, so that the calls can be made ahead,
/// on two threads ([`DecoderCalls`]).
fn decoder_calls(frames: &[FramePlan], step: Option<KeyStep>) -> Vec<f32> {
    let mut kept = DecodedKeys(Vec::new());
    let mut calls = Vec::new();
    let mut last = None;
    for plan in frames {
        if last.replace(plan.angle) == Some(plan.angle) || plan.angle == 0.0 {
            continue;
        }
        for angle in frame_keys(step, plan.angle) {
            let _ = kept.get(angle, || {
                calls.push(angle);
                Ok((Arc::default(), Arc::default()))
            });
        }
    }
    calls
}

/// A clip's decoder calls ([`decoder_calls`]) made as they are asked for: the even-numbered
/// ones on the asking thread, the odd-numbered ones by a helper thread that runs ahead of it
/// (`helper`, in order; none where it could not start). Decoder calls are independent given
/// the encoder's features, and the stage was the clip's critical path while the second core
/// waited for frames (`benches/README.md`, "Speed").
struct DecoderCalls<'a> {
    calls: &'a [f32],
    next: usize,
    helper: Option<Receiver<Result<Decoded>>>,
    decode: &'a (dyn Fn(f32) -> Result<Decoded> + Sync),
}

impl DecoderCalls<'_> {
    /// The next call's result, which must be at `angle`.
    fn next(&mut self, angle: f32) -> Result<Decoded> {
        let i = self.next;
        self.next += 1;
        if self.calls.get(i) != Some(&angle) {
            return Err(anyhow!(
                "internal: S2 decoder call {i} asked at {angle}°, planned at {:?}°",
                self.calls.get(i)
            ));
        }
        match &self.helper {
            Some(rx) if i % 2 == 1 => rx
                .recv()
                .map_err(|_| anyhow!("the S2 decoder's helper thread stopped"))?,
            _ => (self.decode)(angle),
        }
    }
}

/// The "s2" stage of a [`Bounces::Two`] clip: S1 once, the S2 encoder once (only if a frame
/// leaves the source view), the S2 decoder per distinct angle — or, with
/// [`ClipConfig::s2_step`], at the key angles around each frame, blended
/// (`src/key_angles.rs`) — with every other decoder call on a helper thread; the source view
/// takes S1's normals and the photo's mask. Stops quietly when the renderer has gone.
fn normals_stage(
    nets: &Networks,
    cfg: &ClipConfig,
    crop: &Crop,
    tx: Sender<CropFrame>,
) -> Result<S2Times> {
    let mut times = S2Times::default();
    let t = Instant::now();
    fault::check(Stage::S1, 0)?;
    let n_src = Arc::new(nets.s1(crop.image, crop.mask).context("S1")?);
    let src_mask = Arc::new(crop.mask.to_vec());
    times.s1 = t.elapsed();
    let angles: Vec<f32> = cfg.frames.iter().map(|f| f.angle).collect();
    let step = cfg.s2_step.filter(|s| s.saves_calls(&angles));
    let calls = decoder_calls(&cfg.frames, step);
    let t = Instant::now();
    let features = if calls.is_empty() {
        None
    } else {
        Some(nets.s2_encode(&n_src, crop.mask).context("S2 encoder")?)
    };
    times.s2 += t.elapsed();
    let decode = |angle: f32| -> Result<Decoded> {
        let f = features.as_ref().ok_or_else(|| {
            anyhow!("internal: an S2 decoder call without the encoder's features")
        })?;
        let (n, m) = nets
            .s2_decode(f, angle)
            .with_context(|| format!("S2 decoder at {angle}°"))?;
        Ok((Arc::new(n), Arc::new(m)))
    };
    std::thread::scope(|s| {
        let two_cores = std::thread::available_parallelism().is_ok_and(|n| n.get() > 1);
        let helper = (two_cores && calls.len() > 1)
            .then(|| {
                let (htx, hrx) = bounded::<Result<Decoded>>(1);
                let (calls, decode) = (&calls, &decode);
                let run = move || {
                    for &angle in calls.iter().skip(1).step_by(2) {
                        let r = decode(angle);
                        let failed = r.is_err();
                        if htx.send(r).is_err() || failed {
                            break; // the stage has stopped, or has this error to report
                        }
                    }
                };
                // Where the thread cannot start, this one makes every call.
                std::thread::Builder::new()
                    .name("s2-decoder".into())
                    .spawn_scoped(s, run)
                    .ok()
                    .map(|_| hrx)
            })
            .flatten();
        let mut made = DecoderCalls {
            calls: &calls,
            next: 0,
            helper,
            decode: &decode,
        };
        let mut keys = DecodedKeys(Vec::new());
        let mut last: Option<CropFrame> = None;
        for (k, plan) in cfg.frames.iter().enumerate() {
            fault::check(Stage::S2, k)?;
            let frame = match &last {
                // An IoR sweep or a relighting sequence repeats the angle: reuse its normals.
                Some(f) if f.plan.angle == plan.angle => CropFrame {
                    plan: *plan,
                    ..f.clone()
                },
                _ if plan.angle == 0.0 => CropFrame {
                    plan: *plan,
                    normals: n_src.clone(),
                    mask: src_mask.clone(),
                    source: true,
                    residual: None,
                    mesh: None,
                    table: None,
                },
                _ => {
                    let t = Instant::now();
                    let mut get = |angle: f32| keys.get(angle, || made.next(angle));
                    let (n, m) = match step.map(|s| s.source(plan.angle)) {
                        None | Some(KeySource::Exact) => get(plan.angle)?,
                        Some(KeySource::Between { a, b, w }) => {
                            let (na, ma) = get(a)?;
                            let (nb, mb) = get(b)?;
                            let (n, m) = key_angles::blend(&na, &ma, &nb, &mb, w);
                            (Arc::new(n), Arc::new(m))
                        }
                    };
                    times.s2 += t.elapsed();
                    CropFrame {
                        plan: *plan,
                        normals: n,
                        mask: m,
                        source: false,
                        residual: None,
                        mesh: None,
                        table: None,
                    }
                }
            };
            last = Some(frame.clone());
            if tx.send(frame).is_err() {
                break; // the renderer stopped; its error (or the encoder's) is the one to report
            }
        }
        // Dropping `made` here closes the helper's channel, so it stops if it is still ahead.
        Ok(times)
    })
}

/// The "s2" stage of a [`Bounces::All`] clip: per distinct angle the crop background, copy and
/// the appearance network's residual; the source view is the photo itself. A
/// [`Bounces::Copy`] clip runs no network: every frame is copy.
fn appearance_stage(
    scene: &Scene,
    envs: &[EnvMap],
    nets: &Networks,
    cfg: &ClipConfig,
    pivot: Vec3,
    crop: &Crop,
    tx: Sender<CropFrame>,
) -> Result<S2Times> {
    let mut times = S2Times::default();
    let empty = Arc::new(Vec::new());
    let mut last: Option<CropFrame> = None;
    for (k, plan) in cfg.frames.iter().enumerate() {
        fault::check(Stage::S2, k)?;
        let frame = match &last {
            Some(f) if f.plan.angle == plan.angle && f.plan.env == plan.env => CropFrame {
                plan: *plan,
                ..f.clone()
            },
            _ if plan.angle == 0.0 => CropFrame {
                plan: *plan,
                normals: empty.clone(),
                mask: empty.clone(),
                source: true,
                residual: None,
                mesh: None,
                table: None,
            },
            _ if cfg.bounces == Bounces::Copy => CropFrame {
                plan: *plan,
                normals: empty.clone(),
                mask: empty.clone(),
                source: false,
                residual: None,
                mesh: None,
                table: None,
            },
            _ => {
                let t = Instant::now();
                let bg = crop_background(
                    scene,
                    pivot,
                    plan.angle,
                    cfg.fov,
                    &envs[plan.env],
                    cfg.params.exposure,
                )?;
                let copy = crop_copy(crop.image, crop.mask, &bg);
                let r = nets
                    .appearance(&copy, &bg, crop.mask, plan.angle)
                    .with_context(|| format!("appearance network at {}°", plan.angle))?;
                times.appearance += t.elapsed();
                CropFrame {
                    plan: *plan,
                    normals: empty.clone(),
                    mask: empty.clone(),
                    source: false,
                    residual: Some(Arc::new(r)),
                    mesh: None,
                    table: None,
                }
            }
        };
        last = Some(frame.clone());
        if tx.send(frame).is_err() {
            break; // the renderer stopped; its error (or the encoder's) is the one to report
        }
    }
    Ok(times)
}

/// The "s2" stage of a [`Bounces::Layers`] clip: the layered S1 once per clip (run on the photo
/// and on its mirror, averaged), its layers made a valid stack (`src/layers/predicted.rs`) and
/// meshed in the crop's window of the source view; every frame gets the one mesh.
fn layers_stage(
    nets: &Networks,
    cfg: &ClipConfig,
    geo: &OutputGeometry,
    crop: &Crop,
    tx: Sender<CropFrame>,
) -> Result<S2Times> {
    let mut times = S2Times::default();
    let t = Instant::now();
    fault::check(Stage::S1, 0)?;
    // The network and its mirrored run averaged: better layers on every measure for one more
    // run (`models/README.md`, "Mirrored and averaged").
    let source = &geo.source;
    let pred = nets
        .s1_layers_mirror_mean(crop.image, crop.mask, &geo.window.rays(source, SIZE))
        .context("layered S1")?;
    // Nothing more is asked of the network: its plan would otherwise stay resident through
    // the tracing, the clip's peak (`benches/README.md`, "The layered clip's memory").
    nets.release_layers();
    let (layers, _) = crate::layers::predicted::to_layers(&pred, crop.mask, SIZE)?;
    let (shape, _) =
        mesh_crop_layers(&layers, source, &geo.window).context("meshing the predicted layers")?;
    let mesh = Arc::new(shape);
    times.s1 = t.elapsed();
    let empty = Arc::new(Vec::new());
    for (k, plan) in cfg.frames.iter().enumerate() {
        fault::check(Stage::S2, k)?;
        let frame = CropFrame {
            plan: *plan,
            normals: empty.clone(),
            mask: empty.clone(),
            source: plan.angle == 0.0,
            residual: None,
            mesh: Some(mesh.clone()),
            table: None,
        };
        if tx.send(frame).is_err() {
            break; // the renderer stopped; its error (or the encoder's) is the one to report
        }
    }
    Ok(times)
}

/// The "s2" stage of a [`Bounces::Revolution`] clip: the fitted solid's exits traced once per
/// IoR at the source view about its axis (an IoR sweep traces once per value; every other clip
/// once), handed to every frame. [`ClipConfig::spp`] rays in each silhouette pixel, one in the
/// others: four in every pixel bought 0.7 dB for 3.3× the trace (`docs/revolution.md`,
/// "Samples and exits").
fn revolution_stage(
    cfg: &ClipConfig,
    geo: &OutputGeometry,
    tx: Sender<CropFrame>,
) -> Result<S2Times> {
    let mut times = S2Times::default();
    let (solid, keep) = cfg
        .revolution
        .as_ref()
        .ok_or_else(|| anyhow!("internal: a revolution clip without its fitted solid"))?;
    // The model's one-time step, as S1 is the paper's.
    fault::check(Stage::S1, 0)?;
    let shape = solid.shape();
    let source = &geo.source;
    let empty = Arc::new(Vec::new());
    let mut traced: Option<(f32, Arc<ExitTable>)> = None;
    for (k, plan) in cfg.frames.iter().enumerate() {
        fault::check(Stage::S2, k)?;
        let table = match &traced {
            Some((ior, t)) if *ior == plan.ior => t.clone(),
            _ => {
                let t = Instant::now();
                let table = Arc::new(ExitTable::trace(
                    &shape,
                    source,
                    plan.ior,
                    Samples {
                        edge: cfg.spp,
                        inside: 1,
                    },
                    *keep,
                    cfg.threads,
                ));
                times.trace += t.elapsed();
                traced = Some((plan.ior, table.clone()));
                table
            }
        };
        let frame = CropFrame {
            plan: *plan,
            normals: empty.clone(),
            mask: empty.clone(),
            source: plan.angle == 0.0,
            residual: None,
            mesh: None,
            table: Some(table),
        };
        if tx.send(frame).is_err() {
            break; // the renderer stopped; its error (or the encoder's) is the one to report
        }
    }
    Ok(times)
}

/// How a clip's frames trace the layers: branches under 0.2 of the path's weight, and paths
/// past 4 interfaces, read the environment along their direction instead of being followed
/// (`Faint::Environment`). Measured on the predicted layers it costs nothing (one object per
/// family and the 6 mesh files, `layer_ceiling --predicted --layer-trace …`: 14.59 dB at
/// |θ| ≥ 3° against 14.60 with the ground truth's 0.01 and 32, at 13.1 rays per object pixel
/// instead of 22.8), and it is what makes the traced clip fit its budget; on *true* layers
/// it gives up about 2.5 dB (`docs/experiments/2026-12-layered-scene-model.md`, "What a layered frame costs"), the next thing to buy
/// back once the networks' layers are good enough for it to show.
pub const CLIP_TRACE_MIN_WEIGHT: f32 = 0.2;
/// See [`CLIP_TRACE_MIN_WEIGHT`].
pub const CLIP_TRACE_DEPTH: u32 = 4;

/// One frame traced through the layers' mesh, every bounce; the background where no ray can
/// meet the object comes from the rendering layer on `no_object` (background normal maps of
/// the frame's size), vectorised: a sixth of a traced frame's time was its background rays.
fn trace_frame(
    mesh: &MeshShape,
    camera: &Camera,
    env: &EnvMap,
    cfg: &ClipConfig,
    plan: &FramePlan,
    no_object: &NormalMaps,
) -> Result<Frame> {
    let p = TraceParams {
        ior: plan.ior,
        max_depth: CLIP_TRACE_DEPTH,
        min_weight: CLIP_TRACE_MIN_WEIGHT,
        level: env.level_for_footprint(camera.pixel_footprint_rad()),
        faint: Faint::Environment,
    };
    let mut background = Frame::new(cfg.width, cfg.height);
    render(
        &RenderInputs::new(no_object, camera, env, ShadeParams::new(plan.ior, 1.0)?),
        &mut background,
        cfg.threads,
    )?;
    let mut rgb =
        render_radiance_over(mesh, camera, env, &p, cfg.spp, cfg.threads, &background.rgb)?.rgb;
    for x in &mut rgb {
        *x *= cfg.params.exposure;
    }
    // No TIR shading in a traced frame: every path is followed, none is flagged.
    Ok(Frame {
        width: cfg.width,
        height: cfg.height,
        rgb,
        err: background.err,
    })
}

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

/// The "render" stage: per frame the crop's normals pasted into the frame and the rendering
/// layer (or, with [`Bounces::All`], the background and the photo's pixels moved over it).
/// Stops quietly when the encoder has gone or the "s2" stage has finished.
fn render_stage(
    envs: &[EnvMap],
    cfg: &ClipConfig,
    geo: &OutputGeometry,
    rx: Receiver<CropFrame>,
    tx: Sender<Frame>,
) -> Result<Duration> {
    let mut spent = Duration::ZERO;
    let all = cfg.bounces.moves_the_photo();
    // A traced frame's background comes from the rendering layer on these (made once).
    let traced = matches!(cfg.bounces, Bounces::Layers | Bounces::Revolution);
    let no_object = if traced {
        NormalMaps::background(cfg.width, cfg.height)
    } else {
        NormalMaps::background(0, 0)
    };
    let source = &geo.source;
    for (k, f) in rx.iter().enumerate() {
        fault::check(Stage::Render, k)?;
        let t = Instant::now();
        let camera = geo
            .cameras
            .get(k)
            .context("internal: more frames than planned")?;
        if let Some(table) = &f.table {
            let frame = table.frame(
                Some(&no_object),
                camera,
                source,
                &envs[f.plan.env],
                cfg.params,
                cfg.threads,
            )?;
            spent += t.elapsed();
            if tx.send(frame).is_err() {
                break; // the encoder stopped; its error is the one to report
            }
            continue;
        }
        if let Some(mesh) = &f.mesh {
            let frame = trace_frame(mesh, camera, &envs[f.plan.env], cfg, &f.plan, &no_object)?;
            spent += t.elapsed();
            if tx.send(frame).is_err() {
                break; // the encoder stopped; its error is the one to report
            }
            continue;
        }
        // With every bounce from the photo the renderer draws only the background.
        let normals = if all {
            NormalMaps::background(cfg.width, cfg.height)
        } else {
            paste(
                &geo.window,
                &f.normals,
                &f.mask,
                cfg.width,
                cfg.height,
                f.source.then_some(&geo.mask[..]),
            )
        };
        let params = ShadeParams {
            ior: f.plan.ior,
            ..cfg.params
        };
        let mut frame = Frame::new(cfg.width, cfg.height);
        render(
            &RenderInputs::new(&normals, camera, &envs[f.plan.env], params),
            &mut frame,
            cfg.threads,
        )?;
        if all {
            transfer(
                &mut frame,
                &geo.photo,
                &geo.mask,
                f.residual.as_deref().map(|r| &r[..]),
                &geo.window,
            );
        }
        spent += t.elapsed();
        if tx.send(frame).is_err() {
            break; // the encoder stopped; its error is the one to report
        }
    }
    Ok(spent)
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
    let (window, mask, photo) = output_geometry(scene, cfg.width, cfg.height, all);
    // A solid of revolution turns about its own axis: on it, every view sees the same glass.
    let pivot = match (&cfg.revolution, cfg.bounces) {
        (Some((solid, _)), Bounces::Revolution) => {
            Vec3::new(solid.profile.axis.x, 0.0, solid.profile.axis.y)
        }
        _ => scene.pivot(cfg.fov)?,
    };
    let cameras = cfg
        .frames
        .iter()
        .map(|f| scene.view(pivot, f.angle, cfg.width, cfg.height, cfg.fov))
        .collect::<Result<_>>()?;
    let geo = OutputGeometry {
        window,
        mask,
        photo,
        pivot,
        source: scene.view(pivot, 0.0, cfg.width, cfg.height, cfg.fov)?,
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

#[cfg(test)]
mod tests {
    use super::*;

    fn plans(angles: &[f32]) -> Vec<FramePlan> {
        angles
            .iter()
            .map(|&angle| FramePlan {
                angle,
                ior: 1.5,
                env: 0,
            })
            .collect()
    }

    #[test]
    fn the_decoder_calls_are_the_keys_in_the_order_first_needed() {
        let step = KeyStep::new(2.0, "--s2-step").unwrap();
        let clip: Vec<f32> = (-9..=9).map(|a| a as f32).collect();
        // The odd degrees are keys; the even ones blend the keys either side; 0° is S1's.
        let odd: Vec<f32> = (-9..=9).filter(|a| a % 2 != 0).map(|a| a as f32).collect();
        assert_eq!(decoder_calls(&plans(&clip), step), odd);
        // Without keys: every angle but the source's, once.
        let own: Vec<f32> = clip.iter().copied().filter(|&a| a != 0.0).collect();
        assert_eq!(decoder_calls(&plans(&clip), None), own);
        // A repeated angle (an IoR sweep) is one call; the source view none.
        assert_eq!(decoder_calls(&plans(&[4.0, 4.0, 4.0]), None), vec![4.0]);
        assert!(decoder_calls(&plans(&[0.0, 0.0]), step).is_empty());
    }

    #[test]
    fn a_key_decoded_again_after_it_left_the_kept_ones_is_called_again() {
        let step = KeyStep::new(2.0, "--s2-step").unwrap();
        // Out to 9° and back: the keys near 0° were dropped on the way out.
        let angles: Vec<f32> = (1..=9).chain((1..9).rev()).map(|a| a as f32).collect();
        let calls = decoder_calls(&plans(&angles), step);
        assert_eq!(&calls[..5], &[1.0, 3.0, 5.0, 7.0, 9.0]);
        // Back at 2°, 1° is decoded again, which drops 3° (the oldest kept) just before it is
        // asked for too.
        assert_eq!(&calls[5..], &[1.0, 3.0]);
    }
}
