//! `tnvs normals IN -o N.exr`: the validated job ([`NormalsJob`]) and the networks' normal
//! maps of the photo, at its view or another, written as the normal-map EXR.

use crate::flagged::Flagged;
use crate::inputs::load_scene;
use anyhow::{ensure, Context, Result};
use std::path::PathBuf;
use tnvs::infer::Networks;
use tnvs::quantity::FieldOfView;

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
        FieldOfView::new(a.fov).flagged()?;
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
