//! Triangle meshes: positions, smooth per-vertex normals, triangles (counter-clockwise seen
//! from outside), the unit-sphere normalisation of docs/design.md "Frames" ("centred on the bounding-box
//! centre, scaled so the farthest vertex is at distance 1"), and the watertight ray–triangle
//! test of Woop, Benthin and Wald (JCGT 2013), which never lets a ray slip between two
//! triangles that share an edge.

use glam::{Vec3, Vec4};

/// An indexed triangle mesh.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Mesh {
    pub positions: Vec<Vec3>,
    /// Unit vertex normals pointing out of the solid (same length as `positions`).
    pub normals: Vec<Vec3>,
    pub triangles: Vec<[u32; 3]>,
}

impl Mesh {
    /// Centres the mesh on its bounding-box centre and scales it so the farthest vertex is at
    /// distance 1.
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn normalise_to_unit_sphere(&mut self) {
        if self.positions.is_empty() {
            return;
        }
        let (lo, hi) = self.bounds();
        let c = 0.5 * (lo + hi);
        let r = self
            .positions
            .iter()
            .map(|p| (*p - c).length())
            .fold(0.0, f32::max);
        let s = if r > 0.0 { 1.0 / r } else { 1.0 };
        for p in &mut self.positions {
            *p = (*p - c) * s;
        }
    }

    /// Axis-aligned bounds (min, max).
    pub(crate) fn bounds(&self) -> (Vec3, Vec3) {
        self.positions.iter().fold(
            (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
            |(lo, hi), p| (lo.min(*p), hi.max(*p)),
        )
    }

    /// Area-weighted smooth vertex normals from the triangles (for files that carry none).
    pub(crate) fn compute_vertex_normals(&mut self) {
        let mut n = vec![Vec3::ZERO; self.positions.len()];
        for t in &self.triangles {
            let [a, b, c] = t.map(|i| self.positions[i as usize]);
            // The cross product's length is twice the area: area weighting for free.
            let f = (b - a).cross(c - a);
            for &i in t {
                n[i as usize] += f;
            }
        }
        self.normals = n
            .into_iter()
            .map(|v| v.try_normalize().unwrap_or(Vec3::Z))
            .collect();
    }

    /// The enclosed volume by the divergence theorem: positive when the triangles face outwards.
    #[cfg(test)]
    pub(crate) fn signed_volume(&self) -> f32 {
        self.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| self.positions[i as usize]);
                a.dot(b.cross(c)) / 6.0
            })
            .sum()
    }

    /// Number of edges not shared by exactly two triangles in opposite directions: 0 for a
    /// closed, consistently oriented (watertight) surface.
    #[cfg(any(test, feature = "internals"))]
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn open_edges(&self) -> usize {
        use std::collections::HashMap;
        let mut count: HashMap<(u32, u32), i32> = HashMap::new();
        for t in &self.triangles {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                *count.entry((a.min(b), a.max(b))).or_default() += if a < b { 1 } else { -1 };
            }
        }
        count.values().filter(|&&c| c != 0).count()
    }
}

/// A ray–triangle hit: distance and barycentric weights of the three vertices.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct TriHit {
    pub t: f32,
    pub b: [f32; 3],
}

/// A ray prepared for the watertight test: the axis permutation and shear are per ray.
#[derive(Debug, Clone, Copy)]
pub(crate) struct WatertightRay {
    o: Vec3,
    k: [usize; 3],
    s: Vec3,
}

impl WatertightRay {
    pub(crate) fn new(o: Vec3, d: Vec3) -> Self {
        let a = d.abs();
        let kz = if a.x > a.y {
            if a.x > a.z {
                0
            } else {
                2
            }
        } else if a.y > a.z {
            1
        } else {
            2
        };
        let mut kx = (kz + 1) % 3;
        let mut ky = (kx + 1) % 3;
        // Keep the winding: swap when the dominant component is negative.
        if d[kz] < 0.0 {
            std::mem::swap(&mut kx, &mut ky);
        }
        let s = Vec3::new(d[kx] / d[kz], d[ky] / d[kz], 1.0 / d[kz]);
        WatertightRay {
            o,
            k: [kx, ky, kz],
            s,
        }
    }

    /// The hit with triangle (v0, v1, v2) at `t_min < t < t_max`, from either side.
    #[inline]
    pub(crate) fn hit(
        &self,
        v0: Vec3,
        v1: Vec3,
        v2: Vec3,
        t_min: f32,
        t_max: f32,
    ) -> Option<TriHit> {
        let [kx, ky, kz] = self.k;
        // As arrays: indexing a glam vector by a runtime axis is a branch per access.
        let (a, b, c) = (
            (v0 - self.o).to_array(),
            (v1 - self.o).to_array(),
            (v2 - self.o).to_array(),
        );
        let ax = a[kx] - self.s.x * a[kz];
        let ay = a[ky] - self.s.y * a[kz];
        let bx = b[kx] - self.s.x * b[kz];
        let by = b[ky] - self.s.y * b[kz];
        let cx = c[kx] - self.s.x * c[kz];
        let cy = c[ky] - self.s.y * c[kz];
        let mut u = cx * by - cy * bx;
        let mut v = ax * cy - ay * cx;
        let mut w = bx * ay - by * ax;
        // Exactly on an edge in f32: decide in f64, as the paper prescribes.
        if u == 0.0 || v == 0.0 || w == 0.0 {
            u = (cx as f64 * by as f64 - cy as f64 * bx as f64) as f32;
            v = (ax as f64 * cy as f64 - ay as f64 * cx as f64) as f32;
            w = (bx as f64 * ay as f64 - by as f64 * ax as f64) as f32;
        }
        if (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0) {
            return None;
        }
        let det = u + v + w;
        if det == 0.0 {
            return None;
        }
        let (az, bz, cz) = (self.s.z * a[kz], self.s.z * b[kz], self.s.z * c[kz]);
        let t = (u * az + v * bz + w * cz) / det;
        if !(t > t_min && t < t_max) {
            return None;
        }
        Some(TriHit {
            t,
            b: [u / det, v / det, w / det],
        })
    }

    /// The nearest hit among the first `n` (1 to 4) lanes of `p` at `t_min < t < t_max`: the
    /// lane and its hit. The same arithmetic as [`Self::hit`] lane by lane, so the result is
    /// the one testing the lanes in order with `hit` (keeping strictly nearer hits) gives, to
    /// the bit; a lane exactly on an edge in f32 takes that scalar path, f64 decision included.
    #[inline]
    pub(crate) fn hit4(
        &self,
        p: &TriPacket,
        n: usize,
        t_min: f32,
        t_max: f32,
    ) -> Option<(usize, TriHit)> {
        let [kx, ky, kz] = self.k;
        let o = self.o.to_array();
        let (ox, oy, oz) = (Vec4::splat(o[kx]), Vec4::splat(o[ky]), Vec4::splat(o[kz]));
        let (sx, sy, sz) = (
            Vec4::splat(self.s.x),
            Vec4::splat(self.s.y),
            Vec4::splat(self.s.z),
        );
        // Vertex q translated to the ray's origin and sheared: (x, y, z before the z scale).
        let shear = |q: usize| {
            let z = p.v[q][kz] - oz;
            (p.v[q][kx] - ox - sx * z, p.v[q][ky] - oy - sy * z, z)
        };
        let ((ax, ay, az), (bx, by, bz), (cx, cy, cz)) = (shear(0), shear(1), shear(2));
        let u = cx * by - cy * bx;
        let v = ax * cy - ay * cx;
        let w = bx * ay - by * ax;
        let lanes = (1u32 << n) - 1;
        let zero = Vec4::ZERO;
        if (u.cmpeq(zero) | v.cmpeq(zero) | w.cmpeq(zero)).bitmask() & lanes != 0 {
            // Rare: some lane is exactly on an edge; take every lane the scalar way.
            let mut best: Option<(usize, TriHit)> = None;
            for l in 0..n {
                let [a, b, c] = p.lane(l);
                if let Some(h) = self.hit(a, b, c, t_min, best.map_or(t_max, |b| b.1.t)) {
                    best = Some((l, h));
                }
            }
            return best;
        }
        let neg = (u.cmplt(zero) | v.cmplt(zero) | w.cmplt(zero)).bitmask();
        let pos = (u.cmpgt(zero) | v.cmpgt(zero) | w.cmpgt(zero)).bitmask();
        let det = u + v + w;
        let t = (u * (sz * az) + v * (sz * bz) + w * (sz * cz)) / det;
        let in_range = (t.cmpgt(Vec4::splat(t_min)) & t.cmplt(Vec4::splat(t_max))).bitmask();
        let mut hits = !(neg & pos) & det.cmpne(zero).bitmask() & in_range & lanes;
        let mut best: Option<usize> = None;
        while hits != 0 {
            let l = hits.trailing_zeros() as usize;
            hits &= hits - 1;
            if best.is_none_or(|b| t[l] < t[b]) {
                best = Some(l);
            }
        }
        best.map(|l| {
            (
                l,
                TriHit {
                    t: t[l],
                    b: [u[l] / det[l], v[l] / det[l], w[l] / det[l]],
                },
            )
        })
    }
}

/// Up to four triangles side by side, structure of arrays: `v[q][a]` holds axis `a` of vertex
/// `q` of each lane's triangle, so [`WatertightRay::hit4`] tests the four in one vectorised pass.
#[derive(Debug, Clone, Copy)]
pub(crate) struct TriPacket {
    pub v: [[Vec4; 3]; 3],
}

impl TriPacket {
    /// The packet of 1 to 4 triangles; lanes past them repeat the first (never reported:
    /// [`WatertightRay::hit4`] is told how many lanes are real).
    pub(crate) fn new(tris: &[[Vec3; 3]]) -> Self {
        assert!(
            (1..=4).contains(&tris.len()),
            "a packet holds 1 to 4 triangles, not {}",
            tris.len()
        );
        let lane = |l: usize| tris.get(l).unwrap_or(&tris[0]);
        TriPacket {
            v: [0, 1, 2].map(|q| {
                [0, 1, 2]
                    .map(|a| Vec4::new(lane(0)[q][a], lane(1)[q][a], lane(2)[q][a], lane(3)[q][a]))
            }),
        }
    }

    /// Lane `l`'s triangle.
    pub(crate) fn lane(&self, l: usize) -> [Vec3; 3] {
        [0, 1, 2].map(|q| Vec3::new(self.v[q][0][l], self.v[q][1][l], self.v[q][2][l]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hits_inside_and_misses_outside_a_triangle() {
        let (v0, v1, v2) = (
            Vec3::new(-1.0, -1.0, 0.0),
            Vec3::new(1.0, -1.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
        );
        let r = WatertightRay::new(Vec3::new(0.0, 0.0, 2.0), Vec3::NEG_Z);
        let h = r.hit(v0, v1, v2, 1e-4, f32::INFINITY).unwrap();
        assert!((h.t - 2.0).abs() < 1e-6);
        assert!((h.b.iter().sum::<f32>() - 1.0).abs() < 1e-6);
        let p = h.b[0] * v0 + h.b[1] * v1 + h.b[2] * v2;
        assert!(p.length() < 1e-6);
        // From behind too (dielectrics are hit from inside).
        assert!(WatertightRay::new(Vec3::new(0.0, 0.0, -2.0), Vec3::Z)
            .hit(v0, v1, v2, 1e-4, 10.0)
            .is_some());
        assert!(WatertightRay::new(Vec3::new(2.0, 0.0, 2.0), Vec3::NEG_Z)
            .hit(v0, v1, v2, 1e-4, 10.0)
            .is_none());
    }

    #[test]
    fn four_lanes_at_once_are_the_scalar_test_lane_by_lane() {
        // Random triangles and rays (a small LCG), some through shared vertices and edges:
        // hit4 must give what the scalar loop gives, to the bit.
        let mut seed = 12345u64;
        let mut rnd = move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
        };
        let mut hits = 0;
        for case in 0..20_000 {
            let n = 1 + case % 4;
            let mut tris: Vec<[Vec3; 3]> = (0..n)
                .map(|_| [(); 3].map(|_| Vec3::new(rnd(), rnd(), rnd())))
                .collect();
            if case % 5 == 0 && n > 1 {
                tris[1][0] = tris[0][1]; // a shared edge, where ties and edge cases live
                tris[1][1] = tris[0][0];
            }
            let o = Vec3::new(rnd(), rnd(), 3.0 + rnd());
            let target = if case % 3 == 0 {
                tris[0][0].lerp(tris[0][1], 0.5)
            } else {
                Vec3::new(rnd(), rnd(), rnd()) * 0.5
            };
            let d = (target - o).normalize();
            let ray = WatertightRay::new(o, d);
            let t_max = if case % 7 == 0 { 2.5 } else { f32::INFINITY };
            let mut want: Option<(usize, TriHit)> = None;
            for (l, t) in tris.iter().enumerate() {
                if let Some(h) = ray.hit(t[0], t[1], t[2], 1e-4, want.map_or(t_max, |w| w.1.t)) {
                    want = Some((l, h));
                }
            }
            let got = ray.hit4(&TriPacket::new(&tris), n, 1e-4, t_max);
            let bits = |h: Option<(usize, TriHit)>| {
                h.map(|(l, h)| (l, h.t.to_bits(), h.b.map(f32::to_bits)))
            };
            assert_eq!(bits(got), bits(want), "case {case}");
            hits += want.is_some() as u32;
        }
        assert!(hits > 2_000, "the rays should hit often: {hits}");
    }

    #[test]
    fn a_ray_through_a_shared_edge_hits_exactly_one_side_or_both_never_neither() {
        // Two triangles sharing the edge x = 0; rays aimed at the edge itself.
        let (a, b) = (Vec3::new(0.0, -1.0, 0.0), Vec3::new(0.0, 1.0, 0.0));
        let (l, r) = (Vec3::new(-1.0, 0.0, 0.0), Vec3::new(1.0, 0.0, 0.0));
        for k in 0..1000 {
            let y = -0.9 + 1.8 * k as f32 / 1000.0;
            let ray = WatertightRay::new(
                Vec3::new(0.0, y, 1.0),
                Vec3::new(1e-9 * (k as f32 - 500.0), 0.0, -1.0).normalize(),
            );
            let hits = ray.hit(a, b, l, 0.0, 10.0).is_some() as u32
                + ray.hit(b, a, r, 0.0, 10.0).is_some() as u32;
            assert!(hits >= 1, "ray {k} slipped through the shared edge");
        }
    }
}
