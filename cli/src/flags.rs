//! Command-line definitions (clap derive; the doc comments are the help text) and their
//! conversion, once, into validated configurations. Nothing here reads a file.

use crate::flagged::Flagged;
use anyhow::{ensure, Result};
use clap::{Args, Parser, Subcommand, ValueEnum};
use std::path::PathBuf;
use tnvs::camera::DEFAULT_FOV_DEG;
use tnvs::encode::still::StillFormat;
use tnvs::pipeline::Bounces;
use tnvs::quantity::{Exposure, FieldOfView, Ior, SamplesPerPixel};
use tnvs::render::{MathMode, ShadeParams, TirShading, DEFAULT_IOR};

/// Novel views of a transparent object from a single photo:
/// `tnvs in.png --mask m.png --env room.exr -o out.gif`.
#[derive(Debug, Parser)]
#[command(name = "tnvs", version, about, long_about = None, args_conflicts_with_subcommands = true)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
    #[command(flatten)]
    pub clip: ClipArgs,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Render one view from a normal-map EXR with the two-bounce rendering layer.
    Shade(ShadeArgs),
    /// Write the predicted normal maps (S1, or S1 + S2 at --angle) as a normal-map EXR.
    Normals(NormalsArgs),
    /// Run many clips from a job file, the networks loaded once.
    Batch(BatchArgs),
    /// Fit a solid of revolution to the photo and write it as a mesh (.obj, .ply or .glb).
    Mesh(MeshArgs),
}

#[derive(Debug, Args)]
pub struct MeshArgs {
    /// The photo (PNG, JPEG, WebP, EXR, or - for standard input).
    pub input: String,
    /// The object's mask; default: the photo's alpha.
    #[arg(long)]
    pub mask: Option<PathBuf>,
    /// The environment map the photo was taken in: the inside (solid, hollow, ring) is then
    /// fitted against the photo; without it the typical vessel is taken.
    #[arg(long)]
    pub env: Option<PathBuf>,
    /// Horizontal field of view of the photo, degrees.
    #[arg(long, default_value_t = DEFAULT_FOV_DEG)]
    pub fov: f32,
    /// Degrees the photo's camera sits above the object's centre (within ±45); default:
    /// estimated from the glass's rim and base, else 0.
    #[arg(long, allow_negative_numbers = true)]
    pub elevation: Option<f32>,
    /// Refractive index of the glass (the fit's, and the .glb material's).
    #[arg(long, default_value_t = DEFAULT_IOR)]
    pub ior: f32,
    /// Linear factor on the map's radiance; default: the map made as bright as the photo's
    /// background.
    #[arg(long)]
    pub exposure: Option<f32>,
    /// Segments around the axis.
    #[arg(long, default_value_t = 256)]
    pub segments: usize,
    /// Output mesh: .obj, .ply or .glb (glTF with a clear-glass material), in world units,
    /// +Y up, the orbit's centre at the origin; or .exr, the fitted solid's layer file at the
    /// photo's view (read by `tnvs shade`).
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
    #[arg(short, long)]
    pub quiet: bool,
}

/// The main job: a clip of novel views (or an IoR sweep, or a relighting sequence).
#[derive(Debug, Clone, Args)]
pub struct ClipArgs {
    /// The photo: PNG, JPEG, WebP or OpenEXR; `-` reads standard input.
    pub input: Option<String>,
    /// The object's mask (white on black, same size as the photo; `-` reads it from standard
    /// input when the photo is a file); default: the photo's alpha.
    #[arg(long)]
    pub mask: Option<PathBuf>,
    /// Environment map(s) to render in (equirectangular EXR/HDR/PNG/JPEG); several give a
    /// relighting sequence at one view; default: an embedded procedural sky.
    #[arg(long)]
    pub env: Vec<PathBuf>,
    /// Output: .gif, .mp4, frames/%03d.png, frames/%03d.exr (linear), view.png or view.exr
    /// (one view), or - (with --format).
    #[arg(short = 'o', long = "output")]
    pub output: Option<String>,
    /// Format on standard output (-o -): gif, mp4 or png.
    #[arg(long)]
    pub format: Option<String>,
    /// View angles START:END:STEP in degrees (or one angle); frame k is START + k·STEP.
    #[arg(long, allow_hyphen_values = true)]
    pub angles: Option<String>,
    /// Play the angles forward then back (a seamless loop).
    #[arg(long)]
    pub pingpong: bool,
    /// Frames per second.
    #[arg(long, default_value_t = 12.0)]
    pub fps: f32,
    /// Refractive index; several (1.3,1.5,1.7) or a range (1.2:1.8:0.1) sweep it at one view.
    #[arg(long, default_value_t = DEFAULT_IOR.to_string())]
    pub ior: String,
    /// Horizontal field of view of the photo, degrees.
    #[arg(long, default_value_t = DEFAULT_FOV_DEG)]
    pub fov: f32,
    /// Degrees the photo's camera sits above the object's centre (within ±45; the orbit keeps
    /// that height); default: estimated from a glass's rim and base, else 0.
    #[arg(long, allow_negative_numbers = true)]
    pub elevation: Option<f32>,
    /// Linear factor on the rendered radiance; default: the environment made as bright as the
    /// photo's background.
    #[arg(long)]
    pub exposure: Option<f32>,
    /// Output size WIDTHxHEIGHT (default: the photo's).
    #[arg(long)]
    pub size: Option<String>,
    /// Shading of total-internal-reflection pixels.
    #[arg(long, value_enum, default_value_t = TirArg::ReflectInside)]
    pub tir: TirArg,
    /// Light inside the object: `2`, the rendering layer (two refractions and a reflection, on
    /// the predicted normals, any environment); `all`, the photo's own appearance moved to each
    /// view by the appearance network (every bounce; --env must be where the photo was taken);
    /// `layers`, the layered S1's interfaces traced with every bounce, any environment.
    #[arg(long, value_enum, conflicts_with = "model")]
    pub bounces: Option<BouncesArg>,
    /// Scene model: `auto` (default) fits a solid of revolution where the photo is glassware and
    /// the fit holds, else takes the model measured best for the request (and says which, and
    /// why); `revolution`, `layers`, `paper` (= `--bounces 2`), `photo` (= `--bounces all`).
    #[arg(long, value_enum)]
    pub model: Option<ModelArg>,
    /// Samples in each silhouette pixel of a traced frame (`--model revolution`, `layers`).
    #[arg(long)]
    pub spp: Option<usize>,
    /// `--bounces 2`: the S2 decoder at key angles this many degrees apart (odd multiples of
    /// half of it), each frame between two keys blended from them; 0 = the decoder at every
    /// frame's angle (the paper's way). Default 4.
    #[arg(long, allow_negative_numbers = true)]
    pub s2_step: Option<f32>,
    /// Threads for rendering and inference (0 = one per core).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Threads for the networks' matrix products (they run beside the renderer).
    #[arg(long, default_value_t = 1)]
    pub infer_threads: usize,
    /// Folder with s1.onnx, s2_encoder.onnx, s2_decoder.onnx to use instead of the embedded ones.
    #[arg(long)]
    pub models: Option<PathBuf>,
    /// Never run ffmpeg (MP4 then fails; GIF and sequences need no ffmpeg).
    #[arg(long)]
    pub no_ffmpeg: bool,
    /// Read the photo's map (the first --env, or the default sky) only from the map: by
    /// default the photo itself stands in for it in every direction it saw past the object.
    #[arg(long)]
    pub no_photo_env: bool,
    /// How the photo's map (the first --env) is turned to line up with the photo: `auto`
    /// (found from the photo's background), `off`, or `YAW[,PITCH,ROLL]` in degrees.
    #[arg(long, default_value = "auto")]
    pub env_rotate: String,
    /// GIF through ffmpeg's palettegen/paletteuse instead of the built-in encoder (measured
    /// about 2× slower for the same clip: benches/clip_speed.py).
    #[arg(long, conflicts_with = "no_ffmpeg")]
    pub ffmpeg_gif: bool,
    /// No progress and no notes on stderr (errors still).
    #[arg(short, long)]
    pub quiet: bool,
    /// Print a JSON summary (frames, timings per stage, output): on stdout, or on stderr when
    /// the clip itself goes to stdout.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct NormalsArgs {
    /// The photo (PNG, JPEG, WebP, EXR, or - for standard input).
    pub input: String,
    /// The object's mask; default: the photo's alpha.
    #[arg(long)]
    pub mask: Option<PathBuf>,
    /// Predict the normals at this view (S1 + S2); 0 = the photo's view (S1 only).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub angle: f32,
    /// Horizontal field of view of the photo, degrees.
    #[arg(long, default_value_t = DEFAULT_FOV_DEG)]
    pub fov: f32,
    /// Models folder (default: embedded).
    #[arg(long)]
    pub models: Option<PathBuf>,
    /// Output normal-map EXR (N1, N2, mask), readable by `tnvs shade`.
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
    #[arg(short, long)]
    pub quiet: bool,
}

#[derive(Debug, Args)]
pub struct BatchArgs {
    /// Job file: one job per line, tab-separated `input mask env output [options]` (`-` for
    /// no mask / the default environment; options as on the command line); `#` comments.
    #[arg(value_name = "JOBS.tsv")]
    pub file: PathBuf,
    /// Jobs run at once.
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    /// Run only slice I of N (1-based, `I/N`): lines I, I+N, I+2N, … of the job file.
    #[arg(long)]
    pub shard: Option<String>,
    /// Models folder (default: embedded).
    #[arg(long)]
    pub models: Option<PathBuf>,
    #[arg(short, long)]
    pub quiet: bool,
}

/// `--bounces`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum BouncesArg {
    /// The paper's two-bounce rendering layer on S1 + S2's normals.
    #[value(name = "2")]
    Two,
    /// The photo's appearance at each view: copy plus the appearance network's residual.
    All,
    /// The layered scene model: the layered S1's interfaces, traced with every bounce.
    Layers,
}

/// `--model`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ModelArg {
    /// The revolution model where the photo is glassware and the fit holds, else the model
    /// measured best for the request.
    Auto,
    /// A solid of revolution fitted to the photo, traced once, looked up per frame.
    Revolution,
    /// The layered scene model (`--bounces layers`).
    Layers,
    /// The paper's two-bounce rendering layer on S1 + S2's normals (`--bounces 2`).
    Paper,
    /// The photo's own light moved to each view (`--bounces all`).
    Photo,
    /// The photo's object pixels over each view's background, nothing moved (no network).
    Copy,
}

impl ModelArg {
    /// The model a `--bounces` spelling names.
    pub fn of_bounces(b: BouncesArg) -> ModelArg {
        match b {
            BouncesArg::Two => ModelArg::Paper,
            BouncesArg::All => ModelArg::Photo,
            BouncesArg::Layers => ModelArg::Layers,
        }
    }

    /// The pipeline's model for a fixed choice (`None` for `auto` and `revolution`, which
    /// need the photo first).
    pub fn fixed(self) -> Option<Bounces> {
        match self {
            ModelArg::Paper => Some(Bounces::Two),
            ModelArg::Photo => Some(Bounces::All),
            ModelArg::Copy => Some(Bounces::Copy),
            ModelArg::Layers => Some(Bounces::Layers),
            ModelArg::Auto | ModelArg::Revolution => None,
        }
    }
}

/// What total-internal-reflection (M_err) pixels are shaded with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum TirArg {
    /// Reflection only, refracted term dropped (the paper's choice).
    Drop,
    /// Follow the internally reflected ray out of the object (measured closer to ray tracing).
    ReflectInside,
}

impl From<TirArg> for TirShading {
    fn from(t: TirArg) -> TirShading {
        match t {
            TirArg::Drop => TirShading::Drop,
            TirArg::ReflectInside => TirShading::ReflectInside,
        }
    }
}

#[derive(Debug, Clone, Args)]
pub struct ShadeArgs {
    /// Normal-map EXR (N1.X N1.Y N1.Z N2.X N2.Y N2.Z mask.Y, camera space of the view at
    /// --angle) or layer file (mask.Y, L1.Z L1.NX L1.NY L1.NZ, …: the source view, traced to
    /// the view at --angle); which one is recognised by the channels (see --model).
    pub normals: PathBuf,
    /// Environment map: OpenEXR, Radiance .hdr, PNG or JPEG (equirectangular).
    #[arg(long)]
    pub env: PathBuf,
    /// View angle on the orbit, degrees (a normal-map file's normals are in this view's camera
    /// space; a layer file is the view at 0° and is traced to this one).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub angle: f32,
    /// Refractive index of the object.
    #[arg(long, default_value_t = DEFAULT_IOR)]
    pub ior: f32,
    /// Horizontal field of view, degrees.
    #[arg(long, default_value_t = DEFAULT_FOV_DEG)]
    pub fov: f32,
    /// Linear factor applied to the rendered radiance before writing.
    #[arg(long, default_value_t = 1.0)]
    pub exposure: f32,
    /// Rotation of the environment map about +Y, degrees.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub yaw: f32,
    /// Shading of total-internal-reflection pixels by the rendering layer (normal-map files;
    /// default reflect-inside). A layer file is traced with TIR followed exactly.
    #[arg(long, value_enum)]
    pub tir: Option<TirArg>,
    // No `--bounces`: shade renders a scene model; `--bounces all` carries a photo's
    // appearance, and shade has no photo.
    /// Use libm atan2/acos instead of the ≤ 6e-7 rad polynomials (the rendering layer).
    #[arg(long)]
    pub exact_math: bool,
    /// Which scene model the file is read as: `auto` (a layer file if it has L1.Z, else a
    /// normal-map file), `normals` (the rendering layer on N1/N2), `layers` (the layered tracer).
    #[arg(long, value_enum, default_value_t = ShadeModel::Auto)]
    pub model: ShadeModel,
    /// Samples in every pixel of a traced layer file (1 to 1024; default 4, as the dataset).
    #[arg(long)]
    pub spp: Option<usize>,
    /// Worker threads (0 = one per core).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Output image: .exr (linear RGB + err.Y) or .png (8-bit sRGB).
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
    /// Print nothing but errors.
    #[arg(short, long)]
    pub quiet: bool,
}

/// How `tnvs shade` reads its file (`--model`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ShadeModel {
    /// A layer file if it has `L1.Z`, else a normal-map file.
    Auto,
    /// The rendering layer on the file's N1/N2 (the paper's two bounces).
    Normals,
    /// The layered tracer on the file's layers (every bounce).
    Layers,
}

/// Samples per pixel of a traced layer file unless `--spp` says otherwise (the dataset's).
pub const DEFAULT_LAYER_SPP: usize = 4;

/// A validated `tnvs shade` job.
#[derive(Debug, Clone)]
pub struct ShadeConfig {
    pub model: ShadeModel,
    /// Flags that only the rendering layer honours, named if given (refused for layer files).
    pub rendering_layer_flags: Vec<&'static str>,
    /// `--spp` if given (refused for normal-map files).
    pub spp: Option<SamplesPerPixel>,
    pub normals: PathBuf,
    pub env: PathBuf,
    pub angle: f32,
    pub fov: FieldOfView,
    pub yaw: f32,
    pub params: ShadeParams,
    pub threads: usize,
    pub output: PathBuf,
    pub quiet: bool,
}

impl TryFrom<ShadeArgs> for ShadeConfig {
    type Error = anyhow::Error;

    fn try_from(a: ShadeArgs) -> Result<Self> {
        ensure!(
            a.angle.is_finite(),
            "--angle: expected a finite number of degrees, got {}",
            a.angle
        );
        ensure!(
            a.yaw.is_finite(),
            "--yaw: expected a finite number of degrees, got {}",
            a.yaw
        );
        let fov = FieldOfView::new(a.fov).flagged()?;
        ensure!(
            a.threads <= 1024,
            "--threads: expected at most 1024, got {}",
            a.threads
        );
        StillFormat::from_path(&a.output)?;
        if let Some(n) = a.spp {
            ensure!(
                (1..=1024).contains(&n),
                "--spp: expected 1 to 1024 samples per pixel, got {n}"
            );
        }
        let spp = a.spp.map(SamplesPerPixel::new).transpose().flagged()?;
        let tir = a.tir.unwrap_or(TirArg::ReflectInside).into();
        let math = if a.exact_math {
            MathMode::Exact
        } else {
            MathMode::Fast
        };
        let params = ShadeParams::new(
            Ior::new(a.ior).flagged()?,
            Exposure::new(a.exposure).flagged()?,
        )
        .with_tir(tir)
        .with_math(math);
        let mut rendering_layer_flags = Vec::new();
        if a.tir.is_some() {
            rendering_layer_flags.push("--tir");
        }
        if a.exact_math {
            rendering_layer_flags.push("--exact-math");
        }
        Ok(ShadeConfig {
            model: a.model,
            rendering_layer_flags,
            spp,
            normals: a.normals,
            env: a.env,
            angle: a.angle,
            fov,
            yaw: a.yaw,
            params,
            threads: a.threads,
            output: a.output,
            quiet: a.quiet,
        })
    }
}
