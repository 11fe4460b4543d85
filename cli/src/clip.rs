//! `tnvs IN --mask M --env E -o OUT`, once the job is validated ([`ClipJob`], in
//! [`crate::job`], with the table of where each value is checked): the inputs it reads
//! ([`load_scene`], [`load_envs`] of [`crate::inputs`]) and settles ([`crate::lineup`]: the
//! camera's elevation, the map's rotation, the photo as its own map), and [`run`], which hands
//! them to the pipeline and returns a [`Summary`].

use crate::flags::ModelArg;
use crate::inputs::{load_envs, load_scene};
use crate::job::check_network_angles;
pub use crate::job::{check_not_an_input, ClipJob, DEFAULT_CLIP_SPP, DEFAULT_MODEL, MAX_SPP};
use crate::model::{choose, Choice, Request};
use anyhow::{ensure, Context, Result};
use tnvs::encode::clip::{open_sink_with, Encoders};
use tnvs::encode::spec::OutputSpec;
use tnvs::envmap::EnvMap;
use tnvs::infer::Networks;
use tnvs::pipeline::{run_clip, Bounces, ClipConfig, Timings};
use tnvs::quantity::Exposure;
use tnvs::render::ShadeParams;
use tnvs::scene::{auto_exposure, Scene};

/// Exits kept per pixel by the revolution model (`docs/revolution.md`, "Samples and exits").
pub const REVOLUTION_EXITS: usize = 8;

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

/// What a finished clip reports.
#[derive(Debug, Clone)]
pub struct Summary {
    pub output: String,
    pub frames: usize,
    pub width: usize,
    pub height: usize,
    pub exposure: Exposure,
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
    /// Where the directions the object hid in the photo were filled from: `"map"` (it is the
    /// photo's room: it matches the photo's background at least
    /// [`MIN_MATCH_OF_ITS_ROOM`](crate::lineup::MIN_MATCH_OF_ITS_ROOM) as taken, or was given
    /// as the photo's own) or `"photo"` (its surroundings carried over the object and past the
    /// frame); `None` with `--no-photo-env`.
    pub hidden_from: Option<&'static str>,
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
            "exposure": self.exposure.get(),
            "model": self.model.to_json(),
            "background_from_photo": self.from_photo,
            "hidden_directions_from": self.hidden_from,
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
    exposure: Exposure,
    params: ShadeParams,
    from_photo: Vec<f64>,
    hidden_from: Option<&'static str>,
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
                scene.finest_footprint(width, height, job.fov.degrees())?,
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
        crate::lineup::refine_elevation(&mut scene, &envs[0], job.fov.degrees(), &mut elevation)?;
    }
    let (env_rotation, taken_match) = crate::lineup::line_up(
        &scene,
        &mut envs,
        &job.envs,
        job.env_rotate,
        job.fov.degrees(),
        job.quiet,
    )?;
    let exposure = match job.exposure {
        Some(e) => e,
        None => {
            let env_name = job.envs.first().map_or_else(
                || "the default environment".to_string(),
                |p| p.display().to_string(),
            );
            let (e, note) =
                auto_exposure(&scene, &envs[0], job.fov.degrees(), &job.input, &env_name)
                    .context(WITHOUT_EXPOSURE)?;
            if let Some(note) = note.filter(|_| !job.quiet) {
                crate::say!("tnvs: note: {note} (--exposure)");
            }
            e
        }
    };
    let params = ShadeParams::new(job.frames[0].ior, exposure).with_tir(job.tir);
    // The directions the object hid: from the map where it is the photo's room (it matches
    // the photo's background as taken, or was turned or kept as the user said); from the
    // photo's own surroundings where it is not, or where there is no map but the default sky.
    let hidden_from_photo = job.envs.is_empty()
        || taken_match.is_some_and(|m| m < crate::lineup::MIN_MATCH_OF_ITS_ROOM);
    let (from_photo, hidden_from) = if job.photo_env {
        let (shares, filled) = crate::lineup::photo_as_environment(
            &scene,
            &mut envs[0],
            &job.frames,
            job.fov.degrees(),
            exposure,
            (width, height),
            hidden_from_photo,
        )?;
        (shares, Some(if filled { "photo" } else { "map" }))
    } else {
        (Vec::new(), None)
    };
    Ok(Inputs {
        scene,
        envs,
        width,
        height,
        exposure,
        params,
        from_photo,
        hidden_from,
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
        job.fov.degrees(),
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
        hidden_from,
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
        fov: job.fov.degrees(),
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
        return Err(tnvs::Error::StdoutClosed.into());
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
        hidden_from,
        env_rotation,
        elevation,
    })
}
