//! A geometric prior from the mask alone (issue "Networks that predict the layers", item 2):
//! the silhouette inflated into a balloon. `d` is each object pixel's Euclidean distance to
//! the nearest background pixel and `D` the largest; the height `h = √(d (2D − d))` is a
//! sphere's for a disc and rises vertically at the contour, so the prior's normals are exact
//! there (perpendicular to the ray and to the contour) and smooth inside. The front layer
//! sits `h` in front of the plane through the orbit's centre, the back layer `h` behind it;
//! their normals follow the height's gradient, mirrored in depth.
//!
//! A second prior reads the mask as an upright solid of revolution seen from the side
//! (`revolution`): each row a horizontal circle whose tangents from the eye are the row's
//! outer edges. Glassware and tori are that, and the balloon is 16–31° off on them.

use super::Layers;
use crate::camera::{Camera, ORBIT_RADIUS};
pub(crate) use crate::distance::distance_to_outside;
use glam::{DVec3, Vec3};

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
        Height {
            w,
            h,
            inside,
            height,
        }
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
        let (hx, hy) = (
            (self.at(x + 1, y) - self.at(x - 1, y)) / 2.0,
            (self.at(x, y + 1) - self.at(x, y - 1)) / 2.0,
        );
        // Image y grows downwards, camera y upwards.
        (
            Vec3::new(-hx, hy, 1.0).normalize(),
            Vec3::new(-hx, hy, -1.0).normalize(),
        )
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
/// N2 = minus the back layer's outward normal (the dataset's inward N2, docs/design.md "Normals"), zero off
/// the silhouette. Normals depend on the mask's pixels only, not on a camera.
pub(crate) fn prior_n1n2(mask: &[f32], w: usize, h: usize) -> Vec<f32> {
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

/// The horizontal distance from the eye to the axis [`revolution`] assumes: the orbit's pivot
/// is [`ORBIT_RADIUS`] along the ray through the object (`scene.rs`).
pub(crate) const AXIS_DISTANCE: f32 = ORBIT_RADIUS;

/// Rows either side of a row over which [`revolution`] fits the profile's slope: the
/// silhouette steps by a pixel every few rows, noise at one row's distance.
pub(crate) const SLOPE_ROWS: usize = 3;

/// One covered row's circle: the azimuths of its centre and its radius, and the height at
/// which its plane passes the axis.
#[derive(Debug, Clone, Copy)]
struct RowCircle {
    centre: f64,
    radius: f64,
    height: f64,
}

/// The surface-of-revolution prior of a `w`×`h` coverage `mask` seen along camera-space unit
/// pixel-centre `rays` (x right, y up, z towards the camera, the camera level so that the
/// world's vertical is camera y): the front and the back layers' outward unit normals per
/// pixel, zero off the silhouette. `models/train/prior.py::revolution` is the same in numpy.
///
/// Each row is a horizontal cross-section of a solid of revolution about a vertical axis: the
/// row's outer edges (sub-pixel, from the coverage of the outermost pixels) are the two tangents from the eye to a circle whose centre lies on their bisector,
/// [`AXIS_DISTANCE`] away horizontally, so its radius is that distance times the sine of
/// half the angle between them. Each covered pixel's ray meets the circle at the front and
/// at the back (a ray that passes outside it, as an asymmetric row gives, touches it at its
/// nearest point); the normal there is the circle's outward radius tilted by the profile's
/// slope dR/dy fitted over [`SLOPE_ROWS`] rows either side (the surface ρ = R(y) has gradient
/// (∂ρ/∂x, −R′, ∂ρ/∂z)). Exact for upright glassware and tori seen from the side but where a
/// horizontal face (a rim, a foot) shows; as wrong as the silhouette is asymmetric otherwise.
pub(crate) fn revolution(mask: &[f32], rays: &[Vec3], w: usize, h: usize) -> [Vec<Vec3>; 2] {
    assert!(
        mask.len() == w * h && rays.len() == w * h,
        "revolution: a {w}×{h} mask and rays"
    );
    let mut front = vec![Vec3::ZERO; w * h];
    let mut back = vec![Vec3::ZERO; w * h];
    // In f64: a ray near a circle's tangent takes the root of a small difference, where
    // f32's rounding would show (2e-4 against training's numpy).
    let d = AXIS_DISTANCE as f64;
    let azimuth = |r: Vec3| (r.x as f64).atan2(-(r.z as f64));
    let circles: Vec<Option<RowCircle>> = (0..h)
        .map(|j| {
            let row = &mask[j * w..(j + 1) * w];
            let first = row.iter().position(|&m| m >= 0.5)?;
            let last = row.iter().rposition(|&m| m >= 0.5)?;
            // Sub-pixel edges (pixel i spans [i, i + 1)): the outermost pixels with coverage
            // ≥ ½, reached into by as much as they are uncovered, and the runs of partly
            // covered pixels beyond them by their coverage. Each edge reads its own side only,
            // so the prior of a mirrored row is the mirrored prior.
            let cover = |m: f32| m.clamp(0.0, 1.0) as f64;
            let beyond = |run: &mut dyn Iterator<Item = &f32>| {
                run.take_while(|&&m| m > 0.0)
                    .map(|&m| cover(m))
                    .sum::<f64>()
            };
            let x_lo =
                first as f64 + (1.0 - cover(row[first])) - beyond(&mut row[..first].iter().rev());
            let x_hi = last as f64 + cover(row[last]) + beyond(&mut row[last + 1..].iter());
            let az: Vec<f64> = rays[j * w..(j + 1) * w]
                .iter()
                .map(|&r| azimuth(r))
                .collect();
            // The azimuth at a continuous position, linear between pixel centres (i + ½) and
            // extrapolated beyond the outermost ones.
            let per_pixel = (az[w - 1] - az[0]) / (w.max(2) - 1) as f64;
            let at = |x: f64| {
                let f = (x - 0.5).clamp(0.0, (w - 1) as f64);
                let i0 = (f as usize).min(w.saturating_sub(2));
                let i1 = (i0 + 1).min(w - 1);
                let t = f - i0 as f64;
                az[i0] * (1.0 - t) + az[i1] * t + (x - 0.5 - f) * per_pixel
            };
            let (lo, hi) = (at(x_lo), at(x_hi));
            let centre = 0.5 * (lo + hi);
            // Where the row's plane passes the axis: a camera row's rays share their rise per
            // unit of depth, b = y / −z, so the one at the axis's azimuth rises D·b·cos c there.
            let r = rays[j * w].as_dvec3();
            Some(RowCircle {
                centre,
                radius: d * (0.5 * (hi - lo)).sin(),
                height: d * r.y / (-r.z).max(1e-9) * centre.cos(),
            })
        })
        .collect();
    for j in 0..h {
        let Some(c) = circles[j] else { continue };
        // Least-squares slope of the radius against height over the covered rows near j.
        let near: Vec<RowCircle> = (j.saturating_sub(SLOPE_ROWS)..(j + SLOPE_ROWS + 1).min(h))
            .filter_map(|k| circles[k])
            .collect();
        let n = near.len() as f64;
        let (my, mr) = (
            near.iter().map(|c| c.height).sum::<f64>() / n,
            near.iter().map(|c| c.radius).sum::<f64>() / n,
        );
        let var: f64 = near.iter().map(|c| (c.height - my).powi(2)).sum();
        let slope = if var > 0.0 {
            near.iter()
                .map(|c| (c.height - my) * (c.radius - mr))
                .sum::<f64>()
                / var
        } else {
            0.0
        };
        let axis = (d * c.centre.sin(), -d * c.centre.cos());
        for i in (0..w).filter(|&i| mask[j * w + i] >= 0.5) {
            let p = j * w + i;
            let a = azimuth(rays[p]);
            let delta = a - c.centre;
            let half = (c.radius * c.radius - (d * delta.sin()).powi(2))
                .max(0.0)
                .sqrt();
            let along = d * delta.cos();
            for (u, out) in [(along - half, &mut front), (along + half, &mut back)] {
                let (nx, nz) = (u * a.sin() - axis.0, -u * a.cos() - axis.1);
                let len = nx.hypot(nz).max(1e-12);
                out[p] = DVec3::new(nx / len, -slope, nz / len).normalize().as_vec3();
            }
        }
    }
    [front, back]
}

/// [`revolution`] as the paper's normal maps, in [`prior_n1n2`]'s layout and convention:
/// 6 planes, N1 = the front normal, N2 = minus the back layer's outward normal.
pub(crate) fn revolution_n1n2(mask: &[f32], rays: &[Vec3], w: usize, h: usize) -> Vec<f32> {
    let n = w * h;
    let [front, back] = revolution(mask, rays, w, h);
    let mut out = vec![0.0f32; 6 * n];
    for p in 0..n {
        for c in 0..3 {
            out[c * n + p] = front[p][c];
            out[(3 + c) * n + p] = -back[p][c];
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
        let inside: Vec<bool> = (0..w * h)
            .map(|p| p % w >= 1 && p % w <= 7 && p / w >= 1 && p / w <= 5)
            .collect();
        let d = distance_to_outside(&inside, w, h);
        assert_eq!(
            d[3 * w + 4],
            3.0,
            "the centre of a 7×5 block is 3 from its edge"
        );
        assert_eq!(d[w + 1], 1.0);
        assert_eq!(d[0], 0.0);
    }

    /// A disc's balloon is nearly the sphere: normals tilt outwards towards the contour.
    #[test]
    fn a_discs_balloon_tilts_to_its_contour() {
        let cam = Camera::orbit(0.0, 64, 64, crate::camera::DEFAULT_FOV_DEG).unwrap();
        let mask: Vec<f32> = (0..64 * 64)
            .map(|p| {
                if ((p % 64) as f32 - 31.5).hypot((p / 64) as f32 - 31.5) < 20.0 {
                    1.0
                } else {
                    0.0
                }
            })
            .collect();
        let l = balloon(&mask, &cam);
        let centre = l.normal[0][32 * 64 + 32];
        assert!(centre.z > 0.99, "{centre}");
        let rim = l.normal[0][32 * 64 + 51];
        assert!(
            rim.x > 0.6 && rim.z < 0.8,
            "near the right contour the normal points right: {rim}"
        );
        assert!(l.depth[0][32 * 64 + 32] < l.depth[1][32 * 64 + 32]);
        // The paper's maps of the same balloon: N1 the front normal, N2 the inward back one.
        let n = 64 * 64;
        let maps = prior_n1n2(&mask, 64, 64);
        let p = 32 * 64 + 51;
        let back = l.normal[1][p];
        assert_eq!(
            [maps[p], maps[n + p], maps[2 * n + p]],
            [rim.x, rim.y, rim.z]
        );
        assert_eq!(
            [maps[3 * n + p], maps[4 * n + p], maps[5 * n + p]],
            [-back.x, -back.y, -back.z]
        );
        assert!(
            maps.iter().skip(5).step_by(64 * 64).all(|&v| v == 0.0),
            "zero off the silhouette"
        );
    }

    /// A vertical cone's frustum about the orbit's axis, seen by the source camera: its
    /// coverage from 8×8 samples a pixel; the prior's front normals against the frustum's own
    /// (radius falling linearly with height, so the slope term is tested too), over pixels
    /// away from its top and bottom faces.
    #[test]
    fn an_upright_frustum_is_read_as_one() {
        let (w, h) = (96, 72);
        let cam = Camera::orbit(0.0, w, h, crate::camera::DEFAULT_FOV_DEG).unwrap();
        // Radius 0.5 at y = −0.5, 0.3 at y = +0.5: R(y) = 0.4 − 0.2 y, axis x = 0, z = 0 in
        // world space (the camera at z = 3 looking down −z: camera space is world minus eye).
        let radius = |y: f32| 0.4 - 0.2 * y;
        let hit = |o: Vec3, dir: Vec3| -> Option<Vec3> {
            // Nearest t with √(x² + z²) = R(y), |y| ≤ ½, by marching and bisection.
            let inside = |t: f32| {
                let p = o + t * dir;
                p.y.abs() <= 0.5 && p.x.hypot(p.z) <= radius(p.y)
            };
            let mut t = 2.0;
            while t < 4.0 && !inside(t) {
                t += 1e-3;
            }
            if t >= 4.0 {
                return None;
            }
            let (mut lo, mut hi) = (t - 1e-3, t);
            for _ in 0..30 {
                let m = 0.5 * (lo + hi);
                if inside(m) {
                    hi = m
                } else {
                    lo = m
                }
            }
            Some(o + hi * dir)
        };
        let ray_at = |x: f32, y: f32| cam.ray_cam_at(x, y);
        let rays: Vec<Vec3> = (0..w * h).map(|p| cam.ray_cam(p % w, p / w)).collect();
        let mask: Vec<f32> = (0..w * h)
            .map(|p| {
                let (i, j) = ((p % w) as f32, (p / w) as f32);
                let hits = (0..64)
                    .filter(|s| {
                        hit(
                            cam.eye,
                            cam.to_world(ray_at(
                                i + (s % 8) as f32 / 8.0 + 1.0 / 16.0,
                                j + (s / 8) as f32 / 8.0 + 1.0 / 16.0,
                            )),
                        )
                        .is_some()
                    })
                    .count();
                hits as f32 / 64.0
            })
            .collect();
        let [front, back] = revolution(&mask, &rays, w, h);
        let (mut worst, mut n) = (0.0f32, 0);
        for p in (0..w * h).filter(|&p| mask[p] >= 0.5) {
            let Some(q) = hit(cam.eye, cam.to_world(rays[p])) else {
                continue;
            };
            // Away from the silhouette's last pixel and from the rows where the faces' rims,
            // not the wall's tangents, bound the row (and the rows whose slope fit reaches
            // them): the prior cannot see a horizontal face.
            let side = |k: isize| {
                mask.get((p as isize + k) as usize)
                    .is_some_and(|&m| m >= 1.0)
            };
            if q.y.abs() > 0.3 || !(side(-1) && side(1) && side(-(w as isize)) && side(w as isize))
            {
                continue;
            }
            let rho = q.x.hypot(q.z);
            let truth = Vec3::new(q.x / rho, 0.2, q.z / rho).normalize(); // gradient (x/ρ, −R′, z/ρ)
            worst = worst.max(front[p].angle_between(truth).to_degrees());
            assert!(
                back[p].z < 0.0 && front[p].z > 0.0,
                "front faces the camera, back away: {} {}",
                front[p],
                back[p]
            );
            n += 1;
        }
        assert!(n > 250, "{n} pixels checked");
        assert!(worst < 2.0, "worst front normal {worst}°");
        assert!(
            front
                .iter()
                .zip(&mask)
                .all(|(v, &m)| (m >= 0.5) == (*v != Vec3::ZERO)),
            "normals on the silhouette only"
        );
        let maps = revolution_n1n2(&mask, &rays, w, h);
        let p = (h / 2) * w + w / 2 + 5;
        assert_eq!(
            [
                maps[3 * w * h + p],
                maps[4 * w * h + p],
                maps[5 * w * h + p]
            ],
            (-back[p]).to_array()
        );
    }

    /// The prior of a mirrored mask, seen along mirrored rays, is the mirrored prior (the
    /// layered S1 runs on the mirrored photo too): on an asymmetric shape with partly covered
    /// edges, so that neither symmetry nor whole pixels carry it.
    #[test]
    fn the_revolution_prior_mirrors() {
        let (w, h) = (40, 30);
        let cam = Camera::orbit(0.0, w, h, crate::camera::DEFAULT_FOV_DEG).unwrap();
        let rays: Vec<Vec3> = (0..w * h).map(|p| cam.ray_cam(p % w, p / w)).collect();
        let mask: Vec<f32> = (0..w * h)
            .map(|p| {
                let (x, y) = ((p % w) as f32 + 0.5, (p / w) as f32 + 0.5);
                let right = 24.0 + 0.3 * y + if (12.0..16.0).contains(&y) { 6.0 } else { 0.0 };
                ((x - 9.3).clamp(0.0, 1.0) * (right - x).clamp(0.0, 1.0))
                    * if (3.0..27.0).contains(&y) { 1.0 } else { 0.0 }
            })
            .collect();
        let flip = |v: &[f32]| -> Vec<f32> {
            (0..w * h)
                .map(|p| v[(p / w) * w + (w - 1 - p % w)])
                .collect()
        };
        let m_rays: Vec<Vec3> = (0..w * h)
            .map(|p| rays[(p / w) * w + (w - 1 - p % w)] * Vec3::new(-1.0, 1.0, 1.0))
            .collect();
        let direct = revolution_n1n2(&mask, &rays, w, h);
        let mirrored = revolution_n1n2(&flip(&mask), &m_rays, w, h);
        let n = w * h;
        for c in 0..6 {
            let sign = if c % 3 == 0 { -1.0 } else { 1.0 };
            let back: Vec<f32> = flip(&mirrored[c * n..(c + 1) * n])
                .iter()
                .map(|v| sign * v)
                .collect();
            let worst = direct[c * n..(c + 1) * n]
                .iter()
                .zip(&back)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0f32, f32::max);
            assert!(
                worst < 1e-4,
                "channel {c}: mirrored prior differs by {worst}"
            );
        }
        assert!(direct.iter().any(|&v| v != 0.0));
    }
}
