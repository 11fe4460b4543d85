//! What the photo says about its own camera and its map, settled before any model runs
//! (issue "Real photos"): the camera's elevation (given, or estimated from a glass's rim and
//! base and refined by the map: [`set_elevation`], [`refine_elevation`]), the map turned to
//! line up with the photo's background ([`line_up`]), and the photo standing in for its map
//! wherever it saw past the object ([`photo_as_environment`]). Each returns what `--json`
//! reports of it.

use crate::args::EnvRotate;
use anyhow::Result;
use std::path::PathBuf;
use tnvs::camera::Elevation;
use tnvs::envmap::EnvMap;
use tnvs::pipeline::FramePlan;
use tnvs::quantity::Exposure;
use tnvs::scene::Scene;

/// Sets the photo camera's elevation: `given`; otherwise, where `estimate` (the revolution
/// model may be taken), estimated from the glass's rim and base ellipses
/// (`tnvs::revolution::elevation`) when they decide it; otherwise level. Says which on stderr
/// (unless `quiet`) where it was estimated or could not be, and returns what `--json` reports.
pub fn set_elevation(
    scene: &mut Scene,
    given: Option<Elevation>,
    estimate: bool,
    fov: f32,
    threads: usize,
    quiet: bool,
) -> serde_json::Value {
    if let Some(e) = given {
        scene.elevation = e;
        return serde_json::json!({ "degrees": e.degrees(), "how": "given" });
    }
    if !estimate {
        return serde_json::json!({ "degrees": 0.0, "how": "assumed", "why": "the model is not the revolution model, whose fit estimates it" });
    }
    let est =
        tnvs::revolution::elevation::estimate(&scene.mask, scene.width, scene.height, fov, threads);
    match est {
        Ok(e) if e.decided() => {
            scene.elevation = e.elevation;
            if !quiet {
                crate::say!(
                    "tnvs: the camera sits {:.1}° above the object's centre, estimated from its rim and base (outline {:.2} px off, level {:.2}); give --elevation to set it",
                    e.elevation.degrees(),
                    e.cap_error_px,
                    e.level_cap_error_px
                );
            }
            serde_json::json!({ "degrees": e.elevation.degrees(), "how": "estimated", "cap_error_px": e.cap_error_px, "level_cap_error_px": e.level_cap_error_px })
        }
        Ok(e) => {
            serde_json::json!({ "degrees": 0.0, "how": "assumed", "why": "the rim and base fit no elevation better than level", "cap_error_px": e.level_cap_error_px, "best_degrees": e.elevation.degrees() })
        }
        Err(refusal) => {
            let why = format!("not a solid of revolution's outline: {refusal}");
            if !quiet {
                crate::say!("tnvs: note: the camera is taken as level (elevation 0): {why}; give --elevation if it looked down");
            }
            serde_json::json!({ "degrees": 0.0, "how": "assumed", "why": why })
        }
    }
}

/// Refines an estimated elevation by the photo's map (as given): the outline's ellipses decide
/// it within about a degree (`docs/photo_env.md`, "The camera looks down"), and a degree is
/// 5 pixels of background at 320 px wide. Within ±`REFINE_DEG` of the estimate, the camera
/// whose background the map matches best is taken, where the map matches at all
/// ([`MIN_SCORE`](tnvs::envmap::align::MIN_SCORE): a map that must first be turned is left to
/// `--env-rotate auto`, whose pitch then absorbs what is left).
pub fn refine_elevation(
    scene: &mut Scene,
    env: &EnvMap,
    fov: f32,
    json: &mut serde_json::Value,
) -> Result<()> {
    use tnvs::envmap::align::{best_pitch, MIN_SCORE};
    let from = scene.elevation.degrees();
    let camera = scene.camera(fov)?;
    let view = tnvs::envmap::photo::PhotoView {
        rgb: &scene.rgb,
        mask: &scene.mask,
        camera: &camera,
    };
    let Some((pitch, matched, at_outline)) = best_pitch(env, &view, REFINE_DEG) else {
        return Ok(());
    };
    // The camera at elevation φ + δ reads the map along R_x(−δ)·d, the map pitched by p along
    // R_x(p)·d: the same rays for δ = −p.
    let best = (from - pitch).clamp(
        -tnvs::camera::MAX_ELEVATION_DEG,
        tnvs::camera::MAX_ELEVATION_DEG,
    );
    if matched >= MIN_SCORE && matched > at_outline {
        scene.elevation = Elevation::new(best)?;
        json["degrees"] = best.into();
        json["from_outline_degrees"] = from.into();
        json["refined_by_map"] =
            serde_json::json!({ "match": matched, "match_at_outline": at_outline });
    }
    Ok(())
}

/// How far (degrees) the map may move an elevation the outline estimated.
const REFINE_DEG: f32 = 1.5;

/// Turns the photo's map (the first `--env`; the default sky is nobody's capture) as
/// `--env-rotate` says: given, or found from the photo's background (`tnvs::envmap::align`),
/// taken only where it matches clearly better than the map as given. Returns what `--json`
/// reports of it, and how well the map as taken (turned or not) matches the photo's
/// background, where that was measured (`--env-rotate auto`).
pub fn line_up(
    scene: &Scene,
    envs: &mut [EnvMap],
    maps: &[PathBuf],
    how: EnvRotate,
    fov: f32,
    quiet: bool,
) -> Result<(serde_json::Value, Option<f64>)> {
    use tnvs::envmap::align::{align, Rotation, MIN_SCORE};
    let angles = |r: &Rotation| serde_json::json!([r.yaw_deg, r.pitch_deg, r.roll_deg]);
    if maps.is_empty() {
        return Ok((serde_json::json!({ "how": "default sky" }), None));
    }
    let rotation = match how {
        EnvRotate::Off => return Ok((serde_json::json!({ "how": "off" }), None)),
        EnvRotate::Given(r) => {
            envs[0] = r.apply(envs[0].clone())?;
            return Ok((
                serde_json::json!({ "how": "given", "yaw_pitch_roll": angles(&r) }),
                None,
            ));
        }
        EnvRotate::Auto => {
            let camera = scene.camera(fov)?;
            let view = tnvs::envmap::photo::PhotoView {
                rgb: &scene.rgb,
                mask: &scene.mask,
                camera: &camera,
            };
            align(&envs[0], &view)
        }
    };
    let Some(a) = rotation else {
        return Ok((
            serde_json::json!({ "how": "auto", "found": false, "why": "the photo shows too little background to line the map up" }),
            None,
        ));
    };
    let mut v = serde_json::json!({ "how": "auto", "match": a.score, "match_as_given": a.as_given, "yaw_pitch_roll": angles(&a.rotation) });
    let name = maps[0].display();
    let mut taken = a.as_given;
    if a.score < MIN_SCORE {
        v["found"] = false.into();
        if !quiet {
            crate::say!("tnvs: note: {name} does not line up with the photo's background (best match {:.2}, under {MIN_SCORE}): taken as it is", a.score);
        }
    } else if a.score < a.as_given + MIN_GAIN {
        // Lined up already: kept exactly as it is.
        v["found"] = true.into();
        v["yaw_pitch_roll"] = angles(&Rotation::default());
    } else {
        v["found"] = true.into();
        envs[0] = a.rotation.apply(envs[0].clone())?;
        taken = a.score;
        if !quiet {
            let r = a.rotation;
            crate::say!(
                "tnvs: {name} turned to line up with the photo: yaw {:.1}°, pitch {:.1}°, roll {:.1}° (match {:.2}, as given {:.2})",
                r.yaw_deg,
                r.pitch_deg,
                r.roll_deg,
                a.score,
                a.as_given
            );
        }
    }
    Ok((v, Some(taken)))
}

/// The match (as [`line_up`] measures it) from which the map, as taken, is the photo's own
/// room, and fills the directions the object hid in the photo: a map box-reduced to 128×64
/// still matches its photos 0.75–0.95, the map of another place 0.4 at most, and 0.66 at
/// most once turned as well as it can be (`docs/photo_env.md`, "What the object hid").
pub const MIN_MATCH_OF_ITS_ROOM: f64 = 0.6;

/// A found rotation is taken only where it matches the photo this much better than the map as
/// given (correlation): a map already lined up stays exactly as it is.
const MIN_GAIN: f64 = 0.05;

/// Rebuilds the photo's own map (`env`: the first `--env`, or the default sky) with the photo
/// where it saw past the object (`tnvs::envmap::photo`), at the finest footprint the clip
/// reads; returns each frame's share of pixels the photo supplies, and whether the photo fills
/// what the object hid. With `fill_hidden` the directions the object hid come from the
/// photo's surroundings too, not from `env`, where it shows any. Other maps (relighting) are
/// not the photo's and stay as they are.
pub fn photo_as_environment(
    scene: &Scene,
    env: &mut EnvMap,
    frames: &[FramePlan],
    fov: f32,
    exposure: Exposure,
    (width, height): (usize, usize),
    fill_hidden: bool,
) -> Result<(Vec<f64>, bool)> {
    use tnvs::envmap::photo::{with_photo, PhotoSource, PhotoView};
    let camera = scene.camera(fov)?;
    let view = PhotoView {
        rgb: &scene.rgb,
        mask: &scene.mask,
        camera: &camera,
    };
    let source = if fill_hidden {
        PhotoSource::filling_hidden(&view)
    } else {
        PhotoSource::new(&view)
    };
    let (baked, _) = with_photo(
        env,
        &source,
        exposure.get(),
        scene.finest_footprint(width, height, fov)?,
    );
    *env = baked;
    // Frames differ from the source view by a turn about +Y alone (the pivot moves only the
    // eye, which a distant map does not see), so each angle's share is the turned source's.
    let mut shares = Vec::with_capacity(frames.len());
    let mut last: Option<(f32, f64)> = None;
    for f in frames {
        let share = match last {
            Some((a, s)) if a == f.angle && f.env == 0 => s,
            _ if f.env != 0 => 0.0,
            _ => {
                let cam =
                    tnvs::camera::Camera::on_orbit(f.angle, scene.elevation, width, height, fov)?;
                source.share(&cam, SHARE_STEP)
            }
        };
        last = (f.env == 0).then_some((f.angle, share));
        shares.push(share);
    }
    Ok((shares, source.fills_hidden()))
}

/// Every `SHARE_STEP`-th pixel each way is tested for the `--json` share of the photo.
const SHARE_STEP: usize = 8;
