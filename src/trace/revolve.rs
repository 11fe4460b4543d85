//! Meshes of solids of revolution: a closed cross-section in the (ρ, y) half-plane revolved
//! about +Y. The synthesizer's glassware (`src/synth/families.rs`) and the fitted glass of the
//! revolution model (`src/revolution/`, exported by `tnvs mesh`) are both made here.

use super::mesh::Mesh;
use glam::{Vec2, Vec3};
use std::f32::consts::TAU;

/// Revolves a closed cross-section about +Y with `segments` around. The first and last
/// points must lie on the axis (ρ = 0); each becomes a pole shared by its fan of triangles, so
/// the result is closed. Vertex normals average the two adjacent profile edges' normals;
/// edges are first cut into pieces of at most 0.02 so that corners stay sharp.
pub(crate) fn revolve(profile: &[Vec2], segments: usize) -> Mesh {
    // Subdivide long edges: a vertex normal averages its two edges, so at a corner (the rim,
    // the bottom) only the short last piece is bent, not a whole wall.
    let mut fine = vec![profile[0]];
    for w in profile.windows(2) {
        let pieces = ((w[1] - w[0]).length() / 0.02).ceil().max(1.0) as usize;
        fine.extend((1..=pieces).map(|k| w[0].lerp(w[1], k as f32 / pieces as f32)));
    }
    let profile = &fine[..];
    let m = profile.len();
    // Orientation: the loop (axis → outer → rim → inner → axis, closed along the axis) must
    // enclose the solid counter-clockwise in (ρ, y) for outward normals (ρ-axis right).
    let area: f32 = (0..m)
        .map(|k| profile[k].perp_dot(profile[(k + 1) % m]))
        .sum();
    let pts: Vec<Vec2> = if area < 0.0 {
        profile.to_vec()
    } else {
        profile.iter().rev().copied().collect()
    };
    let edge_n = |a: Vec2, b: Vec2| {
        let e = (b - a).normalize_or_zero();
        Vec2::new(-e.y, e.x) // left of the walking direction: outside for a clockwise loop
    };
    let mut mesh = Mesh::default();
    let mut ring_start = vec![0u32; m];
    for k in 0..m {
        let p = pts[k];
        let prev = if k == 0 {
            edge_n(pts[m - 1], p)
        } else {
            edge_n(pts[k - 1], p)
        };
        let next = if k + 1 == m {
            edge_n(p, pts[0])
        } else {
            edge_n(p, pts[k + 1])
        };
        // At a cusp the two edge normals cancel: fall back to one of them.
        let n2 = (prev + next).try_normalize().unwrap_or(prev);
        ring_start[k] = mesh.positions.len() as u32;
        let around = if k == 0 || k + 1 == m { 1 } else { segments };
        for s in 0..around {
            let a = TAU * s as f32 / segments as f32;
            let (sa, ca) = a.sin_cos();
            mesh.positions.push(Vec3::new(p.x * ca, p.y, p.x * sa));
            let n = Vec3::new(n2.x * ca, n2.y, n2.x * sa);
            mesh.normals.push(if k == 0 || k + 1 == m {
                Vec3::new(0.0, n2.y.signum(), 0.0)
            } else {
                n.normalize_or_zero()
            });
        }
    }
    let ring = |k: usize, s: usize| {
        ring_start[k]
            + if k == 0 || k + 1 == m {
                0
            } else {
                (s % segments) as u32
            }
    };
    for k in 0..m - 1 {
        for s in 0..segments {
            let (a, b, c, d) = (
                ring(k, s),
                ring(k, s + 1),
                ring(k + 1, s + 1),
                ring(k + 1, s),
            );
            if k != 0 {
                mesh.triangles.push([a, b, c]);
            }
            if k + 1 != m - 1 {
                mesh.triangles.push([a, c, d]);
            }
        }
    }
    mesh
}

/// Revolves any closed cross-section about +Y: `section` counter-clockwise in (ρ, y) (the
/// solid on the left of each edge; the last point joins the first), `segments` around. A point
/// on the axis becomes a pole, an edge along the axis bounds nothing and is left out, so a
/// vessel (its loop through the axis twice) and a ring (a loop that never meets it) both come
/// out closed, with outward faces. Edges are cut into pieces of at most 0.01, so that a vertex
/// normal (the mean of its two pieces') bends only a short piece at a corner.
pub(crate) fn revolve_loop(section: &[Vec2], segments: usize) -> Mesh {
    let on_axis = |p: Vec2| p.x.abs() < 1e-7;
    let m0 = section.len();
    let mut fine: Vec<Vec2> = Vec::new();
    for k in 0..m0 {
        let (a, b) = (section[k], section[(k + 1) % m0]);
        fine.push(a);
        if on_axis(a) && on_axis(b) {
            continue;
        }
        let pieces = ((b - a).length() / 0.01).ceil().max(1.0) as usize;
        fine.extend((1..pieces).map(|j| a.lerp(b, j as f32 / pieces as f32)));
    }
    // Clockwise, as `revolve` winds its triangles.
    fine.reverse();
    let m = fine.len();
    let edge_n = |a: Vec2, b: Vec2| {
        let e = (b - a).normalize_or_zero();
        Vec2::new(-e.y, e.x) // left of the walking direction: outside for a clockwise loop
    };
    let mut mesh = Mesh::default();
    let mut start = vec![0u32; m];
    for k in 0..m {
        let p = fine[k];
        let (prev, next) = (fine[(k + m - 1) % m], fine[(k + 1) % m]);
        // An edge along the axis has no normal of its own: a pole takes its other edge's.
        let np = if on_axis(prev) && on_axis(p) {
            None
        } else {
            Some(edge_n(prev, p))
        };
        let nn = if on_axis(p) && on_axis(next) {
            None
        } else {
            Some(edge_n(p, next))
        };
        let n2 = match (np, nn) {
            (Some(a), Some(b)) => (a + b).try_normalize().unwrap_or(a),
            (Some(a), None) | (None, Some(a)) => a,
            (None, None) => Vec2::Y,
        };
        start[k] = mesh.positions.len() as u32;
        if on_axis(p) {
            mesh.positions.push(Vec3::new(0.0, p.y, 0.0));
            mesh.normals
                .push(Vec3::new(0.0, if n2.y >= 0.0 { 1.0 } else { -1.0 }, 0.0));
            continue;
        }
        for s in 0..segments {
            let (sa, ca) = (TAU * s as f32 / segments as f32).sin_cos();
            mesh.positions.push(Vec3::new(p.x * ca, p.y, p.x * sa));
            mesh.normals
                .push(Vec3::new(n2.x * ca, n2.y, n2.x * sa).normalize_or_zero());
        }
    }
    let ring = |k: usize, s: usize| {
        start[k]
            + if on_axis(fine[k]) {
                0
            } else {
                (s % segments) as u32
            }
    };
    for k in 0..m {
        let k1 = (k + 1) % m;
        if on_axis(fine[k]) && on_axis(fine[k1]) {
            continue;
        }
        for s in 0..segments {
            let (a, b, c, d) = (ring(k, s), ring(k, s + 1), ring(k1, s + 1), ring(k1, s));
            if !on_axis(fine[k]) {
                mesh.triangles.push([a, b, c]);
            }
            if !on_axis(fine[k1]) {
                mesh.triangles.push([a, c, d]);
            }
        }
    }
    mesh
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A cylinder of radius 0.5 and height 1 (a solid loop through the axis) and a square ring
    /// (a loop away from it): closed, outward, and of the volume they enclose.
    #[test]
    fn any_closed_section_revolves_into_a_closed_outward_mesh() {
        let cylinder = [
            Vec2::new(0.0, 0.0),
            Vec2::new(0.5, 0.0),
            Vec2::new(0.5, 1.0),
            Vec2::new(0.0, 1.0),
        ];
        let ring = [
            Vec2::new(0.5, 0.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(1.0, 0.5),
            Vec2::new(0.5, 0.5),
        ];
        for (section, volume) in [
            (&cylinder[..], std::f32::consts::PI * 0.25),
            (&ring[..], std::f32::consts::PI * 0.75 * 0.5),
        ] {
            let m = revolve_loop(section, 256);
            assert_eq!(m.open_edges(), 0);
            let v = m.signed_volume();
            assert!(
                (v - volume).abs() < 0.002 * volume,
                "volume {v}, expected {volume}"
            );
        }
    }
}
