//! `tnvs-synth`: the ground-truth synthesizer's command line. `render` traces one view of a
//! shape with all layers; `dataset` follows (issue "Ground-truth synthesizer").

use anyhow::{bail, ensure, Context, Result};
use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;
use tnvs::camera::{Camera, DEFAULT_FOV_DEG};
use tnvs::quantity::{FieldOfView, Ior, SamplesPerPixel};
use tnvs::render::DEFAULT_IOR;
use tnvs::synth::dataset::{DATASET_DEPTH, DATASET_MIN_WEIGHT};
use tnvs::synth::spec::ShapeSpec;
use tnvs::trace::path::TraceParams;
use tnvs_cli::args::{parse_range, parse_size, DEFAULT_VIEWS};
use tnvs_cli::flagged::Flagged;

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
    /// Make (or resume) a dataset: views of many objects, manifest, train/test splits.
    Dataset(DatasetArgs),
    /// Export a shape's mesh (normalised to the unit sphere) as binary PLY, for other renderers.
    Mesh(MeshArgs),
}

#[derive(Debug, Args)]
struct MeshArgs {
    /// `<family>:<seed>` or a mesh file.
    #[arg(long)]
    shape: String,
    /// Output .ply.
    #[arg(short = 'o', long = "output")]
    output: PathBuf,
}

fn mesh(a: MeshArgs) -> Result<()> {
    use tnvs::synth::families::family_mesh;
    use tnvs::trace::meshio;
    let m = match ShapeSpec::parse(&a.shape).context("--shape")? {
        ShapeSpec::Sphere => {
            bail!("--shape sphere is analytic; expected <family>:<seed> or a mesh file")
        }
        ShapeSpec::Family { name, seed } => family_mesh(&name, seed)?,
        ShapeSpec::File(p) => meshio::read_mesh(&p)?,
    };
    meshio::write_ply(&a.output, &m)
}

#[derive(Debug, Args)]
struct DatasetArgs {
    /// Output folder (created; a rerun resumes it).
    #[arg(long)]
    out: PathBuf,
    /// Number of objects.
    #[arg(long)]
    count: usize,
    /// Seed: every object's shape, split, environment, yaw and exposure follow from it.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Folder of environment maps (.exr, .hdr, .png, .jpg), e.g. assets/envmaps from
    /// models/data/fetch_assets.py.
    #[arg(long)]
    envs: PathBuf,
    /// Image size, WIDTHxHEIGHT.
    #[arg(long, default_value = "256x192")]
    size: String,
    /// Samples per pixel.
    #[arg(long, default_value_t = 4)]
    spp: usize,
    /// Supersample every pixel, not only the silhouette (slower; interior refraction is then
    /// antialiased too).
    #[arg(long)]
    aa_everywhere: bool,
    /// Interfaces a path may meet before it is cut (cut paths read the environment).
    #[arg(long, default_value_t = DATASET_DEPTH)]
    depth: u32,
    /// Tracer branches weighing less than this are dropped.
    #[arg(long, default_value_t = DATASET_MIN_WEIGHT)]
    min_weight: f32,
    /// Store each view as a C×C crop around the object (what training reads); 0 = whole-frame
    /// multi-layer EXRs at --size.
    #[arg(long, default_value_t = 128)]
    crop: usize,
    /// Refractive index of every object.
    #[arg(long, default_value_t = DEFAULT_IOR)]
    ior: f32,
    /// Horizontal field of view, degrees.
    #[arg(long, default_value_t = DEFAULT_FOV_DEG)]
    fov: f32,
    /// View angles START:END:STEP in degrees.
    #[arg(long, default_value = DEFAULT_VIEWS, allow_hyphen_values = true)]
    views: String,
    /// Fraction of objects and of environment maps kept for the test split.
    #[arg(long, default_value_t = 0.1)]
    test_fraction: f32,
    /// Worker threads (0 = one per core).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// No progress lines.
    #[arg(short, long)]
    quiet: bool,
}

fn dataset(a: DatasetArgs) -> Result<()> {
    let (width, height) = parse_size("--size", &a.size)?;
    SamplesPerPixel::new(a.spp).flagged()?;
    ensure!(
        (1..=1000).contains(&a.depth),
        "--depth: expected 1 to 1000, got {}",
        a.depth
    );
    ensure!(a.count >= 1, "--count: expected at least 1 object");
    ensure!(
        a.min_weight > 0.0 && a.min_weight < 1.0,
        "--min-weight: expected a weight in (0, 1), got {}",
        a.min_weight
    );
    ensure!(
        a.crop == 0 || (8..=1024).contains(&a.crop),
        "--crop: expected 0 (whole frames) or 8 to 1024 pixels, got {}",
        a.crop
    );
    ensure!(
        a.test_fraction > 0.0 && a.test_fraction < 1.0,
        "--test-fraction: expected a fraction in (0, 1), got {}",
        a.test_fraction
    );
    Ior::new(a.ior).flagged()?;
    FieldOfView::new(a.fov).flagged()?;
    let views = parse_range("--views", &a.views, DEFAULT_VIEWS, 3600)?;
    let mut envs: Vec<PathBuf> = std::fs::read_dir(&a.envs)
        .with_context(|| format!("--envs {}: cannot read the folder", a.envs.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension().and_then(|e| e.to_str()).is_some_and(|e| {
                ["exr", "hdr", "png", "jpg", "jpeg"].contains(&e.to_ascii_lowercase().as_str())
            })
        })
        .collect();
    envs.sort();
    tnvs::synth::dataset::check_env_count(envs.len())
        .with_context(|| format!("--envs {}", a.envs.display()))?;
    let spec = tnvs::synth::dataset::DatasetSpec {
        out: a.out,
        count: a.count,
        seed: a.seed,
        width,
        height,
        spp: a.spp,
        aa_everywhere: a.aa_everywhere,
        depth: a.depth,
        min_weight: a.min_weight,
        crop: (a.crop > 0).then_some(a.crop),
        ior: a.ior,
        fov: a.fov,
        views,
        envs,
        test_fraction: a.test_fraction,
        threads: a.threads,
    };
    tnvs::synth::dataset::make_dataset(&spec, a.quiet)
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
    /// Degrees the camera sits above the object's centre (within ±45; the orbit keeps that
    /// height and looks at the centre).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    elevation: f32,
    /// Image size, WIDTHxHEIGHT.
    #[arg(long, default_value = "256x192")]
    size: String,
    /// Samples per pixel (antialiasing of R G B and of the coverage mask).
    #[arg(long, default_value_t = 16)]
    spp: usize,
    /// Supersample every pixel, not only the silhouette (reference images).
    #[arg(long)]
    aa_everywhere: bool,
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

fn render(a: RenderArgs) -> Result<()> {
    let (w, h) = parse_size("--size", &a.size)?;
    SamplesPerPixel::new(a.spp).flagged()?;
    Ior::new(a.ior).flagged()?;
    FieldOfView::new(a.fov).flagged()?;
    ensure!(
        (1..=1000).contains(&a.depth),
        "--depth: expected 1 to 1000, got {}",
        a.depth
    );
    ensure!(
        a.output
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("exr")),
        "{}: expected an output ending in .exr",
        a.output.display()
    );
    let shape = ShapeSpec::parse(&a.shape)
        .and_then(|s| s.build())
        .context("--shape")?;
    let elevation = tnvs::camera::Elevation::new(a.elevation).context("--elevation")?;
    let camera = Camera::on_orbit(a.angle, elevation, w, h, a.fov)?;
    let (env, sanitized) = tnvs::envmap::load(&a.env)?;
    if let Some(msg) = sanitized.warning(&a.env.display().to_string()) {
        tnvs_cli::say!("{msg}");
    }
    let env = env.with_yaw(a.yaw).context("--yaw")?;
    let level = env.level_for_footprint(camera.pixel_footprint_rad());
    let params = TraceParams {
        ior: a.ior,
        max_depth: a.depth,
        min_weight: 1e-4,
        level,
        faint: tnvs::trace::path::Faint::Drop,
    };
    let v = tnvs::trace::view::render_view_sampled(
        shape.as_ref(),
        &camera,
        &env,
        &params,
        a.spp,
        a.threads,
        a.aa_everywhere,
    );
    let [r, g, b] = tnvs::encode::still::planes_of(&v.rgb);
    let [tr, tg, tb] = tnvs::encode::still::planes_of(&v.twobounce);
    // The true layers of this view beside its normal maps: the file is also a layer file.
    let layers = tnvs::layers::peel::peel(shape.as_ref(), &camera, &v.normals.mask).layer_planes();
    let mut extra: Vec<(&str, &[f32])> = vec![
        ("R", &r),
        ("G", &g),
        ("B", &b),
        ("twobounce.R", &tr),
        ("twobounce.G", &tg),
        ("twobounce.B", &tb),
        ("tir.Y", &v.tir),
    ];
    extra.extend(
        layers
            .iter()
            .map(|(name, plane)| (name.as_str(), plane.as_slice())),
    );
    v.normals
        .write_exr(&a.output, &extra)
        .context("writing the traced view")
}

fn main() -> ExitCode {
    let result = match Cli::parse().command {
        Command::Render(a) => render(a),
        Command::Dataset(a) => dataset(a),
        Command::Mesh(a) => mesh(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            tnvs_cli::say!("tnvs-synth: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
