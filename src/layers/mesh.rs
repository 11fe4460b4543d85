//! The layers as a surface (issue "Layered scene model", the meshed tracer): layer k of every
//! pixel is a vertex on that pixel's centre ray at distance `Lk.Z` from the source eye, with
//! the layer's normal; in each 2×2 block of pixels, vertices of the same parity (entering or
//! leaving) whose depths are within a few pixels' width of each other are one surface and are
//! joined into triangles (two for four corners, one for three) — matched by depth rather than
//! by index, since the index of one surface changes where another ends (a bottle's back wall
//! is L4 behind its cavity and L2 beside it); where a layer and the next one at the same
//! pixels both end along an edge (the rim of a glass wall or of a cavity), a wall joins them,
//! so that the piece between them is closed. The result is a [`MeshShape`] in the
//! source camera's world, which the synthesizer's path tracer (`trace::path`) renders from
//! any orbit view, with Fresnel splitting at every interface, TIR included, until a path
//! leaves the object or its weight falls under the threshold.
//!
//! What the source view never saw (surfaces parallel to its rays, the far side of a
//! discontinuity) is missing from the mesh: a ray that meets such a gap passes through it.

use super::Layers;
use crate::camera::Camera;
use crate::crop::CropWindow;
use crate::trace::bvh::MeshShape;
use crate::trace::mesh::Mesh;
use crate::trace::view::Window;
use anyhow::{ensure, Result};
use std::collections::HashMap;

/// How many pixel widths (at the vertex's distance) two vertices of one layer may differ in
/// depth and still be one surface.
pub(crate) const MAX_STEP_PIXELS: f32 = 10.0;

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
    ensure!(
        (camera.width, camera.height) == (w, h),
        "layers of {w}×{h} seen by a camera of {}×{}",
        camera.width,
        camera.height
    );
    mesh_with(layers, camera, camera.pixel_footprint_rad(), |p| {
        camera.to_world(camera.ray_cam(p % w, p / w))
    })
}

/// Meshes `layers` given in a window of the source `camera`'s frame: layer pixel (i, j) is
/// window pixel (i, j), whose centre ray carries its depths (a network's crop, `src/crop.rs`,
/// is such a window: a square around the object at the network's resolution).
pub(crate) fn mesh_layers_in(
    layers: &Layers,
    camera: &Camera,
    window: &Window,
) -> Result<(MeshShape, MeshStats)> {
    let (w, h) = (layers.width, layers.height);
    ensure!(
        (window.width, window.height) == (w, h),
        "layers of {w}×{h} in a window of {}×{}",
        window.width,
        window.height
    );
    ensure!(
        window.scale.is_finite() && window.scale > 0.0,
        "a window of scale {}: expected frame pixels per layer pixel > 0",
        window.scale
    );
    mesh_with(
        layers,
        camera,
        camera.pixel_footprint_rad() * window.scale,
        |p| window.ray(camera, (p % w) as f32 + 0.5, (p / w) as f32 + 0.5),
    )
}

/// Meshes the layers of a network's crop (`layers` of `size`×`size`, the square `crop` of
/// the source `camera`'s frame, `src/crop.rs`).
#[cfg_attr(feature = "internals", visibility::make(pub))]
pub(crate) fn mesh_crop_layers(
    layers: &Layers,
    camera: &Camera,
    crop: &CropWindow,
) -> Result<(MeshShape, MeshStats)> {
    let window = Window {
        x0: crop.x0,
        y0: crop.y0,
        scale: crop.scale(layers.width),
        width: layers.width,
        height: layers.height,
    };
    mesh_layers_in(layers, camera, &window)
}

/// The mesher over layer pixels whose world ray direction is `ray(p)` (from the eye) and
/// whose footprint is `footprint` radians.
fn mesh_with(
    layers: &Layers,
    camera: &Camera,
    footprint: f32,
    ray: impl Fn(usize) -> glam::Vec3,
) -> Result<(MeshShape, MeshStats)> {
    let (w, h) = (layers.width, layers.height);
    let mut mesh = Mesh::default();
    // Vertex of (layer, pixel), where the layer exists.
    let mut vertex: Vec<Vec<u32>> = vec![vec![u32::MAX; w * h]; layers.depth.len()];
    for (k, plane) in layers.depth.iter().enumerate() {
        for (p, &z) in plane.iter().enumerate() {
            if z > 0.0 {
                let d = ray(p);
                vertex[k][p] = mesh.positions.len() as u32;
                mesh.positions.push(camera.eye + z * d);
                mesh.normals
                    .push(camera.to_world(layers.normal[k][p]).normalize_or_zero());
            }
        }
    }
    let mut stats = MeshStats::default();
    // The surfaces through each 2×2 block of pixels: from every layer at every corner, the
    // layer of the same parity (entering or leaving) nearest in depth at each other corner,
    // if near enough. Matching by depth, not by index, follows a surface where the index
    // changes under it (a bottle's back wall is L4 behind the cavity and L2 beside it).
    let mut seen: std::collections::HashSet<[u32; 3]> = std::collections::HashSet::new();
    let mut edges: HashMap<(u32, u32), u32> = HashMap::new();
    let count = |p: usize| layers.count(p);
    let mut add = |mesh: &mut Mesh, t: [u32; 3], edges: &mut HashMap<(u32, u32), u32>| {
        let mut key = t;
        key.sort_unstable();
        if seen.insert(key) {
            mesh.triangles.push(t);
            for (a, b) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
                *edges.entry((a.min(b), a.max(b))).or_default() += 1;
            }
            true
        } else {
            false
        }
    };
    for j in 0..h.saturating_sub(1) {
        for i in 0..w.saturating_sub(1) {
            let quad = [
                j * w + i,
                j * w + i + 1,
                (j + 1) * w + i + 1,
                (j + 1) * w + i,
            ];
            for (ci, &seed) in quad.iter().enumerate() {
                for l in 0..count(seed) {
                    let z0 = layers.depth[l][seed];
                    let reach = MAX_STEP_PIXELS * footprint * z0;
                    let corners: Vec<u32> = quad
                        .iter()
                        .enumerate()
                        .filter_map(|(cj, &q)| {
                            if cj == ci {
                                return Some(vertex[l][q]);
                            }
                            (0..count(q))
                                .filter(|m| m % 2 == l % 2)
                                .map(|m| (m, (layers.depth[m][q] - z0).abs()))
                                .filter(|&(_, dz)| dz <= reach)
                                .min_by(|a, b| a.1.total_cmp(&b.1))
                                .map(|(m, _)| vertex[m][q])
                        })
                        .collect();
                    let tris: Vec<[u32; 3]> = match corners.len() {
                        4 => vec![
                            [corners[0], corners[1], corners[2]],
                            [corners[0], corners[2], corners[3]],
                        ],
                        3 => vec![[corners[0], corners[1], corners[2]]],
                        _ => continue,
                    };
                    for t in tris {
                        stats.triangles += add(&mut mesh, t, &mut edges) as usize;
                    }
                }
            }
        }
    }
    // Where a layer and the next one at the same pixels both end along an edge (a glass
    // wall's rim, a cavity's rim), join them with a wall so the piece between them is closed.
    let mut owner: Vec<(usize, usize)> = vec![(0, 0); mesh.positions.len()];
    for (l, plane) in vertex.iter().enumerate() {
        for (p, &v) in plane.iter().enumerate() {
            if v != u32::MAX {
                owner[v as usize] = (p, l);
            }
        }
    }
    let next = |v: u32| -> Option<u32> {
        let (p, l) = owner[v as usize];
        vertex
            .get(l + 1)
            .map(|plane| plane[p])
            .filter(|&u| u != u32::MAX)
    };
    let mut boundary: Vec<(u32, u32)> = edges
        .iter()
        .filter(|(_, &n)| n == 1)
        .map(|(e, _)| *e)
        .collect();
    boundary.sort_unstable();
    for (a, b) in boundary {
        let (Some(a1), Some(b1)) = (next(a), next(b)) else {
            continue;
        };
        if edges.get(&(a1.min(b1), a1.max(b1))) == Some(&1) {
            mesh.triangles.push([a, b, b1]);
            mesh.triangles.push([a, b1, a1]);
            stats.stitches += 2;
            stats.triangles += 2;
        }
    }
    ensure!(
        !mesh.triangles.is_empty(),
        "the layers hold no surface (no two neighbouring pixels share a layer)"
    );
    Ok((MeshShape::new(mesh), stats))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trace::shape::{Shape, UnitSphere};

    /// The unit sphere's true layers, meshed, agree with the sphere where a ray meets it.
    #[test]
    fn a_meshed_sphere_is_the_sphere_to_within_a_pixel() {
        let cam = Camera::orbit(0.0, 96, 72, crate::camera::DEFAULT_FOV_DEG).unwrap();
        let layers = crate::layers::peel::peel(&UnitSphere, &cam, &vec![1.0; 96 * 72]);
        let (shape, stats) = mesh_layers(&layers, &cam).unwrap();
        assert!(
            stats.stitches > 0,
            "the front and back hemispheres are stitched at the rim"
        );
        // From another view, rays through the middle hit both at nearly the same place.
        let side = Camera::orbit(30.0, 96, 72, crate::camera::DEFAULT_FOV_DEG).unwrap();
        let mut worst = 0.0f32;
        for j in (20..52).step_by(4) {
            for i in (30..66).step_by(4) {
                let d = side.to_world(side.ray_cam(i, j));
                if let (Some(a), Some(b)) = (
                    UnitSphere.intersect(side.eye, d, 1e-4),
                    shape.intersect(side.eye, d, 1e-4),
                ) {
                    worst = worst.max((a.t - b.t).abs());
                    assert!(
                        a.normal.dot(b.normal) > 0.99,
                        "({i}, {j}): normals {} vs {}",
                        a.normal,
                        b.normal
                    );
                }
            }
        }
        assert!(worst < 0.01, "depth error {worst}");
    }
}
