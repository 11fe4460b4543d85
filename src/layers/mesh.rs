//! The layers as a surface (issue "Layered scene model", the meshed tracer): layer k of every
//! pixel is a vertex on that pixel's centre ray at distance `Lk.Z` from the source eye, with
//! the layer's normal; neighbouring pixels' vertices of the same layer are joined into
//! triangles (a 2×2 block gives two, three present pixels one) unless their depths differ by
//! more than a few pixels' width at that distance (a depth discontinuity: the layer index
//! jumps from one surface to another there, as where a bottle's cavity ends); where a layer
//! pair (k entering, k+1 leaving) ends at a silhouette, the front and back boundary edges are
//! stitched with a wall, so that the pair is closed. The result is a [`MeshShape`] in the
//! source camera's world, which the synthesizer's path tracer (`synth::trace`) renders from
//! any orbit view, with Fresnel splitting at every interface, TIR included, until a path
//! leaves the object or its weight falls under the threshold.
//!
//! What the source view never saw (surfaces parallel to its rays, the far side of a
//! discontinuity) is missing from the mesh: a ray that meets such a gap passes through it.

use super::Layers;
use crate::camera::Camera;
use crate::synth::bvh::MeshShape;
use crate::synth::mesh::Mesh;
use anyhow::{ensure, Result};
use std::collections::HashMap;

/// How many pixel widths (at the vertex's distance) two vertices of one layer may differ in
/// depth and still be one surface.
pub const MAX_STEP_PIXELS: f32 = 10.0;

/// Triangles and stitches of a meshed layer file, for reports.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct MeshStats {
    pub triangles: usize,
    /// Triangles of the walls that close layer pairs at silhouettes.
    pub stitches: usize,
}

/// Meshes `layers`, seen by the source `camera` (the file's own view, orbit angle 0°).
pub fn mesh_layers(layers: &Layers, camera: &Camera) -> Result<(MeshShape, MeshStats)> {
    let (w, h) = (layers.width, layers.height);
    ensure!((camera.width, camera.height) == (w, h), "layers of {w}×{h} seen by a camera of {}×{}", camera.width, camera.height);
    let footprint = camera.pixel_footprint_rad();
    let mut mesh = Mesh::default();
    // Vertex of (layer, pixel), where the layer exists.
    let mut vertex: Vec<Vec<u32>> = vec![vec![u32::MAX; w * h]; layers.depth.len()];
    for (k, plane) in layers.depth.iter().enumerate() {
        for (p, &z) in plane.iter().enumerate() {
            if z > 0.0 {
                let d = camera.to_world(camera.ray_cam(p % w, p / w));
                vertex[k][p] = mesh.positions.len() as u32;
                mesh.positions.push(camera.eye + z * d);
                mesh.normals.push(camera.to_world(layers.normal[k][p]).normalize_or_zero());
            }
        }
    }
    let mut stats = MeshStats::default();
    // Boundary edges per layer: an edge used by one triangle of that layer.
    let mut edges: Vec<HashMap<(usize, usize), u32>> = vec![HashMap::new(); layers.depth.len()];
    for k in 0..layers.depth.len() {
        let z = &layers.depth[k];
        for j in 0..h.saturating_sub(1) {
            for i in 0..w.saturating_sub(1) {
                let quad = [j * w + i, j * w + i + 1, (j + 1) * w + i + 1, (j + 1) * w + i];
                let present: Vec<usize> = quad.iter().copied().filter(|&p| z[p] > 0.0).collect();
                let tris: Vec<[usize; 3]> = match present.len() {
                    4 => vec![[quad[0], quad[1], quad[2]], [quad[0], quad[2], quad[3]]],
                    3 => vec![[present[0], present[1], present[2]]],
                    _ => continue,
                };
                for t in tris {
                    let (lo, hi) = t.iter().fold((f32::MAX, 0.0f32), |(lo, hi), &p| (lo.min(z[p]), hi.max(z[p])));
                    if hi - lo > MAX_STEP_PIXELS * footprint * hi {
                        continue;
                    }
                    mesh.triangles.push(t.map(|p| vertex[k][p]));
                    stats.triangles += 1;
                    for e in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
                        *edges[k].entry((e.0.min(e.1), e.0.max(e.1))).or_default() += 1;
                    }
                }
            }
        }
    }
    // Close each entering/leaving pair where both end along the same edge.
    for k in (0..layers.depth.len().saturating_sub(1)).step_by(2) {
        let mut boundary: Vec<(usize, usize)> = edges[k].iter().filter(|(e, &n)| n == 1 && edges[k + 1].get(e) == Some(&1)).map(|(e, _)| *e).collect();
        boundary.sort_unstable();
        for (a, b) in boundary {
            let (a0, b0, a1, b1) = (vertex[k][a], vertex[k][b], vertex[k + 1][a], vertex[k + 1][b]);
            mesh.triangles.push([a0, b0, b1]);
            mesh.triangles.push([a0, b1, a1]);
            stats.stitches += 2;
            stats.triangles += 2;
        }
    }
    ensure!(!mesh.triangles.is_empty(), "the layers hold no surface (no two neighbouring pixels share a layer)");
    Ok((MeshShape::new(mesh), stats))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::shape::{Shape, UnitSphere};

    /// The unit sphere's true layers, meshed, agree with the sphere where a ray meets it.
    #[test]
    fn a_meshed_sphere_is_the_sphere_to_within_a_pixel() {
        let cam = Camera::orbit(0.0, 96, 72, crate::camera::DEFAULT_FOV_DEG).unwrap();
        let layers = crate::synth::peel::peel(&UnitSphere, &cam, &vec![1.0; 96 * 72]);
        let (shape, stats) = mesh_layers(&layers, &cam).unwrap();
        assert!(stats.stitches > 0, "the front and back hemispheres are stitched at the rim");
        // From another view, rays through the middle hit both at nearly the same place.
        let side = Camera::orbit(30.0, 96, 72, crate::camera::DEFAULT_FOV_DEG).unwrap();
        let mut worst = 0.0f32;
        for j in (20..52).step_by(4) {
            for i in (30..66).step_by(4) {
                let d = side.to_world(side.ray_cam(i, j));
                if let (Some(a), Some(b)) = (UnitSphere.intersect(side.eye, d, 1e-4), shape.intersect(side.eye, d, 1e-4)) {
                    worst = worst.max((a.t - b.t).abs());
                    assert!(a.normal.dot(b.normal) > 0.99, "({i}, {j}): normals {} vs {}", a.normal, b.normal);
                }
            }
        }
        assert!(worst < 0.01, "depth error {worst}");
    }
}
