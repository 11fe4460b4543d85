//! True layers (issue "Layered scene model"): every interface each pixel-centre ray of a
//! camera crosses, found by straight-ray depth peeling — intersect, step just past the hit,
//! intersect again — until the ray leaves the scene, in the project's layer model
//! ([`crate::layers::Layers`]: distances from the eye, outward normals in camera space).

use super::shape::Shape;
use crate::camera::Camera;
use crate::layers::{Layers, MAX_LAYERS};

/// How far past a hit the next search starts (world units): far below any wall the
/// families have, far above the intersection tests' error.
const STEP: f32 = 1e-4;

/// The layers of `shape` seen by `camera`, with `coverage` (one value a pixel) as their mask.
pub fn peel(shape: &dyn Shape, camera: &Camera, coverage: &[f32]) -> Layers {
    let (w, h) = (camera.width, camera.height);
    let mut hits: Vec<Vec<(f32, glam::Vec3)>> = Vec::with_capacity(w * h);
    for p in 0..w * h {
        let d = camera.to_world(camera.ray_cam(p % w, p / w));
        let mut along = Vec::new();
        let mut t = STEP;
        while along.len() < MAX_LAYERS {
            let Some(hit) = shape.intersect(camera.eye, d, t) else { break };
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
    use crate::synth::shape::UnitSphere;

    #[test]
    fn the_sphere_has_two_layers_in_closed_form_and_a_hollow_bottle_four() {
        let cam = Camera::orbit(0.0, 64, 48, crate::camera::DEFAULT_FOV_DEG).unwrap();
        let l = peel(&UnitSphere, &cam, &vec![1.0; 64 * 48]);
        assert_eq!(l.depth.len(), 2);
        let p = 24 * 64 + 32;
        let d = cam.to_world(cam.ray_cam(32, 24));
        // |eye + t d| = 1: t = −b ∓ √(b² − c) with b = eye·d, c = |eye|² − 1.
        let (b, c) = (cam.eye.dot(d), cam.eye.length_squared() - 1.0);
        assert!((l.depth[0][p] - (-b - (b * b - c).sqrt())).abs() < 1e-4);
        assert!((l.depth[1][p] - (-b + (b * b - c).sqrt())).abs() < 1e-4);
        assert!(l.normal[0][p].z > 0.9 && l.normal[1][p].z < -0.9, "outward: towards the eye, then away");
        let bottle = crate::synth::spec::ShapeSpec::parse("bottle:3").unwrap().build().unwrap();
        let l = peel(bottle.as_ref(), &cam, &vec![1.0; 64 * 48]);
        assert!((0..64 * 48).any(|p| l.count(p) == 4), "a hollow bottle's middle is crossed four times");
        assert!((0..64 * 48).all(|p| l.count(p).is_multiple_of(2)), "a closed mesh is crossed an even number of times");
    }
}
