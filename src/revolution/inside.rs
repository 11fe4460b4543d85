//! What is inside the outer profile, decided by render-and-compare: each candidate
//! [`Inside`] is traced at the photo's own view in the photo's own environment (Fresnel at
//! every interface, total internal reflection, through [`crate::trace::path`]) and scored by
//! masked PSNR against the photo on the object's pixels. Solid, hollow over a grid of wall and
//! floor thicknesses, and ring over a grid of centres are tried on a subsample of the pixels,
//! then the best of each kind is refined on more of them.

use super::solid::{Inside, Profile, Solid};
use crate::camera::Camera;
use crate::envmap::EnvMap;
use crate::trace::path::{radiance, Faint, TraceParams};

/// Object pixels traced per candidate on the grid, and when refining.
const GRID_PIXELS: usize = 700;
const REFINE_PIXELS: usize = 2000;
/// Wall thickness (× the widest radius) and floor height (× the height) on the grid.
const WALLS: [f32; 6] = [0.04, 0.06, 0.085, 0.12, 0.17, 0.24];
const FLOORS: [f32; 6] = [0.03, 0.08, 0.15, 0.25, 0.4, 0.55];
/// A ring's centre radius (× the widest radius) on the grid.
const CENTRES: [f32; 6] = [0.5, 0.6, 0.68, 0.75, 0.82, 0.9];

/// How the fit traces: deep enough for a hollow glass's four walls and the light trapped in
/// them, faint branches read from the map.
pub(crate) fn fit_tracing(ior: f32, level: usize) -> TraceParams {
    TraceParams {
        ior,
        max_depth: 8,
        min_weight: 0.03,
        level,
        faint: Faint::Environment,
    }
}

/// The photo's object pixels a candidate is compared on.
pub(crate) struct Target<'a> {
    pub camera: &'a Camera,
    /// Linear RGB, interleaved, the photo's size.
    pub photo: &'a [f32],
    pub mask: &'a [f32],
    pub env: &'a EnvMap,
    /// Multiplies traced radiance to the photo's brightness.
    pub exposure: f32,
    pub ior: f32,
    pub threads: usize,
}

/// One candidate's score.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Scored {
    pub inside: Inside,
    pub psnr_db: f64,
}

impl Target<'_> {
    /// Up to `n` object pixels (coverage ≥ 0.99), evenly spread.
    fn pixels(&self, n: usize) -> Vec<usize> {
        let all: Vec<usize> = (0..self.mask.len())
            .filter(|&p| self.mask[p] >= 0.99)
            .collect();
        let step = (all.len() as f64 / n as f64).max(1.0);
        (0..all.len().min(n))
            .map(|k| all[((k as f64 * step) as usize).min(all.len() - 1)])
            .collect()
    }

    /// Masked PSNR of `solid` traced at `pixels` against the photo there (tone-mapped).
    pub(crate) fn score(&self, solid: &Solid, pixels: &[usize]) -> f64 {
        let shape = solid.shape();
        let level = self
            .env
            .level_for_footprint(self.camera.pixel_footprint_rad());
        let p = fit_tracing(self.ior, level);
        let cam = self.camera;
        let w = cam.width;
        let errors = crate::revolution::par_map(pixels, self.threads, |&px| {
            let d = cam.to_world(cam.ray_cam(px % w, px / w));
            let (rad, _) = radiance(&shape, self.env, cam.eye, d, &p);
            (0..3)
                .map(|c| {
                    let e = crate::metrics::tone_map(rad[c] * self.exposure)
                        - crate::metrics::tone_map(self.photo[3 * px + c]);
                    (e * e) as f64
                })
                .sum::<f64>()
        });
        let mse = errors.iter().sum::<f64>() / (3 * pixels.len().max(1)) as f64;
        -10.0 * mse.max(1e-12).log10()
    }

    /// The score of one solid on the refining pixels.
    pub(crate) fn score_one(&self, solid: &Solid) -> f64 {
        self.score(solid, &self.pixels(REFINE_PIXELS))
    }

    /// `inside` within `profile`, scored against the photo on `px`.
    fn scored(&self, profile: &Profile, inside: Inside, px: &[usize]) -> Scored {
        let solid = Solid {
            profile: profile.clone(),
            inside,
        };
        Scored {
            inside,
            psnr_db: self.score(&solid, px),
        }
    }

    /// The hollow inside of `profile` best matched near `wall` and `floor`, scored on
    /// `fine_px`: steps of `step` times each (the floor's at least 5 % of the height), halved
    /// three times, each way.
    fn refine_hollow(
        &self,
        profile: &Profile,
        (wall, floor): (f32, f32),
        step: f32,
        fine_px: &[usize],
    ) -> Scored {
        let (r, h) = (profile.max_radius(), profile.height());
        let score = |inside| self.scored(profile, inside, fine_px);
        let (mut wall, mut floor, mut step_w, mut step_f) =
            (wall, floor, step * wall, step * floor.max(0.05 * h));
        let mut here = score(Inside::Hollow { wall, floor });
        for _ in 0..3 {
            for (dw, df) in [(-1.0, 0.0), (1.0, 0.0), (0.0, -1.0), (0.0, 1.0)] {
                let cand = Inside::Hollow {
                    wall: (wall + dw * step_w).max(0.005 * r),
                    floor: (floor + df * step_f).max(0.0),
                };
                let s = score(cand);
                if s.psnr_db > here.psnr_db {
                    here = s;
                    if let Inside::Hollow {
                        wall: w2,
                        floor: f2,
                    } = cand
                    {
                        (wall, floor) = (w2, f2);
                    }
                }
            }
            step_w *= 0.5;
            step_f *= 0.5;
        }
        here
    }

    /// Each kind of inside at its best point of the grid, scored on few pixels (solid, the best
    /// hollow, the best ring), the best first: where [`Target::refine`] starts, and a
    /// provisional inside to compare profiles with.
    pub(crate) fn grid(&self, profile: &Profile) -> Vec<Scored> {
        let grid_px = self.pixels(GRID_PIXELS);
        let (r, h) = (profile.max_radius(), profile.height());
        let score = |inside| self.scored(profile, inside, &grid_px);
        let best = |v: Vec<Scored>| v.into_iter().max_by(|a, b| a.psnr_db.total_cmp(&b.psnr_db));
        let hollow = WALLS.iter().flat_map(|&w| {
            FLOORS.iter().map(move |&f| Inside::Hollow {
                wall: w * r,
                floor: f * h,
            })
        });
        let rings = CENTRES.iter().map(|&c| Inside::Ring { centre: c * r });
        let mut out = vec![score(Inside::Solid)];
        out.extend(best(hollow.map(score).collect()));
        out.extend(best(rings.map(score).collect()));
        out.sort_by(|a, b| b.psnr_db.total_cmp(&a.psnr_db));
        out
    }

    /// The `grid`'s insides refined on `profile` (it may be another profile than the grid's),
    /// scored on the refinement's pixels; the best first.
    pub(crate) fn refine(&self, profile: &Profile, grid: &[Scored]) -> Vec<Scored> {
        let fine_px = self.pixels(REFINE_PIXELS);
        let r = profile.max_radius();
        let score = |inside| self.scored(profile, inside, &fine_px);
        let mut out: Vec<Scored> = grid
            .iter()
            .map(|g| match g.inside {
                Inside::Solid => score(Inside::Solid),
                Inside::Hollow { wall, floor } => {
                    self.refine_hollow(profile, (wall, floor), 0.25, &fine_px)
                }
                Inside::Ring { centre } => {
                    let (mut centre, mut step) = (centre, 0.03 * r);
                    let mut here = score(Inside::Ring { centre });
                    for _ in 0..3 {
                        for dc in [-1.0, 1.0] {
                            let s = score(Inside::Ring {
                                centre: centre + dc * step,
                            });
                            if s.psnr_db > here.psnr_db {
                                here = s;
                                centre += dc * step;
                            }
                        }
                        step *= 0.5;
                    }
                    here
                }
            })
            .collect();
        out.sort_by(|a, b| b.psnr_db.total_cmp(&a.psnr_db));
        out
    }
}

/// Where a horizontal ray at height `y` towards the axis crosses `shape` (a check of the
/// fitted wall against a true one): the distances between its first and second crossings.
#[cfg(any(test, feature = "internals"))]
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) fn wall_along(
    shape: &dyn crate::trace::shape::Shape,
    axis: glam::Vec2,
    y: f32,
) -> Option<f32> {
    let o = glam::Vec3::new(axis.x, y, axis.y + 5.0);
    let d = glam::Vec3::NEG_Z;
    let a = shape.intersect(o, d, 1e-4)?;
    let b = shape.intersect(o + (a.t + 1e-4) * d, d, 1e-4)?;
    Some(b.t + 1e-4)
}
