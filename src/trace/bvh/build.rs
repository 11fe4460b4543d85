//! Building a [`MeshShape`]'s hierarchy ([`MeshShape::new`]): a binned surface-area-heuristic
//! build of a binary tree (its first level's halves on two threads), collapsed into the 4-wide
//! nodes the traversal reads, each leaf's triangles packed four to a [`TriPacket`]. Apart from
//! [`super`], which owns the tree's layout and its traversal, because the binary build tree
//! ([`Node2`]) and the split heuristics exist only while a mesh is being built.

use super::{MeshShape, Node4, NONE};
use crate::trace::mesh::{Mesh, TriPacket};
use glam::{Vec3, Vec4};

/// A node of the binary build tree.
#[derive(Debug, Clone, Copy)]
struct Node2 {
    lo: Vec3,
    hi: Vec3,
    /// Leaf: first index into `order`; inner: index of the right child (left is next).
    first_or_right: u32,
    /// Triangles in a leaf; 0 for an inner node.
    count: u32,
}

const BINS: usize = 16;
const LEAF_MAX: usize = 4;

/// Each triangle's bounding box and the box's centre (what the build splits on).
fn triangle_boxes(mesh: &Mesh) -> (Vec<(Vec3, Vec3)>, Vec<Vec3>) {
    let bounds: Vec<(Vec3, Vec3)> = mesh
        .triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| mesh.positions[i as usize]);
            (a.min(b).min(c), a.max(b).max(c))
        })
        .collect();
    let centroids = bounds.iter().map(|(lo, hi)| 0.5 * (*lo + *hi)).collect();
    (bounds, centroids)
}

fn area(lo: Vec3, hi: Vec3) -> f32 {
    let e = (hi - lo).max(Vec3::ZERO);
    2.0 * (e.x * e.y + e.y * e.z + e.z * e.x)
}

impl MeshShape {
    /// Builds the hierarchy. The mesh should be closed (a dielectric needs an inside).
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn new(mesh: Mesh) -> Self {
        let tris = &mesh.triangles;
        let (bounds, centroids) = triangle_boxes(&mesh);
        let whole = bounds
            .iter()
            .copied()
            .reduce(|(a, b), (c, d)| (a.min(c), b.max(d)));
        let mut order: Vec<u32> = (0..tris.len() as u32).collect();
        let mut bin = Vec::with_capacity(2 * tris.len().max(1));
        if !tris.is_empty() {
            build(
                &mut bin,
                &mut order,
                0,
                &bounds,
                &centroids,
                PARALLEL_LEVELS,
            );
        }
        let tri_v: Vec<[Vec3; 3]> = order
            .iter()
            .map(|&t| tris[t as usize].map(|i| mesh.positions[i as usize]))
            .collect();
        let mut nodes = Vec::with_capacity(bin.len() / 2 + 1);
        let mut leaves = Vec::with_capacity(tris.len() / 2 + 1);
        let root_leaf = match bin.first() {
            Some(root) if root.count == 0 => {
                collapse(&bin, 0, &tri_v, &mut nodes, &mut leaves);
                0
            }
            Some(root) => {
                push_packets(&tri_v, 0, &mut leaves);
                root.count
            }
            None => 0,
        };
        let tri_normals = order
            .iter()
            .map(|&t| tris[t as usize].map(|i| mesh.normals[i as usize]))
            .collect();
        MeshShape {
            mesh,
            nodes,
            leaves,
            tri_ids: order,
            tri_normals,
            root_leaf,
            bounds: whole,
        }
    }
}

/// Appends the packets of one leaf's triangles (slots `first..`), four at a time; returns
/// the index of its first packet.
fn push_packets(tris: &[[Vec3; 3]], first: usize, leaves: &mut Vec<(TriPacket, u32)>) -> u32 {
    let start = leaves.len() as u32;
    for (k, chunk) in tris.chunks(4).enumerate() {
        leaves.push((TriPacket::new(chunk), (first + 4 * k) as u32));
    }
    start
}

/// Turns the binary subtree at `b` (an inner node) into 4-wide nodes appended to `out`, its
/// leaves' triangles (`tri_v`, tree order) into packets appended to `leaves`; returns the index
/// of the node made for `b`. The children are gathered by opening the largest inner child
/// until there are four (or only leaves are left).
fn collapse(
    bin: &[Node2],
    b: usize,
    tri_v: &[[Vec3; 3]],
    out: &mut Vec<Node4>,
    leaves: &mut Vec<(TriPacket, u32)>,
) -> u32 {
    let node = bin[b];
    let mut kids: Vec<usize> = vec![b + 1, node.first_or_right as usize];
    while kids.len() < 4 {
        let open = kids
            .iter()
            .enumerate()
            .filter(|(_, &k)| bin[k].count == 0)
            .max_by(|(_, &x), (_, &y)| {
                area(bin[x].lo, bin[x].hi).total_cmp(&area(bin[y].lo, bin[y].hi))
            })
            .map(|(i, _)| i);
        let Some(i) = open else { break };
        let k = kids.swap_remove(i);
        kids.push(k + 1);
        kids.push(bin[k].first_or_right as usize);
    }
    let idx = out.len();
    out.push(Node4 {
        lo: [Vec4::ZERO; 3],
        hi: [Vec4::ZERO; 3],
        child: [NONE; 4],
        count: [0; 4],
        used: 0,
    });
    for (slot, &k) in kids.iter().enumerate() {
        let c = bin[k];
        let (child, count) = if c.count > 0 {
            let (first, n) = (c.first_or_right as usize, c.count as usize);
            (
                push_packets(&tri_v[first..first + n], first, leaves),
                c.count,
            )
        } else {
            (collapse(bin, k, tri_v, out, leaves), 0)
        };
        let n = &mut out[idx];
        for a in 0..3 {
            n.lo[a][slot] = c.lo[a];
            n.hi[a][slot] = c.hi[a];
        }
        n.child[slot] = child;
        n.count[slot] = count;
        n.used |= 1 << slot;
    }
    idx as u32
}

/// Levels of the build whose two halves are built on two threads (2 = up to four threads):
/// a layered clip's mesh is built while nothing else can run (42 → about 25 ms on two cores).
const PARALLEL_LEVELS: u32 = 1;
/// Triangles below which a build stays on its thread (a thread costs more than it saves).
const PARALLEL_MIN: usize = 4096;

/// Builds the binary tree over `order`, the triangles of slots `first..first + order.len()`,
/// into `nodes` (the left child of an inner node right after it); returns its root's index.
/// The next `par` levels build their right half on a second thread, into a vector of its own
/// appended after the left half's (its inner nodes' indices shifted): the same tree as
/// building on one thread.
fn build(
    nodes: &mut Vec<Node2>,
    order: &mut [u32],
    first: usize,
    bounds: &[(Vec3, Vec3)],
    centroids: &[Vec3],
    par: u32,
) -> usize {
    let idx = nodes.len();
    let count = order.len();
    let slice = &*order;
    let (lo, hi) = slice.iter().fold(
        (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
        |(lo, hi), &t| (lo.min(bounds[t as usize].0), hi.max(bounds[t as usize].1)),
    );
    nodes.push(Node2 {
        lo,
        hi,
        first_or_right: first as u32,
        count: count as u32,
    });
    if count <= LEAF_MAX {
        return idx;
    }
    let (clo, chi) = slice.iter().fold(
        (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
        |(lo, hi), &t| (lo.min(centroids[t as usize]), hi.max(centroids[t as usize])),
    );
    let ext = chi - clo;
    let bin_of = |t: u32, axis: usize| {
        (((centroids[t as usize][axis] - clo[axis]) / ext[axis] * BINS as f32) as usize)
            .min(BINS - 1)
    };
    // Cost of splitting after bin k of an axis: area-weighted counts on both sides; the
    // cheapest over all three axes.
    let mut best = (f32::INFINITY, 0, 0);
    for axis in 0..3 {
        if ext[axis] <= 0.0 {
            continue;
        }
        let mut bins = [(
            0usize,
            Vec3::splat(f32::INFINITY),
            Vec3::splat(f32::NEG_INFINITY),
        ); BINS];
        for &t in slice.iter() {
            let b = &mut bins[bin_of(t, axis)];
            b.0 += 1;
            b.1 = b.1.min(bounds[t as usize].0);
            b.2 = b.2.max(bounds[t as usize].1);
        }
        // Sweep: prefix from the left, suffix from the right.
        let mut right = [(0usize, 0.0f32); BINS];
        let mut acc = (
            0usize,
            Vec3::splat(f32::INFINITY),
            Vec3::splat(f32::NEG_INFINITY),
        );
        for k in (1..BINS).rev() {
            acc = (
                acc.0 + bins[k].0,
                acc.1.min(bins[k].1),
                acc.2.max(bins[k].2),
            );
            right[k] = (acc.0, area(acc.1, acc.2));
        }
        let mut acc = (
            0usize,
            Vec3::splat(f32::INFINITY),
            Vec3::splat(f32::NEG_INFINITY),
        );
        for k in 0..BINS - 1 {
            acc = (
                acc.0 + bins[k].0,
                acc.1.min(bins[k].1),
                acc.2.max(bins[k].2),
            );
            let (nr, ar) = right[k + 1];
            if acc.0 == 0 || nr == 0 {
                continue;
            }
            let cost = acc.0 as f32 * area(acc.1, acc.2) + nr as f32 * ar;
            if cost < best.0 {
                best = (cost, axis, k);
            }
        }
    }
    if best.0 == f32::INFINITY {
        return idx; // all centroids coincide: a leaf, however large
    }
    if best.0 >= count as f32 * area(lo, hi) && count <= 16 {
        return idx; // splitting does not pay
    }
    let (_, axis, split) = best;
    let slice = &mut *order;
    let mut mid = 0;
    for i in 0..slice.len() {
        if bin_of(slice[i], axis) <= split {
            slice.swap(i, mid);
            mid += 1;
        }
    }
    if mid == 0 || mid == count {
        mid = count / 2;
    }
    nodes[idx].count = 0;
    let (left, right) = order.split_at_mut(mid);
    let right = if par > 0 && count >= PARALLEL_MIN {
        let mut right_nodes = Vec::with_capacity(2 * right.len());
        let root = std::thread::scope(|s| {
            let r = s.spawn(|| {
                build(
                    &mut right_nodes,
                    right,
                    first + mid,
                    bounds,
                    centroids,
                    par - 1,
                )
            });
            build(nodes, left, first, bounds, centroids, par - 1);
            r.join().unwrap_or_else(|e| std::panic::resume_unwind(e))
        });
        let shift = nodes.len();
        nodes.extend(right_nodes.into_iter().map(|mut n| {
            if n.count == 0 {
                n.first_or_right += shift as u32;
            }
            n
        }));
        shift + root
    } else {
        build(nodes, left, first, bounds, centroids, 0);
        build(nodes, right, first + mid, bounds, centroids, 0)
    };
    nodes[idx].first_or_right = right as u32;
    idx
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn building_on_two_threads_makes_the_one_thread_tree() {
        let mesh = crate::synth::families::family_mesh("bottle", 1).unwrap();
        assert!(
            mesh.triangles.len() >= 2 * PARALLEL_MIN,
            "big enough to split: {}",
            mesh.triangles.len()
        );
        let (bounds, centroids) = triangle_boxes(&mesh);
        let tree = |par| {
            let mut order: Vec<u32> = (0..bounds.len() as u32).collect();
            let mut nodes = Vec::new();
            build(&mut nodes, &mut order, 0, &bounds, &centroids, par);
            let flat: Vec<_> = nodes
                .iter()
                .map(|n| (n.lo.to_array(), n.hi.to_array(), n.first_or_right, n.count))
                .collect();
            (flat, order)
        };
        let one = tree(0);
        assert_eq!(tree(2), one);
        assert!(one.0.len() > 1000);
    }
}
