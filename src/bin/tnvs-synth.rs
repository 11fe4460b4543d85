//! `tnvs-synth`: the ground-truth synthesizer's command line. `render` traces one view of a
//! shape with all layers; `dataset` follows (issue "Ground-truth synthesizer").

use anyhow::{bail, ensure, Context, Result};
use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;
use tnvs::camera::{Camera, DEFAULT_FOV_DEG};
use tnvs::render::DEFAULT_IOR;
use tnvs::synth::{spec::ShapeSpec, trace::TraceParams, view::render_view};

/// Ground-truth renders of glass objects: multi-bounce dielectric paths plus the layers the
/// rendering layer and the networks are judged against.
#[derive(Debug, Parser)]
#[command(name = "tnvs-synth", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Trace one view to a multi-layer EXR (N1 N2 mask R G B twobounce tir).
    Render(RenderArgs),
}

#[derive(Debug, Args)]
struct RenderArgs {
    /// The object: `sphere` (analytic), `<family>:<seed>` (li, jar, vase, bottle, tumbler,
    /// wineglass, box, torus) or a mesh file (.obj, .ply, .off).
    #[arg(long)]
    shape: String,
    /// Environment map (OpenEXR, Radiance .hdr, PNG, JPEG).
    #[arg(long)]
    env: PathBuf,
    /// Rotation of the environment map about +Y, degrees.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    yaw: f32,
    /// View angle on the orbit, degrees.
    #[arg(long, allow_negative_numbers = true)]
    angle: f32,
    /// Image size, WIDTHxHEIGHT.
    #[arg(long, default_value = "256x192")]
    size: String,
    /// Samples per pixel (antialiasing of R G B and of the coverage mask).
    #[arg(long, default_value_t = 16)]
    spp: usize,
    /// Refractive index of the object.
    #[arg(long, default_value_t = DEFAULT_IOR)]
    ior: f32,
    /// Horizontal field of view, degrees.
    #[arg(long, default_value_t = DEFAULT_FOV_DEG)]
    fov: f32,
    /// Interfaces a path may meet before it is cut.
    #[arg(long, default_value_t = 16)]
    depth: u32,
    /// Worker threads (0 = one per core).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Output EXR.
    #[arg(short = 'o', long = "output")]
    output: PathBuf,
}

fn parse_size(s: &str) -> Result<(usize, usize)> {
    let parse = || -> Option<(usize, usize)> {
        let (w, h) = s.split_once(['x', 'X', '×'])?;
        Some((w.trim().parse().ok()?, h.trim().parse().ok()?))
    };
    match parse() {
        Some((w, h)) if w >= 1 && h >= 1 && w * h <= 1 << 26 => Ok((w, h)),
        _ => bail!("--size: expected WIDTHxHEIGHT such as 256x192, got {s:?}"),
    }
}

fn render(a: RenderArgs) -> Result<()> {
    let (w, h) = parse_size(&a.size)?;
    ensure!((1..=4096).contains(&a.spp), "--spp: expected 1 to 4096 samples per pixel, got {}", a.spp);
    tnvs::render::check_ior(a.ior)?;
    tnvs::camera::check_fov(a.fov)?;
    ensure!((1..=1000).contains(&a.depth), "--depth: expected 1 to 1000, got {}", a.depth);
    ensure!(a.output.extension().is_some_and(|e| e.eq_ignore_ascii_case("exr")), "{}: expected an output ending in .exr", a.output.display());
    let shape = ShapeSpec::parse(&a.shape)?.build()?;
    let camera = Camera::orbit(a.angle, w, h, a.fov)?;
    let (env, sanitized) = tnvs::envmap::load(&a.env)?;
    if let Some(msg) = sanitized.warning(&a.env.display().to_string()) {
        eprintln!("{msg}");
    }
    let env = env.with_yaw(a.yaw)?;
    let level = env.level_for_footprint(camera.pixel_footprint_rad());
    let params = TraceParams { ior: a.ior, max_depth: a.depth, min_weight: 1e-4, level };
    let v = render_view(shape.as_ref(), &camera, &env, &params, a.spp, a.threads);
    let [r, g, b] = tnvs::encode::still::planes_of(&v.rgb);
    let [tr, tg, tb] = tnvs::encode::still::planes_of(&v.twobounce);
    v.normals
        .write_exr(&a.output, &[("R", &r), ("G", &g), ("B", &b), ("twobounce.R", &tr), ("twobounce.G", &tg), ("twobounce.B", &tb), ("tir.Y", &v.tir)])
        .context("writing the traced view")
}

fn main() -> ExitCode {
    let result = match Cli::parse().command {
        Command::Render(a) => render(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("tnvs-synth: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
