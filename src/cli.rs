//! Command-line definitions (clap derive; the doc comments are the help text) and their
//! conversion, once, into validated configurations. Nothing here reads a file.

use crate::camera::DEFAULT_FOV_DEG;
use crate::encode::still::StillFormat;
use crate::render::{MathMode, ShadeParams, TirShading, DEFAULT_IOR};
use anyhow::{ensure, Result};
use clap::{Args, Parser, Subcommand, ValueEnum};
use std::path::PathBuf;

/// Novel views of a transparent object from a single photo.
#[derive(Debug, Parser)]
#[command(name = "tnvs", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Render one view from a normal-map EXR with the two-bounce rendering layer.
    Shade(ShadeArgs),
}

/// What total-internal-reflection (M_err) pixels are shaded with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum TirArg {
    /// Reflection only, refracted term dropped (the paper's choice).
    Drop,
    /// Follow the internally reflected ray out of the object (measured closer to ray tracing).
    ReflectInside,
}

#[derive(Debug, Args)]
pub struct ShadeArgs {
    /// Normal-map EXR with channels N1.X N1.Y N1.Z N2.X N2.Y N2.Z mask.Y (camera space of the view).
    pub normals: PathBuf,
    /// Environment map: OpenEXR, Radiance .hdr, PNG or JPEG (equirectangular).
    #[arg(long)]
    pub env: PathBuf,
    /// View angle on the orbit, degrees (the normals are in this view's camera space).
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
    /// Shading of total-internal-reflection pixels.
    #[arg(long, value_enum, default_value_t = TirArg::ReflectInside)]
    pub tir: TirArg,
    /// Use libm atan2/acos instead of the ≤ 6e-7 rad polynomials.
    #[arg(long)]
    pub exact_math: bool,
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

/// A validated `tnvs shade` job.
#[derive(Debug, Clone)]
pub struct ShadeConfig {
    pub normals: PathBuf,
    pub env: PathBuf,
    pub angle: f32,
    pub fov: f32,
    pub yaw: f32,
    pub params: ShadeParams,
    pub threads: usize,
    pub output: PathBuf,
    pub quiet: bool,
}

impl TryFrom<ShadeArgs> for ShadeConfig {
    type Error = anyhow::Error;

    fn try_from(a: ShadeArgs) -> Result<Self> {
        ensure!(a.angle.is_finite(), "--angle: expected a finite number of degrees, got {}", a.angle);
        ensure!(a.yaw.is_finite(), "--yaw: expected a finite number of degrees, got {}", a.yaw);
        crate::camera::check_fov(a.fov)?;
        ensure!(a.threads <= 1024, "--threads: expected at most 1024, got {}", a.threads);
        StillFormat::from_path(&a.output)?;
        let tir = match a.tir {
            TirArg::Drop => TirShading::Drop,
            TirArg::ReflectInside => TirShading::ReflectInside,
        };
        let math = if a.exact_math { MathMode::Exact } else { MathMode::Fast };
        let params = ShadeParams::new(a.ior, a.exposure)?.with_tir(tir).with_math(math);
        Ok(ShadeConfig {
            normals: a.normals,
            env: a.env,
            angle: a.angle,
            fov: a.fov,
            yaw: a.yaw,
            params,
            threads: a.threads,
            output: a.output,
            quiet: a.quiet,
        })
    }
}
