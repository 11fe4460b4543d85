//! Would copy do better? Copy — the photo's object pixels over each view's background — is
//! exact at the source view and wrong by however much the glass's look changes as the view
//! turns: little for a thin-walled bottle, a lot for a thick tumbler. The fitted solid is a
//! model of that change. Traced at the source view and at the clip's views, it says what copy
//! would score if the solid were the object: its own source view pasted over each view's
//! background, against its own view. On the test split this estimate follows copy's real
//! score within about 1 dB on every glassware family (`docs/revolution.md`, "Choosing a
//! model"), so `auto` can set the revolution model's fit against the photo beside it, before
//! rendering anything.

use super::lookup::{ExitTable, Samples};
use super::solid::Solid;
use crate::camera::Camera;
use crate::envmap::EnvMap;
use crate::metrics::psnr;
use crate::normals::NormalMaps;
use crate::render::{render, Frame, RenderInputs, ShadeParams};
use glam::Vec3;

/// Views the estimate is made at, at most: spread over the clip's.
const MAX_VIEWS: usize = 6;
/// The estimate is made with the photo reduced by a whole factor until its larger side is at
/// most this: the size it was measured at on the test split (256×192), and a sixth of the
/// cost of a 480×360 photo's.
const MAX_SIDE: usize = 256;
/// Exits kept per pixel for the estimate (the clip keeps more; the estimate is a mean).
const KEEP: usize = 4;

/// Copy's masked PSNR (dB, the mean over up to `MAX_VIEWS` of `angles`, the source view
/// left out) judged on `solid`: `photo_camera` is the photo's view, `mask` its coverage, `env`
/// its map, `params` its IoR and exposure. `None` when no angle but the source view is asked
/// for: there copy is the photo itself, exact.
pub(crate) fn copy_psnr_db(
    solid: &Solid,
    photo_camera: &Camera,
    mask: &[f32],
    env: &EnvMap,
    params: ShadeParams,
    angles: &[f32],
    threads: usize,
) -> anyhow::Result<Option<f64>> {
    let mut views: Vec<f32> = angles.iter().copied().filter(|a| *a != 0.0).collect();
    views.sort_by(f32::total_cmp);
    views.dedup();
    if views.is_empty() {
        return Ok(None);
    }
    let views: Vec<f32> = if views.len() <= MAX_VIEWS {
        views
    } else {
        (0..MAX_VIEWS)
            .map(|k| views[k * (views.len() - 1) / (MAX_VIEWS - 1)])
            .collect()
    };
    let f = photo_camera
        .width
        .max(photo_camera.height)
        .div_ceil(MAX_SIDE)
        .max(1);
    let (w, h) = (photo_camera.width / f, photo_camera.height / f);
    let mask = &reduce(mask, photo_camera.width, f, w, h);
    let pivot = Vec3::new(solid.profile.axis.x, 0.0, solid.profile.axis.y);
    let source = photo_camera.resized(w, h)?;
    let table = ExitTable::trace(
        &solid.shape(),
        &source,
        params.ior(),
        Samples::everywhere(1),
        KEEP,
        threads,
    );
    let no_object = NormalMaps::background(w, h);
    let model_source = table
        .frame(Some(&no_object), &source, &source, env, params, threads)?
        .rgb;
    let mut sum = 0.0;
    for &theta in &views {
        let view = source.turned_about(pivot, theta)?;
        let model_view = table
            .frame(Some(&no_object), &view, &source, env, params, threads)?
            .rgb;
        let mut background = Frame::new(w, h);
        render(
            &RenderInputs::new(&no_object, &view, env, params),
            &mut background,
            threads,
        )?;
        // The solid turns about its own axis, so its silhouette stays the photo's: copy is the
        // source view on the mask, the view's background off it.
        let copy: Vec<f32> = background
            .rgb
            .iter()
            .enumerate()
            .map(|(k, &b)| mask[k / 3] * model_source[k] + (1.0 - mask[k / 3]) * b)
            .collect();
        sum += psnr(&copy, &model_view, Some(mask));
    }
    Ok(Some(sum / views.len() as f64))
}

/// `mask` (`width` wide) box-reduced by `f` to `w × h`.
fn reduce(mask: &[f32], width: usize, f: usize, w: usize, h: usize) -> Vec<f32> {
    if f == 1 {
        return mask[..w * h].to_vec();
    }
    let norm = 1.0 / (f * f) as f32;
    (0..w * h)
        .map(|p| {
            (0..f * f)
                .map(|q| mask[((p / w) * f + q / f) * width + (p % w) * f + q % f])
                .sum::<f32>()
                * norm
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::quantity::{Exposure, Ior};
    use crate::revolution::solid::{Inside, Profile};
    use glam::Vec2;

    fn glass(inside: Inside) -> Solid {
        let y: Vec<f32> = (0..=20).map(|k| -0.6 + 1.2 * k as f32 / 20.0).collect();
        let r = vec![0.45; y.len()];
        Solid {
            profile: Profile {
                axis: Vec2::ZERO,
                y,
                r,
            },
            inside,
        }
    }

    fn mask_of(solid: &Solid, cam: &Camera) -> Vec<f32> {
        use crate::trace::shape::Shape;
        let shape = solid.shape();
        (0..cam.width * cam.height)
            .map(|p| {
                f32::from(
                    shape
                        .intersect(
                            cam.eye,
                            cam.to_world(cam.ray_cam(p % cam.width, p / cam.width)),
                            1e-4,
                        )
                        .is_some(),
                )
            })
            .collect()
    }

    /// Copy's real score: the glass path traced at the source view (the photo) pasted over
    /// each view's background, against the glass traced at that view.
    fn copy_traced(solid: &Solid, env: &EnvMap, angles: &[f32]) -> f64 {
        use crate::trace::path::{Faint, TraceParams};
        use crate::trace::view::render_view_sampled;
        let shape = solid.shape();
        let traced = |cam: &Camera| {
            let p = TraceParams {
                ior: 1.5,
                max_depth: 16,
                min_weight: 0.01,
                level: env.level_for_footprint(cam.pixel_footprint_rad()),
                faint: Faint::Drop,
            };
            render_view_sampled(&shape, cam, env, &p, 4, 1, true)
        };
        let photo = traced(&Camera::orbit(0.0, 96, 72, 40.0).unwrap());
        let mask = &photo.normals.mask;
        let mut sum = 0.0;
        for &theta in angles {
            let cam = Camera::orbit(theta, 96, 72, 40.0).unwrap();
            let view = traced(&cam);
            let level = env.level_for_footprint(cam.pixel_footprint_rad());
            let copy: Vec<f32> = (0..96 * 72 * 3)
                .map(|k| {
                    let p = k / 3;
                    let bg = env.lookup(level, cam.to_world(cam.ray_cam(p % 96, p / 96)))[k % 3];
                    mask[p] * photo.rgb[k] + (1.0 - mask[p]) * bg
                })
                .collect();
            sum += psnr(&copy, &view.rgb, Some(mask));
        }
        sum / angles.len() as f64
    }

    /// On a thin-walled and a solid glass cylinder, copy judged on the solid follows copy's
    /// real score (the glass path traced, not looked up); a clip of the source view alone
    /// asks nothing of copy.
    #[test]
    fn copy_judged_on_the_solid_follows_copys_traced_score() {
        let cam = Camera::orbit(0.0, 96, 72, 40.0).unwrap();
        // Wide vertical stripes: a map that changes with azimuth, as a room does, so turning
        // the view moves what the glass refracts.
        let (ew, eh) = (256, 128);
        let rgb: Vec<f32> = (0..ew * eh)
            .flat_map(|p| {
                if (p % ew / 32) % 2 == 0 {
                    [1.0, 0.9, 0.8]
                } else {
                    [0.1, 0.15, 0.2]
                }
            })
            .collect();
        let env = EnvMap::from_rgb(ew, eh, &rgb).unwrap().0;
        let params = ShadeParams::new(Ior::new(1.5).unwrap(), Exposure::ONE);
        let angles = [-6.0, -3.0, 3.0, 6.0];
        for (name, solid) in [
            (
                "thin-walled",
                glass(Inside::Hollow {
                    wall: 0.02,
                    floor: 0.05,
                }),
            ),
            ("solid", glass(Inside::Solid)),
        ] {
            let mask = mask_of(&solid, &cam);
            let judged = copy_psnr_db(&solid, &cam, &mask, &env, params, &angles, 1)
                .unwrap()
                .unwrap();
            let real = copy_traced(&solid, &env, &angles);
            assert!(
                (judged - real).abs() < 1.5,
                "{name}: copy judged {judged:.2} dB, traced {real:.2}"
            );
        }
        let mask = mask_of(&glass(Inside::Solid), &cam);
        assert_eq!(
            copy_psnr_db(&glass(Inside::Solid), &cam, &mask, &env, params, &[0.0], 1).unwrap(),
            None
        );
    }
}
