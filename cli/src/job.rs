//! The validated clip job: [`ClipJob`] and its `TryFrom<&ClipArgs>`, with the checks it
//! calls and the defaults it fills in — everything about `tnvs IN --mask M --env E -o OUT` that
//! can be checked before a file is read. It is kept apart from [`crate::clip`], which reads
//! the inputs and runs the clip, so that what a user may type is settled in one place and
//! nothing here touches a file but to check the output's clash with an input.
//!
//! Where each value a user gives is checked — once, each with its range in the message:
//!
//! | value | checked by | when |
//! |---|---|---|
//! | `IN` | `decode::decode_linear_rows` (format from the content, decoder limits), [`check_photo_size`](crate::inputs::check_photo_size) (declared size against the output's) | [`load_scene`](crate::inputs::load_scene) |
//! | `--mask` | [`load_scene`](crate::inputs::load_scene) (same size as `IN`), `crop::CropWindow::from_mask` (not empty, not the whole frame) | [`load_scene`](crate::inputs::load_scene) |
//! | `--env` | `envmap::load_for_footprint` (readable, sanitised, not black) | [`load_envs`](crate::inputs::load_envs) |
//! | `-o`, `--format` | `args::parse_output` (`encode::spec::Format::parse`, `OutputSpec::from_name`, `agrees_with`, `check_target`), `check_frames` | [`ClipJob::try_from`] |
//! | `--angles` | `args::parse_range`, then ±45° | [`ClipJob::try_from`] |
//! | `--ior` | `args::parse_iors` → `quantity::Ior::new` | [`ClipJob::try_from`] |
//! | `--fov` | `quantity::FieldOfView::new` | [`ClipJob::try_from`] |
//! | `--elevation` | `camera::Elevation::new` (±45°) | [`ClipJob::try_from`] |
//! | `--fps`, `--threads`, `--infer-threads`, sweeps against `--bounces all`, frame count | here | [`ClipJob::try_from`] |
//! | `--exposure` | `quantity::Exposure::new` | [`ClipJob::try_from`] |
//! | the exposure made without `--exposure` | `scene::auto_exposure` (blames the map or the photo) | [`run`](crate::clip::run), before the output is opened |
//! | `--size` | `args::parse_size` | [`ClipJob::try_from`] |
//! | `--spp` | here (1 to [`MAX_SPP`]), then `quantity::SamplesPerPixel::new` | [`ClipJob::try_from`] |
//!
//! A value the library checks comes back as a typed `tnvs::Error`, which
//! [`Flagged::flagged`](crate::flagged::Flagged::flagged) names by its flag.
//!
//! What the pipeline receives is validated once per clip, held in types only a check builds
//! (`quantity::{Ior, Exposure, FieldOfView, SamplesPerPixel}`, `camera::Elevation`):
//! `render::ShadeParams` (IoR, exposure, TIR) and one `camera::Camera` per frame are built before the stages start; the
//! library's constructors keep their own invariants for other callers.

use crate::args::{parse_iors, parse_range, parse_size, DEFAULT_VIEWS, MAX_FRAMES};
use crate::flagged::Flagged;
use crate::flags::{ClipArgs, ModelArg};
use anyhow::{bail, ensure, Context, Result};
use std::path::{Path, PathBuf};
use tnvs::camera::Elevation;
use tnvs::encode::spec::OutputSpec;
use tnvs::key_angles::{KeyStep, DEFAULT_STEP_DEG};
use tnvs::pipeline::{Bounces, FramePlan};
use tnvs::quantity::{Exposure, FieldOfView, SamplesPerPixel};
use tnvs::render::TirShading;

/// Samples in a traced frame's silhouette pixels by default (`--bounces layers`); the
/// others take one at their centre.
pub const DEFAULT_CLIP_SPP: usize = 4;

/// The scene model without `--model` or `--bounces`: `auto`, the revolution model where the
/// mask is a solid of revolution's and its fit holds, copy (or for sweeps the layers)
/// elsewhere; on the test split it is above copy in every glassware family on PSNR, SSIM and
/// FLIP (`docs/revolution.md`, "Choosing a model").
pub const DEFAULT_MODEL: ModelArg = ModelArg::Auto;

/// The most `--spp`.
pub const MAX_SPP: usize = 64;

/// A validated clip job.
#[derive(Debug, Clone)]
pub struct ClipJob {
    pub input: String,
    pub mask: Option<PathBuf>,
    pub envs: Vec<PathBuf>,
    pub output: OutputSpec,
    pub frames: Vec<FramePlan>,
    pub fps: f32,
    pub fov: FieldOfView,
    pub exposure: Option<Exposure>,
    pub size: Option<(usize, usize)>,
    pub tir: TirShading,
    /// The scene model asked for (`--model`, or `--bounces`'s spelling of one).
    pub model: ModelArg,
    /// Samples in each silhouette pixel of a traced frame (`--model revolution`, `layers`).
    pub spp: SamplesPerPixel,
    /// `--bounces 2`: the S2 decoder's key-angle step (`None`: every angle).
    pub s2_step: Option<KeyStep>,
    pub threads: usize,
    pub no_ffmpeg: bool,
    /// The photo stands in for its own map where it saw it (`tnvs::envmap::photo`).
    pub photo_env: bool,
    /// How the photo's map is lined up with the photo (`--env-rotate`).
    pub env_rotate: crate::args::EnvRotate,
    /// `--elevation`, checked; `None`: estimated where the revolution model may be taken.
    pub elevation: Option<Elevation>,
    pub ffmpeg_gif: bool,
    pub quiet: bool,
    pub json: bool,
}

impl TryFrom<&ClipArgs> for ClipJob {
    type Error = anyhow::Error;

    fn try_from(a: &ClipArgs) -> Result<Self> {
        let Some(input) = a.input.clone() else {
            bail!("expected an input photo: tnvs IN --mask MASK --env ENV -o OUT (see tnvs --help)")
        };
        let Some(out) = &a.output else {
            bail!("{input}: expected an output, -o OUT (.gif, .mp4, frames/%03d.png, or - with --format)")
        };
        let output = crate::args::parse_output(out, a.format.as_deref())?;
        let fov = FieldOfView::new(a.fov).flagged()?;
        ensure!(
            a.fps.is_finite() && a.fps > 0.0 && a.fps <= 120.0,
            "--fps: expected a frame rate in (0, 120], got {}",
            a.fps
        );
        let exposure = a.exposure.map(Exposure::new).transpose().flagged()?;
        ensure!(
            a.threads <= 1024,
            "--threads: expected at most 1024, got {}",
            a.threads
        );
        ensure!(
            (1..=64).contains(&a.infer_threads),
            "--infer-threads: expected 1 to 64, got {}",
            a.infer_threads
        );
        let size = a
            .size
            .as_deref()
            .map(|s| parse_size("--size", s))
            .transpose()?;
        let iors = parse_iors(&a.ior)?;
        let angles = parse_range(
            "--angles",
            a.angles.as_deref().unwrap_or(DEFAULT_VIEWS),
            DEFAULT_VIEWS,
            MAX_FRAMES,
        )?;
        let n_envs = a.env.len().max(1);
        ensure!(
            iors.len() == 1 || n_envs == 1,
            "--ior with several values and --env given several times: expected one sweep at a time"
        );
        let sweep = iors.len() > 1 || n_envs > 1;
        let model = a
            .bounces
            .map(ModelArg::of_bounces)
            .or(a.model)
            .unwrap_or(DEFAULT_MODEL);
        let bounces = model.fixed();
        if a.s2_step.is_some() {
            ensure!(
                bounces == Some(Bounces::Two),
                "--s2-step: applies to the S2 decoder of --model paper (--bounces 2); the other scene models run no per-angle network"
            );
        }
        let s2_step = if bounces == Some(Bounces::Two) {
            KeyStep::new(a.s2_step.unwrap_or(DEFAULT_STEP_DEG), "--s2-step")?
        } else {
            None
        };
        if let Some(spp) = a.spp {
            ensure!(
                !matches!(bounces, Some(Bounces::Two | Bounces::All | Bounces::Copy)),
                "--spp: applies to traced frames (--model revolution, layers or auto); the other scene models sample each pixel once"
            );
            ensure!(
                (1..=MAX_SPP).contains(&spp),
                "--spp: expected 1 to {MAX_SPP} samples, got {spp}"
            );
        }
        ensure!(
            bounces != Some(Bounces::Copy) || !sweep,
            "--model copy shows the photo's own pixels, which have one refractive index and one environment; \
             an IoR sweep (--ior with several values) or a relighting sequence (several --env) needs --model layers, paper or auto"
        );
        ensure!(
            bounces != Some(Bounces::All) || !sweep,
            "--bounces all shows the photo's own light, which has one refractive index and one environment; \
             an IoR sweep (--ior with several values) or a relighting sequence (several --env) needs --bounces 2 or --bounces layers"
        );
        ensure!(
            !sweep || a.angles.is_none() || angles.len() == 1,
            "--angles: an IoR sweep or a relighting sequence is shown at one view; expected one angle such as --angles 5, got {:?}",
            a.angles.as_deref().unwrap_or("")
        );
        let mut frames: Vec<FramePlan> = if iors.len() > 1 {
            let angle = if a.angles.is_some() { angles[0] } else { 0.0 };
            iors.iter()
                .map(|&ior| FramePlan { angle, ior, env: 0 })
                .collect()
        } else if n_envs > 1 {
            let angle = if a.angles.is_some() { angles[0] } else { 0.0 };
            (0..n_envs)
                .map(|env| FramePlan {
                    angle,
                    ior: iors[0],
                    env,
                })
                .collect()
        } else {
            angles
                .iter()
                .map(|&angle| FramePlan {
                    angle,
                    ior: iors[0],
                    env: 0,
                })
                .collect()
        };
        // A solid of revolution looks the same from every angle: the revolution model (and
        // `auto`, which may choose it) takes a whole turntable; the networks' models do not.
        if bounces.is_some() {
            check_network_angles(&frames)?;
        }
        if a.pingpong && frames.len() > 2 {
            let back: Vec<FramePlan> = frames[1..frames.len() - 1].iter().rev().copied().collect();
            frames.extend(back);
        }
        output.check_frames(frames.len()).context("-o")?;
        if let OutputSpec::Gif(p) | OutputSpec::Mp4(p) | OutputSpec::Still { path: p, .. } = &output
        {
            let mut inputs: Vec<(&str, &Path)> = vec![("the input photo", Path::new(&input))];
            inputs.extend(a.mask.iter().map(|m| ("the mask", m.as_path())));
            inputs.extend(a.env.iter().map(|e| ("an environment map", e.as_path())));
            check_not_an_input(p, &inputs)?;
        }
        ensure!(
            frames.len() <= MAX_FRAMES,
            "the clip would have {} frames; at most {} are allowed",
            frames.len(),
            MAX_FRAMES
        );
        Ok(ClipJob {
            input,
            mask: a.mask.clone(),
            envs: a.env.clone(),
            output,
            frames,
            fps: a.fps,
            fov,
            exposure,
            size,
            tir: a.tir.into(),
            model,
            // Within 1..=MAX_SPP, checked above.
            spp: SamplesPerPixel::new(a.spp.unwrap_or(DEFAULT_CLIP_SPP)).flagged()?,
            s2_step,
            threads: a.threads,
            no_ffmpeg: a.no_ffmpeg,
            photo_env: !a.no_photo_env,
            env_rotate: crate::args::parse_env_rotate(&a.env_rotate)?,
            elevation: a.elevation.map(Elevation::new).transpose().flagged()?,
            ffmpeg_gif: a.ffmpeg_gif,
            quiet: a.quiet,
            json: a.json,
        })
    }
}

/// Fails when `output` is one of the job's inputs (the same file, by any path): writing it
/// would destroy what is read (issue "Reliability, second round", item 4).
pub fn check_not_an_input(output: &Path, inputs: &[(&str, &Path)]) -> Result<()> {
    let Ok(out) = std::fs::canonicalize(output) else {
        return Ok(());
    }; // not there yet: no clash
    for (what, p) in inputs {
        if std::fs::canonicalize(p).is_ok_and(|q| q == out) {
            bail!(
                "-o {}: that is also {what}; writing it would destroy it: expected another output",
                output.display()
            );
        }
    }
    Ok(())
}
/// The networks were trained within ±9°: beyond ±45° is refused for the models that run them.
pub(crate) fn check_network_angles(frames: &[FramePlan]) -> Result<()> {
    for f in frames {
        ensure!(
            f.angle.abs() <= 45.0,
            "--angles: {}° is beyond ±45°, far outside the ±9° the networks were trained for (only --model revolution turns further)",
            f.angle
        );
    }
    Ok(())
}
