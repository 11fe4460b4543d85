//! A bounding-volume hierarchy over a mesh's triangles: binned surface-area-heuristic build
//! (12 bins on the longest centroid axis), nodes flattened depth-first, nearest-hit traversal
//! near child first. Intersections use the watertight test of [`super::mesh`] and return the
//! interpolated (smooth) outward normal, so a [`MeshShape`] is a [`super::shape::Shape`].

use super::mesh::{Mesh, WatertightRay};
use super::shape::{Hit, Shape};
use glam::Vec3;

#[derive(Debug, Clone, Copy)]
struct Node {
    lo: Vec3,
    hi: Vec3,
    /// Leaf: first index into `order`; inner: index of the right child (left is next).
    first_or_right: u32,
    /// Triangles in a leaf; 0 for an inner node.
    count: u32,
}

/// A mesh with its BVH.
#[derive(Debug, Clone)]
pub struct MeshShape {
    pub mesh: Mesh,
    nodes: Vec<Node>,
    order: Vec<u32>,
}

const BINS: usize = 12;
const LEAF_MAX: usize = 4;

fn area(lo: Vec3, hi: Vec3) -> f32 {
    let e = (hi - lo).max(Vec3::ZERO);
    2.0 * (e.x * e.y + e.y * e.z + e.z * e.x)
}

impl MeshShape {
    /// Builds the hierarchy. The mesh should be closed (a dielectric needs an inside).
    pub fn new(mesh: Mesh) -> Self {
        let tris = &mesh.triangles;
        let bounds: Vec<(Vec3, Vec3)> = tris
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| mesh.positions[i as usize]);
                (a.min(b).min(c), a.max(b).max(c))
            })
            .collect();
        let centroids: Vec<Vec3> = bounds.iter().map(|(lo, hi)| 0.5 * (*lo + *hi)).collect();
        let mut order: Vec<u32> = (0..tris.len() as u32).collect();
        let mut nodes = Vec::with_capacity(2 * tris.len().max(1));
        if !tris.is_empty() {
            build(&mut nodes, &mut order, 0, tris.len(), &bounds, &centroids);
        }
        MeshShape { mesh, nodes, order }
    }

    pub fn triangle_count(&self) -> usize {
        self.mesh.triangles.len()
    }

    /// Nearest hit by testing every triangle: the oracle for the BVH test.
    pub fn intersect_brute_force(&self, o: Vec3, d: Vec3, t_min: f32) -> Option<(f32, usize)> {
        let ray = WatertightRay::new(o, d);
        let mut best: Option<(f32, usize)> = None;
        for (k, t) in self.mesh.triangles.iter().enumerate() {
            let [a, b, c] = t.map(|i| self.mesh.positions[i as usize]);
            if let Some(h) = ray.hit(a, b, c, t_min, best.map_or(f32::INFINITY, |b| b.0)) {
                best = Some((h.t, k));
            }
        }
        best
    }

    /// Nearest hit through the BVH: distance, triangle, barycentrics.
    pub fn intersect_triangle(&self, o: Vec3, d: Vec3, t_min: f32) -> Option<(f32, usize, [f32; 3])> {
        if self.nodes.is_empty() {
            return None;
        }
        let ray = WatertightRay::new(o, d);
        let inv = d.recip();
        let mut best: Option<(f32, usize, [f32; 3])> = None;
        // Entries: node and the distance at which the ray enters its box (tested when pushed).
        let mut stack = [(0u32, 0.0f32); 64];
        let root = self.nodes[0];
        let t0 = slab(root.lo, root.hi, o, inv, f32::INFINITY)?;
        stack[0] = (0, t0);
        let mut sp = 1;
        while sp > 0 {
            sp -= 1;
            let (index, t_enter) = stack[sp];
            let t_max = best.map_or(f32::INFINITY, |b| b.0);
            if t_enter > t_max {
                continue; // a nearer hit was found since this box was pushed
            }
            let node = self.nodes[index as usize];
            if node.count > 0 {
                for &tri in &self.order[node.first_or_right as usize..(node.first_or_right + node.count) as usize] {
                    let t = self.mesh.triangles[tri as usize];
                    let [a, b, c] = t.map(|i| self.mesh.positions[i as usize]);
                    if let Some(h) = ray.hit(a, b, c, t_min, best.map_or(f32::INFINITY, |b| b.0)) {
                        best = Some((h.t, tri as usize, h.b));
                    }
                }
            } else {
                let (l, r) = (index + 1, node.first_or_right);
                let (nl, nr) = (self.nodes[l as usize], self.nodes[r as usize]);
                let (tl, tr) = (slab(nl.lo, nl.hi, o, inv, t_max), slab(nr.lo, nr.hi, o, inv, t_max));
                // Push the farther child first so the nearer one is visited next.
                match (tl, tr) {
                    (Some(a), Some(b)) => {
                        let (near, far) = if a <= b { ((l, a), (r, b)) } else { ((r, b), (l, a)) };
                        stack[sp] = far;
                        stack[sp + 1] = near;
                        sp += 2;
                    }
                    (Some(a), None) => {
                        stack[sp] = (l, a);
                        sp += 1;
                    }
                    (None, Some(b)) => {
                        stack[sp] = (r, b);
                        sp += 1;
                    }
                    (None, None) => {}
                }
            }
        }
        best
    }
}

/// Entry distance of the ray into the box, if it enters before `t_max`.
#[inline]
fn slab(lo: Vec3, hi: Vec3, o: Vec3, inv: Vec3, t_max: f32) -> Option<f32> {
    let t0 = (lo - o) * inv;
    let t1 = (hi - o) * inv;
    // NaN (0·∞ on a box face) is dropped by min/max, which is what a grazing ray needs.
    let near = t0.min(t1).max_element().max(0.0);
    let far = t0.max(t1).min_element().min(t_max);
    (near <= far * (1.0 + 4.0 * f32::EPSILON)).then_some(near)
}

fn build(nodes: &mut Vec<Node>, order: &mut [u32], first: usize, count: usize, bounds: &[(Vec3, Vec3)], centroids: &[Vec3]) -> usize {
    let idx = nodes.len();
    let slice = &order[first..first + count];
    let (lo, hi) = slice.iter().fold((Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)), |(lo, hi), &t| {
        (lo.min(bounds[t as usize].0), hi.max(bounds[t as usize].1))
    });
    nodes.push(Node { lo, hi, first_or_right: first as u32, count: count as u32 });
    if count <= LEAF_MAX {
        return idx;
    }
    let (clo, chi) = slice.iter().fold((Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)), |(lo, hi), &t| {
        (lo.min(centroids[t as usize]), hi.max(centroids[t as usize]))
    });
    let ext = chi - clo;
    let axis = if ext.x >= ext.y && ext.x >= ext.z { 0 } else if ext.y >= ext.z { 1 } else { 2 };
    if ext[axis] <= 0.0 {
        return idx; // all centroids coincide: a leaf, however large
    }
    let bin_of = |t: u32| (((centroids[t as usize][axis] - clo[axis]) / ext[axis] * BINS as f32) as usize).min(BINS - 1);
    let mut bins = [(0usize, Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)); BINS];
    for &t in slice.iter() {
        let b = &mut bins[bin_of(t)];
        b.0 += 1;
        b.1 = b.1.min(bounds[t as usize].0);
        b.2 = b.2.max(bounds[t as usize].1);
    }
    // Cost of splitting after bin k: area-weighted counts on both sides.
    let mut best = (f32::INFINITY, 0);
    for k in 0..BINS - 1 {
        let side = |r: std::ops::Range<usize>| {
            bins[r].iter().fold((0, Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)), |a, b| (a.0 + b.0, a.1.min(b.1), a.2.max(b.2)))
        };
        let (nl, ll, lh) = side(0..k + 1);
        let (nr, rl, rh) = side(k + 1..BINS);
        if nl == 0 || nr == 0 {
            continue;
        }
        let cost = nl as f32 * area(ll, lh) + nr as f32 * area(rl, rh);
        if cost < best.0 {
            best = (cost, k);
        }
    }
    if best.0 >= count as f32 * area(lo, hi) && count <= 16 {
        return idx; // splitting does not pay
    }
    let slice = &mut order[first..first + count];
    let mut mid = 0;
    for i in 0..slice.len() {
        if bin_of(slice[i]) <= best.1 {
            slice.swap(i, mid);
            mid += 1;
        }
    }
    if mid == 0 || mid == count {
        mid = count / 2;
    }
    nodes[idx].count = 0;
    build(nodes, order, first, mid, bounds, centroids);
    let right = build(nodes, order, first + mid, count - mid, bounds, centroids);
    nodes[idx].first_or_right = right as u32;
    idx
}

impl Shape for MeshShape {
    fn intersect(&self, o: Vec3, d: Vec3, t_min: f32) -> Option<Hit> {
        let (t, tri, b) = self.intersect_triangle(o, d, t_min)?;
        let [i0, i1, i2] = self.mesh.triangles[tri].map(|i| i as usize);
        let n = self.mesh.normals[i0] * b[0] + self.mesh.normals[i1] * b[1] + self.mesh.normals[i2] * b[2];
        let (p0, p1, p2) = (self.mesh.positions[i0], self.mesh.positions[i1], self.mesh.positions[i2]);
        let geometric = (p1 - p0).cross(p2 - p0);
        // Interpolated normals of a coarse mesh can tip over; the face normal never does.
        let normal = n.try_normalize().unwrap_or_else(|| geometric.normalize());
        Some(Hit { t, normal })
    }
}
