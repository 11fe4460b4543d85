//! The procedural shape families of the training set (issue "Ground-truth synthesizer"),
//! each a deterministic function of a seed, meshed and normalised to the unit sphere:
//!
//! - `li`: the random shapes of Li, Yeh and Chandraker (2020): the union of 1–4 sub-shapes
//!   (probabilities 1/16, 4/16, 7/16, 4/16), each an ellipsoid, a cylinder or a rounded
//!   plate with semi-axes in [1, 1.5] (a plate's thin axis is a quarter of that), bumped by a
//!   smooth height field (3×3 random heights, bilinearly upsampled over the sub-shape's
//!   directions, amplitude up to 0.3 × its smallest semi-axis), randomly rotated and
//!   shifted. Defined as a signed distance (the union is the minimum) and meshed by
//!   `super::tets`, so the union is one closed surface with no internal faces.
//! - glassware, hollow surfaces of revolution with real wall thickness (`crate::trace::revolve`):
//!   `jar`, `vase`, `bottle`, `tumbler`, `wineglass` (solid stem and foot);
//! - `box`: rounded boxes (phone-like slabs); `torus`.

use super::rng::Rng;
use super::tets::polygonise;
use crate::trace::mesh::Mesh;
use crate::trace::revolve::revolve;
use anyhow::{bail, Result};
use glam::{Quat, Vec2, Vec3};
use std::f32::consts::TAU;

/// Every family name `<family>:<seed>` accepts.
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) const FAMILIES: [&str; 8] = [
    "li",
    "jar",
    "vase",
    "bottle",
    "tumbler",
    "wineglass",
    "box",
    "torus",
];

/// Grid cells along each axis for the families meshed from a signed distance.
pub(crate) const SDF_RESOLUTION: usize = 72;

/// The mesh of family `name` for `seed`, normalised to the unit sphere.
pub fn family_mesh(name: &str, seed: u64) -> Result<Mesh> {
    let mut rng = Rng::new(seed.wrapping_mul(31).wrapping_add(name.len() as u64) ^ hash_name(name));
    let mut mesh = match name {
        "li" => li_shape(&mut rng),
        "jar" | "vase" | "bottle" | "tumbler" | "wineglass" => {
            revolve(&glass_profile(name, &mut rng), 96)
        }
        "box" => rounded_box(&mut rng),
        "torus" => torus(&mut rng),
        _ => bail!(
            "unknown shape family {name:?}; expected one of {}",
            FAMILIES.join(", ")
        ),
    };
    mesh.normalise_to_unit_sphere();
    Ok(mesh)
}

fn hash_name(name: &str) -> u64 {
    name.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ b as u64).wrapping_mul(0x1000_0000_01b3)
    })
}

/// One sub-shape of a Li et al. shape, in its own frame before rotation and shift.
struct SubShape {
    kind: usize,
    axes: Vec3,
    bumps: [[f32; 3]; 3],
    amplitude: f32,
    rot: Quat,
    shift: Vec3,
}

impl SubShape {
    fn sdf(&self, p: Vec3) -> f32 {
        let q = self.rot.inverse() * (p - self.shift);
        let a = self.axes;
        let s = a.min_element();
        // Distances of unit shapes evaluated on q / a and scaled back by the smallest axis:
        // not exact distances, but the right sign and a gradient along the normal.
        let u = q / a;
        let base = match self.kind {
            0 => (u.length() - 1.0) * s,
            1 => {
                let d = Vec2::new(Vec2::new(u.x, u.z).length() - 1.0, u.y.abs() - 1.0);
                (d.x.max(d.y).min(0.0) + d.max(Vec2::ZERO).length()) * s
            }
            _ => {
                // Rounded plate: a box with rounded edges of radius 0.2.
                let r = 0.2;
                let d = u.abs() - Vec3::splat(1.0 - r);
                (d.max(Vec3::ZERO).length() + d.max_element().min(0.0) - r) * s
            }
        };
        base - self.amplitude * self.bump(u)
    }

    /// The height field, bilinear over (azimuth, polar angle) of the local direction.
    fn bump(&self, u: Vec3) -> f32 {
        let d = u.try_normalize().unwrap_or(Vec3::Y);
        let az = (d.z.atan2(d.x) / TAU + 0.5) * 3.0; // wraps around
        let po = d.y.clamp(-1.0, 1.0).acos() / std::f32::consts::PI * 2.0; // 0..2 over 3 rows
        let (i0, fx) = (az.floor() as i64, az - az.floor());
        let (j0, fy) = ((po.floor() as usize).min(1), po - po.floor().min(1.0));
        let h = |i: i64, j: usize| self.bumps[j][i.rem_euclid(3) as usize];
        let top = h(i0, j0) * (1.0 - fx) + h(i0 + 1, j0) * fx;
        let bot = h(i0, j0 + 1) * (1.0 - fx) + h(i0 + 1, j0 + 1) * fx;
        // Smoothstep the vertical blend so the field has no crease at the middle row.
        let t = fy * fy * (3.0 - 2.0 * fy);
        top * (1.0 - t) + bot * t
    }

    fn radius(&self) -> f32 {
        self.shift.length() + self.axes.max_element() * 1.45 + self.amplitude
    }
}

fn li_shape(rng: &mut Rng) -> Mesh {
    let r = rng.below(16);
    let count = if r < 1 {
        1
    } else if r < 5 {
        2
    } else if r < 12 {
        3
    } else {
        4
    };
    let subs: Vec<SubShape> = (0..count)
        .map(|_| {
            let kind = rng.below(3);
            let mut axes = Vec3::new(
                rng.range(1.0, 1.5),
                rng.range(1.0, 1.5),
                rng.range(1.0, 1.5),
            );
            if kind == 2 {
                axes.y *= 0.25;
            }
            let bumps = [[0; 3]; 3].map(|row| row.map(|_: i32| rng.range(-1.0, 1.0)));
            let amplitude = rng.range(0.0, 0.3) * axes.min_element();
            let rot = rng.rotation();
            let shift = Vec3::new(
                rng.range(-0.6, 0.6),
                rng.range(-0.6, 0.6),
                rng.range(-0.6, 0.6),
            );
            SubShape {
                kind,
                axes,
                bumps,
                amplitude,
                rot,
                shift,
            }
        })
        .collect();
    let half = subs.iter().map(SubShape::radius).fold(0.0, f32::max);
    let sdf = |p: Vec3| subs.iter().map(|s| s.sdf(p)).fold(f32::INFINITY, f32::min);
    polygonise(&sdf, Vec3::splat(-half), Vec3::splat(half), SDF_RESOLUTION)
}

fn rounded_box(rng: &mut Rng) -> Mesh {
    let b = Vec3::new(
        rng.range(0.6, 1.0),
        rng.range(1.0, 1.6),
        rng.range(0.08, 0.25),
    );
    let r = rng.range(0.03, 0.6) * b.min_element();
    let sdf = move |p: Vec3| {
        let d = p.abs() - (b - Vec3::splat(r));
        d.max(Vec3::ZERO).length() + d.max_element().min(0.0) - r
    };
    let half = b.max_element() + 0.1;
    polygonise(&sdf, Vec3::splat(-half), Vec3::splat(half), SDF_RESOLUTION)
}

fn torus(rng: &mut Rng) -> Mesh {
    let big = 1.0;
    let small = rng.range(0.2, 0.55);
    let sdf = move |p: Vec3| Vec2::new(Vec2::new(p.x, p.z).length() - big, p.y).length() - small;
    let half = big + small + 0.1;
    polygonise(&sdf, Vec3::splat(-half), Vec3::splat(half), SDF_RESOLUTION)
}

/// The closed cross-section (ρ ≥ 0, y) of a vessel, from (0, 0) on the axis around the solid
/// back to a point on the axis: outer wall up to the rim, the rim, inner wall down.
fn glass_profile(name: &str, rng: &mut Rng) -> Vec<Vec2> {
    let h = rng.range(1.2, 2.4);
    let t = rng.range(0.04, 0.09); // wall thickness
    let tb = t * rng.range(1.0, 3.0); // bottom thickness
    let r = rng.range(0.45, 0.8);
    let outer: Vec<Vec2> = match name {
        "tumbler" => {
            let rb = r * rng.range(0.7, 0.95);
            vec![Vec2::new(rb, 0.0), Vec2::new(r, h)]
        }
        "jar" => {
            let neck = r * rng.range(0.6, 0.85);
            vec![
                Vec2::new(r, 0.0),
                Vec2::new(r, 0.78 * h),
                Vec2::new(0.5 * (r + neck), 0.86 * h),
                Vec2::new(neck, 0.9 * h),
                Vec2::new(neck, h),
            ]
        }
        "vase" => {
            let (f, ph) = (rng.range(0.6, 1.4), rng.range(0.0, TAU));
            (0..=16)
                .map(|k| {
                    let y = h * k as f32 / 16.0;
                    Vec2::new(r * (0.65 + 0.3 * (TAU * f * y / h + ph).sin()), y)
                })
                .collect()
        }
        "bottle" => {
            let neck = r * rng.range(0.22, 0.35);
            let mut v = vec![Vec2::new(r, 0.0), Vec2::new(r, 0.55 * h)];
            for k in 1..=6 {
                let s = k as f32 / 6.0;
                let w = 0.5 - 0.5 * (std::f32::consts::PI * s).cos();
                v.push(Vec2::new(r + (neck - r) * w, (0.55 + 0.25 * s) * h));
            }
            v.push(Vec2::new(neck, h));
            v
        }
        _ => {
            // Wine glass: solid foot and stem below the bowl, handled by its own loop.
            let foot = r * rng.range(0.7, 1.0);
            let stem_r = rng.range(0.04, 0.07);
            let stem_top = h * rng.range(0.35, 0.5);
            let mut out = vec![
                Vec2::new(0.0, 0.0),
                Vec2::new(foot, 0.0),
                Vec2::new(foot, 0.03),
                Vec2::new(stem_r, 0.1),
                Vec2::new(stem_r, stem_top),
            ];
            let bowl: Vec<Vec2> = (1..=10)
                .map(|k| {
                    let s = k as f32 / 10.0;
                    Vec2::new(
                        r * (1.0 - (1.0 - s) * (1.0 - s)).sqrt().max(stem_r),
                        stem_top + s * (h - stem_top),
                    )
                })
                .collect();
            out.extend(&bowl);
            // Inner wall of the bowl, down to its bottom on the axis.
            out.extend(
                bowl.iter()
                    .rev()
                    .map(|p| Vec2::new((p.x - t).max(0.0), p.y))
                    .filter(|p| p.x > 0.0),
            );
            out.push(Vec2::new(0.0, stem_top + tb));
            return out;
        }
    };
    let mut out = vec![Vec2::ZERO];
    out.extend(&outer);
    // Inner wall: the outer one moved in by the thickness, down to the top of the bottom.
    out.extend(
        outer
            .iter()
            .rev()
            .filter(|p| p.y > tb && p.x > t)
            .map(|p| Vec2::new(p.x - t, p.y)),
    );
    out.push(Vec2::new(outer[0].x - t, tb));
    out.push(Vec2::new(0.0, tb));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_family_is_closed_outward_and_in_the_unit_sphere() {
        for name in FAMILIES {
            for seed in [1, 2] {
                let m = family_mesh(name, seed).unwrap();
                assert!(m.triangles.len() > 200, "{name}:{seed}");
                assert_eq!(m.open_edges(), 0, "{name}:{seed} is not watertight");
                assert!(m.signed_volume() > 0.0, "{name}:{seed} faces inwards");
                let r = m.positions.iter().map(|p| p.length()).fold(0.0, f32::max);
                assert!((r - 1.0).abs() < 1e-4, "{name}:{seed} radius {r}");
                assert!(
                    m.normals.iter().all(|n| (n.length() - 1.0).abs() < 1e-3),
                    "{name}:{seed} normals"
                );
                // Vertex normals agree with the faces they belong to.
                let agree = m
                    .triangles
                    .iter()
                    .filter(|t| {
                        let [a, b, c] = t.map(|i| m.positions[i as usize]);
                        let n: Vec3 = t.iter().map(|&i| m.normals[i as usize]).sum();
                        (b - a).cross(c - a).dot(n) > 0.0
                    })
                    .count();
                assert!(
                    agree as f32 > 0.99 * m.triangles.len() as f32,
                    "{name}:{seed}: {agree} of {}",
                    m.triangles.len()
                );
            }
        }
        assert!(family_mesh("teapot", 1).is_err());
    }

    #[test]
    fn a_seed_names_one_shape() {
        assert_eq!(family_mesh("li", 7).unwrap(), family_mesh("li", 7).unwrap());
        assert_ne!(
            family_mesh("li", 7).unwrap().positions,
            family_mesh("li", 8).unwrap().positions
        );
    }
}
