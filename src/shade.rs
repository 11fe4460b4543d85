//! `tnvs shade`: one view from a normal-map file — read the normals and the environment map,
//! place the camera on the orbit, run the rendering layer, write the image atomically.

use crate::camera::Camera;
use crate::cli::ShadeConfig;
use crate::encode::still::write_frame;
use crate::envmap;
use crate::normals::NormalMaps;
use crate::render::{render, Frame, RenderInputs};
use anyhow::{Context, Result};

/// What a shade run did, for the caller to report.
#[derive(Debug, Clone)]
pub struct ShadeSummary {
    pub width: usize,
    pub height: usize,
    pub tir_pixels: usize,
    pub env_level: usize,
    /// The one-line warning about sanitised environment texels, if any.
    pub env_warning: Option<String>,
}

/// Runs a validated shade job.
pub fn run(cfg: &ShadeConfig) -> Result<ShadeSummary> {
    let (normals, _) = NormalMaps::read_exr(&cfg.normals).context("reading normal maps")?;
    let (env, sanitized) = envmap::load(&cfg.env)?;
    let env_warning = sanitized.warning(&cfg.env.display().to_string());
    if let (Some(w), false) = (&env_warning, cfg.quiet) {
        eprintln!("{w}");
    }
    let mut env = env.with_yaw(cfg.yaw)?;
    let camera = Camera::orbit(cfg.angle, normals.width, normals.height, cfg.fov)?;
    let level = env.level_for_footprint(camera.pixel_footprint_rad());
    // Finer levels are never read for this output size.
    env.keep_from_level(level);
    let inputs = RenderInputs { normals: &normals, camera: &camera, env: &env, level: 0, params: cfg.params };
    let mut frame = Frame::new(normals.width, normals.height);
    render(&inputs, &mut frame, cfg.threads)?;
    write_frame(&cfg.output, &frame)?;
    Ok(ShadeSummary { width: frame.width, height: frame.height, tir_pixels: frame.tir_pixels(), env_level: level, env_warning })
}
