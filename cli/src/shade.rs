//! `tnvs shade`: one view from a scene model — a normal-map file through the rendering layer
//! (the camera on the orbit at `--angle`, the normals in its space), or a layer file through
//! the layered tracer (the file is the view at 0°, traced to the view at `--angle`, every
//! bounce, `--spp` samples in every pixel) — written atomically.

use crate::flags::{ShadeConfig, ShadeModel, DEFAULT_LAYER_SPP};
use anyhow::{Context, Result};
use tnvs::camera::Camera;
use tnvs::encode::still::write_frame;
use tnvs::envmap;
use tnvs::normals::NormalMaps;
use tnvs::render::{render, Frame, RenderInputs};

/// What a shade run did, for the caller to report.
#[derive(Debug, Clone)]
pub struct ShadeSummary {
    pub width: usize,
    pub height: usize,
    /// Pixels the rendering layer shaded as total internal reflection (`None` for a traced
    /// layer file, which follows TIR exactly).
    pub tir_pixels: Option<usize>,
    pub env_level: usize,
    /// The one-line warning about sanitised environment texels, if any.
    pub env_warning: Option<String>,
}

/// Runs a validated shade job.
pub fn run(cfg: &ShadeConfig) -> Result<ShadeSummary> {
    let what = cfg.normals.display().to_string();
    let layered = match cfg.model {
        ShadeModel::Auto => tnvs::layers::is_layer_file(tnvs::exrio::channel_names(&cfg.normals)?),
        ShadeModel::Normals => false,
        ShadeModel::Layers => true,
    };
    if layered {
        if let Some(flag) = cfg.rendering_layer_flags.first() {
            anyhow::bail!("{flag}: applies to the rendering layer, but {what} is read as a layer file, which is traced with every bounce (TIR exactly); leave it out, or give --model normals");
        }
        return run_layers(cfg);
    }
    anyhow::ensure!(cfg.spp.is_none(), "--spp: applies to layer files, but {what} is read as a normal-map file (the rendering layer samples each pixel once)");
    let (normals, _) = NormalMaps::read_exr(&cfg.normals).context("reading normal maps")?;
    let camera = Camera::orbit(cfg.angle, normals.width, normals.height, cfg.fov.degrees())?;
    // Finer levels are never read for this output size, and never held.
    let (env, env_warning) = load_env(cfg, camera.pixel_footprint_rad())?;
    let level = env.first_level();
    let inputs = RenderInputs {
        normals: &normals,
        camera: &camera,
        env: &env,
        level: 0,
        params: cfg.params,
    };
    let mut frame = Frame::new(normals.width, normals.height);
    render(&inputs, &mut frame, cfg.threads)?;
    write_frame(&cfg.output, &frame)?;
    Ok(ShadeSummary {
        width: frame.width,
        height: frame.height,
        tir_pixels: Some(frame.tir_pixels()),
        env_level: level,
        env_warning,
    })
}

/// The job's environment map with its yaw, without the mip levels finer than `footprint_rad`
/// (the reader the clips use: a map is never held at a resolution the view cannot show), and
/// the warning about sanitised texels (printed here unless quiet, returned for the summary):
/// one loader for both scene models. The map's level 0 is then the level the view reads;
/// [`envmap::EnvMap::first_level`] says which level of the file's map that is.
fn load_env(cfg: &ShadeConfig, footprint_rad: f32) -> Result<(envmap::EnvMap, Option<String>)> {
    let (env, sanitized) = envmap::load_for_footprint(&cfg.env, footprint_rad)?;
    let warning = sanitized.warning(&cfg.env.display().to_string());
    if let (Some(w), false) = (&warning, cfg.quiet) {
        crate::say!("{w}");
    }
    Ok((env.with_yaw(cfg.yaw)?, warning))
}

/// A layer file traced to the view at `--angle` (the file's own view is 0°).
fn run_layers(cfg: &ShadeConfig) -> Result<ShadeSummary> {
    let (layers, repairs) =
        tnvs::layers::Layers::read_exr(&cfg.normals).context("reading layers")?;
    if let (Some(w), false) = (
        repairs.warning(&cfg.normals.display().to_string()),
        cfg.quiet,
    ) {
        crate::say!("tnvs: {w}");
    }
    let (w, h) = (layers.width, layers.height);
    let camera = Camera::orbit(cfg.angle, w, h, cfg.fov.degrees())?;
    let (env, env_warning) = load_env(cfg, camera.pixel_footprint_rad())?;
    let level = env.first_level();
    let source = Camera::orbit(0.0, w, h, cfg.fov.degrees())?;
    let (shape, _) = tnvs::layers::mesh::mesh_layers(&layers, &source)
        .with_context(|| format!("meshing the layers of {}", cfg.normals.display()))?;
    let p = tnvs::trace::path::TraceParams {
        ior: cfg.params.ior(),
        max_depth: tnvs::synth::dataset::DATASET_DEPTH,
        min_weight: tnvs::synth::dataset::DATASET_MIN_WEIGHT,
        // The map's level 0 is the level this view reads (`load_env`).
        level: 0,
        faint: tnvs::trace::path::Faint::Drop,
    };
    let v = tnvs::trace::view::render_view_sampled(
        &shape,
        &camera,
        &env,
        &p,
        cfg.spp.map_or(DEFAULT_LAYER_SPP, |s| s.get()),
        cfg.threads,
        true,
    );
    let mut frame = Frame::new(w, h);
    for (o, x) in frame.rgb.iter_mut().zip(&v.rgb) {
        *o = x * cfg.params.exposure();
    }
    write_frame(&cfg.output, &frame)?;
    Ok(ShadeSummary {
        width: w,
        height: h,
        tir_pixels: None,
        env_level: level,
        env_warning,
    })
}
