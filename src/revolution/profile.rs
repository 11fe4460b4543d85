//! The outer profile r(y) from the silhouette, under perspective.
//!
//! Each outline pixel's edge (sub-pixel, from coverage) is a ray that grazes the solid. A ray
//! that grazes a surface of revolution ρ = r(y) touches it where `ρ(t) − r(y(t))` has its
//! minimum, zero; that point is not the ray's closest approach to the axis once the profile
//! slopes and the ray is not level (the contour generator of a perspective view is not one
//! circle per image row). So the fit starts from the closest approaches and moves each ray's
//! sample to where it touches the current profile, a few times over. The rim and the base are
//! flat discs seen from below and from above: the outline's top and bottom at the axis's
//! column are their near (or, past eye level, far) edges, which fixes their heights; rows
//! whose ray never comes down to the rim's height are the rim's ellipse, not the wall, and
//! are left out. The samples are binned by height, a bin a row, and each bin's radius is read
//! where its samples lie ([`Binning`]) before it is smoothed.

use super::silhouette::Silhouette;
use super::solid::Profile;
use crate::camera::Camera;
use glam::{Vec2, Vec3};

mod smoothing;
use smoothing::smooth;
pub(crate) use smoothing::{Smoothing, KINK_PENALTY_PX};

/// Heights the profile is sampled at, per object row of the photo.
const SAMPLES_PER_ROW: f32 = 1.0;
/// Passes that move each ray's sample to where it touches the profile.
const PASSES: usize = 4;

/// A grazing ray relative to the axis: origin and direction, world units.
#[derive(Debug, Clone, Copy)]
struct Graze {
    o: Vec3,
    d: Vec3,
}

impl Graze {
    fn rho(&self, t: f32) -> f32 {
        Vec2::new(self.o.x + t * self.d.x, self.o.z + t * self.d.z).length()
    }
    fn y(&self, t: f32) -> f32 {
        self.o.y + t * self.d.y
    }
    /// Distance along the ray of its closest approach to the axis.
    fn closest(&self) -> f32 {
        let a = self.d.x * self.d.x + self.d.z * self.d.z;
        -(self.o.x * self.d.x + self.o.z * self.d.z) / a.max(1e-12)
    }
    /// Where along the ray `ρ − r(y)` is least, near the closest approach.
    fn touch(&self, p: &Profile) -> f32 {
        let tc = self.closest();
        let f = |t: f32| self.rho(t) - p.radius_at(self.y(t));
        let span = 0.6 * p.max_radius().max(1e-3);
        let mut best = (tc, f(tc));
        for k in -16i32..=16 {
            let t = tc + span * k as f32 / 16.0;
            let v = f(t);
            if v < best.1 {
                best = (t, v);
            }
        }
        let (mut a, mut b) = (best.0 - span / 16.0, best.0 + span / 16.0);
        for _ in 0..20 {
            let (c, d) = (a + (b - a) / 3.0, b - (b - a) / 3.0);
            if f(c) < f(d) {
                b = d;
            } else {
                a = c;
            }
        }
        0.5 * (a + b)
    }
    /// Where the ray crosses the cylinder of radius `r` about the axis, near side first.
    fn crossings(&self, r: f32) -> Option<(f32, f32)> {
        let a = self.d.x * self.d.x + self.d.z * self.d.z;
        let b = self.o.x * self.d.x + self.o.z * self.d.z;
        let c = self.o.x * self.o.x + self.o.z * self.o.z - r * r;
        let disc = b * b - a * c;
        (disc >= 0.0 && a > 1e-12).then(|| ((-b - disc.sqrt()) / a, (-b + disc.sqrt()) / a))
    }
}

/// Where a bin of the outline's samples puts its radius.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Binning {
    /// At the bin's centre: its samples' mean radius.
    Means,
    /// Where its samples lie: a bin's two or so samples are not at its centre (each lies at
    /// its own ray's touch), and on a sloped wall a mean radius taken as the centre's is off
    /// by the slope times that shift, a fifth of a pixel on a vase's shoulder. The radius at
    /// each centre is read linearly between the bins' mean samples. On a stemmed glass's
    /// foot, whose outline rows show the foot's ellipse rather than a wall, this can widen
    /// the foot past the mask: the photo and the silhouette decide ([`super::fit`]).
    Placed,
}

/// The outer profile of the solid whose outline `s` is, seen by `camera` (the photo's),
/// smoothed `how`, its bins read `binning`.
pub(crate) fn fit_profile(
    s: &Silhouette,
    camera: &Camera,
    how: Smoothing,
    binning: Binning,
) -> Profile {
    let rel = |x: f32, y: f32| {
        let d = camera.to_world(camera.ray_cam_at(x, y));
        Graze {
            o: camera.eye - Vec3::new(s.axis.x, 0.0, s.axis.y),
            d,
        }
    };
    let rays: Vec<Graze> = s
        .rows
        .iter()
        .flat_map(|r| {
            [
                rel(r.left, r.row as f32 + 0.5),
                rel(r.right, r.row as f32 + 0.5),
            ]
        })
        .collect();
    let col = |row: f32| super::silhouette::axis_column(camera, s.axis, row);
    let (top_ray, bottom_ray) = (rel(col(s.top), s.top), rel(col(s.bottom), s.bottom));
    let mut samples: Vec<(f32, f32)> = rays
        .iter()
        .map(|g| (g.y(g.closest()), g.rho(g.closest())))
        .collect();
    let bins = ((s.rows.len() as f32 * SAMPLES_PER_ROW) as usize).max(8);
    let mut profile = resample(&samples, bins, None, how, binning);
    for pass in 0..=PASSES {
        // The rim and the base from the outline's top and bottom at the axis's column.
        let n = profile.y.len();
        let disc_height = |g: &Graze, r: f32, top: bool| -> Option<f32> {
            let (near, far) = g.crossings(r)?;
            let (yn, yf) = (g.y(near), g.y(far));
            // Above eye level a disc's outline is its near edge at the top, its far edge at the
            // bottom; below eye level the other way round (the ray starts at the eye's height).
            Some(if (yn > g.o.y) == top { yn } else { yf })
        };
        let y_top = disc_height(&top_ray, profile.r[n - 1], true).unwrap_or(profile.y[n - 1]);
        let y_bottom = disc_height(&bottom_ray, profile.r[0], false).unwrap_or(profile.y[0]);
        if pass == PASSES {
            profile = resample(&samples, bins, Some((y_bottom, y_top)), how, binning);
            break;
        }
        samples = rays
            .iter()
            .map(|g| {
                let t = g.touch(&profile);
                (g.y(t), g.rho(t))
            })
            .collect();
        profile = resample(&samples, bins, Some((y_bottom, y_top)), how, binning);
    }
    profile.axis = s.axis;
    profile
}

/// Samples `(y, ρ)` binned into `bins` heights (each bin's radius read `binning`, empty bins
/// linearly filled), over `range` (samples outside it dropped) or the samples' own span.
fn resample(
    samples: &[(f32, f32)],
    bins: usize,
    range: Option<(f32, f32)>,
    how: Smoothing,
    binning: Binning,
) -> Profile {
    let (lo, hi) = range.unwrap_or_else(|| {
        samples
            .iter()
            .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), s| {
                (a.min(s.0), b.max(s.0))
            })
    });
    let span = (hi - lo).max(1e-6);
    // Per bin: the sum of its samples' heights, of their radii, and their count.
    let mut sum = vec![(0.0f64, 0.0f64, 0usize); bins];
    for &(y, r) in samples {
        if y < lo || y > hi {
            continue;
        }
        let k = (((y - lo) / span) * bins as f32) as usize;
        let e = &mut sum[k.min(bins - 1)];
        e.0 += y as f64;
        e.1 += r as f64;
        e.2 += 1;
    }
    // Bin centres, with the ends on the range itself so the solid spans it exactly.
    let y: Vec<f32> = (0..bins)
        .map(|k| {
            if k == 0 {
                lo
            } else if k == bins - 1 {
                hi
            } else {
                lo + span * (k as f32 + 0.5) / bins as f32
            }
        })
        .collect();
    // The filled bins' mean samples: (bin or height, radius), ascending.
    let filled: Vec<(f64, f64)> = sum
        .iter()
        .enumerate()
        .filter(|(_, e)| e.2 > 0)
        .map(|(k, e)| {
            let at = match binning {
                Binning::Means => k as f64,
                Binning::Placed => e.0 / e.2 as f64,
            };
            (at, e.1 / e.2 as f64)
        })
        .collect();
    // Each bin's radius, linear between the mean samples around it, held past the first and
    // the last.
    let r: Vec<f32> = y
        .iter()
        .enumerate()
        .map(|(k, &yk)| {
            let at = match binning {
                Binning::Means => k as f64,
                Binning::Placed => yk as f64,
            };
            let after = filled.partition_point(|f| f.0 < at);
            (match (after.checked_sub(1).map(|i| filled[i]), filled.get(after)) {
                (_, Some(&(b, vb))) if b == at => vb,
                (Some((a, va)), Some(&(b, vb))) if b > a => va + (vb - va) * (at - a) / (b - a),
                (Some((_, v)), _) | (None, Some(&(_, v))) => v,
                (None, None) => 0.0,
            }) as f32
        })
        .collect();
    let r = smooth(&r, how);
    Profile {
        axis: Vec2::ZERO,
        y,
        r,
    }
}

/// The outline of `profile`'s solid seen by `camera`: for each of `s`'s rows, the left and
/// right edge in pixels where a ray through that row first grazes it (a check of the fit:
/// [`super::Fit::outline_error_px`]).
pub(crate) fn outline_error_px(profile: &Profile, s: &Silhouette, camera: &Camera) -> f64 {
    let shape = super::solid::Solid {
        profile: profile.clone(),
        inside: super::solid::Inside::Solid,
    }
    .shape();
    use crate::trace::shape::Shape;
    let mut err = 0.0f64;
    let mut n = 0usize;
    let row_mid = |r: usize| r as f32 + 0.5;
    for r in s.rows.iter().skip(2).take(s.rows.len().saturating_sub(4)) {
        let hits = |x: f32| {
            shape
                .intersect(
                    camera.eye,
                    camera.to_world(camera.ray_cam_at(x, row_mid(r.row))),
                    1e-4,
                )
                .is_some()
        };
        for (edge, inward) in [(r.left, 1.0f32), (r.right, -1.0f32)] {
            // Bisect for the crossing between a pixel outside and one inside the edge.
            let (mut out, mut inn) = (edge - 2.0 * inward, edge + 2.0 * inward);
            if hits(out) || !hits(inn) {
                err += 2.0;
                n += 1;
                continue;
            }
            for _ in 0..16 {
                let m = 0.5 * (out + inn);
                if hits(m) {
                    inn = m;
                } else {
                    out = m;
                }
            }
            err += (0.5 * (out + inn) - edge).abs() as f64;
            n += 1;
        }
    }
    err / n.max(1) as f64
}

/// IoU of the fitted solid's silhouette (pixel-centre rays that meet it) with the mask (coverage
/// ≥ ½), over the mask's box and a margin: unlike the rows' edges this sees the outline's top
/// and bottom, where a solid of revolution shows its rim and base as ellipses and a box its
/// straight edges.
pub(crate) fn silhouette_iou(profile: &Profile, mask: &[f32], camera: &Camera) -> f64 {
    use crate::trace::shape::Shape;
    let shape = super::solid::Solid {
        profile: profile.clone(),
        inside: super::solid::Inside::Solid,
    }
    .shape();
    let (w, h) = (camera.width, camera.height);
    let (mut x0, mut x1, mut y0, mut y1) = (w, 0, h, 0);
    for (p, _) in mask.iter().enumerate().filter(|(_, &m)| m >= 0.5) {
        let (i, j) = (p % w, p / w);
        (x0, x1, y0, y1) = (x0.min(i), x1.max(i), y0.min(j), y1.max(j));
    }
    if x1 < x0 {
        return 0.0;
    }
    let (mut inter, mut union) = (0usize, 0usize);
    for j in y0.saturating_sub(3)..(y1 + 4).min(h) {
        for i in x0.saturating_sub(3)..(x1 + 4).min(w) {
            let m = mask[j * w + i] >= 0.5;
            let s = shape
                .intersect(camera.eye, camera.to_world(camera.ray_cam(i, j)), 1e-4)
                .is_some();
            inter += usize::from(m && s);
            union += usize::from(m || s);
        }
    }
    inter as f64 / union.max(1) as f64
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::camera::DEFAULT_FOV_DEG;
    use crate::revolution::solid::{Inside, Solid};
    use crate::trace::shape::Shape;

    /// A cone whose wall slopes 29° from the vertical, widening upwards, as a vase's shoulder.
    fn shoulder() -> Profile {
        let y: Vec<f32> = (0..=24).map(|k| -0.5 + k as f32 / 24.0).collect();
        let r = y.iter().map(|&y| 0.12 + 0.55 * (y + 0.5)).collect();
        Profile {
            axis: Vec2::ZERO,
            y,
            r,
        }
    }

    /// The solid's coverage seen by `camera`, `n` × `n` samples a pixel (also the elevation's
    /// tests' masks).
    pub(crate) fn mask_of(p: &Profile, camera: &Camera, n: usize) -> Vec<f32> {
        let shape = Solid {
            profile: p.clone(),
            inside: Inside::Solid,
        }
        .shape();
        let (w, h) = (camera.width, camera.height);
        (0..w * h)
            .map(|q| {
                let mut hits = 0;
                for s in 0..n * n {
                    let x = (q % w) as f32 + ((s % n) as f32 + 0.5) / n as f32;
                    let y = (q / w) as f32 + ((s / n) as f32 + 0.5) / n as f32;
                    let d = camera.to_world(camera.ray_cam_at(x, y));
                    hits += usize::from(shape.intersect(camera.eye, d, 1e-4).is_some());
                }
                hits as f32 / (n * n) as f32
            })
            .collect()
    }

    /// On a sloped wall, reading each bin's radius where its samples lie brings the profile
    /// within a hundredth of a pixel of the truth (measured 0.003 px), where taking their mean
    /// as the bin centre's is ten times as far (0.03 px).
    #[test]
    fn a_sloped_walls_bins_are_read_where_their_samples_lie() {
        let (w, h) = (160, 120);
        let camera = Camera::orbit(0.0, w, h, DEFAULT_FOV_DEG).unwrap();
        let truth = shoulder();
        let mask = mask_of(&truth, &camera, 8);
        let s = Silhouette::find(&mask, &camera).unwrap();
        let pixel = crate::camera::ORBIT_RADIUS * camera.pixel_footprint_rad();
        let error_px = |binning| {
            let p = fit_profile(&s, &camera, Smoothing::Local, binning);
            let n = p.y.len();
            (3..n - 3)
                .map(|k| (p.r[k] - truth.radius_at(p.y[k])).abs() / pixel)
                .sum::<f32>()
                / (n - 6) as f32
        };
        let (means, placed) = (error_px(Binning::Means), error_px(Binning::Placed));
        assert!(placed < 0.01, "placed {placed:.4} px");
        assert!(
            placed < 0.3 * means,
            "placed {placed:.4} px, means {means:.4}"
        );
    }
}
