//! A geometric prior from the mask alone (issue "Networks that predict the layers", item 2):
//! the silhouette inflated into a balloon. `d` is each object pixel's Euclidean distance to
//! the nearest background pixel and `D` the largest; the height `h = √(d (2D − d))` is a
//! sphere's for a disc and rises vertically at the contour, so the prior's normals are exact
//! there (perpendicular to the ray and to the contour) and smooth inside. The front layer
//! sits `h` in front of the plane through the orbit's centre, the back layer `h` behind it;
//! their normals follow the height's gradient, mirrored in depth.

use super::Layers;
use crate::camera::{Camera, ORBIT_RADIUS};
use glam::Vec3;

/// Squared Euclidean distance transform of one line (Felzenszwalb and Huttenlocher 2012):
/// `f` holds 0 at sources and a large value elsewhere; returns the lower envelope.
fn edt_1d(f: &[f32]) -> Vec<f32> {
    let n = f.len();
    // v: the parabolas of the lower envelope; z: where each starts to be the lowest.
    let mut v = vec![0usize; n];
    let mut z = vec![0.0f32; n + 1];
    let mut k = 0;
    z[0] = f32::NEG_INFINITY;
    z[1] = f32::INFINITY;
    let cross = |q: usize, p: usize| ((f[q] + (q * q) as f32) - (f[p] + (p * p) as f32)) / (2.0 * (q as f32 - p as f32));
    for q in 1..n {
        let mut s = cross(q, v[k]);
        // z[0] is −∞, so this stops at k = 0 at the latest.
        while s <= z[k] {
            k -= 1;
            s = cross(q, v[k]);
        }
        k += 1;
        v[k] = q;
        z[k] = s;
        z[k + 1] = f32::INFINITY;
    }
    k = 0;
    (0..n)
        .map(|q| {
            while z[k + 1] < q as f32 {
                k += 1;
            }
            (q as f32 - v[k] as f32).powi(2) + f[v[k]]
        })
        .collect()
}

/// Each pixel's distance (in pixels) to the nearest pixel with `inside` false; pixels
/// outside the image count as outside.
pub fn distance_to_outside(inside: &[bool], w: usize, h: usize) -> Vec<f32> {
    // Padded by one pixel of outside all round, so the image's edge is a boundary.
    let (pw, ph) = (w + 2, h + 2);
    let big = ((pw * pw + ph * ph) as f32).max(1.0);
    let mut g = vec![big; pw * ph];
    for y in 0..ph {
        for x in 0..pw {
            let out = x == 0 || y == 0 || x == pw - 1 || y == ph - 1 || !inside[(y - 1) * w + (x - 1)];
            if out {
                g[y * pw + x] = 0.0;
            }
        }
    }
    for x in 0..pw {
        let col: Vec<f32> = (0..ph).map(|y| g[y * pw + x]).collect();
        for (y, v) in edt_1d(&col).into_iter().enumerate() {
            g[y * pw + x] = v;
        }
    }
    let mut out = vec![0.0; w * h];
    for y in 0..ph {
        let row = edt_1d(&g[y * pw..(y + 1) * pw]);
        if y >= 1 && y <= h {
            for x in 1..=w {
                out[(y - 1) * w + (x - 1)] = row[x].sqrt();
            }
        }
    }
    out
}

/// The balloon's height field over a `w`×`h` coverage mask: which pixels are inside
/// (coverage ≥ ½) and each pixel's height in pixels (0 outside).
struct Height {
    w: usize,
    h: usize,
    inside: Vec<bool>,
    height: Vec<f32>,
}

impl Height {
    fn of(mask: &[f32], w: usize, h: usize) -> Height {
        let inside: Vec<bool> = mask.iter().map(|&m| m >= 0.5).collect();
        let d = distance_to_outside(&inside, w, h);
        let dmax = d.iter().copied().fold(0.0f32, f32::max).max(1.0);
        // Half a pixel inside the contour so the first ring is not flat.
        let height = d
            .iter()
            .map(|&d| {
                if d > 0.0 {
                    let e = (d - 0.5).max(0.0);
                    (e * (2.0 * dmax - e)).max(0.0).sqrt()
                } else {
                    0.0
                }
            })
            .collect();
        Height { w, h, inside, height }
    }

    fn at(&self, x: isize, y: isize) -> f32 {
        if x < 0 || y < 0 || x >= self.w as isize || y >= self.h as isize {
            0.0
        } else {
            self.height[y as usize * self.w + x as usize]
        }
    }

    /// The front and back layers' outward normals at inside pixel `p`, camera space.
    fn normals(&self, p: usize) -> (Vec3, Vec3) {
        let (x, y) = ((p % self.w) as isize, (p / self.w) as isize);
        let (hx, hy) = ((self.at(x + 1, y) - self.at(x - 1, y)) / 2.0, (self.at(x, y + 1) - self.at(x, y - 1)) / 2.0);
        // Image y grows downwards, camera y upwards.
        (Vec3::new(-hx, hy, 1.0).normalize(), Vec3::new(-hx, hy, -1.0).normalize())
    }
}

/// The balloon prior of a coverage `mask` seen by `camera` (the source view): two layers.
pub fn balloon(mask: &[f32], camera: &Camera) -> Layers {
    let (w, h) = (camera.width, camera.height);
    let hf = Height::of(mask, w, h);
    let mut layers = Layers::empty(w, h, 2);
    layers.mask.copy_from_slice(mask);
    // World size of a pixel at the orbit's centre.
    let pixel = camera.pixel_footprint_rad() * ORBIT_RADIUS;
    for p in (0..w * h).filter(|&p| hf.inside[p]) {
        let ray = camera.ray_cam(p % w, p / w);
        // The ray's distance to the plane through the orbit's centre facing the camera.
        let centre = ORBIT_RADIUS / (-ray.z);
        let dz = hf.height[p] * pixel / (-ray.z);
        layers.depth[0][p] = (centre - dz).max(1e-3);
        layers.depth[1][p] = centre + dz.max(1e-4);
        (layers.normal[0][p], layers.normal[1][p]) = hf.normals(p);
    }
    layers
}

/// The balloon prior as the paper's normal maps (what the S1 networks with a prior take as
/// input, `models/train/prior.py::prior_n1n2`): 6 planes of `w`×`h`, N1 = the front normal,
/// N2 = minus the back layer's outward normal (the dataset's inward N2, DESIGN §2), zero off
/// the silhouette. Normals depend on the mask's pixels only, not on a camera.
pub fn prior_n1n2(mask: &[f32], w: usize, h: usize) -> Vec<f32> {
    let n = w * h;
    let hf = Height::of(mask, w, h);
    let mut out = vec![0.0f32; 6 * n];
    for p in (0..n).filter(|&p| hf.inside[p]) {
        let (front, back) = hf.normals(p);
        for c in 0..3 {
            out[c * n + p] = front[c];
            out[(3 + c) * n + p] = -back[c];
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distances_are_euclidean() {
        let (w, h) = (9, 7);
        let inside: Vec<bool> = (0..w * h).map(|p| p % w >= 1 && p % w <= 7 && p / w >= 1 && p / w <= 5).collect();
        let d = distance_to_outside(&inside, w, h);
        assert_eq!(d[3 * w + 4], 3.0, "the centre of a 7×5 block is 3 from its edge");
        assert_eq!(d[w + 1], 1.0);
        assert_eq!(d[0], 0.0);
    }

    /// A disc's balloon is nearly the sphere: normals tilt outwards towards the contour.
    #[test]
    fn a_discs_balloon_tilts_to_its_contour() {
        let cam = Camera::orbit(0.0, 64, 64, crate::camera::DEFAULT_FOV_DEG).unwrap();
        let mask: Vec<f32> = (0..64 * 64).map(|p| if ((p % 64) as f32 - 31.5).hypot((p / 64) as f32 - 31.5) < 20.0 { 1.0 } else { 0.0 }).collect();
        let l = balloon(&mask, &cam);
        let centre = l.normal[0][32 * 64 + 32];
        assert!(centre.z > 0.99, "{centre}");
        let rim = l.normal[0][32 * 64 + 51];
        assert!(rim.x > 0.6 && rim.z < 0.8, "near the right contour the normal points right: {rim}");
        assert!(l.depth[0][32 * 64 + 32] < l.depth[1][32 * 64 + 32]);
        // The paper's maps of the same balloon: N1 the front normal, N2 the inward back one.
        let n = 64 * 64;
        let maps = prior_n1n2(&mask, 64, 64);
        let p = 32 * 64 + 51;
        let back = l.normal[1][p];
        assert_eq!([maps[p], maps[n + p], maps[2 * n + p]], [rim.x, rim.y, rim.z]);
        assert_eq!([maps[3 * n + p], maps[4 * n + p], maps[5 * n + p]], [-back.x, -back.y, -back.z]);
        assert!(maps.iter().skip(5).step_by(64 * 64).all(|&v| v == 0.0), "zero off the silhouette");
    }
}
