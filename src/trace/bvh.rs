//! A bounding-volume hierarchy over a mesh's triangles: a binned surface-area-heuristic build
//! (16 bins on each of the three centroid axes) of a binary tree, collapsed into a 4-wide tree
//! whose nodes hold their children's boxes side by side, so one node visit tests four boxes in
//! one vectorised pass (the traversal, not the triangle test, was two thirds of the tracer's
//! time with the binary tree). Leaf triangles are stored by value, four side by side
//! (`TriPacket`), so a leaf reads one contiguous block and tests four triangles in one
//! vectorised pass (one thread's layered frame 145 → 122 ms, the fixture's predicted layers,
//! `cargo run --release -p tnvs-research --example layer_frame_cost`). Nearest-hit traversal visits
//! children near first.
//! Intersections use the watertight test of [`super::mesh`] and return the interpolated
//! (smooth) outward normal, so a [`MeshShape`] is a [`super::shape::Shape`].
//!
//! The build (the binary tree, its collapse to 4-wide nodes, the leaves' packets) is the
//! child module `build`, with `MeshShape::new`; this file owns the tree's layout and its
//! traversal.

mod build;

use super::mesh::{Mesh, TriPacket, WatertightRay};
use super::shape::{Hit, Shape};
use glam::{Vec3, Vec4};

/// A 4-wide node: per axis, the four children's bounds side by side.
#[derive(Debug, Clone, Copy)]
struct Node4 {
    lo: [Vec4; 3],
    hi: [Vec4; 3],
    /// Inner child: index of its node; leaf child: its packet in `leaves`; unused: [`NONE`].
    child: [u32; 4],
    /// Triangles of a leaf child; 0 for an inner child.
    count: [u32; 4],
    /// Bit k set when slot k holds a child.
    used: u32,
}

const NONE: u32 = u32::MAX;

/// A mesh with its BVH.
#[derive(Debug, Clone)]
pub struct MeshShape {
    pub mesh: Mesh,
    nodes: Vec<Node4>,
    /// Leaf triangles by value, four side by side (one vectorised test for four), each
    /// packet with the slot of its first triangle in the tree order; a leaf of n triangles is
    /// ⌈n/4⌉ consecutive packets.
    leaves: Vec<(TriPacket, u32)>,
    /// For each slot of the tree order, its index in `mesh.triangles`.
    tri_ids: Vec<u32>,
    /// For each slot, its vertex normals (read right after the hit, so kept beside).
    tri_normals: Vec<[Vec3; 3]>,
    /// The root as a leaf (meshes of at most a leaf's size have no inner node): its count.
    root_leaf: u32,
    /// The box around every triangle; `None` for an empty mesh.
    bounds: Option<(Vec3, Vec3)>,
}

impl MeshShape {
    pub(crate) fn triangle_count(&self) -> usize {
        self.mesh.triangles.len()
    }

    /// Nearest hit by testing every triangle: the oracle for the BVH test.
    #[cfg(any(test, feature = "internals"))]
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn intersect_brute_force(
        &self,
        o: Vec3,
        d: Vec3,
        t_min: f32,
    ) -> Option<(f32, usize)> {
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

    /// Tests the leaf of `count` triangles whose first packet is `leaf`, keeping the nearest
    /// hit (as its slot).
    #[inline]
    fn test_leaf(
        &self,
        ray: &WatertightRay,
        leaf: u32,
        count: u32,
        t_min: f32,
        best: &mut Option<(f32, usize, [f32; 3])>,
    ) {
        let (leaf, count) = (leaf as usize, count as usize);
        for (k, (packet, first)) in self.leaves[leaf..leaf + count.div_ceil(4)]
            .iter()
            .enumerate()
        {
            let n = (count - 4 * k).min(4);
            if let Some((lane, h)) = ray.hit4(packet, n, t_min, best.map_or(f32::INFINITY, |b| b.0))
            {
                *best = Some((h.t, *first as usize + lane, h.b));
            }
        }
    }

    /// Nearest hit through the BVH: distance, triangle (its index in `mesh.triangles`),
    /// barycentrics.
    #[cfg(any(test, feature = "internals"))]
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn intersect_triangle(
        &self,
        o: Vec3,
        d: Vec3,
        t_min: f32,
    ) -> Option<(f32, usize, [f32; 3])> {
        self.intersect_slot(o, d, t_min)
            .map(|(t, k, b)| (t, self.tri_ids[k] as usize, b))
    }

    /// [`Self::intersect_triangle`] with the triangle as its slot in the tree order.
    fn intersect_slot(&self, o: Vec3, d: Vec3, t_min: f32) -> Option<(f32, usize, [f32; 3])> {
        let ray = WatertightRay::new(o, d);
        let mut best: Option<(f32, usize, [f32; 3])> = None;
        if self.nodes.is_empty() {
            // An empty mesh: root_leaf 0, no packet to test.
            self.test_leaf(&ray, 0, self.root_leaf, t_min, &mut best);
            return best;
        }
        let inv = safe_recip(d);
        // Entries: child (node or leaf), its triangle count (0 = node) and the distance at
        // which the ray enters its box (tested when pushed). A visit adds at most 3 entries,
        // so 256 holds a tree 85 levels deep, far beyond any mesh here. Left uninitialised:
        // zeroing 3 KB per ray was 4 % of the tracer's time; only written entries are read.
        let mut stack = [std::mem::MaybeUninit::<(u32, u32, f32)>::uninit(); 256];
        stack[0].write((0, 0, 0.0));
        let mut sp = 1;
        while sp > 0 {
            sp -= 1;
            // SAFETY: entries below `sp` were all written by the pushes below.
            let (index, count, t_enter) = unsafe { stack[sp].assume_init() };
            let t_max = best.map_or(f32::INFINITY, |b| b.0);
            if t_enter > t_max {
                continue; // a nearer hit was found since this box was pushed
            }
            if count > 0 {
                self.test_leaf(&ray, index, count, t_min, &mut best);
                continue;
            }
            let node = &self.nodes[index as usize];
            let (near, far) = slab4(node, o, inv, t_max);
            let enters = near.cmple(far * (1.0 + 4.0 * f32::EPSILON)).bitmask() & node.used;
            if enters == 0 {
                continue;
            }
            // The children the ray enters, sorted far to near so the nearest is popped first.
            let mut hit = [(0usize, 0.0f32); 4];
            let mut n = 0;
            for k in 0..4 {
                if enters & (1 << k) != 0 {
                    let mut j = n;
                    while j > 0 && hit[j - 1].1 < near[k] {
                        hit[j] = hit[j - 1];
                        j -= 1;
                    }
                    hit[j] = (k, near[k]);
                    n += 1;
                }
            }
            for &(k, t) in &hit[..n] {
                stack[sp].write((node.child[k], node.count[k], t));
                sp += 1;
            }
        }
        best
    }
}

/// Entry and exit distances of the ray into a node's four child boxes, clipped to [0, t_max],
/// four lanes at once. `inv` has no infinities ([`safe_recip`]), so no lane is ever NaN and the
/// SIMD min/max need no NaN rules.
#[inline]
fn slab4(node: &Node4, o: Vec3, inv: Vec3, t_max: f32) -> (Vec4, Vec4) {
    let mut near = Vec4::ZERO;
    let mut far = Vec4::splat(t_max);
    for a in 0..3 {
        let (oa, ia) = (Vec4::splat(o[a]), Vec4::splat(inv[a]));
        let t0 = (node.lo[a] - oa) * ia;
        let t1 = (node.hi[a] - oa) * ia;
        near = near.max(t0.min(t1));
        far = far.min(t0.max(t1));
    }
    (near, far)
}

/// `1/d` with zero (or denormal) components replaced by ±1e-20 first: an axis-parallel ray
/// then gets slab distances of ±1e20·(bound − origin), the limit of the exact ones, finite, and
/// exactly 0 on a face through the origin, where `1/0 = ∞` would give `0·∞ = NaN`.
#[inline]
fn safe_recip(d: Vec3) -> Vec3 {
    let tiny = |x: f32| {
        if x.abs() < 1e-20 {
            1e-20f32.copysign(x)
        } else {
            x
        }
    };
    Vec3::new(tiny(d.x), tiny(d.y), tiny(d.z)).recip()
}

impl Shape for MeshShape {
    fn intersect(&self, o: Vec3, d: Vec3, t_min: f32) -> Option<Hit> {
        let (t, k, b) = self.intersect_slot(o, d, t_min)?;
        let [n0, n1, n2] = self.tri_normals[k];
        let n = n0 * b[0] + n1 * b[1] + n2 * b[2];
        // Interpolated normals of a coarse mesh can tip over; the face normal never does.
        let normal = n.try_normalize().unwrap_or_else(|| {
            let [p0, p1, p2] = self.mesh.triangles[self.tri_ids[k] as usize]
                .map(|i| self.mesh.positions[i as usize]);
            (p1 - p0).cross(p2 - p0).normalize()
        });
        Some(Hit { t, normal })
    }

    fn bounds(&self) -> Option<(Vec3, Vec3)> {
        self.bounds
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `n` ≤ 24 different triangles with one and the same bounding box (three corners of a
    /// square, the z values −0.1, 0, 0.1 in some order): their centroids coincide, no split
    /// separates them, so the build makes one leaf of `n` (several packets), or for n ≤ 4 the
    /// root is that leaf.
    fn same_box(n: usize) -> Mesh {
        let corners = [(-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5)];
        let zs = [
            [-0.1, 0.0, 0.1],
            [-0.1, 0.1, 0.0],
            [0.0, -0.1, 0.1],
            [0.0, 0.1, -0.1],
            [0.1, -0.1, 0.0],
            [0.1, 0.0, -0.1],
        ];
        let mut positions = Vec::new();
        let mut triangles = Vec::new();
        for k in 0..n {
            let (missing, z) = (k % 4, zs[k / 4]);
            let base = positions.len() as u32;
            for (q, &(x, y)) in corners
                .iter()
                .enumerate()
                .filter(|(q, _)| *q != missing)
                .map(|(_, c)| c)
                .enumerate()
            {
                positions.push(Vec3::new(x, y, z[q]));
            }
            triangles.push([base, base + 1, base + 2]);
        }
        let normals = vec![Vec3::Z; positions.len()];
        Mesh {
            positions,
            normals,
            triangles,
        }
    }

    #[test]
    fn big_and_tiny_leaves_find_what_every_triangle_finds() {
        for n in [1, 3, 4, 5, 9, 23] {
            let shape = MeshShape::new(same_box(n));
            assert_eq!(shape.leaves.len(), n.div_ceil(4), "{n} triangles: one leaf");
            let mut hits = 0;
            for k in 0..400 {
                let (x, y) = ((k % 20) as f32 / 19.0 - 0.5, (k / 20) as f32 / 19.0 - 0.5);
                for (o, d) in [
                    (Vec3::new(x, y, 2.0), Vec3::NEG_Z),
                    (Vec3::new(x, y, -2.0), Vec3::new(0.1, 0.0, 1.0).normalize()),
                ] {
                    let got = shape.intersect_triangle(o, d, 1e-4).map(|(t, k, _)| (t, k));
                    let want = shape.intersect_brute_force(o, d, 1e-4);
                    assert_eq!(
                        got.map(|g| g.0),
                        want.map(|w| w.0),
                        "{n} triangles, ray {k}"
                    );
                    hits += want.is_some() as usize;
                }
            }
            assert!(hits > 200, "{n} triangles: {hits} hits");
        }
    }
}
