//! `tnvs IN --mask M --env E -o OUT`: the validated job ([`ClipJob`], everything checked that
//! can be checked before a file is read), the inputs it reads ([`load_scene`], [`load_envs`]),
//! and [`run`], which hands them to the pipeline and returns a [`Summary`]; `tnvs normals`
//! ([`NormalsJob`]) likewise.
//!
//! Where each value a user gives is checked — once, each with its range in the message:
//!
//! | value | checked by | when |
//! |---|---|---|
//! | `IN` | `decode::decode_linear_rows` (format from the content, decoder limits), [`check_photo_size`] (declared size against the output's) | [`load_scene`] |
//! | `--mask` | [`load_scene`] (same size as `IN`), `crop::CropWindow::from_mask` (not empty, not the whole frame) | [`load_scene`] |
//! | `--env` | `envmap::load_for_footprint` (readable, sanitised, not black) | [`load_envs`] |
//! | `-o`, `--format` | `encode::spec::OutputSpec::parse`, `check_frames` | [`ClipJob::try_from`] |
//! | `--angles` | `args::parse_range`, then ±45° | [`ClipJob::try_from`] |
//! | `--ior` | `args::parse_iors` → `render::check_ior` | [`ClipJob::try_from`] |
//! | `--fov` | `camera::check_fov` | [`ClipJob::try_from`] |
//! | `--fps`, `--threads`, `--infer-threads`, sweeps against `--bounces all`, frame count | here | [`ClipJob::try_from`] |
//! | `--exposure` | `render::check_exposure` | [`ClipJob::try_from`] |
//! | the exposure made without `--exposure` | `scene::auto_exposure` (blames the map or the photo) | [`run`], before the output is opened |
//! | `--size` | `args::parse_size` | [`ClipJob::try_from`] |
//!
//! What the pipeline receives is validated once per clip: `render::ShadeParams` (IoR,
//! exposure, TIR) and one `camera::Camera` per frame are built before the stages start; the
//! library's constructors keep their own invariants for other callers.

use crate::args::{parse_iors, parse_range, parse_size, DEFAULT_VIEWS, MAX_FRAMES};
use crate::flags::{ClipArgs, ModelArg, TirArg};
use crate::model::{choose, Choice, Request};
use anyhow::{bail, ensure, Context, Result};
use std::io::Read;
use std::path::{Path, PathBuf};
use tnvs::camera::Elevation;
use tnvs::crop::CropWindow;
use tnvs::encode::clip::{open_sink_with, Encoders};
use tnvs::encode::spec::OutputSpec;
use tnvs::envmap::{self, EnvMap};
use tnvs::infer::Networks;
use tnvs::key_angles::{KeyStep, DEFAULT_STEP_DEG};
use tnvs::pipeline::{run_clip, Bounces, ClipConfig, FramePlan, Timings};
use tnvs::render::{ShadeParams, TirShading};
use tnvs::scene::{auto_exposure, Scene};

/// Size of the embedded default environment (the procedural sky of `envmap::procedural`:
/// made by the program, so nothing downloaded is embedded).
pub const DEFAULT_ENV_SIZE: (usize, usize) = (512, 256);

/// Samples in a traced frame's silhouette pixels by default (`--bounces layers`); the
/// others take one at their centre.
pub const DEFAULT_CLIP_SPP: usize = 4;

/// The scene model without `--model` or `--bounces`: `auto`, the revolution model where it
/// should beat copy, copy (or for sweeps the layers) elsewhere; on the test split it is at or
/// above copy in every glassware family on PSNR, SSIM and FLIP (`docs/revolution.md`,
/// "Choosing a model").
pub const DEFAULT_MODEL: ModelArg = ModelArg::Auto;

/// Exits kept per pixel by the revolution model (`docs/revolution.md`, "Samples and exits").
pub const REVOLUTION_EXITS: usize = 8;

/// The most `--spp`.
pub const MAX_SPP: usize = 64;

/// The most bytes read from standard input.
const STDIN_LIMIT: u64 = 1 << 30;

/// A validated clip job.
#[derive(Debug, Clone)]
pub struct ClipJob {
    pub input: String,
    pub mask: Option<PathBuf>,
    pub envs: Vec<PathBuf>,
    pub output: OutputSpec,
    pub frames: Vec<FramePlan>,
    pub fps: f32,
    pub fov: f32,
    pub exposure: Option<f32>,
    pub size: Option<(usize, usize)>,
    pub tir: TirShading,
    /// The scene model asked for (`--model`, or `--bounces`'s spelling of one).
    pub model: ModelArg,
    /// Samples in each silhouette pixel of a traced frame (`--model revolution`, `layers`).
    pub spp: usize,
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
        let output = OutputSpec::parse(out, a.format.as_deref())?;
        tnvs::camera::check_fov(a.fov)?;
        ensure!(
            a.fps.is_finite() && a.fps > 0.0 && a.fps <= 120.0,
            "--fps: expected a frame rate in (0, 120], got {}",
            a.fps
        );
        if let Some(e) = a.exposure {
            tnvs::render::check_exposure(e)?;
        }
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
        output.check_frames(frames.len())?;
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
        let tir = match a.tir {
            TirArg::Drop => TirShading::Drop,
            TirArg::ReflectInside => TirShading::ReflectInside,
        };
        Ok(ClipJob {
            input,
            mask: a.mask.clone(),
            envs: a.env.clone(),
            output,
            frames,
            fps: a.fps,
            fov: a.fov,
            exposure: a.exposure,
            size,
            tir,
            model,
            spp: a.spp.unwrap_or(DEFAULT_CLIP_SPP),
            s2_step,
            threads: a.threads,
            no_ffmpeg: a.no_ffmpeg,
            photo_env: !a.no_photo_env,
            env_rotate: crate::args::parse_env_rotate(&a.env_rotate)?,
            elevation: a
                .elevation
                .map(Elevation::new)
                .transpose()
                .context("--elevation")?,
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

/// `--ffmpeg-gif` asks for ffmpeg's GIF encoder: without ffmpeg that is an error, not a quiet
/// fall-back to the built-in one (issue "Reliability, second round", item 5).
fn check_ffmpeg_gif(job: &ClipJob, encoders: &Encoders) -> Result<()> {
    let gif = matches!(
        job.output,
        OutputSpec::Gif(_) | OutputSpec::Stdout(tnvs::encode::spec::Format::Gif)
    );
    ensure!(
        !(job.ffmpeg_gif && gif && encoders.ffmpeg.is_none()),
        "--ffmpeg-gif: ffmpeg was not found (beside tnvs or on PATH); install it, or drop --ffmpeg-gif to use the built-in GIF encoder"
    );
    Ok(())
}

/// The networks were trained within ±9°: beyond ±45° is refused for the models that run them.
fn check_network_angles(frames: &[FramePlan]) -> Result<()> {
    for f in frames {
        ensure!(
            f.angle.abs() <= 45.0,
            "--angles: {}° is beyond ±45°, far outside the ±9° the networks were trained for (only --model revolution turns further)",
            f.angle
        );
    }
    Ok(())
}

/// Reads standard input whole (at most [`STDIN_LIMIT`] bytes); `what` names it in errors.
fn read_stdin(what: &str) -> Result<Vec<u8>> {
    let mut bytes = Vec::new();
    std::io::stdin()
        .take(STDIN_LIMIT)
        .read_to_end(&mut bytes)
        .with_context(|| format!("{what}: cannot read standard input"))?;
    ensure!(
        !bytes.is_empty(),
        "{what}: standard input is empty; expected a PNG, JPEG, WebP or OpenEXR image"
    );
    Ok(bytes)
}

/// A coverage value in [0, 1]; NaN (which `f32::clamp` would keep) is 0.
fn unit(v: f32) -> f32 {
    if v >= 0.0 {
        v.min(1.0)
    } else {
        0.0
    }
}

/// The most photo pixels read for an output with fewer (`--size` smaller than the photo):
/// 48 Mpx, an 8000×6000 camera photo. A photo is held at about 20 bytes a pixel while it is
/// read (its linear RGB, the mask, and one decoded copy at its own bits a sample), so this
/// keeps a run near 1 GB however small the output; a larger output may read a photo as large
/// as itself. Checked against the size the file declares, before any pixel is decoded.
pub const PHOTO_PIXEL_BUDGET: usize = 48_000_000;

/// Refuses, before decoding, a photo with more pixels than [`PHOTO_PIXEL_BUDGET`] or the
/// output's own pixel count (`size`, the photo's size when `None`), whichever is larger.
pub fn check_photo_size(
    what: &str,
    (w, h): (usize, usize),
    size: Option<(usize, usize)>,
) -> Result<()> {
    let pixels = w.saturating_mul(h);
    let out = size.map_or(pixels, |(a, b)| a.saturating_mul(b));
    let limit = PHOTO_PIXEL_BUDGET.max(out);
    if pixels <= limit {
        return Ok(());
    }
    let s = (limit as f64 / pixels as f64).sqrt();
    let (sw, sh) = (
        ((w as f64 * s).floor() as usize).max(1),
        ((h as f64 * s).floor() as usize).max(1),
    );
    let size = size.map_or_else(String::new, |(a, b)| format!(" at --size {a}x{b}"));
    bail!(
        "{what}: the photo is {w}×{h} ({:.1} Mpx), more than this output needs{size}; tnvs reads photos of up to {:.1} Mpx ({PHOTO_PIXEL_BUDGET} pixels, or the output's own count when larger), so that memory follows the output; scale the photo and its mask down (e.g. to {sw}×{sh}) or ask for a larger --size",
        pixels as f64 / 1e6,
        limit as f64 / 1e6
    )
}

/// The photo and its mask as a [`Scene`]. `input` is a path or `-` (standard input); the mask
/// is `mask`'s first channel (undoing the sRGB decoding of 8/16-bit files: a mask is data) or,
/// without one, the photo's alpha. `--mask -` reads the mask from standard input, which works
/// only when the photo comes from a file. Non-finite or negative photo values (an EXR can hold
/// them) are replaced where they are read and reported on stderr unless `quiet`, so nothing
/// later (the crop, the exposure) computes with them. `size` is the output's size when it is
/// not the photo's: a photo far larger is refused before it is decoded ([`check_photo_size`]),
/// and so is a mask file that declares another size than the photo.
pub fn load_scene(
    input: &str,
    mask: Option<&Path>,
    quiet: bool,
    size: Option<(usize, usize)>,
) -> Result<Scene> {
    use tnvs::decode::{declared_size, declared_size_bytes, decode_linear_rows, Input};
    tnvs::fault::check(tnvs::fault::Stage::Decode, 0)
        .with_context(|| format!("{input}: cannot decode"))?;
    let stdin_photo = if input == "-" {
        Some(read_stdin("-")?)
    } else {
        None
    };
    let photo_input = match &stdin_photo {
        Some(bytes) => Input::Bytes(bytes, "standard input"),
        None => Input::File(Path::new(input)),
    };
    let declared = match photo_input {
        Input::Bytes(bytes, _) => declared_size_bytes(bytes),
        Input::File(path) => declared_size(path)?,
    };
    if let Some(d) = declared {
        check_photo_size(input, d, size)?;
    }
    let mask_from_stdin = mask.is_some_and(|m| m.as_os_str() == "-");
    ensure!(
        !(mask_from_stdin && input == "-"),
        "--mask -: standard input already carries the photo (IN is -); expected a mask file, or no --mask to use the photo's alpha"
    );
    // The photo's linear RGB, and its alpha only when it is the mask.
    let (mut rgb, mut alpha) = (Vec::new(), Vec::new());
    let (w, h, has_alpha) = decode_linear_rows(photo_input, &mut |r, a| {
        rgb.extend_from_slice(r);
        if mask.is_none() {
            alpha.extend_from_slice(a);
        }
    })?;
    drop(stdin_photo);
    let what = mask.map_or_else(
        || format!("{input} (alpha)"),
        |p| {
            if mask_from_stdin {
                "--mask - (standard input)".to_string()
            } else {
                p.display().to_string()
            }
        },
    );
    let replaced = tnvs::scene::sanitise_photo(&mut rgb);
    if replaced > 0 && !quiet {
        crate::say!("tnvs: warning: {input}: replaced {replaced} NaN, infinite or negative pixel value(s) (NaN and negative with 0, +Inf with the channel's largest finite value)");
    }
    let mismatch = |(mw, mh): (usize, usize)| {
        format!("{what}: the mask is {mw}×{mh} but {input} is {w}×{h}; expected the same size")
    };
    let mask = match mask {
        Some(path) => {
            let stdin_mask = if mask_from_stdin {
                Some(read_stdin("--mask -")?)
            } else {
                None
            };
            let (m_input, exr) = match &stdin_mask {
                Some(bytes) => (
                    Input::Bytes(bytes, &what),
                    tnvs::decode::is_exr_bytes(bytes),
                ),
                None => (Input::File(path), tnvs::decode::is_exr(path)?),
            };
            let declared = match m_input {
                Input::Bytes(bytes, _) => declared_size_bytes(bytes),
                Input::File(path) => declared_size(path)?,
            };
            if let Some(d) = declared.filter(|&d| d != (w, h)) {
                bail!("{}", mismatch(d));
            }
            let mut m = Vec::new();
            let (mw, mh, _) = decode_linear_rows(m_input, &mut |r, _| {
                m.extend(r.chunks_exact(3).map(|p| {
                    if exr {
                        unit(p[0])
                    } else {
                        tnvs::colour::linear_to_srgb(unit(p[0]))
                    }
                }));
            })?;
            ensure!((mw, mh) == (w, h), "{}", mismatch((mw, mh)));
            m
        }
        None => {
            ensure!(
                has_alpha,
                "{input}: no --mask given and the image has no alpha channel; expected a mask (--mask m.png) or an image with the object in its alpha"
            );
            alpha.iter().map(|&a| unit(a)).collect::<Vec<f32>>()
        }
    };
    let window = CropWindow::from_mask(&mask, w, h, &what)?;
    Ok(Scene {
        width: w,
        height: h,
        rgb,
        mask,
        window,
        elevation: Elevation::LEVEL,
    })
}

/// The environment maps (the embedded procedural sky when none is given), without the mip
/// levels finer than `footprint_rad` (see [`Scene::finest_footprint`]), which nothing reads;
/// sanitised texels are reported on stderr unless `quiet`.
pub fn load_envs(paths: &[PathBuf], quiet: bool, footprint_rad: f32) -> Result<Vec<EnvMap>> {
    if paths.is_empty() {
        let (w, h) = DEFAULT_ENV_SIZE;
        return Ok(vec![envmap::procedural::test_sky(w, h)]);
    }
    paths
        .iter()
        .map(|p| {
            let (env, sanitized) = envmap::load_for_footprint(p, footprint_rad)?;
            if let Some(msg) = sanitized.warning(&p.display().to_string()) {
                if !quiet {
                    crate::say!("tnvs: {msg}");
                }
            }
            Ok(env)
        })
        .collect()
}

/// What a finished clip reports.
#[derive(Debug, Clone)]
pub struct Summary {
    pub output: String,
    pub frames: usize,
    pub width: usize,
    pub height: usize,
    pub exposure: f32,
    /// Reading the inputs (from the start of the run).
    pub decode_s: f64,
    /// Loading the networks, before the run (0 when the caller did not time it, as in a batch).
    /// Only `--bounces 2` loads its graphs here (with the embedded networks S1 only: the S2
    /// halves finish loading beside the run's start, inside the S2 stage's time if it waits); the other scene models load theirs when their
    /// stage first runs, inside that stage's time (`infer::Options::two_bounce`).
    pub networks_s: f64,
    pub timings: Timings,
    /// The scene model the clip rendered, and why.
    pub model: Choice,
    /// Per frame, the share of its pixels whose direction the photo supplied
    /// (`tnvs::envmap::photo`); empty with `--no-photo-env`.
    pub from_photo: Vec<f64>,
    /// How the photo's map was turned (`--env-rotate`), for `--json`.
    pub env_rotation: serde_json::Value,
    /// The photo camera's elevation and where it came from (`--elevation`), for `--json`.
    pub elevation: serde_json::Value,
}

impl Summary {
    pub fn to_json(&self) -> serde_json::Value {
        let t = &self.timings;
        serde_json::json!({
            "output": self.output,
            "frames": self.frames,
            "size": [self.width, self.height],
            "exposure": self.exposure,
            "model": self.model.to_json(),
            "background_from_photo": self.from_photo,
            "env_rotation": self.env_rotation,
            "elevation": self.elevation,
            "seconds": {
                "decode": self.decode_s,
                "networks": self.networks_s,
                "s1": t.s1.as_secs_f64(),
                "s2": t.s2.as_secs_f64(),
                "appearance": t.appearance.as_secs_f64(),
                "trace": t.trace.as_secs_f64(),
                "render": t.render.as_secs_f64(),
                "encode": t.encode.as_secs_f64(),
                "first_frame": t.first_frame.as_secs_f64(),
                "pipeline": t.total.as_secs_f64(),
            },
        })
    }
}

/// What a clip reads and computes from its inputs before any network runs.
struct Inputs {
    scene: Scene,
    envs: Vec<EnvMap>,
    width: usize,
    height: usize,
    exposure: f32,
    params: ShadeParams,
    from_photo: Vec<f64>,
    env_rotation: serde_json::Value,
    elevation: serde_json::Value,
}

/// Reads the job's inputs. Everything computed from them (the exposure, the shading
/// parameters) is checked here, before the output is opened.
fn read_inputs(job: &ClipJob) -> Result<Inputs> {
    let (scene, envs, width, height) = std::thread::scope(|s| -> Result<_> {
        // Without --env the default sky (13 ms to make) is made while the photo is read: it
        // needs nothing from it, and the second core is free then.
        let sky = job
            .envs
            .is_empty()
            .then(|| s.spawn(|| load_envs(&[], job.quiet, 0.0)));
        let scene = load_scene(&job.input, job.mask.as_deref(), job.quiet, job.size)?;
        let (width, height) = job.size.unwrap_or((scene.width, scene.height));
        let envs = match sky {
            Some(h) => h.join().map_err(|_| {
                anyhow::anyhow!("internal: the thread making the default environment panicked")
            })??,
            None => load_envs(
                &job.envs,
                job.quiet,
                scene.finest_footprint(width, height, job.fov)?,
            )?,
        };
        Ok((scene, envs, width, height))
    })?;
    let (mut scene, mut envs) = (scene, envs);
    let mut elevation = photo_elevation(&mut scene, job);
    if elevation["how"] == "estimated"
        && !job.envs.is_empty()
        && job.env_rotate == crate::args::EnvRotate::Auto
    {
        refine_elevation(&mut scene, &envs[0], job.fov, &mut elevation)?;
    }
    let env_rotation = line_up(&scene, &mut envs, job)?;
    let exposure = match job.exposure {
        Some(e) => e,
        None => {
            let env_name = job.envs.first().map_or_else(
                || "the default environment".to_string(),
                |p| p.display().to_string(),
            );
            let (e, note) = auto_exposure(&scene, &envs[0], job.fov, &job.input, &env_name)?;
            if let Some(note) = note.filter(|_| !job.quiet) {
                crate::say!("tnvs: note: {note}");
            }
            e
        }
    };
    let params = ShadeParams::new(job.frames[0].ior, exposure)?.with_tir(job.tir);
    let from_photo = if job.photo_env {
        photo_as_environment(&scene, &mut envs[0], job, exposure, (width, height))?
    } else {
        Vec::new()
    };
    Ok(Inputs {
        scene,
        envs,
        width,
        height,
        exposure,
        params,
        from_photo,
        env_rotation,
        elevation,
    })
}

/// Sets the photo camera's elevation: `--elevation` as given; otherwise, where the
/// revolution model may be taken, estimated from the glass's rim and base ellipses
/// (`tnvs::revolution::elevation`) when they decide it; otherwise level. Says which on stderr
/// (unless `quiet`) where it was estimated or could not be, and returns what `--json` reports.
fn photo_elevation(scene: &mut Scene, job: &ClipJob) -> serde_json::Value {
    let revolution = matches!(job.model, ModelArg::Auto | ModelArg::Revolution);
    set_elevation(
        scene,
        job.elevation,
        revolution,
        job.fov,
        job.threads,
        job.quiet,
    )
}

/// [`photo_elevation`] for any subcommand: `given`, or (where `estimate`) the estimate, or
/// level.
pub fn set_elevation(
    scene: &mut Scene,
    given: Option<Elevation>,
    estimate: bool,
    fov: f32,
    threads: usize,
    quiet: bool,
) -> serde_json::Value {
    if let Some(e) = given {
        scene.elevation = e;
        return serde_json::json!({ "degrees": e.degrees(), "how": "given" });
    }
    if !estimate {
        return serde_json::json!({ "degrees": 0.0, "how": "assumed", "why": "the model is not the revolution model, whose fit estimates it" });
    }
    let est =
        tnvs::revolution::elevation::estimate(&scene.mask, scene.width, scene.height, fov, threads);
    match est {
        Ok(e) if e.decided() => {
            scene.elevation = e.elevation;
            if !quiet {
                crate::say!(
                    "tnvs: the camera sits {:.1}° above the object's centre, estimated from its rim and base (outline {:.2} px off, level {:.2}); give --elevation to set it",
                    e.elevation.degrees(),
                    e.cap_error_px,
                    e.level_cap_error_px
                );
            }
            serde_json::json!({ "degrees": e.elevation.degrees(), "how": "estimated", "cap_error_px": e.cap_error_px, "level_cap_error_px": e.level_cap_error_px })
        }
        Ok(e) => {
            serde_json::json!({ "degrees": 0.0, "how": "assumed", "why": "the rim and base fit no elevation better than level", "cap_error_px": e.level_cap_error_px, "best_degrees": e.elevation.degrees() })
        }
        Err(refusal) => {
            let why = format!("not a solid of revolution's outline: {refusal}");
            if !quiet {
                crate::say!("tnvs: note: the camera is taken as level (elevation 0): {why}; give --elevation if it looked down");
            }
            serde_json::json!({ "degrees": 0.0, "how": "assumed", "why": why })
        }
    }
}

/// Refines an estimated elevation by the photo's map (as given): the outline's ellipses decide
/// it within about a degree (`docs/photo_env.md`, "The camera looks down"), and a degree is
/// 5 pixels of background at 320 px wide. Within ±[`REFINE_DEG`] of the estimate, the camera
/// whose background the map matches best is taken, where the map matches at all
/// ([`MIN_SCORE`](tnvs::envmap::align::MIN_SCORE): a map that must first be turned is left to
/// `--env-rotate auto`, whose pitch then absorbs what is left).
fn refine_elevation(
    scene: &mut Scene,
    env: &EnvMap,
    fov: f32,
    json: &mut serde_json::Value,
) -> Result<()> {
    use tnvs::envmap::align::{match_as_given, MIN_SCORE};
    let from = scene.elevation.degrees();
    let score = |deg: f32| -> Result<Option<f64>> {
        let camera = tnvs::camera::Camera::on_orbit(
            0.0,
            Elevation::new(deg)?,
            scene.width,
            scene.height,
            fov,
        )?;
        let view = tnvs::envmap::photo::PhotoView {
            rgb: &scene.rgb,
            mask: &scene.mask,
            camera: &camera,
        };
        Ok(match_as_given(env, &view))
    };
    let limit = tnvs::camera::MAX_ELEVATION_DEG;
    let (mut a, mut b) = (
        (from - REFINE_DEG).max(-limit),
        (from + REFINE_DEG).min(limit),
    );
    let Some(at_estimate) = score(from)? else {
        return Ok(());
    };
    // Golden section for the best match (the match is smooth in the tilt: a map lookup per ray).
    let g = 0.618_034f32;
    let (mut c, mut d) = (b - g * (b - a), a + g * (b - a));
    let value = |deg: f32| -> Result<f64> { Ok(score(deg)?.unwrap_or(f64::NEG_INFINITY)) };
    let (mut fc, mut fd) = (value(c)?, value(d)?);
    for _ in 0..12 {
        if fc > fd {
            (b, d, fd) = (d, c, fc);
            c = b - g * (b - a);
            fc = value(c)?;
        } else {
            (a, c, fc) = (c, d, fd);
            d = a + g * (b - a);
            fd = value(d)?;
        }
    }
    let (best, match_best) = if fc > fd { (c, fc) } else { (d, fd) };
    if match_best >= MIN_SCORE && match_best > at_estimate {
        scene.elevation = Elevation::new(best)?;
        json["degrees"] = best.into();
        json["from_outline_degrees"] = from.into();
        json["refined_by_map"] =
            serde_json::json!({ "match": match_best, "match_at_outline": at_estimate });
    }
    Ok(())
}

/// How far (degrees) the map may move an elevation the outline estimated.
const REFINE_DEG: f32 = 1.5;

/// Turns the photo's map (the first `--env`; the default sky is nobody's capture) as
/// `--env-rotate` says: given, or found from the photo's background (`tnvs::envmap::align`),
/// taken only where it matches clearly better than the map as given. Returns what `--json`
/// reports of it.
fn line_up(scene: &Scene, envs: &mut [EnvMap], job: &ClipJob) -> Result<serde_json::Value> {
    use crate::args::EnvRotate;
    use tnvs::envmap::align::{align, Rotation, MIN_SCORE};
    let angles = |r: &Rotation| serde_json::json!([r.yaw_deg, r.pitch_deg, r.roll_deg]);
    if job.envs.is_empty() {
        return Ok(serde_json::json!({ "how": "default sky" }));
    }
    let rotation = match job.env_rotate {
        EnvRotate::Off => return Ok(serde_json::json!({ "how": "off" })),
        EnvRotate::Given(r) => {
            envs[0] = r.apply(envs[0].clone())?;
            return Ok(serde_json::json!({ "how": "given", "yaw_pitch_roll": angles(&r) }));
        }
        EnvRotate::Auto => {
            let camera = scene.camera(job.fov)?;
            let view = tnvs::envmap::photo::PhotoView {
                rgb: &scene.rgb,
                mask: &scene.mask,
                camera: &camera,
            };
            align(&envs[0], &view)
        }
    };
    let Some(a) = rotation else {
        return Ok(
            serde_json::json!({ "how": "auto", "found": false, "why": "the photo shows too little background to line the map up" }),
        );
    };
    let mut v = serde_json::json!({ "how": "auto", "match": a.score, "match_as_given": a.as_given, "yaw_pitch_roll": angles(&a.rotation) });
    let name = job.envs[0].display();
    if a.score < MIN_SCORE {
        v["found"] = false.into();
        if !job.quiet {
            crate::say!("tnvs: note: {name} does not line up with the photo's background (best match {:.2}, under {MIN_SCORE}): taken as it is", a.score);
        }
    } else if a.score < a.as_given + MIN_GAIN {
        // Lined up already: kept exactly as it is.
        v["found"] = true.into();
        v["yaw_pitch_roll"] = angles(&Rotation::default());
    } else {
        v["found"] = true.into();
        envs[0] = a.rotation.apply(envs[0].clone())?;
        if !job.quiet {
            let r = a.rotation;
            crate::say!(
                "tnvs: {name} turned to line up with the photo: yaw {:.1}°, pitch {:.1}°, roll {:.1}° (match {:.2}, as given {:.2})",
                r.yaw_deg,
                r.pitch_deg,
                r.roll_deg,
                a.score,
                a.as_given
            );
        }
    }
    Ok(v)
}

/// A found rotation is taken only where it matches the photo this much better than the map as
/// given (correlation): a map already lined up stays exactly as it is.
const MIN_GAIN: f64 = 0.05;

/// Rebuilds the photo's own map (`env`: the first `--env`, or the default sky) with the photo
/// where it saw past the object (`tnvs::envmap::photo`), at the finest footprint the clip
/// reads; returns each frame's share of pixels the photo supplies. Other maps (relighting)
/// are not the photo's and stay as they are.
fn photo_as_environment(
    scene: &Scene,
    env: &mut EnvMap,
    job: &ClipJob,
    exposure: f32,
    (width, height): (usize, usize),
) -> Result<Vec<f64>> {
    use tnvs::envmap::photo::{with_photo, PhotoSource, PhotoView};
    let camera = scene.camera(job.fov)?;
    let view = PhotoView {
        rgb: &scene.rgb,
        mask: &scene.mask,
        camera: &camera,
    };
    let source = PhotoSource::new(&view);
    let (baked, _) = with_photo(
        env,
        &source,
        exposure,
        scene.finest_footprint(width, height, job.fov)?,
    );
    *env = baked;
    // Frames differ from the source view by a turn about +Y alone (the pivot moves only the
    // eye, which a distant map does not see), so each angle's share is the turned source's.
    let mut shares = Vec::with_capacity(job.frames.len());
    let mut last: Option<(f32, f64)> = None;
    for f in &job.frames {
        let share = match last {
            Some((a, s)) if a == f.angle && f.env == 0 => s,
            _ if f.env != 0 => 0.0,
            _ => {
                let cam = tnvs::camera::Camera::on_orbit(
                    f.angle,
                    scene.elevation,
                    width,
                    height,
                    job.fov,
                )?;
                source.share(&cam, SHARE_STEP)
            }
        };
        last = (f.env == 0).then_some((f.angle, share));
        shares.push(share);
    }
    Ok(shares)
}

/// Every `SHARE_STEP`-th pixel each way is tested for the `--json` share of the photo.
const SHARE_STEP: usize = 8;

/// Reads the job's inputs and makes the clip with networks already loaded (a batch loads
/// them once for all its clips). Loading them on a second thread while the inputs are read
/// was tried: no measurable gain (the photo and map take about 0.06 s beside the networks'
/// 0.17 s) and 6 MB more peak RSS (another allocator arena).
///
/// A layered clip's network is parsed on a second thread while the inputs are read and the
/// clip starts: its stage can do nothing before it, so the 55 ms were the clip's alone (the
/// stage waits for the parse if it gets there first). The parse is over before the pipeline
/// starts: the stage lets the network go once it has run it (`Networks::release_layers`), and
/// a parse still under way then would load it again for nothing. The stage's first step is
/// that network, so the wait costs the clip nothing.
pub fn run(job: &ClipJob, nets: &Networks, progress: &(dyn Fn(usize) + Sync)) -> Result<Summary> {
    let t0 = std::time::Instant::now();
    std::thread::scope(|s| {
        // If the thread cannot start, the stage parses the network itself.
        let prepare = (job.model.fixed() == Some(Bounces::Layers))
            .then(|| {
                std::thread::Builder::new()
                    .name("prepare".into())
                    .spawn_scoped(s, || nets.prepare_layers())
                    .ok()
            })
            .flatten();
        let inputs = read_inputs(job);
        if let Some(prepare) = prepare {
            // A panic there is the stage's to meet again (the graph's kept failure).
            let _ = prepare.join();
        }
        make(job, inputs?, nets, t0.elapsed().as_secs_f64(), progress)
    })
}

/// Opens the output and runs the pipeline on read inputs.
fn make(
    job: &ClipJob,
    inputs: Inputs,
    nets: &Networks,
    decode_s: f64,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<Summary> {
    let Inputs {
        scene,
        envs,
        width,
        height,
        exposure,
        params,
        from_photo,
        env_rotation,
        elevation,
    } = inputs;
    let sweep = job
        .frames
        .iter()
        .any(|f| f.ior != job.frames[0].ior || f.env != 0);
    let photo_env = (!job.envs.is_empty()).then(|| (&envs[0], exposure));
    let angles: Vec<f32> = job.frames.iter().map(|f| f.angle).collect();
    let request = Request {
        model: job.model,
        scene: &scene,
        photo_env,
        fov: job.fov,
        ior: job.frames[0].ior,
        sweep,
        angles: &angles,
        threads: job.threads,
    };
    let choice = choose(&request)?;
    if choice.bounces != Bounces::Revolution {
        check_network_angles(&job.frames)?;
    }
    if !job.quiet && job.model.fixed().is_none() {
        crate::say!("tnvs: model {}: {}", choice.name(), choice.reason);
        if let Some(why) = &choice.refused {
            crate::say!("tnvs: note: not the revolution model: {why}");
        }
    }
    if !job.quiet && !scene.elevation.is_level() && choice.uses_networks() {
        crate::say!(
            "tnvs: warning: the camera sits {} above the object, and the {} model's networks were trained with it level: outside what they were trained on",
            scene.elevation,
            choice.name()
        );
    }
    let cfg = ClipConfig {
        frames: job.frames.clone(),
        fov: job.fov,
        params,
        width,
        height,
        threads: job.threads,
        bounces: choice.bounces,
        spp: job.spp,
        s2_step: job.s2_step,
        revolution: choice.solid.clone().map(|s| (s, REVOLUTION_EXITS)),
    };
    let encoders = if job.no_ffmpeg {
        Encoders::declined()
    } else {
        Encoders::for_output(&job.output, job.ffmpeg_gif)
    };
    check_ffmpeg_gif(job, &encoders)?;
    let sink = open_sink_with(&job.output, width, height, job.fps, &encoders)?;
    let timings = run_clip(&scene, &envs, nets, &cfg, sink, progress)?;
    if matches!(job.output, OutputSpec::Stdout(_)) && tnvs::encode::output::stdout_reader_gone() {
        return Err(tnvs::encode::StdoutClosed.into());
    }
    Ok(Summary {
        output: job.output.target(),
        frames: job.frames.len(),
        width,
        height,
        exposure,
        decode_s,
        networks_s: 0.0,
        timings,
        model: choice,
        from_photo,
        env_rotation,
        elevation,
    })
}

/// A validated `tnvs normals` job.
#[derive(Debug, Clone)]
pub struct NormalsJob {
    pub input: String,
    pub mask: Option<PathBuf>,
    /// The view to predict, degrees within ±45 (0: the photo's, S1 only).
    pub angle: f32,
    pub fov: f32,
    pub output: PathBuf,
    pub quiet: bool,
}

impl TryFrom<&crate::flags::NormalsArgs> for NormalsJob {
    type Error = anyhow::Error;

    fn try_from(a: &crate::flags::NormalsArgs) -> Result<Self> {
        tnvs::camera::check_fov(a.fov)?;
        ensure!(
            a.angle.is_finite() && a.angle.abs() <= 45.0,
            "--angle: expected degrees within ±45, got {}",
            a.angle
        );
        ensure!(
            a.output
                .extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("exr")),
            "{}: expected an output ending in .exr",
            a.output.display()
        );
        Ok(NormalsJob {
            input: a.input.clone(),
            mask: a.mask.clone(),
            angle: a.angle,
            fov: a.fov,
            output: a.output.clone(),
            quiet: a.quiet,
        })
    }
}

/// `tnvs normals`: S1's normal maps (or S1 + S2's at `--angle`) at the photo's size, in the
/// project's normal-map EXR, so that `tnvs shade` renders them.
pub fn write_normals(a: &NormalsJob, nets: &Networks) -> Result<()> {
    let scene = load_scene(&a.input, a.mask.as_deref(), a.quiet, None)?;
    let (image, mask) = scene.crop();
    let n1 = nets.s1(&image, &mask).context("S1")?;
    let (normals, cmask, source) = if a.angle == 0.0 {
        (n1, mask, true)
    } else {
        let f = nets.s2_encode(&n1, &mask).context("S2 encoder")?;
        let (n, m) = nets.s2_decode(&f, a.angle).context("S2 decoder")?;
        (n, m, false)
    };
    let maps = tnvs::scene::paste_normals(&scene, &normals, &cmask, source);
    maps.write_exr(&a.output, &[])?;
    if !a.quiet {
        crate::say!(
            "tnvs normals: wrote {} ({}×{}, view {}°)",
            a.output.display(),
            scene.width,
            scene.height,
            a.angle
        );
    }
    Ok(())
}
