//! True layers (issue "Layered scene model"): every interface each pixel-centre ray of a
//! camera crosses, found by straight-ray depth peeling — intersect, step just past the hit,
//! intersect again — until the ray leaves the scene, in the project's layer model
//! ([`crate::layers::Layers`]: distances from the eye, outward normals in camera space).

use super::{Layers, MAX_LAYERS};
use crate::camera::Camera;
use crate::trace::shape::Shape;
use crate::trace::view::Window;

/// How far past a hit the next search starts (world units): far below any wall the
/// families have, far above the intersection tests' error.
const STEP: f32 = 1e-4;

/// The layers of `shape` seen by `camera`, with `coverage` (one value a pixel) as their mask.
pub fn peel(shape: &dyn Shape, camera: &Camera, coverage: &[f32]) -> Layers {
    let w = camera.width;
    peel_rays(shape, camera, w, camera.height, coverage, |p| {
        camera.to_world(camera.ray_cam(p % w, p / w))
    })
}

/// The layers along the pixel-centre rays of `window` (a part of `camera`'s frame at its own
/// sampling, such as a dataset crop), with `coverage` as their mask: depths from the eye,
/// normals in `camera`'s space, as for the whole frame.
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) fn peel_window(
    shape: &dyn Shape,
    camera: &Camera,
    window: &Window,
    coverage: &[f32],
) -> Layers {
    let w = window.width;
    peel_rays(shape, camera, w, window.height, coverage, |p| {
        window.ray(camera, (p % w) as f32 + 0.5, (p / w) as f32 + 0.5)
    })
}

/// The layers of a `w`×`h` grid whose pixel `p` looks along the world direction `ray(p)`.
fn peel_rays(
    shape: &dyn Shape,
    camera: &Camera,
    w: usize,
    h: usize,
    coverage: &[f32],
    ray: impl Fn(usize) -> glam::Vec3,
) -> Layers {
    let mut hits: Vec<Vec<(f32, glam::Vec3)>> = Vec::with_capacity(w * h);
    for p in 0..w * h {
        let d = ray(p);
        let mut along = Vec::new();
        let mut t = STEP;
        while along.len() < MAX_LAYERS {
            let Some(hit) = shape.intersect(camera.eye, d, t) else {
                break;
            };
            along.push((hit.t, camera.to_camera(hit.normal)));
            t = hit.t + STEP;
        }
        hits.push(along);
    }
    let k = hits.iter().map(Vec::len).max().unwrap_or(0).max(1);
    let mut layers = Layers::empty(w, h, k);
    layers.mask.copy_from_slice(coverage);
    for (p, along) in hits.iter().enumerate() {
        for (l, &(t, n)) in along.iter().enumerate() {
            layers.depth[l][p] = t;
            layers.normal[l][p] = n;
        }
    }
    layers
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trace::shape::UnitSphere;

    #[test]
    fn the_sphere_has_two_layers_in_closed_form() {
        let cam = Camera::orbit(0.0, 64, 48, crate::camera::DEFAULT_FOV_DEG).unwrap();
        let l = peel(&UnitSphere, &cam, &vec![1.0; 64 * 48]);
        assert_eq!(l.depth.len(), 2);
        let p = 24 * 64 + 32;
        let d = cam.to_world(cam.ray_cam(32, 24));
        // |eye + t d| = 1: t = −b ∓ √(b² − c) with b = eye·d, c = |eye|² − 1.
        let (b, c) = (cam.eye.dot(d), cam.eye.length_squared() - 1.0);
        assert!((l.depth[0][p] - (-b - (b * b - c).sqrt())).abs() < 1e-4);
        assert!((l.depth[1][p] - (-b + (b * b - c).sqrt())).abs() < 1e-4);
        assert!(
            l.normal[0][p].z > 0.9 && l.normal[1][p].z < -0.9,
            "outward: towards the eye, then away"
        );
    }

    #[test]
    fn a_window_at_the_frame_sampling_peels_what_the_frame_does() {
        let cam = Camera::orbit(3.0, 64, 48, crate::camera::DEFAULT_FOV_DEG).unwrap();
        let whole = peel(&UnitSphere, &cam, &vec![1.0; 64 * 48]);
        // The 16×16 window at frame pixel (24, 16), one window pixel per frame pixel.
        let win = Window {
            x0: 24.0,
            y0: 16.0,
            scale: 1.0,
            width: 16,
            height: 16,
        };
        let part = peel_window(&UnitSphere, &cam, &win, &vec![1.0; 256]);
        for p in 0..256 {
            let q = (16 + p / 16) * 64 + 24 + p % 16;
            assert_eq!(part.count(p), whole.count(q));
            for k in 0..part.count(p) {
                assert!(
                    (part.depth[k][p] - whole.depth[k][q]).abs() < 1e-5
                        && part.normal[k][p].dot(whole.normal[k][q]) > 0.99999
                );
            }
        }
    }
}
