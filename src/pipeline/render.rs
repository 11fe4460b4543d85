//! The "render" stage: each frame's crop normals pasted and shaded by the rendering layer, or
//! traced through the layers' mesh, or looked up in the revolution model's exits, over the
//! view's background; copy and the photo model move the photo's pixels over it.

use super::*;
use crate::quantity::Exposure;
use crate::revolution::from_photo::FromPhoto;
use crate::revolution::lookup::backdrop;
/// The "render" stage: per frame the crop's normals pasted into the frame and the rendering
/// layer (or, with [`Bounces::All`], the background and the photo's pixels moved over it).
/// Stops quietly when the encoder has gone or the "s2" stage has finished.
pub(super) fn render_stage(
    envs: &[EnvMap],
    cfg: &ClipConfig,
    geo: &OutputGeometry,
    rx: Receiver<CropFrame>,
    tx: Sender<Frame>,
) -> Result<Duration> {
    let mut spent = Duration::ZERO;
    let all = cfg.bounces.moves_the_photo();
    // A traced frame's background comes from the rendering layer on these (made once).
    let traced = matches!(cfg.bounces, Bounces::Layers | Bounces::Revolution);
    let no_object = if traced {
        NormalMaps::background(cfg.width, cfg.height)
    } else {
        NormalMaps::background(0, 0)
    };
    let source = &geo.source;
    // A revolution clip in the photo's own map (the first) at one IoR, not a relighting
    // sequence or an IoR sweep, is the photo changed as the fit says it changes
    // (`revolution::from_photo`): against the fit's own view at 0°, made with the first frame.
    let from_photo = !geo.photo.is_empty()
        && cfg
            .frames
            .iter()
            .all(|p| p.env == 0 && p.ior == cfg.frames[0].ior);
    let mut fit_at_source: Option<FromPhoto> = None;
    for (k, f) in rx.iter().enumerate() {
        fault::check(Stage::Render, k)?;
        let t = Instant::now();
        let camera = geo
            .cameras
            .get(k)
            .context("internal: more frames than planned")?;
        if let Some(table) = &f.table {
            let env = &envs[f.plan.env];
            let mut frame = backdrop(Some(&no_object), camera, env, cfg.params, cfg.threads)?;
            if from_photo && fit_at_source.is_none() {
                let at0 = table.frame(
                    Some(&no_object),
                    source,
                    source,
                    &envs[0],
                    cfg.params,
                    cfg.threads,
                )?;
                fit_at_source = Some(FromPhoto::new(&at0.rgb, &geo.photo, &geo.mask, cfg.width));
            }
            let behind = fit_at_source
                .as_ref()
                .map(|fix| fix.behind_glass(&frame.rgb));
            table.shade_view(&mut frame, camera, source, env, cfg.params, cfg.threads);
            if let (Some(fix), Some(behind)) = (&fit_at_source, behind) {
                fix.correct(&mut frame.rgb, &behind);
            }
            spent += t.elapsed();
            if tx.send(frame).is_err() {
                break; // the encoder stopped; its error is the one to report
            }
            continue;
        }
        if let Some(mesh) = &f.mesh {
            let frame = trace_frame(mesh, camera, &envs[f.plan.env], cfg, &f.plan, &no_object)?;
            spent += t.elapsed();
            if tx.send(frame).is_err() {
                break; // the encoder stopped; its error is the one to report
            }
            continue;
        }
        // With every bounce from the photo the renderer draws only the background.
        let normals = if all {
            NormalMaps::background(cfg.width, cfg.height)
        } else {
            paste(
                &geo.window,
                &f.normals,
                &f.mask,
                cfg.width,
                cfg.height,
                f.source.then_some(&geo.mask[..]),
            )
        };
        let params = cfg.params.with_ior(f.plan.ior);
        let mut frame = Frame::new(cfg.width, cfg.height);
        render(
            &RenderInputs::new(&normals, camera, &envs[f.plan.env], params),
            &mut frame,
            cfg.threads,
        )?;
        if all {
            transfer(
                &mut frame,
                &geo.photo,
                &geo.mask,
                f.residual.as_deref().map(|r| &r[..]),
                &geo.window,
            );
        }
        spent += t.elapsed();
        if tx.send(frame).is_err() {
            break; // the encoder stopped; its error is the one to report
        }
    }
    Ok(spent)
}

/// One frame traced through the layers' mesh, every bounce; the background where no ray can
/// meet the object comes from the rendering layer on `no_object` (background normal maps of
/// the frame's size), vectorised: a sixth of a traced frame's time was its background rays.
fn trace_frame(
    mesh: &MeshShape,
    camera: &Camera,
    env: &EnvMap,
    cfg: &ClipConfig,
    plan: &FramePlan,
    no_object: &NormalMaps,
) -> Result<Frame> {
    let p = TraceParams {
        ior: plan.ior.get(),
        max_depth: CLIP_TRACE_DEPTH,
        min_weight: CLIP_TRACE_MIN_WEIGHT,
        level: env.level_for_footprint(camera.pixel_footprint_rad()),
        faint: Faint::Environment,
    };
    let mut background = Frame::new(cfg.width, cfg.height);
    render(
        &RenderInputs::new(
            no_object,
            camera,
            env,
            ShadeParams::new(plan.ior, Exposure::ONE),
        ),
        &mut background,
        cfg.threads,
    )?;
    let mut rgb = render_radiance_over(
        mesh,
        camera,
        env,
        &p,
        cfg.spp.get(),
        cfg.threads,
        &background.rgb,
    )?
    .rgb;
    for x in &mut rgb {
        *x *= cfg.params.exposure();
    }
    // No TIR shading in a traced frame: every path is followed, none is flagged.
    Ok(Frame {
        width: cfg.width,
        height: cfg.height,
        rgb,
        err: background.err,
    })
}
