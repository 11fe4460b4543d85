//! The layers as a layered depth image, marched in the source camera's image space (issue "Layered
//! scene model", the second tracer to measure beside the meshed one of the library's
//! `src/layers/mesh.rs`; image-space refraction after Wyman 2005, depth-peeled LDIs). A world ray
//! is followed in steps of about half a source pixel of its projection; at each step the ray's
//! distance from the source eye `r` is compared with the depths of the pixel it projects to: the
//! number of layers nearer than `r` (the parity) says whether the point is inside the object. A
//! change of that count is a crossing: within one pixel the crossing is solved exactly against the
//! layer's depth (|o + t·d − eye| = depth); where the change comes with a new pixel (the ray
//! crossed a wall between pixel centres) the crossing is put at the step and takes the normal of
//! the new pixel's layer nearest in depth.
//!
//! What this model cannot hold, by construction: a layer is a constant depth over its pixel, so a
//! wall thinner than a step along the ray's projection can be stepped over, and surfaces the source
//! view saw edge-on are missing, as in the mesh. The first crossing within [`SKIP_PIXELS`] of the
//! ray's start is ignored, since a ray leaving a surface starts at the depth of the pixel it was
//! hit in and the neighbouring pixel's depth differs by up to the slope of the surface.

use anyhow::{ensure, Result};
use glam::Vec3;
use tnvs::camera::Camera;
use tnvs::layers::Layers;
use tnvs::trace::shape::{Hit, Shape};

/// Steps per source pixel of the ray's projection.
const STEPS_PER_PIXEL: f32 = 2.0;

/// The longest step, world units (the projection is linearised over a step).
const MAX_STEP: f32 = 0.05;

/// Crossings nearer the ray's start than this many pixel widths (at the start's distance)
/// are ignored (see the module doc).
pub const SKIP_PIXELS: f32 = 1.5;

/// A layer file seen from its source camera, ready to be marched.
pub struct LdiShape<'a> {
    layers: &'a Layers,
    camera: Camera,
    /// World size of one pixel at unit distance from the eye.
    footprint: f32,
}

impl<'a> LdiShape<'a> {
    /// `layers` seen by the source `camera` (the file's own view, orbit angle 0°).
    pub fn new(layers: &'a Layers, camera: &Camera) -> Result<LdiShape<'a>> {
        ensure!(
            (camera.width, camera.height) == (layers.width, layers.height),
            "layers of {}×{} seen by a camera of {}×{}",
            layers.width,
            layers.height,
            camera.width,
            camera.height
        );
        Ok(LdiShape {
            layers,
            camera: camera.clone(),
            footprint: camera.pixel_footprint_rad(),
        })
    }

    /// The source pixel a world point projects to, `None` outside the image or behind the eye.
    fn pixel(&self, p: Vec3) -> Option<usize> {
        let (x, y) = self.camera.project(p)?;
        let (w, h) = (self.layers.width, self.layers.height);
        (x >= 0.0 && y >= 0.0 && x < w as f32 && y < h as f32).then(|| y as usize * w + x as usize)
    }

    /// How many of pixel `p`'s layers are nearer the eye than `r`.
    fn parity(&self, p: Option<usize>, r: f32) -> usize {
        p.map_or(0, |p| {
            self.layers
                .depth
                .iter()
                .take_while(|d| d[p] > 0.0 && d[p] < r)
                .count()
        })
    }

    fn depth(&self, p: usize, k: usize) -> f32 {
        self.layers.depth[k][p]
    }

    /// The outward normal of layer `k` at pixel `p`, in world space.
    fn normal(&self, p: usize, k: usize) -> Vec3 {
        self.camera
            .to_world(self.layers.normal[k][p])
            .normalize_or_zero()
    }
}

/// The `t` in `[lo, hi]` where `|o + t·d − e| = r` (unit `d`), the root nearer `lo` if both are.
fn solve_distance(o: Vec3, d: Vec3, e: Vec3, r: f32, lo: f32, hi: f32) -> f32 {
    let q = o - e;
    let b = q.dot(d);
    let disc = b * b - (q.length_squared() - r * r);
    if disc < 0.0 {
        return hi;
    }
    let s = disc.sqrt();
    [-b - s, -b + s]
        .into_iter()
        .filter(|t| (lo..=hi).contains(t))
        .fold(hi, f32::min)
}

impl Shape for LdiShape<'_> {
    fn intersect(&self, o: Vec3, d: Vec3, t_min: f32) -> Option<Hit> {
        // The object is inside the unit sphere: march only the ray's part within it.
        let b = o.dot(d);
        let disc = b * b - (o.length_squared() - 1.0);
        if disc < 0.0 {
            return None;
        }
        let (t_in, t_out) = (-b - disc.sqrt(), -b + disc.sqrt());
        if t_out <= t_min {
            return None;
        }
        let eye = self.camera.eye;
        let start = t_min.max(t_in);
        let skip_until = t_min + SKIP_PIXELS * self.footprint * (o + t_min * d - eye).length();
        let mut t = start;
        let mut x = o + t * d;
        let mut r = (x - eye).length();
        let mut px = self.pixel(x);
        let mut parity = self.parity(px, r);
        while t < t_out {
            // Half a pixel of the projection: the pixel's width at this distance over the
            // part of the step across the line of sight.
            let across = (1.0 - (d.dot((x - eye) / r)).powi(2)).max(0.0).sqrt();
            let step = (self.footprint * r / (STEPS_PER_PIXEL * across.max(1e-3))).min(MAX_STEP);
            let (t0, r0) = (t, r);
            t = (t + step).min(t_out);
            x = o + t * d;
            r = (x - eye).length();
            let p = self.pixel(x);
            let now = self.parity(p, r);
            let crossing = if p == px {
                // Same pixel: the first layer between r0 and r.
                (now != parity).then(|| {
                    let k = if r > r0 { parity } else { parity - 1 };
                    let q = p.expect("a changed count needs layers");
                    (solve_distance(o, d, eye, self.depth(q, k), t0, t), q, k)
                })
            } else {
                let before = self.parity(p, r0);
                if before != now {
                    let k = if r > r0 { before } else { before - 1 };
                    let q = p.expect("a changed count needs layers");
                    Some((solve_distance(o, d, eye, self.depth(q, k), t0, t), q, k))
                } else if (now & 1) != (parity & 1) {
                    // The wall lies between the pixel centres: the crossing is at the step,
                    // with the normal of the layer nearest in depth (in whichever pixel has one).
                    let near = |q: usize| {
                        (0..self.layers.count(q)).min_by(|&a, &b| {
                            (self.depth(q, a) - r)
                                .abs()
                                .total_cmp(&(self.depth(q, b) - r).abs())
                        })
                    };
                    p.and_then(|q| near(q).map(|k| (q, k)))
                        .or_else(|| px.and_then(|q| near(q).map(|k| (q, k))))
                        .map(|(q, k)| (t, q, k))
                } else {
                    None
                }
            };
            px = p;
            parity = now;
            if let Some((th, q, k)) = crossing {
                if th > skip_until {
                    return Some(Hit {
                        t: th,
                        normal: self.normal(q, k),
                    });
                }
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tnvs::camera::DEFAULT_FOV_DEG;
    use tnvs::trace::shape::UnitSphere;

    /// A sphere of radius 0.6, in closed form.
    struct Ball;
    impl Shape for Ball {
        fn intersect(&self, o: Vec3, d: Vec3, t_min: f32) -> Option<Hit> {
            let (o, r) = (o / 0.6, 1.0 / 0.6);
            UnitSphere.intersect(o, d, t_min * r).map(|h| Hit {
                t: h.t * 0.6,
                normal: h.normal,
            })
        }
    }

    #[test]
    fn a_peeled_ball_is_hit_where_the_ball_is_from_another_view() {
        let src = Camera::orbit(0.0, 160, 120, DEFAULT_FOV_DEG).unwrap();
        let layers = tnvs::layers::peel::peel(&Ball, &src, &vec![1.0; 160 * 120]);
        let ldi = LdiShape::new(&layers, &src).unwrap();
        let view = Camera::orbit(8.0, 160, 120, DEFAULT_FOV_DEG).unwrap();
        let (mut hits, mut both, mut sum_deg) = (0, 0, 0.0f64);
        let mut dt = Vec::new();
        for j in 0..120 {
            for i in 0..160 {
                let d = view.to_world(view.ray_cam(i, j));
                match (
                    Ball.intersect(view.eye, d, 1e-4),
                    ldi.intersect(view.eye, d, 1e-4),
                ) {
                    (Some(a), Some(b)) => {
                        both += 1;
                        dt.push((a.t - b.t).abs());
                        sum_deg += (a.normal.dot(b.normal).clamp(-1.0, 1.0) as f64)
                            .acos()
                            .to_degrees();
                    }
                    (Some(_), None) | (None, Some(_)) => hits += 1,
                    (None, None) => {}
                }
            }
        }
        // Disagreement only at the silhouette; depth within a pixel (a source pixel is about
        // 0.02 wide at the ball) but near the rim, where the surface is steep in the source
        // view and a pixel-constant depth is off by the slope (a few pixels); normals close.
        assert!(both > 1800, "{both} rays hit both");
        dt.sort_by(f32::total_cmp);
        let (median, p90, p98) = (
            dt[dt.len() / 2],
            dt[dt.len() * 9 / 10],
            dt[dt.len() * 98 / 100],
        );
        assert!(
            hits * 20 < both,
            "{hits} rays hit only one of them, {both} both"
        );
        assert!(
            median < 0.005 && p90 < 0.02 && p98 < 0.1,
            "depth differences: median {median}, 90th percentile {p90}, 98th {p98}"
        );
        assert!(
            sum_deg / both as f64 <= 3.0,
            "mean normal difference {:.2}°",
            sum_deg / both as f64
        );
    }

    #[test]
    fn a_ray_inside_leaves_through_the_back() {
        let src = Camera::orbit(0.0, 160, 120, DEFAULT_FOV_DEG).unwrap();
        let layers = tnvs::layers::peel::peel(&Ball, &src, &vec![1.0; 160 * 120]);
        let ldi = LdiShape::new(&layers, &src).unwrap();
        // From the ball's centre sideways: leaves at distance 0.6.
        for d in [
            Vec3::X,
            Vec3::new(0.3, 0.5, -0.8).normalize(),
            Vec3::new(-0.6, 0.0, 0.8).normalize(),
        ] {
            let h = ldi
                .intersect(Vec3::ZERO, d, 1e-4)
                .expect("the ray leaves the ball");
            assert!((h.t - 0.6).abs() < 0.03, "direction {d}: t = {}", h.t);
        }
    }
}
