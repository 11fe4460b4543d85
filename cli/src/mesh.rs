//! `tnvs mesh IN --mask M [--env E] -o glass.obj|.ply|.glb`: the solid of revolution fitted
//! to the photo (`tnvs::revolution`, as `--model revolution` fits it) written as a watertight
//! mesh with smooth outward normals, in world units (+Y up, the orbit's centre at the origin,
//! as `tnvs-synth mesh` writes), so Blender, Mitsuba or a glTF viewer renders it; or, to a
//! `.exr`, the fitted solid's layer file (`src/layers/mod.rs`: every interface of each
//! pixel's straight ray at the photo's view and size), which `tnvs shade` and the layered
//! tools read.

use crate::flagged::Flagged;
use crate::flags::{MeshArgs, ModelArg};
use crate::inputs::{load_envs, load_scene};
use crate::model::{choose, inside_text, Request};
use anyhow::{bail, ensure, Context, Result};
use std::path::PathBuf;
use tnvs::quantity::{Exposure, FieldOfView, Ior};
use tnvs::trace::meshio;

/// The mesh file formats `tnvs mesh` writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MeshFormat {
    Obj,
    Ply,
    Glb,
    /// The layer file of the fitted solid at the photo's view.
    Layers,
}

/// A validated `tnvs mesh` job.
#[derive(Debug, Clone)]
pub struct MeshJob {
    pub input: String,
    pub mask: Option<PathBuf>,
    pub env: Option<PathBuf>,
    pub fov: FieldOfView,
    /// `--elevation`, checked; `None`: estimated from the rim and base.
    pub elevation: Option<tnvs::camera::Elevation>,
    pub ior: Ior,
    pub exposure: Option<Exposure>,
    pub segments: usize,
    pub output: PathBuf,
    pub format: MeshFormat,
    pub quiet: bool,
}

impl TryFrom<&MeshArgs> for MeshJob {
    type Error = anyhow::Error;

    fn try_from(a: &MeshArgs) -> Result<Self> {
        let fov = FieldOfView::new(a.fov).flagged()?;
        let ior = Ior::new(a.ior).flagged()?;
        let exposure = a.exposure.map(Exposure::new).transpose().flagged()?;
        ensure!(
            (8..=4096).contains(&a.segments),
            "--segments: expected 8 to 4096 around the axis, got {}",
            a.segments
        );
        let ext = a
            .output
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .unwrap_or_default();
        let format = match ext.as_str() {
            "obj" => MeshFormat::Obj,
            "ply" => MeshFormat::Ply,
            "glb" => MeshFormat::Glb,
            "exr" => MeshFormat::Layers,
            _ => bail!("{}: expected an output ending in .obj, .ply or .glb (a mesh), or .exr (its layer file)", a.output.display()),
        };
        let mut inputs: Vec<(&str, &std::path::Path)> =
            vec![("the input photo", std::path::Path::new(&a.input))];
        inputs.extend(a.mask.iter().map(|m| ("the mask", m.as_path())));
        inputs.extend(a.env.iter().map(|e| ("the environment map", e.as_path())));
        crate::clip::check_not_an_input(&a.output, &inputs)?;
        Ok(MeshJob {
            input: a.input.clone(),
            mask: a.mask.clone(),
            env: a.env.clone(),
            fov,
            elevation: a
                .elevation
                .map(tnvs::camera::Elevation::new)
                .transpose()
                .flagged()?,
            ior,
            exposure,
            segments: a.segments,
            output: a.output.clone(),
            format,
            quiet: a.quiet,
        })
    }
}

/// Fits and writes the mesh; returns a line saying what was written.
pub fn run(job: &MeshJob) -> Result<String> {
    let mut scene = load_scene(&job.input, job.mask.as_deref(), job.quiet, None)?;
    crate::lineup::set_elevation(
        &mut scene,
        job.elevation,
        true,
        job.fov.degrees(),
        0,
        job.quiet,
    );
    let paths: Vec<PathBuf> = job.env.iter().cloned().collect();
    let envs = if paths.is_empty() {
        Vec::new()
    } else {
        load_envs(
            &paths,
            job.quiet,
            scene.finest_footprint(scene.width, scene.height, job.fov.degrees())?,
        )?
    };
    let exposure = match (job.exposure, envs.first()) {
        (Some(e), _) => e,
        (None, Some(env)) => {
            tnvs::scene::auto_exposure(
                &scene,
                env,
                job.fov.degrees(),
                &job.input,
                &paths[0].display().to_string(),
            )
            .context(crate::clip::WITHOUT_EXPOSURE)?
            .0
        }
        (None, None) => Exposure::ONE,
    };
    let request = Request {
        model: ModelArg::Revolution,
        scene: &scene,
        photo_env: envs.first().map(|e| (e, exposure)),
        fov: job.fov.degrees(),
        ior: job.ior,
        sweep: false,
        angles: &[],
        threads: 0,
    };
    let choice = choose(&request)?;
    let solid = choice
        .solid
        .as_ref()
        .ok_or_else(|| anyhow::anyhow!("internal: the revolution model chose no solid"))?;
    let fit = choice.fit.as_ref().and_then(|f| f.psnr_db()).map_or_else(
        || "not compared against the photo (no --env)".to_string(),
        |db| format!("{db:.1} dB from the photo"),
    );
    if job.format == MeshFormat::Layers {
        let camera = scene.camera(job.fov.degrees())?;
        let layers = tnvs::layers::peel::peel(&solid.shape(), &camera, &scene.mask);
        layers.write_exr(&job.output, &[])?;
        return Ok(format!(
            "tnvs mesh: wrote {} (layer file, {}×{}, up to {} layers; {}; {fit})",
            job.output.display(),
            scene.width,
            scene.height,
            layers.depth.len(),
            inside_text(&solid.inside)
        ));
    }
    let mesh = solid.mesh(job.segments);
    match job.format {
        MeshFormat::Obj => meshio::write_obj(&job.output, &mesh)?,
        MeshFormat::Ply => meshio::write_ply(&job.output, &mesh)?,
        MeshFormat::Glb | MeshFormat::Layers => {
            meshio::write_glb(&job.output, &mesh, job.ior.get())?
        }
    }
    let fit = choice.fit.as_ref().and_then(|f| f.psnr_db()).map_or_else(
        || "not compared against the photo (no --env)".to_string(),
        |db| format!("{db:.1} dB from the photo"),
    );
    Ok(format!(
        "tnvs mesh: wrote {} ({} triangles; {}; {fit})",
        job.output.display(),
        mesh.triangles.len(),
        inside_text(&solid.inside)
    ))
}
