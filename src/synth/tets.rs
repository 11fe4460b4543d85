//! Marching tetrahedra: the zero set of a signed distance function (negative inside) as a
//! closed, consistently oriented triangle mesh. Each grid cube is split into the six
//! tetrahedra of Kuhn's triangulation around its main diagonal; neighbouring cubes then agree
//! on every shared face, so the surface has no cracks, and vertices on a grid edge are shared
//! through a map keyed by that edge. Vertex normals are the SDF's normalised gradient
//! (central differences), the smooth surface the mesh approximates.

use crate::trace::mesh::Mesh;
use glam::Vec3;
use std::collections::HashMap;

/// Cube corners (bit 0 = +x, bit 1 = +y, bit 2 = +z) of the six Kuhn tetrahedra, each a path
/// from corner 0 to corner 7 along one axis order.
const KUHN: [[usize; 4]; 6] = [
    [0, 1, 3, 7],
    [0, 1, 5, 7],
    [0, 2, 3, 7],
    [0, 2, 6, 7],
    [0, 4, 5, 7],
    [0, 4, 6, 7],
];

/// Triangulates `{p : sdf(p) = 0}` inside the box [lo, hi] sampled on an `n³`-cell grid.
pub(crate) fn polygonise(sdf: &(dyn Fn(Vec3) -> f32 + Sync), lo: Vec3, hi: Vec3, n: usize) -> Mesh {
    let np = n + 1;
    let step = (hi - lo) / n as f32;
    let point = |i: usize, j: usize, k: usize| lo + step * Vec3::new(i as f32, j as f32, k as f32);
    // The grid values, one z-slab per thread.
    let values: Vec<f32> = {
        let slabs: Vec<Vec<f32>> = std::thread::scope(|s| {
            let handles: Vec<_> = (0..np)
                .collect::<Vec<_>>()
                .chunks(np.div_ceil(std::thread::available_parallelism().map_or(1, |t| t.get())))
                .map(|ks| {
                    let ks = ks.to_vec();
                    s.spawn(move || {
                        let mut v = Vec::with_capacity(ks.len() * np * np);
                        for k in ks {
                            for j in 0..np {
                                for i in 0..np {
                                    // An exact zero would put a vertex on a grid point, shared
                                    // by edges with different keys: nudge it outside.
                                    let d = sdf(point(i, j, k));
                                    v.push(if d == 0.0 { 1e-9 } else { d });
                                }
                            }
                        }
                        v
                    })
                })
                .collect();
            handles
                .into_iter()
                .map(|h| h.join().expect("an SDF thread panicked"))
                .collect()
        });
        slabs.concat()
    };
    let gid = |i: usize, j: usize, k: usize| (k * np + j) * np + i;
    let mut mesh = Mesh::default();
    let mut edge_vertex: HashMap<(u32, u32), u32> = HashMap::new();
    let mut vertex_on =
        |a: usize, b: usize, pa: Vec3, pb: Vec3, va: f32, vb: f32, mesh: &mut Mesh| -> u32 {
            let key = (a.min(b) as u32, a.max(b) as u32);
            *edge_vertex.entry(key).or_insert_with(|| {
                let t = (va / (va - vb)).clamp(0.0, 1.0);
                mesh.positions.push(pa + t * (pb - pa));
                (mesh.positions.len() - 1) as u32
            })
        };
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                let corner = |c: usize| (i + (c & 1), j + ((c >> 1) & 1), k + ((c >> 2) & 1));
                let ids: [usize; 8] = std::array::from_fn(|c| {
                    let (x, y, z) = corner(c);
                    gid(x, y, z)
                });
                let vals: [f32; 8] = ids.map(|g| values[g]);
                if vals.iter().all(|&v| v < 0.0) || vals.iter().all(|&v| v >= 0.0) {
                    continue;
                }
                let pts: [Vec3; 8] = std::array::from_fn(|c| {
                    let (x, y, z) = corner(c);
                    point(x, y, z)
                });
                for tet in KUHN {
                    let inside: Vec<usize> =
                        tet.iter().copied().filter(|&c| vals[c] < 0.0).collect();
                    let outside: Vec<usize> =
                        tet.iter().copied().filter(|&c| vals[c] >= 0.0).collect();
                    let mut cut = |a: usize, b: usize, mesh: &mut Mesh| {
                        vertex_on(ids[a], ids[b], pts[a], pts[b], vals[a], vals[b], mesh)
                    };
                    // Orient each triangle so its normal points from inside to outside.
                    let emit = |tri: [u32; 3], mesh: &mut Mesh, inside_pt: Vec3| {
                        let [a, b, c] = tri.map(|v| mesh.positions[v as usize]);
                        let n = (b - a).cross(c - a);
                        if n.dot(a - inside_pt) >= 0.0 {
                            mesh.triangles.push(tri);
                        } else {
                            mesh.triangles.push([tri[0], tri[2], tri[1]]);
                        }
                    };
                    match (inside.len(), outside.len()) {
                        (1, 3) | (3, 1) => {
                            let (lone, others, in_pt) = if inside.len() == 1 {
                                (
                                    inside[0],
                                    [outside[0], outside[1], outside[2]],
                                    pts[inside[0]],
                                )
                            } else {
                                (
                                    outside[0],
                                    [inside[0], inside[1], inside[2]],
                                    (pts[inside[0]] + pts[inside[1]] + pts[inside[2]]) / 3.0,
                                )
                            };
                            let tri = others.map(|o| cut(lone, o, &mut mesh));
                            emit(tri, &mut mesh, in_pt);
                        }
                        (2, 2) => {
                            let (a, b, c, d) = (inside[0], inside[1], outside[0], outside[1]);
                            let in_pt = 0.5 * (pts[a] + pts[b]);
                            // The quad a–c, a–d, b–d, b–c, split into two triangles.
                            let (ac, ad, bd, bc) = (
                                cut(a, c, &mut mesh),
                                cut(a, d, &mut mesh),
                                cut(b, d, &mut mesh),
                                cut(b, c, &mut mesh),
                            );
                            emit([ac, ad, bd], &mut mesh, in_pt);
                            emit([ac, bd, bc], &mut mesh, in_pt);
                        }
                        _ => {}
                    }
                }
            }
        }
    }
    let h = 0.25 * step.min_element();
    mesh.normals = mesh
        .positions
        .iter()
        .map(|&p| {
            let g = Vec3::new(
                sdf(p + Vec3::X * h) - sdf(p - Vec3::X * h),
                sdf(p + Vec3::Y * h) - sdf(p - Vec3::Y * h),
                sdf(p + Vec3::Z * h) - sdf(p - Vec3::Z * h),
            );
            g.try_normalize().unwrap_or(Vec3::Z)
        })
        .collect();
    mesh
}
