//! Scenes with closed-form normal maps, for tests, benches and the golden set (the `test-scenes`
//! feature: not in the shipped build).
//!
//! - [`sphere`]: the unit sphere at the orbit's centre. `N1` is the outward normal at the
//!   near intersection of the pixel ray; the ray refracts (Snell, IoR `ior`) and `N2` is the
//!   inward normal at the far intersection, `C − p2`, so `N2·t1 < 0` (docs/design.md "Normals"). It looks the
//!   same from every orbit angle, so one map serves all θ.
//! - [`wavy_slab`]: a frame fully covered by a glass slab whose two faces are sums of
//!   sinusoids; realistic spread of normals, some total internal reflection. The render bench
//!   uses it.

use crate::camera::Camera;
use crate::normals::NormalMaps;
use crate::optics::refract;
use glam::Vec3;

/// Normal maps of the unit sphere seen by `camera` (coverage 1 where the pixel-centre ray
/// hits, else background).
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) fn sphere(camera: &Camera, ior: f32) -> NormalMaps {
    let mut m = NormalMaps::background(camera.width, camera.height);
    // The sphere's centre in camera space.
    let c = camera.to_camera(Vec3::ZERO - camera.eye);
    for j in 0..camera.height {
        for i in 0..camera.width {
            let d = camera.ray_cam(i, j);
            // |t·d − c|² = 1  →  t² − 2t(d·c) + |c|² − 1 = 0.
            let b = d.dot(c);
            let disc = b * b - (c.length_squared() - 1.0);
            if disc < 0.0 {
                continue;
            }
            let p1 = (b - disc.sqrt()) * d;
            let n1 = (p1 - c).normalize();
            let Some(t1) = refract(d, n1, 1.0 / ior) else {
                continue;
            };
            // Second root along t1 from p1 on the unit sphere: s = −2 (p1 − c)·t1.
            let p2 = p1 - 2.0 * (p1 - c).dot(t1) * t1;
            let n2 = (c - p2).normalize();
            m.set(i, j, n1, n2, 1.0);
        }
    }
    m
}

/// A `width × height` frame fully covered by a wavy glass slab facing the camera.
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) fn wavy_slab(width: usize, height: usize) -> NormalMaps {
    let mut m = NormalMaps::background(width, height);
    for j in 0..height {
        for i in 0..width {
            let (x, y) = (i as f32 / width as f32, j as f32 / height as f32);
            // Height-field gradients of each face; the back face ripples faster.
            let g1 = (
                0.45 * (9.0 * x + 2.0 * y).sin(),
                0.35 * (7.0 * y - 3.0 * x).cos(),
            );
            let g2 = (
                0.8 * (23.0 * x).cos() * (5.0 * y).sin(),
                0.7 * (19.0 * y + 4.0 * x).sin(),
            );
            let n1 = Vec3::new(-g1.0, -g1.1, 1.0).normalize();
            // Inward normal of the back face: it also points towards the camera (+Z).
            let n2 = Vec3::new(-g2.0, -g2.1, 1.0).normalize();
            m.set(i, j, n1, n2, 1.0);
        }
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::DEFAULT_FOV_DEG;

    #[test]
    fn sphere_normals_follow_the_conventions() {
        let cam = Camera::orbit(0.0, 64, 48, DEFAULT_FOV_DEG).unwrap();
        let m = sphere(&cam, 1.4723);
        let mut hits = 0;
        for j in 0..48 {
            for i in 0..64 {
                let k = j * 64 + i;
                if m.mask[k] == 0.0 {
                    continue;
                }
                hits += 1;
                let d = cam.ray_cam(i, j);
                let (n1, n2) = (m.n1_at(k), m.n2_at(k));
                assert!((n1.length() - 1.0).abs() < 1e-5 && (n2.length() - 1.0).abs() < 1e-5);
                assert!(n1.dot(d) < 0.0, "N1 faces the camera");
                let t1 = refract(d, n1, 1.0 / 1.4723).unwrap();
                assert!(n2.dot(t1) < 0.0, "N2 faces against the ray inside");
            }
        }
        // Angular radius asin(1/3): tan = 0.3536 against a half-width of tan(fov/2) = 0.618, i.e.
        // 18.3 pixels of 32, so about π·18.3² ≈ 1050 pixels.
        assert!(hits > 950 && hits < 1150, "{hits}");
        // The centre pixel sees the sphere head-on.
        let k = 24 * 64 + 32;
        assert!(m.n1_at(k).z > 0.99 && m.n2_at(k).z > 0.99);
    }
}
