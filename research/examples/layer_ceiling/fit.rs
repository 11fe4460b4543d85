//! The predicted layers fitted to the photo through the tracer (`--fit`, issue "Networks that
//! predict the layers": the photo's environment as a constraint at test time). Where `--env`
//! is the photo's own, the source view traced through the layers can be compared with the
//! photo itself; the fit searches a small family of reshapings of the network's layers for
//! the one whose source view is nearest the photo, and every other view then uses it.
//!
//! The family is two numbers that a network's systematic errors would show in: the *tilt* of
//! every normal away from its pixel's ray (n = a·r + t with t ⊥ r becomes a·r + γ·t, made unit:
//! γ > 1 bends the light more) and the *spacing* of each pixel's interfaces behind its first
//! (d_k = d_0 + s·(d_k − d_0): how thick the object is). Both act on what refraction depends
//! on and keep the layers a valid stack (depths increasing, normals unit).

use glam::Vec3;
use tnvs::layers::Layers;

/// The tilts γ searched (1: the network's normals).
pub const TILTS: [f32; 6] = [0.5, 0.7, 0.85, 1.0, 1.2, 1.5];
/// The spacings s searched (1: the network's depths).
pub const SPACINGS: [f32; 5] = [0.6, 0.8, 1.0, 1.25, 1.6];

/// The reshaping a fit chose, and the source view's PSNR against the photo (dB) before and
/// after it.
#[derive(Debug, Clone, Copy)]
pub struct Fitted {
    pub tilt: f32,
    pub spacing: f32,
    pub before_db: f64,
    pub after_db: f64,
}

/// `layers` reshaped by `tilt` and `spacing`; `rays` are the crop pixels' camera-space rays.
pub fn reshape(layers: &Layers, rays: &[Vec3], tilt: f32, spacing: f32) -> Layers {
    let mut out = layers.clone();
    for (p, ray) in rays.iter().enumerate().take(layers.width * layers.height) {
        let n = layers.count(p);
        if n == 0 {
            continue;
        }
        let r = ray.normalize();
        let d0 = layers.depth[0][p];
        for k in 0..n {
            let nk = layers.normal[k][p];
            let a = nk.dot(r);
            out.normal[k][p] = (a * r + tilt * (nk - a * r)).normalize_or(nk);
            out.depth[k][p] = d0 + spacing * (layers.depth[k][p] - d0);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_identity_reshaping_keeps_the_layers_and_tilt_bends_away_from_the_ray() {
        let mut l = Layers::empty(1, 1, 2);
        l.mask[0] = 1.0;
        l.depth[0][0] = 2.0;
        l.depth[1][0] = 3.0;
        l.normal[0][0] = Vec3::new(0.6, 0.0, 0.8);
        l.normal[1][0] = Vec3::new(0.6, 0.0, -0.8);
        let rays = [Vec3::new(0.0, 0.0, -1.0)];
        let same = reshape(&l, &rays, 1.0, 1.0);
        assert!((same.normal[0][0] - l.normal[0][0]).length() < 1e-6 && same.depth == l.depth);
        let bent = reshape(&l, &rays, 1.5, 2.0);
        let angle = |n: Vec3| n.angle_between(-rays[0]).to_degrees();
        assert!(angle(bent.normal[0][0]) > angle(l.normal[0][0]) + 5.0);
        assert!((bent.normal[0][0].length() - 1.0).abs() < 1e-6);
        assert_eq!(bent.depth[1][0], 4.0);
    }
}
