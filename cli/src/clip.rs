//! `tnvs IN --mask M --env E -o OUT`: the validated job ([`ClipJob`], everything checked that
//! can be checked before a file is read), the inputs it reads ([`load_scene`], [`load_envs`] of
//! [`crate::inputs`]) and settles ([`crate::lineup`]: the camera's elevation, the map's
//! rotation, the photo as its own map), and [`run`], which hands them to the pipeline and
//! returns a [`Summary`].
//!
//! Where each value a user gives is checked — once, each with its range in the message:
//!
//! | value | checked by | when |
//! |---|---|---|
//! | `IN` | `decode::decode_linear_rows` (format from the content, decoder limits), [`check_photo_size`](crate::inputs::check_photo_size) (declared size against the output's) | [`load_scene`] |
//! | `--mask` | [`load_scene`] (same size as `IN`), `crop::CropWindow::from_mask` (not empty, not the whole frame) | [`load_scene`] |
//! | `--env` | `envmap::load_for_footprint` (readable, sanitised, not black) | [`load_envs`] |
//! | `-o`, `--format` | `args::parse_output` (`encode::spec::Format::parse`, `OutputSpec::from_name`, `agrees_with`, `check_target`), `check_frames` | [`ClipJob::try_from`] |
//! | `--angles` | `args::parse_range`, then ±45° | [`ClipJob::try_from`] |
//! | `--ior` | `args::parse_iors` → `render::check_ior` | [`ClipJob::try_from`] |
//! | `--fov` | `camera::check_fov` | [`ClipJob::try_from`] |
//! | `--elevation` | `camera::Elevation::new` (±45°) | [`ClipJob::try_from`] |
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
use crate::inputs::{load_envs, load_scene};
use crate::model::{choose, Choice, Request};
use anyhow::{bail, ensure, Context, Result};
use std::path::{Path, PathBuf};
use tnvs::camera::Elevation;
use tnvs::encode::clip::{open_sink_with, Encoders};
use tnvs::encode::spec::OutputSpec;
use tnvs::envmap::EnvMap;
use tnvs::infer::Networks;
use tnvs::key_angles::{KeyStep, DEFAULT_STEP_DEG};
use tnvs::pipeline::{run_clip, Bounces, ClipConfig, FramePlan, Timings};
use tnvs::render::{ShadeParams, TirShading};
use tnvs::scene::{auto_exposure, Scene};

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

/// The context of an exposure made without `--exposure` that cannot be used (the library's
/// message blames the map or the photo, and asks for an exposure: this names the flag).
pub const WITHOUT_EXPOSURE: &str =
    "without --exposure the map is matched to the photo (give --exposure to set one)";

/// The flags to name when a clip of `bounces` fails for a graph the networks do not hold (the
/// library's message names the file and the folder).
fn missing_graph(bounces: Bounces, nets: &Networks) -> Option<&'static str> {
    match bounces {
        Bounces::All if !nets.has_appearance() => Some(
            "--bounces all (--model photo) needs the appearance network: use --bounces 2, \
             or --models with a folder that has it",
        ),
        Bounces::Layers if !nets.has_layers() => Some(
            "--bounces layers (--model layers) needs the layered S1: use --bounces 2, \
             or --models with a folder that has it",
        ),
        _ => None,
    }
}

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
        let output = crate::args::parse_output(out, a.format.as_deref())?;
        tnvs::camera::check_fov(a.fov).context("--fov")?;
        ensure!(
            a.fps.is_finite() && a.fps > 0.0 && a.fps <= 120.0,
            "--fps: expected a frame rate in (0, 120], got {}",
            a.fps
        );
        if let Some(e) = a.exposure {
            tnvs::render::check_exposure(e).context("--exposure")?;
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
        crate::lineup::refine_elevation(&mut scene, &envs[0], job.fov, &mut elevation)?;
    }
    let env_rotation = crate::lineup::line_up(
        &scene,
        &mut envs,
        &job.envs,
        job.env_rotate,
        job.fov,
        job.quiet,
    )?;
    let exposure = match job.exposure {
        Some(e) => e,
        None => {
            let env_name = job.envs.first().map_or_else(
                || "the default environment".to_string(),
                |p| p.display().to_string(),
            );
            let (e, note) = auto_exposure(&scene, &envs[0], job.fov, &job.input, &env_name)
                .context(WITHOUT_EXPOSURE)?;
            if let Some(note) = note.filter(|_| !job.quiet) {
                crate::say!("tnvs: note: {note} (--exposure)");
            }
            e
        }
    };
    let params = ShadeParams::new(job.frames[0].ior, exposure)?.with_tir(job.tir);
    let from_photo = if job.photo_env {
        crate::lineup::photo_as_environment(
            &scene,
            &mut envs[0],
            &job.frames,
            job.fov,
            exposure,
            (width, height),
        )?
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

/// The photo camera's elevation for the job: `--elevation`, or estimated where the revolution
/// model may be taken ([`crate::lineup::set_elevation`]).
fn photo_elevation(scene: &mut Scene, job: &ClipJob) -> serde_json::Value {
    let revolution = matches!(job.model, ModelArg::Auto | ModelArg::Revolution);
    crate::lineup::set_elevation(
        scene,
        job.elevation,
        revolution,
        job.fov,
        job.threads,
        job.quiet,
    )
}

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
    let timings = run_clip(&scene, &envs, nets, &cfg, sink, progress).map_err(|e| {
        match missing_graph(choice.bounces, nets) {
            Some(flags) => e.context(flags),
            None => e,
        }
    })?;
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
