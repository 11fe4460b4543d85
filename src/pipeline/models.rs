//! The "s2" stage of the other scene models, each a one-time step and then a frame per plan:
//! the appearance network's residuals ([`Bounces::All`]), the layered S1's layers meshed once
//! ([`Bounces::Layers`]), and the fitted solid's exits traced once per IoR
//! ([`Bounces::Revolution`]).

use super::*;
/// The "s2" stage of a [`Bounces::All`] clip: per distinct angle the crop background, copy and
/// the appearance network's residual; the source view is the photo itself. A
/// [`Bounces::Copy`] clip runs no network: every frame is copy.
pub(super) fn appearance_stage(
    scene: &Scene,
    envs: &[EnvMap],
    nets: &Networks,
    cfg: &ClipConfig,
    pivot: Vec3,
    crop: &Crop,
    tx: Sender<CropFrame>,
) -> Result<S2Times> {
    let mut times = S2Times::default();
    let empty = Arc::new(Vec::new());
    let mut last: Option<CropFrame> = None;
    for (k, plan) in cfg.frames.iter().enumerate() {
        fault::check(Stage::S2, k)?;
        let frame = match &last {
            Some(f) if f.plan.angle == plan.angle && f.plan.env == plan.env => CropFrame {
                plan: *plan,
                ..f.clone()
            },
            _ if plan.angle == 0.0 => CropFrame {
                plan: *plan,
                normals: empty.clone(),
                mask: empty.clone(),
                source: true,
                residual: None,
                mesh: None,
                table: None,
            },
            _ if cfg.bounces == Bounces::Copy => CropFrame {
                plan: *plan,
                normals: empty.clone(),
                mask: empty.clone(),
                source: false,
                residual: None,
                mesh: None,
                table: None,
            },
            _ => {
                let t = Instant::now();
                let bg = crop_background(
                    scene,
                    pivot,
                    plan.angle,
                    cfg.fov.degrees(),
                    &envs[plan.env],
                    cfg.params.exposure(),
                )?;
                let copy = crop_copy(crop.image, crop.mask, &bg);
                let r = nets
                    .appearance(&copy, &bg, crop.mask, plan.angle)
                    .with_context(|| format!("appearance network at {}°", plan.angle))?;
                times.appearance += t.elapsed();
                CropFrame {
                    plan: *plan,
                    normals: empty.clone(),
                    mask: empty.clone(),
                    source: false,
                    residual: Some(Arc::new(r)),
                    mesh: None,
                    table: None,
                }
            }
        };
        last = Some(frame.clone());
        if tx.send(frame).is_err() {
            break; // the renderer stopped; its error (or the encoder's) is the one to report
        }
    }
    Ok(times)
}

/// The "s2" stage of a [`Bounces::Layers`] clip: the layered S1 once per clip (run on the photo
/// and on its mirror, averaged), its layers made a valid stack (`src/layers/predicted.rs`) and
/// meshed in the crop's window of the source view; every frame gets the one mesh.
pub(super) fn layers_stage(
    nets: &Networks,
    cfg: &ClipConfig,
    geo: &OutputGeometry,
    crop: &Crop,
    tx: Sender<CropFrame>,
) -> Result<S2Times> {
    let mut times = S2Times::default();
    let t = Instant::now();
    fault::check(Stage::S1, 0)?;
    // The network and its mirrored run averaged: better layers on every measure for one more
    // run (`docs/experiments/2026-12-layered-s1.md`, "Mirrored and averaged").
    let source = &geo.source;
    let pred = nets
        .s1_layers_mirror_mean(crop.image, crop.mask, &geo.window.rays(source, SIZE))
        .context("layered S1")?;
    // Nothing more is asked of the network: its plan would otherwise stay resident through
    // the tracing, the clip's peak (`benches/README.md`, "The layered clip's memory").
    nets.release_layers();
    let (layers, _) = crate::layers::predicted::to_layers(&pred, crop.mask, SIZE)?;
    let (shape, _) =
        mesh_crop_layers(&layers, source, &geo.window).context("meshing the predicted layers")?;
    let mesh = Arc::new(shape);
    times.s1 = t.elapsed();
    let empty = Arc::new(Vec::new());
    for (k, plan) in cfg.frames.iter().enumerate() {
        fault::check(Stage::S2, k)?;
        let frame = CropFrame {
            plan: *plan,
            normals: empty.clone(),
            mask: empty.clone(),
            source: plan.angle == 0.0,
            residual: None,
            mesh: Some(mesh.clone()),
            table: None,
        };
        if tx.send(frame).is_err() {
            break; // the renderer stopped; its error (or the encoder's) is the one to report
        }
    }
    Ok(times)
}

/// The "s2" stage of a [`Bounces::Revolution`] clip: the fitted solid's exits traced once per
/// IoR at the source view about its axis (an IoR sweep traces once per value; every other clip
/// once), handed to every frame. [`ClipConfig::spp`] rays in each silhouette pixel, one in the
/// others: four in every pixel bought 0.7 dB for 3.3× the trace (`docs/revolution.md`,
/// "Samples and exits").
pub(super) fn revolution_stage(
    cfg: &ClipConfig,
    geo: &OutputGeometry,
    tx: Sender<CropFrame>,
) -> Result<S2Times> {
    let mut times = S2Times::default();
    let (solid, keep) = cfg
        .revolution
        .as_ref()
        .ok_or_else(|| anyhow!("internal: a revolution clip without its fitted solid"))?;
    // The model's one-time step, as S1 is the paper's.
    fault::check(Stage::S1, 0)?;
    let shape = solid.shape();
    let source = &geo.source;
    let empty = Arc::new(Vec::new());
    let mut traced: Option<(Ior, Arc<ExitTable>)> = None;
    for (k, plan) in cfg.frames.iter().enumerate() {
        fault::check(Stage::S2, k)?;
        let table = match &traced {
            Some((ior, t)) if *ior == plan.ior => t.clone(),
            _ => {
                let t = Instant::now();
                let table = Arc::new(ExitTable::trace(
                    &shape,
                    source,
                    plan.ior.get(),
                    Samples {
                        edge: cfg.spp.get(),
                        inside: 1,
                    },
                    *keep,
                    cfg.threads,
                ));
                times.trace += t.elapsed();
                traced = Some((plan.ior, table.clone()));
                table
            }
        };
        let frame = CropFrame {
            plan: *plan,
            normals: empty.clone(),
            mask: empty.clone(),
            source: plan.angle == 0.0,
            residual: None,
            mesh: None,
            table: Some(table),
        };
        if tx.send(frame).is_err() {
            break; // the renderer stopped; its error (or the encoder's) is the one to report
        }
    }
    Ok(times)
}
